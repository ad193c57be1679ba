# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's parameters while it runs: what may change, checked as at start-up, applied at once.

:class:`LiveParameters` is the part of :class:`~scrpe_ros.ros.node.ScrpeNode` that
answers a set of parameters (the standard parameter services, ``ros2 param set``,
``~/update_error_parameters``): a read-only setting is refused with the reason it is
fixed (:func:`~scrpe_ros.ros.parameters.fixed_reason`); the live settings of
:data:`~scrpe_ros.ros.parameter_table.LIVE` (status period, health thresholds,
max_joint_age, markers) and errors.* (the load term ``errors.gravity_load`` with them)
are checked as at start-up, in the node's words, then take effect from the next joint
state or report on, the errors and the load term of one set together; accepted errors
are written back to the errors file on a worker (persist_errors) before the update is
answered.
It uses the node's parts (``_holder``, ``_errors``, ``_path``, ``_health``,
``_status_timer``, ``_log``) that :class:`~scrpe_ros.ros.node.ScrpeNode` makes.
"""

import dataclasses
import functools

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from .error_parameters import NO_ROBOT_YET
from .later_answer import LaterAnswer
from .parameter_table import DOUBLE_SETTINGS, LIVE
from .parameters import check_error_names, check_live_settings, fixed_reason, \
    UPDATE_PARAMETERS
from .spin import as_double
from ..correction.health import HealthLimits

#: The parameters an integer may set (``ros2 param set ... marker_rate 5``), as at start-up.
DOUBLE_PARAMETERS = frozenset(DOUBLE_SETTINGS + UPDATE_PARAMETERS)
#: The settings of the health verdict (:class:`~scrpe_ros.correction.health.HealthLimits`' fields).
HEALTH_SETTINGS = tuple(field.name for field in dataclasses.fields(HealthLimits))
#: The settings of ~/markers.
MARKER_SETTINGS = ('marker_rate', 'marker_scale')


def answer_persisted(answer: LaterAnswer, problem: str) -> None:
    """Send the answer to an applied update, saying if it could not be persisted."""
    if problem:
        answer.response.result.reason = f'applied, but not persisted: {problem}'
    answer.send()


class LiveParameters:
    """The parameter callbacks and services of the node (module docstring)."""

    def _as_doubles(self, parameters) -> list:
        """Pre-set callback: integers for double parameters, as at start-up (accept_integers)."""
        return [as_double(p) if p.name in DOUBLE_PARAMETERS else p for p in parameters]

    def set_parameters_atomically(self, parameter_list) -> SetParametersResult:
        """Set parameters all at once; refused as a whole, with the reason, by :meth:`_refusal`."""
        reason = self._refusal(parameter_list)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return super().set_parameters_atomically(parameter_list)

    def set_parameters(self, parameter_list) -> list:
        """Set parameters one by one, each refused, with the reason, by :meth:`_refusal`."""
        results = []
        for parameter in parameter_list:
            reason = self._refusal([parameter])
            results.append(SetParametersResult(successful=False, reason=reason) if reason
                           else super().set_parameters([parameter])[0])
        return results

    @staticmethod
    def _refusal(parameters) -> str:
        """
        Say why a set is refused before rclpy looks at it ('' if it is not).

        A read-only setting is named with why it is fixed; a live one is checked as at
        start-up (:func:`~.parameters.check_live_settings`; integers as doubles), in the
        node's words rather than rclpy's ("Wrong parameter type", no name).
        """
        for parameter in parameters:
            reason = fixed_reason(parameter.name)
            if reason:
                return reason
        return check_live_settings({p.name: as_double(p).value for p in parameters
                                    if p.name in LIVE})

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """
        On-set callback: validation only, no side effects.

        The settings of :data:`~.parameter_table.LIVE` are checked as at start-up
        (:func:`~.parameters.check_live_settings`), errors.* by
        :meth:`ErrorParameters.check`.
        """
        reason = check_live_settings({p.name: p.value for p in parameters if p.name in LIVE})
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        changes = {p.name: p.value for p in parameters if p.name in UPDATE_PARAMETERS}
        if not changes:
            return SetParametersResult(successful=True)
        reason = self._errors.check(changes, self._holder.robot)
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply_parameters(self, parameters) -> None:
        """Post-set callback: the validated settings and errors.* take effect at once."""
        settings = [p.name for p in parameters if p.name in LIVE]
        if settings:
            self._apply_settings(settings)
        self._apply_errors([p.name for p in parameters if p.name in UPDATE_PARAMETERS])

    def _apply_settings(self, names) -> None:
        """
        Use the live settings ``names`` (validated) from now on.

        status_period: the status timer is made again with it; the thresholds: from
        the next report on; max_joint_age: from the next joint state on (and for the
        models of later URDFs); the markers: a new stream (the publisher made or
        destroyed as marker_rate leaves or reaches 0).
        """
        value = self._value
        if 'status_period' in names:
            self.destroy_timer(self._status_timer)
            self._status_timer = self._create_status_timer()
        if set(names) & set(HEALTH_SETTINGS):
            self._health.limits = self._health_limits()
        if 'max_joint_age' in names:
            holder = self._holder
            holder.settings = dataclasses.replace(holder.settings,
                                                  max_joint_age=value('max_joint_age'))
            if holder.corrector is not None:
                holder.corrector.set_max_joint_age(value('max_joint_age'))
        if set(names) & set(MARKER_SETTINGS):
            self._path.use_markers(self._marker_stream_factory())
        self._log.info('set ' + ', '.join(f'{name} = {value(name):g}' for name in names))

    def _apply_errors(self, changed) -> None:
        """
        Let the validated errors.* take effect, all at once.

        The model's errors and load term change together from the next joint state on;
        the errors file is written beside the executor (persist_errors).
        """
        model = self._holder.model
        if not changed or model is None or model.robot is not self._holder.robot:
            return  # no errors changed, or a model is being installed
        errors = self._errors.current()
        load = self._errors.current_load(model.robot)
        self._holder.set_errors(errors, load)
        self._log.info(f'error parameters updated ({", ".join(changed)})')
        self._errors.persist_later(model.robot, errors, load)

    def _update_error_parameters(self, request, response):
        """
        ~/update_error_parameters: errors.* only, all or nothing.

        A refused update is answered at once; an accepted one once it is applied and,
        with persist_errors, written (the answer then comes from the writer thread, and
        says so if the file could not be written: the update was applied all the same).
        """
        reason = check_error_names([p.name for p in request.parameters])
        if not reason and self._holder.robot is None:
            reason = NO_ROBOT_YET
        if reason:
            response.result = SetParametersResult(successful=False, reason=reason)
            return response
        parameters = [Parameter.from_parameter_msg(p) for p in request.parameters]
        response.result = self.set_parameters_atomically(parameters)
        if not response.result.successful:
            return response
        answer = LaterAnswer(response)
        self._errors.after_written(functools.partial(answer_persisted, answer))
        return answer

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's error parameters ``errors.*``: declared, validated, read and persisted.

``errors.gravity_load`` (the load term, :mod:`.parameters`) is one of them: declared
with the others (zero for a robot without masses), set by the same updates, checked
against the robot's largest gravity torques and persisted as the file's
``gravity_load:``.

What they mean, their names and their pure checks are :mod:`.parameters`'; this part
holds them on the node. Persisting (``persist_errors``) runs on a worker thread of its
own, beside the executor: a write (a temporary file, fsync, rename) takes milliseconds,
which the joint-state stream must not wait for. Of updates that come while one is being
written only the newest waits, so the file always ends as the last accepted update.
"""

import threading
from typing import Callable, Dict, Mapping, Optional, Sequence

from .parameters import (ALL_ERROR_PARAMETERS, check_error_update, check_load_values,
                         error_parameter_key, ERROR_PARAMETERS, error_values_from_parameters,
                         FRAME_ERROR_PARAMETERS, LOAD_PARAMETER, parameters_from_errors)
from ..files import unwritable_reason
from ..model.description import RobotDescription
from ..model.error_layout import ANGLE_KEYS, ErrorValues
from ..model.errors_file import errors_file_data
from ..model.gravity import largest_torques, load_vector
from ..model.yaml_files import write_yaml_atomic

#: Why an update is refused before the node has a robot.
NO_ROBOT_YET = 'no robot yet (waiting for the robot description)'


class ErrorParameters:
    """
    The ``errors.*`` of one node (``node``: an rclpy Node; ``descriptor``: text -> descriptor).

    ``errors_file`` (resolved, or '') is where ``persist`` writes; ``max_error_length``
    (m) and ``max_error_angle`` (rad) are the small-error bounds every value is checked
    against.
    """

    def __init__(self, node, descriptor, errors_file: str, persist: bool,
                 max_error_length: float, max_error_angle: float, writer_name: str):
        self._node = node
        self._descriptor = descriptor
        self.errors_file = errors_file
        self.persist = persist
        self.max_error_length = max_error_length
        self.max_error_angle = max_error_angle
        self._writer_name = writer_name
        self._log = node.get_logger()
        self._writer = None  # made with the first update to persist
        self._torques = (None, None)  # (robot, its largest_torques), for the bound on k

    @property
    def declared(self) -> bool:
        """Tell whether ``errors.*`` are declared: once, the first robot's, for good."""
        return self._node.has_parameter(ERROR_PARAMETERS[0])

    def declare(self, robot: RobotDescription, errors: ErrorValues,
                gravity_load: Optional[dict] = None) -> None:
        """
        Declare ``errors.*`` with ``errors`` (SI) as defaults; parameter overrides win.

        ``gravity_load`` ({JOINT: k SI}) is ``errors.gravity_load``'s default.
        """
        dof = robot.dof
        defaults = parameters_from_errors(errors, robot.layout, frames=True)
        for name in ERROR_PARAMETERS:
            key = error_parameter_key(name)
            unit = 'rad' if key in ANGLE_KEYS else 'm'
            self._node.declare_parameter(name, defaults[name], self._descriptor(
                f'{key} errors of the {dof} links, base to tip, {unit}.'))
        for name in FRAME_ERROR_PARAMETERS:
            self._node.declare_parameter(name, defaults[name], self._descriptor(
                f'{error_parameter_key(name)} errors x, y, z (m), rx, ry, rz (rad): a '
                'small displacement of that frame in its own axes.'))
        self._node.declare_parameter(
            LOAD_PARAMETER, load_vector(robot, gravity_load).tolist(), self._descriptor(
                f'load term k of the {dof} joints, base to tip: rad/N m (m/N for a '
                'prismatic joint); the joint angle error gains k times its gravity torque; '
                '0: none.'))

    def values(self) -> Dict[str, list]:
        """Return the current ``errors.*`` values, by name."""
        return {name: self._node.get_parameter(name).value for name in ALL_ERROR_PARAMETERS}

    def current(self) -> ErrorValues:
        """Return the current errors (SI, :func:`.parameters.error_values_from_parameters`)."""
        return error_values_from_parameters(self.values())

    def current_load(self, robot: Optional[RobotDescription]) -> dict:
        """Return the current load term {JOINT: k SI} of ``robot`` (its k other than 0)."""
        if robot is None or not self.declared:
            return {}
        values = self._node.get_parameter(LOAD_PARAMETER).value
        return {name: float(k) for name, k in zip(robot.joint_names, values) if k != 0}

    def persist_problem(self) -> str:
        """Return '', or why ``errors_file`` cannot be written while persisting is on."""
        if not self.persist:
            return ''
        reason = unwritable_reason(self.errors_file)
        return f'{reason}: errors could not be persisted (persist_errors)' if reason else ''

    def check(self, changes: Mapping[str, Sequence[float]],
              robot: Optional[RobotDescription]) -> str:
        """Return '' when ``changes`` (errors.* name -> values) fit ``robot``, else why."""
        if robot is None:
            return NO_ROBOT_YET
        reason = check_error_update(changes, robot.dof, self.max_error_length,
                                    self.max_error_angle)
        if not reason and LOAD_PARAMETER in changes:
            reason = self.check_load(changes[LOAD_PARAMETER], robot)
        return reason or self.persist_problem()

    def check_load(self, values: Sequence[float], robot: RobotDescription) -> str:
        """Return '' when ``errors.gravity_load`` ``values`` fit ``robot``, else why."""
        if self._torques[0] is not robot:
            self._torques = (robot, largest_torques(robot))
        return check_load_values(values, robot, self._torques[1], self.max_error_length,
                                 self.max_error_angle)

    def persist_later(self, robot: RobotDescription, errors: ErrorValues,
                      gravity_load: dict) -> None:
        """Write ``errors`` and the load term (SI) to ``errors_file`` on the writer thread."""
        if not self.persist:
            return
        if self._writer is None:
            self._writer = ErrorsWriter(self.write, self._write_failed)
        self._writer.submit(robot, errors, gravity_load)

    def after_written(self, then: Callable[[str], None]) -> None:
        """
        Run ``then(problem)`` once what :meth:`persist_later` was given so far is written.

        ``problem`` is '' or why the file could not be written; ``then`` runs on the
        writer thread, or at once when nothing waits to be written.
        """
        if self._writer is None:
            then('')
        else:
            self._writer.after_written(then)

    def written(self) -> bool:
        """Tell whether every update handed to :meth:`persist_later` is written, or failed."""
        return self._writer is None or self._writer.drain(0.0)

    def write(self, robot: RobotDescription, errors: ErrorValues, gravity_load: dict) -> None:
        """Write ``errors`` and the load term (SI) to ``errors_file`` atomically, file units."""
        write_yaml_atomic(self.errors_file, errors_file_data(
            robot, errors, gravity_load), header=(
            f'Error parameters of {robot.name} ({robot.length_unit}, '
            f'{robot.angle_unit}), written by {self._writer_name} on update.'))

    def _write_failed(self, exc: BaseException) -> str:
        """Log why the file could not be written; return it in one line."""
        why = exc.strerror or str(exc) if isinstance(exc, OSError) \
            else f'{type(exc).__name__}: {exc}'
        problem = f'{self.errors_file}: cannot write error parameters: {why}'
        self._log.error(problem)
        return problem

    def stop(self) -> None:
        """Finish the write under way (the newest waiting one too), then stop the writer."""
        writer = self._writer
        if writer is None:
            return
        writer.drain(timeout=5.0)
        writer.stop()


def kept_load(robot: RobotDescription, gravity_load: dict, log) -> dict:
    """Return the load term kept for a new robot: {} (a warning) when it does not fit."""
    if not gravity_load:
        return {}
    if robot.has_masses and set(gravity_load) <= set(robot.joint_names):
        return dict(gravity_load)
    log.warning(f'the new robot {robot.name!r} has no masses or not the joints '
                f'{" ".join(gravity_load)}: gravity_load dropped')
    return {}


class ErrorsWriter:
    """
    Writes the newest errors handed to it, on a thread of its own, then runs what waits.

    ``write(robot, errors, gravity_load)`` writes a file; ``failed(exc)`` returns the
    one line of a write that raised. Errors that come while a write is under way
    replace each other: the next write has the newest. :meth:`after_written` runs a
    function after the writes of everything submitted so far, with '' or the failure's
    line.
    """

    def __init__(self, write: Callable, failed: Callable[[BaseException], str]):
        self._write = write
        self._failed = failed
        self._condition = threading.Condition()
        self._newest = None
        self._waiting = []  # after the next write
        self._current = []  # after the write under way
        self._problem = ''  # of the last write
        self._busy = False
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name='persist_errors', daemon=True)
        self._thread.start()

    def submit(self, *update) -> None:
        """Write ``update`` (what ``write`` takes) next, instead of any waiting."""
        with self._condition:
            self._newest = update
            self._condition.notify_all()

    def after_written(self, then: Callable[[str], None]) -> None:
        """Run ``then(problem)`` after the writes of everything submitted so far."""
        with self._condition:
            if self._newest is not None:
                self._waiting.append(then)
                return
            if self._busy:
                self._current.append(then)
                return
            problem = self._problem
        then(problem)

    def drain(self, timeout: float) -> bool:
        """Wait (at most ``timeout`` s) until nothing is waiting or being written."""
        with self._condition:
            return self._condition.wait_for(
                lambda: self._stopping or not (self._busy or self._newest), timeout)

    def stop(self) -> None:
        """End the thread after the write under way."""
        with self._condition:
            self._stopping = True
            self._condition.notify_all()
        self._thread.join(5.0)

    def _run(self) -> None:
        while True:
            with self._condition:
                self._condition.wait_for(lambda: self._stopping or self._newest)
                if self._stopping:
                    return
                update, self._newest = self._newest, None
                self._current, self._waiting = self._waiting, []
                self._busy = True
            try:
                self._write(*update)
                problem = ''
            except Exception as exc:  # noqa: B902 (logged and answered, the node goes on)
                problem = self._failed(exc)
            with self._condition:
                done, self._current = self._current, []
                self._problem = problem
                self._busy = False
                self._condition.notify_all()
            for then in done:
                try:
                    then(problem)
                except Exception:  # noqa: B902 (an answer the going-down node cannot send)
                    pass

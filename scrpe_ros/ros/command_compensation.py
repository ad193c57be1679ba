# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's joint commands: ``~/joint_command`` in, ``~/compensated_joint_command`` out.

A command q_c is checked on the executor (matched by name against the model in use) and
compensated on a worker thread of its own (:class:`~scrpe_ros.ros.worker.BoundedWorker`,
:func:`scrpe_ros.calibration.compensation.compensate` on the model's compensation Jacobian): a
compensation takes milliseconds, and near a singularity, with restarts, up to a second,
which the joint_states stream must not wait for. At most :data:`COMMAND_DEPTH` commands
wait; a newer one drops the oldest, with a throttled warning.
"""

import concurrent.futures
import functools
from typing import Callable

from sensor_msgs.msg import JointState

from .model_holder import ModelHolder
from .status import WARNING_THROTTLE_S
from .worker import BoundedWorker
from ..calibration.compensation import compensate, SEARCH_RADIUS
from ..correction.pose_corrector import BadJointState

#: Joint commands that wait for the command worker at most (as the topic's QoS depth).
COMMAND_DEPTH = 10


class CommandCompensator:
    """
    Joint commands of the model in ``holder`` -> compensated commands on ``publisher``.

    ``node`` gives the logger and the context; ``warn(text)`` names a rejected command
    (throttled by the caller). :meth:`on_joint_command` is the ``~/joint_command``
    callback; ``active`` False ignores commands (a lifecycle node's deactivate);
    :meth:`stop` ends the worker.
    """

    def __init__(self, node, holder: ModelHolder, publisher, warn: Callable[[str], None]):
        self._holder = holder
        self._publisher = publisher
        self._warn = warn
        self._log = node.get_logger()
        self._context = node.context
        self._worker = BoundedWorker('joint_command', COMMAND_DEPTH, self._failed)
        #: Whether commands are compensated (a lifecycle node's activate / deactivate).
        self.active = True

    def on_joint_command(self, msg: JointState) -> None:
        """
        Check a command and hand it to the worker (same names and stamp when answered).

        The command is checked here and compensated on the command worker: a
        compensation takes milliseconds (near a singularity, with restarts, up to a
        second), and the joint_states stream must not wait for it.
        """
        model = self._holder.model
        if model is None or not self.active:
            return
        corrector = model.corrector
        try:
            q_c = corrector.joint_vector(msg.name, msg.position)
        except BadJointState as exc:
            self._warn(f'joint command ignored: {exc}')
            return
        jacobian = model.jacobian
        if jacobian.done() and jacobian.exception() is not None:
            self._log.warning(f'joint command ignored: the compensation Jacobian could not '
                              f'be loaded ({jacobian.exception()})',
                              throttle_duration_sec=WARNING_THROTTLE_S)
            return
        job = functools.partial(self._compensate, msg, q_c, corrector, corrector.values,
                                jacobian)
        if not self._worker.submit(job):
            waiting = '' if jacobian.done() else ' (the compensation Jacobian is still loading)'
            self._log.warning(
                f'joint commands come faster than they are compensated{waiting}: the '
                f'oldest waiting one was dropped ({COMMAND_DEPTH} wait at most)',
                throttle_duration_sec=WARNING_THROTTLE_S)

    def _compensate(self, msg: JointState, q_c, corrector, errors, jacobian) -> None:
        """Compensate one checked command and publish it (on the command worker)."""
        worker = self._worker
        while True:  # the Jacobian of a new robot may still be loading
            try:
                joint_jacobian = jacobian.result(timeout=0.2)
                break
            except concurrent.futures.TimeoutError:
                if worker.stopping():
                    return
        result = compensate(corrector.compiled, joint_jacobian, q_c, errors)
        if worker.stopping() or not self._context.ok():
            return  # shutting down: nobody to answer
        if not result.converged and corrector.compiled.robot.dof >= 6:
            self._log.warning(
                f'joint command: no joint values within {SEARCH_RADIUS:g} rad reach its pose '
                f'(smallest weighted singular value {result.smallest_singular_value:.2g}): '
                f'best joint values sent, {result.residual_position * 1e3:.3g} mm and '
                f'{result.residual_orientation * 1e3:.3g} mrad left over',
                throttle_duration_sec=WARNING_THROTTLE_S)
        out = JointState()
        out.header = msg.header
        out.name = list(msg.name)
        positions = list(msg.position)
        index = {name: k for k, name in enumerate(msg.name)}
        for name, value in zip(corrector.names, result.q):
            positions[index[name]] = float(value)
        out.position = positions
        out.velocity = list(msg.velocity)
        out.effort = list(msg.effort)
        self._publisher.publish(out)

    def _failed(self, exc: BaseException) -> None:
        if self._worker.stopping() or not self._context.ok():
            return  # the context went down under a running compensation
        self._log.error(f'joint command failed: {type(exc).__name__}: {exc}',
                        throttle_duration_sec=WARNING_THROTTLE_S)

    def stop(self) -> None:
        """Drop the waiting commands, let the running compensation finish (up to 5 s)."""
        self._worker.stop()

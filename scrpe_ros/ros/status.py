# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's status: throttled warnings, the status line and ``/diagnostics``.

The verdict is :mod:`scrpe_ros.correction.health`'s
(:class:`~scrpe_ros.correction.health.StreamHealth`,
fed by the hot path); this part turns one report into a DiagnosticArray
(:mod:`.diagnostics`) and one log line, once per ``status_period``.
"""

import dataclasses
import time
from typing import Optional, Sequence, Tuple

from .diagnostics import diagnostic_array
from ..correction.health import OK, StreamHealth

#: Seconds between two warnings about unusable joint states.
WARNING_THROTTLE_S = 5.0


class ThrottledWarnings:
    """
    Log each distinct warning at most once per ``period`` s (steady time).

    rclpy throttles per call site: a second problem within the period (a missing
    joint after a NaN) would never be named.
    """

    #: Distinct messages remembered; beyond, the memory starts again.
    LIMIT = 64

    def __init__(self, logger, period: float = WARNING_THROTTLE_S):
        self._logger = logger
        self._period = period
        self._last = {}

    def warn(self, message: str) -> None:
        now = time.monotonic()
        last = self._last.get(message)
        if last is not None and now - last < self._period:
            return
        if len(self._last) >= self.LIMIT:
            self._last.clear()
        self._last[message] = now
        self._logger.warning(message)


class StatusReporter:
    """
    One status report: ``/diagnostics`` (``publisher``) and the status line.

    ``node`` gives the name, clock and logger; ``use_fqn`` names the status with the
    node's fully qualified name (diagnostic_updater.use_fqn).
    """

    def __init__(self, node, health: StreamHealth, publisher, use_fqn: bool):
        self._node = node
        self._health = health
        self._publisher = publisher
        self._use_fqn = use_fqn
        self._log = node.get_logger()

    def report(self, robot_name: Optional[str], facts: Sequence[Tuple[str, str]],
               active: bool, waiting_on: str, joint_states: str, ignored: int = 0) -> None:
        """
        Publish the health of the period since the last report and log the status line.

        ``robot_name`` None: no robot yet (the node waits for the URDF on the topic
        ``waiting_on``); ``joint_states`` is the resolved input topic. While not
        ``active`` (lifecycle) the status says so, with ``ignored_while_inactive``: the
        joint states ``ignored`` since the node became inactive.
        """
        node, log = self._node, self._log
        if node.get_clock().now().nanoseconds == 0:
            # Only ROS time under use_sim_time starts at zero, until /clock speaks.
            log.warning('use_sim_time is true: waiting for /clock (nothing has come '
                        'on it yet)', throttle_duration_sec=WARNING_THROTTLE_S)
        report = self._health.report(time.monotonic())
        if not active:
            report = dataclasses.replace(report, level=OK, message='inactive (lifecycle)')
            facts = tuple(facts) + (('ignored_while_inactive', str(ignored)),)
        name = node.get_fully_qualified_name() if self._use_fqn else node.get_name()
        self._publisher.publish(diagnostic_array(
            report, name, robot_name or '(no robot yet)', facts,
            node.get_clock().now().to_msg()))
        if robot_name is None:
            log.info(f'waiting for the robot description on {waiting_on}',
                     throttle_duration_sec=WARNING_THROTTLE_S)
            return
        rejected = f', {report.rejected} rejected' if report.rejected else ''
        last = report.last
        if last is None:
            log.info(f'waiting for joint states on {joint_states}{rejected}',
                     throttle_duration_sec=WARNING_THROTTLE_S)
            return
        x, y, z = last.corrected_position
        qx, qy, qz, qw = last.corrected_quaternion
        position_error, orientation_error = last.magnitudes
        log.info(
            f'corrected position [{x:.4f} {y:.4f} {z:.4f}] m, quaternion '
            f'[{qx:.4f} {qy:.4f} {qz:.4f} {qw:.4f}], position error '
            f'{position_error * 1e3:.3f} mm, orientation error '
            f'{orientation_error * 1e3:.3f} mrad, {report.rate_hz:.0f} states/s{rejected}')

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's health as plain data: what ``/diagnostics`` says, without ROS.

The node counts in its joint-state callback (:meth:`StreamHealth.accept` and
:meth:`StreamHealth.reject`: a few attribute updates, nothing computed, so the hot path
stays as fast as it was) and asks once per ``status_period`` for a
:class:`HealthReport` (:meth:`StreamHealth.report`), which
:mod:`scrpe_ros.ros.diagnostics` turns into a ``diagnostic_msgs/DiagnosticStatus``.

The verdict of one period, in the levels of ``diagnostic_msgs/DiagnosticStatus``:

- ``ERROR`` when joint states came in the period and every one was rejected;
- ``WARN`` when no usable joint state came for ``stale_timeout`` s, when a state of
  the period had a position error over ``warn_position_error`` (m) or an orientation
  error over ``warn_orientation_error`` (rad), or when merged states of the period were
  stale (a joint's latest value older than ``max_joint_age``: a driver that stopped);
  the reasons are in the message;
- ``OK`` otherwise.

Times are seconds of a monotonic clock, given by the caller.
"""

from dataclasses import dataclass
from typing import Optional, Tuple

#: Levels of diagnostic_msgs/DiagnosticStatus.
OK, WARN, ERROR = 0, 1, 2


@dataclass(frozen=True)
class HealthLimits:
    """Thresholds of the verdict: metres, radians, seconds."""

    warn_position_error: float = 0.005
    warn_orientation_error: float = 0.01
    stale_timeout: float = 1.0


@dataclass(frozen=True)
class HealthReport:
    """
    One period's verdict and figures (SI; ``None`` before the first usable state).

    ``accepted`` and ``rejected`` count the period's joint states, ``stale`` its merged
    states held back because a joint's value was too old, ``rate_hz`` is
    ``accepted`` per second of the period; ``position_error`` and
    ``orientation_error`` are the latest state's, the ``max_`` ones the largest since
    start; ``state_age`` is the time since the latest usable state; ``last`` is the
    latest :class:`~scrpe_ros.evaluation.pose_record.PoseRecord` itself.
    """

    level: int
    message: str
    period: float
    accepted: int
    rejected: int
    rate_hz: float
    rejected_total: int
    position_error: Optional[float]
    orientation_error: Optional[float]
    max_position_error: float
    max_orientation_error: float
    state_age: Optional[float]
    last: object
    stale: int = 0
    stale_total: int = 0

    def values(self) -> Tuple[Tuple[str, str], ...]:
        """Return the figures as (key, text) pairs, the keys with their units."""
        def number(value):
            return 'nan' if value is None else f'{value:.9g}'
        return (('rate_hz', f'{self.rate_hz:.6g}'),
                ('accepted', str(self.accepted)),
                ('rejected', str(self.rejected)),
                ('rejected_total', str(self.rejected_total)),
                ('stale', str(self.stale)),
                ('stale_total', str(self.stale_total)),
                ('position_error_m', number(self.position_error)),
                ('orientation_error_rad', number(self.orientation_error)),
                ('max_position_error_m', number(self.max_position_error)),
                ('max_orientation_error_rad', number(self.max_orientation_error)),
                ('last_state_age_s', number(self.state_age)))


class StreamHealth:
    """Counters of the joint-state stream and the verdict of each period."""

    def __init__(self, limits: HealthLimits, now: float):
        self.limits = limits
        self._started = now
        self._period_start = now
        self._accepted = 0
        self._rejected = 0
        self._rejected_total = 0
        self._stale = 0
        self._stale_total = 0
        self._last = None
        self._last_time = None
        self._period_position = 0.0
        self._period_orientation = 0.0
        self._max_position = 0.0
        self._max_orientation = 0.0

    def accept(self, record, now: float) -> None:
        """Count a usable state and its :class:`~scrpe_ros.evaluation.pose_record.PoseRecord`."""
        self._accepted += 1
        self._last = record
        self._last_time = now
        if record.position_error > self._period_position:
            self._period_position = record.position_error
        if record.orientation_error > self._period_orientation:
            self._period_orientation = record.orientation_error

    def reject(self) -> None:
        """Count a joint state that could not be used."""
        self._rejected += 1

    def stale(self) -> None:
        """Count a merged state held back: a joint's latest value is too old."""
        self._stale += 1

    def report(self, now: float) -> HealthReport:
        """Return the verdict of the period since the last report and start a new one."""
        limits = self.limits
        period = max(now - self._period_start, 1e-9)
        accepted, rejected, stale = self._accepted, self._rejected, self._stale
        self._rejected_total += rejected
        self._stale_total += stale
        self._max_position = max(self._max_position, self._period_position)
        self._max_orientation = max(self._max_orientation, self._period_orientation)
        since = self._started if self._last_time is None else self._last_time
        age = now - since
        reasons = []
        if accepted == 0 and rejected > 0:
            level = ERROR
            reasons.append(f'all {rejected} joint states of the last {period:.3g} s '
                           'rejected')
        else:
            if age > limits.stale_timeout:
                reasons.append(f'no usable joint state for {age:.1f} s' if self._last
                               is not None else f'no joint state yet ({age:.1f} s)')
            if stale:
                reasons.append(f'{stale} joint state{"s" if stale != 1 else ""} with a '
                               'joint value older than max_joint_age (a driver stopped?)')
            if self._period_position > limits.warn_position_error:
                reasons.append(f'position error {self._period_position * 1e3:.4g} mm '
                               f'over warn_position_error '
                               f'{limits.warn_position_error * 1e3:.4g} mm')
            if self._period_orientation > limits.warn_orientation_error:
                reasons.append(f'orientation error '
                               f'{self._period_orientation * 1e3:.4g} mrad over '
                               f'warn_orientation_error '
                               f'{limits.warn_orientation_error * 1e3:.4g} mrad')
            level = WARN if reasons else OK
        if not reasons:
            reasons.append(f'correcting, {accepted / period:.3g} states/s'
                           if self._last is not None else 'waiting for joint states')
        last = self._last
        report = HealthReport(
            level=level, message='; '.join(reasons), period=period, accepted=accepted,
            rejected=rejected, rate_hz=accepted / period,
            rejected_total=self._rejected_total,
            position_error=None if last is None else float(last.position_error),
            orientation_error=(None if last is None
                               else float(last.orientation_error)),
            max_position_error=self._max_position,
            max_orientation_error=self._max_orientation,
            state_age=None if self._last_time is None else age, last=last,
            stale=stale, stale_total=self._stale_total)
        self._period_start = now
        self._accepted = self._rejected = self._stale = 0
        self._period_position = self._period_orientation = 0.0
        return report

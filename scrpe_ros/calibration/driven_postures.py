# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The driven capture's rules, without ROS: limits, move times, and when a posture is held.

``scrpe capture --drive`` (:mod:`scrpe_ros.ros.driven_capture`) sends the robot to each
posture of a CSV in turn and records one row per posture. What it decides is here:

- :func:`check_postures`: every posture within the robot file's joint limits, before
  anything moves;
- :func:`move_time`: the default time of a move, the largest joint distance at a safe
  speed (:data:`SAFE_JOINT_SPEED` rad/s, :data:`SAFE_PRISMATIC_SPEED` m/s), at least
  :data:`MIN_MOVE_TIME` s;
- :class:`PostureHold`: one posture's joint states and readings, fed as they come, in a
  :class:`~scrpe_ros.calibration.capture_session.CaptureSession` of its own (the rule
  of ``scrpe capture``: still within ``still`` for ``settle`` s, the readings of that
  interval shifted by ``lag`` averaged, ``max_spread`` checked). It is *settled* once
  the joints are within ``reach`` of the target and the current still run has lasted
  ``settle`` s; its row is taken once a reading stamped after the run's end (plus the
  lag) came, or when asked to (no more readings to wait for).
"""

from collections import Counter
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

from .capture_session import CaptureResult, CaptureSession, DEFAULT_LAG, \
    DEFAULT_MAX_SPREAD, DEFAULT_STILL, TOO_SHORT
from .measurements import Measurements
from ..correction.pose_corrector import BadJointState, JointMerger, SkippedJointState
from ..model.description import RobotDescription

#: The default move's speed: the joint that moves furthest at this speed (rad/s, m/s).
SAFE_JOINT_SPEED = 0.25
SAFE_PRISMATIC_SPEED = 0.05
#: The shortest default move (s).
MIN_MOVE_TIME = 1.0
#: Defaults of ``--settle`` (s), ``--timeout`` (s) and of the reach tolerance (rad or m).
DEFAULT_SETTLE = 1.0
DEFAULT_TIMEOUT = 30.0
DEFAULT_REACH = 1e-3

RECORDED = 'recorded'


def check_postures(robot: RobotDescription, q: np.ndarray, source: str) -> List[str]:
    """
    Refuse postures (SI, (M, N)) outside the joint limits; return the unlimited joints.

    The ValueError names the first posture (1-based data row), the joint, its value and
    its limits, in robot file units.
    """
    q = np.asarray(q, dtype=float).reshape(-1, robot.dof)
    scales = robot.joint_scales()
    unlimited = []
    for j, joint in enumerate(robot.joints):
        if joint.limits is None:
            unlimited.append(joint.name)
            continue
        low, high = joint.limits
        outside = np.flatnonzero((q[:, j] < low) | (q[:, j] > high))
        if outside.size:
            row = int(outside[0])
            unit = robot.angle_unit if joint.revolute else robot.length_unit
            raise ValueError(f'{source}: posture {row + 1}: {joint.name} = '
                             f'{q[row, j] / scales[j]:.6g} {unit} is outside its limits '
                             f'[{low / scales[j]:.6g}, {high / scales[j]:.6g}]; nothing '
                             'was moved')
    return unlimited


def move_time(robot: RobotDescription, start: Sequence[float],
              target: Sequence[float]) -> float:
    """Return the default time (s) of the move from ``start`` to ``target`` (SI)."""
    speeds = np.array([SAFE_JOINT_SPEED if j.revolute else SAFE_PRISMATIC_SPEED
                       for j in robot.joints])
    distance = np.abs(np.asarray(target, dtype=float) - np.asarray(start, dtype=float))
    return max(MIN_MOVE_TIME, float(np.max(distance / speeds)))


@dataclass
class DrivenResult:
    """The rows of a driven capture, what was skipped and why it stopped ('' if it did not)."""

    rows: List[tuple] = field(default_factory=list)
    segments: int = 0
    skipped: Counter = field(default_factory=Counter)
    stopped: str = ''

    def add(self, result: CaptureResult) -> str:
        """Take one posture's capture (one segment); return 'recorded' or the skip reason."""
        self.segments += 1
        if result.measurements is not None:
            data = result.measurements
            self.rows.append((data.q[0], data.position[0],
                              None if data.rotation is None else data.rotation[0]))
            return RECORDED
        reasons = [reason for reason in result.skipped if reason != TOO_SHORT]
        reason = reasons[0] if reasons else 'no still segment'
        self.skipped[reason] += 1
        return reason

    def capture_result(self) -> CaptureResult:
        """Return the rows as capture's :class:`CaptureResult` (its summary line)."""
        data = None
        if self.rows:
            q, position, rotation = zip(*self.rows)
            data = Measurements(q=np.array(q), position=np.array(position),
                                rotation=None if rotation[0] is None else np.array(rotation))
        return CaptureResult(data, self.segments, Counter(self.skipped))


class PostureHold:
    """One posture's samples until it is settled and its readings are in (module docstring)."""

    def __init__(self, joint_names: Sequence[str], target: Sequence[float],
                 settle: float = DEFAULT_SETTLE, still: float = DEFAULT_STILL,
                 lag: float = DEFAULT_LAG, max_spread: float = DEFAULT_MAX_SPREAD,
                 reach: float = DEFAULT_REACH):
        self.session = CaptureSession(joint_names, still=still, min_still=settle, lag=lag,
                                      max_spread=max_spread)
        self.merger = JointMerger(joint_names, max_joint_age=None)
        self.target = np.asarray(target, dtype=float)
        self.settle_ns = int(round(settle * 1e9))
        self.lag_ns = self.session.lag_ns
        self.reach = float(reach)
        self.end_ns: Optional[int] = None
        self._latest_ns = 0
        self._latest_reading_ns: Optional[int] = None

    @property
    def settled(self) -> bool:
        """Say whether the still run ended (the joints reached the target and stayed)."""
        return self.end_ns is not None

    def add_joint_state(self, stamp_ns: int, names, positions) -> None:
        """One JointState (header stamp ns, SI); ignored once settled."""
        if self.settled:
            return
        try:
            values = np.array(self.merger.merge(names, positions, stamp_ns))
        except (BadJointState, SkippedJointState):
            return
        self.session.add_joint_state(stamp_ns, names, positions)
        self._latest_ns = max(self._latest_ns, int(stamp_ns))
        start = self.session.detector.run_start_ns
        if start is not None and self._latest_ns - start >= self.settle_ns and \
                np.all(np.abs(values - self.target) <= self.reach):
            self.end_ns = self._latest_ns

    def add_measurement(self, stamp_ns: int, position, quaternion=None) -> None:
        """One reading (header stamp ns, m, quaternion xyzw or None)."""
        self.session.add_measurement(stamp_ns, position, quaternion)
        self._latest_reading_ns = max(self._latest_reading_ns or 0, int(stamp_ns))

    @property
    def readings_in(self) -> bool:
        """Say whether a reading stamped after the settled interval (plus the lag) came."""
        return self.settled and self._latest_reading_ns is not None and \
            self._latest_reading_ns > self.end_ns + self.lag_ns

    def finish(self) -> CaptureResult:
        """Return the posture's capture: one row, or none and the reason."""
        return self.session.finish()

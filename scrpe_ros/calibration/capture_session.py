"""
Calibration measurements from recorded or live data: one row per still segment.

A calibration cell records the robot's joint states and a measuring system's readings
(a laser tracker's point, a motion-capture body's pose) while the robot moves between
postures and holds each for a while. :class:`CaptureSession` turns the two streams,
fed as time-stamped samples (header stamps, ns), into the :class:`Measurements`
``scrpe identify`` fits:

- joint states go through :class:`~scrpe_ros.correction.pose_corrector.JointMerger` (the node's
  rule:
  the latest value of each joint by name, across messages, as robot_state_publisher
  merges them; other joints such as a gripper are ignored) and a
  :class:`StillDetector`: a *still segment* is a run of merged states in which every
  joint stays within ``still`` (SI: rad, or m for a
  prismatic joint; max minus min over the run) for at least ``min_still`` s;
- the segment's joints are the mean of its states; its measurement is the mean of the
  readings stamped within the segment's interval shifted by ``lag`` s (the measuring
  system's stamps are ``lag`` later than the robot's), orientations (when the readings
  have them) the rotation nearest to the mean of their matrices;
- a segment is skipped, and counted by reason, when no reading falls in its interval,
  or when the readings are not still (a point further than ``max_spread`` m from their
  median: the lag is wrong, or the measuring system saw something move); so is a run
  that was still for at least half of ``min_still`` but not all of it (too short).

The same session serves the bag reader (:mod:`scrpe_ros.bag.capture_reader`: everything in,
then :meth:`CaptureSession.finish`) and the live subscriber (:mod:`scrpe_ros.ros.live_capture`:
samples as they come, :meth:`CaptureSession.evaluate_ready` between them).

The tests simulate such a recording from the exact kinematics
(test/support/cell_simulation.py).
"""

from collections import Counter
from dataclasses import dataclass, field
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from .measurements import Measurements
from ..correction.pose_corrector import BadJointState, INCOMPLETE, JointMerger, SkippedJointState
from ..correction.topics import POINT_STAMPED, POSE_STAMPED
from ..model.rotations import orthonormalize, quaternion_to_rotation

#: Defaults of ``scrpe capture``: joint stillness (rad or m), its duration (s), the lag
#: of the measuring system (s) and the largest distance of a reading from the median (m).
DEFAULT_STILL = 1e-4
DEFAULT_MIN_STILL = 1.0
DEFAULT_LAG = 0.0
DEFAULT_MAX_SPREAD = 1e-3

#: The reading types ``scrpe capture`` takes (from a bag or live).
MEASURED_TYPES = (POINT_STAMPED, POSE_STAMPED)

NO_MEASUREMENT = 'no measurement in the interval'
NOT_STILL = 'measurements not still'
TOO_SHORT = 'too short'


def measured_type(types, topic: str, where: str = '') -> str:
    """Check a measured topic's types (one of :data:`MEASURED_TYPES`); return it."""
    types = sorted(set(types))
    if len(types) != 1 or types[0] not in MEASURED_TYPES:
        raise ValueError(f'{where}topic {topic} has type {", ".join(types)}, expected '
                         f'{POINT_STAMPED} or {POSE_STAMPED}')
    return types[0]


def decode_reading(message, msgtype: str):
    """(stamp ns, point, quaternion xyzw or None) of a PointStamped or PoseStamped."""
    stamp = message.header.stamp
    stamp_ns = stamp.sec * 10**9 + stamp.nanosec
    if msgtype == POINT_STAMPED:
        p = message.point
        return stamp_ns, (p.x, p.y, p.z), None
    p, q = message.pose.position, message.pose.orientation
    return stamp_ns, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)


@dataclass
class StillSegment:
    """A run of still joint states: first and last stamp (ns), mean joints (SI)."""

    start_ns: int
    end_ns: int
    q: np.ndarray
    samples: int


class StillDetector:
    """
    Still segments of a stream of joint vectors: every joint within ``still`` for ``min_still`` s.

    Fed in stamp order (an earlier stamp counts as the latest one). A run grows while
    max - min of every joint stays within ``still``; the sample that breaks it closes
    the run, which is a segment if it lasted ``min_still`` s. A new run starts at that
    sample, together with the end of a run too short to be a segment that is still
    within ``still`` of it (so a run is not cut short by where the last one began).
    A run that ends after half of ``min_still`` or more but before ``min_still`` looks
    like a hold cut short: its first stamp is kept in :attr:`short_runs`.
    """

    def __init__(self, still: float, min_still: float):
        if not still > 0 or not math.isfinite(still):
            raise ValueError(f'still threshold must be positive (rad or m), got {still}')
        if not min_still > 0 or not math.isfinite(min_still):
            raise ValueError(f'minimum still time must be positive (s), got {min_still}')
        self.still = float(still)
        self.min_still_ns = int(round(min_still * 1e9))
        self._stamps: List[int] = []
        self._rows: List[np.ndarray] = []
        self._low = self._high = None
        self.short_runs: List[int] = []

    def add(self, stamp_ns: int, q: np.ndarray) -> Optional[StillSegment]:
        """Add one joint vector (SI); return the segment it closes, if any."""
        q = np.asarray(q, dtype=float)
        if self._stamps:
            stamp_ns = max(int(stamp_ns), self._stamps[-1])
            low, high = np.minimum(self._low, q), np.maximum(self._high, q)
            if np.all(high - low <= self.still):
                self._stamps.append(int(stamp_ns))
                self._rows.append(q)
                self._low, self._high = low, high
                return None
        segment = self._segment()
        keep = 0 if segment is not None else self._compatible_tail(q)
        if segment is None:
            self._count_short(len(self._stamps) - keep)
        self._stamps = self._stamps[len(self._stamps) - keep:] + [int(stamp_ns)]
        self._rows = self._rows[len(self._rows) - keep:] + [q]
        rows = np.array(self._rows)
        self._low, self._high = rows.min(axis=0), rows.max(axis=0)
        return segment

    def finish(self) -> Optional[StillSegment]:
        """Close the current run (the end of the data); return it if it is a segment."""
        segment = self._segment()
        if segment is None:
            self._count_short(len(self._stamps))
        self._stamps, self._rows = [], []
        return segment

    @property
    def run_start_ns(self) -> Optional[int]:
        """Return the first stamp of the current run (None before any sample)."""
        return self._stamps[0] if self._stamps else None

    def _count_short(self, dropped: int) -> None:
        """Count the run's first ``dropped`` samples if they were still for long enough."""
        if dropped and 2 * (self._stamps[dropped - 1] - self._stamps[0]) >= self.min_still_ns:
            self.short_runs.append(self._stamps[0])

    def _compatible_tail(self, q: np.ndarray) -> int:
        low, high = q.copy(), q.copy()
        keep = 0
        for row in reversed(self._rows):
            low, high = np.minimum(low, row), np.maximum(high, row)
            if not np.all(high - low <= self.still):
                break
            keep += 1
        return keep

    def _segment(self) -> Optional[StillSegment]:
        if not self._stamps or self._stamps[-1] - self._stamps[0] < self.min_still_ns:
            return None
        return StillSegment(self._stamps[0], self._stamps[-1],
                            np.mean(np.array(self._rows), axis=0), len(self._rows))


@dataclass
class CaptureResult:
    """What a capture found: the rows, the still segments, what was skipped and why."""

    measurements: Optional[Measurements]
    segments: int
    skipped: Counter = field(default_factory=Counter)
    bad_joint_states: int = 0
    bad_measurements: int = 0

    @property
    def rows(self) -> int:
        return 0 if self.measurements is None else self.measurements.count

    def summary_line(self) -> str:
        """``N rows from M still segments (K skipped: n reason, ...)``."""
        total = sum(self.skipped.values())
        reasons = ', '.join(f'{n} {reason}' for reason, n in sorted(self.skipped.items()))
        skipped = f'{total} skipped' + (f': {reasons}' if reasons else '')
        return f'{self.rows} rows from {self.segments} still segments ({skipped})'

    def checked_measurements(self) -> Measurements:
        """Return the rows; zero rows is a ValueError that gives the summary."""
        if self.measurements is None:
            raise ValueError(f'{self.summary_line()}; nothing written')
        return self.measurements


class CaptureSession:
    """
    Still segments of joint states, each with the mean measurement over its interval.

    ``joint_names``: the robot's joints (its file order, which the rows keep); ``still``
    (rad or m), ``min_still`` (s), ``lag`` (s, the measuring system's stamps minus the
    robot's) and ``max_spread`` (m) as in the module docstring. ``source`` names the
    joint-state input in messages. With ``max_rows``, segments after that many rows
    are left out (a live capture of ``--count`` rows).
    """

    def __init__(self, joint_names: Sequence[str], still: float = DEFAULT_STILL,
                 min_still: float = DEFAULT_MIN_STILL, lag: float = DEFAULT_LAG,
                 max_spread: float = DEFAULT_MAX_SPREAD, source: str = 'the joint states',
                 max_rows: Optional[int] = None):
        if not math.isfinite(lag):
            raise ValueError(f'lag must be finite (s), got {lag}')
        if not max_spread > 0 or not math.isfinite(max_spread):
            raise ValueError(f'maximum spread must be positive (m), got {max_spread}')
        if max_rows is not None and max_rows < 1:
            raise ValueError(f'row count (--count) must be at least 1, got {max_rows}')
        # The node's merge rule, without its age limit: a still segment is judged on
        # the merged states' stamps anyway.
        self.merger = JointMerger(joint_names, max_joint_age=None)
        self.detector = StillDetector(still, min_still)
        self.lag_ns = int(round(lag * 1e9))
        self.max_spread = float(max_spread)
        self.source = source
        self.max_rows = max_rows
        self.orientation: Optional[bool] = None
        self._pending: List[StillSegment] = []
        self._stamps: List[int] = []
        self._positions: List[np.ndarray] = []
        self._rotations: List[np.ndarray] = []
        self._rows: List[Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]] = []
        self._rows_end_ns = 0
        # None before the first sample, then whether any had a stamp other than zero.
        self._stamped_joints: Optional[bool] = None
        self._stamped_readings: Optional[bool] = None
        self.segments = 0
        self.skipped: Counter = Counter()
        self.bad_joint_states = 0
        self.bad_measurements = 0

    @property
    def rows(self) -> int:
        return len(self._rows)

    @property
    def full(self) -> bool:
        """Say whether ``max_rows`` rows are there."""
        return self.max_rows is not None and self.rows >= self.max_rows

    def add_joint_state(self, stamp_ns: int, names: Sequence[str],
                        positions: Sequence[float]) -> None:
        """One JointState's header stamp (ns), names and positions (SI)."""
        try:
            values = self.merger.merge(names, positions, stamp_ns)
        except BadJointState:
            self.bad_joint_states += 1
            return
        except SkippedJointState as skipped:
            if skipped.reason == INCOMPLETE:
                self._stamped_joints = bool(self._stamped_joints) or stamp_ns != 0
            return
        self._stamped_joints = bool(self._stamped_joints) or stamp_ns != 0
        segment = self.detector.add(stamp_ns, np.array(values))
        if segment is not None:
            self._pending.append(segment)

    def add_measurement(self, stamp_ns: int, position: Sequence[float],
                        quaternion: Optional[Sequence[float]] = None) -> None:
        """One reading: header stamp (ns), point (m) and, for poses, (qx, qy, qz, qw)."""
        position = np.asarray(position, dtype=float)
        if self.orientation is None:
            self.orientation = quaternion is not None
        if (quaternion is not None) != self.orientation:
            raise ValueError('measurements mix points and poses')
        if not np.all(np.isfinite(position)):
            self.bad_measurements += 1
            return
        if quaternion is not None:
            quaternion = np.asarray(quaternion, dtype=float)
            norm = float(np.linalg.norm(quaternion))
            if not math.isfinite(norm) or abs(norm - 1.0) > 1e-3:
                self.bad_measurements += 1
                return
            self._rotations.append(quaternion_to_rotation(quaternion / norm))
        self._stamped_readings = bool(self._stamped_readings) or stamp_ns != 0
        self._stamps.append(int(stamp_ns))
        self._positions.append(position)

    def evaluate_ready(self) -> int:
        """
        Turn the closed segments whose interval the readings have passed into rows.

        For live data: a segment is ready once a reading is stamped after its shifted
        interval. Readings no future segment can use are dropped. Returns the row count.
        """
        if self._pending and self._stamps:
            latest = max(self._stamps)
            ready = [s for s in self._pending if latest > s.end_ns + self.lag_ns]
            if ready:
                self._evaluate(ready)
                self._pending = [s for s in self._pending if latest <= s.end_ns + self.lag_ns]
        self._drop_old_readings()
        return self.rows

    def finish(self) -> CaptureResult:
        """
        Close the last run and evaluate every segment with the readings there are.

        A robot joint that no joint state named is a ValueError.
        """
        if not self.merger.complete:
            raise ValueError(f'robot joint {", ".join(self.merger.missing)} never seen '
                             f'on {self.source}')
        for what, stamped in (('joint states', self._stamped_joints),
                              ('measurements', self._stamped_readings)):
            if stamped is False:
                raise ValueError(f'the {what} carry no header stamps (all zero); the '
                                 'segments and their readings are matched by stamp')
        if not self.full:
            segment = self.detector.finish()
            if segment is not None:
                self._pending.append(segment)
        self._evaluate(self._pending)
        self._pending = []
        # Once full, the runs after the last row's segment were never looked at.
        short = sum(1 for start in self.detector.short_runs
                    if not self.full or start < self._rows_end_ns)
        if short:
            self.skipped[TOO_SHORT] = short
        data = None
        if self._rows:
            q, position, rotation = zip(*self._rows)
            data = Measurements(q=np.array(q), position=np.array(position),
                                rotation=np.array(rotation) if self.orientation else None)
        return CaptureResult(data, self.segments + short,
                             Counter(self.skipped),
                             self.bad_joint_states, self.bad_measurements)

    def _evaluate(self, segments: Sequence[StillSegment]) -> None:
        if not segments:
            return
        stamps = np.array(self._stamps, dtype=np.int64)
        positions = np.array(self._positions).reshape(-1, 3)
        rotations = np.array(self._rotations).reshape(-1, 3, 3)
        for segment in sorted(segments, key=lambda s: s.start_ns):
            if self.full:
                return
            self.segments += 1
            inside = np.flatnonzero((stamps >= segment.start_ns + self.lag_ns)
                                    & (stamps <= segment.end_ns + self.lag_ns))
            if inside.size == 0:
                self.skipped[NO_MEASUREMENT] += 1
                continue
            points = positions[inside]
            spread = np.linalg.norm(points - np.median(points, axis=0), axis=1).max()
            if spread > self.max_spread:
                self.skipped[NOT_STILL] += 1
                continue
            rotation = orthonormalize(rotations[inside].mean(axis=0)) \
                if self.orientation else None
            self._rows.append((segment.q, points.mean(axis=0), rotation))
            self._rows_end_ns = segment.end_ns

    def _drop_old_readings(self) -> None:
        starts = [s.start_ns for s in self._pending]
        if self.detector.run_start_ns is not None:
            starts.append(self.detector.run_start_ns)
        if not starts or not self._stamps:
            return
        keep = [k for k, t in enumerate(self._stamps) if t >= min(starts) + self.lag_ns]
        if len(keep) < len(self._stamps):
            self._stamps = [self._stamps[k] for k in keep]
            self._positions = [self._positions[k] for k in keep]
            if self.orientation:
                self._rotations = [self._rotations[k] for k in keep]

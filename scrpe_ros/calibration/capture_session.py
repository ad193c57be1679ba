# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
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
  median: the lag is wrong, or the measuring system saw something move), or when their
  orientations are not (one further than ``max_angle_spread`` rad from their mean: a
  body whose markers are matched two ways flips); so is a run that was still for at
  least half of ``min_still`` but not all of it (too short).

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
from ..model.rotations import orthonormalize, quaternion_to_rotation, rotation_log

#: Defaults of ``scrpe capture``: joint stillness (rad or m), its duration (s), the lag
#: of the measuring system (s) and the largest distance of a reading from the median (m).
DEFAULT_STILL = 1e-4
DEFAULT_MIN_STILL = 1.0
DEFAULT_LAG = 0.0
DEFAULT_MAX_SPREAD = 1e-3
#: ... and the largest angle of a reading's orientation from their mean (rad).
DEFAULT_MAX_ANGLE_SPREAD = 1e-2
#: The longest time (s) a stamp difference can be: int64 nanoseconds (292 years).
MAX_SECONDS = (2**63 - 1) / 1e9

#: The reading types ``scrpe capture`` takes (from a bag or live).
MEASURED_TYPES = (POINT_STAMPED, POSE_STAMPED)

NO_MEASUREMENT = 'no measurement in the interval'
NOT_STILL = 'measurements not still'
ORIENTATIONS_NOT_STILL = 'orientations not still'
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

    Linear time and bounded memory: the samples of a run are kept only until it has
    lasted ``min_still`` (after that a break makes it a segment and nothing is cut
    from it, so its minimum, maximum, sum and count are enough), and a cut walks each
    kept sample once (:attr:`retained`).
    """

    #: Kept samples looked at together when the start of a run is cut.
    STEP = 64

    def __init__(self, still: float, min_still: float):
        if not still > 0 or not math.isfinite(still):
            raise ValueError(f'still threshold must be positive (rad or m), got {still}')
        if not 0 < min_still <= MAX_SECONDS:
            raise ValueError(f'minimum still time must be positive and at most '
                             f'{MAX_SECONDS:.3g} s (int64 ns stamps), got {min_still}')
        self.still = float(still)
        self.min_still_ns = int(round(min_still * 1e9))
        self.short_runs: List[int] = []
        self._clear()

    def _clear(self) -> None:
        """Forget the current run."""
        self._start_ns: Optional[int] = None
        self._end_ns = 0
        self._low = self._high = None
        # Until the run has lasted min_still its samples are kept, in two parts: the
        # front (an array, with each suffix's min and max, of which the samples from
        # _head on are in the run) and the back (lists, appended to).
        self._front = self._front_stamps = self._front_low = self._front_high = None
        self._head = 0
        self._back: List[np.ndarray] = []
        self._back_stamps: List[int] = []
        # min and max of the first _back_seen samples of the back.
        self._back_seen = 0
        self._back_low = self._back_high = None
        self._keeping = True
        # Once it has lasted min_still: count, a sample of it and the sum of the rest
        # minus that sample (small numbers, so the mean keeps its digits).
        self._count = 0
        self._reference = self._sum = None

    @property
    def retained(self) -> int:
        """Return how many samples are kept (those of a run shorter than min_still)."""
        front = 0 if self._front is None else len(self._front)
        return front + len(self._back)

    @property
    def run_start_ns(self) -> Optional[int]:
        """Return the first stamp of the current run (None before any sample)."""
        return self._start_ns

    def add(self, stamp_ns: int, q: np.ndarray) -> Optional[StillSegment]:
        """Add one joint vector (SI); return the segment it closes, if any."""
        q = np.asarray(q, dtype=float)
        stamp_ns = int(stamp_ns)
        segment = None
        if self._start_ns is not None:
            stamp_ns = max(stamp_ns, self._end_ns)
            low, high = np.minimum(self._low, q), np.maximum(self._high, q)
            if np.all(high - low <= self.still):
                self._low, self._high = low, high
                self._push(stamp_ns, q)
                return None
            segment = self._segment()
            if segment is not None:
                self._clear()
            else:
                self._cut(q)
        self._push(stamp_ns, q)
        return segment

    def finish(self) -> Optional[StillSegment]:
        """Close the current run (the end of the data); return it if it is a segment."""
        segment = self._segment()
        if segment is None and self._start_ns is not None:
            self._count_short(self._start_ns, self._end_ns)
        self._clear()
        return segment

    def _push(self, stamp_ns: int, q: np.ndarray) -> None:
        """Append a sample within ``still`` of the run (or the first of a run)."""
        if self._start_ns is None:
            self._start_ns = stamp_ns
            self._low, self._high = q, q
        self._end_ns = stamp_ns
        if not self._keeping:
            self._count += 1
            self._sum += q - self._reference
            return
        self._back.append(q)
        self._back_stamps.append(stamp_ns)
        if stamp_ns - self._start_ns >= self.min_still_ns:
            # From now on a break makes the run a segment: its samples are not needed.
            rows = np.array(self._back) if self._front is None else \
                np.concatenate([self._front[self._head:], self._back])
            self._reference = rows[0]
            self._sum = (rows - rows[0]).sum(axis=0)
            self._count = len(rows)
            self._front = self._front_stamps = self._front_low = self._front_high = None
            self._back, self._back_stamps = [], []
            self._keeping = False

    def _back_range(self):
        """Return the min and max of the back's samples (None for none)."""
        if self._back_seen < len(self._back):
            new = np.array(self._back[self._back_seen:])
            low, high = new.min(axis=0), new.max(axis=0)
            if self._back_seen:
                low = np.minimum(low, self._back_low)
                high = np.maximum(high, self._back_high)
            self._back_low, self._back_high = low, high
            self._back_seen = len(self._back)
        return (self._back_low, self._back_high) if self._back else (None, None)

    def _cut(self, q: np.ndarray) -> None:
        """Drop the run's first samples until the rest is within ``still`` of ``q``."""
        first, last_dropped = self._start_ns, None
        while True:
            if self._front is not None and self._head < len(self._front):
                low, high = self._back_range()
                low = q if low is None else np.minimum(low, q)
                high = q if high is None else np.maximum(high, q)
                stop = min(self._head + self.STEP, len(self._front))
                lows = np.minimum(self._front_low[self._head:stop], low)
                highs = np.maximum(self._front_high[self._head:stop], high)
                fits = np.all(highs - lows <= self.still, axis=1)
                if fits.any():
                    k = int(np.argmax(fits))
                    if k:
                        last_dropped = int(self._front_stamps[self._head + k - 1])
                    self._head += k
                    self._low, self._high = lows[k], highs[k]
                    self._start_ns = int(self._front_stamps[self._head])
                    break
                last_dropped = int(self._front_stamps[stop - 1])
                self._head = stop
            elif self._back:
                # The front is used up: the back becomes the front, with its suffixes'
                # min and max (each sample moves once).
                rows = np.array(self._back)
                self._front, self._front_stamps = rows, np.array(self._back_stamps)
                self._front_low = np.minimum.accumulate(rows[::-1], axis=0)[::-1]
                self._front_high = np.maximum.accumulate(rows[::-1], axis=0)[::-1]
                self._head = 0
                self._back, self._back_stamps = [], []
                self._back_seen = 0
            else:
                self._start_ns = None
                self._front = self._front_stamps = self._front_low = self._front_high = None
                self._head = 0
                break
        if last_dropped is not None:
            self._count_short(first, last_dropped)

    def _count_short(self, first_ns: int, last_ns: int) -> None:
        """Count a run's dropped samples (first to last) if they were still long enough."""
        if 2 * (last_ns - first_ns) >= self.min_still_ns:
            self.short_runs.append(first_ns)

    def _segment(self) -> Optional[StillSegment]:
        if self._start_ns is None or self._end_ns - self._start_ns < self.min_still_ns:
            return None
        return StillSegment(self._start_ns, self._end_ns,
                            self._reference + self._sum / self._count, self._count)


@dataclass
class CaptureResult:
    """What a capture found: the rows, the still segments, what was skipped and why."""

    measurements: Optional[Measurements]
    segments: int
    skipped: Counter = field(default_factory=Counter)
    bad_joint_states: int = 0
    bad_measurements: int = 0
    #: Why there are no rows, when the data say more than the counts (another clock).
    hint: str = ''
    #: Several measured topics: (topic, rows with its point) each.
    points: List[Tuple[str, int]] = field(default_factory=list)

    @property
    def rows(self) -> int:
        """Return the rows: postures (a marker body's measurements are its points)."""
        data = self.measurements
        if data is None:
            return 0
        return data.count if data.posture is None else int(data.posture.max()) + 1

    def summary_line(self) -> str:
        """``N rows from M still segments (K skipped: n reason, ...)``."""
        total = sum(self.skipped.values())
        reasons = ', '.join(f'{n} {reason}' for reason, n in sorted(self.skipped.items()))
        skipped = f'{total} skipped' + (f': {reasons}' if reasons else '')
        points = ''.join(f'; {topic} in {n}' for topic, n in self.points)
        return f'{self.rows} rows from {self.segments} still segments ({skipped}){points}'

    def checked_measurements(self) -> Measurements:
        """Return the rows; zero rows is a ValueError that gives the summary."""
        if self.measurements is None:
            hint = f': {self.hint}' if self.hint else ''
            raise ValueError(f'{self.summary_line()}; nothing written{hint}')
        return self.measurements


class CaptureSession:
    """
    Still segments of joint states, each with the mean measurement over its interval.

    ``joint_names``: the robot's joints (its file order, which the rows keep); ``still``
    (rad or m), ``min_still`` (s), ``lag`` (s, the measuring system's stamps minus the
    robot's), ``max_spread`` (m) and ``max_angle_spread`` (rad) as in the module
    docstring. ``source`` and ``measured`` name the joint-state and reading inputs in
    messages. With ``max_rows``, segments after that many rows are left out (a live
    capture of ``--count`` rows).
    """

    def __init__(self, joint_names: Sequence[str], still: float = DEFAULT_STILL,
                 min_still: float = DEFAULT_MIN_STILL, lag: float = DEFAULT_LAG,
                 max_spread: float = DEFAULT_MAX_SPREAD, source: str = 'the joint states',
                 max_rows: Optional[int] = None,
                 max_angle_spread: float = DEFAULT_MAX_ANGLE_SPREAD,
                 measured: str = 'the measured topic'):
        if not abs(lag) <= MAX_SECONDS:
            raise ValueError(f'lag must be finite and within +-{MAX_SECONDS:.3g} s (int64 '
                             f'ns stamps), got {lag}')
        if not max_spread > 0 or not math.isfinite(max_spread):
            raise ValueError(f'maximum spread must be positive (m), got {max_spread}')
        if not max_angle_spread > 0 or not math.isfinite(max_angle_spread):
            raise ValueError(f'maximum angle spread must be positive (rad), got '
                             f'{max_angle_spread}')
        if max_rows is not None and max_rows < 1:
            raise ValueError(f'row count (--count) must be at least 1, got {max_rows}')
        # The node's merge rule, without its age limit: a still segment is judged on
        # the merged states' stamps anyway.
        self.merger = JointMerger(joint_names, max_joint_age=None)
        self.detector = StillDetector(still, min_still)
        self.lag_ns = int(round(lag * 1e9))
        self.max_spread = float(max_spread)
        self.max_angle_spread = float(max_angle_spread)
        self.source = source
        self.measured = measured
        self.max_rows = max_rows
        self.orientation: Optional[bool] = None
        self._pending: List[StillSegment] = []
        self._stamps: List[int] = []
        self._positions: List[np.ndarray] = []
        self._rotations: List[np.ndarray] = []
        self._rows: List[Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]] = []
        #: Each segment's first stamp (ns) and the reason it was skipped, '' for a row
        #: (the segments of several measured topics are joined by it).
        self.outcomes: List[Tuple[int, str]] = []
        self._rows_end_ns = 0
        # None before the first sample, then whether any had a stamp other than zero.
        self._stamped_joints: Optional[bool] = None
        self._stamped_readings: Optional[bool] = None
        # First and last stamp of the usable joint states and readings (ns), how many
        # joint states the detector had, and the last reason a sample was skipped.
        self._joint_range: Optional[Tuple[int, int]] = None
        self._reading_range: Optional[Tuple[int, int]] = None
        self._joint_states = 0
        self._bad_joint_reason = self._bad_reading_reason = ''
        self.segments = 0
        self.skipped: Counter = Counter()
        self.bad_joint_states = 0
        self.bad_measurements = 0

    @property
    def rows(self) -> int:
        return len(self._rows)

    @property
    def retained_readings(self) -> int:
        """Return how many readings are kept (those a pending or future segment can use)."""
        return len(self._stamps)

    @property
    def full(self) -> bool:
        """Say whether ``max_rows`` rows are there."""
        return self.max_rows is not None and self.rows >= self.max_rows

    def add_joint_state(self, stamp_ns: int, names: Sequence[str],
                        positions: Sequence[float]) -> None:
        """One JointState's header stamp (ns), names and positions (SI)."""
        try:
            values = self.merger.merge(names, positions, stamp_ns)
        except BadJointState as bad:
            self.bad_joint_states += 1
            self._bad_joint_reason = str(bad)
            return
        except SkippedJointState as skipped:
            if skipped.reason == INCOMPLETE:
                self._stamped_joints = bool(self._stamped_joints) or stamp_ns != 0
            return
        self._stamped_joints = bool(self._stamped_joints) or stamp_ns != 0
        self._joint_range = _widen(self._joint_range, stamp_ns)
        self._joint_states += 1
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
            self._bad_reading_reason = 'non-finite position'
            return
        if quaternion is not None:
            quaternion = np.asarray(quaternion, dtype=float)
            norm = float(np.linalg.norm(quaternion))
            if not math.isfinite(norm) or abs(norm - 1.0) > 1e-3:
                self.bad_measurements += 1
                self._bad_reading_reason = 'quaternion not of unit norm' \
                    if math.isfinite(norm) else 'non-finite quaternion'
                return
            self._rotations.append(quaternion_to_rotation(quaternion / norm))
        self._stamped_readings = bool(self._stamped_readings) or stamp_ns != 0
        self._reading_range = _widen(self._reading_range, int(stamp_ns))
        self._stamps.append(int(stamp_ns))
        self._positions.append(position)

    def add_reading(self, channel: int, stamp_ns: int, position: Sequence[float],
                    quaternion: Optional[Sequence[float]] = None) -> None:
        """Take a reading of measured topic ``channel`` (0, the one): :meth:`add_measurement`."""
        self.add_measurement(stamp_ns, position, quaternion)

    def segment_rows(self) -> List[Tuple[int, np.ndarray, np.ndarray, Optional[np.ndarray]]]:
        """Return the rows as (segment's first stamp ns, joints, point, rotation or None)."""
        starts = [start for start, reason in self.outcomes if not reason]
        return [(start,) + row for start, row in zip(starts, self._rows)]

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

        A ValueError names what makes the capture impossible: a robot joint that no
        usable joint state named, no usable reading, no header stamps, joint states
        all of one stamp.
        """
        if not self.merger.complete:
            skipped = f' in a usable joint state ({self.bad_joint_states} skipped, the ' \
                f'last: {self._bad_joint_reason})' if self.bad_joint_states else ''
            raise ValueError(f'robot joint {", ".join(self.merger.missing)} never seen '
                             f'on {self.source}{skipped}')
        if self._reading_range is None and not self.full:
            skipped = f' ({self.bad_measurements} skipped, the last: ' \
                f'{self._bad_reading_reason})' if self.bad_measurements else ''
            raise ValueError(f'no usable reading on {self.measured}{skipped}')
        for what, stamped in (('joint states', self._stamped_joints),
                              ('measurements', self._stamped_readings)):
            if stamped is False:
                raise ValueError(f'the {what} carry no header stamps (all zero); the '
                                 'segments and their readings are matched by stamp')
        if self._joint_states > 1 and self._joint_range[0] == self._joint_range[1]:
            raise ValueError(f'the {self._joint_states} joint states all carry one header '
                             f'stamp ({_seconds(self._joint_range[0])} s): still segments '
                             'are timed by stamp')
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
                             self.bad_joint_states, self.bad_measurements,
                             hint='' if data is not None else self._clock_hint())

    def _clock_hint(self) -> str:
        """Say so when the joint states and the readings were stamped at other times."""
        joints, readings = self._joint_range, self._reading_range
        if joints is None or readings is None:
            return ''
        shifted = readings[0] - self.lag_ns, readings[1] - self.lag_ns
        if shifted[0] <= joints[1] and joints[0] <= shifted[1]:
            return ''
        lag = ' minus --lag' if self.lag_ns else ''
        return (f'the joint states are stamped {_seconds(joints[0])} to '
                f'{_seconds(joints[1])} s and the readings{lag} {_seconds(shifted[0])} to '
                f'{_seconds(shifted[1])} s, which do not overlap (another clock, or sim '
                'time?)')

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
            row, reason = self._row(positions[inside], rotations, inside)
            self.outcomes.append((segment.start_ns, reason))
            if reason:
                self.skipped[reason] += 1
                continue
            self._rows.append((segment.q,) + row)
            self._rows_end_ns = segment.end_ns

    def _row(self, points, rotations, inside):
        """Return ((mean point, rotation or None), '') of a hold's readings, or (None, why)."""
        if inside.size == 0:
            return None, NO_MEASUREMENT
        spread = np.linalg.norm(points - np.median(points, axis=0), axis=1).max()
        if spread > self.max_spread:
            return None, NOT_STILL
        rotation = None
        if self.orientation:
            rotation = orthonormalize(rotations[inside].mean(axis=0))
            # The angle of each reading from the mean: a flipping body (or a wrong
            # lag) gives a mean between orientations that no reading had.
            turns = rotation_log(np.swapaxes(rotation, -1, -2) @ rotations[inside])
            if np.linalg.norm(turns, axis=1).max() > self.max_angle_spread:
                return None, ORIENTATIONS_NOT_STILL
        return (points.mean(axis=0), rotation), ''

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


def _widen(interval: Optional[Tuple[int, int]], stamp_ns: int) -> Tuple[int, int]:
    """Return the interval (first, last) widened to ``stamp_ns``."""
    if interval is None:
        return stamp_ns, stamp_ns
    return min(interval[0], stamp_ns), max(interval[1], stamp_ns)


def _seconds(stamp_ns: int) -> str:
    """Return a stamp (ns) in seconds, to the millisecond."""
    return f'{stamp_ns / 1e9:.3f}'

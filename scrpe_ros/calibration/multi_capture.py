# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Several measured topics at once (``scrpe capture --measured T1 T2 ...``): a marker body.

Each topic is a point of one rigid body on the tool (a tracker's PointStamped, or a
PoseStamped's position). :class:`MultiCaptureSession` runs one
:class:`~scrpe_ros.calibration.capture_session.CaptureSession` per topic on the same
joint states (so the same still segments) and joins their rows by segment: a posture's
row holds each topic's point measured in its still interval (the mean of its readings,
with the one-topic rules: no reading, readings not still) or leaves that point empty,
and is a row when at least one point is there. The rows are the marker-body
measurements ``scrpe identify --point-columns x1 y1 z1 x2 y2 z2 ...`` reads
(:func:`~scrpe_ros.calibration.measurements.write_measurements`).
"""

from collections import Counter
from typing import Optional, Sequence

import numpy as np

from .capture_session import CaptureResult, CaptureSession, TOO_SHORT
from .measurements import Measurements


class MultiCaptureSession:
    """
    One capture session per measured topic, rows joined by still segment.

    ``measured``: the topics (two or more, each once); the other options are those of
    :class:`~scrpe_ros.calibration.capture_session.CaptureSession`. With ``max_rows``,
    the rows after that many are left out.
    """

    def __init__(self, joint_names: Sequence[str], measured: Sequence[str],
                 max_rows: Optional[int] = None, **options):
        twice = sorted({t for t in measured if list(measured).count(t) > 1})
        if twice:
            raise ValueError(f'--measured names topic {twice[0]} twice')
        if max_rows is not None and max_rows < 1:
            raise ValueError(f'row count (--count) must be at least 1, got {max_rows}')
        self.measured = list(measured)
        self.max_rows = max_rows
        self.sessions = [CaptureSession(joint_names, measured=topic, **options)
                         for topic in measured]

    @property
    def rows(self) -> int:
        """Return how many segments have a point of at least one topic."""
        return len({start for session in self.sessions
                    for start, reason in session.outcomes if not reason})

    @property
    def full(self) -> bool:
        """Say whether ``max_rows`` rows are there."""
        return self.max_rows is not None and self.rows >= self.max_rows

    @property
    def bad_joint_states(self) -> int:
        return self.sessions[0].bad_joint_states

    @property
    def bad_measurements(self) -> int:
        return sum(session.bad_measurements for session in self.sessions)

    def add_joint_state(self, stamp_ns: int, names, positions) -> None:
        """One JointState, to every topic's session."""
        for session in self.sessions:
            session.add_joint_state(stamp_ns, names, positions)

    def add_reading(self, channel: int, stamp_ns: int, position, quaternion=None) -> None:
        """Take a reading of topic ``measured[channel]`` (its orientation is not kept)."""
        self.sessions[channel].add_measurement(stamp_ns, position, quaternion)

    def evaluate_ready(self) -> int:
        """Turn the segments the readings have passed into rows; return the row count."""
        for session in self.sessions:
            session.evaluate_ready()
        return self.rows

    def finish(self) -> CaptureResult:
        """
        Finish every topic's session and join the rows by segment.

        A topic without a usable reading is a ValueError naming it (as for one topic).
        """
        results = [session.finish() for session in self.sessions]
        k = len(self.sessions)
        joined = {}
        for j, session in enumerate(self.sessions):
            for start, q, point, _ in session.segment_rows():
                joined.setdefault(start, (q, np.full((k, 3), np.nan)))[1][j] = point
        starts = sorted(joined)[:self.max_rows]
        first = self.sessions[0]
        skipped = Counter(reason for start, reason in first.outcomes
                          if reason and start not in joined)
        if first.skipped[TOO_SHORT]:
            skipped[TOO_SHORT] = first.skipped[TOO_SHORT]
        data = None
        if starts:
            q = np.array([joined[start][0] for start in starts])
            points = np.array([joined[start][1] for start in starts])
            data = body_rows(q, points, self.measured)
        seen = [] if data is None else [int(np.sum(data.point == j)) for j in range(k)]
        return CaptureResult(data, results[0].segments, skipped, self.bad_joint_states,
                             self.bad_measurements,
                             hint='' if data is not None else results[0].hint,
                             points=list(zip(self.measured, seen)))


def body_rows(q: np.ndarray, points: np.ndarray, topics: Sequence[str]) -> Measurements:
    """Return a body's measurements: ``points`` (M, k, 3) m, NaN where not seen."""
    posture, point = np.nonzero(~np.isnan(points[:, :, 0]))
    names = tuple(f'x{j} y{j} z{j}' for j in range(1, len(topics) + 1))
    return Measurements(q=q[posture], position=points[posture, point], point=point,
                        posture=posture, point_names=names)

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The bag side of ``scrpe capture``: a recorded cell's joint states and readings, read.

Feeds a :class:`scrpe_ros.calibration.capture_session.CaptureSession` with the
JointStates of one topic and the geometry_msgs/msg/PointStamped or PoseStamped readings
of another, in header stamp order (a bag holds them in arrival order: they pass through
a window of :data:`REORDER` messages), and has it evaluate the segments as the readings
pass them, as live: memory does not grow with the bag. The damaged-bag rules are those
of ``scrpe bag`` (:func:`scrpe_ros.bag.processing.process_bag`).
"""

import heapq

import numpy as np

from .message_types import typestore
from .processing import account_damage, BagSummary, CHUNK, read_chunks
from .recovery import damage_of
from .series import Spool
from .storage import open_joint_state_bag, storage_of
from ..calibration.capture_session import decode_reading, measured_type
from ..correction.cdr import JointStateDecoder

#: Messages held to put them in header-stamp order. One that comes later than this
#: many messages after its place counts as stamped at the latest stamp (as live).
REORDER = 4 * CHUNK


class _StampOrder:
    """Joint states and readings to the session in stamp order, within a window."""

    def __init__(self, session, size: int):
        self.session, self.size = session, size
        self._heap, self._count = [], 0

    def put(self, stamp_ns: int, kind: int, sample) -> None:
        # The count keeps the bag's order among equal stamps (and never compares samples).
        heapq.heappush(self._heap, (stamp_ns, self._count, kind, sample))
        self._count += 1
        if len(self._heap) > self.size:
            self._give(heapq.heappop(self._heap))

    def flush(self) -> None:
        while self._heap:
            self._give(heapq.heappop(self._heap))

    def _give(self, item) -> None:
        _, _, kind, sample = item
        if kind == 0:
            self.session.add_joint_state(*sample)
        else:
            self.session.add_reading(kind - 1, *sample)


def capture_from_bag(path, session, measured_topic, joint_topic: str = '/joint_states',
                     allow_damaged: bool = False) -> BagSummary:
    """
    Feed ``session`` every joint state of ``joint_topic`` and reading of ``measured_topic``.

    ``measured_topic``: a topic, or a list of them for a
    :class:`~scrpe_ros.calibration.multi_capture.MultiCaptureSession` (reading j of
    topic j).

    Returns the bag's :class:`BagSummary` (storage, expected and lost messages). A
    missing or unreadable bag, a missing topic or one of another type is a ValueError;
    so is a damaged bag (fewer messages readable than its metadata lists, a storage
    error, messages that do not decode) unless ``allow_damaged``: then what was read is
    used and :attr:`BagSummary.damaged` says so.
    """
    decode = JointStateDecoder()
    ts = typestore()
    order = _StampOrder(session, REORDER)
    # Bag times of every message read: only a damaged bag needs them (lost_ranges).
    read_times = Spool(np.int64)
    with open_joint_state_bag(path, joint_topic, recover=True) as (reader,
                                                                   joint_connections):
        topics = reader.topics
        measured = [measured_topic] if isinstance(measured_topic, str) else measured_topic
        for topic in measured:
            if topic not in topics:
                names = ', '.join(sorted(topics))
                raise ValueError(f'{path}: no topic {topic} (topics: {names})')
        msgtypes = {topic: measured_type([c.msgtype for c in topics[topic].connections],
                                         topic, f'{path}: ') for topic in measured}
        connections = list(joint_connections) + [c for topic in measured
                                                 for c in topics[topic].connections]
        summary = BagSummary(output='', storage=storage_of(reader),
                             expected=sum(c.msgcount for c in connections))
        done = 0
        for chunk in read_chunks(reader.messages(connections), CHUNK, summary):
            read_times.append(np.array([time for _, time, _ in chunk], dtype=np.int64))
            done += len(chunk)
            for connection, _, raw in chunk:
                try:
                    if connection.topic == joint_topic:
                        sec, nanosec, names, positions = decode(raw)
                    else:
                        msgtype = msgtypes[connection.topic]
                        reading = decode_reading(ts.deserialize_cdr(raw, msgtype), msgtype)
                except Exception:  # noqa: B902 - whatever undecodable bytes raise
                    summary.skipped['undecodable'] += 1
                    continue
                if connection.topic == joint_topic:
                    stamp_ns = sec * 10**9 + nanosec
                    order.put(stamp_ns, 0, (stamp_ns, names, positions))
                else:
                    order.put(reading[0], 1 + measured.index(connection.topic), reading)
            session.evaluate_ready()
        summary.damage = '; '.join(d for d in (damage_of(reader), summary.damage) if d)
        account_damage(summary, reader, read_times, done)
        if summary.damaged and not allow_damaged:
            raise ValueError(f'{path}: {summary.damage_text()}; nothing written '
                             '(--allow-damaged writes what was read)')
    read_times.close()
    order.flush()
    return summary

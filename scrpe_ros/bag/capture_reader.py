"""
The bag side of ``scrpe capture``: a recorded cell's joint states and readings, read.

Feeds a :class:`scrpe_ros.calibration.capture_session.CaptureSession` with the JointStates of one
topic
(header stamps, in stamp order) and the geometry_msgs/msg/PointStamped or PoseStamped
readings of another; the damaged-bag rules are those of ``scrpe bag``
(:func:`scrpe_ros.bag.processing.process_bag`).
"""

from .message_types import typestore
from .processing import account_damage, BagSummary, CHUNK, read_chunks
from .recovery import damage_of
from .storage import open_joint_state_bag, storage_of
from ..calibration.capture_session import decode_reading, measured_type
from ..correction.cdr import JointStateDecoder


def capture_from_bag(path, session, measured_topic: str, joint_topic: str = '/joint_states',
                     allow_damaged: bool = False) -> BagSummary:
    """
    Feed ``session`` every joint state of ``joint_topic`` and reading of ``measured_topic``.

    Returns the bag's :class:`BagSummary` (storage, expected and lost messages). A
    missing or unreadable bag, a missing topic or one of another type is a ValueError;
    so is a damaged bag (fewer messages readable than its metadata lists, a storage
    error, messages that do not decode) unless ``allow_damaged``: then what was read is
    used and :attr:`BagSummary.damaged` says so.
    """
    decode = JointStateDecoder()
    ts = typestore()
    joint_states = []
    with open_joint_state_bag(path, joint_topic, recover=True) as (reader,
                                                                   joint_connections):
        topics = reader.topics
        if measured_topic not in topics:
            names = ', '.join(sorted(topics))
            raise ValueError(f'{path}: no topic {measured_topic} (topics: {names})')
        measured_connections = topics[measured_topic].connections
        msgtype = measured_type([c.msgtype for c in measured_connections], measured_topic,
                                f'{path}: ')
        connections = list(joint_connections) + list(measured_connections)
        summary = BagSummary(output='', storage=storage_of(reader),
                             expected=sum(c.msgcount for c in connections))
        read_times, done = [], 0
        for chunk in read_chunks(reader.messages(connections), CHUNK, summary):
            read_times.append([time for _, time, _ in chunk])
            done += len(chunk)
            for connection, _, raw in chunk:
                try:
                    if connection.topic == joint_topic:
                        sec, nanosec, names, positions = decode(raw)
                    else:
                        reading = decode_reading(ts.deserialize_cdr(raw, msgtype), msgtype)
                except Exception:  # noqa: B902 - whatever undecodable bytes raise
                    summary.skipped['undecodable'] += 1
                    continue
                if connection.topic == joint_topic:
                    joint_states.append((sec * 10**9 + nanosec, names, positions))
                else:
                    session.add_measurement(*reading)
        summary.damage = '; '.join(d for d in (damage_of(reader), summary.damage) if d)
        account_damage(summary, reader, read_times, done)
        if summary.damaged and not allow_damaged:
            raise ValueError(f'{path}: {summary.damage_text()}; nothing written '
                             '(--allow-damaged writes what was read)')
    joint_states.sort(key=lambda state: state[0])
    for stamp_ns, names, positions in joint_states:
        session.add_joint_state(stamp_ns, names, positions)
    return summary

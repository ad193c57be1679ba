# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""rosbag2 files (sqlite3 or mcap, through rosbags): open, and joint-state bags written."""

import contextlib
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Iterable, List, Optional, Sequence

import numpy as np
import yaml

from .message_types import header, typestore
from .writing import atomic_bag_writer, BagOptions
from ..correction.topics import JOINT_STATE


# --------------------------------------------------------------------------- bag files


def bag_files(path) -> List[str]:
    """Return the storage files a bag directory's metadata.yaml lists, in order."""
    with open(Path(path) / 'metadata.yaml', encoding='utf-8') as stream:
        return list(yaml.safe_load(stream)['rosbag2_bagfile_information']
                    ['relative_file_paths'])


def storage_of(reader) -> str:
    """'sqlite3' or 'mcap': the storage of an open rosbags Reader."""
    from rosbags.rosbag2.storage_mcap import McapReader
    storage = reader.storage
    parts = getattr(storage, 'storages', None) or [storage]
    return 'mcap' if isinstance(parts[0], McapReader) else 'sqlite3'


@contextlib.contextmanager
def open_joint_state_bag(path, topic: str = '/joint_states', recover: bool = False):
    """
    Open a bag and check ``topic`` holds JointStates: yields (reader, connections).

    Raises ValueError with a one-line reason for a missing path, something that is not
    a rosbag2 bag, a missing topic or a topic of another type. A directory without
    metadata.yaml that holds one storage file (a recording that never closed) is read
    from that file. With ``recover``, a truncated mcap file and a split bag with parts
    missing are read as far as they go, and :func:`~scrpe_ros.bag.recovery.damage_of`
    the reader says what could not be read.
    """
    from rosbags.rosbag2 import Reader
    from .recovery import directory_reader, mcap_reader
    path = Path(path)
    if not path.exists():
        raise ValueError(f'{path}: no such bag')
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        files = [name for name in sorted(path.iterdir()) if name.suffix in ('.mcap', '.db3')]
        if len(files) == 1:
            path = files[0]
        else:
            raise ValueError(f'{path}: not a rosbag2 bag: no metadata.yaml in it (scrpe '
                             'bag reads a bag folder as ros2 bag record writes it: '
                             'metadata.yaml and .db3 or .mcap files, or a folder of one '
                             'storage file)')
    try:
        reader = Reader(path)
        if recover and path.is_dir():
            reader.storage = directory_reader(path)
        elif recover and path.suffix == '.mcap':
            reader.storage = mcap_reader(path)
        reader.open()
    except Exception as exc:  # rosbags, sqlite3 and mcap raise many different types
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f'{path}: not a readable rosbag2 bag ({reason})') from None
    try:
        topics = reader.topics
        if topic not in topics:
            names = ', '.join(sorted(topics)) or 'none'
            raise ValueError(f'{path}: no topic {topic} (topics: {names})')
        types = sorted({c.msgtype for c in topics[topic].connections})
        if types != [JOINT_STATE]:
            raise ValueError(f'{path}: topic {topic} has type {", ".join(types)}, '
                             f'expected {JOINT_STATE}')
        yield reader, topics[topic].connections
    finally:
        reader.close()


@dataclass
class JointStateSample:
    """One JointState to write into a bag (bag time defaults to the header stamp)."""

    stamp_ns: int
    names: Sequence[str]
    positions: Sequence[float]
    bag_time_ns: Optional[int] = None
    velocities: Sequence[float] = ()


def joint_state_cdr(sample: JointStateSample, frame_id: str = '') -> bytes:
    """Serialise one sample as a sensor_msgs/msg/JointState (CDR bytes)."""
    ts = typestore()
    sec, nanosec = divmod(int(sample.stamp_ns), 10**9)
    message = ts.types[JOINT_STATE](
        header=header(ts, sec, nanosec, frame_id), name=list(sample.names),
        position=np.asarray(sample.positions, dtype=np.float64),
        velocity=np.asarray(sample.velocities, dtype=np.float64),
        effort=np.zeros(0))
    return bytes(ts.serialize_cdr(message, JOINT_STATE))


def write_joint_state_bag(path, samples: Iterable[JointStateSample],
                          topic: str = '/joint_states', storage: str = 'sqlite3',
                          options: Optional[BagOptions] = None) -> int:
    """Write JointStates to a new rosbag2 (atomically); returns the message count."""
    count = 0
    with atomic_bag_writer(path, storage, options=options) as writer:
        connection = writer.add_connection(topic, JOINT_STATE, typestore=typestore())
        for sample in samples:
            time = sample.stamp_ns if sample.bag_time_ns is None else sample.bag_time_ns
            writer.write(connection, int(time), joint_state_cdr(sample))
            count += 1
    return count


def synthetic_joint_states(joint_names: Sequence[str], count: int, rate_hz: float = 100.0,
                           start_ns: int = 1_700_000_000 * 10**9, amplitude: float = 1.0,
                           extra_joints: Sequence[str] = ('gripper_finger_joint',),
                           shuffle: bool = True, bad_every: int = 0,
                           seed: int = 0) -> List[JointStateSample]:
    """
    Make a recorded-style joint trajectory: smooth sinusoids, like a driver publishes.

    Names come in a shuffled order with ``extra_joints`` mixed in (fixed per message,
    varying between messages when ``shuffle``); bag times lag the stamps by a little
    jitter. With ``bad_every`` = k > 0, every k-th message is bad, cycling through a
    missing joint, a NaN position and unequal name/position lengths.
    """
    rng = np.random.default_rng(seed)
    names = list(joint_names) + list(extra_joints)
    n = len(joint_names)
    phases = rng.uniform(0, 2 * np.pi, len(names))
    freqs = rng.uniform(0.1, 0.5, len(names))
    period_ns = int(round(1e9 / rate_hz))
    samples = []
    for k in range(count):
        stamp = start_ns + k * period_ns
        t = k / rate_hz
        values = amplitude * np.sin(2 * np.pi * freqs * t + phases)
        order = rng.permutation(len(names)) if shuffle else np.arange(len(names))
        sample_names = [names[i] for i in order]
        positions = [float(values[i]) for i in order]
        if bad_every and k % bad_every == bad_every - 1:
            kind = (k // bad_every) % 3
            if kind == 0:
                victim = sample_names.index(joint_names[k % n])
                del sample_names[victim], positions[victim]
            elif kind == 1:
                positions[sample_names.index(joint_names[k % n])] = math.nan
            else:
                positions = positions[:-1]
        samples.append(JointStateSample(stamp, sample_names, positions,
                                        stamp + int(rng.integers(50_000, 400_000))))
    return samples

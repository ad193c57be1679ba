"""
Offline processing of recorded joint states: rosbag2 in, the node's topics out.

No rclpy here: bags are read and written with ``rosbags`` (sqlite3 or mcap storage,
found from the bag itself). The numbers come from the same place as the live node's:
:class:`~scrpe_ros.correction.PoseCorrector` (``joint_vector`` to match each message,
``correct_batch`` to evaluate a chunk of them) on the model from
:func:`scrpe_ros.pipeline.compiled_model`.

Speed comes from doing per chunk what a straightforward script does per message:

- input: :class:`JointStateDecoder` reads only the stamp, names and positions;
- output: each output type is a stamp, a prefix that never changes (frame_id, layout)
  and a tail of float64 values, so one template serialised by rosbags plus a NumPy
  record array gives the bytes of thousands of messages at once
  (:class:`FixedLayoutEncoder`);
- writing: :func:`write_many` stores a chunk with one call per storage.

Each shortcut is checked against rosbags' own serialiser, deserialiser and Writer in
the tests (test/test_bag.py).
"""

from collections import Counter
import contextlib
from dataclasses import dataclass, field
import itertools
import math
import os
from pathlib import Path
import shutil
import struct
import sys
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from .correction import BadJointState, MAGNITUDE_LABELS, PoseCorrector
from .files import atomic_open

JOINT_STATE = 'sensor_msgs/msg/JointState'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
FLOAT64_MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'

#: The node's output topics (relative to its name) and their types, in writing order.
OUTPUT_TOPICS = (
    ('corrected_pose', POSE_STAMPED),
    ('nominal_pose', POSE_STAMPED),
    ('pose_error', TWIST_STAMPED),
    ('error_magnitude', FLOAT64_MULTI_ARRAY),
)

#: Storage names as rosbag2 writes them in metadata.yaml.
STORAGES = ('sqlite3', 'mcap')

#: Joint states per chunk: one vectorised evaluation and one encoding per chunk.
CHUNK = 4096

#: The definitions (ROS 2 Jazzy) of the types read and written here. A typestore of
#: just these builds in a tenth of the time of the whole Jazzy store, with the same
#: message definitions and type hashes (checked in the tests).
MESSAGE_DEFINITIONS = {
    'builtin_interfaces/msg/Time': 'int32 sec\nuint32 nanosec\n',
    'std_msgs/msg/Header': 'builtin_interfaces/Time stamp\nstring frame_id\n',
    JOINT_STATE: 'std_msgs/Header header\nstring[] name\nfloat64[] position\n'
                 'float64[] velocity\nfloat64[] effort\n',
    'geometry_msgs/msg/Point': 'float64 x\nfloat64 y\nfloat64 z\n',
    'geometry_msgs/msg/Quaternion': 'float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n',
    'geometry_msgs/msg/Pose': 'Point position\nQuaternion orientation\n',
    POSE_STAMPED: 'std_msgs/Header header\nPose pose\n',
    'geometry_msgs/msg/Vector3': 'float64 x\nfloat64 y\nfloat64 z\n',
    'geometry_msgs/msg/Twist': 'Vector3 linear\nVector3 angular\n',
    TWIST_STAMPED: 'std_msgs/Header header\nTwist twist\n',
    'std_msgs/msg/MultiArrayDimension': 'string label\nuint32 size\nuint32 stride\n',
    'std_msgs/msg/MultiArrayLayout': 'MultiArrayDimension[] dim\nuint32 data_offset\n',
    FLOAT64_MULTI_ARRAY: 'MultiArrayLayout layout\nfloat64[] data\n',
}

_TYPESTORE = None


def typestore():
    """Return a rosbags typestore of :data:`MESSAGE_DEFINITIONS` (built once)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import get_typestore, get_types_from_msg, Stores
        store = get_typestore(Stores.EMPTY)
        types = {}
        for name, text in MESSAGE_DEFINITIONS.items():
            types.update(get_types_from_msg(text, name))
        store.register(types)
        _TYPESTORE = store
    return _TYPESTORE


def full_typestore():
    """Return the whole ROS 2 Jazzy typestore of rosbags (for reading any bag)."""
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def output_topics(node_name: str = 'scrpe_node') -> List[Tuple[str, str]]:
    """List (topic, type) of what the node named ``node_name`` publishes."""
    return [(f'/{node_name}/{name}', msgtype) for name, msgtype in OUTPUT_TOPICS]


def magnitude_layout_fields() -> Tuple[List[Tuple[str, int, int]], int]:
    """
    Return the node's error-magnitude layout as ([(label, size, stride)], data_offset).

    Taken from :func:`scrpe_ros.ros_messages.magnitude_layout`, the one definition the
    node publishes, so the bag's messages carry the same layout byte for byte.
    """
    from .ros_messages import magnitude_layout
    layout = magnitude_layout()
    return [(d.label, d.size, d.stride) for d in layout.dim], layout.data_offset


# --------------------------------------------------------------------------- encoding

def _header(ts, sec: int, nanosec: int, frame_id: str):
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def template_message(msgtype: str, frame_id: str, sec: int, nanosec: int,
                     values: Sequence[float]):
    """
    Build a rosbags message of an output type with the given stamp and values.

    ``values``: PoseStamped (x, y, z, qx, qy, qz, qw), TwistStamped (linear xyz,
    angular xyz), Float64MultiArray the two magnitudes (no header, no frame).
    """
    ts = typestore()
    t = ts.types
    v = [float(x) for x in values]
    if msgtype == POSE_STAMPED:
        return t[POSE_STAMPED](
            header=_header(ts, sec, nanosec, frame_id),
            pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=v[0], y=v[1], z=v[2]),
                orientation=t['geometry_msgs/msg/Quaternion'](x=v[3], y=v[4], z=v[5],
                                                              w=v[6])))
    if msgtype == TWIST_STAMPED:
        Vector3 = t['geometry_msgs/msg/Vector3']
        return t[TWIST_STAMPED](
            header=_header(ts, sec, nanosec, frame_id),
            twist=t['geometry_msgs/msg/Twist'](linear=Vector3(x=v[0], y=v[1], z=v[2]),
                                               angular=Vector3(x=v[3], y=v[4], z=v[5])))
    if msgtype == FLOAT64_MULTI_ARRAY:
        dims, offset = magnitude_layout_fields()
        Dimension = t['std_msgs/msg/MultiArrayDimension']
        layout = t['std_msgs/msg/MultiArrayLayout'](
            dim=[Dimension(label=label, size=size, stride=stride)
                 for label, size, stride in dims], data_offset=offset)
        return t[FLOAT64_MULTI_ARRAY](layout=layout, data=np.array(v, dtype=np.float64))
    raise ValueError(f'no fixed layout for {msgtype}')


#: Number of float64 values at the end of each output type.
TAIL_VALUES = {POSE_STAMPED: 7, TWIST_STAMPED: 6, FLOAT64_MULTI_ARRAY: 2}


class FixedLayoutEncoder:
    """
    CDR bytes of many messages of one type that differ only in stamp and values.

    The bytes of such a message are: 4-byte encapsulation, (for stamped types) sec
    int32 and nanosec uint32, a prefix that is the same for every message (frame_id,
    padding, layout), then ``count`` little-endian float64 values. The template is
    serialised once by rosbags; :meth:`encode` fills a record array.
    """

    def __init__(self, msgtype: str, frame_id: str = 'base_link'):
        ts = typestore()
        self.msgtype = msgtype
        self.count = TAIL_VALUES[msgtype]
        self.stamped = msgtype != FLOAT64_MULTI_ARRAY
        probe_values = [1.0 + k / 8 for k in range(self.count)]
        raw = bytes(ts.serialize_cdr(template_message(msgtype, frame_id, 12345, 678,
                                                      probe_values), msgtype))
        if raw[:2] != b'\x00\x01':
            raise ValueError('expected little-endian CDR from the typestore')
        self.size = len(raw)
        tail = self.size - 8 * self.count
        self.template = np.frombuffer(raw, dtype=np.uint8).copy()
        if self.stamped:
            self.dtype = np.dtype({'names': ['sec', 'nanosec', 'values'],
                                   'formats': ['<i4', '<u4', ('<f8', (self.count,))],
                                   'offsets': [4, 8, tail], 'itemsize': self.size})
        else:
            self.dtype = np.dtype({'names': ['values'],
                                   'formats': [('<f8', (self.count,))],
                                   'offsets': [tail], 'itemsize': self.size})
        check = self.encode(np.array([12345]), np.array([678]), np.array([probe_values]))
        if check[0] != raw:
            raise ValueError(f'{msgtype} does not have a fixed layout')

    def encode(self, sec: np.ndarray, nanosec: np.ndarray, values: np.ndarray) -> list:
        """Serialise messages (list of bytes) for stamps (M,), (M,) and values (M, count)."""
        m = len(values)
        buffer = np.empty((m, self.size), dtype=np.uint8)
        buffer[:] = self.template
        records = buffer.view(self.dtype).reshape(m)
        if self.stamped:
            records['sec'] = sec
            records['nanosec'] = nanosec
        records['values'] = values
        blob = buffer.tobytes()
        n = self.size
        return [blob[k:k + n] for k in range(0, m * n, n)]


# --------------------------------------------------------------------------- decoding

_STAMP_AND_FRAME = struct.Struct('<iII')
_UINT32 = struct.Struct('<I')


class JointStateDecoder:
    """
    Header stamp, names and positions of serialised JointStates, without the rest.

    A field reader for little-endian CDR that stops after ``position``; rosbags'
    ``deserialize_cdr`` builds the whole message (header, three arrays) and costs
    several times as much. Name blocks already seen are kept (a driver sends the same
    names every time, and equal bytes parse to equal names), so most messages cost
    one slice and one dictionary look-up before the positions. Big-endian data goes to
    rosbags. Malformed data raises ValueError.
    """

    #: Name blocks kept (a recorder has one; shuffled test data has more).
    MAX_BLOCKS = 1024

    def __init__(self):
        self._blocks: Dict[int, Dict[bytes, Tuple[str, ...]]] = {}
        self._kept = 0
        self._doubles: Dict[int, struct.Struct] = {}

    def __call__(self, raw) -> Tuple[int, int, Tuple[str, ...], Sequence[float]]:
        try:
            if raw[0] != 0 or raw[1] != 1:
                return self._rosbags(raw)
            sec, nanosec, frame_length = _STAMP_AND_FRAME.unpack_from(raw, 4)
            # CDR aligns relative to the end of the 4-byte encapsulation header.
            start = 16 + frame_length
            start += -start & 3
            names = None
            for length, blocks in self._blocks.items():
                names = blocks.get(raw[start:start + length])
                if names is not None:
                    end = start + length
                    break
            if names is None:
                names, end = self._read_names(raw, start)
            end += -end & 3
            (count,) = _UINT32.unpack_from(raw, end)
            end += 4
            if count:
                end += -(end - 4) & 7
            doubles = self._doubles.get(count)
            if doubles is None:
                doubles = self._doubles.setdefault(count, struct.Struct(f'<{count}d'))
            return sec, nanosec, names, doubles.unpack_from(raw, end)
        except (struct.error, IndexError, UnicodeDecodeError) as exc:
            raise ValueError(f'undecodable JointState ({exc})') from None

    def _read_names(self, raw, start: int):
        (count,) = _UINT32.unpack_from(raw, start)
        position = start + 4
        names = []
        for _ in range(count):
            position += -position & 3
            (length,) = _UINT32.unpack_from(raw, position)
            if length == 0 or position + 4 + length > len(raw):
                raise struct.error('string past the end of the message')
            names.append(bytes(raw[position + 4:position + 3 + length]).decode())
            position += 4 + length
        names = tuple(names)
        if self._kept < self.MAX_BLOCKS:
            block = bytes(raw[start:position])
            self._blocks.setdefault(len(block), {})[block] = names
            self._kept += 1
        return names, position

    @staticmethod
    def _rosbags(raw):
        try:
            message = typestore().deserialize_cdr(raw, JOINT_STATE)
        except Exception as exc:
            raise ValueError(f'undecodable JointState ({exc})') from None
        stamp = message.header.stamp
        return stamp.sec, stamp.nanosec, tuple(message.name), message.position


# --------------------------------------------------------------------------- bag files

def _storage_plugin(storage: str):
    from rosbags.rosbag2 import StoragePlugin
    if storage not in STORAGES:
        raise ValueError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
    return StoragePlugin.SQLITE3 if storage == 'sqlite3' else StoragePlugin.MCAP


@contextlib.contextmanager
def atomic_bag_writer(path, storage: str = 'sqlite3', extra_files: Sequence[str] = ()):
    """
    Open a rosbags Writer on a temporary sibling, renamed to ``path`` on success.

    On any exception the temporary directory is removed, so nothing that looks like a
    finished bag is left at ``path``. ``extra_files`` are temporary files written
    alongside (e.g. a CSV) that are renamed from ``<name>.tmp`` to ``<name>`` after the
    bag, or removed on failure.
    """
    from rosbags.rosbag2 import Writer
    path = Path(path)
    if path.exists():
        raise ValueError(f'{path}: already exists; not overwriting')
    if not path.parent.is_dir():
        raise ValueError(f'{path.parent}: no such directory')
    # The bag is built as <parent>/.<name>.<pid>.tmp/<name> so that its storage file
    # is already called <name>.db3 / <name>.mcap when the directory is moved in place.
    tmp = path.parent / f'.{path.name}.{os.getpid()}.tmp'
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    writer = Writer(tmp / path.name, version=9, storage_plugin=_storage_plugin(storage))
    try:
        writer.open()
        yield writer
        writer.close()
        if path.exists():
            raise ValueError(f'{path}: appeared while writing; not overwriting')
        os.rename(tmp / path.name, path)
        tmp.rmdir()
        for extra in extra_files:
            os.replace(extra + '.tmp', extra)
    except BaseException:
        with contextlib.suppress(Exception):
            writer.abort()
        shutil.rmtree(tmp, ignore_errors=True)
        for extra in extra_files:
            with contextlib.suppress(OSError):
                os.unlink(extra + '.tmp')
        raise


_SQLITE_INSERT = 'INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)'


def write_many(writer, connections: Sequence, times: Sequence[int],
               columns: Sequence[Sequence[bytes]]) -> None:
    """
    Write ``columns[k][i]`` on ``connections[k]`` at ``times[i]``, for i, then k.

    The result is what the same ``Writer.write`` calls produce, but without their
    per-message cost (a third of the run time of ``scrpe bag`` otherwise): for
    uncompressed sqlite3 one ``executemany`` of the statement rosbags' Sqlite3Writer
    executes per message; for uncompressed mcap the message records built as one
    array and written a chunk at a time, with the same chunk boundaries and index
    (the files are byte-identical, see the tests). Both keep the Writer's counts and
    time range as ``Writer.write`` does (rosbags 0.11.9, pinned in requirements.txt).
    Anything else goes through ``Writer.write``.
    """
    from rosbags.rosbag2 import CompressionMode
    from rosbags.rosbag2.storage_mcap import McapWriter
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
    if not len(times):
        return
    storage = writer.storage
    plain = writer.compression_mode == CompressionMode.NONE and \
        all(c in writer.connections for c in connections)
    if plain and isinstance(storage, Sqlite3Writer):
        per_topic = [zip(itertools.repeat(c.id), times, column)
                     for c, column in zip(connections, columns)]
        storage.cursor.executemany(_SQLITE_INSERT,
                                   itertools.chain.from_iterable(zip(*per_topic)))
    elif plain and isinstance(storage, McapWriter) and \
            all(len({len(d) for d in column}) == 1 for column in columns):
        _mcap_write_many(storage, connections, times, columns)
    else:
        write = writer.write
        for time, *row in zip(times, *columns):
            for connection, data in zip(connections, row):
                write(connection, time, data)
        return
    for connection in connections:
        writer.counts[connection.id] += len(times)
    writer.min_timestamp = min(writer.min_timestamp, min(times))
    writer.max_timestamp = max(writer.max_timestamp, max(times))


#: McapWriter closes a chunk after the write that takes it past this many bytes.
_MCAP_CHUNK_BYTES = 2**20


def _mcap_write_many(storage, connections, times, columns) -> None:
    """
    Append message records (op 0x05) as McapWriter.write does, a chunk at a time.

    The records are laid out in writing order in one array; each pass writes the
    records up to and including the one that takes the chunk past 1 MiB (where
    McapWriter closes it), and extends the chunk's message index the same way.
    """
    n, width = len(times), len(columns)
    fields, sizes = [], []
    for k, column in enumerate(columns):
        sizes.append(31 + len(column[0]))
        fields += [(f'op{k}', 'u1'), (f'length{k}', '<u8'), (f'channel{k}', '<u2'),
                   (f'sequence{k}', '<u4'), (f'log{k}', '<u8'), (f'publish{k}', '<u8'),
                   (f'data{k}', f'V{len(column[0])}')]
    records = np.zeros(n, dtype=np.dtype(fields))
    stamps = np.asarray(times, dtype=np.uint64)
    for k, (connection, column) in enumerate(zip(connections, columns)):
        records[f'op{k}'] = 0x05
        records[f'length{k}'] = sizes[k] - 9
        records[f'channel{k}'] = connection.id
        records[f'log{k}'] = stamps
        records[f'publish{k}'] = stamps
        records[f'data{k}'] = np.frombuffer(b''.join(column), dtype=f'V{len(column[0])}')
    blob = records.tobytes()
    ends = np.cumsum(np.tile(sizes, n))
    starts = ends - np.tile(sizes, n)
    flat_times = np.repeat(np.asarray(times, dtype=np.int64), width)
    kinds = np.tile(np.arange(width), n)
    total = n * width
    done = 0
    while done < total:
        chunk = storage.chunk
        here = chunk.bio.tell()
        origin = int(starts[done])
        crossing = int(np.searchsorted(ends, _MCAP_CHUNK_BYTES - here + origin, 'right'))
        stop = min(crossing + 1, total)
        chunk.bio.write(blob[origin:int(ends[stop - 1])])
        offsets = starts[done:stop] - origin + here
        part_times, part_kinds = flat_times[done:stop], kinds[done:stop]
        first_kind = int(kinds[done])
        for k in [(first_kind + m) % width for m in range(width)]:
            mask = part_kinds == k
            if mask.any():
                chunk.msgs[connections[k].id].extend(
                    zip(part_times[mask].tolist(), offsets[mask].tolist()))
        first, last = int(part_times.min()), int(part_times.max())
        chunk.message_start_time = min(first, chunk.message_start_time)
        chunk.message_end_time = max(last, chunk.message_end_time)
        storage.message_start_time = min(first, storage.message_start_time)
        storage.message_end_time = max(last, storage.message_end_time)
        done = stop
        if chunk.bio.tell() > _MCAP_CHUNK_BYTES:
            storage.close_chunk()
    for connection in connections:
        storage.channel_stats[connection.id] += n


def storage_of(reader) -> str:
    """'sqlite3' or 'mcap': the storage of an open rosbags Reader."""
    from rosbags.rosbag2.storage_mcap import McapReader
    storage = reader.storage
    parts = getattr(storage, 'storages', None) or [storage]
    return 'mcap' if isinstance(parts[0], McapReader) else 'sqlite3'


@contextlib.contextmanager
def open_joint_state_bag(path, topic: str = '/joint_states'):
    """
    Open a bag and check ``topic`` holds JointStates: yields (reader, connections).

    Raises ValueError with a one-line reason for a missing path, something that is not
    a rosbag2 bag, a missing topic or a topic of another type.
    """
    from rosbags.rosbag2 import Reader
    path = Path(path)
    if not path.exists():
        raise ValueError(f'{path}: no such bag')
    try:
        reader = Reader(path)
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
        header=_header(ts, sec, nanosec, frame_id), name=list(sample.names),
        position=np.asarray(sample.positions, dtype=np.float64),
        velocity=np.asarray(sample.velocities, dtype=np.float64),
        effort=np.zeros(0))
    return bytes(ts.serialize_cdr(message, JOINT_STATE))


def write_joint_state_bag(path, samples: Iterable[JointStateSample],
                          topic: str = '/joint_states', storage: str = 'sqlite3') -> int:
    """Write JointStates to a new rosbag2 (atomically); returns the message count."""
    count = 0
    with atomic_bag_writer(path, storage) as writer:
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


# --------------------------------------------------------------------------- processing

@dataclass
class BagSummary:
    """What :func:`process_bag` did: counts and the error magnitudes (SI) per message."""

    output: str
    storage: str
    processed: int = 0
    skipped: Counter = field(default_factory=Counter)
    stamps_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    magnitudes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def skipped_total(self) -> int:
        return sum(self.skipped.values())

    def statistics(self) -> Dict[str, Tuple[float, float, float]]:
        """{'position_mm': (max, mean, p95), 'orientation_mrad': (...)}; NaN if empty."""
        out = {}
        for k, key in enumerate(('position_mm', 'orientation_mrad')):
            column = self.magnitudes[:, k] * 1e3
            if len(column) == 0:
                out[key] = (math.nan, math.nan, math.nan)
            else:
                out[key] = (float(column.max()), float(column.mean()),
                            float(np.percentile(column, 95)))
        return out

    def summary_line(self) -> str:
        """One line: counts, then max / mean / p95 of both magnitudes (mm, mrad)."""
        reasons = ', '.join(f'{n} {reason}' for reason, n in sorted(self.skipped.items()))
        skipped = f'skipped {self.skipped_total}' + (f' ({reasons})' if reasons else '')
        stats = self.statistics()
        parts = [f'processed {self.processed}', skipped]
        for key, unit in (('position_mm', 'mm'), ('orientation_mrad', 'mrad')):
            name = key.split('_')[0]
            peak, mean, p95 = stats[key]
            parts.append(f'{name} error {unit} max {peak:.6g} mean {mean:.6g} p95 {p95:.6g}')
        return '; '.join(parts) + f' -> {self.output} ({self.storage})'


def _reason(exc: BadJointState) -> str:
    text = str(exc)
    if text.startswith('missing joint'):
        return 'missing joint'
    if text.startswith('non-finite'):
        return 'non-finite position'
    if 'names but' in text:
        return 'unequal lengths'
    return text


class ProgressBar:
    """A minimal progress bar on a terminal stream (does nothing on a pipe or file)."""

    def __init__(self, total: int, stream=None, width: int = 30):
        self.stream = sys.stderr if stream is None else stream
        self.total = max(int(total), 1)
        self.width = width
        self.enabled = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.shown = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        percent = min(100, int(100 * done / self.total))
        if percent == self.shown:
            return
        self.shown = percent
        filled = self.width * percent // 100
        self.stream.write(f'\r[{"#" * filled}{"." * (self.width - filled)}] '
                          f'{percent:3d}% {done}/{self.total}')
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.shown >= 0:
            self.stream.write('\n')
            self.stream.flush()


def csv_header(joint_names: Sequence[str]) -> str:
    """Return the CSV header: stamp, joints (SI), poses (m, quaternion xyzw), magnitudes."""
    columns = ['stamp'] + list(joint_names)
    for pose in ('nominal', 'corrected'):
        columns += [f'{pose}_{c}' for c in ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw')]
    columns += list(MAGNITUDE_LABELS)
    return ','.join(columns) + '\n'


def _csv_rows(sec, nanosec, Q, nominal, corrected, magnitudes) -> str:
    table = np.hstack([Q, nominal, corrected, magnitudes])
    width = table.shape[1]
    row = ','.join(['%.17g'] * width)
    return ''.join(f'{s}.{ns:09d},' + row % tuple(values) + '\n'
                   for s, ns, values in zip(sec.tolist(), nanosec.tolist(),
                                            table.tolist()))


def write_plot(path: str, summary: BagSummary, title: str = '') -> None:
    """Both error magnitudes (mm, mrad) over time (s from the first stamp) as a PNG."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    if summary.processed:
        t = (summary.stamps_ns - summary.stamps_ns[0]) * 1e-9
    else:
        t = np.zeros(0)
    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    top.plot(t, summary.magnitudes[:, 0] * 1e3, lw=0.8)
    top.set_ylabel('position error [mm]')
    bottom.plot(t, summary.magnitudes[:, 1] * 1e3, lw=0.8, color='tab:red')
    bottom.set_ylabel('orientation error [mrad]')
    bottom.set_xlabel('time since first stamp [s]')
    top.set_title(title)
    for axes in (top, bottom):
        axes.grid(True, alpha=0.3)
    figure.tight_layout()
    try:
        with atomic_open(path, 'wb') as stream:
            figure.savefig(stream, format='png', dpi=100)
    finally:
        plt.close(figure)


def _chunks(iterable, size: int, path):
    """Yield lists of ``size`` items; a storage error while reading is a ValueError."""
    chunk = []
    iterator = iter(iterable)
    while True:
        try:
            item = next(iterator)
        except StopIteration:
            break
        except (ValueError, OSError):
            raise
        except Exception as exc:  # sqlite3, mcap and rosbags errors of a damaged file
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f'{path}: damaged bag ({reason})') from None
        chunk.append(item)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def process_bag(input_bag, output_bag, corrector: PoseCorrector,
                topic: str = '/joint_states', base_frame: str = 'base_link',
                node_name: str = 'scrpe_node', csv_path: Optional[str] = None,
                progress=None) -> BagSummary:
    """
    Correct every JointState of ``topic`` and write what the node would publish.

    The output bag has the storage of the input and the four topics of
    :func:`output_topics`; each message carries the input's header stamp and is written
    at the input's bag time. Bad joint states are skipped and counted. ``progress``
    is a stream for :class:`ProgressBar` (stderr when None; silent unless a terminal).
    """
    if not base_frame:
        raise ValueError('base frame must not be empty')
    ts = typestore()
    decode = JointStateDecoder()
    joint_vector = corrector.joint_vector
    encoders = [FixedLayoutEncoder(msgtype, base_frame) for _, msgtype in OUTPUT_TOPICS]
    summary = BagSummary(output=str(output_bag), storage='')
    stamps: List[np.ndarray] = []
    magnitudes: List[np.ndarray] = []
    extra = [csv_path] if csv_path else []
    with open_joint_state_bag(input_bag, topic) as (reader, connections):
        summary.storage = storage_of(reader)
        bar = ProgressBar(sum(c.msgcount for c in connections), progress)
        csv_stream = None
        try:
            with atomic_bag_writer(output_bag, summary.storage, extra) as writer:
                outputs = [writer.add_connection(name, msgtype, typestore=ts)
                           for name, msgtype in output_topics(node_name)]
                if csv_path:
                    csv_stream = open(csv_path + '.tmp', 'w', encoding='utf-8')
                    csv_stream.write(csv_header(corrector.robot.joint_names))
                done = 0
                for chunk in _chunks(reader.messages(connections), CHUNK, input_bag):
                    times, sec, nanosec, rows = [], [], [], []
                    for _, time, raw in chunk:
                        try:
                            stamp_sec, stamp_nanosec, names, positions = decode(raw)
                        except ValueError:
                            summary.skipped['undecodable'] += 1
                            continue
                        try:
                            rows.append(joint_vector(names, positions))
                        except BadJointState as exc:
                            summary.skipped[_reason(exc)] += 1
                            continue
                        times.append(time)
                        sec.append(stamp_sec)
                        nanosec.append(stamp_nanosec)
                    done += len(chunk)
                    if rows:
                        _write_chunk(writer, outputs, encoders, corrector, times,
                                     np.array(sec, dtype=np.int64),
                                     np.array(nanosec, dtype=np.int64),
                                     np.array(rows), stamps, magnitudes, csv_stream)
                    bar.update(done)
                if csv_stream is not None:
                    csv_stream.close()
        finally:
            if csv_stream is not None and not csv_stream.closed:
                csv_stream.close()
            bar.close()
    if stamps:
        summary.stamps_ns = np.concatenate(stamps)
        summary.magnitudes = np.concatenate(magnitudes)
    summary.processed = len(summary.stamps_ns)
    return summary


def _write_chunk(writer, outputs, encoders, corrector, times, sec, nanosec, Q,
                 stamps, magnitudes, csv_stream) -> None:
    correction = corrector.correct_batch(Q)
    nominal = np.hstack([correction.nominal_position, correction.nominal_quaternion])
    corrected = np.hstack([correction.corrected_position,
                           correction.corrected_quaternion])
    values = (corrected, nominal,
              np.hstack([correction.position_delta, correction.rotation_vector]),
              correction.magnitudes)
    encoded = [encoder.encode(sec, nanosec, v) for encoder, v in zip(encoders, values)]
    write_many(writer, outputs, times, encoded)
    stamps.append(sec * 10**9 + nanosec)
    magnitudes.append(correction.magnitudes)
    if csv_stream is not None:
        csv_stream.write(_csv_rows(sec, nanosec, Q, nominal, corrected,
                                   correction.magnitudes))


def read_messages(path, topics: Optional[Sequence[str]] = None) -> Dict[str, list]:
    """{topic: [(bag_time_ns, message), ...]} of a bag, deserialised (for checks)."""
    from rosbags.rosbag2 import Reader
    ts = full_typestore()
    out: Dict[str, list] = {}
    with Reader(Path(path)) as reader:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, time, raw in reader.messages(connections):
            out.setdefault(connection.topic, []).append(
                (time, ts.deserialize_cdr(raw, connection.msgtype)))
    return out

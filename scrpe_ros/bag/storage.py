"""rosbag2 files (sqlite3 or mcap, through rosbags): open, write atomically, write fast."""

import contextlib
from dataclasses import dataclass
import errno
import functools
import itertools
import math
import os
from pathlib import Path
import shutil
from typing import Iterable, List, Optional, Sequence

import numpy as np
import yaml

from .cdr import header, template_message, typestore
from .parts import BagOptions, set_compression, SplitBagWriter
from ..files import named_write_error, sweep_temporaries, temporary_name, WriteError
from ..topics import JOINT_STATE, POINT_STAMPED, POSE_STAMPED

#: Storage names as rosbag2 writes them in metadata.yaml.
STORAGES = ('sqlite3', 'mcap')


# --------------------------------------------------------------------------- bag files

def _storage_plugin(storage: str):
    from rosbags.rosbag2 import StoragePlugin
    if storage not in STORAGES:
        raise ValueError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
    return StoragePlugin.SQLITE3 if storage == 'sqlite3' else StoragePlugin.MCAP


#: What --force may replace as a bag beside its storage files.
_METADATA = 'metadata.yaml'
FORCE_RULE = '--force replaces only a bag: metadata.yaml and its storage files'


def _listed_files(path: str) -> Optional[List[str]]:
    """Return the storage files a bag directory's metadata.yaml lists, or None (no bag)."""
    try:
        with open(os.path.join(path, _METADATA), encoding='utf-8') as stream:
            files = yaml.safe_load(stream)['rosbag2_bagfile_information'][
                'relative_file_paths']
        return [str(name) for name in files]
    except Exception:  # noqa: B902 - unreadable, not YAML, not rosbag2's layout
        return None


def replace_refusal(path, protect: Sequence = ()) -> str:
    """
    Return '' when an output bag may be written at ``path`` (replacing it), else why not.

    Nothing there, or a bag: a directory with a readable metadata.yaml holding nothing
    but it and the storage files it lists. Anything else (a file, a directory of other
    things, the current directory or one that holds it, a path that is, holds or lies in
    one of ``protect``, the input bags) is refused with a one-line reason; it is never
    deleted.
    """
    shown = os.fspath(path)
    real = os.path.realpath(shown)
    if not os.path.lexists(shown):
        return ''
    for other in protect:
        other_real = os.path.realpath(os.fspath(other))
        if other_real == real or other_real.startswith(real + os.sep):
            return f'{shown}: is or holds the input bag {os.fspath(other)}; not replacing it'
    here = os.path.realpath(os.getcwd())
    if here == real or here.startswith(real + os.sep):
        return f'{shown}: is the current directory or holds it; not replacing it'
    if not os.path.isdir(shown):
        return f'{shown}: not a bag (not a directory); {FORCE_RULE}'
    files = _listed_files(shown)
    if files is None:
        return f'{shown}: not a bag (no readable {_METADATA} in it); {FORCE_RULE}'
    allowed = set(files) | {_METADATA}
    for entry in sorted(os.listdir(shown)):
        if entry not in allowed or os.path.isdir(os.path.join(shown, entry)):
            return (f'{shown}: not a bag (it holds {entry}, which its {_METADATA} does not '
                    f'list); {FORCE_RULE}')
    return ''


def _write_error(exc: BaseException, path) -> BaseException:
    """Return a storage error while writing (a full disk) as one line naming the bag."""
    import sqlite3
    if isinstance(exc, sqlite3.Error):
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return WriteError(errno.EIO, reason, os.fspath(path))
    if isinstance(exc, OSError):
        return named_write_error(exc, path)
    cause = exc.__cause__ or exc.__context__
    if isinstance(cause, (OSError, sqlite3.Error)) and type(exc).__name__ == 'WriterError':
        return _write_error(cause, path)
    return exc


@contextlib.contextmanager
def atomic_bag_writer(path, storage: str = 'sqlite3', extra_files: Sequence[str] = (),
                      replace: bool = False, options: Optional[BagOptions] = None,
                      protect: Sequence = ()):
    """
    Open a rosbags Writer on a temporary sibling, renamed to ``path`` on success.

    ``options`` (:class:`~scrpe_ros.bag.parts.BagOptions`) set compression and
    splitting as ros2 bag record does; split bags are written by a
    :class:`~scrpe_ros.bag.parts.SplitBagWriter`, which has the same interface.

    On any exception the temporary directory is removed, so nothing that looks like a
    finished bag is left at ``path``. ``extra_files`` are files written alongside (e.g.
    a CSV) to their :func:`extra_temporary` names, renamed into place after the bag,
    or removed on failure. An existing ``path`` is refused unless ``replace``; then it
    must be a bag (:func:`replace_refusal`; never one of ``protect``, the inputs) and is
    removed once the new bag is complete. Temporaries that killed runs left beside
    ``path`` are removed first (one warning line). A storage error while writing (a
    full disk: an OSError, sqlite3's ``database or disk is full``) is an OSError
    naming ``path``.
    """
    from rosbags.rosbag2 import Writer
    shown = os.fspath(path)
    path = Path(os.path.abspath(shown))
    if os.path.lexists(path) and not replace:
        raise ValueError(f'{shown}: already exists; not overwriting')
    refusal = replace_refusal(shown, protect)
    if refusal:
        raise ValueError(refusal)
    if not path.parent.is_dir():
        raise ValueError(f'{path.parent}: no such directory')
    sweep_temporaries(str(path.parent), path)
    for extra in extra_files:
        sweep_temporaries(os.path.dirname(os.path.abspath(extra)), extra)
    # The bag is built as <parent>/.<name>.<pid>.tmp/<name> so that its storage file
    # is already called <name>.db3 / <name>.mcap when the directory is moved in place.
    tmp = path.parent / f'.{path.name}.{os.getpid()}.tmp'
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    options = options or BagOptions()
    if options.split:
        writer = SplitBagWriter(tmp / path.name, _storage_plugin(storage), options)
    else:
        writer = Writer(tmp / path.name, version=9, storage_plugin=_storage_plugin(storage))
        set_compression(writer, options)
    try:
        try:
            writer.open()
            yield writer
            writer.close()
        except Exception as exc:  # noqa: B902 - rosbags, sqlite3 and the OS raise many
            error = _write_error(exc, shown)
            if error is exc:
                raise
            raise error from None
        if os.path.lexists(path):
            refusal = replace_refusal(shown, protect) if replace else \
                f'{shown}: appeared while writing; not overwriting'
            if refusal:
                raise ValueError(refusal)
            old = tmp / (path.name + '.old')
            os.rename(path, old)
        os.rename(tmp / path.name, path)
        shutil.rmtree(tmp)
        for extra in extra_files:
            os.replace(extra_temporary(extra), extra)
    except BaseException:
        with contextlib.suppress(Exception):
            writer.abort()
        shutil.rmtree(tmp, ignore_errors=True)
        for extra in extra_files:
            with contextlib.suppress(OSError):
                os.unlink(extra_temporary(extra))
        raise


def extra_temporary(path) -> str:
    """Return the temporary name of a file written beside a bag: ``.NAME.PID.tmp``."""
    path = os.fspath(path)
    return os.path.join(os.path.dirname(path), temporary_name(path) + 'tmp')


_SQLITE_INSERT = 'INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)'


def write_many(writer, connections: Sequence, times: Sequence[int],
               columns: Sequence[Sequence[bytes]]) -> None:
    """
    Write ``columns[k][i]`` on ``connections[k]`` at ``times[i]``, for i, then k.

    The result is what the same ``Writer.write`` calls produce, but without their
    per-message cost (a third of the run time of ``scrpe bag`` otherwise): for sqlite3
    one ``executemany`` of the statement rosbags' Sqlite3Writer executes per message;
    for mcap with messages of one size per topic the message records built as one
    array and written a chunk at a time, with the same chunk boundaries and index
    (the files are byte-identical, see the tests). With message compression each
    message is compressed first as ``Writer.write`` does; file and chunk compression
    happen when the Writer closes, on what these paths wrote. Both keep the Writer's
    counts and time range as ``Writer.write`` does (rosbags 0.11.9, pinned in
    requirements.txt). A :class:`~scrpe_ros.bag.parts.SplitBagWriter` splits the rows
    into its parts and writes each part's share this way.
    """
    from rosbags.rosbag2 import CompressionMode
    from rosbags.rosbag2.storage_mcap import McapWriter
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
    if not len(times):
        return
    if isinstance(writer, SplitBagWriter):
        writer.write_many(connections, times, columns)
        return
    unknown = [c.topic for c in connections if c not in writer.connections]
    if unknown:
        raise ValueError(f'write_many: {unknown[0]} is not a connection of {writer.path}')
    if writer.compression_mode == CompressionMode.MESSAGE:
        # One compressor for all (zstd.compress makes one per call, 30x slower): each
        # message is still its own frame, the bytes Writer.write stores.
        zstd = _zstd()
        compress = functools.partial(zstd.ZstdCompressor().compress,
                                     mode=zstd.ZstdCompressor.FLUSH_FRAME)
        columns = [[compress(data) for data in column] for column in columns]
    storage = writer.storage
    if isinstance(storage, Sqlite3Writer):
        per_topic = [zip(itertools.repeat(c.id), times, column)
                     for c, column in zip(connections, columns)]
        storage.cursor.executemany(_SQLITE_INSERT,
                                   itertools.chain.from_iterable(zip(*per_topic)))
    elif isinstance(storage, McapWriter) and \
            all(len({len(d) for d in column}) == 1 for column in columns):
        _mcap_write_many(storage, connections, times, columns)
    else:
        write = storage.write
        for time, *row in zip(times, *columns):
            for connection, data in zip(connections, row):
                write(connection, time, data)
    for connection in connections:
        writer.counts[connection.id] += len(times)
    writer.min_timestamp = min(writer.min_timestamp, min(times))
    writer.max_timestamp = max(writer.max_timestamp, max(times))


def _zstd():
    """Return the zstd module rosbags compresses with (Python 3.14's, or the backport)."""
    try:
        from compression import zstd
    except ImportError:
        from backports import zstd
    return zstd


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


def write_calibration_cell_bag(path, recording, joint_topic: str = '/joint_states',
                               measured_topic: str = '/tracker/point',
                               storage: str = 'sqlite3', delay_ns: int = 2_000_000) -> int:
    """
    Write a calibration-cell recording into a new bag (atomically); returns the count.

    ``recording``: a :class:`scrpe_ros.capture.CellRecording`
    (:func:`scrpe_ros.capture.simulate_cell_recording`). JointStates on ``joint_topic``;
    on ``measured_topic`` a geometry_msgs/msg/PointStamped per reading, or a PoseStamped
    when the recording has orientations (frame ``tracker``). Each message is written at
    its header stamp plus ``delay_ns`` (the recorder receives it a little later).
    """
    poses = any(quaternion is not None for _, _, quaternion in recording.measurements)
    msgtype = POSE_STAMPED if poses else POINT_STAMPED
    ts = typestore()
    events = [(stamp, 0, joint_state_cdr(JointStateSample(stamp, names, positions)))
              for stamp, names, positions in recording.joint_states]
    for stamp, point, quaternion in recording.measurements:
        sec, nanosec = divmod(int(stamp), 10**9)
        values = list(point) + (list(quaternion) if poses else [])
        message = template_message(msgtype, 'tracker', sec, nanosec, values)
        events.append((stamp, 1, bytes(ts.serialize_cdr(message, msgtype))))
    events.sort(key=lambda event: event[0])
    with atomic_bag_writer(path, storage) as writer:
        connections = [writer.add_connection(joint_topic, JOINT_STATE, typestore=ts),
                       writer.add_connection(measured_topic, msgtype, typestore=ts)]
        for stamp, kind, data in events:
            writer.write(connections[kind], int(stamp) + delay_ns, data)
    return len(events)

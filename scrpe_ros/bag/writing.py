# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Writing rosbag2 bags: atomically, fast, compressed and split as ``ros2 bag record`` does.

:func:`atomic_bag_writer` writes a bag into a temporary directory and renames it into
place; :func:`write_many` stores a batch of rows with one call per storage.

rosbags' Writer compresses (``set_compression``: each message, or the whole file, with
zstd; for mcap also each chunk) but does not split. :class:`SplitBagWriter` writes each
part with a Writer of its own and then lays them out as rosbag2 does: one directory,
the parts ``NAME_0.mcap``, ``NAME_1.mcap``, ... (``.zstd`` appended with file
compression) and one metadata.yaml listing every part with its own start, duration
and message count.
"""

import contextlib
from dataclasses import dataclass
import errno
import functools
import itertools
import math
import os
from pathlib import Path
import shutil
from typing import List, Optional, Sequence

import numpy as np
import yaml

from ..files import named_write_error, sweep_temporaries, temporary_name, WriteError

#: ``--compression-mode`` values as ros2 bag record spells them.
COMPRESSION_MODES = ('none', 'file', 'message')
#: ``--compression-format`` values rosbags can write (and rosbag2 reads).
COMPRESSION_FORMATS = ('zstd',)
#: The smallest ``--max-bag-size`` rosbag2 accepts (bytes): below it ros2 bag record refuses.
MIN_SPLIT_SIZE = 86016
#: The largest ``--max-bag-size``: a file size the OS and rosbag2 can hold (int64).
MAX_SPLIT_SIZE = 2**63 - 1
#: ``--max-bag-duration`` range (s): rosbag2 splits by whole seconds, at least one (a
#: shorter part holds a message or two: a part per message is no recording), and a
#: part's span must fit rosbag2's int64 nanoseconds (292 years; a century here).
MIN_SPLIT_DURATION = 1.0
MAX_SPLIT_DURATION = 3.15e9


@dataclass(frozen=True)
class BagOptions:
    """
    Compression and splitting of an output bag, with ros2 bag record's meanings.

    ``max_bag_size`` (bytes) and ``max_bag_duration`` (s) start a new part once the
    current one has reached that size (of its uncompressed storage file, as rosbag2
    measures it) or when the next message would take its bag-time span past that
    duration; 0 means no splitting.
    """

    compression_mode: str = 'none'
    compression_format: str = 'zstd'
    max_bag_size: int = 0
    max_bag_duration: float = 0.0

    def __post_init__(self):
        if self.compression_mode not in COMPRESSION_MODES:
            raise ValueError(f'compression mode must be one of {", ".join(COMPRESSION_MODES)}, '
                             f'got {self.compression_mode!r}')
        if self.compression_format not in COMPRESSION_FORMATS:
            raise ValueError('compression format must be one of '
                             f'{", ".join(COMPRESSION_FORMATS)}, got {self.compression_format!r}')
        if self.max_bag_size < 0 or 0 < self.max_bag_size < MIN_SPLIT_SIZE:
            raise ValueError(f'--max-bag-size must be 0 (no splitting) or at least '
                             f'{MIN_SPLIT_SIZE} bytes, got {self.max_bag_size}')
        if self.max_bag_size > MAX_SPLIT_SIZE:
            raise ValueError(f'--max-bag-size must be at most {MAX_SPLIT_SIZE} bytes, got '
                             f'{self.max_bag_size}')
        if not (self.max_bag_duration >= 0 and math.isfinite(self.max_bag_duration)):
            raise ValueError(f'--max-bag-duration must be 0 (no splitting) or positive, '
                             f'got {self.max_bag_duration:g}')
        if self.max_bag_duration and not \
                MIN_SPLIT_DURATION <= self.max_bag_duration <= MAX_SPLIT_DURATION:
            raise ValueError(f'--max-bag-duration must be 0 (no splitting) or from '
                             f'{MIN_SPLIT_DURATION:g} to {MAX_SPLIT_DURATION:g} s (a '
                             f'century), got {self.max_bag_duration:g}')

    @property
    def split(self) -> bool:
        return bool(self.max_bag_size or self.max_bag_duration)

    def describe(self) -> str:
        """Describe the compression for the summary line ('' for the defaults)."""
        parts = []
        if self.compression_mode != 'none':
            parts.append(f'{self.compression_format} {self.compression_mode} compression')
        return ', '.join(parts)


def set_compression(writer, options: BagOptions) -> None:
    """Apply ``options``' compression to an unopened rosbags Writer."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode
    if options.compression_mode != 'none':
        writer.set_compression(CompressionMode[options.compression_mode.upper()],
                               CompressionFormat[options.compression_format.upper()])


#: Bytes a message adds to its part beyond its data, an upper bound: mcap's record
#: header (31) and index entry (16); a sqlite3 row (ids, timestamp, cell header).
_MESSAGE_OVERHEAD = 48


class SplitBagWriter:
    """
    A rosbags Writer in several parts: the same ``add_connection`` and ``write``.

    Connections are added before the first message; each part gets all of them. A new
    part starts before a message that would take the part's bag-time span past
    ``max_bag_duration``, or once the part's storage has reached ``max_bag_size``
    bytes (measured after each write, so a part passes the size by less than one
    batch of :func:`write_many` planned to end at the limit).
    """

    def __init__(self, path, storage_plugin, options: BagOptions):
        self.path = Path(path)
        self.storage_plugin = storage_plugin
        self.options = options
        self._work = self.path.parent / f'{self.path.name}.parts'
        self._specs = []
        self.connections = []
        self._part = None
        self._files: List[dict] = []
        self._topics: dict = {}
        self._template: dict = {}

    # -- the Writer's interface (as atomic_bag_writer and the commands use it)

    def open(self) -> None:  # noqa: A003 (rosbags Writer's name)
        self.path.mkdir()
        self._work.mkdir()

    def add_connection(self, topic: str, msgtype: str, **kwargs):
        """Add a connection to every part; returns the first part's connection."""
        if self._files:
            raise ValueError('connections must be added before the first part is full')
        connection = self._current().add_connection(topic, msgtype, **kwargs)
        self._specs.append((topic, msgtype, kwargs))
        self.connections.append(connection)
        return connection

    def write(self, connection, timestamp: int, data) -> None:
        self.write_many([connection], [timestamp], [[data]])

    def write_many(self, connections: Sequence, times: Sequence[int],
                   columns: Sequence[Sequence[bytes]]) -> None:
        """Write rows ``i`` of ``columns`` at ``times[i]``, in parts (see the class)."""
        times = np.asarray(times, dtype=np.int64)
        sizes = np.sum([np.fromiter(map(len, column), dtype=np.int64, count=len(times))
                        for column in columns], axis=0) + _MESSAGE_OVERHEAD * len(columns)
        done = 0
        while done < len(times):
            part = self._current()
            stop = self._room(part, times, sizes, done)
            if stop == done:
                self._close_part()
                part = self._current()
                stop = max(self._room(part, times, sizes, done), done + 1)
            by_id = part.connections
            write_many(part, [by_id[c.id - 1] for c in connections], times[done:stop].tolist(),
                       [column[done:stop] for column in columns])
            done = stop

    def close(self) -> None:
        self._close_part()
        self._write_metadata()
        shutil.rmtree(self._work)

    def abort(self) -> None:
        part, self._part = self._part, None
        if part is not None:
            part.abort()
        shutil.rmtree(self._work, ignore_errors=True)

    # -- parts

    def _current(self):
        if self._part is None:
            from rosbags.rosbag2 import Writer
            name = f'{self.path.name}_{len(self._files)}'
            self._part = Writer(self._work / name, version=9,
                                storage_plugin=self.storage_plugin)
            set_compression(self._part, self.options)
            self._part.open()
            for topic, msgtype, kwargs in self._specs:
                self._part.add_connection(topic, msgtype, **kwargs)
        return self._part

    def _room(self, part, times, sizes, done: int) -> int:
        """Rows from ``done`` that go into ``part`` before it must be closed."""
        written = sum(part.counts.values())
        stop = len(times)
        duration_ns = int(round(self.options.max_bag_duration * 1e9))
        if duration_ns:
            rest = times[done:]
            low = min(int(part.min_timestamp), int(rest[0])) if written else int(rest[0])
            high = max(int(part.max_timestamp), int(rest[0])) if written else int(rest[0])
            spans = np.maximum(np.maximum.accumulate(rest), high) - \
                np.minimum(np.minimum.accumulate(rest), low)
            stop = done + int(np.argmax(spans > duration_ns)) if spans[-1] > duration_ns \
                else stop
        if self.options.max_bag_size:
            used = _storage_bytes(part.storage)
            if written and used >= self.options.max_bag_size:
                return done
            reach = np.cumsum(sizes[done:stop]) + used
            crossing = int(np.searchsorted(reach, self.options.max_bag_size))
            stop = min(stop, done + crossing + 1)
        return stop

    def _close_part(self) -> None:
        part, self._part = self._part, None
        if part is None:
            return
        part.close()
        with open(part.metapath, encoding='utf-8') as stream:
            information = yaml.safe_load(stream)['rosbag2_bagfile_information']
        for name in information['relative_file_paths']:
            os.rename(part.path / name, self.path / name)
        self._files += information['files']
        for entry in information['topics_with_message_count']:
            name = entry['topic_metadata']['name']
            if name in self._topics:
                self._topics[name]['message_count'] += entry['message_count']
            else:
                self._topics[name] = entry
        self._template = information
        shutil.rmtree(part.path)

    def _write_metadata(self) -> None:
        """One metadata.yaml for all parts, as rosbag2 writes it after splitting."""
        files = self._files
        start = min(f['starting_time']['nanoseconds_since_epoch'] for f in files)
        end = max(f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                  for f in files)
        information = dict(self._template)
        information.update({
            'relative_file_paths': [f['path'] for f in files],
            'duration': {'nanoseconds': end - start},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(f['message_count'] for f in files),
            'topics_with_message_count': list(self._topics.values()),
            'files': files,
        })
        temporary = self.path / 'metadata.yaml.tmp'
        with open(temporary, 'w', encoding='utf-8') as stream:
            yaml.safe_dump({'rosbag2_bagfile_information': information}, stream,
                           sort_keys=False, default_flow_style=False)
        os.replace(temporary, self.path / 'metadata.yaml')


def _storage_bytes(storage) -> int:
    """Bytes of a storage file being written: what rosbag2 compares with the limit."""
    from rosbags.rosbag2.storage_mcap import McapWriter
    if isinstance(storage, McapWriter):
        pending = storage.chunk
        return storage.bio.tell() + pending.bio.tell() + \
            16 * sum(len(entries) for entries in pending.msgs.values())
    pages = storage.cursor.execute('PRAGMA page_count').fetchone()[0]
    return pages * storage.cursor.execute('PRAGMA page_size').fetchone()[0]


#: Storage names as rosbag2 writes them in metadata.yaml.
STORAGES = ('sqlite3', 'mcap')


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

    ``options`` (:class:`~scrpe_ros.bag.writing.BagOptions`) set compression and
    splitting as ros2 bag record does; split bags are written by a
    :class:`~scrpe_ros.bag.writing.SplitBagWriter`, which has the same interface.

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
    requirements.txt). A :class:`~scrpe_ros.bag.writing.SplitBagWriter` splits the rows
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
        # One compressor for all (zstd.compress makes one per call): each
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

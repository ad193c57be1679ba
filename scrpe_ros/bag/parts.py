"""
How an output bag is written: ``ros2 bag record``'s compression and splitting options.

rosbags' Writer compresses (``set_compression``: each message, or the whole file, with
zstd; for mcap also each chunk) but does not split. :class:`SplitBagWriter` writes each
part with a Writer of its own and then lays them out as rosbag2 does: one directory,
the parts ``NAME_0.mcap``, ``NAME_1.mcap``, ... (``.zstd`` appended with file
compression) and one metadata.yaml listing every part with its own start, duration
and message count.
"""

from dataclasses import dataclass
import math
import os
from pathlib import Path
import shutil
from typing import List, Sequence

import numpy as np
import yaml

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
    batch of :func:`~scrpe_ros.bag.storage.write_many` planned to end at the limit).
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
        from .storage import write_many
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

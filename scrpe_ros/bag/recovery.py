# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Reading what a damaged rosbag2 bag still holds: a truncated mcap, a split bag short of a part.

A recording killed by a power loss leaves an mcap file without its summary and footer
(rosbags refuses it: 'File end magic is invalid'); :class:`TruncatedMcapReader` reads
its records in order with the ``mcap`` library's StreamReader (no footer needed) up to
the damage. A split bag with a part missing (rosbags: 'Some database files are
missing') is read from the parts that are there by :class:`PartialDirectoryReader`,
which keeps the metadata's message counts so that what the missing part held counts
as lost. Each says what it could not read in ``damage``.
"""

from contextlib import suppress
from pathlib import Path, PurePath
import shutil
import tempfile
from typing import List

import yaml


def _mcap_connection(record, schemas: dict, reader):
    """Return the rosbags Connection of an mcap Channel record, as McapReader makes it."""
    from rosbags.interfaces import Connection, ConnectionExtRosbag2
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.rosbag2.storage_mcap import get_msgdef
    return Connection(
        record.id, record.topic,
        schemas[record.schema_id].name if record.schema_id in schemas else '__schemaless__',
        get_msgdef(schemas.get(record.schema_id)), '', 0,
        ConnectionExtRosbag2(record.message_encoding, parse_qos(
            record.metadata.get('offered_qos_profiles', ''))), reader)


def _mcap_reader_class():
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.storage_mcap import McapReader, Schema

    class TruncatedMcapReader(McapReader):
        """McapReader that streams a file without its footer up to the damage."""

        damage = ''
        #: Read without a metadata.yaml: nothing says how many messages the cut took.
        standalone = False

        def open(self) -> None:  # noqa: A003 (McapReader's name)
            try:
                super().open()
                return
            except ReaderError:
                with open(self.path, 'rb') as stream:
                    if stream.read(8) != b'\x89MCAP0\r\n':
                        raise
            self.damage = f'{self.path.name} truncated: no mcap footer' + \
                ('; the messages after the cut are not counted (no metadata.yaml)'
                 if self.standalone else '')
            self._scan()
            self.bio = self.path.open('rb')

        def _records(self):
            """Yield the records in file order, up to the end or the first cut record."""
            from mcap.stream_reader import StreamReader
            with open(self.path, 'rb') as stream:
                size = stream.seek(0, 2)
                stream.seek(0)
                # A cut record ends the stream with whatever the library raises there.
                with suppress(Exception):
                    yield from StreamReader(stream, record_size_limit=size).records

        def _scan(self) -> None:
            """Find the channels and count the messages, as McapReader's index would."""
            from mcap.records import Channel, Message
            from mcap.records import Schema as McapSchema
            schemas, counts = {}, {}
            start, end = 2**63 - 1, 0
            for record in self._records():
                if isinstance(record, Message):
                    counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                    start, end = min(start, record.log_time), max(end, record.log_time)
                elif isinstance(record, McapSchema):
                    schemas[record.id] = Schema(record.id, record.name, record.encoding,
                                                record.data.decode())
                elif isinstance(record, Channel):
                    self.connections.append(_mcap_connection(record, schemas, self))
            self.connections = [c._replace(msgcount=counts.get(c.id, 0))
                                for c in self.connections]
            total = sum(counts.values())
            self.metadata = self.metadata._replace(
                duration=end - start + 1 if total else 0,
                start_time=start if total else 2**63 - 1,
                end_time=end + 1 if total else 0, message_count=total)
            # McapReader.messages reads the index when there are chunks; there is none.
            self.chunks = []

        def messages(self, connections, start=None, stop=None):
            if not self.damage:
                yield from super().messages(connections, start, stop)
                return
            from mcap.records import Message
            wanted = {c.id: c for c in connections}
            low, high = start or 0, 2**63 if stop is None else stop
            for record in self._records():
                if isinstance(record, Message) and record.channel_id in wanted and \
                        low <= record.log_time < high:
                    yield wanted[record.channel_id], record.log_time, record.data

    return TruncatedMcapReader


def mcap_reader(path):
    """Return a TruncatedMcapReader on one mcap file (open it as a McapReader)."""
    reader = _mcap_reader_class()(Path(path))
    reader.standalone = True
    return reader


def directory_reader(path):
    """Return a PartialDirectoryReader on a bag directory (open it as DirectoryReader)."""
    from rosbags.rosbag2.reader import DirectoryReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    class PartialDirectoryReader(DirectoryReader):
        """DirectoryReader over the parts that exist, with truncated mcap parts read."""

        STORAGE_PLUGINS = {'mcap': _mcap_reader_class(), 'sqlite3': Sqlite3Reader}

        def __init__(self, path):
            super().__init__(Path(path))
            self.missing: List[str] = []
            self._shadow = None

        def open(self) -> None:  # noqa: A003 (DirectoryReader's name)
            original = self.path
            self.missing = _missing_parts(original)
            if self.missing:
                self._shadow = tempfile.mkdtemp(prefix='scrpe-partial-bag-')
                self.path = Path(self._shadow)
                _shadow_bag(original, self.path, self.missing)
            try:
                super().open()
            except BaseException:
                self._remove_shadow()
                raise
            finally:
                self.path = original

        def close(self) -> None:
            try:
                super().close()
            finally:
                self._remove_shadow()

        def _remove_shadow(self) -> None:
            if self._shadow is not None:
                shutil.rmtree(self._shadow, ignore_errors=True)
                self._shadow = None

        @property
        def damage(self) -> str:
            texts = [f'missing part {", ".join(self.missing)}'] if self.missing else []
            texts += [s.damage for s in self.storages if getattr(s, 'damage', '')]
            return '; '.join(texts)

    return PartialDirectoryReader(path)


def _metadata(path: Path) -> dict:
    with open(path / 'metadata.yaml', encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def _missing_parts(path: Path) -> List[str]:
    with suppress(Exception):  # unreadable metadata: DirectoryReader says why
        information = _metadata(path)['rosbag2_bagfile_information']
        return [PurePath(name).name for name in information['relative_file_paths']
                if not (path / PurePath(name).name).exists()]
    return []


def _shadow_bag(original: Path, shadow: Path, missing: List[str]) -> None:
    """Lay out ``original`` without ``missing`` parts (links to the rest) in ``shadow``."""
    document = _metadata(original)
    information = document['rosbag2_bagfile_information']
    information['relative_file_paths'] = [
        name for name in information['relative_file_paths']
        if PurePath(name).name not in missing]
    if information.get('files'):
        information['files'] = [f for f in information['files']
                                if PurePath(f['path']).name not in missing]
    for name in information['relative_file_paths']:
        (shadow / PurePath(name).name).symlink_to((original / PurePath(name).name).resolve())
    with open(shadow / 'metadata.yaml', 'w', encoding='utf-8') as stream:
        yaml.safe_dump(document, stream, sort_keys=False)


def damage_of(reader) -> str:
    """Say what an open rosbags Reader could not read ('' for an intact bag)."""
    return getattr(reader.storage, 'damage', '')

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline processing of recorded joint states: rosbag2 in, the node's topics out.

No rclpy here: bags are read and written with ``rosbags`` (sqlite3 or mcap storage,
found from the bag itself). The numbers come from the same place as the live node's:
:class:`~scrpe_ros.correction.pose_corrector.PoseCorrector` (``merge`` to merge each message by
name
as the node does, ``correct_batch`` to evaluate a chunk of them) on the model from
:func:`scrpe_ros.model_loading.load_compiled_model`.

Speed comes from doing per chunk what a straightforward script does per message:

- input: :class:`~scrpe_ros.correction.cdr.JointStateDecoder` reads only the stamp, names and
  positions;
- output: one array of pose records per chunk (the node's
  :class:`~scrpe_ros.evaluation.pose_record.PoseRecord`, in rows); each row of the output table
  :data:`~scrpe_ros.correction.outputs.OUTPUTS` is a stamp, a prefix that never changes
  (frame_id, layout) and a tail of float64 values (its record columns), so one
  prefix plus a NumPy record array gives the bytes of thousands of messages at once
  (:class:`~scrpe_ros.correction.cdr.FixedLayoutEncoder`), and the CSV takes the table's CSV
  columns;
- writing: :func:`write_many` stores a chunk with one call per storage.

Each shortcut is checked against rosbags' own serialiser, deserialiser and Writer in
the tests (test/bag/test_bag.py).
"""

from collections import Counter
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .message_types import full_typestore, typestore
from .recovery import damage_of
from .series import MessageSeries, Spool
from .storage import bag_files, open_joint_state_bag, storage_of
from .writing import atomic_bag_writer, BagOptions, extra_temporary, write_many
from ..correction.cdr import JointStateDecoder, output_encoders
from ..correction.outputs import output_topics, OUTPUTS
from ..correction.pose_corrector import BadJointState, INCOMPLETE, NO_ROBOT_JOINT, \
    PoseCorrector, SkippedJointState, STALE
from ..evaluation.pose_record import MAGNITUDES
from ..files import file_mode, named_write_error

#: Joint states per chunk: one vectorised evaluation and one encoding per chunk.
CHUNK = 4096
#: Why a joint state is skipped (:attr:`BagSummary.skipped`'s keys), as the summary says.
SKIP_REASONS = ('undecodable', 'missing joint', 'non-finite position', 'unequal lengths',
                'no positions', 'joint named twice', INCOMPLETE, STALE)


# --------------------------------------------------------------------------- processing

@dataclass
class BagSummary:
    """What :func:`process_bag` did: counts and the error magnitudes (SI) per message."""

    output: str
    storage: str
    #: frame_id of the pose outputs.
    frame: str = 'base_link'
    #: How the output was written beyond its storage: compression, number of parts.
    layout: str = ''
    processed: int = 0
    skipped: Counter = field(default_factory=Counter)
    #: Messages that name none of the robot's joints (a gripper's): neither used nor bad.
    ignored: int = 0
    #: Messages the metadata lists on the topic; how many of them could not be read
    #: (missing from the storage, or undecodable); the bag times around what was lost.
    expected: int = 0
    lost: int = 0
    lost_ranges_ns: List[Tuple[int, int]] = field(default_factory=list)
    damage: str = ''
    #: Stamps and error magnitudes of the processed messages, kept on disk (a bag's
    #: length does not show in memory).
    series: MessageSeries = field(default_factory=MessageSeries)

    @property
    def stamps_ns(self) -> np.ndarray:
        """Return the header stamps (ns) of the processed messages, (M,), all at once."""
        return self.series.stamps_ns

    @property
    def magnitudes(self) -> np.ndarray:
        """Return each processed message's error magnitudes, (M, 2), in m and rad."""
        return self.series.magnitudes

    @property
    def skipped_total(self) -> int:
        return sum(self.skipped.values())

    def statistics(self) -> Dict[str, Tuple[float, float, float]]:
        """{'position_mm': (max, mean, p95), 'orientation_mrad': (...)}; NaN if empty."""
        values = self.series.statistics(scale=1e3)
        return {'position_mm': values[0], 'orientation_mrad': values[1]}

    @property
    def damaged(self) -> bool:
        return bool(self.lost or self.damage)

    def damage_text(self) -> str:
        """Say what a damaged bag lost: count and bag-time range ('' if nothing)."""
        if not self.damaged:
            return ''
        text = f'damaged bag: {self.lost} of {self.expected} messages lost'
        if self.lost_ranges_ns:
            first, last = self.lost_ranges_ns[0][0], self.lost_ranges_ns[-1][1]
            gaps = len(self.lost_ranges_ns)
            text += (f' between bag times {_seconds(first)} and {_seconds(last)} s'
                     + (f' ({gaps} gaps)' if gaps > 1 else ''))
        if self.damage:
            text += f' ({self.damage})'
        return text

    def summary_line(self) -> str:
        """One line: counts, then max / mean / p95 of both magnitudes (mm, mrad)."""
        reasons = ', '.join(f'{n} {reason}' for reason, n in sorted(self.skipped.items()))
        skipped = f'skipped {self.skipped_total}' + (f' ({reasons})' if reasons else '')
        stats = self.statistics()
        parts = [f'processed {self.processed}', skipped]
        if self.ignored:
            parts.append(f'ignored {self.ignored} (no robot joint)')
        if self.damaged:
            parts.insert(0, self.damage_text())
        for key, unit in (('position_mm', 'mm'), ('orientation_mrad', 'mrad')):
            name = key.split('_')[0]
            peak, mean, p95 = stats[key]
            parts.append(f'{name} error {unit} max {peak:.6g} mean {mean:.6g} p95 {p95:.6g}')
        form = ', '.join(p for p in (self.storage, self.layout) if p)
        return '; '.join(parts) + f' -> {self.output} ({form}, frame {self.frame})'


def _seconds(ns: int) -> str:
    return f'{ns // 10**9}.{ns % 10**9:09d}'


def lost_ranges(times_ns: Sequence[int], start_ns: int, end_ns: int,
                lost: int) -> List[Tuple[int, int]]:
    """
    Bag-time intervals where ``lost`` messages are missing from sorted ``times_ns``.

    The messages of a recording come at a steady rate; the gaps between the messages
    read (and the recording's start and end from the metadata) that are far wider than
    the usual spacing are where the lost ones were: the widest ones, as many as it
    takes to hold ``lost`` messages at that spacing, in time order.
    """
    edges = np.concatenate([[start_ns], np.asarray(times_ns, dtype=np.int64), [end_ns]])
    widths = np.diff(edges)
    if not lost or widths.size == 0:
        return []
    inner = widths[1:-1]
    spacing = float(np.median(inner)) if inner.size else float(max(end_ns - start_ns, 1)) \
        / (lost + 1)
    spacing = max(spacing, 1.0)
    order = np.argsort(widths)[::-1]
    picked, held = [], 0
    for k in order.tolist():
        if held >= lost or widths[k] <= 1.5 * spacing:
            break
        picked.append(k)
        held += int(round(widths[k] / spacing)) - 1
    if not picked:
        picked = [int(order[0])]
    return [(int(edges[k]), int(edges[k + 1])) for k in sorted(picked)]


def _reason(exc: BadJointState) -> str:
    text = str(exc)
    if text.startswith('missing joint'):
        return 'missing joint'
    if text.startswith('non-finite'):
        return 'non-finite position'
    if 'names but' in text:
        return 'unequal lengths'
    if text.startswith('no positions'):
        return 'no positions'
    if text.startswith('joint named twice'):
        return 'joint named twice'
    return text


def csv_header(joint_names: Sequence[str]) -> str:
    """Return the CSV header: stamp, joints (SI), the output table's CSV columns."""
    return ','.join(['stamp', *joint_names, *OUTPUTS.csv_columns]) + '\n'


def _csv_rows(sec, nanosec, Q, records) -> str:
    table = np.hstack([Q, records[:, OUTPUTS.csv_indices]])
    width = table.shape[1]
    row = ','.join(['%.17g'] * width)
    return ''.join(f'{s}.{ns:09d},' + row % tuple(values) + '\n'
                   for s, ns, values in zip(sec.tolist(), nanosec.tolist(),
                                            table.tolist()))


def read_chunks(iterable, size: int, summary: 'BagSummary'):
    """
    Yield lists of ``size`` items; a storage error while reading ends the iteration.

    The error of a damaged file (sqlite3, mcap or rosbags raise many types) is kept in
    ``summary.damage``: what came before it is processed, the rest counts as lost.
    """
    chunk = []
    iterator = iter(iterable)
    while True:
        try:
            item = next(iterator)
        except StopIteration:
            break
        except Exception as exc:  # noqa: B902 - whatever a damaged file raises
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            summary.damage = f'reading stopped: {reason}'
            break
        chunk.append(item)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def process_bag(input_bag, output_bag, corrector: PoseCorrector,
                topic: str = '/joint_states', base_frame: str = 'base_link',
                node_name: str = 'scrpe_node', csv_path: Optional[str] = None,
                progress=None, replace: bool = False,
                allow_damaged: bool = False,
                options: Optional[BagOptions] = None) -> BagSummary:
    """
    Correct every JointState of ``topic`` and write what the node would publish.

    The output bag has the storage of the input and the four topics of
    :func:`output_topics`; each message carries the input's header stamp and is written
    at the input's bag time. Bad joint states are skipped and counted. ``progress``
    has ``update(done, total)`` and ``close()`` (the command line's progress bar).
    ``replace`` lets an existing output bag (and CSV) be replaced. ``options`` set the
    output's compression and splitting (:class:`~scrpe_ros.bag.writing.BagOptions`).

    A topic without messages, or without one usable joint state, is a ValueError
    ('no joint states') and writes nothing. A damaged bag (fewer messages readable than
    its metadata lists, messages that do not decode, an mcap file cut short, a missing
    part of a split bag) is a ValueError naming what was lost, unless ``allow_damaged``:
    then the output holds what could be read and the summary says what was lost
    (:attr:`BagSummary.damaged`).
    """
    if not base_frame:
        raise ValueError('base frame must not be empty')
    summary = BagSummary(output=str(output_bag), storage='', frame=base_frame)
    # Bag times of every message read: only a damaged bag needs them (lost_ranges).
    read_times = Spool(np.int64)
    with open_joint_state_bag(input_bag, topic, recover=True) as (reader, connections):
        summary.storage = storage_of(reader)
        summary.expected = sum(c.msgcount for c in connections)
        try:
            with atomic_bag_writer(output_bag, summary.storage,
                                   [csv_path] if csv_path else [], replace=replace,
                                   options=options, protect=[input_bag]) as writer:
                with _csv_output(csv_path, corrector.robot.joint_names) as csv_stream:
                    done = _correct_messages(reader.messages(connections), writer, corrector,
                                             node_name, base_frame, csv_stream, summary,
                                             read_times, progress)
                _check_outcome(summary, reader, read_times, done, f'{input_bag}', topic,
                               corrector.robot.name, allow_damaged)
        finally:
            if progress is not None:
                progress.close()
    options = options or BagOptions()
    files = len(bag_files(output_bag))
    summary.layout = ', '.join(p for p in (options.describe(),
                                           f'{files} parts' if files > 1 else '') if p)
    read_times.close()
    summary.processed = len(summary.series)
    return summary


@contextlib.contextmanager
def _csv_output(csv_path: Optional[str], joint_names: Sequence[str]):
    """Yield the CSV beside the output bag (at the name the bag writer renames), or None."""
    if not csv_path:
        yield None
        return
    stream = _NamedStream(csv_path)
    try:
        stream.write(csv_header(joint_names))
        yield stream
    except BaseException:
        with contextlib.suppress(OSError):  # the error on its way says it
            stream.close()
        raise
    stream.close()


def _correct_messages(messages, writer, corrector: PoseCorrector, node_name: str,
                      base_frame: str, csv_stream, summary: BagSummary, read_times,
                      progress) -> int:
    """Correct the joint states of ``messages`` chunk by chunk; return how many were read."""
    ts = typestore()
    outputs = [writer.add_connection(name, msgtype, typestore=ts)
               for name, msgtype in output_topics(node_name)]
    encoders = output_encoders(base_frame)
    decode = JointStateDecoder()
    done = 0
    for chunk in read_chunks(messages, CHUNK, summary):
        read_times.append(np.array([t for _, t, _ in chunk], dtype=np.int64))
        times, sec, nanosec, rows = _merge_chunk(chunk, decode, corrector.merge, summary)
        done += len(chunk)
        if rows:
            _write_chunk(writer, outputs, encoders, corrector, times,
                         np.array(sec, dtype=np.int64), np.array(nanosec, dtype=np.int64),
                         np.array(rows), summary.series, csv_stream)
        if progress is not None:
            progress.update(done, summary.expected)
    return done


def _merge_chunk(chunk, decode, merge, summary: BagSummary) -> Tuple[list, list, list, list]:
    """Decode and merge a chunk's joint states; return the bag times, stamps and joints."""
    times, sec, nanosec, rows = [], [], [], []
    for _, time, raw in chunk:
        try:
            stamp_sec, stamp_nanosec, names, positions = decode(raw)
        except ValueError:
            summary.skipped['undecodable'] += 1
            continue
        try:
            rows.append(merge(names, positions, stamp_sec * 1_000_000_000 + stamp_nanosec))
        except BadJointState as exc:
            summary.skipped[_reason(exc)] += 1
            continue
        except SkippedJointState as exc:
            if exc.reason == NO_ROBOT_JOINT:
                summary.ignored += 1
            else:
                summary.skipped[exc.reason] += 1
            continue
        times.append(time)
        sec.append(stamp_sec)
        nanosec.append(stamp_nanosec)
    return times, sec, nanosec, rows


def _check_outcome(summary: BagSummary, reader, read_times, done: int, input_bag: str,
                   topic: str, robot_name: str, allow_damaged: bool) -> None:
    """Refuse an output with no joint states in it, or one cut short (unless allowed)."""
    summary.damage = '; '.join(d for d in (damage_of(reader), summary.damage) if d)
    if done == 0 and not summary.damage:
        raise ValueError(f'{input_bag}: no joint states on {topic} (0 messages)')
    account_damage(summary, reader, read_times, done)
    if summary.damaged and not allow_damaged:
        raise ValueError(f'{input_bag}: {summary.damage_text()}; nothing '
                         'written (--allow-damaged writes what was read)')
    if not len(summary.series):
        damage = f'{summary.damage_text()}; ' if summary.damaged else ''
        raise ValueError(f'{input_bag}: {damage}no joint states on {topic} '
                         f'usable for {robot_name} ({_skipped(summary)})')


class _NamedStream:
    """The CSV beside a bag, at its temporary name: a full disk names ``path``."""

    def __init__(self, path: str):
        self.path = path
        self._stream = open(extra_temporary(path), 'w', encoding='utf-8')
        os.chmod(self._stream.fileno(), file_mode(path))

    @property
    def closed(self) -> bool:
        return self._stream.closed

    def write(self, text: str) -> None:
        try:
            self._stream.write(text)
        except OSError as exc:
            raise named_write_error(exc, self.path) from None

    def close(self) -> None:
        try:
            self._stream.close()
        except OSError as exc:
            raise named_write_error(exc, self.path) from None


def _skipped(summary: BagSummary) -> str:
    reasons = ', '.join(f'{n} {reason}' for reason, n in sorted(summary.skipped.items()))
    return f'{summary.skipped_total} skipped: {reasons}' if reasons else 'none read'


def account_damage(summary: BagSummary, reader, read_times, done: int) -> None:
    """Compare what was read with the metadata's count; say what was lost, and when."""
    undecodable = summary.skipped.get('undecodable', 0)
    summary.lost = max(summary.expected - done, 0) + undecodable
    if not summary.lost:
        return
    # ``read_times``: arrays (or lists) of bag times, or a Spool of them.
    parts = [np.asarray(part, dtype=np.int64) for part in read_times]
    times = np.sort(np.concatenate(parts)) if parts else np.zeros(0, np.int64)
    start = int(reader.start_time)
    end = max(int(reader.end_time), start)
    summary.lost_ranges_ns = lost_ranges(times, start, end, summary.expected - done) \
        if summary.expected > done else []


def _write_chunk(writer, outputs, encoders, corrector, times, sec, nanosec, Q,
                 series: MessageSeries, csv_stream) -> None:
    records = corrector.correct_batch(Q)
    encoded = [encoder.encode(sec, nanosec, records[:, output.start:output.stop])
               for output, encoder in zip(OUTPUTS, encoders)]
    write_many(writer, outputs, times, encoded)
    series.append(sec * 10**9 + nanosec, records[:, MAGNITUDES])
    if csv_stream is not None:
        csv_stream.write(_csv_rows(sec, nanosec, Q, records))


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

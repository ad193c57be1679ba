"""
Offline processing of recorded joint states: rosbag2 in, the node's topics out.

No rclpy here: bags are read and written with ``rosbags`` (sqlite3 or mcap storage,
found from the bag itself). The numbers come from the same place as the live node's:
:class:`~scrpe_ros.correction.PoseCorrector` (``joint_vector`` to match each message,
``correct_batch`` to evaluate a chunk of them) on the model from
:func:`scrpe_ros.pipeline.load_compiled_model`.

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
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .cdr import FixedLayoutEncoder, full_typestore, JointStateDecoder, typestore
from .storage import atomic_bag_writer, open_joint_state_bag, storage_of, write_many
from ..correction import BadJointState, PoseCorrector
from ..topics import MAGNITUDE_LABELS, OUTPUT_TOPICS, output_topics

#: Joint states per chunk: one vectorised evaluation and one encoding per chunk.
CHUNK = 4096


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
    has ``update(done, total)`` and ``close()`` (the command line's progress bar).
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
        total = sum(c.msgcount for c in connections)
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
                    if progress is not None:
                        progress.update(done, total)
                if csv_stream is not None:
                    csv_stream.close()
        finally:
            if csv_stream is not None and not csv_stream.closed:
                csv_stream.close()
            if progress is not None:
                progress.close()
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

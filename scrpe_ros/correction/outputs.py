# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The one table of outputs: what the node publishes and ``scrpe bag`` writes.

:data:`OUTPUTS` has one row per output: the topic name (relative to the node:
``~/<name>``), the message type, the pose-record fields it carries
(:class:`~scrpe_ros.evaluation.pose_record.PoseRecord`, in the message's order) and its
CSV columns. The node's publishers, ``scrpe bag``'s topics and CSV, ``scrpe replay``'s
recording and the markers all iterate it. Adding an output is one row (and, for a
message type not written yet, one encoder in :mod:`scrpe_ros.correction.cdr`).

No ROS packages here: message types are named as rosbag2 spells them.
"""

from typing import Dict, Iterator, List, NamedTuple, Sequence, Tuple

from .topics import FLOAT64_MULTI_ARRAY, MAGNITUDE_LABELS, POSE_STAMPED, TWIST_STAMPED
from ..evaluation.pose_record import PoseRecord


class Output(NamedTuple):
    """
    One output: topic ``~/<name>`` of ``msgtype``, carrying record ``fields``.

    ``fields`` are consecutive :class:`PoseRecord` fields, in the order the message
    holds them; ``csv`` the CSV columns of those fields (empty: not in the CSV), which
    are also the entry labels of a std_msgs/msg/Float64MultiArray.
    """

    name: str
    msgtype: str
    fields: Tuple[str, ...]
    csv: Tuple[str, ...] = ()

    @property
    def start(self) -> int:
        """Index of the first field in :class:`PoseRecord`."""
        return PoseRecord._fields.index(self.fields[0])

    @property
    def stop(self) -> int:
        """One past the index of the last field: the output carries record[start:stop]."""
        return self.start + len(self.fields)

    @property
    def labels(self) -> Tuple[str, ...]:
        """Names of the values (the CSV columns, or the fields): a multi-array's labels."""
        return self.csv or self.fields

    def topic(self, node_name: str = 'scrpe_node') -> str:
        """Return the absolute topic of the node named ``node_name``."""
        return f'/{node_name}/{self.name}'


class OutputTable:
    """
    The outputs, in writing order (publishers, bag connections), and the CSV's order.

    ``csv_order`` names the rows whose columns the CSV carries, in its column order.
    The rows are checked here: a row's fields are consecutive record fields, its CSV
    columns one per field, the names unique.
    """

    def __init__(self, rows: Sequence[Output], csv_order: Sequence[str]):
        self.rows = tuple(rows)
        self._by_name: Dict[str, Output] = {row.name: row for row in self.rows}
        if len(self._by_name) != len(self.rows):
            raise ValueError('output names must be unique')
        fields = PoseRecord._fields
        for row in self.rows:
            if fields[row.start:row.stop] != row.fields:
                raise ValueError(f'output {row.name}: its fields must be consecutive '
                                 f'PoseRecord fields, got {", ".join(row.fields)}')
            if row.csv and len(row.csv) != len(row.fields):
                raise ValueError(f'output {row.name}: one CSV column per field')
        with_csv = sorted(row.name for row in self.rows if row.csv)
        if sorted(csv_order) != with_csv:
            raise ValueError(f'csv_order must name each output with CSV columns once '
                             f'({", ".join(with_csv)})')
        self.csv_order = tuple(csv_order)

    def __iter__(self) -> Iterator[Output]:
        return iter(self.rows)

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, name: str) -> Output:
        return self._by_name[name]

    def topics(self, node_name: str = 'scrpe_node') -> List[Tuple[str, str]]:
        """List (topic, type) of what the node named ``node_name`` publishes."""
        return [(row.topic(node_name), row.msgtype) for row in self.rows]

    @property
    def csv_columns(self) -> Tuple[str, ...]:
        """Return the CSV's record columns (after the stamp and the joints), in order."""
        return tuple(c for name in self.csv_order for c in self[name].csv)

    @property
    def csv_indices(self) -> List[int]:
        """Return the :class:`PoseRecord` index of each of :attr:`csv_columns`."""
        return [k for name in self.csv_order
                for k in range(self[name].start, self[name].stop)]


def _pose(prefix: str) -> Tuple[str, ...]:
    return tuple(f'{prefix}_{c}' for c in ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw'))


#: What the node publishes and ``scrpe bag`` writes, in writing order.
OUTPUTS = OutputTable((
    Output('corrected_pose', POSE_STAMPED, _pose('corrected'), csv=_pose('corrected')),
    Output('nominal_pose', POSE_STAMPED, _pose('nominal'), csv=_pose('nominal')),
    Output('pose_error', TWIST_STAMPED, ('dx', 'dy', 'dz', 'rx', 'ry', 'rz')),
    Output('error_magnitude', FLOAT64_MULTI_ARRAY, ('position_error', 'orientation_error'),
           csv=MAGNITUDE_LABELS),
), csv_order=('nominal_pose', 'corrected_pose', 'error_magnitude'))

#: (topic relative to the node, type) of each output, in writing order.
OUTPUT_TOPICS = tuple((row.name, row.msgtype) for row in OUTPUTS)


def output_topics(node_name: str = 'scrpe_node') -> List[Tuple[str, str]]:
    """List (topic, type) of what the node named ``node_name`` publishes."""
    return OUTPUTS.topics(node_name)

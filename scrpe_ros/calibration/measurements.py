# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Measurement and configuration tables (CSV), read by their header.

A table has a header row, then one row per configuration (robot file units). Its
columns are found by name, in any order:

* the joints: the robot's joint names (``torso_lift_joint``, ``arm_1_joint`` ...) or
  ``q1 .. qN``;
* the measured point: ``x y z``, or the names given (``--point-columns x1 y1 z1``);
  3k names are k points of one rigid marker body (``x1 y1 z1 x2 y2 z2``), a point's
  three cells left empty in a row where it was not seen
  (:mod:`scrpe_ros.calibration.marker_bodies`);
* the measured orientation, optional: ``qx qy qz qw`` when all four are present, or the
  names given (``--orientation-columns``): four quaternion columns (x y z w), or with
  ``--orientation-form`` three: ``rpy`` roll pitch yaw (R = Rz(yaw) Ry(pitch) Rx(roll),
  as URDF writes frames) or ``rotvec`` a rotation vector (axis times angle); angles in
  rad whatever the robot file's unit, as a quaternion is unitless.

Every other column (a second marker, time stamps, a row index) is ignored and named in
:attr:`Table.ignored`, so a session file can be read as the measuring system wrote it.
Data rows are numbered from 1, the first non-empty row after the header (blank lines
are skipped, not counted), whatever columns are used.
"""

from contextlib import contextmanager
import csv
from dataclasses import dataclass
import math
from typing import Iterator, List, Optional, Sequence, Tuple

import numpy as np

from ..files import atomic_open
from ..model.description import RobotDescription
from ..model.rotations import frame_transforms, quaternion_to_rotation, rotation_exp, \
    rotation_to_quaternion

POSITION_COLUMNS = ('x', 'y', 'z')
QUATERNION_COLUMNS = ('qx', 'qy', 'qz', 'qw')
#: The forms of a measured orientation and their number of columns.
ORIENTATION_FORMS = {'quaternion': 4, 'rpy': 3, 'rotvec': 3}
#: Where the rows were measured: in a frame fixed in the cell (the tool's pose), or in
#: a frame carried by the tool (a fixed target's pose; identification's tool model).
MEASURED_IN = ('fixed', 'tool')


@dataclass
class Measurements:
    """
    Measured configurations and poses, SI.

    ``q`` (M, N); ``position`` (M, 3); ``rotation`` (M, 3, 3) or None (position only);
    ``ignored``: the columns of the file they were read from that were not used;
    ``measured_in`` (:data:`MEASURED_IN`): ``fixed``, the tool measured in a cell frame,
    or ``tool``, a fixed target measured in a frame the tool carries.
    """

    q: np.ndarray
    position: np.ndarray
    rotation: Optional[np.ndarray] = None
    ignored: Tuple[str, ...] = ()
    measured_in: str = 'fixed'
    #: A marker body of k >= 2 points: each row is one point seen in one posture,
    #: ``point`` (M,) its 0-based point, ``posture`` (M,) its 0-based data row,
    #: ``point_names`` the k points' columns (``x1 y1 z1``); None, None, () otherwise.
    point: Optional[np.ndarray] = None
    posture: Optional[np.ndarray] = None
    point_names: Tuple[str, ...] = ()
    #: The points' tool points are fitted to these rows (the fitted rows of a body,
    #: :class:`~scrpe_ros.calibration.measurement_model.MeasurementModel`).
    fit_points: bool = False

    @property
    def count(self) -> int:
        return self.q.shape[0]

    @property
    def is_body(self) -> bool:
        """Tell whether these are a marker body's rows (several points per posture)."""
        return self.point is not None

    def data_rows(self, rows: Sequence[int]) -> np.ndarray:
        """Return the 0-based data rows (postures) of measurement ``rows``."""
        rows = np.asarray(rows, dtype=int)
        return rows if self.posture is None else self.posture[rows]

    @property
    def rows_per_measurement(self) -> int:
        return 3 if self.rotation is None else 6

    def subset(self, rows: Sequence[int]) -> 'Measurements':
        """Return the measurements of ``rows`` (0-based indices)."""
        rows = np.asarray(rows, dtype=int)
        return Measurements(q=self.q[rows], position=self.position[rows],
                            rotation=None if self.rotation is None else self.rotation[rows],
                            measured_in=self.measured_in,
                            point=None if self.point is None else self.point[rows],
                            posture=None if self.posture is None else self.posture[rows],
                            point_names=self.point_names)

    def distinct_configurations(self) -> int:
        """Count the configurations that differ by more than 1e-9 (rad or m) in a joint."""
        return int(np.unique(np.round(self.q / 1e-9), axis=0).shape[0])


@dataclass
class Table:
    """A CSV read as text: the header names and the data rows (non-empty lines)."""

    path: str
    header: List[str]
    rows: List[List[str]]
    ignored: Tuple[str, ...] = ()
    #: The number of the first of :attr:`rows` among the file's data rows (from 1).
    first_row: int = 1

    def column(self, name: str) -> int:
        return self.header.index(name)

    def numbers(self, columns: Sequence[int], blank: Sequence[int] = ()) -> np.ndarray:
        """
        Return the given columns of every data row as finite floats, (rows, len(columns)).

        An empty cell of a column in ``blank`` is NaN (a point not seen), else refused.
        """
        values = np.empty((len(self.rows), len(columns)))
        blank = set(blank)
        for r, row in enumerate(self.rows):
            for k, c in enumerate(columns):
                text = row[c]
                if c in blank and not text.strip():
                    values[r, k] = np.nan
                    continue
                try:
                    value = float(text)
                except ValueError:
                    raise ValueError(f'{self.path}: data row {r + self.first_row}, column '
                                     f'{self.header[c]}: {text.strip()!r} is not a '
                                     'number') from None
                if not math.isfinite(value):
                    raise ValueError(f'{self.path}: data row {r + self.first_row}, column '
                                     f'{self.header[c]}: {text.strip()!r} is not finite')
                values[r, k] = value
        return values


def _table_rows(path: str, stream) -> Iterator[List[str]]:
    """Yield the non-empty rows of an open CSV; refuse what cannot be read, naming why."""
    try:
        for row in csv.reader(stream):
            if row and any(c.strip() for c in row):
                yield row
    except UnicodeDecodeError:
        raise ValueError(f'{path}: not a text (CSV) file') from None
    except csv.Error as exc:
        raise ValueError(f'{path}: not a CSV file ({exc})') from None


@contextmanager
def table_chunks(path: str, what: str = 'measurement',
                 chunk_rows: Optional[int] = None) -> Iterator[Tuple[Table, Iterator[Table]]]:
    """
    Open a CSV with a header as (header, chunks): memory bounded by ``chunk_rows``.

    The header is read and checked at once (the ``Table`` yielded first has no rows);
    the chunks are Tables of at most ``chunk_rows`` data rows each (all of them when
    None) whose :attr:`Table.first_row` numbers their first row in the file, checked as
    they are read (:func:`read_table` gives the same messages on the whole file).
    """
    try:
        stream = open(path, newline='', encoding='utf-8-sig')
    except FileNotFoundError:
        raise ValueError(f'{path}: no such {what} file') from None
    except IsADirectoryError:
        raise ValueError(f'{path}: a directory, not a {what} file') from None
    with stream:
        rows = _table_rows(path, stream)
        first = next(rows, None)
        if first is None:
            raise ValueError(f'{path}: empty; expected a header row and one row per '
                             'configuration')
        header = [h.strip() for h in first]
        if len(header) == 1:
            for delimiter, name in ((';', 'semicolons'), ('\t', 'tabs'), (' ', 'spaces')):
                if delimiter in first[0].strip():
                    raise ValueError(f'{path}: the header is one column separated by '
                                     f'{name}; the columns must be separated by commas')
        for name in header:
            if header.count(name) > 1:
                raise ValueError(f'{path}: column {name!r} appears twice in the header')
        head = Table(path, header, [])

        def chunks() -> Iterator[Table]:
            count = 0
            chunk = []
            for row in rows:
                count += 1
                if len(row) != len(header):
                    raise ValueError(f'{path}: data row {count}: {len(row)} columns, the '
                                     f'header has {len(header)}')
                chunk.append(row)
                if chunk_rows is not None and len(chunk) == chunk_rows:
                    yield Table(path, header, chunk, head.ignored, count - len(chunk) + 1)
                    chunk = []
            if not count:
                raise ValueError(f'{path}: no data rows after the header')
            if chunk:
                yield Table(path, header, chunk, head.ignored, count - len(chunk) + 1)
        yield head, chunks()


def read_table(path: str, what: str = 'measurement', max_rows: Optional[int] = None,
               limit_note: str = '') -> Table:
    """
    Read a CSV with a header; refuse what cannot be a table, naming the reason.

    ``max_rows``: refuse a table of more data rows (without reading the rest), the
    message ending in ``limit_note``.
    """
    chunk_rows = None if max_rows is None else max_rows + 1
    with table_chunks(path, what, chunk_rows) as (head, chunks):
        table = next(chunks)
    if max_rows is not None and len(table.rows) > max_rows:
        raise ValueError(f'{path}: more than {max_rows} data rows' + limit_note)
    return table


def joint_columns(table: Table, robot: RobotDescription) -> List[int]:
    """Return the column of each joint, in joint order: the joint names, else q1..qN."""
    n = robot.dof
    spellings = (list(robot.joint_names), [f'q{i}' for i in range(1, n + 1)])
    for spelling in spellings:
        if all(name in table.header for name in spelling):
            return [table.column(name) for name in spelling]
    closest = max(spellings, key=lambda s: sum(name in table.header for name in s))
    missing = [name for name in closest if name not in table.header]
    raise ValueError(f'{table.path}: no column for joint{"s" if len(missing) > 1 else ""} '
                     f'{" ".join(missing[:6])}{" ..." if len(missing) > 6 else ""} (header: '
                     f'{_header_text(table)}); the joint columns are the joint names '
                     f'({" ".join(robot.joint_names)}) or q1..q{n}, in any order')


def _header_text(table: Table) -> str:
    names = table.header
    return ' '.join(names[:12]) + (' ...' if len(names) > 12 else '')


def _named(table: Table, names: Sequence[str], what: str, option: str) -> List[int]:
    missing = [name for name in names if name not in table.header]
    if missing:
        raise ValueError(f'{table.path}: no {what} column {" ".join(missing)} (header: '
                         f'{_header_text(table)}); {option} names the columns to use')
    return [table.column(name) for name in names]


def _ignored(table: Table, used: Sequence[int]) -> Tuple[str, ...]:
    return tuple(name for c, name in enumerate(table.header) if c not in set(used))


def read_configurations(path: str, robot: RobotDescription) -> Tuple[np.ndarray, Table]:
    """Read the joint columns of a CSV (robot file units) -> (q SI (M, N), table)."""
    table = read_table(path, 'configuration')
    columns = joint_columns(table, robot)
    table.ignored = _ignored(table, columns)
    return robot.joints_to_si(table.numbers(columns)), table


@contextmanager
def configuration_chunks(path: str, robot: RobotDescription, chunk_rows: int
                         ) -> Iterator[Tuple[Table, Iterator[Tuple[int, np.ndarray]]]]:
    """
    :func:`read_configurations` in chunks: (header Table, iterator of (first row, q SI)).

    The header (joint columns, ignored ones) is checked on entry; each chunk holds at
    most ``chunk_rows`` configurations, checked as it is read.
    """
    with table_chunks(path, 'configuration', chunk_rows) as (head, chunks):
        columns = joint_columns(head, robot)
        head.ignored = _ignored(head, columns)
        yield head, ((chunk.first_row, robot.joints_to_si(chunk.numbers(columns)))
                     for chunk in chunks)


def read_measurements(path: str, robot: RobotDescription,
                      point_columns: Optional[Sequence[str]] = None,
                      orientation_columns: Optional[Sequence[str]] = None,
                      table: Optional[Table] = None, orientation_form: str = 'quaternion',
                      measured_in: str = 'fixed', max_rows: Optional[int] = None,
                      limit_note: str = '') -> Measurements:
    """
    Read a measurement CSV (robot file units; columns by name, module docstring).

    ``point_columns`` (3 names, default x y z; 3k a marker body,
    :func:`body_measurements`) and ``orientation_columns`` (4 names
    qx qy qz qw; default those when all four are present, else position only; 3 names
    with ``orientation_form`` rpy or rotvec). The columns not used are named in the
    result's ``ignored``; ``measured_in`` is kept in the result (:class:`Measurements`).
    ``max_rows``, ``limit_note``: as :func:`read_table`.
    """
    if orientation_form not in ORIENTATION_FORMS:
        raise ValueError(f'unknown orientation form {orientation_form!r} (expected '
                         f'{", ".join(ORIENTATION_FORMS)})')
    if measured_in not in MEASURED_IN:
        raise ValueError(f'unknown measurement frame {measured_in!r} (expected '
                         f'{", ".join(MEASURED_IN)})')
    table = table or read_table(path, max_rows=max_rows, limit_note=limit_note)
    joints = joint_columns(table, robot)
    names = tuple(point_columns or POSITION_COLUMNS)
    if len(names) % 3:
        raise ValueError(f'--point-columns takes 3 names per point (X Y Z, or X1 Y1 Z1 X2 '
                         f'Y2 Z2 ... for a marker body), got {len(names)}')
    body = len(names) > 3
    if body and (orientation_columns or orientation_form != 'quaternion'):
        raise ValueError("a marker body's points are positions: --orientation-columns "
                         'and --orientation-form do not go with several points')
    if body and measured_in != 'fixed':
        raise ValueError('a marker body is measured in a fixed frame: --measured-in tool '
                         'takes one point or pose per row')
    point = _named(table, names, 'measured point', '--point-columns X Y Z')
    width = ORIENTATION_FORMS[orientation_form]
    if orientation_columns is None and orientation_form == 'quaternion' and not body \
            and all(c in table.header for c in QUATERNION_COLUMNS):
        orientation_columns = QUATERNION_COLUMNS
    if orientation_columns is None and orientation_form != 'quaternion':
        raise ValueError(f'--orientation-form {orientation_form} needs '
                         '--orientation-columns (3 names)')
    if orientation_columns is not None and len(orientation_columns) != width:
        raise ValueError(f'--orientation-columns takes {width} names with the '
                         f'{orientation_form} form, got {len(orientation_columns)}')
    orientation = _named(table, orientation_columns, 'orientation',
                         '--orientation-columns') if orientation_columns else []
    used = joints + point + orientation
    overlap = {table.header[c] for c in used if used.count(c) > 1}
    if overlap:
        raise ValueError(f'{path}: column {sorted(overlap)[0]} is given for two roles')
    table.ignored = _ignored(table, used)
    values = table.numbers(used, blank=point if body else ())
    n = robot.dof
    q = robot.joints_to_si(values[:, :n])
    if body:
        return body_measurements(table, q, values[:, n:] * robot.length_scale, names)
    position = values[:, n:n + 3] * robot.length_scale
    rotation = None
    if orientation:
        names = ' '.join(table.header[c] for c in orientation)
        rotation = orientation_rotations(values[:, n + 3:], orientation_form, path, names)
    return Measurements(q=q, position=position, rotation=rotation, ignored=table.ignored,
                        measured_in=measured_in)


def body_measurements(table: Table, q: np.ndarray, points: np.ndarray,
                      names: Sequence[str]) -> Measurements:
    """
    Return a marker body's rows: one per point seen in each posture (:class:`Measurements`).

    ``q`` (M, N) SI, ``points`` (M, 3k) SI, NaN where a point was not seen; a point
    with some of its three cells empty, or a row with no point, is refused.
    """
    k = len(names) // 3
    seen = ~np.isnan(points.reshape(len(q), k, 3))
    partial = np.flatnonzero((seen.any(axis=2) & ~seen.all(axis=2)).any(axis=1))
    labels = tuple(' '.join(names[3 * j:3 * j + 3]) for j in range(k))
    if partial.size:
        r = partial[0]
        j = int(np.flatnonzero(seen[r].any(axis=1) & ~seen[r].all(axis=1))[0])
        raise ValueError(f'{table.path}: data row {r + table.first_row}: point {labels[j]} '
                         'has some cells empty; leave all three empty when the point '
                         'was not seen')
    seen = seen.all(axis=2)
    none = np.flatnonzero(~seen.any(axis=1))
    if none.size:
        raise ValueError(f'{table.path}: data row {none[0] + table.first_row}: no point '
                         f'measured (the cells of {" ".join(names)} are all empty)')
    posture, point = np.nonzero(seen)
    return Measurements(q=q[posture], position=points.reshape(len(q), k, 3)[posture, point],
                        ignored=table.ignored, point=point, posture=posture,
                        point_names=labels)


def orientation_rotations(values: np.ndarray, form: str, path: str = '',
                          names: str = '') -> np.ndarray:
    """
    Rotation matrices (M, 3, 3) of orientation columns (M, 3 or 4) in ``form``.

    quaternion (x y z w, normalised; refused when a norm is off 1 by more than 1e-3),
    rpy (roll pitch yaw, R = Rz(yaw) Ry(pitch) Rx(roll)) or rotvec (axis times angle);
    angles in rad, whatever the robot file's angle unit (as a quaternion is unitless).
    """
    if form == 'quaternion':
        norms = np.linalg.norm(values, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-3)
        if bad.size:
            raise ValueError(f'{path}: data row {bad[0] + 1}: quaternion {names} has norm '
                             f'{norms[bad[0]]:.6g}, expected 1')
        return quaternion_to_rotation(values / norms[:, None])
    if form == 'rpy':
        return frame_transforms(np.hstack([np.zeros_like(values), values]))[:, :3, :3]
    return rotation_exp(values)


def write_measurements(path: str, robot: RobotDescription, data: Measurements) -> None:
    """
    Write measurements as CSV in robot file units (temporary file + rename).

    A marker body's rows (:class:`Measurements` ``point``) are written one row a
    posture, its points' columns (``x1 y1 z1 x2 ...``) left empty where not seen.
    """
    header = list(robot.joint_names) + list(POSITION_COLUMNS)
    columns = [robot.joints_from_si(data.q), data.position / robot.length_scale]
    if data.is_body:
        postures = int(data.posture.max()) + 1
        q = np.empty((postures, robot.dof))
        q[data.posture] = data.q
        points = np.full((postures, len(data.point_names), 3), np.nan)
        points[data.posture, data.point] = data.position
        header = list(robot.joint_names) + [n for label in data.point_names
                                            for n in label.split()]
        columns = [robot.joints_from_si(q),
                   points.reshape(postures, -1) / robot.length_scale]
    if data.rotation is not None:
        header += list(QUATERNION_COLUMNS)
        columns.append(rotation_to_quaternion(data.rotation))
    table = np.hstack(columns)
    with atomic_open(path, newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows([['' if np.isnan(v) else repr(float(v)) for v in row]
                          for row in table])

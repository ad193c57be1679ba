"""
Measurement and configuration tables (CSV), read by their header.

A table has a header row, then one row per configuration (robot file units). Its
columns are found by name, in any order:

* the joints: the robot's joint names (``torso_lift_joint``, ``arm_1_joint`` ...) or
  ``q1 .. qN``;
* the measured point: ``x y z``, or the names given (``--point-columns x1 y1 z1``);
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

import csv
from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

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

    @property
    def count(self) -> int:
        return self.q.shape[0]

    @property
    def rows_per_measurement(self) -> int:
        return 3 if self.rotation is None else 6

    def subset(self, rows: Sequence[int]) -> 'Measurements':
        """Return the measurements of ``rows`` (0-based indices)."""
        rows = np.asarray(rows, dtype=int)
        return Measurements(q=self.q[rows], position=self.position[rows],
                            rotation=None if self.rotation is None else self.rotation[rows],
                            measured_in=self.measured_in)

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

    def column(self, name: str) -> int:
        return self.header.index(name)

    def numbers(self, columns: Sequence[int]) -> np.ndarray:
        """Return the given columns of every data row as finite floats, (rows, len(columns))."""
        values = np.empty((len(self.rows), len(columns)))
        for r, row in enumerate(self.rows):
            for k, c in enumerate(columns):
                text = row[c]
                try:
                    value = float(text)
                except ValueError:
                    raise ValueError(f'{self.path}: data row {r + 1}, column '
                                     f'{self.header[c]}: {text.strip()!r} is not a '
                                     'number') from None
                if not math.isfinite(value):
                    raise ValueError(f'{self.path}: data row {r + 1}, column '
                                     f'{self.header[c]}: {text.strip()!r} is not finite')
                values[r, k] = value
        return values


def read_table(path: str, what: str = 'measurement') -> Table:
    """Read a CSV with a header; refuse what cannot be a table, naming the reason."""
    try:
        with open(path, newline='', encoding='utf-8-sig') as stream:
            rows = [row for row in csv.reader(stream) if row and any(c.strip() for c in row)]
    except FileNotFoundError:
        raise ValueError(f'{path}: no such {what} file') from None
    except IsADirectoryError:
        raise ValueError(f'{path}: a directory, not a {what} file') from None
    except UnicodeDecodeError:
        raise ValueError(f'{path}: not a text (CSV) file') from None
    except csv.Error as exc:
        raise ValueError(f'{path}: not a CSV file ({exc})') from None
    if not rows:
        raise ValueError(f'{path}: empty; expected a header row and one row per '
                         'configuration')
    header = [h.strip() for h in rows[0]]
    if len(header) == 1:
        for delimiter, name in ((';', 'semicolons'), ('\t', 'tabs'), (' ', 'spaces')):
            if delimiter in rows[0][0].strip():
                raise ValueError(f'{path}: the header is one column separated by {name}; '
                                 'the columns must be separated by commas')
    for name in header:
        if header.count(name) > 1:
            raise ValueError(f'{path}: column {name!r} appears twice in the header')
    data = rows[1:]
    for r, row in enumerate(data, start=1):
        if len(row) != len(header):
            raise ValueError(f'{path}: data row {r}: {len(row)} columns, the header has '
                             f'{len(header)}')
    if not data:
        raise ValueError(f'{path}: no data rows after the header')
    return Table(path, header, data)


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


def read_measurements(path: str, robot: RobotDescription,
                      point_columns: Optional[Sequence[str]] = None,
                      orientation_columns: Optional[Sequence[str]] = None,
                      table: Optional[Table] = None, orientation_form: str = 'quaternion',
                      measured_in: str = 'fixed') -> Measurements:
    """
    Read a measurement CSV (robot file units; columns by name, module docstring).

    ``point_columns`` (3 names, default x y z) and ``orientation_columns`` (4 names
    qx qy qz qw; default those when all four are present, else position only; 3 names
    with ``orientation_form`` rpy or rotvec). The columns not used are named in the
    result's ``ignored``; ``measured_in`` is kept in the result (:class:`Measurements`).
    """
    if orientation_form not in ORIENTATION_FORMS:
        raise ValueError(f'unknown orientation form {orientation_form!r} (expected '
                         f'{", ".join(ORIENTATION_FORMS)})')
    if measured_in not in MEASURED_IN:
        raise ValueError(f'unknown measurement frame {measured_in!r} (expected '
                         f'{", ".join(MEASURED_IN)})')
    table = table or read_table(path)
    joints = joint_columns(table, robot)
    point = _named(table, point_columns or POSITION_COLUMNS, 'measured point',
                   '--point-columns X Y Z')
    width = ORIENTATION_FORMS[orientation_form]
    if orientation_columns is None and orientation_form == 'quaternion' \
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
    values = table.numbers(used)
    n = robot.dof
    q = robot.joints_to_si(values[:, :n])
    position = values[:, n:n + 3] * robot.length_scale
    rotation = None
    if orientation:
        names = ' '.join(table.header[c] for c in orientation)
        rotation = orientation_rotations(values[:, n + 3:], orientation_form, path, names)
    return Measurements(q=q, position=position, rotation=rotation, ignored=table.ignored,
                        measured_in=measured_in)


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
    """Write measurements as CSV in robot file units (temporary file + rename)."""
    header = list(robot.joint_names) + list(POSITION_COLUMNS)
    columns = [robot.joints_from_si(data.q), data.position / robot.length_scale]
    if data.rotation is not None:
        header += list(QUATERNION_COLUMNS)
        columns.append(rotation_to_quaternion(data.rotation))
    table = np.hstack(columns)
    with atomic_open(path, newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows([[repr(float(v)) for v in row] for row in table])

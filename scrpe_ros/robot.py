"""
Robot description and error parameters, read from YAML and validated.

Everything inside the package is SI (metres, radians); the units a robot file was
written in are kept on the description so that the command line can speak them back.
Every problem with a file is a :class:`RobotFileError` (a ``ValueError``) whose
message is one line naming the file, the joint and the field.
"""

from dataclasses import dataclass, field
import math
import os
from typing import Optional, Sequence, Tuple

import numpy as np
import yaml

from .files import atomic_open

LENGTH_UNITS = {'m': 1.0, 'mm': 1e-3, 'cm': 1e-2, 'inch': 0.0254}
ANGLE_UNITS = {'rad': 1.0, 'deg': math.pi / 180.0}
JOINT_TYPES = ('revolute', 'prismatic')
#: The five error parameters of a link (Hayati / Veitschegger-Wu model), in this order.
ERROR_KEYS = ('theta', 'd', 'a', 'alpha', 'beta')
ANGLE_KEYS = frozenset(('theta', 'alpha', 'beta'))
_JOINT_KEYS = frozenset(('name', 'type') + ERROR_KEYS)
_ROBOT_KEYS = frozenset(('name', 'units', 'joints', 'errors'))


class RobotFileError(ValueError):
    """A robot or error-parameter file that cannot be used; the message is one line."""


@dataclass(frozen=True)
class Joint:
    """
    One classic DH joint/link (Eq. 4), SI units.

    For a revolute joint ``theta`` is the offset added to the joint variable; for a
    prismatic joint ``d`` is.
    """

    name: str
    type: str  # noqa: A003 (the schema's name)
    theta: float
    d: float
    a: float
    alpha: float
    beta: float = 0.0

    @property
    def revolute(self) -> bool:
        return self.type == 'revolute'

    def parameters(self) -> Tuple[float, float, float, float, float]:
        """Nominal (theta, d, a, alpha, beta) in metres and radians."""
        return (self.theta, self.d, self.a, self.alpha, self.beta)


@dataclass(frozen=True)
class RobotDescription:
    """A serial robot in classic DH form, base to tip, SI units inside."""

    name: str
    joints: Tuple[Joint, ...]
    length_unit: str = 'm'
    angle_unit: str = 'rad'
    source: str = ''
    errors: Optional[np.ndarray] = field(default=None, compare=False, repr=False)

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> Tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def length_scale(self) -> float:
        """Metres per robot-file length unit."""
        return LENGTH_UNITS[self.length_unit]

    @property
    def angle_scale(self) -> float:
        """Radians per robot-file angle unit."""
        return ANGLE_UNITS[self.angle_unit]

    def joint_scales(self) -> np.ndarray:
        """SI per file unit for each joint variable (angle or length), shape (N,)."""
        return np.array([self.angle_scale if j.revolute else self.length_scale
                         for j in self.joints])

    def error_scales(self) -> np.ndarray:
        """SI per file unit for each error parameter, shape (N, 5)."""
        row = [self.angle_scale if k in ANGLE_KEYS else self.length_scale
               for k in ERROR_KEYS]
        return np.tile(row, (self.dof, 1))

    def joints_to_si(self, values: Sequence[float]) -> np.ndarray:
        """Joint values in file units -> SI, shape (..., N)."""
        return np.asarray(values, dtype=float) * self.joint_scales()

    def joints_from_si(self, values: Sequence[float]) -> np.ndarray:
        """Joint values in SI -> file units, shape (..., N)."""
        return np.asarray(values, dtype=float) / self.joint_scales()

    def structure(self) -> dict:
        """Describe what the derived model depends on, JSON-ready."""
        return {'joints': [{'type': j.type, 'theta': j.theta, 'd': j.d, 'a': j.a,
                            'alpha': j.alpha, 'beta': j.beta} for j in self.joints]}

    def to_yaml_dict(self) -> dict:
        """Return the robot as a robot-file mapping in its own units (round-trips)."""
        ls, an = self.length_scale, self.angle_scale
        joints = []
        for j in self.joints:
            entry = {'name': j.name, 'type': j.type,
                     'theta': _clean(j.theta / an), 'd': _clean(j.d / ls),
                     'a': _clean(j.a / ls), 'alpha': _clean(j.alpha / an)}
            if j.beta:
                entry['beta'] = _clean(j.beta / an)
            joints.append(entry)
        return {'name': self.name,
                'units': {'length': self.length_unit, 'angle': self.angle_unit},
                'joints': joints}


def _clean(value: float) -> float:
    """Round away unit-conversion noise (1e-12 relative) so files stay readable."""
    rounded = round(value, 10)
    return 0.0 if rounded == 0 else rounded


def _fail(path: str, where: str, message: str) -> RobotFileError:
    prefix = f'{path}: ' if not where else f'{path}: {where}: '
    return RobotFileError(prefix + message)


def _read_yaml(path: str, what: str):
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except FileNotFoundError:
        raise RobotFileError(f'{path}: no such {what} file') from None
    except IsADirectoryError:
        raise RobotFileError(f'{path}: is a directory, not a {what} file') from None
    except OSError as exc:
        raise RobotFileError(f'{path}: cannot read: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = f' (line {mark.line + 1})' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or 'invalid syntax'
        raise RobotFileError(f'{path}: not valid YAML{line}: {problem}') from None


def _number(path: str, where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(path, where, f'{key} must be a number, got {value!r}')
    if not math.isfinite(value):
        raise _fail(path, where, f'{key} must be finite, got {value!r}')
    return float(value)


def _units(path: str, units) -> Tuple[str, str]:
    if units is None:
        return 'm', 'rad'
    if not isinstance(units, dict):
        raise _fail(path, 'units', 'must be a mapping like {length: m, angle: rad}')
    unknown = set(units) - {'length', 'angle'}
    if unknown:
        raise _fail(path, 'units', f'unknown key {sorted(map(str, unknown))[0]!r} '
                    '(expected length, angle)')
    length = units.get('length', 'm')
    angle = units.get('angle', 'rad')
    if not isinstance(length, str) or length not in LENGTH_UNITS:
        raise _fail(path, 'units', f'unknown length unit {length!r} '
                    f'(expected one of {", ".join(LENGTH_UNITS)})')
    if not isinstance(angle, str) or angle not in ANGLE_UNITS:
        raise _fail(path, 'units', f'unknown angle unit {angle!r} '
                    f'(expected one of {", ".join(ANGLE_UNITS)})')
    return length, angle


def _joint(path: str, index: int, entry, length_scale: float, angle_scale: float,
           names: set) -> Joint:
    where = f'joint {index + 1}'
    if not isinstance(entry, dict):
        raise _fail(path, where, 'must be a mapping with type, theta, d, a, alpha')
    name = entry.get('name', f'joint{index + 1}')
    if not isinstance(name, str) or not name:
        raise _fail(path, where, f'name must be a non-empty string, got {name!r}')
    where = f'joint {index + 1} ({name})'
    if name in names:
        raise _fail(path, where, 'name is used by an earlier joint')
    names.add(name)
    unknown = set(entry) - _JOINT_KEYS
    if unknown:
        raise _fail(path, where, f'unknown key {sorted(map(str, unknown))[0]!r} '
                    f'(expected {", ".join(sorted(_JOINT_KEYS))})')
    joint_type = entry.get('type')
    if joint_type not in JOINT_TYPES:
        raise _fail(path, where, f'type: unknown joint type {joint_type!r} '
                    '(expected revolute or prismatic)')
    values = {}
    for key in ERROR_KEYS:
        if key not in entry:
            if key == 'beta':
                values[key] = 0.0
                continue
            raise _fail(path, where, f'{key}: missing')
        scale = angle_scale if key in ANGLE_KEYS else length_scale
        values[key] = _number(path, where, key, entry[key]) * scale
    return Joint(name=name, type=joint_type, **values)


def parse_errors(path: str, rows, robot: RobotDescription) -> np.ndarray:
    """Validate error rows (file units) for ``robot``; return SI array (N, 5)."""
    if not isinstance(rows, list):
        raise _fail(path, 'errors', 'must be a list with one mapping per joint')
    if len(rows) != robot.dof:
        raise _fail(path, 'errors', f'has {len(rows)} rows, the robot '
                    f'{robot.name!r} has {robot.dof} joints')
    out = np.zeros((robot.dof, 5))
    for i, row in enumerate(rows):
        where = f'errors row {i + 1} ({robot.joints[i].name})'
        if row is None:
            continue
        if not isinstance(row, dict):
            raise _fail(path, where, 'must be a mapping with keys from '
                        + ', '.join(ERROR_KEYS))
        for key, value in row.items():
            if key not in ERROR_KEYS:
                raise _fail(path, where, f'unknown key {key!r} '
                            f'(expected {", ".join(ERROR_KEYS)})')
            out[i, ERROR_KEYS.index(key)] = _number(path, where, key, value)
    return out * robot.error_scales()


def parse_robot(path: str, data) -> RobotDescription:
    """Validate a loaded robot mapping; ``path`` is used in messages only."""
    if not isinstance(data, dict):
        raise _fail(path, '', 'must be a mapping with name and joints')
    unknown = set(data) - _ROBOT_KEYS
    if unknown:
        raise _fail(path, '', f'unknown key {sorted(map(str, unknown))[0]!r} '
                    f'(expected {", ".join(sorted(_ROBOT_KEYS))})')
    default_name = os.path.splitext(os.path.basename(path))[0] or 'robot'
    name = data.get('name', default_name)
    if not isinstance(name, str) or not name:
        raise _fail(path, 'name', f'must be a non-empty string, got {name!r}')
    length_unit, angle_unit = _units(path, data.get('units'))
    joints_data = data.get('joints')
    if not isinstance(joints_data, list) or not joints_data:
        raise _fail(path, 'joints', 'must be a non-empty list, one entry per joint')
    names: set = set()
    joints = tuple(_joint(path, i, entry, LENGTH_UNITS[length_unit],
                          ANGLE_UNITS[angle_unit], names)
                   for i, entry in enumerate(joints_data))
    robot = RobotDescription(name=name, joints=joints, length_unit=length_unit,
                             angle_unit=angle_unit, source=path)
    if 'errors' in data:
        errors = parse_errors(path, data['errors'], robot)
        robot = RobotDescription(name=name, joints=joints, length_unit=length_unit,
                                 angle_unit=angle_unit, source=path, errors=errors)
    return robot


def load_robot(path: str) -> RobotDescription:
    """Read and validate a robot YAML file (schema in README)."""
    return parse_robot(path, _read_yaml(path, 'robot'))


def load_errors(path: str, robot: RobotDescription) -> np.ndarray:
    """Read an error-parameter YAML (``errors:`` list in ``robot``'s units) -> SI (N, 5)."""
    data = _read_yaml(path, 'error-parameter')
    if not isinstance(data, dict) or 'errors' not in data:
        raise _fail(path, '', 'must be a mapping with an errors: list')
    unknown = set(data) - {'errors', 'name', 'robot', 'units'}
    if unknown:
        raise _fail(path, '', f'unknown key {sorted(map(str, unknown))[0]!r} '
                    '(expected errors)')
    robot_units = (robot.length_unit, robot.angle_unit)
    if 'units' in data and _units(path, data['units']) != robot_units:
        raise _fail(path, 'units', "differ from the robot file's "
                    f'({robot.length_unit}, {robot.angle_unit}); errors are '
                    "written in the robot file's units")
    return parse_errors(path, data['errors'], robot)


def errors_to_yaml_dict(robot: RobotDescription, errors: np.ndarray) -> dict:
    """SI errors (N, 5) -> an error-file mapping in the robot's units."""
    values = np.asarray(errors, dtype=float) / robot.error_scales()
    rows = []
    for row in values:
        rows.append({k: float(f'{v:.12g}') for k, v in zip(ERROR_KEYS, row) if v != 0})
    return {'errors': rows}


def errors_file_data(robot: RobotDescription, errors: np.ndarray) -> dict:
    """SI errors (N, 5) -> a whole errors file: ``robot``, ``units`` and ``errors``."""
    data = {'robot': robot.name,
            'units': {'length': robot.length_unit, 'angle': robot.angle_unit}}
    data.update(errors_to_yaml_dict(robot, errors))
    return data


def yaml_text(data: dict, header: str = '') -> str:
    """Return ``data`` as YAML, after ``header`` as comment lines."""
    comments = ''.join(f'# {line}\n' for line in header.splitlines())
    return comments + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def write_yaml_atomic(path: str, data: dict, header: str = '') -> None:
    """Write ``data`` as YAML to ``path`` through a temporary file and a rename."""
    with atomic_open(path, encoding='utf-8') as stream:
        stream.write(yaml_text(data, header))


def zero_errors(robot: RobotDescription) -> np.ndarray:
    """All-zero error parameters, shape (N, 5)."""
    return np.zeros((robot.dof, 5))


#: The small-error bounds (the node's ``max_error_length`` m, ``max_error_angle`` rad
#: defaults): beyond them the first- and second-order models (Eqs. 15, 16) stop being
#: good approximations of the perturbed pose.
MAX_ERROR_LENGTH = 0.05
MAX_ERROR_ANGLE = 0.1


@dataclass(frozen=True)
class BoundViolation:
    """An error parameter beyond its small-error bound (SI values)."""

    joint: int  # 0-based
    key: str    # one of ERROR_KEYS
    value: float
    bound: float
    bound_name: str  # max_error_length or max_error_angle

    @property
    def unit(self) -> str:
        return 'rad' if self.key in ANGLE_KEYS else 'm'


def small_error_violations(errors: np.ndarray, max_error_length: float = MAX_ERROR_LENGTH,
                           max_error_angle: float = MAX_ERROR_ANGLE) -> list:
    """
    Return the entries of SI errors (N, 5) beyond the small-error bound, base to tip.

    The bound is ``max_error_length`` (m) for d and a and ``max_error_angle`` (rad) for
    theta, alpha and beta. The one check of the bound: the node refuses such values,
    the command line warns about them.
    """
    out = []
    for joint, row in enumerate(np.asarray(errors, dtype=float)):
        for key, value in zip(ERROR_KEYS, row.tolist()):
            angle = key in ANGLE_KEYS
            bound = max_error_angle if angle else max_error_length
            if abs(value) > bound:
                out.append(BoundViolation(joint, key, value, bound,
                                          'max_error_angle' if angle else
                                          'max_error_length'))
    return out


def describe_violations(robot: RobotDescription, violations: Sequence[BoundViolation]) -> str:
    """Say in one line, in the robot's units, which errors are beyond the bound."""
    first = violations[0]
    scale = robot.angle_scale if first.key in ANGLE_KEYS else robot.length_scale
    unit = robot.angle_unit if first.key in ANGLE_KEYS else robot.length_unit
    more = f' (and {len(violations) - 1} more)' if len(violations) > 1 else ''
    return (f'{first.key}{first.joint + 1} = {first.value / scale:g} {unit} is beyond the '
            f'small-error bound {first.bound / scale:g} {unit}{more}; the model is not '
            'valid there')

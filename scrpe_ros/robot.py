"""
Robot description and error parameters, read from YAML and validated.

Everything inside the package is SI (metres, radians); the units a robot file was
written in are kept on the description so that the command line can speak them back.
Every problem with a file is a :class:`RobotFileError` (a ``ValueError``) whose
message is one line naming the file, the joint and the field.

The pose of a robot is T = base . A_1 ... A_N . tool: ``base`` (world/measurement
frame -> robot base) and ``tool`` (flange -> tool point) are fixed :class:`Frame`
transforms, identity when the file has none. A modified-DH (Craig) table is
converted exactly on loading into a classic DH chain and a base transform
(:func:`mdh_to_dh`), so everything after loading sees classic DH only.

Error parameters (call convention, written down once): the full set is a flat vector
of length 5N + 12, SI,

    [Dtheta1, Dd1, Da1, Dalpha1, Dbeta1, ..., DbetaN,
     base x, y, z, rx, ry, rz, tool x, y, z, rx, ry, rz]

(:func:`error_parameter_names`); an (N, 5) array is the same with zero base and tool
errors, and is accepted everywhere. :class:`scrpe_ros.errors.ErrorLayout` owns this
layout (:attr:`RobotDescription.layout`): every module reads it from there.

The perturbed pose is

    T = base . D(e_base) . A_1(m_1 + Dm_1) ... A_N(m_N + Dm_N) . tool . D(e_tool),
    D(x, y, z, rx, ry, rz) = Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx),

that is, each frame error is a small displacement of that frame in its own axes,
in the same {xyz, rpy} form as the frames themselves.
"""

from dataclasses import dataclass, field, replace
import functools
import hashlib
import json
import math
import os
import re
from typing import Optional, Sequence, Tuple

import numpy as np
import yaml

from .errors import ANGLE_KEYS, ERROR_KEYS, ErrorLayout, FRAME_ERROR_KEYS, FRAMES, \
    MAX_ERROR_ANGLE, MAX_ERROR_LENGTH
from .files import atomic_open
from .rotations import frame_transforms, rpy_from_rotation

LENGTH_UNITS = {'m': 1.0, 'mm': 1e-3, 'cm': 1e-2, 'inch': 0.0254}
ANGLE_UNITS = {'rad': 1.0, 'deg': math.pi / 180.0}
JOINT_TYPES = ('revolute', 'prismatic')
CONVENTIONS = ('dh', 'mdh')
_JOINT_KEYS = frozenset(('name', 'type', 'limits') + ERROR_KEYS)
_ROBOT_KEYS = frozenset(('name', 'units', 'convention', 'base', 'tool', 'frames', 'joints',
                         'errors', 'base_error', 'tool_error'))
#: The frame names a robot file may give (``frames: {base: NAME, tool: NAME}``).
FRAME_NAME_KEYS = ('base', 'tool')
_ERROR_FILE_KEYS = frozenset(('errors', 'base_error', 'tool_error', 'name', 'robot',
                              'fingerprint', 'units'))


class RobotFileError(ValueError):
    """A robot or error-parameter file that cannot be used; the message is one line."""


class ErrorsForAnotherRobot(RobotFileError):
    """An errors file whose ``fingerprint:`` is not the robot's (:func:`robot_fingerprint`)."""


def frame_matrix(xyz: Sequence[float], rpy: Sequence[float]) -> np.ndarray:
    """Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll) as a 4x4 (SI), rpy = (roll, pitch, yaw)."""
    return frame_transforms(list(xyz) + list(rpy))


@dataclass(frozen=True)
class Frame:
    """A fixed transform Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll); SI (m, rad)."""

    xyz: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """Return the 4x4 homogeneous transform."""
        return frame_matrix(self.xyz, self.rpy)

    @staticmethod
    def from_matrix(T: np.ndarray) -> 'Frame':
        """Return the frame of a rigid 4x4 (rpy extracted, yaw = 0 at gimbal lock)."""
        T = np.asarray(T, dtype=float)
        return Frame(tuple(float(x) for x in T[:3, 3]), rpy_from_rotation(T[:3, :3]))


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
    #: (lower, upper) joint value limits in SI, or None (unlimited).
    limits: Optional[Tuple[float, float]] = None

    @property
    def revolute(self) -> bool:
        return self.type == 'revolute'

    def parameters(self) -> Tuple[float, float, float, float, float]:
        """Nominal (theta, d, a, alpha, beta) in metres and radians."""
        return (self.theta, self.d, self.a, self.alpha, self.beta)


@dataclass(frozen=True)
class RobotDescription:
    """
    A serial robot in classic DH form, base to tip, SI units inside.

    ``base`` and ``tool`` are None when the file has none (identity transforms);
    ``errors`` is the file's errors (SI, as :func:`parse_errors` returns them) or None.
    ``base_frame`` / ``tool_frame``: the names of the frame the pose is in and of the
    frame it is the pose of (the file's ``frames:``, a URDF's links), '' when unnamed.
    """

    name: str
    joints: Tuple[Joint, ...]
    length_unit: str = 'm'
    angle_unit: str = 'rad'
    source: str = ''
    errors: Optional[np.ndarray] = field(default=None, compare=False, repr=False)
    base: Optional[Frame] = None
    tool: Optional[Frame] = None
    base_frame: str = ''
    tool_frame: str = ''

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

    @property
    def has_frames(self) -> bool:
        """Tell whether the file gives a base or a tool transform."""
        return self.base is not None or self.tool is not None

    def base_matrix(self) -> np.ndarray:
        """Return the base transform, 4x4 (identity when there is none)."""
        return np.eye(4) if self.base is None else self.base.matrix()

    def tool_matrix(self) -> np.ndarray:
        """Return the tool transform, 4x4 (identity when there is none)."""
        return np.eye(4) if self.tool is None else self.tool.matrix()

    @functools.cached_property
    def layout(self) -> ErrorLayout:
        """Return the layout of this robot's error vector (:mod:`scrpe_ros.errors`)."""
        return ErrorLayout(self.joint_names, self.length_scale, self.angle_scale)

    @property
    def error_count(self) -> int:
        """Length of the full error vector: 5N + 12."""
        return self.layout.size

    def error_scales(self) -> np.ndarray:
        """SI per file unit for each link error parameter, shape (N, 5)."""
        return self.layout.link_scales()

    def error_vector_scales(self) -> np.ndarray:
        """SI per file unit for each entry of the full error vector, shape (5N + 12,)."""
        return self.layout.scales()

    def error_vector(self, errors=None) -> np.ndarray:
        """
        Return the full error vector (5N + 12,) of ``errors``: None, (N, 5) or (5N + 12,).

        An (N, 5) array gets zero base and tool errors (see the module docstring).
        """
        return self.layout.vector(errors)

    def split_errors(self, errors) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(link errors (N, 5), base error (6,), tool error (6,)) of any error form."""
        return self.layout.split(self.layout.vector(errors))

    @property
    def reach(self) -> float:
        """Sum of |a| + |d| over the links plus the tool offset (m): the arm's length scale."""
        tool = float(np.linalg.norm(self.tool.xyz)) if self.tool is not None else 0.0
        return float(sum(abs(j.a) + abs(j.d) for j in self.joints)) + tool or 1.0

    def joint_ranges(self) -> np.ndarray:
        """
        (low, high) of each joint value (SI), shape (N, 2): the workspace sampled.

        A joint's ``limits`` where it has them; else revolute [-pi, pi), prismatic
        [0, reach / 2].
        """
        out = np.empty((self.dof, 2))
        for i, joint in enumerate(self.joints):
            if joint.limits is not None:
                out[i] = joint.limits
            elif joint.revolute:
                out[i] = (-math.pi, math.pi)
            else:
                out[i] = (0.0, self.reach / 2)
        return out

    def sample_configurations(self, samples: int, seed: int = 0) -> np.ndarray:
        """Draw joint values (SI, (samples, N)) uniformly within :meth:`joint_ranges`."""
        rng = np.random.default_rng(seed)
        ranges = self.joint_ranges()
        span = ranges[:, 1] - ranges[:, 0]
        return ranges[:, 0] + span * rng.random((samples, self.dof))

    def joints_to_si(self, values: Sequence[float]) -> np.ndarray:
        """Joint values in file units -> SI, shape (..., N)."""
        return np.asarray(values, dtype=float) * self.joint_scales()

    def joints_from_si(self, values: Sequence[float]) -> np.ndarray:
        """Joint values in SI -> file units, shape (..., N)."""
        return np.asarray(values, dtype=float) / self.joint_scales()

    def structure(self) -> dict:
        """Describe what the derived model depends on, JSON-ready."""
        def frame(f):
            return None if f is None else {'xyz': list(f.xyz), 'rpy': list(f.rpy)}

        return {'joints': [{'type': j.type, 'theta': j.theta, 'd': j.d, 'a': j.a,
                            'alpha': j.alpha, 'beta': j.beta,
                            'limits': None if j.limits is None else list(j.limits)}
                           for j in self.joints],
                'base': frame(self.base), 'tool': frame(self.tool)}

    def frames_entry(self) -> dict:
        """Return ``{'frames': {base: NAME, tool: NAME}}`` for the names given, or {}."""
        given = (('base', self.base_frame), ('tool', self.tool_frame))
        names = {key: name for key, name in given if name}
        return {'frames': names} if names else {}

    def to_yaml_dict(self) -> dict:
        """
        Return the robot as a robot-file mapping in its own units (round-trips).

        Always classic DH (a modified-DH file comes back as its exact DH form).
        """
        ls, an = self.length_scale, self.angle_scale
        out = {'name': self.name,
               'units': {'length': self.length_unit, 'angle': self.angle_unit}}
        for key, frame in (('base', self.base), ('tool', self.tool)):
            if frame is not None:
                out[key] = {'xyz': [_clean(x / ls) for x in frame.xyz],
                            'rpy': [_clean(x / an) for x in frame.rpy]}
        out.update(self.frames_entry())
        joints = []
        for j in self.joints:
            entry = {'name': j.name, 'type': j.type,
                     'theta': _clean(j.theta / an), 'd': _clean(j.d / ls),
                     'a': _clean(j.a / ls), 'alpha': _clean(j.alpha / an)}
            if j.beta:
                entry['beta'] = _clean(j.beta / an)
            if j.limits is not None:
                scale = an if j.revolute else ls
                entry['limits'] = [_clean(x / scale) for x in j.limits]
            joints.append(entry)
        out['joints'] = joints
        return out


def output_frame(robot: Optional['RobotDescription'], override: str = '') -> str:
    """
    Return the frame the outputs are in: the one rule of the node and ``scrpe bag``.

    ``override`` (the node's ``base_frame``, ``--base-frame``) when given, else the
    robot's base frame (a robot file's ``frames.base``, a URDF's base link), else
    ``base_link``.
    """
    return override or (robot.base_frame if robot is not None else '') or 'base_link'


def error_parameter_names(robot: 'RobotDescription') -> list:
    """
    Names of the full error vector's entries, in order (see the module docstring).

    theta1, d1, a1, alpha1, beta1, ..., betaN, base_x, base_y, base_z, base_rx,
    base_ry, base_rz, tool_x, ..., tool_rz; the model's symbols are these with a D
    in front (Dtheta1, Dbase_x).
    """
    return list(robot.layout.names)


def mdh_to_dh(joints: Sequence[Joint]) -> Tuple[Joint, ...]:
    """
    Convert a modified-DH (Craig) chain exactly into classic DH joints and a base.

    Craig's A_i = Rot(x, alpha_{i-1}) Trans(a_{i-1}, 0, 0) Rot(z, theta_i)
    Trans(0, 0, d_i), with row i holding (a_{i-1}, alpha_{i-1}, theta_i, d_i).
    Regrouped, prod_i A_i = X_1 . prod_i [Z_i X_{i+1}] with Z_i = Rot(z, theta_i)
    Trans(0, 0, d_i) and X_i = Trans(a, 0, 0) Rot(x, alpha) of row i (X_{N+1} = I):
    classic DH link i keeps theta_i and d_i and takes a and alpha from row i + 1
    (zero for the last link). Returns (DH joints, X_1 as a 4x4).
    """
    out = []
    for i, joint in enumerate(joints):
        following = joints[i + 1] if i + 1 < len(joints) else None
        out.append(Joint(name=joint.name, type=joint.type, theta=joint.theta, d=joint.d,
                         a=following.a if following else 0.0,
                         alpha=following.alpha if following else 0.0,
                         limits=joint.limits))
    first = joints[0]
    X = np.eye(4)
    ca, sa = math.cos(first.alpha), math.sin(first.alpha)
    X[:3, :3] = [[1, 0, 0], [0, ca, -sa], [0, sa, ca]]
    X[0, 3] = first.a
    return tuple(out), X


def _clean(value: float) -> float:
    """Round away unit-conversion noise (1e-12 relative) so files stay readable."""
    rounded = round(value, 10)
    return 0.0 if rounded == 0 else rounded


def _fail(path: str, where: str, message: str) -> RobotFileError:
    prefix = f'{path}: ' if not where else f'{path}: {where}: '
    return RobotFileError(prefix + message)


#: Largest robot or error file read, bytes: a robot file is a few KB; this keeps a
#: mistaken path (a bag, a log) from taking minutes and gigabytes to be refused.
MAX_FILE_BYTES = 1 << 20
#: Most joints of a robot, for every command, the node and URDF import alike: the
#: compiled model, its Jacobians, the code formats and the nested form grow with the
#: chain (a 40-joint chain's model builds in a fraction of a second, its Jacobians in
#: a few seconds); the expanded text and LaTeX, which grow exponentially, have a limit
#: of their own on their estimated size (:mod:`scrpe_ros.symbolic.render`).
MAX_JOINTS = 40


def too_many_joints(count: int) -> str:
    """Return the one message for a robot over :data:`MAX_JOINTS` (files and URDFs)."""
    return f'{count} joints; at most {MAX_JOINTS} are supported'


class DuplicateKeyError(yaml.YAMLError):
    """A mapping with a key twice (YAML says keys are unique; PyYAML keeps the last)."""

    def __init__(self, key, mark):
        super().__init__(f'the key {key!r} appears twice (line {mark.line + 1})')
        self.problem, self.problem_mark = str(self), None


class _UniqueKeyLoader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
    """
    Load safely, refusing a key given twice in one mapping.

    The safe loader is libyaml's when PyYAML was built with it (50x faster than the
    pure-Python one).
    ``<<`` merge keys are left to the loader: a key given beside a merge overrides it.
    """

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key: the loader says so
                    break
                if duplicate:
                    raise DuplicateKeyError(key, key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep)


_LOADER = _UniqueKeyLoader
#: A number as people write it, which YAML 1.1 reads as a string (1e-3, 5E+2, .5e1).
_NUMBER = re.compile(r'^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$')


def _read_yaml(path: str, what: str):
    try:
        with open(path, 'rb') as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise RobotFileError(f'{path}: no such {what} file') from None
    except IsADirectoryError:
        raise RobotFileError(f'{path}: is a directory, not a {what} file') from None
    except OSError as exc:
        raise RobotFileError(f'{path}: cannot read: {exc.strerror}') from None
    if len(raw) > MAX_FILE_BYTES:
        raise RobotFileError(f'{path}: larger than {MAX_FILE_BYTES >> 20} MB, not a '
                             f'{what} file')
    try:
        text = raw.decode('utf-8-sig')
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b'\n') + 1
        raise RobotFileError(f'{path}: not UTF-8 text (line {line}: byte '
                             f'0x{raw[exc.start]:02x})') from None
    try:
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader
    except DuplicateKeyError as exc:
        raise RobotFileError(f'{path}: not valid YAML: {exc}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = f' (line {mark.line + 1})' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or 'invalid syntax'
        raise RobotFileError(f'{path}: not valid YAML{line}: {problem}') from None


def _number(path: str, where: str, key: str, value) -> float:
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        value = float(value)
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
    limits = None
    if entry.get('limits') is not None:
        raw = entry['limits']
        if not isinstance(raw, list) or len(raw) != 2:
            raise _fail(path, where, f'limits must be [lower, upper], got {raw!r}')
        scale = angle_scale if joint_type == 'revolute' else length_scale
        low, high = (_number(path, where, 'limits', x) * scale for x in raw)
        if not low < high:
            raise _fail(path, where, f'limits: lower {raw[0]!r} is not below upper '
                        f'{raw[1]!r}')
        limits = (low, high)
    return Joint(name=name, type=joint_type, limits=limits, **values)


def _frame(path: str, key: str, data, length_scale: float, angle_scale: float) -> Frame:
    """Read a base: or tool: mapping {xyz: [x, y, z], rpy: [roll, pitch, yaw]} (file units)."""
    if not isinstance(data, dict):
        raise _fail(path, key, 'must be a mapping like {xyz: [0, 0, 0], rpy: [0, 0, 0]}')
    unknown = set(data) - {'xyz', 'rpy'}
    if unknown:
        raise _fail(path, key, f'unknown key {sorted(map(str, unknown))[0]!r} '
                    '(expected xyz, rpy)')
    values = []
    for part, scale in (('xyz', length_scale), ('rpy', angle_scale)):
        raw = data.get(part, [0, 0, 0])
        if not isinstance(raw, list) or len(raw) != 3:
            raise _fail(path, key, f'{part} must be a list of three numbers, got {raw!r}')
        values.append(tuple(_number(path, key, part, x) * scale for x in raw))
    return Frame(*values)


def _named_numbers(path: str, where: str, data, keys: Sequence[str]) -> np.ndarray:
    """Read a mapping {key: number} with keys from ``keys`` (absent keys are 0)."""
    out = np.zeros(len(keys))
    if data is None:
        return out
    if not isinstance(data, dict):
        raise _fail(path, where, 'must be a mapping with keys from ' + ', '.join(keys))
    for name, value in data.items():
        if name not in keys:
            raise _fail(path, where, f'unknown key {name!r} (expected {", ".join(keys)})')
        out[keys.index(name)] = _number(path, where, name, value)
    return out


def _frame_error(path: str, key: str, data, robot: 'RobotDescription') -> np.ndarray:
    """Read a base_error: or tool_error: mapping {x, y, z, rx, ry, rz} (file units) -> SI."""
    return _named_numbers(path, key, data, FRAME_ERROR_KEYS) * robot.layout.frame_scales()


def parse_link_errors(path: str, rows, robot: RobotDescription) -> np.ndarray:
    """Validate error rows (file units) for ``robot``; return SI array (N, 5)."""
    if not isinstance(rows, list):
        raise _fail(path, 'errors', 'must be a list with one mapping per joint')
    if len(rows) != robot.dof:
        raise _fail(path, 'errors', f'has {len(rows)} rows, the robot '
                    f'{robot.name!r} has {robot.dof} joints')
    out = np.array([_named_numbers(path, f'errors row {i + 1} ({robot.joints[i].name})',
                                   row, ERROR_KEYS) for i, row in enumerate(rows)])
    return out.reshape(robot.layout.link_shape) * robot.layout.link_scales()


def parse_errors(path: str, data: dict, robot: RobotDescription) -> np.ndarray:
    """
    Read the error keys of a mapping (``errors:``, ``base_error:``, ``tool_error:``), SI.

    Returns the smallest form that holds them: the link errors (N, 5) when there is
    no ``base_error:`` or ``tool_error:``, else the full vector (5N + 12,) (module
    docstring). ``errors:`` may be missing when a frame error is given.
    """
    if 'errors' in data:
        links = parse_link_errors(path, data['errors'], robot)
    else:
        links = robot.layout.zero_links()
    if 'base_error' not in data and 'tool_error' not in data:
        return links
    return robot.layout.join(links, _frame_error(path, 'base_error', data.get('base_error'),
                                                 robot),
                             _frame_error(path, 'tool_error', data.get('tool_error'), robot))


def _frame_names(path: str, data) -> dict:
    """Validate ``frames: {base: NAME, tool: NAME}`` (either optional)."""
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise _fail(path, 'frames', 'must be a mapping {base: NAME, tool: NAME}')
    unknown = set(data) - set(FRAME_NAME_KEYS)
    if unknown:
        raise _fail(path, 'frames', f'unknown key {sorted(map(str, unknown))[0]!r} '
                    '(expected base, tool)')
    for key, name in data.items():
        # tf2 frame ids (and URDF link names) are free text: no spaces, not empty.
        if not isinstance(name, str) or not re.fullmatch(r'\S+', name):
            raise _fail(path, f'frames.{key}', f'must be a frame name (no spaces), got '
                        f'{name!r}')
    return dict(data)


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
    length_scale, angle_scale = LENGTH_UNITS[length_unit], ANGLE_UNITS[angle_unit]
    convention = data.get('convention', 'dh')
    if convention not in CONVENTIONS:
        raise _fail(path, 'convention', f'unknown convention {convention!r} '
                    '(expected dh or mdh)')
    joints_data = data.get('joints')
    if not isinstance(joints_data, list) or not joints_data:
        raise _fail(path, 'joints', 'must be a non-empty list, one entry per joint')
    if len(joints_data) > MAX_JOINTS:
        raise _fail(path, 'joints', too_many_joints(len(joints_data)))
    names: set = set()
    joints = tuple(_joint(path, i, entry, length_scale, angle_scale, names)
                   for i, entry in enumerate(joints_data))
    frames = {key: _frame(path, key, data[key], length_scale, angle_scale)
              if data.get(key) is not None else None for key in FRAMES}
    if convention == 'mdh':
        for i, joint in enumerate(joints):
            if joint.beta:
                raise _fail(path, f'joint {i + 1} ({joint.name})',
                            'beta: not used with convention mdh')
        joints, first = mdh_to_dh(joints)
        base = frames['base'].matrix() if frames['base'] is not None else np.eye(4)
        frames['base'] = Frame.from_matrix(base @ first)
    names = _frame_names(path, data.get('frames'))
    robot = RobotDescription(name=name, joints=joints, length_unit=length_unit,
                             angle_unit=angle_unit, source=path, base=frames['base'],
                             tool=frames['tool'], base_frame=names.get('base', ''),
                             tool_frame=names.get('tool', ''))
    if any(key in data for key in ('errors', 'base_error', 'tool_error')):
        robot = replace(robot, errors=parse_errors(path, data, robot))
    return robot


def load_robot(path: str) -> RobotDescription:
    """Read and validate a robot YAML file (schema in docs/model.md)."""
    return parse_robot(path, _read_yaml(path, 'robot'))


def robot_fingerprint(robot: RobotDescription) -> str:
    """
    Return 16 hex digits (SHA-256) of what error parameters refer to.

    That is the units and, per joint, its name, type and nominal theta, d, a, alpha,
    beta, each in the robot's file units rounded as robot files are written (10
    decimals, -0.0 as 0: :func:`_clean`), so that writing the robot
    (:meth:`RobotDescription.to_yaml_dict`) and reading it back, or importing the same
    URDF again, gives the same fingerprint. Not the name, the base, the tool or the
    limits: ``scrpe identify --estimate-base`` errors fit both the robot it read and
    the robot file it writes with the new base.
    """
    ls, an = robot.length_scale, robot.angle_scale
    content = {'units': [robot.length_unit, robot.angle_unit],
               'joints': [[j.name, j.type, _clean(j.theta / an), _clean(j.d / ls),
                           _clean(j.a / ls), _clean(j.alpha / an), _clean(j.beta / an)]
                          for j in robot.joints]}
    text = json.dumps(content, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


def check_errors_robot(path: str, data: dict, robot: RobotDescription, warn=None) -> None:
    """
    Refuse the errors mapping ``data`` (read from ``path``) when made for another robot.

    A file with a ``fingerprint:`` (every file this package writes) must have
    ``robot``'s (:func:`robot_fingerprint`); a file without one (hand-written, or
    written before fingerprints) is taken as it is. A mismatch is
    :class:`ErrorsForAnotherRobot`, or, when ``warn`` is given (``--force``), one call
    ``warn(message)`` and the file is used anyway.
    """
    if 'fingerprint' not in data:
        return
    fingerprint = data['fingerprint']
    if not isinstance(fingerprint, str):
        raise _fail(path, 'fingerprint', f'must be a string, got {fingerprint!r}')
    expected = robot_fingerprint(robot)
    if fingerprint == expected:
        return
    message = (f'{path}: made for robot {str(data.get("robot", "?"))!r} '
               f'(fingerprint {fingerprint}), not for {robot.name!r} of '
               f'{robot.source or "the node"} ({expected}): their joints, nominal '
               'parameters or units differ')
    if warn is None:
        raise ErrorsForAnotherRobot(message)
    warn(message)


def load_errors(path: str, robot: RobotDescription, warn=None) -> np.ndarray:
    """
    Read an error-parameter YAML (``robot``'s units) -> SI errors (see parse_errors).

    Keys: ``errors:`` (one mapping per joint, keys theta d a alpha beta),
    ``base_error:`` and ``tool_error:`` ({x, y, z, rx, ry, rz}); at least one of them.
    ``robot:``, ``fingerprint:`` and ``units:`` say whose errors they are: a file made
    for another robot is refused (:func:`check_errors_robot`; ``warn``: used with a
    warning). The result is (N, 5) for a file with link errors only, else (5N + 12,).
    """
    data = _read_yaml(path, 'error-parameter')
    keys = ('errors', 'base_error', 'tool_error')
    if not isinstance(data, dict) or not any(k in data for k in keys):
        raise _fail(path, '', 'must be a mapping with an errors: list '
                    '(and/or base_error:, tool_error:)')
    unknown = set(data) - _ERROR_FILE_KEYS
    if unknown:
        raise _fail(path, '', f'unknown key {sorted(map(str, unknown))[0]!r} '
                    '(expected errors, base_error, tool_error)')
    robot_units = (robot.length_unit, robot.angle_unit)
    if 'units' in data and _units(path, data['units']) != robot_units:
        raise _fail(path, 'units', "differ from the robot file's "
                    f'({robot.length_unit}, {robot.angle_unit}); errors are '
                    "written in the robot file's units")
    errors = parse_errors(path, data, robot)
    check_errors_robot(path, data, robot, warn)
    return errors


def errors_to_yaml_dict(robot: RobotDescription, errors: np.ndarray) -> dict:
    """SI errors ((N, 5) or (5N + 12,)) -> an error-file mapping in the robot's units."""
    links, base, tool = robot.layout.split(robot.layout.to_file_units(errors))
    rows = []
    for row in links:
        rows.append({k: float(f'{v:.12g}') for k, v in zip(ERROR_KEYS, row) if v != 0})
    out = {'errors': rows}
    for key, values in (('base_error', base), ('tool_error', tool)):
        if np.any(values != 0):
            out[key] = {k: float(f'{v:.12g}') for k, v in zip(FRAME_ERROR_KEYS, values)
                        if v != 0}
    return out


def errors_file_data(robot: RobotDescription, errors: np.ndarray) -> dict:
    """
    SI errors (any form) -> a whole errors file: whose they are, then the errors.

    ``robot`` (the name), ``fingerprint`` (:func:`robot_fingerprint`) and ``units``
    first: every errors file the package writes is made here.
    """
    data = {'robot': robot.name, 'fingerprint': robot_fingerprint(robot),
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
    return robot.layout.zero_links()


def starting_errors(robot: RobotDescription, path: str = '') -> np.ndarray:
    """
    Return the error parameters to start from (SI, as :func:`load_errors`): the one rule.

    The errors file at ``path`` if one is given (refused when made for another robot:
    :func:`check_errors_robot`), else the robot file's ``errors:`` key, else zero (the
    node's ``errors_file`` and the commands' ``--errors``).
    """
    if path:
        return load_errors(path, robot)
    if robot.errors is not None:
        return robot.errors
    return zero_errors(robot)


@dataclass(frozen=True)
class BoundViolation:
    """An error parameter beyond its small-error bound (SI values)."""

    joint: int  # 0-based; -1 for the base and tool errors
    key: str    # one of ERROR_KEYS, or base_x ... tool_rz
    value: float
    bound: float
    bound_name: str  # max_error_length or max_error_angle
    #: Its place in its node parameter array: the joint (errors.theta ...), or 0..5
    #: (x ... rz) in errors.base / errors.tool.
    position: int = 0

    @property
    def angle(self) -> bool:
        return self.bound_name == 'max_error_angle'

    @property
    def unit(self) -> str:
        return 'rad' if self.angle else 'm'

    @property
    def name(self) -> str:
        """theta2, base_rz: the parameter as the files and the Jacobian name it."""
        return self.key if self.joint < 0 else f'{self.key}{self.joint + 1}'


def small_error_violations(errors: np.ndarray, max_error_length: float = MAX_ERROR_LENGTH,
                           max_error_angle: float = MAX_ERROR_ANGLE,
                           layout: Optional[ErrorLayout] = None) -> list:
    """
    Return the entries of SI errors ((N, 5) or (5N + 12,)) beyond the small-error bound.

    The bound is ``max_error_length`` (m) for d, a and the base/tool x, y, z, and
    ``max_error_angle`` (rad) for theta, alpha, beta and the base/tool rx, ry, rz
    (:meth:`ErrorLayout.bounds`). The one check of the bound: the node refuses such
    values, the command line warns about them. Base to tip, then base and tool.
    ``layout``: the robot's (:attr:`RobotDescription.layout`); without it the errors'
    shape says the joint count (:meth:`ErrorLayout.of_errors`).
    """
    layout = ErrorLayout.of_errors(errors) if layout is None else layout
    vector = layout.vector(errors)
    bounds = layout.bounds(max_error_length, max_error_angle)
    out = []
    for k in np.flatnonzero(np.abs(vector) > bounds):
        entry = layout.entries[k]
        out.append(BoundViolation(
            entry.joint, entry.name if entry.frame else entry.key, float(vector[k]),
            float(bounds[k]), 'max_error_angle' if entry.angle else 'max_error_length',
            entry.position if entry.frame else entry.joint))
    return out


def describe_violations(robot: RobotDescription, violations: Sequence[BoundViolation]) -> str:
    """Say in one line, in the robot's units, which errors are beyond the bound."""
    first = violations[0]
    scale = robot.angle_scale if first.angle else robot.length_scale
    unit = robot.angle_unit if first.angle else robot.length_unit
    more = f' (and {len(violations) - 1} more)' if len(violations) > 1 else ''
    return (f'{first.name} = {first.value / scale:g} {unit} is beyond the '
            f'small-error bound {first.bound / scale:g} {unit}{more}; the model is not '
            'valid there')

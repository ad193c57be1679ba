# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The robot description: the validated DH chain, its frames and units (SI inside).

The robot file is read by :mod:`scrpe_ros.model.robot_file`, the errors file by
:mod:`scrpe_ros.model.errors_file`. Everything inside the package is SI (metres,
radians); the units a robot file was written in are kept on the description so that
the command line can speak them back.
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
errors, and is accepted everywhere. :class:`scrpe_ros.model.error_layout.ErrorLayout` owns this
layout (:attr:`RobotDescription.layout`): every module reads it from there; the core
passes the values themselves as one :class:`~scrpe_ros.model.error_layout.ErrorValues`.

The perturbed pose is

    T = base . D(e_base) . A_1(m_1 + Dm_1) ... A_N(m_N + Dm_N) . tool . D(e_tool),
    D(x, y, z, rx, ry, rz) = Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx),

that is, each frame error is a small displacement of that frame in its own axes,
in the same {xyz, rpy} form as the frames themselves.
"""

from dataclasses import dataclass, field
import functools
import hashlib
import json
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from .error_layout import ErrorLayout, ErrorValues
from .rotations import frame_transforms, rpy_from_rotation

LENGTH_UNITS = {'m': 1.0, 'mm': 1e-3, 'cm': 1e-2, 'inch': 0.0254}
ANGLE_UNITS = {'rad': 1.0, 'deg': math.pi / 180.0}
JOINT_TYPES = ('revolute', 'prismatic')
CONVENTIONS = ('dh', 'mdh')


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
class Inertial:
    """
    A rigid body's mass (kg) and centre of mass (m, SI) in the frame that carries it.

    A joint's ``inertial`` is what its child link carries, in the DH frame the joint
    moves (frame i of joint i, after A_i); a robot's ``payload`` is in the tool frame.
    """

    mass: float
    com: Tuple[float, float, float] = (0.0, 0.0, 0.0)


#: Gravity in the robot's base frame (the frame poses are in), m/s^2, when a file
#: gives none.
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)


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
    #: What the joint's child link carries (mass properties), or None (massless).
    inertial: Optional[Inertial] = None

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
    ``errors`` is the file's errors (:class:`ErrorValues`, as :func:`parse_errors` returns
    them) or None.
    ``base_frame`` / ``tool_frame``: the names of the frame the pose is in and of the
    frame it is the pose of (the file's ``frames:``, a URDF's links), '' when unnamed.
    """

    name: str
    joints: Tuple[Joint, ...]
    length_unit: str = 'm'
    angle_unit: str = 'rad'
    source: str = ''
    errors: Optional[ErrorValues] = field(default=None, compare=False, repr=False)
    base: Optional[Frame] = None
    tool: Optional[Frame] = None
    base_frame: str = ''
    tool_frame: str = ''
    #: The mass the tool carries (given, never fitted), or None.
    payload: Optional[Inertial] = None
    #: Gravity in the base frame (the poses' frame), m/s^2.
    gravity: Tuple[float, float, float] = DEFAULT_GRAVITY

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

    @property
    def has_masses(self) -> bool:
        """Tell whether any joint (or the payload) carries mass: gravity torques exist."""
        bodies = [j.inertial for j in self.joints] + [self.payload]
        return any(b is not None and b.mass > 0 for b in bodies)

    @functools.cached_property
    def layout(self) -> ErrorLayout:
        """Return the layout of this robot's error vector (:mod:`scrpe_ros.model.error_layout`)."""
        return ErrorLayout(self.joint_names, self.length_scale, self.angle_scale)

    @property
    def error_count(self) -> int:
        """Length of the full error vector: 5N + 12."""
        return self.layout.size

    def error_scales(self) -> np.ndarray:
        """SI per file unit for each link error parameter, shape (N, 5)."""
        return self.layout.link_scales()

    def error_vector(self, errors=None) -> np.ndarray:
        """
        Return the full error vector (5N + 12,) of ``errors``: None, (N, 5) or (5N + 12,).

        An (N, 5) array gets zero base and tool errors (see the module docstring). A
        new array (:meth:`error_values` for the read-only one).
        """
        return self.error_values(errors).vector.copy()

    def split_errors(self, errors) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(link errors (N, 5), base error (6,), tool error (6,)) of any error form."""
        values = self.error_values(errors)
        return values.links.copy(), values.base.copy(), values.tool.copy()

    def error_values(self, errors=None) -> ErrorValues:
        """Return ``errors`` of any form as this robot's :class:`ErrorValues` (its ``of``)."""
        return ErrorValues.of(self.layout, errors)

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
                out[key] = {'xyz': [clean_number(x / ls) for x in frame.xyz],
                            'rpy': [clean_number(x / an) for x in frame.rpy]}
        out.update(self.frames_entry())
        joints = []
        for j in self.joints:
            entry = {'name': j.name, 'type': j.type,
                     'theta': clean_number(j.theta / an), 'd': clean_number(j.d / ls),
                     'a': clean_number(j.a / ls), 'alpha': clean_number(j.alpha / an)}
            if j.beta:
                entry['beta'] = clean_number(j.beta / an)
            if j.limits is not None:
                scale = an if j.revolute else ls
                entry['limits'] = [clean_number(x / scale) for x in j.limits]
            if j.inertial is not None:
                entry['inertial'] = inertial_entry(j.inertial, ls)
            joints.append(entry)
        out['joints'] = joints
        out.update(self.mass_entries())
        return out

    def mass_entries(self) -> dict:
        """Return ``payload:`` and ``gravity:`` as a robot file writes them (file units)."""
        out = {}
        if self.payload is not None:
            out['payload'] = inertial_entry(self.payload, self.length_scale)
        if tuple(self.gravity) != DEFAULT_GRAVITY:
            out['gravity'] = [float(f'{g:.12g}') + 0.0 for g in self.gravity]
        return out


def inertial_entry(body: Inertial, length_scale: float) -> dict:
    """Return ``{mass, com}`` of a body as files write it (com in file length units)."""
    return {'mass': float(f'{body.mass:.12g}'),
            'com': [float(f'{x / length_scale:.12g}') for x in body.com]}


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
        a = following.a if following else 0.0
        alpha = following.alpha if following else 0.0
        out.append(Joint(name=joint.name, type=joint.type, theta=joint.theta, d=joint.d,
                         a=a, alpha=alpha, limits=joint.limits,
                         inertial=_moved_inertial(joint.inertial, a, alpha)))
    first = joints[0]
    X = np.eye(4)
    ca, sa = math.cos(first.alpha), math.sin(first.alpha)
    X[:3, :3] = [[1, 0, 0], [0, ca, -sa], [0, sa, ca]]
    X[0, 3] = first.a
    return tuple(out), X


def _moved_inertial(body: Optional[Inertial], a: float, alpha: float):
    """Return a Craig frame's body in the classic frame Trans(a, 0, 0) Rot(x, alpha) after it."""
    if body is None:
        return None
    x, y, z = body.com
    ca, sa = math.cos(alpha), math.sin(alpha)
    return Inertial(body.mass, (x - a, ca * y + sa * z, -sa * y + ca * z))


def clean_number(value: float) -> float:
    """Round away unit-conversion noise (1e-12 relative) so files stay readable."""
    rounded = round(value, 10)
    return 0.0 if rounded == 0 else rounded


#: Most joints of a robot, for every command, the node and URDF import alike: the
#: compiled model, its Jacobians, the code formats and the nested form grow with the
#: chain (a 40-joint chain's model builds in a fraction of a second, its Jacobians in
#: a few seconds); the expanded text and LaTeX, which grow exponentially, have a limit
#: of their own on their estimated size (:mod:`scrpe_ros.symbolic.render`).
MAX_JOINTS = 40


def too_many_joints(count: int) -> str:
    """Return the one message for a robot over :data:`MAX_JOINTS` (files and URDFs)."""
    return f'{count} joints; at most {MAX_JOINTS} are supported'


def robot_fingerprint(robot: RobotDescription) -> str:
    """
    Return 16 hex digits (SHA-256) of what error parameters refer to.

    That is the units and, per joint, its name, type and nominal theta, d, a, alpha,
    beta, each in the robot's file units rounded as robot files are written (10
    decimals, -0.0 as 0: :func:`clean_number`), so that writing the robot
    (:meth:`RobotDescription.to_yaml_dict`) and reading it back, or importing the same
    URDF again, gives the same fingerprint. Not the name, the base, the tool or the
    limits: ``scrpe identify --estimate-base`` errors fit both the robot it read and
    the robot file it writes with the new base.
    """
    ls, an = robot.length_scale, robot.angle_scale
    content = {'units': [robot.length_unit, robot.angle_unit],
               'joints': [[j.name, j.type, clean_number(j.theta / an),
                           clean_number(j.d / ls), clean_number(j.a / ls),
                           clean_number(j.alpha / an), clean_number(j.beta / an)]
                          for j in robot.joints]}
    text = json.dumps(content, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


def mass_fingerprint(robot: RobotDescription) -> str:
    """
    Return 16 hex digits (SHA-256) of the mass properties gravity torques come from.

    Per joint its inertial's mass and centre of mass (SI, 12 significant digits, as
    files write them), the payload and the gravity vector: what an errors file's
    ``gravity_load:`` was fitted with (``mass_fingerprint:`` beside it). Kept apart
    from :func:`robot_fingerprint`, so that geometric errors stay valid for a robot
    file that gains masses.
    """
    def body(b):
        return None if b is None else [float(f'{b.mass:.12g}')] + [
            float(f'{x:.12g}') + 0.0 for x in b.com]

    content = {'joints': [body(j.inertial) for j in robot.joints],
               'payload': body(robot.payload),
               'gravity': [float(f'{g:.12g}') + 0.0 for g in robot.gravity]}
    text = json.dumps(content, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The layout of the error vector: the one owner every module reads it through.

The full error vector of a robot with N joints has 5N + 12 entries, SI (m, rad):

    [Dtheta1, Dd1, Da1, Dalpha1, Dbeta1, ..., DbetaN,
     base x, y, z, rx, ry, rz, tool x, y, z, rx, ry, rz]

named theta1, d1, ..., betaN, base_x, ..., tool_rz (the model's symbols put a D in
front: Dtheta1, Dbase_x); a link error also has the spelling JOINT.PARAM with the
robot's joint name (``arm_5_joint.alpha``). An (N, 5) array is the link errors alone,
with zero base and tool errors. :class:`ErrorLayout` is the only place that knows
where an entry sits, how many there are, what each is called, its unit and its
small-error bound; :attr:`scrpe_ros.model.description.RobotDescription.layout` is the robot's.
:class:`ErrorValues` is the values themselves, the one shape the core passes around
(links, base and tool, and the full vector), from the errors file to the C registers;
:meth:`ErrorValues.of` is the one place that tells the forms above apart.
"""

from dataclasses import dataclass
import functools
from typing import Mapping, Optional, Sequence, Tuple

import numpy as np

#: The five error parameters of a link (Hayati / Veitschegger-Wu model), in this order.
ERROR_KEYS = ('theta', 'd', 'a', 'alpha', 'beta')
ANGLE_KEYS = frozenset(('theta', 'alpha', 'beta'))
#: The six error parameters of the base and of the tool, in this order.
FRAME_ERROR_KEYS = ('x', 'y', 'z', 'rx', 'ry', 'rz')
FRAME_ANGLE_KEYS = frozenset(('rx', 'ry', 'rz'))
#: The two fixed frames that can carry errors, in error-vector order.
FRAMES = ('base', 'tool')
#: The small-error bounds (the node's ``max_error_length`` m, ``max_error_angle`` rad
#: defaults): beyond them the first- and second-order models (Eqs. 15, 16) stop being
#: good approximations of the perturbed pose.
MAX_ERROR_LENGTH = 0.05
MAX_ERROR_ANGLE = 0.1
#: The names of the 12 base and tool errors, in vector order: base_x ... tool_rz.
FRAME_ERROR_NAMES = tuple(f'{frame}_{key}' for frame in FRAMES for key in FRAME_ERROR_KEYS)


@dataclass(frozen=True)
class ErrorEntry:
    """One entry of the error vector: where it is, what it is called, its kind."""

    index: int
    name: str   # theta2, base_rz: as the files, the Jacobian and the report name it
    joint: int  # 0-based; -1 for the base and tool errors
    frame: str  # '' for a link error, else 'base' or 'tool'
    key: str    # one of ERROR_KEYS for a link error, of FRAME_ERROR_KEYS for a frame's
    angle: bool

    @property
    def position(self) -> int:
        """Place of ``key`` among its link's five or its frame's six entries."""
        return (FRAME_ERROR_KEYS if self.frame else ERROR_KEYS).index(self.key)


@dataclass(frozen=True)
class ErrorLayout:
    """
    The error vector of a robot with ``joint_names`` (module docstring), SI inside.

    ``length_scale`` / ``angle_scale``: metres and radians per robot-file unit, for
    converting to and from the units the files are written in.
    """

    joint_names: Tuple[str, ...]
    length_scale: float = 1.0
    angle_scale: float = 1.0

    @staticmethod
    def of_joints(count: int) -> 'ErrorLayout':
        """Return the layout of ``count`` joints named joint1 ... jointN, in SI units."""
        return ErrorLayout(tuple(f'joint{i}' for i in range(1, count + 1)))

    @staticmethod
    def of_errors(errors) -> 'ErrorLayout':
        """
        Return the layout an error array given without its robot has.

        For the few entry points that take errors alone: an (N, 5) array has N joints,
        a flat one 5N + 12 entries; anything else is refused (ValueError).
        """
        shape = np.shape(errors)
        if len(shape) == 2 and shape[1] == len(ERROR_KEYS):
            return ErrorLayout.of_joints(shape[0])
        frames = len(FRAMES) * len(FRAME_ERROR_KEYS)
        if len(shape) == 1 and shape[0] >= frames and \
                (shape[0] - frames) % len(ERROR_KEYS) == 0:
            return ErrorLayout.of_joints((shape[0] - frames) // len(ERROR_KEYS))
        raise ValueError(f'errors must have shape (N, {len(ERROR_KEYS)}) or '
                         f'(5N + {frames},), got {shape}')

    # --- sizes and slices ---------------------------------------------------------

    @property
    def dof(self) -> int:
        """Return the joint count N."""
        return len(self.joint_names)

    @property
    def link_shape(self) -> Tuple[int, int]:
        """Shape of the link errors alone, (N, 5)."""
        return (self.dof, len(ERROR_KEYS))

    @property
    def link_size(self) -> int:
        """Count the link errors: 5N."""
        return self.dof * len(ERROR_KEYS)

    @property
    def size(self) -> int:
        """Length of the full error vector, 5N + 12."""
        return self.link_size + len(FRAMES) * len(FRAME_ERROR_KEYS)

    @property
    def links(self) -> slice:
        """Return the slice of the link errors in the full vector."""
        return slice(0, self.link_size)

    @property
    def frames(self) -> slice:
        """Return the slice of the base and tool errors (12) in the full vector."""
        return slice(self.link_size, self.size)

    def frame(self, name: str) -> slice:
        """Return the slice of the six errors of frame ``name`` ('base' or 'tool')."""
        start = self.link_size + len(FRAME_ERROR_KEYS) * FRAMES.index(name)
        return slice(start, start + len(FRAME_ERROR_KEYS))

    @property
    def base(self) -> slice:
        """Return the slice of the base errors (x, y, z, rx, ry, rz)."""
        return self.frame('base')

    @property
    def tool(self) -> slice:
        """Return the slice of the tool errors (x, y, z, rx, ry, rz)."""
        return self.frame('tool')

    def column(self, key: str) -> slice:
        """Return the slice of the ``key`` errors of every joint, base to tip (N entries)."""
        return slice(ERROR_KEYS.index(key), self.link_size, len(ERROR_KEYS))

    # --- names and entries --------------------------------------------------------

    @functools.cached_property
    def entries(self) -> Tuple[ErrorEntry, ...]:
        """Every entry, in vector order."""
        out = [(f'{key}{joint + 1}', joint, '', key, key in ANGLE_KEYS)
               for joint in range(self.dof) for key in ERROR_KEYS]
        for name in FRAME_ERROR_NAMES:
            frame, key = name.split('_')
            out.append((name, -1, frame, key, key in FRAME_ANGLE_KEYS))
        return tuple(ErrorEntry(index, *fields) for index, fields in enumerate(out))

    @functools.cached_property
    def names(self) -> Tuple[str, ...]:
        """theta1, d1, ..., betaN, base_x, ..., base_rz, tool_x, ..., tool_rz."""
        return tuple(entry.name for entry in self.entries)

    @functools.cached_property
    def _index(self) -> dict:
        out = {name: k for k, name in enumerate(self.names)}
        out.update({self.joint_name(k): k for k in range(self.link_size)})
        return out

    def joint_name(self, index: int) -> str:
        """``arm_5_joint.alpha``: the JOINT.PARAM spelling of link error ``index``."""
        entry = self.entries[index]
        return f'{self.joint_names[entry.joint]}.{entry.key}'

    def index(self, name: str) -> int:
        """
        Place of the error parameter ``name`` in the vector; ValueError if unknown.

        ``theta3``, ``Da2`` (a model symbol), ``base_z``, or ``JOINT.PARAM`` with the
        robot's joint name (``arm_5_joint.alpha``: the alpha error of that joint).
        """
        if name in self._index:
            return self._index[name]
        if name.startswith('D') and name[1:] in self.names:
            return self._index[name[1:]]
        last = self.joint_names[-1] if self.joint_names else 'JOINT'
        raise ValueError(f'unknown error parameter {name!r} (expected one of '
                         f'{", ".join(ERROR_KEYS)} followed by a joint number '
                         f'1..{self.dof}, e.g. theta2, a{self.dof}, or JOINT.PARAM with a '
                         f'joint name, e.g. {last}.alpha, or base_/tool_ '
                         f'followed by one of {", ".join(FRAME_ERROR_KEYS)})')

    def entry(self, name: str) -> ErrorEntry:
        """Return the entry of the error parameter ``name`` (any spelling of :meth:`index`)."""
        return self.entries[self.index(name)]

    def label(self, index: int) -> str:
        """``alpha7 (arm_6_joint.alpha)`` for a link error, the plain name for base/tool."""
        entry = self.entries[index]
        return entry.name if entry.frame else f'{entry.name} ({self.joint_name(index)})'

    # --- units and bounds ---------------------------------------------------------

    @functools.cached_property
    def angles(self) -> np.ndarray:
        """Tell for each entry whether it is an angle (else a length), bool (5N + 12,)."""
        return np.array([entry.angle for entry in self.entries], dtype=bool)

    def scales(self) -> np.ndarray:
        """SI per robot-file unit of each entry, shape (5N + 12,)."""
        return np.where(self.angles, self.angle_scale, self.length_scale)

    def link_scales(self) -> np.ndarray:
        """SI per robot-file unit of each link error, shape (N, 5)."""
        return self.scales()[self.links].reshape(self.link_shape)

    def frame_scales(self) -> np.ndarray:
        """SI per robot-file unit of a frame's x, y, z, rx, ry, rz, shape (6,)."""
        return self.scales()[self.base]

    def bounds(self, max_error_length: float = MAX_ERROR_LENGTH,
               max_error_angle: float = MAX_ERROR_ANGLE) -> np.ndarray:
        """Return the small-error bound of each entry (SI), shape (5N + 12,)."""
        return np.where(self.angles, float(max_error_angle), float(max_error_length))

    # --- the errors' shape -------------------------------------------------------

    def shape_message(self, shape) -> str:
        """Say in one line that errors of ``shape`` are not this robot's."""
        return (f'errors must have shape ({self.dof}, {len(ERROR_KEYS)}) or '
                f'({self.size},), got {tuple(shape)}')

    def zero_links(self) -> np.ndarray:
        """Return zero link errors, shape (N, 5)."""
        return np.zeros(self.link_shape)

    def zero_vector(self) -> np.ndarray:
        """Return a zero full error vector, shape (5N + 12,)."""
        return np.zeros(self.size)

    def to_file_units(self, errors) -> np.ndarray:
        """SI errors (any form) -> the full vector in robot-file units, (5N + 12,)."""
        return ErrorValues.of(self, errors).vector / self.scales()


def _read_only(values: np.ndarray) -> np.ndarray:
    values.flags.writeable = False
    return values


@dataclass(frozen=True, eq=False)
class ErrorValues:
    """
    The error parameters of one robot (SI): the one shape the core passes around.

    ``links`` (..., N, 5), ``base`` (..., 6) and ``tool`` (..., 6), read-only float64
    arrays; ``vector`` the full error vector (..., 5N + 12) of the module docstring,
    made once. The leading dimensions are empty for one set of errors (the usual
    case) or one set per row (the load term's errors per configuration). Made
    from any form by :meth:`of`, the one place that tells the forms apart; a later
    change to the array it was made from changes nothing here.
    """

    links: np.ndarray
    base: np.ndarray
    tool: np.ndarray

    def __post_init__(self):
        for name in ('links', 'base', 'tool'):
            value = getattr(self, name)
            if not (isinstance(value, np.ndarray) and value.dtype == np.float64
                    and not value.flags.writeable):
                object.__setattr__(self, name, _read_only(np.array(value, dtype=float)))
        frame = (len(FRAME_ERROR_KEYS),)
        lead = self.links.shape[:-2]
        if self.links.shape[-1:] != (len(ERROR_KEYS),) or self.base.shape != lead + frame \
                or self.tool.shape != lead + frame:
            raise ValueError(f'error values of shapes {self.links.shape}, '
                             f'{self.base.shape}, {self.tool.shape} do not fit together')

    @staticmethod
    def of(layout: Optional[ErrorLayout], errors=None) -> 'ErrorValues':
        """
        Return ``errors`` of any form as :class:`ErrorValues` of ``layout``'s robot.

        ``errors``: None (zero), an :class:`ErrorValues` (itself), a mapping
        {name: SI value} (any spelling of :meth:`ErrorLayout.index`; the others zero),
        link errors (..., N, 5) (zero base and tool) or full vectors (..., 5N + 12).
        ``layout`` None: the array's shape says the joint count
        (:meth:`ErrorLayout.of_errors`). Any other shape is a ValueError of one line.
        """
        if isinstance(errors, ErrorValues):
            if layout is not None and errors.links.shape[-2:] != layout.link_shape:
                raise ValueError(layout.shape_message(errors.links.shape))
            return errors
        if isinstance(errors, Mapping):
            return ErrorValues.from_mapping(layout, errors)
        if layout is None:
            layout = ErrorLayout.of_errors(errors)
        if errors is None:
            return ErrorValues.from_vector(layout, layout.zero_vector())
        errors = np.asarray(errors, dtype=float)
        if errors.shape[-1:] == (layout.size,):
            return ErrorValues.from_vector(layout, errors)
        if errors.shape[-2:] == layout.link_shape:
            return ErrorValues.from_links(layout, errors)
        raise ValueError(layout.shape_message(errors.shape))

    @staticmethod
    def from_vector(layout: ErrorLayout, vector) -> 'ErrorValues':
        """Return the errors of full vectors ``vector`` (..., 5N + 12) (copied)."""
        vector = np.array(vector, dtype=float)
        if vector.shape[-1:] != (layout.size,):
            raise ValueError(layout.shape_message(vector.shape))
        lead = vector.shape[:-1]
        out = ErrorValues(_read_only(vector[..., layout.links].reshape(lead + layout.link_shape)),
                          _read_only(vector[..., layout.base]),
                          _read_only(vector[..., layout.tool]))
        out.__dict__['vector'] = _read_only(vector)
        return out

    @staticmethod
    def from_links(layout: ErrorLayout, links=None, base=None, tool=None) -> 'ErrorValues':
        """Return the errors of link errors (..., N, 5), base and tool (..., 6) (zero if None)."""
        links = layout.zero_links() if links is None else np.asarray(links, dtype=float)
        if links.shape[-2:] != layout.link_shape:
            raise ValueError(layout.shape_message(links.shape))
        vector = np.zeros(links.shape[:-2] + (layout.size,))
        vector[..., layout.links] = links.reshape(links.shape[:-2] + (layout.link_size,))
        for part, values in ((layout.base, base), (layout.tool, tool)):
            if values is not None:
                vector[..., part] = values
        return ErrorValues.from_vector(layout, vector)

    @staticmethod
    def from_mapping(layout: ErrorLayout, values: Mapping) -> 'ErrorValues':
        """Return the errors of {name: SI value} (:meth:`ErrorLayout.index`), the rest zero."""
        if layout is None:
            raise ValueError('errors given by name need the robot (its layout)')
        vector = layout.zero_vector()
        for name, value in values.items():
            vector[layout.index(str(name))] = float(value)
        return ErrorValues.from_vector(layout, vector)

    @functools.cached_property
    def vector(self) -> np.ndarray:
        """Return the full error vector, shape (..., 5N + 12), read-only."""
        lead = self.links.shape[:-2]
        return _read_only(np.concatenate(
            [self.links.reshape(lead + (-1,)), self.base, self.tool], axis=-1))

    @property
    def dof(self) -> int:
        """Return the joint count N."""
        return self.links.shape[-2]

    @property
    def has_frames(self) -> bool:
        """Tell whether any base or tool error is not zero."""
        return bool(np.any(self.base != 0) or np.any(self.tool != 0))

    def smallest(self) -> np.ndarray:
        """
        Return a writable copy in the smallest array form that holds these errors.

        The link errors (N, 5) when the base and tool errors are zero, else the full
        vector (5N + 12,): the form the array-returning calls give.
        """
        return (self.vector if self.has_frames else self.links).copy()

    def replace(self, links=None, base=None, tool=None) -> 'ErrorValues':
        """Return these errors with ``links``, ``base`` or ``tool`` replaced (if given)."""
        layout = ErrorLayout.of_joints(self.dof)
        return ErrorValues.from_links(layout, self.links if links is None else links,
                                      self.base if base is None else base,
                                      self.tool if tool is None else tool)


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
    values = ErrorValues.of(layout, errors)
    layout = ErrorLayout.of_joints(values.dof) if layout is None else layout
    vector = values.vector
    bounds = layout.bounds(max_error_length, max_error_angle)
    out = []
    for k in np.flatnonzero(np.abs(vector) > bounds):
        entry = layout.entries[k]
        out.append(BoundViolation(
            entry.joint, entry.name if entry.frame else entry.key, float(vector[k]),
            float(bounds[k]), 'max_error_angle' if entry.angle else 'max_error_length',
            entry.position if entry.frame else entry.joint))
    return out


def describe_violations(robot, violations: Sequence[BoundViolation]) -> str:
    """Say in one line, in ``robot``'s units (a RobotDescription), which errors are too big."""
    first = violations[0]
    scale = robot.angle_scale if first.angle else robot.length_scale
    unit = robot.angle_unit if first.angle else robot.length_unit
    more = f' (and {len(violations) - 1} more)' if len(violations) > 1 else ''
    return (f'{first.name} = {first.value / scale:g} {unit} is beyond the '
            f'small-error bound {first.bound / scale:g} {unit}{more}; the model is not '
            'valid there')

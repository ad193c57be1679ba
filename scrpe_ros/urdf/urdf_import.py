# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
URDF to robot description: the kinematic chain between two links as classic DH.

Read with the standard library's XML parser (:mod:`xml.etree.ElementTree`): the
kinematics need only ``<link>`` and ``<joint>`` (type, origin, axis, parent, child,
limit, mimic), and a parser of our own keeps every bad input a one-line message
naming the file and the joint. A ``.xacro`` file is expanded first with the
``xacro`` package when it is installed. A file is decoded as its XML declaration
says (``encoding="ISO-8859-1"``; UTF-8 without one, UTF-16 by its byte order mark),
line endings kept as they are (:func:`read_urdf_source`), so that export-urdf writes
it back in the same encoding and line-ending style.

The URDF pose of the tip link in the base link's frame is

    T(q) = prod_k Origin_k . M_k(q_k),   M = Rot(axis, q) (revolute, continuous),
                                         Trans(axis q) (prismatic), I (fixed),

over the joints from base to tip, axes normalised. :func:`robot_from_urdf` turns
that into an exact DH chain (:class:`~scrpe_ros.model.description.RobotDescription`, base and
tool included, joint values and names the URDF's), constructed at q = 0:

* frame i-1 has z along joint i's axis, in the URDF axis' direction (so that joint
  values and signs are the URDF's); frame 0's origin is the foot of the base link's
  origin on joint 1's axis, its x the base link's x projected on the plane normal to
  z (y when x is along z), and the base transform is frame 0 in the base link;
* x_i is the common normal from axis i to axis i+1. Axes that are parallel (within
  1 mrad, either direction) have no unique common normal: the one through the
  origin of frame i-1 is taken (d_i = 0), and a remaining angle between nearly
  parallel axes becomes a nominal Hayati beta_i, so the file stays well conditioned
  (no common normal kilometres away). Intersecting axes get x_i = z_{i-1} x z_i;
  collinear axes keep x_{i-1};
* the last frame moves with the last joint with no offset of its own, and the tool
  transform is the tip link in that frame. Fixed joints fold into these transforms.

The result is checked against the URDF's own forward kinematics at random
configurations (to 1e-9 m and rad) before it is returned.
"""

import codecs
from dataclasses import dataclass, field, replace
import math
import os
import re
from typing import Dict, List, Optional, Sequence, Tuple
import xml.etree.ElementTree as ElementTree

import numpy as np

from .urdf_masses import chain_inertials, read_inertial
from ..files import read_bounded
from ..model.description import Frame, frame_matrix, Joint, LENGTH_UNITS, MAX_JOINTS, \
    RobotDescription, too_many_joints
from ..model.kinematics import exact_pose, link_transforms
from ..model.yaml_files import MAX_FILE_BYTES

JOINT_TYPES = ('revolute', 'continuous', 'prismatic', 'fixed', 'floating', 'planar')
MOVABLE = ('revolute', 'continuous', 'prismatic')
#: Consecutive axes closer to parallel than this (rad) get the parallel construction.
PARALLEL = 1e-3
#: The conversion must reproduce the URDF to this (m, and rad times 1 m).
EXACT = 1e-9
#: Origins farther than this (m) are refused: float64 rounding alone (2.2e-16 of it)
#: would approach EXACT, and 1e300 overflows the check to nan.
MAX_ORIGIN = 1e6


#: The encoding named by an XML declaration at the start of an ASCII-compatible file.
_DECLARED = re.compile(rb'<\?xml\s[^>]*?\bencoding\s*=\s*(["\'])([A-Za-z][A-Za-z0-9._-]*)\1')
#: Byte order marks and the codec that reads (and writes back) each, the mark kept.
_BOMS = ((codecs.BOM_UTF8, 'utf-8-sig'), (codecs.BOM_UTF16_LE, 'utf-16'),
         (codecs.BOM_UTF16_BE, 'utf-16'))


class UrdfError(ValueError):
    """A URDF that cannot be turned into a robot; the message is one line."""


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint, SI, as read (``axis`` normalised; (1, 0, 0) by default)."""

    name: str
    type: str  # noqa: A003 (URDF's name)
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limits: Optional[Tuple[float, float]]
    mimic: bool


@dataclass
class Urdf:
    """The links and joints of a URDF (``source`` names it in messages)."""

    name: str
    source: str
    links: List[str]
    joints: Dict[str, UrdfJoint]  # by child link
    #: (mass, centre of mass in the link frame) of the links with an <inertial>.
    inertials: Dict[str, tuple] = field(default_factory=dict)

    def _check_links(self, *links: str) -> None:
        known = set(self.links)
        for link in links:
            if link not in known:
                raise UrdfError(f'{self.source}: no link {link!r} (links: '
                                f'{", ".join(self.links)})')

    def chain(self, base: str, tip: str) -> List[UrdfJoint]:
        """Return the joints from link ``base`` down to link ``tip``, in order."""
        self._check_links(base, tip)
        joints = []
        link = tip
        while link != base:
            joint = self.joints.get(link)
            if joint is None or len(joints) > len(self.joints):  # the root, or a loop
                raise UrdfError(f'{self.source}: link {tip!r} is not below link {base!r}')
            joints.append(joint)
            link = joint.parent
        return joints[::-1]

    def root(self) -> str:
        """Return the one link without a parent joint."""
        roots = [link for link in self.links if link not in self.joints]
        if len(roots) != 1:
            raise UrdfError(f'{self.source}: {len(roots)} root links '
                            f'({", ".join(roots) or "a loop"}); expected one')
        return roots[0]

    def leaves(self, base: str) -> List[str]:
        """Links below ``base`` (or ``base`` itself) that no joint has as parent."""
        self._check_links(base)
        children: Dict[str, List[str]] = {}
        for joint in self.joints.values():
            children.setdefault(joint.parent, []).append(joint.child)
        # One walk down the tree: linear in its size (a URDF of 10,000 links).
        below, waiting = set(), [base]
        while waiting:
            link = waiting.pop()
            if link not in below:
                below.add(link)
                waiting.extend(children.get(link, ()))
        return [link for link in self.links if link in below and link not in children]

    def default_tip(self, base: str) -> str:
        """Return the single leaf below ``base``, else raise an error naming the choices."""
        leaves = self.leaves(base)
        if len(leaves) != 1:
            raise UrdfError(f'{self.source}: {len(leaves)} leaf links below {base!r} '
                            f'({", ".join(leaves)}): choose the tip link')
        return leaves[0]

    def pose(self, base: str, tip: str, q: Sequence[float]) -> np.ndarray:
        """T(q) of ``tip`` in ``base`` (module docstring); q per movable joint, SI."""
        T = np.eye(4)
        values = iter(q)
        for joint in self.chain(base, tip):
            T = T @ joint.origin
            if joint.type in MOVABLE:
                T = T @ joint_motion(joint, next(values))
        return T

    def rest_pose(self, base: str, link: str) -> np.ndarray:
        """Return the pose of ``link`` in ``base`` with every joint at 0."""
        T = np.eye(4)
        while link != base:
            joint = self.joints[link]
            T = joint.origin @ T
            link = joint.parent
        return T


def joint_motion(joint: UrdfJoint, value: float) -> np.ndarray:
    """M(q) of a movable joint: rotation about or translation along its axis."""
    out = np.eye(4)
    if joint.type == 'prismatic':
        out[:3, 3] = joint.axis * value
        return out
    x, y, z = joint.axis
    c, s = math.cos(value), math.sin(value)
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    out[:3, :3] = np.eye(3) + s * K + (1 - c) * (K @ K)
    return out


def _numbers(source: str, where: str, text: Optional[str], default: Sequence[float],
             what: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise UrdfError(f'{source}: {where}: {what} must be three numbers, got {text!r}')
    return np.array(values)


def _joint(source: str, element) -> UrdfJoint:
    name = element.get('name')
    where = f'joint {name!r}'
    if not name:
        raise UrdfError(f'{source}: a joint without a name')
    kind = element.get('type')
    if kind not in JOINT_TYPES:
        raise UrdfError(f'{source}: {where}: unknown type {kind!r} (expected '
                        f'{", ".join(JOINT_TYPES)})')
    links = []
    for tag in ('parent', 'child'):
        node = element.find(tag)
        if node is None or not node.get('link'):
            raise UrdfError(f'{source}: {where}: no <{tag} link="..."/>')
        links.append(node.get('link'))
    origin = element.find('origin')
    xyz = _numbers(source, where, None if origin is None else origin.get('xyz'),
                   (0, 0, 0), 'origin xyz')
    if np.abs(xyz).max() > MAX_ORIGIN:
        raise UrdfError(f'{source}: {where}: origin xyz {origin.get("xyz")!r} is beyond '
                        f'{MAX_ORIGIN:g} m')
    rpy = _numbers(source, where, None if origin is None else origin.get('rpy'),
                   (0, 0, 0), 'origin rpy')
    axis_node = element.find('axis')
    axis = _numbers(source, where, None if axis_node is None else axis_node.get('xyz'),
                    (1, 0, 0), 'axis xyz')
    limits = None
    limit = element.find('limit')
    if kind in ('revolute', 'prismatic') and limit is not None:
        try:
            low, high = float(limit.get('lower', 0)), float(limit.get('upper', 0))
        except ValueError:
            raise UrdfError(f'{source}: {where}: limit lower/upper must be numbers') from None
        if low > high:
            raise UrdfError(f'{source}: {where}: limit lower {limit.get("lower")!r} is '
                            f'above upper {limit.get("upper")!r}')
        # lower = upper (both 0 when not given) is no limit, as in URDFs that give only
        # effort and velocity.
        if low < high and math.isfinite(low) and math.isfinite(high):
            limits = (low, high)
    norm = float(np.linalg.norm(axis))
    if kind in MOVABLE and norm < 1e-12:
        raise UrdfError(f'{source}: {where}: axis is zero')
    return UrdfJoint(name=name, type=kind, parent=links[0], child=links[1],
                     origin=frame_matrix(xyz, rpy),
                     axis=axis / norm if norm else axis, limits=limits,
                     mimic=element.find('mimic') is not None)


def parse_urdf(text: str, source: str = 'URDF') -> Urdf:
    """Parse URDF text (``source`` names it in messages), at most MAX_FILE_BYTES."""
    if len(text) > MAX_FILE_BYTES or len(text.encode('utf-8')) > MAX_FILE_BYTES:
        raise UrdfError(f'{source}: larger than {MAX_FILE_BYTES >> 20} MB, the limit of '
                        'robot files')
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        line = f' (line {exc.position[0]})' if getattr(exc, 'position', None) else ''
        raise UrdfError(f'{source}: not valid XML{line}: '
                        f'{str(exc).split(":")[0]}') from None
    if root.tag != 'robot':
        raise UrdfError(f'{source}: not a URDF (root element <{root.tag}>, expected '
                        '<robot>)')
    links = [link.get('name') for link in root.findall('link') if link.get('name')]
    inertials = {}
    for element in root.findall('link'):
        try:
            body = read_inertial(element, f'link {element.get("name")!r}')
        except ValueError as exc:
            raise UrdfError(f'{source}: {exc}') from None
        if body is not None and element.get('name'):
            inertials[element.get('name')] = body
    joints: Dict[str, UrdfJoint] = {}
    names = set()
    for element in root.findall('joint'):
        joint = _joint(source, element)
        if joint.name in names:
            # One JointState value would drive both (they are matched by name).
            raise UrdfError(f'{source}: joint {joint.name!r}: the name is used by an '
                            'earlier joint')
        names.add(joint.name)
        if joint.child in joints:
            raise UrdfError(f'{source}: joint {joint.name!r}: link {joint.child!r} has '
                            f'two parent joints ({joints[joint.child].name!r})')
        joints[joint.child] = joint
    return Urdf(name=root.get('name') or 'robot', source=source, links=links,
                joints=joints, inertials=inertials)


def read_urdf(path: str) -> Urdf:
    """Read a URDF file (a ``.xacro`` is expanded with the xacro package)."""
    return parse_urdf(read_urdf_text(path), path)


@dataclass(frozen=True)
class UrdfSource:
    """The text of a URDF file and the codec that writes it back as it was encoded."""

    text: str
    encoding: str = 'utf-8'


def read_urdf_text(path: str) -> str:
    """Return the XML text of a URDF file (a ``.xacro`` expanded with the xacro package)."""
    return read_urdf_source(path).text


def read_urdf_source(path: str) -> UrdfSource:
    """
    Read a URDF file: its text, line endings as they are, and its encoding.

    The encoding is the byte order mark's, else the XML declaration's, else UTF-8
    (XML's default); a ``.xacro`` is expanded with the xacro package (UTF-8).
    """
    if path.endswith('.xacro'):
        try:
            import xacro
        except ImportError:
            raise UrdfError(f'{path}: a .xacro file needs the xacro package '
                            '(pip install xacro), or expand it first') from None
        if not os.path.exists(path):
            raise UrdfError(f'{path}: no such file')
        try:
            return UrdfSource(xacro.process_file(path).toxml())
        except Exception as exc:  # noqa: B902 - xacro raises many kinds
            raise UrdfError(f'{path}: xacro failed: {_xacro_reason(exc)}') from None
    raw = read_bounded(path, MAX_FILE_BYTES, 'URDF', UrdfError)
    encoding = _encoding(raw, path)
    return UrdfSource(_decode(raw, path, encoding), encoding)


def _encoding(raw: bytes, path: str) -> str:
    """Return the codec of a URDF file's bytes: its BOM's, declaration's, or UTF-8."""
    for mark, codec in _BOMS:
        if raw.startswith(mark):
            return codec
    declared = _DECLARED.match(raw)
    if not declared:
        return 'utf-8'
    name = declared.group(2).decode('ascii')
    try:
        codec = codecs.lookup(name).name
    except LookupError:
        raise UrdfError(f'{path}: unknown encoding {name!r} in the XML declaration') from None
    return codec


def _decode(raw: bytes, path: str, encoding: str) -> str:
    """Decode a URDF file's bytes (``encoding`` from :func:`_encoding`), line ends kept."""
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b'\n') + 1
        raise UrdfError(f'{path}: not {encoding.upper()} text (line {line}: byte '
                        f'0x{raw[exc.start]:02x}); a URDF in another encoding says so in '
                        'its XML declaration') from None


def _xacro_reason(exc: Exception) -> str:
    """One line for a xacro failure (its wrapper repeats a wrapped OSError)."""
    wrapped = getattr(exc, 'exc', None)
    if isinstance(wrapped, OSError) and wrapped.filename:
        return f'{wrapped.strerror}: {wrapped.filename}'
    return (str(exc).splitlines() or [type(exc).__name__])[0]


# --- the DH construction ---------------------------------------------------------------

def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> float:
    """Signed angle from a to b about ``axis`` (a, b normal to it)."""
    return math.atan2(float(np.cross(a, b) @ axis), float(a @ b))


def _dh_link(F: np.ndarray, point: np.ndarray, direction: np.ndarray, last: bool):
    """
    DH link from frame F (z along this joint's axis) to the next axis (point, direction).

    Returns (theta, d, a, alpha, beta) at q = 0 (module docstring).
    """
    origin, x, z = F[:3, 3], F[:3, 0], F[:3, 2]
    if last:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    n = np.cross(z, direction)
    if np.linalg.norm(n) > math.sin(PARALLEL):
        # Skew or intersecting: the common normal, from axis i (H) to axis i+1 (O).
        w = origin - point
        b = float(z @ direction)
        denominator = 1.0 - b * b
        s = (b * float(direction @ w) - float(z @ w)) / denominator
        H = origin + s * z
        O_next = point + ((float(direction @ w) - b * float(z @ w)) / denominator) * direction
        x_new = _unit(n)
        a = float((O_next - H) @ x_new)
        d = float((H - origin) @ z)
        beta = 0.0
        alpha = _angle(z, direction, x_new)
    else:
        # Parallel: the common normal through this frame's origin (d = 0); what is
        # left of the angle between the axes is the Hayati beta.
        H = origin
        t = float((H - point) @ z) / float(direction @ z)
        O_next = point + t * direction
        gap = O_next - H
        gap = gap - float(gap @ z) * z
        x_new = _unit(gap) if np.linalg.norm(gap) > 1e-12 else x
        a = float(np.linalg.norm(gap)) if np.linalg.norm(gap) > 1e-12 else 0.0
        d = 0.0
        y_new = np.cross(z, x_new)
        beta = math.asin(max(-1.0, min(1.0, float(direction @ x_new))))
        alpha = math.atan2(-float(direction @ y_new), float(direction @ z))
    theta = _angle(x, x_new, z)
    return theta, d, a, alpha, beta


def robot_from_urdf(urdf: Urdf, base: str, tip: str, units: str = 'm',
                    name: str = '') -> RobotDescription:
    """Return the exact DH robot of the chain ``base`` -> ``tip`` (module docstring)."""
    if units not in ('m', 'mm'):
        raise UrdfError(f'units must be m or mm, got {units!r}')
    chain = urdf.chain(base, tip)
    for joint in chain:
        if joint.type in ('floating', 'planar'):
            raise UrdfError(f'{urdf.source}: joint {joint.name!r}: {joint.type} joints '
                            'cannot be part of the chain (revolute, continuous, '
                            'prismatic or fixed only)')
        if joint.mimic:
            raise UrdfError(f'{urdf.source}: joint {joint.name!r}: a mimic joint cannot '
                            'be part of the chain (it is not an independent joint)')
    movable = [j for j in chain if j.type in MOVABLE]
    if not movable:
        raise UrdfError(f'{urdf.source}: no movable joint between {base!r} and {tip!r}')
    if len(movable) > MAX_JOINTS:
        # The rule of robot files, so that import-urdf writes nothing the others refuse.
        raise UrdfError(f'{urdf.source}: the chain {base!r} -> {tip!r} has '
                        f'{too_many_joints(len(movable))}')
    # The axes at q = 0, in the base link's frame.
    axes = []
    T = np.eye(4)
    for joint in chain:
        T = T @ joint.origin
        if joint.type in MOVABLE:
            axes.append((T[:3, 3].copy(), T[:3, :3] @ joint.axis))
    tip_pose = T
    point, z = axes[0]
    origin = point + float(-point @ z) * z
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x = _unit(x)
    F = np.eye(4)
    F[:3, 0], F[:3, 1], F[:3, 2], F[:3, 3] = x, np.cross(z, x), z, origin
    base_frame = F.copy()
    joints, frames = [], []
    for i, joint in enumerate(movable):
        last = i + 1 == len(movable)
        # Rounding-level values (1e-17 alpha of parallel axes) are zeros.
        theta, d, a, alpha, beta = (0.0 if abs(v) < 1e-13 else v for v in _dh_link(
            F, *(axes[i + 1] if not last else axes[i]), last))
        F = F @ link_transforms(theta, d, a, alpha, beta)
        frames.append(F)
        joints.append(Joint(name=joint.name, type='prismatic' if joint.type == 'prismatic'
                            else 'revolute', theta=theta, d=d, a=a, alpha=alpha, beta=beta,
                            limits=joint.limits))
    tool = np.linalg.inv(F) @ tip_pose
    joints = [replace(j, inertial=body) for j, body in
              zip(joints, chain_inertials(urdf, base, movable, frames))]
    robot = RobotDescription(name=name or urdf.name, joints=tuple(joints), length_unit=units,
                             angle_unit='rad', source=urdf.source,
                             base=_frame_or_none(base_frame), tool=_frame_or_none(tool),
                             base_frame=base, tool_frame=tip)
    _check(urdf, base, tip, robot)
    return robot


def chain_robot(text: str, source: str, base: str = '', tip: str = '') -> RobotDescription:
    """
    Return the DH robot of the chain ``base`` -> ``tip`` of URDF text.

    An empty ``base`` is the URDF's root link, an empty ``tip`` the single leaf below
    ``base`` (as the node's ``base_link`` and ``tip_link`` parameters say).
    """
    urdf = parse_urdf(text, source)
    base = base or urdf.root()
    return robot_from_urdf(urdf, base, tip or urdf.default_tip(base))


def _frame_or_none(T: np.ndarray) -> Optional[Frame]:
    """Return the Frame of T, or None where T is the identity (to rounding)."""
    if np.abs(T - np.eye(4)).max() < 1e-14:
        return None
    return Frame.from_matrix(T)


def _check(urdf: Urdf, base: str, tip: str, robot: RobotDescription) -> None:
    """Check the DH robot against the URDF's forward kinematics at random configurations."""
    rng = np.random.default_rng(0)
    for q in rng.uniform(-math.pi, math.pi, size=(20, robot.dof)):
        deviation = np.abs(exact_pose(robot, q) - urdf.pose(base, tip, q)).max()
        if not deviation < EXACT:
            raise UrdfError(f'{urdf.source}: the DH chain from {base!r} to {tip!r} is '
                            f'off the URDF by {deviation:.3g} (please report this URDF)')


def yaml_dict(robot: RobotDescription) -> dict:
    """Return the robot file of an imported robot, full precision (file units, rad)."""
    scale = LENGTH_UNITS[robot.length_unit]

    def number(value: float, length: bool = False) -> float:
        value = value / scale if length else value
        return 0.0 if abs(value) < 1e-15 else float(f'{value:.17g}')

    out = {'name': robot.name, 'units': {'length': robot.length_unit, 'angle': 'rad'}}
    for key, frame in (('base', robot.base), ('tool', robot.tool)):
        if frame is not None:
            out[key] = {'xyz': [number(v, True) for v in frame.xyz],
                        'rpy': [number(v) for v in frame.rpy]}
    out.update(robot.frames_entry())
    joints = []
    for joint in robot.joints:
        entry = {'name': joint.name, 'type': joint.type, 'theta': number(joint.theta),
                 'd': number(joint.d, True), 'a': number(joint.a, True),
                 'alpha': number(joint.alpha)}
        if joint.beta:
            entry['beta'] = number(joint.beta)
        if joint.limits is not None:
            entry['limits'] = [number(v, not joint.revolute) for v in joint.limits]
        if joint.inertial is not None:
            entry['inertial'] = {'mass': number(joint.inertial.mass),
                                 'com': [number(v, True) for v in joint.inertial.com]}
        joints.append(entry)
    out['joints'] = joints
    return out

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A calibrated URDF: the chain's joint origins moved so that its kinematics are exact.

The URDF chain ``base`` -> ``tip`` is the DH robot
:func:`~scrpe_ros.urdf.urdf_import.robot_from_urdf`
makes of it; with errors, its exact perturbed pose is (:mod:`scrpe_ros.model.description`)

    T(q) = base D(e_base) A'_1(q_1) ... A'_N(q_N) tool D(e_tool),
    A'_i(q) = J_i(q) K'_i,   K'_i = A_i(m_i + Dm_i) at zero joint value (Eq. 4),

J_i the motion of joint i about or along the z axis of DH frame i-1. Each URDF joint
frame of a movable joint i is a constant G_i in DH frame i-1 (both have the joint
axis as z, resp. ``axis``, through their origin), taken from the nominal chain at
q = 0; so J_i(q) G_i = G_i M_i(q) with M_i the URDF joint motion, and the URDF
reproduces T(q) when each link keeps its place relative to the joint axis that moves
it. The links of the chain fall into groups by the DH frame they ride on:

* group 0: the links from the first joint of the chain to the child of the first
  movable joint, which move with the base, Y_0 = base D(e_base) base^-1;
* group m: the child of movable joint m+1 and the fixed links after it, up to the
  parent of the next movable joint, Y_m = F'_m F_m^-1 (F_m, F'_m the nominal and
  calibrated DH frame m at q = 0);
* group N: the tip link, the child of the last fixed joint of the chain, which
  carries the last link's errors and the tool error, Y_N = F'_N tool D(e_tool)
  (F_N tool)^-1.

Each link at q = 0 is placed at Y_g L (L its nominal pose in the base link), so a
joint k between links of groups g and h gets the origin L_{k-1}^-1 Y_g^-1 Y_h L_k;
within a group the origins do not change. So exactly these origins change: the first
joint of the chain (the base error), each movable joint but the first (the errors of
the link before it; for joint i this is (fixed joints between)^-1 G_{i-1}^-1 K'_{i-1}
G_i) and the last fixed joint before the tip (the last link's and the tool's errors).
Where the tip is the child of the last movable joint there is no joint to take the
last link's and the tool's errors: non-zero ones are refused. A link's frame moves
only by the calibration, never to a DH frame, so meshes and inertias stay on their
links.

The origins are written as ``xyz``, ``rpy`` with full precision (``repr``), rpy by
:func:`~scrpe_ros.model.rotations.rpy_from_rotation`, and checked, as written, against
:func:`~scrpe_ros.model.kinematics.exact_pose` at random configurations (to 1e-9 m and rad)
before they are returned.
"""

from dataclasses import dataclass, replace
import re
from typing import Dict, List, Sequence, Tuple
import xml.parsers.expat

import numpy as np

from .urdf_import import EXACT, MOVABLE, Urdf, UrdfError
from ..model.description import frame_matrix, RobotDescription
from ..model.error_layout import ErrorValues, small_error_violations
from ..model.kinematics import exact_pose, link_transforms
from ..model.rotations import frame_transforms, rotation_log, rpy_from_rotation

#: Errors larger than this (m, rad) are refused: the calibrated URDF is checked to EXACT,
#: which float64 rounding alone breaks from about 1e6 (a 1e300 angle swallows the joint
#: value added to it, a 1e300 length overflows the pose); 1e3 leaves a margin of 1000.
MAX_EXPORT_ERROR = 1e3
#: The names of one origin in the kinematics YAML (ur_description's order).
YAML_KEYS = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')


@dataclass(frozen=True)
class JointOrigin:
    """The calibrated origin of one joint of the chain (SI); ``changed`` if it moved."""

    joint: str
    child: str
    xyz: Tuple[float, float, float]
    rpy: Tuple[float, float, float]
    changed: bool

    def matrix(self) -> np.ndarray:
        """Return the origin as a 4x4, from the numbers that are written."""
        return frame_matrix(self.xyz, self.rpy)


def _numbers(values: Sequence[float]) -> Tuple[float, ...]:
    return tuple(float(v) + 0.0 for v in values)  # + 0.0: no -0.0 in the files


def _origin(joint, T: np.ndarray, changed: bool) -> JointOrigin:
    return JointOrigin(joint=joint.name, child=joint.child, xyz=_numbers(T[:3, 3]),
                       rpy=_numbers(rpy_from_rotation(T[:3, :3])), changed=changed)


def _dh_frames(robot: RobotDescription, links: np.ndarray, base: np.ndarray) -> np.ndarray:
    """DH frames 0..N at q = 0 in the base link, (N + 1, 4, 4), with link errors (N, 5)."""
    params = np.array([j.parameters() for j in robot.joints]) + links
    frames = [base]
    for A in link_transforms(*params.T):
        frames.append(frames[-1] @ A)
    return np.array(frames)


def check_error_range(robot: RobotDescription, errors, source: str = 'errors') -> None:
    """Refuse SI ``errors`` beyond :data:`MAX_EXPORT_ERROR`, naming the first one."""
    violations = small_error_violations(errors, MAX_EXPORT_ERROR, MAX_EXPORT_ERROR,
                                        robot.layout)
    if violations:
        first = violations[0]
        scale = robot.angle_scale if first.angle else robot.length_scale
        unit = robot.angle_unit if first.angle else robot.length_unit
        more = f' (and {len(violations) - 1} more)' if len(violations) > 1 else ''
        raise ValueError(f'{source}: {first.name} = {first.value / scale:g} {unit} is out of '
                         f'range{more}: a calibrated URDF takes errors up to '
                         f'{first.bound / scale:g} {unit} (float64 cannot hold the joint '
                         'origins exactly beyond)')


def calibrated_origins(urdf: Urdf, base: str, tip: str, robot: RobotDescription,
                       errors, errors_source: str = 'errors') -> List[JointOrigin]:
    """
    Return the origin of every joint of the chain ``base`` -> ``tip``, calibrated.

    ``robot`` is ``robot_from_urdf(urdf, base, tip)``; ``errors`` its SI errors, (N, 5)
    or (5N + 12,), at most :data:`MAX_EXPORT_ERROR` (:func:`check_error_range`, the
    message naming ``errors_source``). The joints come in chain order; ``changed``
    marks those whose origin moved (module docstring), the others keep the URDF's.
    """
    check_error_range(robot, errors, errors_source)
    chain = urdf.chain(base, tip)
    movable = [k for k, joint in enumerate(chain) if joint.type in MOVABLE]
    if tuple(chain[k].name for k in movable) != robot.joint_names:
        raise ValueError(f'{urdf.source}: the robot ({", ".join(robot.joint_names)}) is '
                         f'not the chain {base!r} -> {tip!r}')
    values = ErrorValues.of(robot.layout, errors)
    links, base_error, tool_error = values.links, values.base, values.tool
    nominal = _dh_frames(robot, np.zeros_like(links), robot.base_matrix())
    calibrated = _dh_frames(robot, links, robot.base_matrix() @ frame_transforms(base_error))
    tool = robot.tool_matrix()
    moves = [calibrated[m] @ np.linalg.inv(nominal[m]) for m in range(robot.dof)]
    moves.append(calibrated[-1] @ tool @ frame_transforms(tool_error)
                 @ np.linalg.inv(nominal[-1] @ tool))
    # What each group of links carries: the base error, link m's errors, the last
    # link's and the tool's.
    carried = [base_error] + [links[m] for m in range(robot.dof - 1)]
    carried.append(np.concatenate([links[-1], tool_error]))
    tip_is_fixed = chain[-1].type == 'fixed'
    if not tip_is_fixed and np.any(carried[-1] != 0):
        raise UrdfError(
            f'{urdf.source}: the tip link {tip!r} is the child of the movable joint '
            f'{chain[-1].name!r}, so the errors of its link and the tool error (not zero) '
            'have no fixed joint to go into: choose a tip link below a fixed joint after '
            'it')
    groups = []
    for k in range(len(chain)):
        if tip_is_fixed and k == len(chain) - 1:
            groups.append(robot.dof)
        else:
            groups.append(max(0, sum(1 for m in movable if m <= k) - 1))
    poses = []
    T = np.eye(4)
    for joint in chain:
        T = T @ joint.origin
        poses.append(T)
    out = []
    for k, joint in enumerate(chain):
        before = groups[k - 1] if k else -1
        if groups[k] == before or not np.any(carried[groups[k]] != 0):
            out.append(_origin(joint, joint.origin, False))
            continue
        parent = np.eye(4) if k == 0 else moves[before] @ poses[k - 1]
        out.append(_origin(joint, np.linalg.inv(parent) @ moves[groups[k]] @ poses[k],
                           True))
    _check(urdf, base, tip, robot, errors, out)
    return out


def _with_origins(urdf: Urdf, origins: Sequence[JointOrigin]) -> Urdf:
    """Return ``urdf`` with the given joint origins (as written)."""
    joints = dict(urdf.joints)
    for origin in origins:
        joints[origin.child] = replace(joints[origin.child], origin=origin.matrix())
    return replace(urdf, joints=joints)


def _check(urdf: Urdf, base: str, tip: str, robot: RobotDescription, errors,
           origins: Sequence[JointOrigin]) -> None:
    """Check the calibrated URDF against the exact perturbed kinematics."""
    calibrated = _with_origins(urdf, origins)
    for q in robot.sample_configurations(20, seed=1):
        deviation = np.abs(calibrated.pose(base, tip, q) - exact_pose(robot, q, errors)).max()
        if not deviation < EXACT:
            raise UrdfError(f'{urdf.source}: the calibrated chain from {base!r} to {tip!r} '
                            f'is off the exact kinematics by {deviation:.3g} (please report '
                            'this URDF)')


# --- writing ------------------------------------------------------------------------------

def _text(values: Sequence[float]) -> str:
    return ' '.join(repr(v) for v in values)


#: A start tag (quoted attribute values may hold '>').
_START_TAG = re.compile(rb'<(?:[^>"\']|"[^"]*"|\'[^\']*\')*>')


def _tag_end(data: bytes, start: int) -> int:
    """Return the index just after the start tag that begins at ``start``."""
    return _START_TAG.match(data, start).end()


def _joint_places(text: str, source: str) -> Dict[str, Tuple[int, int]]:
    """
    Byte places of the joints' origins in UTF-8 ``text``, by child link.

    (start, end) of the first ``<origin>`` start tag of each ``<joint>`` under
    ``<robot>``, or (end, end) of the joint's start tag where it has none. The
    standard XML parser's events give the places, so that everything else is kept
    byte for byte (comments, formatting, other elements).
    """
    data = text.encode('utf-8')
    parser = xml.parsers.expat.ParserCreate()
    depth = 0
    joint: Dict[str, object] = {}
    places: Dict[str, Tuple[int, int]] = {}

    def start(name, attributes):
        nonlocal depth, joint
        depth += 1
        here = parser.CurrentByteIndex
        if depth == 2 and name == 'joint':
            joint = {'start': here}
        elif depth == 3 and joint and name == 'child':
            joint['child'] = attributes.get('link')
        elif depth == 3 and joint and name == 'origin' and 'origin' not in joint:
            joint['origin'] = here

    def end(name):
        nonlocal depth, joint
        if depth == 2 and joint:
            if 'origin' in joint:
                places[joint['child']] = (joint['origin'], _tag_end(data, joint['origin']))
            else:
                after = _tag_end(data, joint['start'])
                places[joint['child']] = (after, after)
            joint = {}
        depth -= 1

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as exc:
        raise UrdfError(f'{source}: not valid XML (line {exc.lineno})') from None
    return places


def _origin_tag(tag: bytes, origin: JointOrigin) -> bytes:
    """Return the ``<origin>`` start tag with xyz and rpy replaced (or added), the rest kept."""
    for name, values in (('xyz', origin.xyz), ('rpy', origin.rpy)):
        value = _text(values).encode()
        attribute = re.compile(rb'(\s%s\s*=\s*(["\']))(.*?)\2' % name.encode(), re.DOTALL)
        if attribute.search(tag):
            tag = attribute.sub(lambda match: match.group(1) + value + match.group(2), tag,
                                count=1)
        else:
            close = len(tag) - (2 if tag.endswith(b'/>') else 1)
            tag = tag[:close].rstrip() + b' %s="%s"' % (name.encode(), value) + tag[close:]
    return tag


def calibrated_urdf_text(text: str, source: str, origins: Sequence[JointOrigin]) -> str:
    """
    Return URDF ``text`` with the changed origins written in, everything else as it was.

    A joint without an ``<origin>`` gets one after its start tag, indented as the
    element after it.
    """
    places = _joint_places(text, source)
    data = text.encode('utf-8')
    edits = []
    for origin in origins:
        if not origin.changed:
            continue
        start, end = places[origin.child]
        if start < end:
            edits.append((start, end, _origin_tag(data[start:end], origin)))
        else:
            following = data[end:len(data) - len(data[end:].lstrip())]
            edits.append((end, end, following + _origin_tag(b'<origin/>', origin)))
    for start, end, new in sorted(edits, reverse=True):
        data = data[:start] + new + data[end:]
    return data.decode('utf-8')


def kinematics_yaml(origins: Sequence[JointOrigin]) -> dict:
    """
    Return the chain's origins as ``{kinematics: {JOINT: {x, y, z, roll, pitch, yaw}}}``.

    The shape of ur_description's ``default_kinematics.yaml`` (keyed by the URDF joint
    names; metres, radians, full precision).
    """
    return {'kinematics': {o.joint: dict(zip(YAML_KEYS, o.xyz + o.rpy)) for o in origins}}


def largest_change(urdf: Urdf, origins: Sequence[JointOrigin]) -> Tuple[float, float]:
    """(m, rad): the largest translation and rotation of a changed origin."""
    length = angle = 0.0
    for origin in origins:
        if origin.changed:
            delta = np.linalg.inv(urdf.joints[origin.child].origin) @ origin.matrix()
            length = max(length, float(np.linalg.norm(delta[:3, 3])))
            angle = max(angle, float(np.linalg.norm(rotation_log(delta[:3, :3]))))
    return length, angle

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
ur_description's kinematics file of a calibrated chain (``export-urdf --format ur``).

Universal Robots' ur_description builds its arm from a kinematics file (its
``kinematics_params``, ur_robot_driver's ``kinematics_params_file``)::

    kinematics:
      shoulder: {x, y, z, roll, pitch, yaw}     # shoulder_pan_joint's origin
      upper_arm: ...                             # shoulder_lift_joint's
      forearm: ...                               # elbow_joint's
      wrist_1: ...  wrist_2: ...  wrist_3: ...   # wrist_1_joint .. wrist_3_joint's
      hash: calib_...

``ur_macro.xacro`` writes each entry as the ``<origin xyz="x y z" rpy="roll pitch
yaw"/>`` of its joint (axis z) and keeps the frames around them fixed:
base_link -> base_link_inertia ``rpy="0 0 pi"``, wrist_3_link -> flange ``rpy="0
-pi/2 -pi/2"``, flange -> tool0 ``rpy="pi/2 0 pi/2"`` (all at xyz 0). So the URDF it
builds is, base_link -> tool0,

    T(q) = B S_1 Rz(q_1) S_2 Rz(q_2) ... S_6 Rz(q_6) F,   B, F the fixed frames.

From the calibrated origins O_0 .. O_8 of that chain
(:func:`~scrpe_ros.urdf.urdf_export.calibrated_origins`, exact:
T(q) = O_0 O_1 Rz(q_1) ... O_6 Rz(q_6) O_7 O_8):

* ``shoulder`` = B^-1 O_0 O_1: the base error, which O_0 carries, folded in;
* ``upper_arm`` .. ``wrist_2`` = O_2 .. O_5 (the errors of the link before each);
* ``wrist_3`` = O_6 X, X the screw about wrist_3's axis by the last link's theta
  and d errors (it commutes with Rz(q_6), so it moves before the rotation);
* what is left after the rotation, ``tcp`` = F^-1 X^-1 O_7 O_8 (tool0 -> TCP): the
  last link's a, alpha and beta errors and the tool error, which no entry can hold.
  It is identity, and not written, when those errors are zero; otherwise the
  controller's TCP setting takes it.

The numbers are written at full precision and checked, as written, by building the
chain as the xacro does against :func:`~scrpe_ros.model.kinematics.exact_pose` at
random configurations (to 1e-9 m and rad). ``hash`` is ``calib_`` and a decimal
number from the SHA-256 of the 36 values, as UR's own (``calib_`` and a hash of the
controller's DH parameters): it names these values; it is not the controller's.
"""

from dataclasses import dataclass
import hashlib
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from .urdf_export import JointOrigin
from .urdf_import import EXACT, Urdf, UrdfError
from ..model.description import frame_matrix, RobotDescription
from ..model.error_layout import ErrorValues
from ..model.kinematics import exact_pose, link_transforms
from ..model.rotations import rotation_log, rpy_from_rotation

#: The entries of the kinematics file: (entry, joint, child link), ur_macro.xacro's.
ENTRIES = (('shoulder', 'shoulder_pan_joint', 'shoulder_link'),
           ('upper_arm', 'shoulder_lift_joint', 'upper_arm_link'),
           ('forearm', 'elbow_joint', 'forearm_link'),
           ('wrist_1', 'wrist_1_joint', 'wrist_1_link'),
           ('wrist_2', 'wrist_2_joint', 'wrist_2_link'),
           ('wrist_3', 'wrist_3_joint', 'wrist_3_link'))
#: The fixed joints of ur_macro.xacro on the chain: (joint, child link, rpy); xyz 0.
BASE_INERTIA = ('base_link-base_link_inertia', 'base_link_inertia', (0.0, 0.0, math.pi))
FLANGE = ('wrist_3-flange', 'flange', (0.0, -math.pi / 2.0, -math.pi / 2.0))
TOOL0 = ('flange-tool0', 'tool0', (math.pi / 2.0, 0.0, math.pi / 2.0))
#: The keys of one entry, in the file's order.
KEYS = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
#: A fixed origin of the URDF counts as the xacro's within this (m, rad).
SAME = 1e-9


def fixed_frame(rpy: Sequence[float]) -> np.ndarray:
    """Return one of the xacro's fixed frames (xyz 0) as a 4x4."""
    return frame_matrix((0.0, 0.0, 0.0), rpy)


def _expected(prefix: str) -> List[Tuple[str, str, Optional[Tuple[float, ...]]]]:
    """(joint, child link, fixed rpy or None for a movable joint) of the whole chain."""
    rows = [BASE_INERTIA] + [(joint, child, None) for _, joint, child in ENTRIES]
    return [(prefix + joint, prefix + child, rpy) for joint, child, rpy in
            rows + [FLANGE, TOOL0]]


def check_ur_chain(urdf: Urdf, base: str, tip: str) -> str:
    """
    Check that ``base`` -> ``tip`` is the chain ur_description makes; return its prefix.

    base_link -> base_link_inertia -> the six joints -> flange -> tool0, names with
    one ``tf_prefix``, axes z, the fixed origins the xacro's. Raises UrdfError (one
    line) naming what differs.
    """
    prefix = base[:-len('base_link')] if base.endswith('base_link') else None
    if prefix is None or tip != prefix + 'tool0':
        raise UrdfError(f'{urdf.source}: --format ur takes the chain from base_link to tool0 '
                        f'of ur_description (a tf_prefix allowed), not {base!r} -> {tip!r}')
    chain = urdf.chain(base, tip)
    expected = _expected(prefix)
    have = [joint.child for joint in chain]
    missing = [child for _, child, _ in expected if child not in have]
    extra = [child for child in have if child not in {c for _, c, _ in expected}]
    if missing or extra:
        shape = ' -> '.join([base] + [child for _, child, _ in expected])
        what = [f'has no link {", ".join(missing)}'] if missing else []
        what += [f'has link {", ".join(extra)} that it has not'] if extra else []
        raise UrdfError(f"{urdf.source}: --format ur needs ur_description's chain {shape}; "
                        f'{base} -> {tip} {" and ".join(what)}')
    for joint, (name, child, rpy) in zip(chain, expected):
        _check_joint(urdf.source, joint, name, rpy)
    return prefix


def _check_joint(source: str, joint, name: str, rpy) -> None:
    """One joint of the chain against the xacro's (name, type, axis, fixed origin)."""
    where = f'{source}: --format ur: the joint to {joint.child!r}'
    if joint.name != name:
        raise UrdfError(f"{where} is {joint.name!r}, ur_description's is {name!r}")
    if rpy is None:
        if joint.type not in ('revolute', 'continuous'):
            raise UrdfError(f"{where} is {joint.type}, ur_description's is revolute")
        if np.abs(joint.axis - (0.0, 0.0, 1.0)).max() > SAME:
            raise UrdfError(f'{where} has axis {" ".join(f"{v:g}" for v in joint.axis)}, '
                            "ur_description's is 0 0 1")
        return
    if joint.type != 'fixed':
        raise UrdfError(f"{where} is {joint.type}, ur_description's is fixed")
    if np.abs(joint.origin - fixed_frame(rpy)).max() > SAME:
        raise UrdfError(f"{where} has not ur_description's origin (xyz 0 0 0, rpy "
                        f'{" ".join(f"{v:.6g}" for v in rpy)})')


@dataclass(frozen=True)
class UrKinematics:
    """The six entries (x, y, z, roll, pitch, yaw; m, rad), ``tcp`` or None, ``hash``."""

    entries: Dict[str, Tuple[float, ...]]
    tcp: Optional[Tuple[float, ...]]
    hash: str  # noqa: A003 (the file's name)

    def data(self) -> dict:
        """Return the file's mapping: ``kinematics`` (entries, hash), then ``tcp``."""
        kinematics = {name: dict(zip(KEYS, values)) for name, values in self.entries.items()}
        kinematics['hash'] = self.hash
        out = {'kinematics': kinematics}
        if self.tcp is not None:
            out['tcp'] = dict(zip(KEYS, self.tcp))
        return out

    def text(self, header: str = '') -> str:
        """Return the file: ``header`` as comment lines, then block YAML as UR's files."""
        comments = ''.join(f'# {line}\n' for line in header.splitlines())
        return comments + yaml.safe_dump(self.data(), sort_keys=False,
                                         default_flow_style=False)

    def tcp_pose(self) -> Tuple[float, ...]:
        """``tcp`` as the controller's TCP pose p[x, y, z, rx, ry, rz] (rotation vector)."""
        T = frame_matrix(self.tcp[:3], self.tcp[3:])
        return tuple(T[:3, 3]) + tuple(float(v) for v in rotation_log(T[:3, :3]))

    def pose(self, q: Sequence[float]) -> np.ndarray:
        """base_link -> tool0 (-> TCP with ``tcp``) as ur_description's xacro builds it."""
        T = fixed_frame(BASE_INERTIA[2])
        for (name, _, _), value in zip(ENTRIES, q):
            values = self.entries[name]
            T = T @ frame_matrix(values[:3], values[3:]) @ link_transforms(value, 0, 0, 0, 0)
        T = T @ fixed_frame(FLANGE[2]) @ fixed_frame(TOOL0[2])
        return T if self.tcp is None else T @ frame_matrix(self.tcp[:3], self.tcp[3:])


def _numbers(T: np.ndarray) -> Tuple[float, ...]:
    return tuple(float(v) + 0.0 for v in T[:3, 3]) + tuple(
        float(v) + 0.0 for v in rpy_from_rotation(T[:3, :3]))  # + 0.0: no -0.0


def kinematics_hash(entries: Dict[str, Tuple[float, ...]]) -> str:
    """Return ``calib_`` and a decimal number from the SHA-256 of the values."""
    text = ' '.join(repr(v) for name, _, _ in ENTRIES for v in entries[name])
    return 'calib_' + str(int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], 'big'))


def _wrist_3_screw(chain, robot: RobotDescription, links: np.ndarray) -> np.ndarray:
    """Return the last link's theta and d errors as a screw in wrist_3_link's frame."""
    params = np.array([j.parameters() for j in robot.joints])
    frame = robot.base_matrix()
    for A in link_transforms(*params[:-1].T):
        frame = frame @ A
    link = np.eye(4)
    for joint in chain[:7]:  # base_link -> wrist_3_link, at q = 0
        link = link @ joint.origin
    P = np.linalg.inv(frame) @ link  # wrist_3_link in DH frame 5: a screw about z
    screw = link_transforms(links[-1, 0], links[-1, 1], 0.0, 0.0, 0.0)
    return np.linalg.inv(P) @ screw @ P


def ur_kinematics(urdf: Urdf, base: str, tip: str, robot: RobotDescription, errors,
                  origins: Sequence[JointOrigin]) -> UrKinematics:
    """
    Return the kinematics file of the calibrated chain (module docstring).

    ``origins`` are ``calibrated_origins(urdf, base, tip, robot, errors)``; ``robot``
    is ``robot_from_urdf(urdf, base, tip)``, ``errors`` its SI errors.
    """
    check_ur_chain(urdf, base, tip)
    calibrated = [origin.matrix() for origin in origins]
    values = ErrorValues.of(robot.layout, errors)
    links, tool_error = values.links, values.tool
    X = _wrist_3_screw(urdf.chain(base, tip), robot, links)
    matrices = [np.linalg.inv(fixed_frame(BASE_INERTIA[2])) @ calibrated[0] @ calibrated[1]]
    matrices += calibrated[2:6] + [calibrated[6] @ X]
    entries = {name: _numbers(T) for (name, _, _), T in zip(ENTRIES, matrices)}
    tcp = None
    if np.any(links[-1, 2:] != 0) or np.any(tool_error != 0):
        tail = fixed_frame(FLANGE[2]) @ fixed_frame(TOOL0[2])
        tcp = _numbers(np.linalg.inv(tail) @ np.linalg.inv(X) @ calibrated[7] @ calibrated[8])
    result = UrKinematics(entries, tcp, kinematics_hash(entries))
    for q in robot.sample_configurations(20, seed=2):
        deviation = np.abs(result.pose(q) - exact_pose(robot, q, errors)).max()
        if not deviation < EXACT:
            raise UrdfError(f"{urdf.source}: ur_description's chain from the kinematics is "
                            f'off the exact kinematics by {deviation:.3g} (please report '
                            'this URDF)')
    return result

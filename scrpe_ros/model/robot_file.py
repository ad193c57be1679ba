# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The robot file (YAML, schema in docs/model.md) -> a validated RobotDescription.

Lengths and angles are converted to SI on reading; a modified-DH table becomes classic DH
(:func:`~scrpe_ros.model.description.mdh_to_dh`). Every problem is one line naming the file,
the joint and the field.
"""

from dataclasses import replace
import os
import re

import numpy as np

from .description import ANGLE_UNITS, CONVENTIONS, DEFAULT_GRAVITY, Frame, Inertial, Joint, \
    JOINT_TYPES, LENGTH_UNITS, MAX_JOINTS, mdh_to_dh, RobotDescription, too_many_joints
from .error_layout import ANGLE_KEYS, ERROR_KEYS, FRAMES
from .errors_file import parse_errors
from .yaml_files import file_error, read_number, read_units, read_yaml

_JOINT_KEYS = frozenset(('name', 'type', 'limits', 'inertial') + ERROR_KEYS)
_ROBOT_KEYS = frozenset(('name', 'units', 'convention', 'base', 'tool', 'frames', 'joints',
                         'errors', 'base_error', 'tool_error', 'payload', 'gravity'))
#: The frame names a robot file may give (``frames: {base: NAME, tool: NAME}``).
FRAME_NAME_KEYS = ('base', 'tool')


def _joint(path: str, index: int, entry, length_scale: float, angle_scale: float,
           names: set) -> Joint:
    where = f'joint {index + 1}'
    if not isinstance(entry, dict):
        raise file_error(path, where, 'must be a mapping with type, theta, d, a, alpha')
    name = entry.get('name', f'joint{index + 1}')
    if not isinstance(name, str) or not name:
        raise file_error(path, where, f'name must be a non-empty string, got {name!r}')
    where = f'joint {index + 1} ({name})'
    if name in names:
        raise file_error(path, where, 'name is used by an earlier joint')
    names.add(name)
    unknown = set(entry) - _JOINT_KEYS
    if unknown:
        raise file_error(path, where, f'unknown key {sorted(map(str, unknown))[0]!r} '
                         f'(expected {", ".join(sorted(_JOINT_KEYS))})')
    joint_type = entry.get('type')
    if joint_type not in JOINT_TYPES:
        raise file_error(path, where, f'type: unknown joint type {joint_type!r} '
                         '(expected revolute or prismatic)')
    values = {}
    for key in ERROR_KEYS:
        if key not in entry:
            if key == 'beta':
                values[key] = 0.0
                continue
            raise file_error(path, where, f'{key}: missing')
        scale = angle_scale if key in ANGLE_KEYS else length_scale
        values[key] = read_number(path, where, key, entry[key]) * scale
    limits = None
    if entry.get('limits') is not None:
        raw = entry['limits']
        if not isinstance(raw, list) or len(raw) != 2:
            raise file_error(path, where, f'limits must be [lower, upper], got {raw!r}')
        scale = angle_scale if joint_type == 'revolute' else length_scale
        low, high = (read_number(path, where, 'limits', x) * scale for x in raw)
        if not low < high:
            raise file_error(path, where, f'limits: lower {raw[0]!r} is not below upper '
                             f'{raw[1]!r}')
        limits = (low, high)
    inertial = None
    if entry.get('inertial') is not None:
        inertial = read_inertial(path, f'{where}: inertial', entry['inertial'], length_scale)
    return Joint(name=name, type=joint_type, limits=limits, inertial=inertial, **values)


def read_inertial(path: str, where: str, data, length_scale: float) -> Inertial:
    """Read ``{mass: KG, com: [x, y, z]}`` (com in file length units) -> SI."""
    if not isinstance(data, dict) or 'mass' not in data:
        raise file_error(path, where, 'must be a mapping {mass: KG, com: [x, y, z]}')
    unknown = set(data) - {'mass', 'com'}
    if unknown:
        raise file_error(path, where, f'unknown key {sorted(map(str, unknown))[0]!r} '
                         '(expected mass, com)')
    mass = read_number(path, where, 'mass', data['mass'])
    if mass < 0:
        raise file_error(path, where, f'mass must not be negative, got {data["mass"]!r}')
    raw = data.get('com', [0, 0, 0])
    if not isinstance(raw, list) or len(raw) != 3:
        raise file_error(path, where, f'com must be a list of three numbers, got {raw!r}')
    return Inertial(mass, tuple(read_number(path, where, 'com', x) * length_scale
                                for x in raw))


def _gravity(path: str, raw) -> tuple:
    """Read ``gravity: [gx, gy, gz]`` (m/s^2, base frame); the default when absent."""
    if raw is None:
        return DEFAULT_GRAVITY
    if not isinstance(raw, list) or len(raw) != 3:
        raise file_error(path, 'gravity', f'must be a list of three numbers (m/s^2), got '
                         f'{raw!r}')
    return tuple(read_number(path, 'gravity', 'gravity', x) for x in raw)


def _frame(path: str, key: str, data, length_scale: float, angle_scale: float) -> Frame:
    """Read a base: or tool: mapping {xyz: [x, y, z], rpy: [roll, pitch, yaw]} (file units)."""
    if not isinstance(data, dict):
        raise file_error(path, key, 'must be a mapping like {xyz: [0, 0, 0], rpy: [0, 0, 0]}')
    unknown = set(data) - {'xyz', 'rpy'}
    if unknown:
        raise file_error(path, key, f'unknown key {sorted(map(str, unknown))[0]!r} '
                         '(expected xyz, rpy)')
    values = []
    for part, scale in (('xyz', length_scale), ('rpy', angle_scale)):
        raw = data.get(part, [0, 0, 0])
        if not isinstance(raw, list) or len(raw) != 3:
            raise file_error(path, key, f'{part} must be a list of three numbers, got {raw!r}')
        values.append(tuple(read_number(path, key, part, x) * scale for x in raw))
    return Frame(*values)


def _frame_names(path: str, data) -> dict:
    """Validate ``frames: {base: NAME, tool: NAME}`` (either optional)."""
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise file_error(path, 'frames', 'must be a mapping {base: NAME, tool: NAME}')
    unknown = set(data) - set(FRAME_NAME_KEYS)
    if unknown:
        raise file_error(path, 'frames', f'unknown key {sorted(map(str, unknown))[0]!r} '
                         '(expected base, tool)')
    for key, name in data.items():
        # tf2 frame ids (and URDF link names) are free text: no spaces, not empty.
        if not isinstance(name, str) or not re.fullmatch(r'\S+', name):
            raise file_error(path, f'frames.{key}', f'must be a frame name (no spaces), got '
                             f'{name!r}')
    return dict(data)


def parse_robot(path: str, data) -> RobotDescription:
    """Validate a loaded robot mapping; ``path`` is used in messages only."""
    if not isinstance(data, dict):
        raise file_error(path, '', 'must be a mapping with name and joints')
    unknown = set(data) - _ROBOT_KEYS
    if unknown:
        raise file_error(path, '', f'unknown key {sorted(map(str, unknown))[0]!r} '
                         f'(expected {", ".join(sorted(_ROBOT_KEYS))})')
    default_name = os.path.splitext(os.path.basename(path))[0] or 'robot'
    name = data.get('name', default_name)
    if not isinstance(name, str) or not name:
        raise file_error(path, 'name', f'must be a non-empty string, got {name!r}')
    length_unit, angle_unit = read_units(path, data.get('units'))
    length_scale, angle_scale = LENGTH_UNITS[length_unit], ANGLE_UNITS[angle_unit]
    convention = data.get('convention', 'dh')
    if convention not in CONVENTIONS:
        raise file_error(path, 'convention', f'unknown convention {convention!r} '
                         '(expected dh or mdh)')
    joints_data = data.get('joints')
    if not isinstance(joints_data, list) or not joints_data:
        raise file_error(path, 'joints', 'must be a non-empty list, one entry per joint')
    if len(joints_data) > MAX_JOINTS:
        raise file_error(path, 'joints', too_many_joints(len(joints_data)))
    names: set = set()
    joints = tuple(_joint(path, i, entry, length_scale, angle_scale, names)
                   for i, entry in enumerate(joints_data))
    frames = {key: _frame(path, key, data[key], length_scale, angle_scale)
              if data.get(key) is not None else None for key in FRAMES}
    if convention == 'mdh':
        for i, joint in enumerate(joints):
            if joint.beta:
                raise file_error(path, f'joint {i + 1} ({joint.name})',
                                 'beta: not used with convention mdh')
        joints, first = mdh_to_dh(joints)
        base = frames['base'].matrix() if frames['base'] is not None else np.eye(4)
        frames['base'] = Frame.from_matrix(base @ first)
    names = _frame_names(path, data.get('frames'))
    robot = RobotDescription(name=name, joints=joints, length_unit=length_unit,
                             angle_unit=angle_unit, source=path, base=frames['base'],
                             tool=frames['tool'], base_frame=names.get('base', ''),
                             tool_frame=names.get('tool', ''),
                             payload=None if data.get('payload') is None else read_inertial(
                                 path, 'payload', data['payload'], length_scale),
                             gravity=_gravity(path, data.get('gravity')))
    if any(key in data for key in ('errors', 'base_error', 'tool_error')):
        robot = replace(robot, errors=parse_errors(path, data, robot))
    return robot


def load_robot(path: str) -> RobotDescription:
    """Read and validate a robot YAML file (schema in docs/model.md)."""
    return parse_robot(path, read_yaml(path, 'robot'))

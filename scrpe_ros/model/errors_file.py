# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The errors file: the error parameters of one robot, read, checked and written.

The one module the node, ``scrpe identify`` and ``scrpe update-errors`` read and write
errors files through. Values are in the robot file's units in the file and SI inside;
``robot:`` and ``fingerprint:`` (:func:`~scrpe_ros.model.description.robot_fingerprint`)
say whose errors they are.

``gravity_load: {JOINT: k}`` is the load term beside them
(:mod:`scrpe_ros.model.gravity`): k in the file's angle unit per N m (its length unit
per N for a prismatic joint), with ``mass_fingerprint:``
(:func:`~scrpe_ros.model.description.mass_fingerprint`) naming the mass properties it
was fitted with. A file without it has no load term.
"""

import numpy as np

from .description import ErrorsForAnotherRobot, mass_fingerprint, robot_fingerprint, \
    RobotDescription
from .error_layout import ERROR_KEYS, ErrorValues, FRAME_ERROR_KEYS
from .yaml_files import file_error, read_named_numbers, read_number, read_units, read_yaml

_ERROR_FILE_KEYS = frozenset(('errors', 'base_error', 'tool_error', 'name', 'robot',
                              'fingerprint', 'units', 'gravity_load', 'mass_fingerprint'))


def _frame_error(path: str, key: str, data, robot: 'RobotDescription') -> np.ndarray:
    """Read a base_error: or tool_error: mapping {x, y, z, rx, ry, rz} (file units) -> SI."""
    return read_named_numbers(path, key, data, FRAME_ERROR_KEYS) * robot.layout.frame_scales()


def parse_link_errors(path: str, rows, robot: RobotDescription) -> np.ndarray:
    """Validate error rows (file units) for ``robot``; return SI array (N, 5)."""
    if not isinstance(rows, list):
        raise file_error(path, 'errors', 'must be a list with one mapping per joint')
    if len(rows) != robot.dof:
        raise file_error(path, 'errors', f'has {len(rows)} rows, the robot '
                         f'{robot.name!r} has {robot.dof} joints')
    out = np.array([read_named_numbers(path, f'errors row {i + 1} ({robot.joints[i].name})',
                                       row, ERROR_KEYS) for i, row in enumerate(rows)])
    return out.reshape(robot.layout.link_shape) * robot.layout.link_scales()


def parse_errors(path: str, data: dict, robot: RobotDescription) -> ErrorValues:
    """
    Read the error keys of a mapping (``errors:``, ``base_error:``, ``tool_error:``), SI.

    ``errors:`` may be missing when a frame error is given; a missing key is zero.
    """
    links = parse_link_errors(path, data['errors'], robot) if 'errors' in data else None
    if 'base_error' not in data and 'tool_error' not in data:
        return ErrorValues.from_links(robot.layout, links)
    return ErrorValues.from_links(
        robot.layout, links, _frame_error(path, 'base_error', data.get('base_error'), robot),
        _frame_error(path, 'tool_error', data.get('tool_error'), robot))


def load_scale(robot: RobotDescription, index: int) -> float:
    """SI per file unit of joint ``index``'s k (the angle unit, or length for prismatic)."""
    return robot.angle_scale if robot.joints[index].revolute else robot.length_scale


def parse_gravity_load(path: str, data, robot: RobotDescription) -> dict:
    """Read ``gravity_load: {JOINT: k}`` (file units) -> {JOINT: k SI}; {} when absent."""
    raw = data.get('gravity_load')
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise file_error(path, 'gravity_load', 'must be a mapping {JOINT: k}')
    out = {}
    for name, value in raw.items():
        if name not in robot.joint_names:
            raise file_error(path, 'gravity_load', f'unknown joint {name!r} (the robot '
                             f'{robot.name!r} has {" ".join(robot.joint_names)})')
        index = robot.joint_names.index(name)
        out[name] = read_number(path, 'gravity_load', name, value) * load_scale(robot, index)
    if out and not robot.has_masses:
        raise file_error(path, 'gravity_load', f'the robot {robot.name!r} of '
                         f'{robot.source or "the node"} has no masses (inertial:), so no '
                         'gravity torques for the term')
    return out


def _check_masses(path: str, data: dict, robot: RobotDescription, warn) -> None:
    """Refuse a ``gravity_load:`` fitted with other mass properties (``mass_fingerprint:``)."""
    fingerprint = data.get('mass_fingerprint')
    if fingerprint is None:
        return
    expected = mass_fingerprint(robot)
    if fingerprint == expected:
        return
    message = (f'{path}: gravity_load fitted with other mass properties (mass_fingerprint '
               f'{fingerprint}), not those of {robot.name!r} of {robot.source or "the node"} '
               f'({expected}): its inertial:, payload: or gravity: differ')
    if warn is None:
        raise ErrorsForAnotherRobot(message)
    warn(message)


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
        raise file_error(path, 'fingerprint', f'must be a string, got {fingerprint!r}')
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
    """Read an errors file's errors (:func:`read_errors_file` without the load term)."""
    return read_errors_file(path, robot, warn)[0]


def read_errors_file(path: str, robot: RobotDescription, warn=None):
    """
    Return :func:`read_error_values` with the errors as an array.

    (N, 5) when the base and tool errors are zero, else the full vector (5N + 12,)
    (:meth:`ErrorValues.smallest`).
    """
    values, gravity_load = read_error_values(path, robot, warn)
    return values.smallest(), gravity_load


def read_error_values(path: str, robot: RobotDescription, warn=None):
    """
    Read an error-parameter YAML (``robot``'s units) -> SI errors (see parse_errors).

    Keys: ``errors:`` (one mapping per joint, keys theta d a alpha beta),
    ``base_error:`` and ``tool_error:`` ({x, y, z, rx, ry, rz}); at least one of them.
    ``robot:``, ``fingerprint:`` and ``units:`` say whose errors they are: a file made
    for another robot is refused (:func:`check_errors_robot`; ``warn``: used with a
    warning). Returns (:class:`ErrorValues`, gravity_load): the load term {JOINT: k SI},
    {} when there is none
    (a file fitted with other mass properties is refused as for another robot).
    """
    data = read_yaml(path, 'error-parameter')
    keys = ('errors', 'base_error', 'tool_error')
    if not isinstance(data, dict) or not any(k in data for k in keys):
        raise file_error(path, '', 'must be a mapping with an errors: list '
                         '(and/or base_error:, tool_error:)')
    unknown = set(data) - _ERROR_FILE_KEYS
    if unknown:
        raise file_error(path, '', f'unknown key {sorted(map(str, unknown))[0]!r} '
                         '(expected errors, base_error, tool_error)')
    robot_units = (robot.length_unit, robot.angle_unit)
    if 'units' in data and read_units(path, data['units']) != robot_units:
        raise file_error(path, 'units', "differ from the robot file's "
                         f'({robot.length_unit}, {robot.angle_unit}); errors are '
                         "written in the robot file's units")
    errors = parse_errors(path, data, robot)
    check_errors_robot(path, data, robot, warn)
    gravity_load = parse_gravity_load(path, data, robot)
    if gravity_load:
        _check_masses(path, data, robot, warn)
    return errors, gravity_load


def errors_to_yaml_dict(robot: RobotDescription, errors) -> dict:
    """SI errors (any form of :meth:`ErrorValues.of`) -> an error-file mapping, robot units."""
    values = ErrorValues.from_vector(robot.layout, robot.layout.to_file_units(errors))
    links, base, tool = values.links, values.base, values.tool
    rows = []
    for row in links:
        rows.append({k: float(f'{v:.12g}') for k, v in zip(ERROR_KEYS, row) if v != 0})
    out = {'errors': rows}
    for key, values in (('base_error', base), ('tool_error', tool)):
        if np.any(values != 0):
            out[key] = {k: float(f'{v:.12g}') for k, v in zip(FRAME_ERROR_KEYS, values)
                        if v != 0}
    return out


def errors_file_data(robot: RobotDescription, errors: np.ndarray,
                     gravity_load: dict = None) -> dict:
    """
    SI errors (any form) -> a whole errors file: whose they are, then the errors.

    ``robot`` (the name), ``fingerprint`` (:func:`robot_fingerprint`) and ``units``
    first: every errors file the package writes is made here. ``gravity_load``
    ({JOINT: k SI}) adds the load term and ``mass_fingerprint``.
    """
    data = {'robot': robot.name, 'fingerprint': robot_fingerprint(robot),
            'units': {'length': robot.length_unit, 'angle': robot.angle_unit}}
    data.update(errors_to_yaml_dict(robot, errors))
    if gravity_load:
        data['mass_fingerprint'] = mass_fingerprint(robot)
        data['gravity_load'] = {
            name: float(f'{k / load_scale(robot, robot.joint_names.index(name)):.12g}')
            for name, k in gravity_load.items()}
    return data


def starting_errors(robot: RobotDescription, path: str = '') -> np.ndarray:
    """
    Return the error parameters to start from (SI, as :func:`load_errors`): the one rule.

    An array (:meth:`ErrorValues.smallest`) of :func:`starting_values`'s.
    """
    return starting_values(robot, path)[0].smallest()


def starting_errors_and_load(robot: RobotDescription, path: str = ''):
    """Return (:func:`starting_errors`, the errors file's gravity_load or {})."""
    values, gravity_load = starting_values(robot, path)
    return values.smallest(), gravity_load


def starting_values(robot: RobotDescription, path: str = ''):
    """
    Return (:class:`ErrorValues` to start from, the errors file's gravity_load or {}).

    The errors file at ``path`` if one is given (refused when made for another robot:
    :func:`check_errors_robot`), else the robot file's ``errors:`` key, else zero (the
    node's ``errors_file`` and the commands' ``--errors``).
    """
    if path:
        return read_error_values(path, robot)
    return ErrorValues.of(robot.layout, robot.errors), {}

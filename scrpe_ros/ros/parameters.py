# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's parameters as plain data: names, conversions and pure validation.

No rclpy here. Each ``check_*`` function returns '' when the values are usable and
otherwise one line saying what is wrong, in the style of generate_parameter_library's
validators; the node turns the line into ``SetParametersResult(successful=False,
reason=...)`` or a start-up error.

The error parameters are five double arrays, one per error kind, each of length N
(one value per joint, base to tip), SI units (metres for ``d`` and ``a``, radians for
``theta``, ``alpha`` and ``beta``)::

    errors.theta  errors.d  errors.a  errors.alpha  errors.beta

Together they are the (N, 5) error array of :mod:`scrpe_ros.model.description` (columns in
``ERROR_KEYS`` order). Beside them, ``errors.base`` and ``errors.tool`` are double
arrays of six, the base's and the tool's (x, y, z, rx, ry, rz) errors, SI (m, rad);
with them the errors are the full vector (5N + 12,) of :mod:`scrpe_ros.model.description`.

``errors.gravity_load`` (double array of N, base to tip) is the load term: k_i per joint
(rad/N m, m/N for a prismatic joint, SI), 0 for none; joint i's Dtheta (Dd) is then its
``errors.theta`` (``errors.d``) value plus k_i tau_i(q) (:mod:`scrpe_ros.model.gravity`).
"""

import math
from typing import Dict, Mapping, Optional, Sequence

import numpy as np

from .parameter_table import DECLARED, LIVE
from ..model.description import RobotDescription
from ..model.error_layout import ERROR_KEYS, ErrorLayout, ErrorValues, FRAMES, \
    small_error_violations

#: Parameter name of each error column, in ``ERROR_KEYS`` order.
ERROR_PARAMETERS = tuple('errors.' + key for key in ERROR_KEYS)
#: The base's and the tool's six errors (x, y, z, rx, ry, rz), in that order.
FRAME_ERROR_PARAMETERS = tuple('errors.' + frame for frame in FRAMES)
#: Every error parameter the node has: the five link arrays, then base and tool.
ALL_ERROR_PARAMETERS = ERROR_PARAMETERS + FRAME_ERROR_PARAMETERS
#: The load term: k per joint, base to tip (SI: rad/N m, m/N prismatic); 0: no term.
LOAD_PARAMETER = 'errors.gravity_load'
#: What one update may set: the error parameters and the load term.
UPDATE_PARAMETERS = ALL_ERROR_PARAMETERS + (LOAD_PARAMETER,)


def error_parameter_key(name: str) -> str:
    """``errors.theta`` -> ``theta``."""
    return name[len('errors.'):]


def parameter_slice(name: str, layout: ErrorLayout) -> slice:
    """Return the entries of the error vector the node parameter ``name`` holds."""
    key = error_parameter_key(name)
    return layout.frame(key) if key in FRAMES else layout.column(key)


def check_error_names(names: Sequence[str]) -> str:
    """Names in an update request: known ``errors.*`` names, each at most once."""
    if not names:
        return ('no parameters given (expected some of ' + ', '.join(UPDATE_PARAMETERS)
                + ')')
    seen = set()
    for name in names:
        if name not in UPDATE_PARAMETERS:
            return (f'unknown parameter {name!r} (expected one of '
                    + ', '.join(UPDATE_PARAMETERS) + ')')
        if name in seen:
            return f'parameter {name!r} given twice'
        seen.add(name)
    return ''


def number_array_problem(name: str, values, count: int, what: str) -> str:
    """Return '' when ``values`` are ``count`` finite numbers (not bools), else why."""
    if isinstance(values, (str, bytes)) or not hasattr(values, '__len__'):
        return f'{name} must be an array of {count} numbers, got {values!r}'
    if len(values) != count:
        return f'{name} must have {count} values {what}, got {len(values)}'
    for index, value in enumerate(values):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{name}[{index}] must be a number, got {value!r}'
        if not math.isfinite(value):
            return f'{name}[{index}] must be finite, got {value}'
    return ''


def check_error_values(name: str, values: Sequence[float], dof: int,
                       max_error_length: float, max_error_angle: float) -> str:
    """
    One ``errors.*`` array: N (base, tool: 6) finite values within the small-error bound.

    The bound is ``max_error_length`` (m) for ``d``, ``a`` and the frames' x, y, z,
    and ``max_error_angle`` (rad) for ``theta``, ``alpha``, ``beta`` and the frames'
    rx, ry, rz: beyond it the first- and second-order models (Eq. 15, 16) stop being
    good approximations of the perturbed pose.
    """
    if name not in ALL_ERROR_PARAMETERS:
        return check_error_names([name])
    frame = name in FRAME_ERROR_PARAMETERS
    layout = ErrorLayout.of_joints(dof)
    part = parameter_slice(name, layout)
    count = len(layout.names[part])
    problem = number_array_problem(name, values, count,
                                   '(x, y, z, rx, ry, rz)' if frame else '(one per joint)')
    if problem:
        return problem
    vector = layout.zero_vector()
    vector[part] = values
    violations = small_error_violations(vector, max_error_length, max_error_angle, layout)
    if violations:
        v = violations[0]
        return (f'{name}[{v.position}] = {v.value:g} {v.unit} is beyond the small-error '
                f'bound {v.bound:g} {v.unit} ({v.bound_name})')
    return ''


def check_error_update(changes: Mapping[str, Sequence[float]], dof: int,
                       max_error_length: float, max_error_angle: float) -> str:
    """
    Check a set of ``errors.*`` arrays to apply together: every one must be valid.

    The load term (``errors.gravity_load``) is checked against the robot's torques
    (:func:`check_load_values`), not here.
    """
    reason = check_error_names(list(changes))
    if reason:
        return reason
    for name, values in changes.items():
        if name == LOAD_PARAMETER:
            continue
        reason = check_error_values(name, values, dof, max_error_length, max_error_angle)
        if reason:
            return reason
    return ''


def check_load_values(values, robot: RobotDescription, largest: Sequence[float],
                      max_error_length: float, max_error_angle: float) -> str:
    """
    ``errors.gravity_load``: N finite numbers, each k_i |tau_i| within the small-error bound.

    ``largest``: max |tau_i| per joint (:func:`~scrpe_ros.model.gravity.largest_torques`,
    over configurations in the joint ranges, as ``scrpe identify`` bounds k over its
    data); the bound is ``max_error_angle`` (rad) for a revolute joint,
    ``max_error_length`` (m) for a prismatic one. A k other than 0 needs the robot's
    masses (``inertial:``): without them there are no torques for it.
    """
    name = LOAD_PARAMETER
    problem = number_array_problem(name, values, robot.dof, '(one per joint)')
    if problem:
        return problem
    if any(values) and not robot.has_masses:
        return (f'{name}: the robot {robot.name!r} has no masses (inertial:), so no gravity '
                'torques for a load term (all values must be 0)')
    for index, (value, joint, torque) in enumerate(zip(values, robot.joints, largest)):
        bound, unit, bound_name = (max_error_angle, 'rad', 'max_error_angle') \
            if joint.revolute else (max_error_length, 'm', 'max_error_length')
        if abs(value) * torque > bound:
            per = 'N m' if joint.revolute else 'N'
            return (f'{name}[{index}] = {value:g} {unit}/{per} ({joint.name}) times its '
                    f'largest gravity torque {torque:.4g} {per} is {abs(value) * torque:.4g} '
                    f'{unit}, beyond the small-error bound {bound:g} {unit} ({bound_name})')
    return ''


def check_settings(robot: str, errors_file: str, persist_errors: bool,
                   max_error_length: float, max_error_angle: float,
                   robot_description: str = '') -> str:
    """
    Check what the descriptors' ranges cannot say: exclusive and dependent values.

    ``robot`` and ``robot_description`` are alternatives; with neither the node
    waits for the URDF on the robot_description topic.
    """
    if robot and robot_description:
        return ('give robot or robot_description, not both (robot: a robot YAML; '
                'robot_description: URDF text)')
    if persist_errors and not errors_file:
        return 'persist_errors is true but errors_file is empty: nowhere to write'
    if not (max_error_length > 0 and math.isfinite(max_error_length)):
        return f'max_error_length must be a positive number of metres, got {max_error_length}'
    if not (max_error_angle > 0 and math.isfinite(max_error_angle)):
        return f'max_error_angle must be a positive number of radians, got {max_error_angle}'
    return ''


def parameters_from_errors(errors, layout: Optional[ErrorLayout] = None,
                           frames: Optional[bool] = None) -> Dict[str, list]:
    """
    SI errors (any form of :meth:`ErrorValues.of`) -> {``errors.theta``: [N floats], ...}.

    The five link arrays, and ``errors.base`` and ``errors.tool`` when ``frames``
    (None: when they are not zero). ``layout``: the robot's; without it the errors'
    shape says the joint count (:meth:`ErrorLayout.of_errors`).
    """
    values = ErrorValues.of(layout, errors)
    layout = ErrorLayout.of_joints(values.dof) if layout is None else layout
    names = ALL_ERROR_PARAMETERS if (values.has_frames if frames is None else frames) \
        else ERROR_PARAMETERS
    return {name: values.vector[parameter_slice(name, layout)].tolist() for name in names}


def error_values_from_parameters(values: Mapping[str, Sequence[float]],
                                 layout: Optional[ErrorLayout] = None) -> ErrorValues:
    """
    {``errors.theta``: [N floats], ...} (all five) -> SI :class:`ErrorValues`.

    A missing ``errors.base`` or ``errors.tool`` is zero. ``layout``: the robot's;
    without it the arrays' length says the joint count.
    """
    links = np.column_stack([np.asarray(values[name], dtype=float)
                             for name in ERROR_PARAMETERS])
    layout = ErrorLayout.of_joints(links.shape[0]) if layout is None else layout
    return ErrorValues.from_links(layout, links,
                                  *(values.get(name) for name in FRAME_ERROR_PARAMETERS))


def errors_from_parameters(values: Mapping[str, Sequence[float]]) -> np.ndarray:
    """
    {``errors.theta``: [N floats], ...} (all five) -> SI errors as an array.

    (N, 5) when neither ``errors.base`` nor ``errors.tool`` is given or both are
    zero, else the full vector (5N + 12,) (a missing frame is zero):
    :meth:`ErrorValues.smallest` of :func:`error_values_from_parameters`.
    """
    return error_values_from_parameters(values).smallest()


def check_live_setting(name: str, value) -> str:
    """
    One setting changed at run time (or read at start-up): a row of :data:`LIVE`.

    A double row takes a finite number (not a bool) within the row's bounds, inclusive,
    as its descriptor states them.
    """
    setting = LIVE.get(name)
    if setting is None:
        return f'{name} is not a setting that changes at run time'
    if setting.kind == 'double':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{name} must be a number, got {value!r}'
        if not math.isfinite(value):
            return f'{name} must be finite, got {value}'
        if setting.bounds is not None:
            low, high = setting.bounds
            if not low <= value <= high:
                return f'{name} must be from {low:g} to {high:g}, got {value:g}'
    return ''


def check_live_settings(values: Mapping[str, object]) -> str:
    """Check settings to apply together (:func:`check_live_setting`): every one must be valid."""
    for name, value in values.items():
        reason = check_live_setting(name, value)
        if reason:
            return reason
    return ''


def fixed_reason(name: str) -> str:
    """Return why the declared setting ``name`` is read-only ('' if it is not one)."""
    setting = DECLARED.get(name)
    if setting is None or setting.live:
        return ''
    return f'{name} is read-only: {setting.constraint()}'

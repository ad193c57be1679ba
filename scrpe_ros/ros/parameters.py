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

Together they are the (N, 5) error array of :mod:`scrpe_ros.robot` (columns in
``ERROR_KEYS`` order).
"""

import math
from typing import Dict, Mapping, Sequence

import numpy as np

from ..robot import ERROR_KEYS, small_error_violations

#: Parameter name of each error column, in ``ERROR_KEYS`` order.
ERROR_PARAMETERS = tuple('errors.' + key for key in ERROR_KEYS)


def error_parameter_key(name: str) -> str:
    """``errors.theta`` -> ``theta``."""
    return name[len('errors.'):]


def check_error_names(names: Sequence[str]) -> str:
    """Names in an update request: known ``errors.*`` names, each at most once."""
    if not names:
        return 'no parameters given (expected some of ' + ', '.join(ERROR_PARAMETERS) + ')'
    seen = set()
    for name in names:
        if name not in ERROR_PARAMETERS:
            return (f'unknown parameter {name!r} (expected one of '
                    + ', '.join(ERROR_PARAMETERS) + ')')
        if name in seen:
            return f'parameter {name!r} given twice'
        seen.add(name)
    return ''


def check_error_values(name: str, values: Sequence[float], dof: int,
                       max_error_length: float, max_error_angle: float) -> str:
    """
    One ``errors.*`` array: N finite values within the small-error bound.

    The bound is ``max_error_length`` (m) for ``d`` and ``a`` and ``max_error_angle``
    (rad) for ``theta``, ``alpha`` and ``beta``: beyond it the first- and second-order
    models (Eq. 15, 16) stop being good approximations of the perturbed pose.
    """
    if name not in ERROR_PARAMETERS:
        return check_error_names([name])
    if isinstance(values, (str, bytes)) or not hasattr(values, '__len__'):
        return f'{name} must be an array of {dof} numbers, got {values!r}'
    if len(values) != dof:
        return (f'{name} must have {dof} values (one per joint), '
                f'got {len(values)}')
    for index, value in enumerate(values):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{name}[{index}] must be a number, got {value!r}'
        if not math.isfinite(value):
            return f'{name}[{index}] must be finite, got {value}'
    column = np.zeros((dof, 5))
    column[:, ERROR_KEYS.index(error_parameter_key(name))] = values
    violations = small_error_violations(column, max_error_length, max_error_angle)
    if violations:
        v = violations[0]
        return (f'{name}[{v.joint}] = {v.value:g} {v.unit} is beyond the small-error '
                f'bound {v.bound:g} {v.unit} ({v.bound_name})')
    return ''


def check_error_update(changes: Mapping[str, Sequence[float]], dof: int,
                       max_error_length: float, max_error_angle: float) -> str:
    """Check a set of ``errors.*`` arrays to apply together: every one must be valid."""
    reason = check_error_names(list(changes))
    if reason:
        return reason
    for name, values in changes.items():
        reason = check_error_values(name, values, dof, max_error_length, max_error_angle)
        if reason:
            return reason
    return ''


def check_settings(robot: str, errors_file: str, persist_errors: bool,
                   max_error_length: float, max_error_angle: float) -> str:
    """Check what the descriptors' ranges cannot say: required and dependent values."""
    if not robot:
        return ('parameter robot is required: a robot YAML path or the name of a '
                'shipped robot (e.g. puma600)')
    if persist_errors and not errors_file:
        return 'persist_errors is true but errors_file is empty: nowhere to write'
    if not (max_error_length > 0 and math.isfinite(max_error_length)):
        return f'max_error_length must be a positive number of metres, got {max_error_length}'
    if not (max_error_angle > 0 and math.isfinite(max_error_angle)):
        return f'max_error_angle must be a positive number of radians, got {max_error_angle}'
    return ''


def parameters_from_errors(errors: np.ndarray) -> Dict[str, list]:
    """SI error array (N, 5) -> {``errors.theta``: [N floats], ...}."""
    errors = np.asarray(errors, dtype=float)
    return {name: errors[:, k].tolist() for k, name in enumerate(ERROR_PARAMETERS)}


def errors_from_parameters(values: Mapping[str, Sequence[float]]) -> np.ndarray:
    """{``errors.theta``: [N floats], ...} (all five) -> SI error array (N, 5)."""
    return np.column_stack([np.asarray(values[name], dtype=float)
                            for name in ERROR_PARAMETERS])

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Sensitivity of the pose error to the error parameters (the paper's section 4).

Two studies, both on the derived model (SI in, SI out):

* :func:`sweep`: one-at-a-time sweep of one error parameter at a configuration, the
  others held at their given values; |dT| as the position error |dp| (m) and the
  orientation error (rad, the rotation vector of the corrected pose relative to the
  nominal one), against the parameter or its value relative to the nominal one
  (Figure 10: Da2/a2 and Dtheta2/theta2).
* :func:`workspace_contributions`: over random configurations, each parameter's
  share of the pose error, RMS over configurations of |J_k| |error_k| (the error that
  parameter alone causes, to first order at the given errors), ranked.
"""

from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from ..evaluation.compiled import CompiledModel
from ..evaluation.jacobians import CompiledJacobian, parameter_index, parameter_names, \
    pose_jacobian
from ..model.description import RobotDescription
from ..model.error_layout import ErrorValues


@dataclass
class Sweep:
    """One swept parameter: values SI, (P,); magnitudes SI, (P,)."""

    parameter: str
    values: np.ndarray
    relative: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray


def parse_sweep(text: str, robot: RobotDescription) -> Tuple[str, float, float]:
    """'a2:0:1' -> ('a2', 0.0, 1.0) in robot file units; ValueError if malformed."""
    parts = text.split(':')
    if len(parts) != 3:
        raise ValueError(f'--sweep {text!r}: expected PARAM:START:STOP, e.g. a2:0:1')
    name = parameter_names(robot)[parameter_index(parts[0], robot)]
    bounds = []
    for part in parts[1:]:
        try:
            value = float(part)
        except ValueError:
            raise ValueError(f'--sweep {text!r}: {part!r} is not a number') from None
        if not np.isfinite(value):
            raise ValueError(f'--sweep {text!r}: {part!r} is not finite')
        bounds.append(value)
    return name, bounds[0], bounds[1]


def is_angle(robot: RobotDescription, name: str) -> bool:
    """Tell whether error parameter ``name`` is an angle (else a length)."""
    return robot.layout.entry(name).angle


def nominal_value(robot: RobotDescription, name: str, q) -> float:
    """
    Nominal value (SI) of the DH parameter an error belongs to, at joint values q.

    theta of a revolute joint (d of a prismatic one) is the full DH variable,
    q_i + offset, as in the paper's Dtheta2/theta2. A base or tool error belongs to
    the frame's xyz or rpy entry (zero where the file has no such frame).
    """
    entry = robot.layout.entry(name)
    if entry.frame:
        frame = robot.base if entry.frame == 'base' else robot.tool
        if frame is None:
            return 0.0
        return float((frame.xyz + frame.rpy)[entry.position])
    joint = robot.joints[entry.joint]
    value = joint.parameters()[entry.position]
    if entry.key == ('theta' if joint.revolute else 'd'):
        value += float(q[entry.joint])
    return value


def sweep(compiled: CompiledModel, q, errors, name: str, values) -> Sweep:
    """Pose-error magnitudes with error ``name`` set to each of ``values`` (SI)."""
    robot = compiled.robot
    index = parameter_index(name, robot)
    values = np.asarray(values, dtype=float)
    position = np.empty(values.shape)
    orientation = np.empty(values.shape)
    vector = ErrorValues.of(robot.layout, errors).vector
    for k, value in enumerate(values):
        e = vector.copy()
        e[index] = value
        result = compiled.evaluate(q, e)
        position[k] = result.position_error
        orientation[k] = result.orientation_error
    nominal = nominal_value(robot, name, q)
    relative = values / nominal if nominal != 0 else np.full(values.shape, np.nan)
    return Sweep(parameter_names(robot)[index], values, relative, position, orientation)


@dataclass
class Contribution:
    """One parameter's share: RMS over configurations, SI (m, rad)."""

    parameter: str
    error: float
    position: float
    orientation: float


#: The most configurations of a workspace map (``scrpe sensitivity --samples``): their
#: joint values are drawn at once (8 bytes a joint each), the rest goes in chunks.
MAX_SAMPLES = 1_000_000
#: Configurations of :func:`workspace_contributions` evaluated at a time: the memory of
#: the workspace map is bounded by this (about 10 KB a configuration for a 6-joint
#: arm), not by the number of samples.
WORKSPACE_CHUNK = 10_000


def workspace_contributions(compiled: CompiledModel, jacobian: CompiledJacobian,
                            errors, Q) -> List[Contribution]:
    """
    Each parameter's RMS |J_k| |error_k| over configurations Q, largest first.

    All 5N + 12 parameters (links, base, tool) are ranked; ``errors`` in either
    form of :mod:`scrpe_ros.model.description`. Q is taken in chunks of :data:`WORKSPACE_CHUNK`.
    """
    errors = ErrorValues.of(compiled.robot.layout, errors).vector
    Q = np.asarray(Q, dtype=float)
    position = np.zeros(errors.size)
    orientation = np.zeros(errors.size)
    for start in range(0, Q.shape[0], WORKSPACE_CHUNK):
        chunk = Q[start:start + WORKSPACE_CHUNK]
        T, dT = compiled.pose_and_delta(chunk, errors)
        J = pose_jacobian(T + dT, jacobian.derivatives(chunk, errors))
        position += np.sum(J[:, :3, :] ** 2, axis=(0, 1))
        orientation += np.sum(J[:, 3:, :] ** 2, axis=(0, 1))
    flat = np.abs(errors.ravel())
    position = np.sqrt(position / Q.shape[0]) * flat
    orientation = np.sqrt(orientation / Q.shape[0]) * flat
    names = parameter_names(compiled.robot)
    out = [Contribution(n, float(e), float(p), float(o))
           for n, e, p, o in zip(names, errors.ravel(), position, orientation)]
    return sorted(out, key=lambda c: (-c.position, -c.orientation, names.index(c.parameter)))


def unit_errors(robot: RobotDescription) -> np.ndarray:
    """One robot-file unit of every error parameter, SI, the full vector (5N + 12,)."""
    return robot.layout.scales()

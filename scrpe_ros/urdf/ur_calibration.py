# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Universal Robots factory calibrations (calibration.conf) as robot files.

A UR controller stores its factory calibration as deltas of the classic DH
parameters, added to the nominal ones of its model, in the ``[mounting]`` section of
calibration.conf, metres and radians::

    [mounting]
    delta_theta = [1.9e-05, -0.3551, 0.5749, -0.2198, 3.5e-06, 6.4e-05]
    delta_a = [2.9e-05, 0.1072, 0.0014, 2.6e-05, 4.1e-05, 0.0]
    delta_d = [8.3e-05, 278.24, -183.70, -94.55, 0.0001, 0.0002]
    delta_alpha = [...]

For the parallel joints 2-4 the deltas are not small: two almost parallel axes have
their common normal far away, so d moves by hundreds of metres while the arm itself
moves by a fraction of a millimetre. Such deltas are not small errors and are never
fed to the small-error model. Instead:

* :func:`calibrated_robot` is the calibrated DH robot itself, exact (its exact
  kinematics are the controller's), written with full precision in m / rad;
* :func:`fit_small_errors` re-parameterises it as the nominal robot plus small
  five-parameter (Hayati) errors, identified on exact poses of the calibrated robot
  over the workspace (:mod:`scrpe_ros.calibration.identification`), with the residual reported.
"""

from dataclasses import dataclass
import math
import re
from typing import Dict

import numpy as np

from ..calibration.identification import Identifier
from ..calibration.identification_result import IdentificationResult
from ..calibration.measurements import Measurements
from ..evaluation.compiled import CompiledModel
from ..evaluation.jacobians import CompiledJacobian
from ..model.description import Joint, RobotDescription
from ..model.kinematics import exact_pose

#: calibration.conf key -> index in Joint.parameters() (theta, d, a, alpha, beta).
DELTA_KEYS = {'delta_theta': 0, 'delta_d': 1, 'delta_a': 2, 'delta_alpha': 3}
SECTION = 'mounting'
_LINE = re.compile(r'^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*$')


def parse_calibration(text: str, path: str = 'calibration.conf') -> Dict[str, np.ndarray]:
    """Read the delta_* lists of the [mounting] section (m, rad), ignoring the rest."""
    section = None
    seen_section = False
    deltas: Dict[str, np.ndarray] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split('#', 1)[0].strip()
        if not line or line.startswith(';'):
            continue
        if line.startswith('[') and line.endswith(']'):
            section = line[1:-1].strip()
            seen_section = seen_section or section == SECTION
            continue
        match = _LINE.match(line)
        if section != SECTION or not match or match.group(1) not in DELTA_KEYS:
            continue
        key, value = match.groups()
        if not (value.startswith('[') and value.endswith(']')):
            raise ValueError(f'{path}: line {number}: {key} must be a list like '
                             f'[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], got {value[:40]!r}')
        items = [v.strip() for v in value[1:-1].split(',') if v.strip()]
        numbers = []
        for item in items:
            try:
                numbers.append(float(item))
            except ValueError:
                raise ValueError(f'{path}: line {number}: {key}: {item!r} is not a '
                                 'number') from None
            if not math.isfinite(numbers[-1]):
                raise ValueError(f'{path}: line {number}: {key}: {item!r} is not finite')
        deltas[key] = np.array(numbers)
    if not seen_section:
        raise ValueError(f'{path}: no [{SECTION}] section (not a UR calibration.conf?)')
    if not deltas:
        raise ValueError(f'{path}: [{SECTION}] has none of '
                         f'{", ".join(DELTA_KEYS)}')
    return deltas


def calibrated_robot(nominal: RobotDescription, deltas: Dict[str, np.ndarray],
                     name: str = '', path: str = 'calibration.conf') -> RobotDescription:
    """Add the deltas (read from ``path``) to the nominal DH robot: exact, SI."""
    for key, values in deltas.items():
        if values.shape != (nominal.dof,):
            raise ValueError(f'{path}: {key} has {values.size} values, the {nominal.name} '
                             f'has {nominal.dof} joints')
    joints = []
    for i, joint in enumerate(nominal.joints):
        values = list(joint.parameters())
        for key, index in DELTA_KEYS.items():
            if key in deltas:
                values[index] += float(deltas[key][i])
        joints.append(Joint(joint.name, joint.type, *values))
    return RobotDescription(name=name or f'{nominal.name}_calibrated', joints=tuple(joints),
                            length_unit='m', angle_unit='rad')


def exact_yaml_dict(robot: RobotDescription) -> dict:
    """Robot-file mapping in m / rad with every value at full (repr) precision."""
    joints = []
    for j in robot.joints:
        entry = {'name': j.name, 'type': j.type, 'theta': j.theta, 'd': j.d, 'a': j.a,
                 'alpha': j.alpha}
        if j.beta:
            entry['beta'] = j.beta
        joints.append(entry)
    return {'name': robot.name, 'units': {'length': 'm', 'angle': 'rad'},
            'joints': joints}


@dataclass
class ErrorFit:
    """
    Nominal + small errors fitted to the calibrated robot.

    ``validation`` holds (position m, orientation rad) RMS and maximum over fresh
    configurations: the fitted model against the calibrated robot's exact poses.
    """

    result: IdentificationResult
    validation: Dict[str, float]


def fit_small_errors(compiled: CompiledModel, jacobian: CompiledJacobian,
                     calibrated: RobotDescription, samples: int = 200,
                     seed: int = 0) -> ErrorFit:
    """Hayati errors of the nominal robot (``compiled``) that reproduce ``calibrated``."""
    nominal = compiled.robot
    if calibrated.dof != nominal.dof:
        raise ValueError(f'{calibrated.name} has {calibrated.dof} joints, '
                         f'{nominal.name} {nominal.dof}')
    Q = nominal.sample_configurations(samples, seed)
    poses = exact_pose(calibrated, Q)
    data = Measurements(q=Q, position=poses[:, :3, 3], rotation=poses[:, :3, :3])
    result = Identifier(compiled, jacobian, data).fit('hayati5')
    Qv = nominal.sample_configurations(samples, seed + 1)
    truth = exact_pose(calibrated, Qv)
    check = Identifier(compiled, jacobian, Measurements(
        q=Qv, position=truth[:, :3, 3], rotation=truth[:, :3, :3]))
    norms = check.model.residual_norms(result.errors)
    validation = {'position_rms': float(np.sqrt(np.mean(norms[:, 0] ** 2))),
                  'position_max': float(norms[:, 0].max()),
                  'orientation_rms': float(np.sqrt(np.mean(norms[:, 1] ** 2))),
                  'orientation_max': float(norms[:, 1].max())}
    return ErrorFit(result, validation)

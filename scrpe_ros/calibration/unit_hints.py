# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Hints of what data that do not fit the robot seem to be in instead.

Another joint angle unit, another length unit, quaternions w first.

Each hint is one clause (``': ...?'``) that :mod:`scrpe_ros.calibration.identification`
appends to the refusal of data that do not describe the robot as measured, or ''. They
read the data again in the other unit or order and compare the residual at zero errors
(:class:`~scrpe_ros.calibration.measurement_model.MeasurementModel`).
"""

from dataclasses import replace
import math

import numpy as np

from .measurement_frames import registration
from .measurement_model import MeasurementModel
from .measurements import Measurements
from ..model.description import ANGLE_UNITS, LENGTH_UNITS, RobotDescription
from ..model.rotations import quaternion_to_rotation, rotation_to_quaternion

#: The joint columns are taken to be in another angle unit when reading them so
#: leaves a position residual (before the fit) this many times smaller.
JOINT_UNIT_GAIN = 10.0


def _position_rms(model: MeasurementModel, data: Measurements, base, tool,
                  register: bool) -> float:
    """RMS position residual at zero errors; ``register``: after a rigid registration."""
    _, W = model.poses(data, model.layout.zero_links(), base, tool)
    points = W[:, :3, 3]
    if register:
        try:
            B = registration(points, data.position)
        except ValueError:
            return float('inf')
        points = points @ B[:3, :3].T + B[:3, 3]
    return float(np.sqrt(np.mean(np.sum((data.position - points) ** 2, axis=1))))


def joint_unit_hint(robot: RobotDescription, data: Measurements, base, tool,
                    model: MeasurementModel, register: bool = False) -> str:
    """
    Suggest the angle unit the joint columns seem to be in, or ''.

    The revolute joint columns are read again in each other angle unit; one that
    leaves a position residual (zero errors; after a rigid registration when
    ``register``, i.e. the base is estimated) :data:`JOINT_UNIT_GAIN` times smaller
    than the robot file's unit is named.
    """
    revolute = np.array([joint.revolute for joint in robot.joints])
    if not revolute.any():
        return ''
    given = _position_rms(model, data, base, tool, register)
    for unit, scale in ANGLE_UNITS.items():
        if unit == robot.angle_unit:
            continue
        q = data.q.copy()
        q[:, revolute] *= scale / robot.angle_scale
        rms = _position_rms(model, replace(data, q=q), base, tool, register)
        if rms * JOINT_UNIT_GAIN < given:
            return (f': read in {unit}, the joint columns leave a position residual '
                    f'of {rms / robot.length_scale:.4g} {robot.length_unit} RMS instead of '
                    f'{given / robot.length_scale:.4g}; are the joint columns in {unit} '
                    f'rather than {robot.angle_unit}?')
    return ''


def quaternion_order_hint(data: Measurements, base, tool, model: MeasurementModel) -> str:
    """
    Suggest that the quaternion columns are in w x y z order, or ''.

    The measured quaternions are read again w first; when that leaves an orientation
    residual (zero errors) :data:`JOINT_UNIT_GAIN` times smaller, the order is named.
    """
    if data.rotation is None:
        return ''
    zero = model.layout.zero_links()

    def rms(rows):
        norms = model.norms(model.rows_residual(rows, zero, base, tool))
        return float(np.sqrt(np.mean(norms[:, 1] ** 2)))

    read = rotation_to_quaternion(data.rotation)         # the file's columns, in order
    swapped = replace(data, rotation=quaternion_to_rotation(np.roll(read, -1, axis=1)))
    given, other = rms(data), rms(swapped)
    if other * JOINT_UNIT_GAIN < given:
        return (f': read w first (w x y z), the quaternion columns leave an orientation '
                f'residual of {other:.4g} rad RMS instead of {given:.4g}; the columns are '
                'expected in x y z w order (qx qy qz qw, or --orientation-columns QX QY '
                'QZ QW naming them so): are the quaternions w-first?')
    return ''


def unit_hint(robot: RobotDescription, data: Measurements, base, tool,
              model: MeasurementModel, register: bool = False) -> str:
    """Suggest the joint angle or length unit the measurements seem to be in, or ''."""
    joints = joint_unit_hint(robot, data, base, tool, model, register)
    if joints:
        return joints
    _, W = model.poses(data, robot.layout.zero_links(), base, tool)
    model = np.linalg.norm(W[:, :3, 3] - W[:, :3, 3].mean(axis=0), axis=1).mean()
    measured = np.linalg.norm(data.position - data.position.mean(axis=0), axis=1).mean()
    if not model > 0 or not measured > 0:
        return ": are the positions in the robot file's units?"
    ratio = measured / model
    for unit, factor in LENGTH_UNITS.items():
        if abs(math.log(ratio * factor / robot.length_scale)) < math.log(1.5) \
                and unit != robot.length_unit:
            return (f": the measured points spread {ratio:.4g}x the model's; are the "
                    f'positions in {unit} rather than {robot.length_unit}?')
    return (f": the measured points spread {ratio:.4g}x the model's; are the positions "
            f"in the robot file's units ({robot.length_unit})?")

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Gravity torques of the chain and the load term they drive.

tau_i(q) is the torque gravity exerts about joint i (N m; a force along the axis, N,
for a prismatic joint): the weights of every body beyond joint i (each joint's
``inertial`` in its DH frame, the ``payload`` in the tool frame) about joint i's
axis, with ``gravity`` in the base frame (the poses' frame). It is minus what
Pinocchio's ``computeGeneralizedGravity`` returns (the torque that holds the arm),
so that a compliant joint with stiffness K deflects by +tau / K.

The kinematics are the nominal chain's (:func:`~scrpe_ros.model.kinematics.dh_parameters`,
exact link transforms): one forward pass for the frames, one backward pass summing
the masses and their first moments.

The load term of an errors file (``gravity_load: {JOINT: k}``) enters through the
error values: joint i's Dtheta (Dd for a prismatic joint) is its constant part plus
k_i tau_i(q) at each configuration (:func:`loaded_errors`), so that every model (all
orders and the exact one) sees it with nothing else changed.
"""

import math
from typing import Optional

import numpy as np

from .description import RobotDescription
from .error_layout import ErrorValues
from .kinematics import dh_parameters, link_transforms


def body_arrays(robot: RobotDescription):
    """Return (masses (N,), centres of mass (N, 3) in their DH frames), SI."""
    masses = np.zeros(robot.dof)
    coms = np.zeros((robot.dof, 3))
    for i, joint in enumerate(robot.joints):
        if joint.inertial is not None:
            masses[i] = joint.inertial.mass
            coms[i] = joint.inertial.com
    return masses, coms


def gravity_torques(robot: RobotDescription, q) -> np.ndarray:
    """
    Return tau(q), the torque gravity exerts about each joint, shape (..., N).

    q: joint values, SI, shape (N,) or (..., N) (module docstring for the sign).
    """
    q = np.asarray(q, dtype=float)
    masses, coms = body_arrays(robot)
    params = dh_parameters(robot, q)
    links = link_transforms(*np.moveaxis(params, -1, 0))
    shape = q.shape[:-1]
    frame = np.broadcast_to(robot.base_matrix(), shape + (4, 4))
    axes, points, centres = [], [], []
    for i in range(robot.dof):
        axes.append(frame[..., :3, 2])
        points.append(frame[..., :3, 3])
        frame = frame @ links[..., i, :, :]
        centres.append(frame[..., :3, :3] @ coms[i] + frame[..., :3, 3])
    payload_mass, payload_centre = 0.0, 0.0
    if robot.payload is not None and robot.payload.mass > 0:
        tip = frame @ robot.tool_matrix()
        payload_mass = robot.payload.mass
        payload_centre = tip[..., :3, :3] @ np.asarray(robot.payload.com) + tip[..., :3, 3]
    g = np.asarray(robot.gravity, dtype=float)
    total = np.full(shape, payload_mass)
    moment = payload_mass * np.asarray(payload_centre) * np.ones(shape + (3,))
    out = np.empty(shape + (robot.dof,))
    for i in reversed(range(robot.dof)):
        total = total + masses[i]
        moment = moment + masses[i] * centres[i]
        if robot.joints[i].revolute:
            lever = moment - total[..., None] * points[i]
            out[..., i] = np.einsum('...k,...k->...', axes[i], np.cross(lever, g))
        else:
            out[..., i] = total * (axes[i] @ g)
    return out


class OneConfiguration:
    """
    tau(q) of one configuration in plain floats: the node's hot path (no NumPy per call).

    The same forward and backward passes as :func:`gravity_torques` (which the tests
    hold it to), on Python floats, with what does not move (alpha, beta, a prismatic
    joint's theta) precomputed.
    """

    def __init__(self, robot: RobotDescription):
        masses, coms = body_arrays(robot)
        self.links = []
        for joint, mass, com in zip(robot.joints, masses.tolist(), coms.tolist()):
            theta, d, a, alpha, beta = joint.parameters()
            self.links.append((joint.revolute, theta, d, a, math.cos(alpha),
                               math.sin(alpha), math.cos(beta), math.sin(beta),
                               math.cos(theta), math.sin(theta), mass, *com))
        self.base = robot.base_matrix().tolist()
        tool = robot.tool_matrix()
        body = robot.payload
        self.payload = 0.0 if body is None else float(body.mass)
        # The payload's centre in the last DH frame.
        self.payload_centre = (tool[:3, :3] @ np.asarray(body.com) + tool[:3, 3]).tolist() \
            if body is not None else [0.0, 0.0, 0.0]
        self.g = [float(x) for x in robot.gravity]

    def __call__(self, q, cos=math.cos, sin=math.sin) -> list:
        """
        Return tau (N floats) at the joint values ``q`` (N floats, SI).

        ``cos``, ``sin``: of the joint angles; other functions (and values for ``q``)
        trace the same arithmetic (:mod:`scrpe_ros.evaluation.torque_program`).
        """
        (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz) = \
            (row for row in self.base[:3])
        frames, centres = [], []
        for (revolute, theta, d, a, ca, sa, cb, sb, ct, st, _, cx, cy, cz), value in zip(
                self.links, q):
            frames.append((r02, r12, r22, px, py, pz))
            if revolute:
                ct, st = cos(theta + value), sin(theta + value)
            else:
                d += value
            l00, l01, l02 = ct * cb - st * sa * sb, -st * ca, ct * sb + st * sa * cb
            l10, l11, l12 = st * cb + ct * sa * sb, ct * ca, st * sb - ct * sa * cb
            l20, l21, l22 = -ca * sb, sa, ca * cb
            tx, ty = a * ct, a * st
            px, py, pz = (px + r00 * tx + r01 * ty + r02 * d, py + r10 * tx + r11 * ty
                          + r12 * d, pz + r20 * tx + r21 * ty + r22 * d)
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
                r00 * l00 + r01 * l10 + r02 * l20, r00 * l01 + r01 * l11 + r02 * l21,
                r00 * l02 + r01 * l12 + r02 * l22, r10 * l00 + r11 * l10 + r12 * l20,
                r10 * l01 + r11 * l11 + r12 * l21, r10 * l02 + r11 * l12 + r12 * l22,
                r20 * l00 + r21 * l10 + r22 * l20, r20 * l01 + r21 * l11 + r22 * l21,
                r20 * l02 + r21 * l12 + r22 * l22)
            centres.append((px + r00 * cx + r01 * cy + r02 * cz,
                            py + r10 * cx + r11 * cy + r12 * cz,
                            pz + r20 * cx + r21 * cy + r22 * cz))
        cx, cy, cz = self.payload_centre
        mass = self.payload
        sx = mass * (px + r00 * cx + r01 * cy + r02 * cz)
        sy = mass * (py + r10 * cx + r11 * cy + r12 * cz)
        sz = mass * (pz + r20 * cx + r21 * cy + r22 * cz)
        gx, gy, gz = self.g
        out = [0.0] * len(frames)
        for i in range(len(frames) - 1, -1, -1):
            link = self.links[i]
            m = link[10]
            mass += m
            x, y, z = centres[i]
            sx, sy, sz = sx + m * x, sy + m * y, sz + m * z
            zx, zy, zz, ox, oy, oz = frames[i]
            if link[0]:
                x, y, z = sx - mass * ox, sy - mass * oy, sz - mass * oz
                out[i] = (zx * (y * gz - z * gy) + zy * (z * gx - x * gz)
                          + zz * (x * gy - y * gx))
            else:
                out[i] = mass * (zx * gx + zy * gy + zz * gz)
        return out


#: Configurations (drawn in the joint ranges, seed 0) that the node's bound on k is over.
BOUND_SAMPLES = 4096


def largest_torques(robot: RobotDescription, samples: int = BOUND_SAMPLES) -> np.ndarray:
    """
    Return max |tau_i| per joint (N,) over ``samples`` configurations in the joint ranges.

    What the node bounds a k by (k_i max |tau_i| within the small-error bound), as
    ``scrpe identify`` bounds it over its data: drawn by
    :meth:`~scrpe_ros.model.description.RobotDescription.sample_configurations` (seed 0),
    so the same robot always gets the same bound. Zero for a robot without masses.
    """
    if not robot.has_masses:
        return np.zeros(robot.dof)
    return np.abs(gravity_torques(robot, robot.sample_configurations(samples))).max(axis=0)


def load_vector(robot: RobotDescription, gravity_load: Optional[dict]) -> np.ndarray:
    """Return k per joint (N,), SI, of ``{JOINT: k}`` (zero for joints not named)."""
    k = np.zeros(robot.dof)
    for name, value in (gravity_load or {}).items():
        k[robot.joint_names.index(name)] = value
    return k


def load_deflections(robot: RobotDescription, gravity_load: Optional[dict], q) -> np.ndarray:
    """Return k_i tau_i(q) per joint, shape (..., N), SI (rad, or m for prismatic)."""
    return load_vector(robot, gravity_load) * gravity_torques(robot, q)


def loaded_errors(robot: RobotDescription, errors, gravity_load: Optional[dict], q
                  ) -> np.ndarray:
    """
    Return the full error vector at each configuration, shape (..., 5N + 12).

    ``errors``: any error form (the constant part); joint i's Dtheta (Dd when
    prismatic) gets k_i tau_i(q) added (module docstring).
    """
    vector = ErrorValues.of(robot.layout, errors).vector
    q = np.asarray(q, dtype=float)
    out = np.broadcast_to(vector, q.shape[:-1] + vector.shape).copy()
    if not gravity_load:
        return out
    deflection = load_deflections(robot, gravity_load, q)
    for i in range(robot.dof):
        out[..., robot_column(robot, i)] += deflection[..., i]
    return out


def robot_column(robot: RobotDescription, index: int) -> int:
    """Return the place of joint ``index``'s Dtheta (Dd when prismatic) in the error vector."""
    key = 'theta' if robot.joints[index].revolute else 'd'
    return robot.layout.index(f'{key}{index + 1}')

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Exact forward kinematics in NumPy: the reference that needs no trust in algebra.

``exact_pose`` multiplies the base, the perturbed link transforms A_i(m_i + Delta m_i)
(Eq. 4) and the tool directly, each frame displaced by its own error
(:mod:`scrpe_ros.model.description`); the derived model must agree with it to O(eps^2) (first
order) or O(eps^3) (second order) when the errors are scaled by eps.
"""

import numpy as np

from .description import RobotDescription
from .error_layout import ErrorValues
from .rotations import frame_transforms


def link_transforms(theta, d, a, alpha, beta) -> np.ndarray:
    """Eq. 4 for arrays of equal shape S -> (S..., 4, 4)."""
    theta, d, a, alpha, beta = np.broadcast_arrays(theta, d, a, alpha, beta)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    cb, sb = np.cos(beta), np.sin(beta)
    out = np.zeros(theta.shape + (4, 4))
    out[..., 0, 0] = ct * cb - st * sa * sb
    out[..., 0, 1] = -st * ca
    out[..., 0, 2] = ct * sb + st * sa * cb
    out[..., 0, 3] = a * ct
    out[..., 1, 0] = st * cb + ct * sa * sb
    out[..., 1, 1] = ct * ca
    out[..., 1, 2] = st * sb - ct * sa * cb
    out[..., 1, 3] = a * st
    out[..., 2, 0] = -ca * sb
    out[..., 2, 1] = sa
    out[..., 2, 2] = ca * cb
    out[..., 2, 3] = d
    out[..., 3, 3] = 1.0
    return out


def dh_parameters(robot: RobotDescription, q) -> np.ndarray:
    """Nominal DH parameters for joint values q (SI, shape (..., N)) -> (..., N, 5)."""
    q = np.asarray(q, dtype=float)
    nominal = np.array([j.parameters() for j in robot.joints])
    params = np.broadcast_to(nominal, q.shape[:-1] + nominal.shape).copy()
    for i, joint in enumerate(robot.joints):
        params[..., i, 0 if joint.revolute else 1] += q[..., i]
    return params


def exact_pose(robot: RobotDescription, q, errors=None) -> np.ndarray:
    """
    T = base D(e_base) prod A_i(m_i + Delta m_i) tool D(e_tool) -> (..., 4, 4).

    q: joint values in SI, shape (..., N); errors: SI, link errors (N, 5) or
    (..., N, 5), or full error vectors (5N + 12,) or (..., 5N + 12) (the layout of
    :mod:`scrpe_ros.model.error_layout`; link errors alone leave base and tool as they
    are), or :class:`~scrpe_ros.model.error_layout.ErrorValues`.
    """
    params = dh_parameters(robot, q)
    base, tool = robot.base_matrix(), robot.tool_matrix()
    if errors is not None:
        values = ErrorValues.of(robot.layout, errors)
        params = params + values.links
        base = base @ frame_transforms(values.base)
        tool = tool @ frame_transforms(values.tool)
    links = link_transforms(*np.moveaxis(params, -1, 0))
    pose = base @ links[..., 0, :, :]
    for i in range(1, robot.dof):
        pose = pose @ links[..., i, :, :]
    return pose @ tool

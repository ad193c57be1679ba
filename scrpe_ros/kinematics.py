"""
Exact forward kinematics in NumPy: the reference that needs no trust in algebra.

``exact_pose`` multiplies the perturbed link transforms A_i(m_i + Delta m_i) (Eq. 4)
directly; the derived model must agree with it to O(eps^2) (first order) or O(eps^3)
(second order) when the errors are scaled by eps.
"""

import numpy as np

from .robot import RobotDescription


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
    0T_N of the robot with its links' parameters m_i + Delta m_i -> (..., 4, 4).

    q: joint values in SI, shape (..., N); errors: SI, shape (N, 5) or (..., N, 5).
    """
    params = dh_parameters(robot, q)
    if errors is not None:
        params = params + np.asarray(errors, dtype=float)
    links = link_transforms(*np.moveaxis(params, -1, 0))
    pose = links[..., 0, :, :]
    for i in range(1, robot.dof):
        pose = pose @ links[..., i, :, :]
    return pose

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A marker body: k points of one rigid body on the tool, each with its own tool point.

Row i of a body's measurements
(:func:`~scrpe_ros.calibration.measurements.body_measurements`) is point j = point[i]
seen in posture q_i, modelled as

    m_i = B . P(q_i, errors) . t_j,

t_j the point's tool point in the model's tip frame (the robot file's tool frame; the
tool correction of one point, :func:`point_tools`). The k tool points enter the fit by
variable projection: m_i is linear in t_j, m_i = A_i t_j + c_i with A_i = R_B R_P(q_i)
and c_i = R_B p_P(q_i) + p_B, so for given link errors and base the best tool points
are closed form, over the rows of point j,

    t_j = (sum A_i^T A_i)^-1 sum A_i^T (m_i - c_i),

and the fit sees the Jacobian of its other parameters with the tool points' directions
projected out (Kaufman's approximation of the projected Jacobian:
J_i <- J_i - A_i N_j^-1 sum_l A_l^T J_l, N_j = sum A_l^T A_l): the link errors, the
base and their uncertainties are those of the joint fit of everything, and a link
error the tool points can stand for comes out unidentifiable, as the tool's own
columns (kept at zero). The start: the robot file's tool for every point, the base
registered (``--estimate-base``), then each point's least-squares tool point on the
nominal robot (a rigid registration of each point).
"""

import numpy as np


def point_tools(points: np.ndarray) -> np.ndarray:
    """Return the tool transforms (k, 4, 4) of tool points ``points`` (k, 3), no rotation."""
    out = np.tile(np.eye(4), (len(points), 1, 1))
    out[:, :3, 3] = points
    return out


def row_tools(tool: np.ndarray, point, count: int) -> np.ndarray:
    """Return each row's tool (count, 4, 4): one 4x4 for all, or a body's ``tool[point]``."""
    tool = np.asarray(tool, dtype=float)
    if tool.ndim == 2:
        return np.broadcast_to(tool, (count, 4, 4))
    return tool[point]


def normal_equations(A: np.ndarray, b: np.ndarray, point: np.ndarray, k: int):
    """Return sums (N (k, 3, 3), rhs (k, 3)) of A^T A and A^T b over each point's rows."""
    N = np.zeros((k, 3, 3))
    rhs = np.zeros((k, 3))
    At = np.swapaxes(A, -1, -2)
    np.add.at(N, point, At @ A)
    np.add.at(rhs, point, np.einsum('mij,mj->mi', At, b))
    return N, rhs


def solve_points(N: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Return the least-squares tool points (k, 3) of summed normal equations."""
    return np.linalg.solve(N, rhs[:, :, None])[:, :, 0]


def project_out_points(J: np.ndarray, A: np.ndarray, point: np.ndarray,
                       k: int) -> np.ndarray:
    """
    Return position Jacobian rows ``J`` (M * 3, C) with the tool points projected out.

    ``A`` (M, 3, 3): d(modelled point)/d(its tool point) per row (module docstring).
    """
    rows = J.reshape(len(point), 3, J.shape[-1])
    N = np.zeros((k, 3, 3))
    np.add.at(N, point, np.swapaxes(A, -1, -2) @ A)
    S = np.zeros((k, 3, J.shape[-1]))
    np.add.at(S, point, np.swapaxes(A, -1, -2) @ rows)
    G = np.linalg.solve(N, S)
    return (rows - A @ G[point]).reshape(J.shape)


def spread_points(k: int, size: float) -> np.ndarray:
    """Return k tool points of a generic body of about ``size`` (m), (k, 3), fixed seed."""
    return np.random.default_rng(0).normal(0.0, size, (k, 3))

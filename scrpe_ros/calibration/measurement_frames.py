# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Where a measurement was taken: in a frame fixed in the cell, or in one the tool carries.

``fixed`` (the default): row i is the tool's point or pose W_i = B . P(q_i) . T in a
measurement frame fixed in the cell (a tracker's), B the measurement frame -> robot
file's base, T the tool correction (robot file's tool -> measured point or frame).

``tool``: row i is the point or pose of a target fixed in the cell (a board, a marker),
measured in a frame the tool carries (a camera on the flange):

    M_i = inverse(P(q_i) . T) . G,

T the tool correction (robot file's tool -> camera) and G the target's pose in the
robot file's world frame (the frame its base is given in), which takes B's place among
the estimated frames: ``--estimate-base`` estimates it, starting from the mean of
P(q_i) T M_i over the rows (rotation: the nearest to the mean matrix). For a point
target only G's position matters (its rotation columns are zero).

The small corrections are those of the fixed case: G <- G . D, T <- T . D. With a link
or tool change moving W = P T by (dp, w) in the world frame, M moves by
(-R_W^T (dp + w x (p_G - p_W)), -R_W^T w) in the camera frame; a target correction
(v, w) moves it by (R_M v, R_M w).
"""

import numpy as np

from ..model.error_layout import ErrorLayout
from ..model.rotations import orthonormalize

#: Where the rows were measured (:mod:`scrpe_ros.calibration.measurements`).
FIXED, TOOL = 'fixed', 'tool'


def registration(model_points: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """
    Rigid transform B (4x4) minimising sum |measured - B model_points|^2 (Kabsch).

    ``model_points``, ``measured``: (M, 3). ValueError when the points do not span a
    plane (the rotation is then undetermined).
    """
    p_mean, m_mean = model_points.mean(axis=0), measured.mean(axis=0)
    H = (model_points - p_mean).T @ (measured - m_mean)
    U, s, Vt = np.linalg.svd(H)
    if s[1] <= 1e-9 * max(s[0], 1e-300):
        raise ValueError('the measured points lie on a line: the measurement frame '
                         'cannot be registered; measure configurations that span '
                         'the workspace')
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    out = np.eye(4)
    out[:3, :3] = Vt.T @ D @ U.T
    out[:3, 3] = m_mean - out[:3, :3] @ p_mean
    return out


def modelled_measurement(measured_in: str, base: np.ndarray, P: np.ndarray,
                         tool: np.ndarray) -> np.ndarray:
    """
    Return the modelled measured pose of each row, (M, 4, 4): B P T or inverse(P T) G.

    The inverse is that of the rigid transform nearest P T (its rotation orthonormalised,
    as the orientation residual takes it): the second-order model's P is rigid to O(eps^2).
    """
    W = P @ tool
    if measured_in != TOOL:
        return base @ W
    inverse = np.zeros_like(W)
    inverse[:, :3, :3] = np.swapaxes(orthonormalize(W[:, :3, :3]), -1, -2)
    inverse[:, :3, 3] = -np.einsum('mij,mj->mi', inverse[:, :3, :3], W[:, :3, 3])
    inverse[:, 3, 3] = 1.0
    return inverse @ base


def starting_base(measured_in: str, W: np.ndarray, position: np.ndarray,
                  rotation) -> np.ndarray:
    """
    Return the start of an estimated base (fixed) or target (tool), nominal W = P T.

    fixed: the registration of the nominal points to the measured ones; tool: the mean
    target W_i M_i over the rows (position only: its rotation the identity).
    """
    if measured_in != TOOL:
        return registration(W[:, :3, 3], position)
    out = np.eye(4)
    out[:3, 3] = np.mean(W[:, :3, 3] + np.einsum('mij,mj->mi', W[:, :3, :3], position),
                         axis=0)
    if rotation is not None:
        mean = np.mean(W[:, :3, :3] @ rotation, axis=0)
        U, _, Vt = np.linalg.svd(mean)
        out[:3, :3] = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return out


def in_tool_frame(J: np.ndarray, W: np.ndarray, target: np.ndarray,
                  layout: ErrorLayout) -> np.ndarray:
    """
    Return the Jacobian of M = inverse(W) G from that of W = P T, (M, 6, columns).

    ``J``'s link and tool columns are W's (dp, w) in the world frame; its base columns
    are replaced by the target's (module docstring); for a point target the rotation
    rows are dropped after, and its rotation columns move nothing else.
    """
    R_W = orthonormalize(W[:, :3, :3])
    R_Wt = np.swapaxes(R_W, -1, -2)
    lever = target[:3, 3] - W[:, :3, 3]
    dp, dw = J[:, :3, :], J[:, 3:, :]
    out = np.empty_like(J)
    out[:, 3:, :] = -R_Wt @ dw
    out[:, :3, :] = -R_Wt @ (dp + np.cross(dw, lever[:, :, None], axisa=1, axisb=1,
                                           axisc=1))
    R_M = R_Wt @ target[:3, :3]
    zero = np.zeros_like(R_M)
    out[:, :, layout.base] = np.block([[R_M, zero], [zero, R_M]])
    return out

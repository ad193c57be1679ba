"""
Rotation maths, in one place: polar projection, logarithm and quaternions.

Shapes: rotation matrices (..., 3, 3); rotation vectors (..., 3), radians, axis times
angle; quaternions (..., 4) as (x, y, z, w) with w >= 0 (the ROS order); roll, pitch,
yaw as URDF and the robot files write frames: R = Rz(yaw) Ry(pitch) Rx(roll).
"""

import math
from typing import Tuple

import numpy as np


def orthonormalize(M: np.ndarray, steps: int = 3) -> np.ndarray:
    """Return the nearest rotations to near-orthogonal 3x3s (Newton-Schulz steps)."""
    X = M
    eye3 = np.eye(3)
    for _ in range(steps):
        X = X @ (1.5 * eye3 - 0.5 * np.swapaxes(X, -1, -2) @ X)
    return X


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors of rotation matrices (..., 3, 3) -> (..., 3), accurate near 0."""
    v = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                        R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(s, c)
    with np.errstate(invalid='ignore', divide='ignore'):
        factor = np.where(s > 1e-300, angle / np.where(s > 1e-300, s, 1.0), 1.0)
    return v * factor[..., None]


def quaternion_from_entries(m00, m01, m02, m10, m11, m12, m20, m21, m22):
    """Quaternion (x, y, z, w), w >= 0, of one rotation matrix given as nine floats."""
    trace = m00 + m11 + m22
    if trace >= m00 and trace >= m11 and trace >= m22:
        r = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        x, y, z, w = (m21 - m12) / r, (m02 - m20) / r, (m10 - m01) / r, 0.25 * r
    elif m00 >= m11 and m00 >= m22:
        r = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 0.0))
        x, y, z, w = 0.25 * r, (m01 + m10) / r, (m02 + m20) / r, (m21 - m12) / r
    elif m11 >= m22:
        r = 2.0 * math.sqrt(max(1.0 - m00 + m11 - m22, 0.0))
        x, y, z, w = (m01 + m10) / r, 0.25 * r, (m12 + m21) / r, (m02 - m20) / r
    else:
        r = 2.0 * math.sqrt(max(1.0 - m00 - m11 + m22, 0.0))
        x, y, z, w = (m02 + m20) / r, (m12 + m21) / r, 0.25 * r, (m10 - m01) / r
    scale = math.copysign(1.0 / math.sqrt(x * x + y * y + z * z + w * w), w)
    return x * scale, y * scale, z * scale, w * scale


def _quaternions(R: np.ndarray) -> np.ndarray:
    """Vectorised :func:`quaternion_from_entries` for (M, 3, 3) -> (M, 4)."""
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    trace = m00 + m11 + m22
    pick = np.argmax(np.stack([trace, m00, m11, m22], axis=-1), axis=-1)
    d21, d02, d10 = R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]
    s01, s02, s12 = R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1]
    q = np.empty((R.shape[0], 4))
    with np.errstate(invalid='ignore', divide='ignore'):
        r = [2.0 * np.sqrt(np.maximum(x, 0.0)) for x in (
            1.0 + trace, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22)]
        options = [(d21 / r[0], d02 / r[0], d10 / r[0], 0.25 * r[0]),
                   (0.25 * r[1], s01 / r[1], s02 / r[1], d21 / r[1]),
                   (s01 / r[2], 0.25 * r[2], s12 / r[2], d02 / r[2]),
                   (s02 / r[3], s12 / r[3], 0.25 * r[3], d10 / r[3])]
    for k, option in enumerate(options):
        mask = pick == k
        q[mask] = np.stack(option, axis=-1)[mask]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[:, 3:4] < 0, -q, q)


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """
    Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) as (x, y, z, w), w >= 0.

    Shepperd's method: the largest of the four squared components is taken from the
    diagonal, the others from off-diagonal sums, so no component loses precision. A
    single matrix runs in plain floats (:func:`quaternion_from_entries`, the node's
    case, where NumPy's per-call cost would be thirty times the arithmetic); batches
    run vectorised. Both agree to rounding (tested).
    """
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        return np.array(quaternion_from_entries(*R.ravel().tolist()))
    return _quaternions(R.reshape(-1, 3, 3)).reshape(R.shape[:-2] + (4,))


def quaternion_to_rotation(quaternion: np.ndarray) -> np.ndarray:
    """Convert unit quaternions (..., 4) as (x, y, z, w) to rotation matrices (..., 3, 3)."""
    x, y, z, w = np.moveaxis(np.asarray(quaternion, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def frame_transforms(values) -> np.ndarray:
    """Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx) for (..., 6) arrays (x, y, z, rx, ry, rz)."""
    values = np.asarray(values, dtype=float)
    x, y, z, roll, pitch, yaw = np.moveaxis(values, -1, 0)
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    out = np.zeros(values.shape[:-1] + (4, 4))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    out[..., 0, 3] = x
    out[..., 1, 3] = y
    out[..., 2, 3] = z
    out[..., 3, 3] = 1.0
    return out


def rpy_from_rotation(R: np.ndarray) -> Tuple[float, float, float]:
    """
    (roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll); yaw = 0 at gimbal lock.

    Exact at any pitch: near gimbal lock (pitch -> +/-90 deg) roll and yaw are each
    ill-determined by the small entries cos(pitch) scales, so roll is taken from
    Ry(pitch)^T Rz(yaw)^T R, which is Rx(roll) whatever rounding left in yaw.
    """
    R = np.asarray(R, dtype=float)
    cos_pitch = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cos_pitch)
    yaw = math.atan2(R[1, 0], R[0, 0]) if cos_pitch >= 1e-15 else 0.0
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    # Rows 1 and 2 of Ry(-pitch) Rz(-yaw) R, column 1 and 2: [[c, -s], [s, c]] of roll.
    m11 = -sy * R[0, 1] + cy * R[1, 1]
    m21 = sp * (cy * R[0, 1] + sy * R[1, 1]) + cp * R[2, 1]
    return (math.atan2(m21, m11), pitch, yaw)

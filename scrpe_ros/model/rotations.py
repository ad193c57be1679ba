# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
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


class Arithmetic:
    """
    The few functions component-wise formulas need, for floats or for NumPy arrays.

    :data:`FLOATS` runs one rotation in plain floats (the node's case, where NumPy's
    per-call cost would be thirty times the arithmetic), :data:`ARRAYS` a batch on 1-D
    arrays; the formulas written once on components give the same numbers with either.
    """

    def __init__(self, arrays: bool):
        self.arrays = arrays
        self.sqrt = np.sqrt if arrays else math.sqrt
        self.atan2 = np.arctan2 if arrays else math.atan2
        self.maximum = np.maximum if arrays else max

    def ratio(self, angle, s):
        """Return angle / s, and 1 where s is 0 (the rotation vector's factor)."""
        if self.arrays:
            with np.errstate(invalid='ignore', divide='ignore'):
                return np.where(s > 1e-300, angle / np.where(s > 1e-300, s, 1.0), 1.0)
        return angle / s if s > 1e-300 else 1.0

    def signed(self, n, w):
        """Return ``n`` with the sign flipped where ``w`` < 0."""
        if self.arrays:
            return np.where(w < 0, -n, n)
        return -n if w < 0 else n


FLOATS, ARRAYS = Arithmetic(False), Arithmetic(True)


def _shepperd(branch: int, m00, m01, m02, m10, m11, m12, m20, m21, m22, lib: Arithmetic):
    """
    Unnormalised quaternion (x, y, z, w) by one branch of Shepperd's method.

    ``branch`` names the largest of the four squared components, taken from the
    diagonal: 0 w (the trace), 1 x, 2 y, 3 z; the others come from off-diagonal sums, so
    no component loses precision.
    """
    sqrt, maximum = lib.sqrt, lib.maximum
    if branch == 0:
        r = 2.0 * sqrt(maximum(1.0 + (m00 + m11 + m22), 0.0))
        return (m21 - m12) / r, (m02 - m20) / r, (m10 - m01) / r, 0.25 * r
    if branch == 1:
        r = 2.0 * sqrt(maximum(1.0 + m00 - m11 - m22, 0.0))
        return 0.25 * r, (m01 + m10) / r, (m02 + m20) / r, (m21 - m12) / r
    if branch == 2:
        r = 2.0 * sqrt(maximum(1.0 - m00 + m11 - m22, 0.0))
        return (m01 + m10) / r, 0.25 * r, (m12 + m21) / r, (m02 - m20) / r
    r = 2.0 * sqrt(maximum(1.0 - m00 - m11 + m22, 0.0))
    return (m02 + m20) / r, (m12 + m21) / r, 0.25 * r, (m10 - m01) / r


def quaternion_from_entries(m00, m01, m02, m10, m11, m12, m20, m21, m22,
                            lib: Arithmetic = FLOATS):
    """
    Quaternion (x, y, z, w), w >= 0, of rotation matrices given by their nine entries.

    The entries are floats, or with ``lib`` = :data:`ARRAYS` 1-D arrays (one rotation
    per element; floats among them stand for constant entries); both run the same
    formulas (:func:`_shepperd`, then a division by the norm), so one rotation gives
    the same bits either way.
    """
    if lib.arrays:  # entries a model holds constant come as floats
        m00, m01, m02, m10, m11, m12, m20, m21, m22 = entries = np.broadcast_arrays(
            m00, m01, m02, m10, m11, m12, m20, m21, m22)
    trace = m00 + m11 + m22
    if lib.arrays:
        pick = np.argmax(np.stack([trace, m00, m11, m22]), axis=0)
        x, y, z, w = (np.empty(trace.shape) for _ in range(4))
        with np.errstate(invalid='ignore', divide='ignore'):
            for branch in range(4):
                mask = pick == branch
                parts = _shepperd(branch, *(m[mask] for m in entries), lib)
                for out, part in zip((x, y, z, w), parts):
                    out[mask] = part
    else:
        # The first of the largest, as np.argmax takes it.
        if trace >= m00 and trace >= m11 and trace >= m22:
            branch = 0
        elif m00 >= m11 and m00 >= m22:
            branch = 1
        else:
            branch = 2 if m11 >= m22 else 3
        x, y, z, w = _shepperd(branch, m00, m01, m02, m10, m11, m12, m20, m21, m22, lib)
    n = lib.signed(lib.sqrt(x * x + y * y + z * z + w * w), w)
    return x / n, y / n, z / n, w / n


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """
    Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) as (x, y, z, w), w >= 0.

    :func:`quaternion_from_entries`: a single matrix in plain floats, batches on arrays,
    with the same numbers.
    """
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        return np.array(quaternion_from_entries(*R.ravel().tolist()))
    flat = R.reshape(-1, 3, 3)
    entries = [flat[:, i, j] for i in range(3) for j in range(3)]
    q = np.stack(quaternion_from_entries(*entries, lib=ARRAYS), axis=-1)
    return q.reshape(R.shape[:-2] + (4,))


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


def rotation_exp(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3) (Rodrigues), exact near 0."""
    v = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(v, axis=-1)[..., None, None]
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    # sin(t)/t and (1 - cos t)/t^2, by their series below 1e-4 rad.
    a = np.where(small, 1.0 - angle ** 2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle ** 2 / 24.0, (1.0 - np.cos(safe)) / safe ** 2)
    return np.eye(3) + a * K + b * (K @ K)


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

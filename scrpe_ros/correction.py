"""
Joint states in, corrected poses out: the core shared by the node and ``scrpe bag``.

No rclpy here. The node and bag processing hand joint names and positions to a
:class:`PoseCorrector` and turn its :class:`Correction` into messages; because both go
through :meth:`PoseCorrector.correct` / :meth:`PoseCorrector.correct_batch`, they
cannot disagree.
"""

from dataclasses import dataclass
import math
from typing import Dict, Optional, Sequence

import numpy as np

from .compiled import CompiledModel, EvaluationResult
from .robot import RobotDescription
from .topics import MAGNITUDE_LABELS  # noqa: F401 (re-exported for the edges)


class BadJointState(ValueError):
    """A joint state that cannot be used; the message names the problem."""


def _shepperd(m00, m01, m02, m10, m11, m12, m20, m21, m22):
    """Quaternion (x, y, z, w), w >= 0, of one rotation matrix given as nine floats."""
    trace = m00 + m11 + m22
    candidates = (trace, m00, m11, m22)
    pick = candidates.index(max(candidates))
    if pick == 0:
        r = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        q = ((m21 - m12) / r, (m02 - m20) / r, (m10 - m01) / r, 0.25 * r)
    elif pick == 1:
        r = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 0.0))
        q = (0.25 * r, (m01 + m10) / r, (m02 + m20) / r, (m21 - m12) / r)
    elif pick == 2:
        r = 2.0 * math.sqrt(max(1.0 - m00 + m11 - m22, 0.0))
        q = ((m01 + m10) / r, 0.25 * r, (m12 + m21) / r, (m02 - m20) / r)
    else:
        r = 2.0 * math.sqrt(max(1.0 - m00 - m11 + m22, 0.0))
        q = ((m02 + m20) / r, (m12 + m21) / r, 0.25 * r, (m10 - m01) / r)
    scale = math.copysign(1.0 / math.sqrt(sum(c * c for c in q)), q[3])
    return tuple(c * scale for c in q)


def _shepperd_batch(R: np.ndarray) -> np.ndarray:
    """Vectorised :func:`_shepperd` for (M, 3, 3) -> (M, 4)."""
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
    single matrix (the node's case) runs in plain floats, where NumPy's per-call cost
    would be thirty times the arithmetic; batches run vectorised. Both agree to
    rounding (tested).
    """
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        return np.array(_shepperd(*R.ravel().tolist()))
    return _shepperd_batch(R.reshape(-1, 3, 3)).reshape(R.shape[:-2] + (4,))


@dataclass
class Correction:
    """
    What the node publishes for one joint state (SI, base frame).

    ``nominal_quaternion`` / ``corrected_quaternion`` are (x, y, z, w);
    ``magnitudes`` is [position error m, orientation error rad].
    """

    nominal_position: np.ndarray
    nominal_quaternion: np.ndarray
    corrected_position: np.ndarray
    corrected_quaternion: np.ndarray
    position_delta: np.ndarray
    rotation_vector: np.ndarray
    magnitudes: np.ndarray
    result: EvaluationResult


def correction_from_result(result: EvaluationResult) -> Correction:
    """Turn an EvaluationResult (single or batch) into a Correction of the same shape."""
    return Correction(
        nominal_position=result.nominal[..., :3, 3],
        nominal_quaternion=rotation_to_quaternion(result.nominal[..., :3, :3]),
        corrected_position=result.corrected[..., :3, 3],
        corrected_quaternion=rotation_to_quaternion(result.corrected[..., :3, :3]),
        position_delta=result.dT[..., :3, 3],
        rotation_vector=result.rotation_vector,
        magnitudes=np.stack([result.position_error, result.orientation_error], axis=-1),
        result=result)


class PoseCorrector:
    """
    Matches joint states to the robot's joints and evaluates the compiled model.

    ``prefix`` is prepended to the robot file's joint names when matching (for a robot
    whose driver publishes ``ur_shoulder_pan_joint``, say). ``errors`` are SI, (N, 5)
    or the full vector (5N + 12,) with the base and tool errors (:mod:`scrpe_ros.robot`);
    they are kept as the full vector.
    """

    def __init__(self, robot: RobotDescription, model: CompiledModel,
                 errors: Optional[np.ndarray] = None, prefix: str = ''):
        self.robot = robot
        self.model = model
        self.names = tuple(prefix + n for n in robot.joint_names)
        self.errors = robot.error_vector(errors)
        self._index_cache: Dict[tuple, list] = {}

    def set_errors(self, errors: np.ndarray) -> None:
        """Replace the error parameters (SI, (N, 5) or (5N + 12,)); used from the next state."""
        self.errors = self.robot.error_vector(errors)

    def joint_vector(self, names: Sequence[str], positions: Sequence[float]) -> np.ndarray:
        """
        Pick the robot's joint values (SI, model order) from a JointState's fields.

        Raises :class:`BadJointState` for unequal name and position lengths, a missing
        joint, a name given twice (which of its values is meant cannot be known) or a
        non-finite value.
        """
        if len(names) != len(positions):
            raise BadJointState(f'{len(names)} names but {len(positions)} positions')
        key = tuple(names)
        index = self._index_cache.get(key)
        if index is None:
            lookup = {n: i for i, n in enumerate(names)}
            missing = [n for n in self.names if n not in lookup]
            if missing:
                raise BadJointState('missing joint ' + ', '.join(missing))
            if len(lookup) != len(names):
                twice = sorted({n for n in names if names.count(n) > 1})
                raise BadJointState('joint named twice: ' + ', '.join(twice))
            index = [lookup[n] for n in self.names]
            if len(self._index_cache) < 64:
                self._index_cache[key] = index
        q = [float(positions[i]) for i in index]
        bad = [self.names[k] for k, v in enumerate(q) if not math.isfinite(v)]
        if bad:
            raise BadJointState('non-finite position for ' + ', '.join(bad))
        return np.array(q)

    def correct(self, q: np.ndarray) -> Correction:
        """Correct one configuration (SI, model order)."""
        return correction_from_result(self.model.evaluate(q, self.errors))

    def correct_batch(self, Q: np.ndarray) -> Correction:
        """Correct configurations (M, N): a Correction with arrays of leading shape (M,)."""
        return correction_from_result(self.model.evaluate(np.asarray(Q, float),
                                                          self.errors))

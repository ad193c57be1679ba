"""
Joint states in, corrected poses out: the core shared by the node and ``scrpe bag``.

No rclpy here. The node and bag processing hand joint names and positions to a
:class:`PoseCorrector`: the node takes one flat :class:`PoseRecord` per state
(:meth:`PoseCorrector.record`), bag processing a :class:`Correction` per batch
(:meth:`PoseCorrector.correct_batch`); both are the compiled model's numbers (the tests
hold them equal to 1e-12).
"""

from dataclasses import dataclass
import math
from typing import Dict, Optional, Sequence

import numpy as np

from .compiled import CompiledModel, EvaluationResult, PoseRecord
from .robot import RobotDescription
from .rotations import rotation_to_quaternion
from .topics import MAGNITUDE_LABELS  # noqa: F401 (re-exported for the edges)


class BadJointState(ValueError):
    """A joint state that cannot be used; the message names the problem."""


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

    def __init__(self, robot: RobotDescription, compiled: CompiledModel,
                 errors: Optional[np.ndarray] = None, prefix: str = ''):
        self.robot = robot
        self.compiled = compiled
        self.names = tuple(prefix + n for n in robot.joint_names)
        self._index_cache: Dict[tuple, list] = {}
        self.set_errors(errors)

    def set_errors(self, errors: Optional[np.ndarray]) -> None:
        """
        Replace the error parameters (SI, (N, 5) or (5N + 12,)); used from the next state.

        They are pushed to the model here (:meth:`CompiledModel.recorder`), so that the
        states that follow do not compare error vectors.
        """
        self.errors = self.robot.error_vector(errors)
        self._record = self.compiled.recorder(self.errors)

    def record(self, q: Sequence[float]) -> PoseRecord:
        """Correct one configuration (SI floats, model order): the node's hot path."""
        return self._record(q)

    def joint_vector(self, names: Sequence[str], positions: Sequence[float]) -> np.ndarray:
        """Pick the robot's joint values (SI, model order) from a JointState's fields."""
        return np.array(self.joint_values(names, positions))

    def joint_values(self, names: Sequence[str], positions: Sequence[float]) -> list:
        """
        Return :meth:`joint_vector` as a list of floats (what :meth:`record` takes).

        Raises :class:`BadJointState` for unequal name and position lengths, a missing
        joint, a name given twice (which of its values is meant cannot be known) or a
        non-finite value.
        """
        if len(names) != len(positions):
            if not len(positions):
                raise BadJointState(f'no positions ({len(names)} names; only velocities '
                                    'or efforts?)')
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
        return q

    def correct_batch(self, Q: np.ndarray) -> Correction:
        """Correct configurations (M, N): a Correction with arrays of leading shape (M,)."""
        return correction_from_result(self.compiled.evaluate(np.asarray(Q, float),
                                                             self.errors))

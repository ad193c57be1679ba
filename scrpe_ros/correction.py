"""
Joint states in, corrected poses out: the core shared by the node and ``scrpe bag``.

No rclpy here. The node and bag processing hand joint names and positions to a
:class:`PoseCorrector`, which merges joint states by name as robot_state_publisher
does (:meth:`PoseCorrector.merge`: the one rule for both): the node takes one flat
:class:`PoseRecord` per state (:meth:`PoseCorrector.record`), bag processing a
:class:`Correction` per batch (:meth:`PoseCorrector.correct_batch`); both are the
compiled model's numbers (the tests hold them equal to 1e-12).
"""

from dataclasses import dataclass
import math
from typing import Dict, Optional, Sequence

import numpy as np

from .compiled import CompiledModel, EvaluationResult, PoseRecord
from .robot import RobotDescription
from .rotations import rotation_to_quaternion
from .topics import MAGNITUDE_LABELS  # noqa: F401 (re-exported for the edges)


#: Default ``max_joint_age`` (s): a merged state whose oldest joint value is older than
#: this, relative to the message that completes it, is stale.
DEFAULT_MAX_JOINT_AGE = 0.5


class BadJointState(ValueError):
    """A joint state that cannot be used; the message names the problem."""


class SkippedJointState(Exception):
    """
    A good joint state that gives no pose (not an error: no warning, no rejection).

    ``reason`` is :data:`NO_ROBOT_JOINT` (the message names none of the robot's joints:
    a gripper's driver), :data:`INCOMPLETE` (some joint has no value yet) or
    :data:`STALE` (a joint's latest value is older than ``max_joint_age``).
    """

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


NO_ROBOT_JOINT = 'no robot joint'
INCOMPLETE = 'waiting for every joint'
STALE = 'stale joint'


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


def _check_lengths(names: Sequence[str], positions: Sequence[float]) -> None:
    """Refuse a JointState whose names and positions differ in number."""
    if len(names) != len(positions):
        if not len(positions):
            raise BadJointState(f'no positions ({len(names)} names; only velocities '
                                'or efforts?)')
        raise BadJointState(f'{len(names)} names but {len(positions)} positions')


class PoseCorrector:
    """
    Matches joint states to the robot's joints and evaluates the compiled model.

    ``prefix`` is prepended to the robot file's joint names when matching (for a robot
    whose driver publishes ``ur_shoulder_pan_joint``, say). ``errors`` are SI, (N, 5)
    or the full vector (5N + 12,) with the base and tool errors (:mod:`scrpe_ros.robot`);
    they are kept as the full vector.
    """

    def __init__(self, robot: RobotDescription, compiled: CompiledModel,
                 errors: Optional[np.ndarray] = None, prefix: str = '',
                 max_joint_age: float = DEFAULT_MAX_JOINT_AGE):
        self.robot = robot
        self.compiled = compiled
        self.names = tuple(prefix + n for n in robot.joint_names)
        self._index_cache: Dict[tuple, list] = {}
        self._merge_cache: Dict[tuple, tuple] = {}
        self.max_joint_age = float(max_joint_age)
        self._max_age_ns = int(round(self.max_joint_age * 1e9))
        # The latest value of each joint, and when it came (per joint only once a partial
        # message came: a stream of whole messages keeps one stamp, the last one's).
        self._merged = [0.0] * len(self.names)
        self._stamps: Optional[list] = None
        self._whole_stamp = 0
        self._unseen = len(self.names)
        self._seen = [False] * len(self.names)
        self.set_errors(errors)

    def set_errors(self, errors: Optional[np.ndarray]) -> None:
        """
        Replace the error parameters (SI, (N, 5) or (5N + 12,)); used from the next state.

        They are pushed to the model here (:meth:`CompiledModel.recorder`), so that the
        states that follow do not compare error vectors.
        """
        self.errors = self.robot.layout.vector(errors)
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
        _check_lengths(names, positions)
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

    def merge(self, names: Sequence[str], positions: Sequence[float],
              stamp_ns: Optional[int] = None) -> list:
        """
        Merge one JointState into the latest value of each joint; return the full state.

        The rule (robot_state_publisher's): a message updates the robot joints it names
        (any order; other joints ignored); once every joint has a value, each message
        that updates one gives the full state (SI floats, model order, what
        :meth:`record` takes), as long as no joint's value is older than
        ``max_joint_age`` s before ``stamp_ns`` (header stamps; no age check without
        one). A message naming every joint is exactly :meth:`joint_values`. Raises
        :class:`BadJointState` for unequal lengths, a name given twice or a non-finite
        value (nothing is merged then), :class:`SkippedJointState` when no state can
        be given (the reason says why).
        """
        key = tuple(names)
        plan = self._merge_cache.get(key)
        if plan is None:
            plan = self._merge_plan(names)
        full, joints, fields = plan
        _check_lengths(names, positions)
        values = [float(positions[i]) for i in fields]
        bad = [self.names[k] for k, v in zip(joints, values) if not math.isfinite(v)]
        if bad:
            raise BadJointState('non-finite position for ' + ', '.join(bad))
        stamp = 0 if stamp_ns is None else stamp_ns
        if full:
            # Every returned list is new: callers may keep it (a bag chunk's rows).
            self._merged, self._stamps, self._whole_stamp = values, None, stamp
            if self._unseen:
                self._seen, self._unseen = [True] * len(values), 0
            return values
        if not joints:
            raise SkippedJointState(NO_ROBOT_JOINT)
        merged, seen = list(self._merged), self._seen
        stamps = self._stamps or [self._whole_stamp] * len(merged)
        for k, v in zip(joints, values):
            merged[k] = v
            stamps[k] = stamp
            if not seen[k]:
                seen[k] = True
                self._unseen -= 1
        self._merged, self._stamps = merged, stamps
        if self._unseen:
            raise SkippedJointState(INCOMPLETE)
        if stamp_ns is not None and min(stamps) < stamp_ns - self._max_age_ns:
            raise SkippedJointState(STALE)
        return merged

    def _merge_plan(self, names: Sequence[str]) -> tuple:
        """(every joint named, robot joint indices, message indices) for a name tuple."""
        lookup = {n: i for i, n in enumerate(names)}
        if len(lookup) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise BadJointState('joint named twice: ' + ', '.join(twice))
        joints = [k for k, n in enumerate(self.names) if n in lookup]
        plan = (len(joints) == len(self.names), joints,
                [lookup[self.names[k]] for k in joints])
        if len(self._merge_cache) < 64:
            self._merge_cache[tuple(names)] = plan
        return plan

    def correct_batch(self, Q: np.ndarray) -> Correction:
        """Correct configurations (M, N): a Correction with arrays of leading shape (M,)."""
        return correction_from_result(self.compiled.evaluate(np.asarray(Q, float),
                                                             self.errors))

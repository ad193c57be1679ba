# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Joint states in, corrected poses out: the core shared by the node and ``scrpe bag``.

No rclpy here. The node and bag processing hand joint names and positions to a
:class:`PoseCorrector`, which merges joint states by name as robot_state_publisher
does (:meth:`PoseCorrector.merge`: the one rule for both): the node takes one
:class:`~scrpe_ros.evaluation.pose_record.PoseRecord` per state (:meth:`PoseCorrector.record`), bag
processing an array of them per batch (:meth:`PoseCorrector.correct_batch`); both are
made by the one output stage, :mod:`scrpe_ros.correction.outputs`.
"""

import math
from typing import Dict, Optional, Sequence

import numpy as np

from ..evaluation.compiled import CompiledModel
from ..evaluation.pose_record import PoseRecord
from ..model.description import RobotDescription
from ..model.error_layout import ErrorValues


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


def _check_lengths(names: Sequence[str], positions: Sequence[float]) -> None:
    """Refuse a JointState whose names and positions differ in number."""
    if len(names) != len(positions):
        if not len(positions):
            raise BadJointState(f'no positions ({len(names)} names; only velocities '
                                'or efforts?)')
        raise BadJointState(f'{len(names)} names but {len(positions)} positions')


class JointMerger:
    """
    The latest value of each of ``joint_names`` by name, across JointState messages.

    robot_state_publisher's rule, the one the node, ``scrpe bag`` and ``scrpe capture``
    follow: a message updates the joints it names (any order; other joints ignored);
    once every joint has a value, each message that updates one gives the full state,
    as long as no joint's value is older than ``max_joint_age`` s before the message's
    stamp (None: no age limit; stamps of 0 are unknown and not aged).
    """

    def __init__(self, joint_names: Sequence[str],
                 max_joint_age: Optional[float] = DEFAULT_MAX_JOINT_AGE):
        self.joint_names = tuple(joint_names)
        self.set_max_joint_age(max_joint_age)
        self._plans: Dict[tuple, tuple] = {}
        # The latest value of each joint, and when it came (per joint only once a partial
        # message came: a stream of whole messages keeps one stamp, the last one's).
        self._merged = [0.0] * len(self.joint_names)
        self._stamps: Optional[list] = None
        self._whole_stamp = 0
        self._unseen = len(self.joint_names)
        self._seen = [False] * len(self.joint_names)

    def set_max_joint_age(self, max_joint_age: Optional[float]) -> None:
        """Age merged states by ``max_joint_age`` (s; None: no limit) from the next one on."""
        if max_joint_age is not None and not (math.isfinite(max_joint_age)
                                              and max_joint_age > 0):
            raise ValueError(f'max_joint_age must be positive and finite, got '
                             f'{max_joint_age:g}')
        self.max_joint_age = max_joint_age
        self._max_age_ns = None if max_joint_age is None else int(round(max_joint_age * 1e9))

    @property
    def complete(self) -> bool:
        """Whether every joint has a value."""
        return not self._unseen

    @property
    def missing(self) -> list:
        """List the joints no message has named yet."""
        return [n for n, seen in zip(self.joint_names, self._seen) if not seen]

    def merge(self, names: Sequence[str], positions: Sequence[float],
              stamp_ns: Optional[int] = None) -> list:
        """
        Merge one JointState; return the full state (floats, in ``joint_names`` order).

        A message with every joint is exactly :meth:`PoseCorrector.joint_values`.
        Raises :class:`SkippedJointState` when no state can be given (a message naming
        none of the joints, before anything else is checked; a joint without a value
        yet; a stale joint), :class:`BadJointState` for unequal lengths, a name given
        twice or a non-finite value (nothing is merged then). Every returned list is
        new: callers may keep it (a bag chunk's rows).
        """
        key = tuple(names)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plan(names)
        full, joints, fields, twice = plan
        if not joints:
            raise SkippedJointState(NO_ROBOT_JOINT)
        if twice:
            raise BadJointState('joint named twice: ' + ', '.join(twice))
        _check_lengths(names, positions)
        values = [float(positions[i]) for i in fields]
        # One pass over the values in C for the usual message, names only for a bad one.
        if not all(map(math.isfinite, values)):
            bad = [self.joint_names[k] for k, v in zip(joints, values)
                   if not math.isfinite(v)]
            raise BadJointState('non-finite position for ' + ', '.join(bad))
        stamp = stamp_ns or 0
        if full:
            self._merged, self._stamps, self._whole_stamp = values, None, stamp
            if self._unseen:
                self._seen, self._unseen = [True] * len(values), 0
            return values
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
        if stamp and self._max_age_ns is not None:
            known = [s for s in stamps if s]
            if known and min(known) < stamp - self._max_age_ns:
                raise SkippedJointState(STALE)
        return merged

    def _plan(self, names: Sequence[str]) -> tuple:
        """(every joint named, joint indices, message indices, names given twice)."""
        lookup = {n: i for i, n in enumerate(names)}
        joints = [k for k, n in enumerate(self.joint_names) if n in lookup]
        twice = sorted({n for n in names if names.count(n) > 1}) \
            if len(lookup) != len(names) else []
        plan = (len(joints) == len(self.joint_names), joints,
                [lookup[self.joint_names[k]] for k in joints], twice)
        if len(self._plans) < 64:
            self._plans[tuple(names)] = plan
        return plan


class PoseCorrector:
    """
    Matches joint states to the robot's joints and evaluates the compiled model.

    ``prefix`` is prepended to the robot file's joint names when matching (for a robot
    whose driver publishes ``ur_shoulder_pan_joint``, say). ``errors`` are SI, (N, 5)
    or the full vector (5N + 12,) with the base and tool errors
    (:mod:`scrpe_ros.model.description`), or :class:`ErrorValues`; they are kept as
    ``values`` (:class:`ErrorValues`) and ``errors``, its read-only full vector.
    """

    def __init__(self, robot: RobotDescription, compiled: CompiledModel,
                 errors: Optional[np.ndarray] = None, prefix: str = '',
                 max_joint_age: float = DEFAULT_MAX_JOINT_AGE):
        self.robot = robot
        self.compiled = compiled
        self.names = tuple(prefix + n for n in robot.joint_names)
        self._index_cache: Dict[tuple, list] = {}
        self._merger = JointMerger(self.names, max_joint_age)
        self.max_joint_age = self._merger.max_joint_age
        self.set_errors(errors)

    def set_max_joint_age(self, max_joint_age: float) -> None:
        """Replace ``max_joint_age`` (s): :meth:`JointMerger.set_max_joint_age`."""
        self._merger.set_max_joint_age(max_joint_age)
        self.max_joint_age = self._merger.max_joint_age

    def set_errors(self, errors: Optional[np.ndarray], compiled=None) -> None:
        """
        Replace the error parameters (SI, any form of :meth:`ErrorValues.of`); used next state on.

        They are pushed to the model here (:meth:`CompiledModel.recorder`), so that the
        states that follow do not compare error vectors. ``compiled``: the same robot's
        model to evaluate with from then on (another load term); None keeps it.
        """
        if compiled is not None:
            self.compiled = compiled
        self.values = ErrorValues.of(self.robot.layout, errors)
        self.errors = self.values.vector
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
        """Merge one JointState by name: :meth:`JointMerger.merge` (the one rule)."""
        return self._merger.merge(names, positions, stamp_ns)

    def correct_batch(self, Q: np.ndarray) -> np.ndarray:
        """Correct configurations (M, N): their PoseRecords as an array (M, 22)."""
        return self.compiled.records(np.asarray(Q, float), self.errors)

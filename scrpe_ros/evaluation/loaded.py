# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A model with the load term: the errors at each configuration, nothing else changed.

An errors file's ``gravity_load: {JOINT: k}`` makes joint i's Dtheta (Dd when
prismatic) its constant part plus k_i tau_i(q) (:func:`~scrpe_ros.model.gravity.loaded_errors`).
:func:`with_load` wraps a compiled model (or its Jacobian, or the exact kinematics) so
that every caller (``scrpe evaluate``, ``scrpe bag``, the node, ``compensate``,
``sensitivity``) passes its constant errors as before and gets the model evaluated at
each configuration's loaded errors: the symbolic model stays as it is. Without a
load term :func:`with_load` returns the model itself (no cost).

Each configuration has its own error vector, so a batch is evaluated one
configuration at a time (the error-only part of the tape is recomputed for each).
"""

from dataclasses import fields

import numpy as np

from .compiled import evaluate_exact, EvaluationResult, full_vector
from .torque_program import one_configuration_torques
from ..model.gravity import load_vector, loaded_errors, robot_column


def _stack(parts: list):
    """Stack per-configuration results (arrays, tuples of arrays, EvaluationResults)."""
    first = parts[0]
    if isinstance(first, EvaluationResult):
        return EvaluationResult(**{f.name: np.stack([getattr(p, f.name) for p in parts])
                                   for f in fields(EvaluationResult)})
    if isinstance(first, tuple):
        return tuple(np.stack(column) for column in zip(*parts))
    return np.stack(parts)


class LoadedModel:
    """
    ``model`` (a CompiledModel or CompiledJacobian) at each configuration's loaded errors.

    ``gravity_load``: {JOINT: k SI}. Methods taking (q, errors) keep their signature;
    other attributes are the wrapped model's.
    """

    def __init__(self, model, gravity_load: dict):
        self.model = model
        self.gravity_load = dict(gravity_load)
        self.robot = model.robot
        self._torques = None  # tau(q) of one configuration, made with the first recorder

    def __getattr__(self, name):
        return getattr(self.model, name)

    def errors_at(self, q, errors=None) -> np.ndarray:
        """Return the full error vector at each configuration, (..., 5N + 12)."""
        return loaded_errors(self.robot, errors, self.gravity_load, q)

    def _each(self, method, q, errors):
        q = np.asarray(q, dtype=float)
        values = self.errors_at(q, errors)
        if q.ndim == 1:
            return method(q, values)
        if q.shape[0] == 0:
            return method(q, values[0] if len(values) else None)
        return _stack([method(row, e) for row, e in zip(q, values)])

    def evaluate(self, q, errors=None):
        """:meth:`CompiledModel.evaluate` at the loaded errors."""
        return self._each(self.model.evaluate, q, errors)

    def pose_and_delta(self, q, errors=None):
        """:meth:`CompiledModel.pose_and_delta` at the loaded errors."""
        return self._each(self.model.pose_and_delta, q, errors)

    def derivatives(self, q, errors=None):
        """:meth:`CompiledJacobian.derivatives` at the loaded errors (not tau's own dq)."""
        return self._each(self.model.derivatives, q, errors)

    def records(self, q, errors=None) -> np.ndarray:
        """:meth:`CompiledModel.records` (M, 22) at the loaded errors."""
        q = np.asarray(q, dtype=float)
        values = self.errors_at(q, errors)
        if q.ndim != 2 or q.shape[0] == 0:
            return self.model.records(q, errors)
        return np.concatenate([self.model.records(row[None, :], e)
                               for row, e in zip(q, values)])

    def recorder(self, errors=None):
        """
        :meth:`CompiledModel.recorder`: ``record(q)`` at q's loaded errors.

        The torques of one state (:func:`~.torque_program.one_configuration_torques`:
        a native program, else plain floats), times k, added to a copy of the constant
        vector: the node's hot path.
        """
        make = self.model.recorder
        constant = full_vector(errors, layout=self.robot.layout).tolist()
        if self._torques is None:
            self._torques = one_configuration_torques(self.robot)
        torques = self._torques
        k = load_vector(self.robot, self.gravity_load).tolist()
        terms = [(i, robot_column(self.robot, i), k[i]) for i in range(self.robot.dof)
                 if k[i] != 0]

        def record(q):
            tau = torques(q)
            values = list(constant)
            for i, column, k_i in terms:
                values[column] += k_i * tau[i]
            return make(values)(q)
        return record


class _Exact:
    """The exact kinematics with a CompiledModel's ``evaluate(q, errors)`` and ``robot``."""

    def __init__(self, robot):
        self.robot = robot

    def evaluate(self, q, errors=None):
        return evaluate_exact(self.robot, q, errors)


def with_load(model, gravity_load: dict):
    """Return ``model`` at the loaded errors of ``gravity_load``; ``model`` itself when empty."""
    return LoadedModel(model, gravity_load) if gravity_load else model


def exact_with_load(robot, gravity_load: dict):
    """Return ``evaluate(q, errors)`` of the exact kinematics, the load term applied."""
    if not gravity_load:
        return lambda q, errors=None: evaluate_exact(robot, q, errors)
    robot_errors = LoadedModel(_Exact(robot), gravity_load).errors_at
    return lambda q, errors=None: evaluate_exact(robot, q, robot_errors(q, errors))

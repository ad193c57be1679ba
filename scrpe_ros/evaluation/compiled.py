# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Numeric evaluation of the derived model: the one path for the numbers.

Call convention (every compiled function, written down once):

    T, dT = f(q, errors)

``q``: joint values in SI (rad for revolute, m for prismatic), shape (N,) or (M, N).
``errors``: the error parameters in SI, either the full vector (5N + 12,) (links,
then base and tool, :mod:`scrpe_ros.model.description`) or the link errors alone, shape (N, 5),
columns (Dtheta, Dd, Da, Dalpha, Dbeta), or
:class:`~scrpe_ros.model.error_layout.ErrorValues` (read once, at entry, by
:meth:`ErrorValues.of`; the native model gets the full vector). ``T`` is the nominal
pose base . 0T_N . tool and ``dT`` the model's change of it (first or second order),
each the top three rows of the 4x4 matrix, shape (..., 3, 4).
:meth:`CompiledModel.evaluate` adds the corrected pose and the
error magnitudes (:class:`EvaluationResult`); :meth:`CompiledModel.recorder` (one
state) and :meth:`CompiledModel.records` (a batch) give what the node and
``scrpe bag`` publish, the pose records of :mod:`scrpe_ros.correction.outputs`.

The functions are printed from the tape of the symbolic expressions (0T_N and dT of
the derived model with the robot's lengths substituted:
:func:`scrpe_ros.symbolic.build.build_compiled_model`), never written by hand.

Two paths compute them, with the same numbers (``model.backend`` says which one runs):
``'native'``, the tape lowered to a flat program for the C register machine of
:mod:`scrpe_ros.evaluation.native` (built with the package), and ``'python'``, Python source
printed from the tape (where the extension is not built, or ``SCRPE_NATIVE=0``).
"""

from dataclasses import dataclass
from functools import partial
import math
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from .native import native_module, stage_programs
from .pose_record import finish_components, pose_record, PoseRecord, record_values
from .tape import compile_functions, function_source, reuse_names, split_stages
from ..model.description import RobotDescription
from ..model.error_layout import ErrorLayout, ErrorValues
from ..model.kinematics import exact_pose
from ..model.rotations import ARRAYS, orthonormalize, rotation_log

#: Configurations per vectorised chunk: big enough to amortise NumPy's per-call cost,
#: small enough to keep the temporaries in cache.
CHUNK = 4096


@dataclass(slots=True)
class EvaluationResult:
    """
    One evaluation (arrays carry a leading batch axis when evaluated in batch).

    Lengths in metres, angles in radians. ``corrected`` is nominal + dT with its
    rotation re-orthonormalised; ``rotation_vector`` is the orientation error of the
    corrected pose relative to the nominal one, in base coordinates.
    """

    nominal: np.ndarray
    dT: np.ndarray
    corrected: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    rotation_vector: np.ndarray

    @property
    def dp(self) -> np.ndarray:
        return self.dT[..., :3, 3]


def homogeneous(top: np.ndarray, last: float) -> np.ndarray:
    """Top three rows (..., 3, 4) -> full 4x4 with bottom row [0 0 0 last]."""
    out = np.zeros(top.shape[:-2] + (4, 4))
    out[..., :3, :] = top
    out[..., 3, 3] = last
    return out


def finish(nominal: np.ndarray, actual: np.ndarray,
           reorthonormalize: bool = True) -> EvaluationResult:
    """Nominal and actual (nominal + dT) poses (..., 4, 4) -> EvaluationResult."""
    corrected = actual.copy()
    if reorthonormalize:
        corrected[..., :3, :3] = orthonormalize(actual[..., :3, :3])
    dT = actual - nominal
    relative = corrected[..., :3, :3] @ np.swapaxes(nominal[..., :3, :3], -1, -2)
    rotvec = rotation_log(relative)
    return EvaluationResult(nominal=nominal, dT=dT, corrected=corrected,
                            position_error=np.linalg.norm(dT[..., :3, 3], axis=-1),
                            orientation_error=np.linalg.norm(rotvec, axis=-1),
                            rotation_vector=rotvec)


def joint_offsets(robot: RobotDescription) -> List[float]:
    """Return the offset of each joint's DH variable (theta or d) from its joint value, SI."""
    return [float(joint.theta if joint.revolute else joint.d) for joint in robot.joints]


def joint_prologue(robot: RobotDescription, joint_names) -> List[str]:
    """Bind the joint inputs of a tape: DH variable = q[i] + offset."""
    return [f'{name} = q[{i}] + {offset!r}'
            for i, (name, offset) in enumerate(zip(joint_names, joint_offsets(robot)))]


#: What joint values of another kind are, in the refusal (NumPy dtype kinds).
_NOT_REAL = {'c': 'complex numbers', 'U': 'text', 'S': 'bytes', 'O': 'Python objects',
             'M': 'dates', 'm': 'time spans', 'V': 'records'}


def joint_array(q, dof: int) -> np.ndarray:
    """
    Return joint values as floats of shape (N,) or (M, N), N = ``dof``; else ValueError.

    The one rule of both paths (the native one calls this for anything but a float
    array, and for its message): real numbers (float, int, bool), finite, that shape.
    """
    a = np.asarray(q)
    if a.dtype.kind not in 'fiub':
        raise ValueError('joint values must be real numbers, not '
                         f'{_NOT_REAL.get(a.dtype.kind, str(a.dtype))}')
    a = a.astype(float, copy=False)
    if a.shape[-1:] != (dof,) or a.ndim > 2:
        raise ValueError(f'joint values must have shape (N,) or (M, N) with '
                         f'N = {dof}, got {a.shape}')
    if not np.isfinite(a).all():
        raise ValueError(f'joint values must be finite, got {float(a[~np.isfinite(a)][0])!r}')
    return a


def recorder_joints(q, dof: int) -> list:
    """
    Return the N joint values of one state as floats (the recorders' rule), else ValueError.

    :func:`joint_array`'s rule, one configuration: ``record(q) takes N joint values``.
    """
    if type(q) in (list, tuple) and len(q) == dof and all(
            type(v) is float and math.isfinite(v) for v in q):
        return q
    a = joint_array(q, dof) if np.ndim(q) == 1 and np.shape(q) == (dof,) else None
    if a is None:
        if np.asarray(q).dtype.kind in 'fiub':
            raise ValueError(f'record(q) takes {dof} joint values')
        joint_array(q, dof)
    return a.tolist()


def checked_joints(q, one: bool = False, *, dof: int):
    """Apply the rule for the native path: :func:`recorder_joints` if ``one``, else joint_array."""
    return recorder_joints(q, dof) if one else joint_array(q, dof)


#: The backends of :class:`CompiledModel` and
#: :class:`scrpe_ros.evaluation.jacobians.CompiledJacobian`.
BACKENDS = ('native', 'python')


def full_vector(errors, *, layout: ErrorLayout) -> np.ndarray:
    """Return ``errors`` of any form as the full vector (5N + 12,) the C registers take."""
    return ErrorValues.of(layout, errors).vector


def native_backend(backend: Optional[str]):
    """
    Return the native module a model of ``backend`` uses, or None for the Python path.

    ``None``: native where the extension is built and ``SCRPE_NATIVE`` is not 0;
    ``'python'``: the Python path; ``'native'``: the extension or a ValueError.
    """
    if backend not in (None,) + BACKENDS:
        raise ValueError(f'backend must be one of {", ".join(BACKENDS)}, got {backend!r}')
    if backend == 'python':
        return None
    native = native_module()
    if native is None and backend == 'native':
        raise ValueError('the native path is not available (scrpe_ros.evaluation._native is not '
                         'built, or SCRPE_NATIVE=0)')
    return native


class CompiledModel:
    """
    The derived model of one robot, compiled from its tape (see module docstring).

    The tape's temporaries that depend on the error parameters only are computed
    once per error vector and reused while the errors stay the same. ``source`` says
    where the model came from: ``'derived'`` (built in this process) or ``'cache'``
    (loaded from a checked cache entry). ``backend`` (None for the best available,
    ``'native'`` or ``'python'``) chooses the path; the attribute says which runs.
    """

    def __init__(self, robot: RobotDescription, order: int, tape: dict,
                 joint_names, error_names, source: str = 'derived',
                 backend: Optional[str] = None):
        self.robot = robot
        self.order = order
        self.source = source
        self.tape = tape
        self.joint_names = tuple(joint_names)
        self.error_names = tuple(error_names)
        self._zero = tuple(robot.layout.zero_vector().tolist())
        early, late, exported = split_stages(tape, self.error_names)
        native = native_backend(backend)
        self.backend = 'python' if native is None else 'native'
        self._native = None
        if native is not None:
            self._native = native.Model(
                *stage_programs(native, self.joint_names, joint_offsets(robot),
                                self.error_names, early, late, exported, tape['outputs']),
                pose=True, joints=partial(checked_joints, dof=robot.dof),
                errors=partial(full_vector, layout=robot.layout),
                link_shape=robot.layout.link_shape)
            return
        unpack = [', '.join(exported) + ', = s'] if exported else []
        error_lines = [f'{name} = e[{k}]' for k, name in enumerate(self.error_names)]
        prologue = joint_prologue(robot, joint_names) + unpack
        returns = [['s', name] for name in exported]
        late, outputs = reuse_names(late, tape['outputs'])
        functions = compile_functions({
            'early': function_source('early', 'e', error_lines, early, returns),
            'scalar': function_source('scalar', 'q, s', prologue, late, outputs),
            'vector': function_source('vector', 'q, s', prologue, late, outputs,
                                      vector=True)})
        self._early = functions['early']
        self._scalar = functions['scalar']
        self._vector = functions['vector']
        self._last_errors = None
        self._last_stage = None

    def _error_key(self, errors) -> tuple:
        """Return ``errors`` (None, (N, 5) or (5N + 12,)) as the tape's flat tuple."""
        if errors is None:
            return self._zero
        return tuple(full_vector(errors, layout=self.robot.layout).tolist())

    def _stage(self, errors):
        """Return the error-only part of the tape for ``errors`` (validated, cached)."""
        key = self._error_key(errors)
        if key != self._last_errors:
            self._last_stage = self._early(key)
            self._last_errors = key
        return self._last_stage

    def recorder(self, errors=None) -> Callable[[Sequence[float]], PoseRecord]:
        """
        Return ``record(q)``: the :class:`PoseRecord` of one configuration at ``errors``.

        The error-only part of the tape is computed here, once: a caller whose errors
        change rarely (the node) makes a new recorder when they do and calls it for
        every state. ``q``: the N joint values (SI, model order), real and finite
        (:func:`recorder_joints`, on both paths).
        """
        if self._native is not None:
            return self._native.recorder(errors, PoseRecord)
        stage = self._early(self._error_key(errors))
        scalar = self._scalar
        dof = self.robot.dof

        def record(q) -> PoseRecord:
            out = scalar(recorder_joints(q, dof), stage)
            return pose_record(out[:12], out[12:])
        return record

    def _joints(self, q) -> np.ndarray:
        return joint_array(q, self.robot.dof)

    def _rows(self, q: np.ndarray, stage, columns: Callable, width: int) -> np.ndarray:
        """
        Batch (M, N) -> (M, width): ``columns(T, D, zero, one)``, ``width`` rows of (m,).

        Chunks of CHUNK configurations go through the vectorised tape (arrays of
        CHUNK values, a working set that stays in cache), then one cheap transpose.
        """
        zero, one = np.zeros(q.shape[0]), np.ones(q.shape[0])
        out = np.empty((q.shape[0], width))
        for start in range(0, q.shape[0], CHUNK):
            stop = min(start + CHUNK, q.shape[0])
            values = self._vector(np.ascontiguousarray(q[start:stop].T), stage)
            rows = columns(values[:12], values[12:], zero[start:stop], one[start:stop])
            block = np.empty((len(rows), stop - start))
            for k, row in enumerate(rows):
                block[k] = row
            out[start:stop] = block.T
        return out

    def bind(self, errors=None) -> 'BoundModel':
        """
        Return the model at ``errors`` (None, (N, 5) or (5N + 12,)), read and checked once.

        Its ``pose_and_delta(q)``, ``evaluate(q)``, ``records(q)`` and ``recorder()``
        give this model's results at those errors, bit for bit, and a loop over
        configurations pays nothing per call for the errors (:class:`BoundModel`).
        """
        return BoundModel(self, errors)

    def pose_and_delta(self, q, errors=None):
        """(T, dT) with shape (..., 4, 4) for q of shape (N,) or (M, N)."""
        if self._native is not None:
            return self._native.pose_and_delta(q, errors)
        return self._python_pose_and_delta(self._joints(q), self._stage(errors))

    def _python_pose_and_delta(self, q: np.ndarray, stage):
        if q.ndim == 1:
            out = self._scalar(q.tolist(), stage)
            return (np.array(out[:12] + (0.0, 0.0, 0.0, 1.0)).reshape(4, 4),
                    np.array(out[12:] + (0.0, 0.0, 0.0, 0.0)).reshape(4, 4))
        out = self._rows(q, stage, _matrices, 32)
        return out[:, :16].reshape(-1, 4, 4), out[:, 16:].reshape(-1, 4, 4)

    def records(self, q, errors=None) -> np.ndarray:
        """
        Return the :class:`PoseRecord` of each configuration, as an array (M, 22).

        ``q``: (M, N) joint values (SI). The columns are PoseRecord's fields, made by
        the arithmetic :meth:`recorder` runs on floats (:func:`record_values`).
        """
        q = self._batch(q)
        if self._native is not None:
            return _records_of(*self._native.pose_and_delta(q, errors))
        return self._rows(q, self._stage(errors), _record_columns,
                          len(PoseRecord._fields))

    def _batch(self, q) -> np.ndarray:
        q = self._joints(q)
        if q.ndim != 2:
            raise ValueError(f'records takes joint values of shape (M, N), got {q.shape}')
        return q

    def evaluate(self, q, errors=None) -> EvaluationResult:
        """Nominal pose, dT, corrected pose and error magnitudes (SI)."""
        if self._native is not None:
            return _native_result(self._native.evaluate(q, errors))
        return self._python_evaluate(self._joints(q), self._stage(errors))

    def _python_evaluate(self, q: np.ndarray, stage) -> EvaluationResult:
        if q.ndim == 1:
            out = self._scalar(q.tolist(), stage)
            T, D = out[:12], out[12:]
            corrected, rotvec, position, orientation = finish_components(T, D)
            return EvaluationResult(
                nominal=np.array(T + (0.0, 0.0, 0.0, 1.0)).reshape(4, 4),
                dT=np.array(D + (0.0, 0.0, 0.0, 0.0)).reshape(4, 4),
                corrected=np.array(corrected + (0.0, 0.0, 0.0, 1.0)).reshape(4, 4),
                position_error=np.float64(position),
                orientation_error=np.float64(orientation),
                rotation_vector=np.array(rotvec))
        out = self._rows(q, stage, _finished, 53)
        return EvaluationResult(
            nominal=out[:, :16].reshape(-1, 4, 4), dT=out[:, 16:32].reshape(-1, 4, 4),
            corrected=out[:, 32:48].reshape(-1, 4, 4), rotation_vector=out[:, 48:51],
            position_error=out[:, 51], orientation_error=out[:, 52])


class BoundModel:
    """
    A compiled model with its errors bound once: ``model.bind(errors)``.

    ``pose_and_delta(q)``, ``evaluate(q)``, ``records(q)`` and ``recorder()`` give what
    the model's calls give at ``errors``, bit for bit, from every form of ``q`` the
    model takes, without reading and checking the errors again on each call: the
    loop of a caller whose errors stay fixed. ``values`` are the errors
    (:class:`ErrorValues`), ``errors`` their read-only full vector (5N + 12,): a later
    change to the caller's array changes nothing here.
    """

    def __init__(self, model: CompiledModel, errors=None):
        self.model = model
        self.values = ErrorValues.of(model.robot.layout, errors)
        self.errors = self.values.vector
        self._bound = self._stage = None
        if model._native is not None:
            self._bound = model._native.bind(self.errors)
            # The C method itself: one call, no Python frame in between.
            self.pose_and_delta = self._bound.pose_and_delta
        else:
            self._stage = model._early(tuple(self.errors.tolist()))

    def pose_and_delta(self, q):
        """(T, dT) with shape (..., 4, 4) for q of shape (N,) or (M, N)."""
        return self.model._python_pose_and_delta(self.model._joints(q), self._stage)

    def evaluate(self, q) -> EvaluationResult:
        """Nominal pose, dT, corrected pose and error magnitudes (SI)."""
        if self._bound is not None:
            return _native_result(self._bound.evaluate(q))
        return self.model._python_evaluate(self.model._joints(q), self._stage)

    def records(self, q) -> np.ndarray:
        """Return the :class:`PoseRecord` of each configuration (M, N), as (M, 22)."""
        q = self.model._batch(q)
        if self._bound is not None:
            return _records_of(*self._bound.pose_and_delta(q))
        return self.model._rows(q, self._stage, _record_columns, len(PoseRecord._fields))

    def recorder(self) -> Callable[[Sequence[float]], PoseRecord]:
        """Return ``record(q)`` at the bound errors (:meth:`CompiledModel.recorder`)."""
        return self.model.recorder(self.errors)


def _native_result(values) -> EvaluationResult:
    """Return the native evaluate's tuple as an EvaluationResult."""
    # The magnitudes of one configuration come back as NumPy scalars, as the Python path.
    nominal, dT, corrected, rotvec, position, orientation = values
    return EvaluationResult(nominal, dT, corrected, position, orientation, rotvec)


def _records_of(nominal: np.ndarray, dT: np.ndarray) -> np.ndarray:
    """Return the (M, 22) pose records of native poses (M, 4, 4) and their dT."""
    T = nominal[:, :3, :].reshape(-1, 12).T
    D = dT[:, :3, :].reshape(-1, 12).T
    return np.stack(record_values(T, D, ARRAYS), axis=1)


def _matrices(T, D, zero, one) -> list:
    """Return T and dT as flat 4x4s (32 rows)."""
    return list(T) + [zero, zero, zero, one] + list(D) + [zero, zero, zero, zero]


def _finished(T, D, zero, one) -> list:
    """Return :func:`_matrices`, the corrected pose (16), rotation vector, magnitudes."""
    corrected, rotvec, position, orientation = finish_components(T, D, ARRAYS)
    return (_matrices(T, D, zero, one) + list(corrected) + [zero, zero, zero, one]
            + list(rotvec) + [position, orientation])


def _record_columns(T, D, zero, one) -> tuple:
    """Return the 22 PoseRecord columns."""
    return record_values(T, D, ARRAYS)


def evaluate_exact(robot: RobotDescription, q, errors: Optional[np.ndarray] = None
                   ) -> EvaluationResult:
    """Evaluate the reference: exact perturbed forward kinematics, same result type."""
    q = np.asarray(q, dtype=float)
    return finish(exact_pose(robot, q), exact_pose(robot, q, errors),
                  reorthonormalize=False)


def model_names(robot: RobotDescription) -> Tuple[List[str], List[str]]:
    """
    Return the tape's input names, as the symbolic model spells them (theta1, Dd2).

    The same names as :func:`scrpe_ros.symbolic.model.robot_symbols` gives its symbols, spelt
    here without SymPy so that loading a cached model does not import it.
    """
    joints = [f'theta{i}' if j.revolute else f'd{i}'
              for i, j in enumerate(robot.joints, start=1)]
    return joints, ['D' + name for name in robot.layout.names]

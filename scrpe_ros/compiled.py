"""Numeric evaluation of the derived model: the one path for the numbers.

Call convention (every compiled function, written down once):

    T, dT = f(q, errors)

``q``: joint values in SI (rad for revolute, m for prismatic), shape (N,) or (M, N).
``errors``: the 5N error parameters in SI, shape (N, 5), columns
(Dtheta, Dd, Da, Dalpha, Dbeta). ``T`` is the nominal 0T_N and ``dT`` the model's
change of it (first or second order), each the top three rows of the 4x4 matrix,
shape (..., 3, 4). :meth:`CompiledModel.evaluate` adds the corrected pose and the
error magnitudes (:class:`EvaluationResult`).

The functions are printed from the tape of the symbolic expressions (T0N and dT of
:class:`~scrpe_ros.model.ErrorModel` with the robot's lengths substituted), never
written by hand.
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .kinematics import exact_pose
from .robot import RobotDescription
from .tape import compile_functions, python_source

#: Configurations per vectorised chunk: big enough to amortise NumPy's per-call cost,
#: small enough to keep the temporaries in cache.
CHUNK = 16384


@dataclass
class EvaluationResult:
    """One evaluation (arrays carry a leading batch axis when evaluated in batch).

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


def orthonormalize(M: np.ndarray, steps: int = 3) -> np.ndarray:
    """Nearest rotation to near-orthogonal 3x3 matrices (Newton-Schulz polar steps)."""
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


def _prologue(robot: RobotDescription, joint_names, error_names, vector: bool):
    lines = []
    for i, (joint, name) in enumerate(zip(robot.joints, joint_names)):
        offset = joint.theta if joint.revolute else joint.d
        lines.append(f'{name} = q[{i}] + {float(offset)!r}')
    for k, name in enumerate(error_names):
        lines.append(f'{name} = e[{k}]')
    return lines


class CompiledModel:
    """The derived model of one robot, compiled from its tape (see module docstring)."""

    def __init__(self, robot: RobotDescription, order: int, tape: dict,
                 joint_names, error_names):
        self.robot = robot
        self.order = order
        self.tape = tape
        self.joint_names = tuple(joint_names)
        self.error_names = tuple(error_names)
        sources = {
            'scalar': python_source(tape, 'scalar',
                                    _prologue(robot, joint_names, error_names, False)),
            'vector': python_source(tape, 'vector',
                                    _prologue(robot, joint_names, error_names, True),
                                    vector=True)}
        functions = compile_functions(sources)
        self._scalar = functions['scalar']
        self._vector = functions['vector']

    def _errors(self, errors) -> list:
        if errors is None:
            return [0.0] * (5 * self.robot.dof)
        errors = np.asarray(errors, dtype=float)
        if errors.shape != (self.robot.dof, 5):
            raise ValueError(f'errors must have shape ({self.robot.dof}, 5), '
                             f'got {errors.shape}')
        return errors.ravel().tolist()

    def raw(self, q, errors=None):
        """T, dT top rows for one configuration, as two flat 12-tuples (row-major)."""
        out = self._scalar(q, self._errors(errors))
        return out[:12], out[12:]

    def pose_and_delta(self, q, errors=None):
        """(T, dT) with shape (..., 4, 4) for q of shape (N,) or (M, N)."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (self.robot.dof,) or q.ndim > 2:
            raise ValueError(f'joint values must have shape (N,) or (M, N) with '
                             f'N = {self.robot.dof}, got {q.shape}')
        e = self._errors(errors)
        if q.ndim == 1:
            out = np.array(self._scalar(q.tolist(), e))
            return homogeneous(out[:12].reshape(3, 4), 1.0), homogeneous(
                out[12:].reshape(3, 4), 0.0)
        T = np.empty((q.shape[0], 24))
        for start in range(0, q.shape[0], CHUNK):
            block = np.ascontiguousarray(q[start:start + CHUNK].T)
            for k, column in enumerate(self._vector(block, e)):
                T[start:start + CHUNK, k] = column
        return (homogeneous(T[:, :12].reshape(-1, 3, 4), 1.0),
                homogeneous(T[:, 12:].reshape(-1, 3, 4), 0.0))

    def evaluate(self, q, errors=None) -> EvaluationResult:
        """Nominal pose, dT, corrected pose and error magnitudes (SI)."""
        nominal, delta = self.pose_and_delta(q, errors)
        return finish(nominal, nominal + delta)


def evaluate_exact(robot: RobotDescription, q, errors: Optional[np.ndarray] = None
                   ) -> EvaluationResult:
    """The reference: exact perturbed forward kinematics, same result type."""
    q = np.asarray(q, dtype=float)
    return finish(exact_pose(robot, q), exact_pose(robot, q, errors),
                  reorthonormalize=False)


def compile_model(model, simplify_outputs: bool = False) -> CompiledModel:
    """Compile an :class:`~scrpe_ros.model.ErrorModel` (lengths -> SI numbers)."""
    from .tape import make_tape
    subs = model.numeric_subs()
    outputs = [model.T0N[r, c].subs(subs) for r in range(3) for c in range(4)]
    outputs += [model.dT[r, c].subs(subs) for r in range(3) for c in range(4)]
    joint_names = [s.name for s in model.joint_symbols]
    error_names = [s.name for s in model.flat_errors]
    tape = make_tape(outputs, joint_names + error_names)
    return CompiledModel(model.robot, model.order, tape, joint_names, error_names)

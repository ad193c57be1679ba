"""
Identification of the 5N error parameters from measured end-effector poses.

Iterated least squares (Gauss-Newton with step halving) on the derived model: at each
step the model pose 0T_N + dT and its Jacobian with respect to the errors
(:mod:`scrpe_ros.jacobians`) are evaluated at the current estimate, so the
second-order model (whose Jacobian depends on the errors) is re-linearised every
step; iteration stops when the weighted residual stops falling.

Identifiability rule (stated once, reported with every result): the Jacobian over the
measured set at the initial estimate, rows weighted as in the fit, columns scaled to
unit norm, is factorised by QR with column pivoting (Businger-Golub); a parameter
whose pivot |R_kk| falls below ``tolerance * |R_11|`` (default 1e-6), or whose
column is zero, cannot be told apart from the parameters pivoted before it and is
kept at zero. Parameters pinned with ``fixed`` are left out before the factorisation.

Residual rows per measurement: the position difference (m) and, when orientations
were measured, the rotation vector of R_measured R_model^T (rad) times
``orientation_weight`` (m per rad; default the robot's reach,
:attr:`~scrpe_ros.robot.RobotDescription.reach`), so a radian weighs as much as a
displacement at the end of the arm.

The 5N link errors are identified; the base and tool errors (the error Jacobian's
last 12 columns) are held at zero here.
"""

import csv
from dataclasses import dataclass, field
import math
from typing import Dict, List, Optional, Sequence

import numpy as np

from .compiled import CompiledModel
from .jacobians import CompiledJacobian, parameter_index, parameter_names, \
    pose_jacobian
from .robot import ERROR_KEYS, RobotDescription
from .rotations import orthonormalize, quaternion_to_rotation, rotation_log

#: Error models: hayati5 (all five per link), dh4 (classic DH, beta pinned to 0).
MODELS = ('hayati5', 'dh4')
DEFAULT_TOLERANCE = 1e-6
POSITION_COLUMNS = ('x', 'y', 'z')
QUATERNION_COLUMNS = ('qx', 'qy', 'qz', 'qw')


@dataclass
class Measurements:
    """
    Measured configurations and poses, SI.

    ``q`` (M, N); ``position`` (M, 3); ``rotation`` (M, 3, 3) or None (position only).
    """

    q: np.ndarray
    position: np.ndarray
    rotation: Optional[np.ndarray] = None

    @property
    def count(self) -> int:
        return self.q.shape[0]

    @property
    def rows_per_measurement(self) -> int:
        return 3 if self.rotation is None else 6


def _header(path: str, header: List[str], robot: RobotDescription) -> List[int]:
    """Validate the header; return the column of each joint, in joint order."""
    n = robot.dof
    names = [h.strip() for h in header]
    if len(names) not in (n + 3, n + 7):
        raise ValueError(f'{path}: header has {len(names)} columns; expected {n} joint '
                         f'values, x, y, z ({n + 3}) and optionally qx, qy, qz, qw '
                         f'({n + 7})')
    joints = names[:n]
    for spelling in (list(robot.joint_names), [f'q{i}' for i in range(1, n + 1)]):
        if sorted(joints) == sorted(spelling):
            order = [joints.index(name) for name in spelling]
            break
    else:
        raise ValueError(f'{path}: the first {n} columns must be the joint names '
                         f'{" ".join(robot.joint_names)} or q1..q{n} (any order), '
                         f'got {" ".join(joints)}')
    expected = list(POSITION_COLUMNS) + (list(QUATERNION_COLUMNS)
                                         if len(names) == n + 7 else [])
    if names[n:] != expected:
        raise ValueError(f'{path}: columns after the joints must be '
                         f'{" ".join(expected)}, got {" ".join(names[n:])}')
    return order


def read_measurements(path: str, robot: RobotDescription) -> Measurements:
    """Read a measurement CSV (robot file units; see the module docstring of identify)."""
    try:
        with open(path, newline='', encoding='utf-8-sig') as stream:
            rows = [row for row in csv.reader(stream) if row and any(c.strip() for c in row)]
    except FileNotFoundError:
        raise ValueError(f'{path}: no such measurement file') from None
    except UnicodeDecodeError:
        raise ValueError(f'{path}: not a text (CSV) file') from None
    if not rows:
        raise ValueError(f'{path}: empty; expected a header row and one row per '
                         'measured configuration')
    order = _header(path, rows[0], robot)
    width = len(rows[0])
    values = np.empty((len(rows) - 1, width))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != width:
            raise ValueError(f'{path}: line {r}: {len(row)} columns, the header has '
                             f'{width}')
        for c, text in enumerate(row):
            try:
                value = float(text)
            except ValueError:
                raise ValueError(f'{path}: line {r}, column {rows[0][c].strip()}: '
                                 f'{text.strip()!r} is not a number') from None
            if not math.isfinite(value):
                raise ValueError(f'{path}: line {r}, column {rows[0][c].strip()}: '
                                 f'{text.strip()!r} is not finite')
            values[r - 2, c] = value
    if values.shape[0] == 0:
        raise ValueError(f'{path}: no measurements after the header')
    n = robot.dof
    q = robot.joints_to_si(values[:, order])
    position = values[:, n:n + 3] * robot.length_scale
    rotation = None
    if width == n + 7:
        quaternion = values[:, n + 3:]
        norms = np.linalg.norm(quaternion, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-3)
        if bad.size:
            raise ValueError(f'{path}: line {bad[0] + 2}: quaternion qx qy qz qw has '
                             f'norm {norms[bad[0]]:.6g}, expected 1')
        rotation = quaternion_to_rotation(quaternion / norms[:, None])
    return Measurements(q=q, position=position, rotation=rotation)


def pivoted_qr(A: np.ndarray):
    """
    QR with column pivoting (Businger-Golub): the largest remaining column first.

    Returns (order, diagonal, R): the column order, |R_kk| in that order (zero-padded
    to the number of columns) and R of the columns in ``order``.
    """
    A = np.asarray(A, dtype=float)
    work = A.copy()
    remaining = list(range(A.shape[1]))
    order = []
    for _ in range(min(A.shape)):
        norms = np.linalg.norm(work[:, remaining], axis=0)
        best = int(np.argmax(norms))
        if norms[best] == 0:
            break
        j = remaining.pop(best)
        order.append(j)
        q = work[:, j] / norms[best]
        for _ in range(2):
            work[:, remaining] -= np.outer(q, q @ work[:, remaining])
    order += remaining
    R = np.linalg.qr(A[:, order], mode='r')
    diagonal = np.zeros(A.shape[1])
    diagonal[:min(R.shape)] = np.abs(np.diag(R))
    return order, diagonal, R


@dataclass
class Identifiability:
    """Which parameters the measured set determines (see the module docstring)."""

    free: List[int]
    rank: int
    condition_number: float
    tolerance: float
    pinned: List[int]
    unidentifiable: List[dict]


def analyse(J: np.ndarray, names: Sequence[str], pinned: Sequence[int],
            tolerance: float = DEFAULT_TOLERANCE) -> Identifiability:
    """Apply the identifiability rule to the weighted Jacobian J (rows, 5N)."""
    candidates = [k for k in range(J.shape[1]) if k not in set(pinned)]
    norms = np.linalg.norm(J[:, candidates], axis=0)
    scale = norms.max() if norms.size and norms.max() > 0 else 1.0
    unidentifiable = [{'parameter': names[k], 'reason': 'no effect on the measured pose'}
                      for k, nrm in zip(candidates, norms) if nrm <= 1e-12 * scale]
    active = [k for k, nrm in zip(candidates, norms) if nrm > 1e-12 * scale]
    free: List[int] = []
    if active:
        scaled = J[:, active] / np.linalg.norm(J[:, active], axis=0)
        order, diagonal, R = pivoted_qr(scaled)
        rank = int(np.sum(diagonal > tolerance * diagonal[0]))
        free = sorted(active[i] for i in order[:rank])
        for pos in range(rank, len(order)):
            k = active[order[pos]]
            # The dropped column in terms of the kept ones: R11^-1 R12.
            coefficients = np.linalg.lstsq(R[:rank, :rank], R[:rank, pos], rcond=None)[0]
            terms = sorted(((c, names[active[order[i]]]) for i, c in enumerate(coefficients)
                            if abs(c) > 0.05), key=lambda t: -abs(t[0]))[:4]
            combo = ' '.join(f'{c:+.3g}*{n}' for c, n in terms) or '0'
            unidentifiable.append({
                'parameter': names[k],
                'reason': 'cannot be told apart from the parameters before it '
                          f'(pivot {diagonal[pos] / diagonal[0]:.2e} of the first; '
                          f'scaled column ~ {combo})'})
        singular = np.linalg.svd(J[:, free] / np.linalg.norm(J[:, free], axis=0),
                                 compute_uv=False)
        condition = float(singular[0] / singular[-1])
    else:
        rank, condition = 0, float('inf')
    unidentifiable.sort(key=lambda item: names.index(item['parameter']))
    return Identifiability(free=free, rank=rank, condition_number=condition,
                           tolerance=tolerance, pinned=sorted(pinned),
                           unidentifiable=unidentifiable)


@dataclass
class IdentificationResult:
    """
    Identified errors (SI, (N, 5)) with their statistics.

    ``std`` (N, 5) is NaN for parameters kept at zero; ``residual_before`` /
    ``residual_after`` are per-measurement (position m, orientation rad) norms, (M, 2).
    """

    model: str
    errors: np.ndarray
    std: np.ndarray
    identifiability: Identifiability
    residual_before: np.ndarray
    residual_after: np.ndarray
    iterations: int
    converged: bool
    orientation_weight: float
    history: List[float] = field(default_factory=list)

    @staticmethod
    def rms(residual: np.ndarray) -> Dict[str, float]:
        """RMS over measurements of the position and orientation residual norms."""
        values = np.sqrt(np.mean(residual ** 2, axis=0))
        return {'position': float(values[0]), 'orientation': float(values[1])}


class Identifier:
    """Fits errors to measurements with one compiled model and its error Jacobian."""

    def __init__(self, compiled: CompiledModel, jacobian: CompiledJacobian,
                 data: Measurements, orientation_weight: Optional[float] = None):
        if jacobian.wrt != 'errors' or jacobian.order != compiled.order:
            raise ValueError('identification needs the error Jacobian of the same model')
        self.robot = compiled.robot
        self.compiled = compiled
        self.jacobian = jacobian
        self.data = data
        self.weight = self.robot.reach if orientation_weight is None \
            else float(orientation_weight)

    def _pose(self, errors):
        T, dT = self.compiled.pose_and_delta(self.data.q, errors)
        return T + dT

    def residual(self, errors) -> np.ndarray:
        """Measured minus model, weighted rows, shape (M, 3 or 6)."""
        pose = self._pose(errors)
        r = self.data.position - pose[:, :3, 3]
        if self.data.rotation is None:
            return r
        R = orthonormalize(pose[:, :3, :3])
        rotvec = rotation_log(self.data.rotation @ np.swapaxes(R, -1, -2))
        return np.hstack([r, self.weight * rotvec])

    def residual_norms(self, errors) -> np.ndarray:
        """Per measurement (position m, orientation rad) residual norms, (M, 2)."""
        r = self.residual(errors)
        rot = np.linalg.norm(r[:, 3:], axis=1) / self.weight if r.shape[1] == 6 \
            else np.zeros(r.shape[0])
        return np.stack([np.linalg.norm(r[:, :3], axis=1), rot], axis=1)

    def jacobian_matrix(self, errors) -> np.ndarray:
        """d(model rows)/d(link errors), weighted like the residual, (M * rows, 5N)."""
        pose = self._pose(errors)
        J = pose_jacobian(pose, self.jacobian.derivatives(self.data.q, errors)
                          [..., :5 * self.robot.dof])
        if self.data.rotation is None:
            J = J[:, :3, :]
        else:
            J = J.copy()
            J[:, 3:, :] *= self.weight
        return J.reshape(-1, J.shape[-1])

    def identifiable_count(self, pinned: Sequence[int], tolerance: float) -> int:
        """
        Parameters the robot's structure lets a rich measurement set identify.

        The identifiability rule applied to 10 x 5N random configurations measured
        like the data (position only, or position and orientation).
        """
        q = self.robot.sample_configurations(50 * self.robot.dof, seed=0)
        rich = Measurements(q=q, position=np.zeros((q.shape[0], 3)),
                            rotation=None if self.data.rotation is None
                            else np.tile(np.eye(3), (q.shape[0], 1, 1)))
        J = Identifier(self.compiled, self.jacobian, rich, self.weight).jacobian_matrix(
            np.zeros((self.robot.dof, 5)))
        return analyse(J, parameter_names(self.robot)[:5 * self.robot.dof], pinned,
                       tolerance).rank

    def fit(self, model: str = 'hayati5', fixed: Sequence[str] = (),
            tolerance: float = DEFAULT_TOLERANCE, max_iterations: int = 30
            ) -> IdentificationResult:
        """Identify the errors with ``model`` (see MODELS), ``fixed`` pinned at zero."""
        if model not in MODELS:
            raise ValueError(f'unknown error model {model!r} (expected '
                             f'{" or ".join(MODELS)})')
        names = parameter_names(self.robot)[:5 * self.robot.dof]
        pinned = {parameter_index(name, self.robot) for name in fixed}
        if any(k >= len(names) for k in pinned):
            raise ValueError('--fix: base and tool errors are not identified here '
                             '(only the 5N link errors)')
        if model == 'dh4':
            pinned |= {i * 5 + ERROR_KEYS.index('beta') for i in range(self.robot.dof)}
        x = np.zeros(5 * self.robot.dof)
        J = self.jacobian_matrix(x.reshape(-1, 5))
        ident = analyse(J, names, sorted(pinned), tolerance)
        free = ident.free
        equations = J.shape[0]
        needed = self.identifiable_count(sorted(pinned), tolerance)
        if equations < needed:
            rows = self.data.rows_per_measurement
            raise ValueError(f'{self.data.count} measurements give {equations} equations, '
                             f'fewer than the {needed} identifiable parameters: measure '
                             f'at least {-(-needed // rows)} configurations')
        before = self.residual_norms(x.reshape(-1, 5))
        cost = float(np.sum(self.residual(x.reshape(-1, 5)) ** 2))
        history = [cost]
        converged = False
        iterations = 0
        for iterations in range(1, max_iterations + 1):
            errors = x.reshape(-1, 5)
            Jf = self.jacobian_matrix(errors)[:, free]
            scale = np.linalg.norm(Jf, axis=0)
            scale[scale == 0] = 1.0
            step = np.linalg.lstsq(Jf / scale, self.residual(errors).ravel(),
                                   rcond=None)[0] / scale
            for _ in range(20):
                trial = x.copy()
                trial[free] += step
                trial_cost = float(np.sum(self.residual(trial.reshape(-1, 5)) ** 2))
                if trial_cost <= cost:
                    break
                step = step / 2
            else:
                converged = True
                break
            x = trial
            falling = cost - trial_cost > 1e-10 * cost
            cost = trial_cost
            history.append(cost)
            if not falling:
                converged = True
                break
        errors = x.reshape(-1, 5)
        std = np.full(5 * self.robot.dof, np.nan)
        dof_left = equations - len(free)
        if free and dof_left > 0:
            Jf = self.jacobian_matrix(errors)[:, free]
            variance = cost / dof_left
            scale = np.linalg.norm(Jf, axis=0)
            covariance = np.linalg.inv((Jf / scale).T @ (Jf / scale)) / np.outer(scale,
                                                                                 scale)
            std[free] = np.sqrt(np.maximum(np.diag(covariance) * variance, 0.0))
        return IdentificationResult(
            model=model, errors=errors.copy(), std=std.reshape(-1, 5),
            identifiability=ident, residual_before=before,
            residual_after=self.residual_norms(errors), iterations=iterations,
            converged=converged, orientation_weight=self.weight, history=history)


def report_document(robot: RobotDescription, result: IdentificationResult,
                    data: Measurements, order: int,
                    others: Sequence[IdentificationResult] = ()) -> dict:
    """Build the identify --report JSON object (values in robot file units)."""
    names = parameter_names(robot)[:5 * robot.dof]
    scales = robot.error_scales().ravel()
    ident = result.identifiability
    units = {'length': robot.length_unit, 'angle': robot.angle_unit}

    def rms(residual):
        values = IdentificationResult.rms(residual)
        return {'position': values['position'] / robot.length_scale,
                'orientation': values['orientation'] / robot.angle_scale}

    def summary(res):
        return {'model': res.model, 'identified': res.identifiability.rank,
                'residual_rms': rms(res.residual_after)}

    doc = {
        'robot': robot.name, 'model': result.model, 'order': order, 'units': units,
        'measurements': data.count, 'orientation_measured': data.rotation is not None,
        'equations': data.count * data.rows_per_measurement,
        'orientation_weight_per_rad': result.orientation_weight / robot.length_scale,
        'identifiability': {
            'rule': 'QR with column pivoting of the column-scaled, row-weighted '
                    'Jacobian at the initial estimate (zero errors); parameters whose '
                    f'pivot is below {ident.tolerance:g} times the first are kept at '
                    'zero',
            'tolerance': ident.tolerance, 'rank': ident.rank,
            'parameters': len(names),
            'condition_number': (ident.condition_number
                                 if math.isfinite(ident.condition_number) else None),
            'fixed': [names[k] for k in ident.pinned],
            'unidentifiable': ident.unidentifiable},
        'parameters': [
            {'name': name, 'value': float(result.errors.ravel()[k] / scales[k]),
             'std': (None if math.isnan(result.std.ravel()[k])
                     else float(result.std.ravel()[k] / scales[k])),
             'identified': k in ident.free}
            for k, name in enumerate(names)],
        'residual_rms': {'before': rms(result.residual_before),
                         'after': rms(result.residual_after)},
        'iterations': result.iterations, 'converged': result.converged}
    if others:
        models = [summary(result)] + [summary(o) for o in others]
        best = min(models, key=lambda m: m['residual_rms']['position'])
        worst = max(models, key=lambda m: m['residual_rms']['position'])
        best_rms = best['residual_rms']['position']
        doc['comparison'] = {
            'models': models, 'better': best['model'],
            'position_rms_ratio': (worst['residual_rms']['position'] / best_rms
                                   if best_rms > 0 else None)}
    return doc

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The load term of ``scrpe identify --gravity-load``: k_i beside the geometric errors.

After the geometric fit, its free parameters (the link errors it identified, the base
and tool corrections it estimated) and one k per chosen joint are fitted together by
Gauss-Newton on the same measurement model, the errors of each row being its loaded
errors (joint i's Dtheta, or Dd for a prismatic joint, plus k_i tau_i(q),
:mod:`scrpe_ros.model.gravity`). k_i's Jacobian column is the Dtheta_i (Dd_i) column
times tau_i(q) of the row.

The prior: k is bounded by the small-error bound, k_i |tau_i| within the angle bound
(the length bound for a prismatic joint) over the data: one prior row per k,
sigma k_i / b_i with b_i = bound / max |tau_i| and sigma the robust deviation of the
residual components at the current step, as a Gaussian prior of deviation b_i would
add.

The joints a k goes to, when none are named (:func:`chosen_fit`, the rule): a joint
whose gravity torque over the fitted rows varies, standard deviation at least
:data:`MIN_TORQUE_SPREAD` of its RMS (a torque that barely varies acts as a joint
offset, which the geometric errors already hold), whose k column keeps at least
:data:`MIN_NEW_DIRECTION` of its norm outside the span of the geometric columns (what
the data can tell apart from the geometric errors), and for which a k of
:data:`EMPIRICAL_LOAD_FACTOR` times the most compliant real drive
(:data:`DRIVE_COMPLIANCE`) would move the rows, beyond what the geometric errors
absorb, by at least the residual deviation (RMS per residual component) of the fit with
all the joints that pass the first two tests (:func:`chosen_fit`). A load term is
empirical (it absorbs gravity-correlated errors beside the drives' compliance: on real
arms wrist terms of 10-45x a drive's compliance predict new postures better); a joint
that would need a k beyond that factor to reach the residual is one whose torque is
too small to be the cause (a hand's centre of mass a few mm off the wrist's roll axis)
and only overfits.

The final fit is least squares (the geometric fit's robust loss was for the rows the
missing term left as outliers); outliers are then the rows beyond the same threshold
(:data:`~scrpe_ros.calibration.residual_statistics.OUTLIER_QUANTILE` x sigma).

Each k is reported with its standard deviation (from the covariance of the whole fit,
prior included), its largest correlation with a geometric parameter, and a line when
it is far outside what real drives have (:data:`DRIVE_COMPLIANCE`): then it is an
empirical load term (it absorbs gravity-correlated errors), not a stiffness.
"""

from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

from .measurement_model import MeasurementModel
from .residual_statistics import OUTLIER_QUANTILE, robust_sigma
from ..evaluation.loaded import with_load
from ..model.error_layout import ErrorValues, MAX_ERROR_ANGLE, MAX_ERROR_LENGTH
from ..model.gravity import gravity_torques
from ..model.rotations import frame_transforms

#: A joint's torque varies enough when its standard deviation over the rows is this
#: fraction of its RMS (:func:`chosen_fit`).
MIN_TORQUE_SPREAD = 0.2
#: ... and its k column keeps this fraction of its norm beyond the geometric columns.
MIN_NEW_DIRECTION = 0.05
#: Compliance of real drives: (revolute rad/N m, prismatic m/N) ranges; beyond (or a
#: negative k) is reported as far outside them. A harmonic drive's stiffness is
#: 1e3..1e6 N m/rad.
DRIVE_COMPLIANCE = {True: (0.0, 1e-3), False: (0.0, 1e-5)}
#: The rule's ceiling on an empirical load term, in units of the most compliant real
#: drive: a joint is chosen when a k this many times :data:`DRIVE_COMPLIANCE` would
#: move the rows by the residual deviation (:func:`chosen_fit`).
EMPIRICAL_LOAD_FACTOR = 100.0
#: Gauss-Newton steps at most, and the change of the residual (relative to it) at
#: which they stop.
MAX_STEPS = 30
STEP_TOLERANCE = 1e-8


@dataclass
class LoadFit:
    """The fit with the load term: errors, base, tool, k with their statistics (SI)."""

    joints: List[str]
    gravity_load: dict
    std: dict
    correlation: dict  # JOINT -> (largest |correlation|, geometric parameter name)
    errors: np.ndarray
    base: np.ndarray
    tool: np.ndarray
    residual_after: np.ndarray
    holdout_after: np.ndarray
    steps: int
    converged: bool
    sigma: float = 0.0
    threshold: float = 0.0
    #: Standard deviations of the geometric parameters in this fit (5N + 12, NaN where
    #: not fitted), in the error vector's order.
    geometric_std: Optional[np.ndarray] = None
    outliers: List[tuple] = field(default_factory=list)
    rule: str = ''
    notes: List[str] = field(default_factory=list)


def negligible_torques(robot, tau: np.ndarray) -> np.ndarray:
    """Tell, per joint, whether its torque over the rows is nothing (rounding only)."""
    masses = sum(j.inertial.mass for j in robot.joints if j.inertial is not None)
    masses += robot.payload.mass if robot.payload is not None else 0.0
    scale = masses * np.linalg.norm(robot.gravity) * max(robot.reach, 1.0)
    return np.abs(tau).max(axis=0) <= 1e-9 * scale


def _joint_column(robot, index: int) -> int:
    """Column of joint ``index``'s Dtheta (Dd when prismatic) in the error vector."""
    key = 'theta' if robot.joints[index].revolute else 'd'
    return robot.layout.index(f'{key}{index + 1}')


def _bounds(robot, tau: np.ndarray) -> np.ndarray:
    """Prior deviation of each joint's k: the small-error bound over max |tau|."""
    bound = np.array([MAX_ERROR_ANGLE if j.revolute else MAX_ERROR_LENGTH
                      for j in robot.joints])
    largest = np.abs(tau).max(axis=0)
    return np.where(largest > 0, bound / np.where(largest > 0, largest, 1.0), 0.0)


def loaded_model(base_model: MeasurementModel, data, gravity_load: dict, base, tool):
    """Return the measurement model of ``data`` at the loaded errors of ``gravity_load``."""
    return MeasurementModel(with_load(base_model.compiled, gravity_load),
                            with_load(base_model.jacobian, gravity_load), data,
                            base_model.weight, base, tool)


def _k_columns(J: np.ndarray, tau: np.ndarray, columns: Sequence[int],
               rows: int) -> np.ndarray:
    """Return k's Jacobian columns: the Dtheta (Dd) column times tau of the row."""
    return np.column_stack([J[:, c] * np.repeat(tau[:, i], rows)
                            for i, c in columns]) if len(columns) else np.zeros((J.shape[0], 0))


def drive_effects(model: MeasurementModel, data, free: Sequence[int], errors, base,
                  tool) -> dict:
    """
    Return {JOINT: effect} of the joints whose torque varies and tells apart (the rule).

    ``effect``: the RMS per residual component by which the most compliant real drive
    would move the rows beyond what the geometric errors absorb (m).
    """
    robot = model.robot
    tau = gravity_torques(robot, data.q)
    J = model.rows_jacobian(data, errors, base, tool)
    geometric = J[:, list(free)]
    out = {}
    nothing = negligible_torques(robot, tau)
    for i, name in enumerate(robot.joint_names):
        rms = np.sqrt(np.mean(tau[:, i] ** 2))
        if nothing[i] or np.std(tau[:, i]) < MIN_TORQUE_SPREAD * rms:
            continue
        column = _k_columns(J, tau, [(i, _joint_column(robot, i))],
                            data.rows_per_measurement)[:, 0]
        norm = np.linalg.norm(column)
        if not norm > 0:
            continue
        beyond = column - geometric @ np.linalg.lstsq(geometric, column, rcond=None)[0] \
            if geometric.shape[1] else column
        if np.linalg.norm(beyond) >= MIN_NEW_DIRECTION * norm:
            out[name] = float(np.linalg.norm(beyond) / np.sqrt(beyond.size)
                              * DRIVE_COMPLIANCE[robot.joints[i].revolute][1])
    return out


def chosen_fit(model: MeasurementModel, result, holdout_data=None):
    """
    Return (the joints the rule chooses, their LoadFit or None).

    The candidates (torque that varies and tells apart) are fitted together; those whose
    real-drive effect times :data:`EMPIRICAL_LOAD_FACTOR` reaches that fit's residual
    deviation are kept (and fitted again when some are dropped).
    """
    layout = model.robot.layout
    std = ErrorValues.from_links(layout, result.std, result.frame_std[:6],
                                 result.frame_std[6:]).vector
    effects = drive_effects(model, model.data.subset(result.rows),
                            np.flatnonzero(np.isfinite(std)),
                            ErrorValues.from_links(layout, result.errors).vector,
                            result.base, result.tool)
    if not effects:
        return [], None
    trial = fit_load(model, result, list(effects), holdout_data)
    joints = [name for name, effect in effects.items()
              if EMPIRICAL_LOAD_FACTOR * effect >= trial.sigma]
    if joints == list(effects) or not joints:
        return joints, trial if joints else None
    return joints, fit_load(model, result, joints, holdout_data)


def fit_load(model: MeasurementModel, result, joints: Sequence[str],
             holdout_data=None) -> LoadFit:
    """
    Fit k of ``joints`` with the free parameters of the geometric ``result``.

    ``model``: the identifier's measurement model (all the data); the fitted rows and
    the held-out ones are ``result``'s.
    """
    robot = model.robot
    layout = robot.layout
    data = model.data.subset(result.rows)
    std = ErrorValues.from_links(layout, result.std, result.frame_std[:6],
                                 result.frame_std[6:]).vector
    free = [int(c) for c in np.flatnonzero(np.isfinite(std))]
    tau = gravity_torques(robot, data.q)
    index = [robot.joint_names.index(name) for name in joints]
    nothing = [robot.joint_names[i] for i in index if negligible_torques(robot, tau)[i]]
    if nothing:
        raise ValueError(f'--gravity-load: {nothing[0]} has no gravity torque over the '
                         'fitted rows (its axis stays along gravity, or nothing it '
                         'carries has mass): no k to fit')
    columns = [(i, _joint_column(robot, i)) for i in index]
    prior = _bounds(robot, tau)[index]
    errors = ErrorValues.from_links(layout, result.errors).vector
    base, tool = np.array(result.base), np.array(result.tool)
    k = np.zeros(len(index))
    rows = data.rows_per_measurement
    converged, steps = False, 0
    for steps in range(1, MAX_STEPS + 1):
        load = dict(zip(joints, k))
        fit = loaded_model(model, data, load, base, tool)
        r = fit.residual(errors).ravel()
        # The noise as the residual shows it now (the geometric fit's is the load's too).
        sigma = max(robust_sigma(r), 1e-15)
        J = fit.rows_jacobian(data, errors, base, tool)
        A = np.hstack([J[:, free], _k_columns(J, tau, columns, rows)])
        P = np.zeros((len(k), A.shape[1]))
        P[:, len(free):] = np.diag(sigma / prior)
        A = np.vstack([A, P])
        b = np.concatenate([r, -sigma * k / prior])
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        step = np.linalg.lstsq(A / scale, b, rcond=None)[0] / scale
        full = np.zeros(layout.size)
        full[free] = step[:len(free)]
        moved = ErrorValues.from_vector(layout, full)
        errors = errors + ErrorValues.from_links(layout, moved.links).vector
        base, tool = base @ frame_transforms(moved.base), tool @ frame_transforms(moved.tool)
        k = k + step[len(free):]
        if np.linalg.norm(A @ step) <= STEP_TOLERANCE * np.linalg.norm(b):
            converged = True
            break
    load = dict(zip(joints, (float(v) for v in k)))
    fit = loaded_model(model, data, load, base, tool)
    sigma = max(robust_sigma(fit.residual(errors)), 1e-15)
    A[len(r):, len(free):] = np.diag(sigma / prior)
    deviation, correlation = _statistics(A, sigma, [layout.names[c] for c in free], joints)
    held, held_rows = None, np.zeros((0, rows))
    if holdout_data is not None and holdout_data.count:
        held_rows = fit.rows_residual(holdout_data, errors, base, tool)
        held = fit.norms(held_rows)
    links = ErrorValues.from_vector(layout, errors).links.copy()
    fitted_rows = fit.residual(errors)
    threshold = OUTLIER_QUANTILE[rows] * sigma
    after = fit.norms(fitted_rows)
    outliers = sorted(_beyond(result.rows, fitted_rows, after, threshold, False)
                      + _beyond(result.holdout, held_rows, held, threshold, True))
    geometric_std = np.full(layout.size, np.nan)
    geometric_std[free] = deviation[:len(free)]
    return LoadFit(joints=list(joints), gravity_load=load, geometric_std=geometric_std,
                   std={name: float(deviation[len(free) + n]) for n, name in
                        enumerate(joints)},
                   correlation=correlation, errors=links, base=base, tool=tool,
                   residual_after=after,
                   holdout_after=np.zeros((0, 2)) if held is None else held,
                   steps=steps, converged=converged, sigma=sigma, threshold=threshold,
                   outliers=outliers)


def _beyond(data_rows, r, norms, threshold: float, held: bool) -> list:
    """Return (data row, position, orientation, held) of the rows of ``r`` beyond ``threshold``."""
    return [(int(data_rows[i]), *norms[i], held)
            for i in np.flatnonzero(np.linalg.norm(r, axis=1) > threshold)]


def _statistics(A: np.ndarray, sigma: float, names: List[str], joints) -> tuple:
    """
    Return (standard deviation of every column, {JOINT: (|correlation|, parameter)}).

    ``A``: the fit's matrix (geometric columns ``names``, then one k column per joint,
    prior rows included), ``sigma`` the residual's deviation.
    """
    covariance = sigma ** 2 * np.linalg.pinv(A.T @ A)
    deviation = np.sqrt(np.abs(np.diag(covariance)))
    correlation = {}
    free = len(names)
    for n, name in enumerate(joints):
        if not free:
            correlation[name] = (0.0, '')
            continue
        at = free + n
        row = covariance[at, :free] / (deviation[at] * deviation[:free] + 1e-300)
        best = int(np.argmax(np.abs(row)))
        correlation[name] = (float(abs(row[best])), names[best])
    return deviation, correlation


def drive_notes(robot, fit: LoadFit) -> List[str]:
    """One line per k far outside real drives' compliance (:data:`DRIVE_COMPLIANCE`)."""
    out = []
    for name, k in fit.gravity_load.items():
        revolute = robot.joints[robot.joint_names.index(name)].revolute
        low, high = DRIVE_COMPLIANCE[revolute]
        unit = 'rad/N m' if revolute else 'm/N'
        if k < low - 3 * fit.std[name] or k > high:
            why = 'negative (gravity would lift the arm)' if k < low else \
                f'{k / high:.3g}x the most compliant real drive ({high:g} {unit})'
            out.append(f'{name}: k = {k:.3g} {unit} is far outside real drives ({why}): '
                       'read it as an empirical load term (it absorbs '
                       'gravity-correlated errors), not a stiffness')
    return out


def load_summary(robot, fit: LoadFit) -> List[str]:
    """Return the lines ``scrpe identify`` prints for the load term."""
    lines = []
    for name, k in fit.gravity_load.items():
        revolute = robot.joints[robot.joint_names.index(name)].revolute
        unit = 'rad/N m' if revolute else 'm/N'
        corr, other = fit.correlation[name]
        lines.append(f'  gravity_load {name}: k = {k:.4g} +- {fit.std[name]:.2g} {unit}'
                     + (f' (largest correlation {corr:.2f}, with {other})' if other else ''))
    return lines + drive_notes(robot, fit)


def load_entry(robot, fit: LoadFit, rule: Optional[str]) -> dict:
    """Return the report's ``gravity_load`` object (SI)."""
    return {'joints': fit.joints, 'rule': rule or 'named',
            'k': fit.gravity_load, 'std': fit.std,
            'correlation': {name: {'largest': c, 'with': other}
                            for name, (c, other) in fit.correlation.items()},
            'units': {name: 'rad/N m' if robot.joints[robot.joint_names.index(name)]
                      .revolute else 'm/N' for name in fit.joints},
            'steps': fit.steps, 'converged': fit.converged,
            'far_outside_real_drives': drive_notes(robot, fit)}

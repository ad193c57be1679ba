# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Identification of the error parameters (and the cell's base and tool) from measurements.

The measured pose of row i is modelled as

    W_i = B . P(q_i, errors) . T,

P = base . 0T_N . tool + dT the derived model of the robot file
(:mod:`scrpe_ros.evaluation.compiled`,
at the chosen order), B the measurement frame -> robot file's base and T the tool
correction (robot file's tool -> measured point or frame), identity at the start.
B and T are large transforms: they are estimated by re-linearising, i.e. small
corrections (x, y, z, rx, ry, rz: B <- B . D, T <- T . D with D = Trans(x, y, z)
Rz(rz) Ry(ry) Rx(rx), the frame errors of :mod:`scrpe_ros.model.description`) are fitted with the
link errors, folded into B and T, and fitted again from zero until they vanish; the
robot file's base and tool become B . base and tool . T. ``--estimate-base`` starts B
from a rigid registration (Kabsch) of the nominal model's points to the measured ones.
When B or T is estimated, they are first fitted with the links as drawn: that nominal
robot registered to the data is "before", and the start of the full fit. Rows measured
in a frame the tool carries (a camera on the flange seeing a fixed target,
``measured_in`` ``tool``) are modelled as inverse(P T) . G, G the target in B's place
(:mod:`scrpe_ros.calibration.measurement_frames`); the rest is the same.

Solver: :func:`scrpe_ros.calibration.least_squares.solve` (scipy.optimize.least_squares'
trust-region reflective method, the variant of Levenberg-Marquardt that takes robust
losses; steps scaled by the Jacobian's column norms), on the analytic Jacobian of the
derived model (:mod:`scrpe_ros.evaluation.jacobians`), re-evaluated at every step, so the
second-order model is re-linearised too. The loss ``auto`` (the default) is least
squares, refitted with huber only when the outlier test below finds outliers among the
fitted rows; ``huber`` and ``cauchy`` work on each residual component scaled by
``k * sigma``, sigma = 1.4826 x the median absolute deviation of the residual
components of the previous pass (k = 1.345 for huber, 2.385 for cauchy); the first
pass is linear. A row is an *outlier* when the norm of its (weighted) residual
exceeds the 99.9 % quantile of that norm under Gaussian noise of deviation sigma
(4.03 sigma for positions, 4.74 sigma with orientations; for a held-out row, a
prediction, sigma sqrt(1 + h) with h its leverage, the mean variance the parameters'
uncertainty adds to its components): reported, down-weighted by the loss, never
dropped.

The identifiability rule (which parameters the rows can tell apart, reported with every
result) and the support rule (which fitted link errors the data do not pin down within
the small-error model: kept at zero and the fit done again) are stated in
:mod:`scrpe_ros.calibration.identifiability`.

Data that cannot identify what the robot's structure allows is refused
(``ValueError``): too few distinct configurations, a rank below that of a rich random
set, a rank lost at the fitted errors, a link error determined beyond the bound (above),
or a residual before the fit beyond the robot's reach (with a unit hint).

Residual rows per measurement: the position difference (m) and, when orientations
were measured, the rotation vector of R_measured R_model^T (rad) times
``orientation_weight`` (m per rad; default the robot's reach,
:attr:`~scrpe_ros.model.description.RobotDescription.reach`), so a radian weighs as much as a
displacement at the end of the arm.

The parts: :class:`~scrpe_ros.calibration.measurement_model.MeasurementModel` (residuals and
their Jacobian), the hints of data in another unit
(:mod:`scrpe_ros.calibration.unit_hints`), the identifiability
and support rules (:mod:`scrpe_ros.calibration.identifiability`), the re-linearising solver
(:mod:`scrpe_ros.calibration.relinearisation`), residual statistics
(:mod:`scrpe_ros.calibration.residual_statistics`), the result
(:mod:`scrpe_ros.calibration.identification_result`) and its report
(:mod:`scrpe_ros.calibration.identification_report`); :class:`Identifier` wires them into the fit.
"""

from dataclasses import replace
from functools import partial
from typing import Dict, List, Optional, Sequence

import numpy as np

from .identifiability import analyse, check_enough_configurations, check_rank_at_fit, \
    check_small_errors, check_structural_rank, DEFAULT_TOLERANCE, Identifiability, \
    least_supported, pinned_columns
from .identification_result import IdentificationResult
from .marker_bodies import point_tools, spread_points
from .measurement_frames import starting_base
from .measurement_model import MeasurementModel
from .measurements import Measurements, read_measurements
from .relinearisation import LOSSES, relinearised_fit, Solution
from .residual_statistics import more_outliers_than_chance, OUTLIER_QUANTILE, \
    parameter_uncertainty, prediction_leverage, robust_sigma, second_population
from .unit_hints import joint_unit_hint, quaternion_order_hint, unit_hint
from ..evaluation.compiled import CompiledModel
from ..evaluation.jacobians import CompiledJacobian
from ..model.description import RobotDescription
from ..model.error_layout import ErrorValues, FRAME_ERROR_KEYS, FRAME_ERROR_NAMES

#: The default: least squares, refitted robustly when outliers or a second population are found.
AUTO_LOSS = 'auto'
DEFAULT_LOSS = AUTO_LOSS
#: The loss ``auto`` fits with when the outliers are a second population.
SECOND_POPULATION_LOSS = 'cauchy'
#: The small corrections of the base and the tool, after the 5N link errors.
FRAME_KEYS = FRAME_ERROR_KEYS
FRAME_NAMES = FRAME_ERROR_NAMES
#: Most rows the comparison model of ``scrpe identify`` is fitted on (comparison_fit).
COMPARISON_ROWS = 250
#: Most residual rows (3 per position-only measurement, 6 with orientations) a fit
#: takes: its memory grows with the rows (the Jacobians: 1.5 KB a residual row by
#: their size, about 8 KB a position measurement as make bench measures the whole
#: process; docs/calibration.md), so 600 000 (200 000 position or 100 000 pose
#: measurements) keep it within about 2 GB. More are refused (:func:`check_row_limit`).
MAX_RESIDUAL_ROWS = 600_000


def row_limit(rows_per_measurement: int) -> int:
    """Return the most measurements a fit takes (:data:`MAX_RESIDUAL_ROWS`)."""
    return MAX_RESIDUAL_ROWS // rows_per_measurement


def _limit_note(limit: int, kind: str) -> str:
    return (f'; identification takes at most {limit} {kind} measurements (its memory '
            'grows with the rows, about 1 GB at the limit): fit a subset')


def check_row_limit(data: Measurements, path: str = 'the data') -> None:
    """Refuse more measurements than :func:`row_limit` allows, in one line."""
    limit = row_limit(data.rows_per_measurement)
    if data.count > limit:
        kind = 'position-only' if data.rotation is None else 'pose'
        raise ValueError(f'{path}: {data.count} rows' + _limit_note(limit, kind))


def read_identification_data(path: str, robot: RobotDescription, **columns) -> Measurements:
    """
    Read measurements for a fit (:func:`read_measurements`), refusing too many rows.

    The reading stops past the position-only limit, so that a huge file is refused
    without being read whole; :func:`check_row_limit` then applies the limit of the
    data's kind.
    """
    limit = row_limit(3)
    data = read_measurements(path, robot, max_rows=limit,
                             limit_note=_limit_note(limit, 'position-only'), **columns)
    check_row_limit(data, path)
    return data


def split_holdout(count: int, fraction: float, seed: int = 0):
    """(fitted rows, held-out rows), 0-based and sorted: a random ``fraction`` held out."""
    if not 0 <= fraction < 1:
        raise ValueError(f'--holdout must be at least 0 and below 1, got {fraction:g}')
    held = int(round(fraction * count))
    if fraction > 0 and held == 0:
        held = 1
    order = np.random.default_rng(seed).permutation(count)
    return np.sort(order[held:]), np.sort(order[:held])


def holdout_rows(data: Measurements, fraction: float, seed: int = 0) -> np.ndarray:
    """
    Return the held-out rows of ``data`` (:func:`split_holdout`), a marker body's by posture.

    A posture held out is held out with every point seen in it.
    """
    if data.posture is None:
        return split_holdout(data.count, fraction, seed)[1]
    _, held = split_holdout(int(data.posture.max()) + 1, fraction, seed)
    return np.flatnonzero(np.isin(data.posture, held))


class Identifier:
    """
    Fits errors (and base and tool) to measurements with one compiled model.

    :meth:`fit` wires named steps: the starting base and tool, the identifiability
    rule, the solver (:meth:`_solve`), the refits of ``auto`` and of the support rule
    (:meth:`_refine`), the refusals and the statistics of the result.
    """

    def __init__(self, compiled: CompiledModel, jacobian: CompiledJacobian,
                 data: Measurements, orientation_weight: Optional[float] = None,
                 base: Optional[np.ndarray] = None, tool: Optional[np.ndarray] = None):
        #: The residuals and Jacobians of ``data`` (the rows of every fit are a subset).
        self.model = MeasurementModel(compiled, jacobian, data, orientation_weight, base,
                                      tool)
        model = self.model
        self.robot, self.layout, self.names = model.robot, model.layout, model.names
        self.data, self.base, self.tool, self.weight = data, model.base, model.tool, \
            model.weight
        self.link_columns, self.frame_columns = model.link_columns, model.frame_columns
        self._frames: Dict[tuple, tuple] = {}

    def rich_analysis(self, pinned: Sequence[int], tolerance: float, base=None,
                      tool=None) -> Identifiability:
        """
        Analyse what a rich measurement set identifies on this robot.

        The identifiability rule applied to 10 x 5N random configurations measured
        like the data (position only, or position and orientation).
        """
        q = self.robot.sample_configurations(50 * self.robot.dof, seed=0)
        base = self.base if base is None else base
        tool = self.tool if tool is None else tool
        rich = Measurements(q=q, position=np.zeros((q.shape[0], 3)),
                            rotation=None if self.data.rotation is None
                            else np.tile(np.eye(3), (q.shape[0], 1, 1)),
                            measured_in=self.data.measured_in)
        if self.data.is_body:
            # A body of as many points, spread a tenth of the reach: its rows are
            # measured where the nominal model puts them, the tool points fitted.
            k = len(self.data.point_names)
            tool = point_tools(spread_points(k, 0.1 * self.robot.reach))
            rich = Measurements(q=np.repeat(q, k, axis=0), position=np.zeros((k * len(q), 3)),
                                point=np.tile(np.arange(k), len(q)),
                                posture=np.repeat(np.arange(len(q)), k),
                                point_names=self.data.point_names)
            _, W = self.model.poses(rich, self.layout.zero_links(), base, tool)
            rich = replace(rich, position=W[:, :3, 3], fit_points=True)
        J = self.model.zero_error_factor(rich, base, tool)
        return analyse(J, self.names, pinned, tolerance, first=self.frame_columns)

    def pinned(self, model: str, fixed: Sequence[str], estimate_base: bool,
               estimate_tool: bool, free: Sequence[str] = ()) -> List[int]:
        """
        Columns kept at zero: :func:`~scrpe_ros.calibration.identifiability.pinned_columns`.

        A marker body's tool points stand for the tool correction: its columns are
        pinned, and the body needs ``estimate_tool`` (each point's tool point).
        """
        if self.data.is_body and not estimate_tool:
            raise ValueError(f'a marker body of {len(self.data.point_names)} points needs '
                             "--estimate-tool: each point's tool point is estimated")
        pinned = pinned_columns(self.robot, model, fixed, estimate_base, estimate_tool, free)
        if self.data.is_body:
            pinned = sorted(set(pinned) | set(range(self.layout.size)[self.layout.tool]))
        return pinned

    def fit(self, model: str = 'hayati5', fixed: Sequence[str] = (),
            tolerance: float = DEFAULT_TOLERANCE, loss: str = DEFAULT_LOSS,
            estimate_base: bool = False, estimate_tool: bool = False,
            holdout: Sequence[int] = (), max_rounds: int = 12,
            free: Sequence[str] = ()) -> IdentificationResult:
        """
        Identify the errors with ``model`` (see MODELS), ``fixed`` pinned at zero.

        ``free``: parameters the model pins that are fitted all the same. ``holdout``:
        0-based rows left out of the fit and evaluated before and after. ``loss``
        ``auto``: least squares, refitted with the huber loss when the outlier test
        finds outliers among the fitted rows, with :data:`SECOND_POPULATION_LOSS` when
        they are a second population (:meth:`_second_population`).
        """
        if loss not in LOSSES and loss != AUTO_LOSS:
            raise ValueError(f'unknown loss {loss!r} (expected {AUTO_LOSS}, '
                             f'{", ".join(LOSSES)})')
        check_row_limit(self.data)
        pinned = self.pinned(model, fixed, estimate_base, estimate_tool, free)
        held = np.unique(np.asarray(holdout, dtype=int))
        rows = np.setdiff1d(np.arange(self.data.count), held)
        data = self.data.subset(rows)
        data = replace(data, fit_points=data.is_body)
        check = self.data.subset(held)
        structure = self.rich_analysis(pinned, tolerance)
        check_enough_configurations(data, structure.rank)
        base, tool, given = self._starting_frames(data, check, pinned, tolerance,
                                                  estimate_base, estimate_tool, max_rounds)
        nominal_frames = (base.copy(), tool.copy())
        ident = self._analyse(data, pinned, base, tool, tolerance)
        check_structural_rank(ident, structure)
        hint = joint_unit_hint(self.robot, data, base, tool, self.model,
                               register=estimate_base)
        if hint:
            # Conclusive and cheap: refused before the fit (which would drop every
            # error one refit at a time and explain nothing).
            raise ValueError(f'the joint columns do not match the robot file{hint}')
        hint = quaternion_order_hint(data, base, tool, self.model)
        if hint:
            raise ValueError(f'the measured orientations do not match the robot{hint}')
        zero = self.layout.zero_links()
        start_norms = self.model.norms(self.model.rows_residual(data, zero, base, tool))
        holdout_before = self.model.norms(self.model.rows_residual(check, zero, base,
                                                                   tool))
        used = 'linear' if loss == AUTO_LOSS else loss
        ident, solution = self._first_solution(data, pinned, ident, base, tool, tolerance,
                                               used, max_rounds,
                                               estimate_base or estimate_tool)
        free, solution, used, unsupported, iterations = self._refine(
            data, list(ident.free), solution, loss, used, start_norms, max_rounds)
        errors, base = solution.errors, solution.base
        tool = self.model.fitted_tools(data, errors, base, solution.tool)
        solution = replace(solution, tool=tool)
        self._check_explained(data, ident.free, free, solution, start_norms, estimate_base)
        self._check_result(data, errors, base, tool, free, tolerance, start_norms)
        r = self.model.rows_residual(data, errors, base, tool)
        sigma = robust_sigma(r)
        threshold = OUTLIER_QUANTILE[data.rows_per_measurement] * sigma
        holdout_r = self.model.rows_residual(check, errors, base, tool)
        std, covariance = self._uncertainty(data, errors, base, tool, free, r, threshold)
        outliers = self._outliers(rows, held, check, solution, free, r, holdout_r,
                                  threshold, covariance)
        ident.free = sorted(free)
        layout = self.layout
        return IdentificationResult(
            model=model, errors=errors.copy(), std=ErrorValues.from_vector(layout, std).links,
            base=base, tool=tool, frame_std=std[layout.frames], identifiability=ident,
            residual_before=start_norms, residual_after=self.model.norms(r), rows=rows,
            holdout=held, holdout_before=holdout_before,
            holdout_after=self.model.norms(holdout_r), iterations=iterations,
            converged=solution.converged, orientation_weight=self.weight, loss=used,
            sigma=sigma, threshold=threshold, outliers=outliers,
            history=solution.history, unsupported=unsupported, loss_rule=loss,
            given_before=given[0], given_holdout=given[1],
            nominal_base=nominal_frames[0], nominal_tool=nominal_frames[1])

    def _starting_frames(self, data, check, pinned, tolerance, estimate_base,
                         estimate_tool, max_rounds):
        """
        Return the base and tool the fit starts from, and the "as given" residual norms.

        ``estimate_base`` starts from the rigid registration of the nominal points; when
        the base or tool is estimated, they are then fitted with the links as drawn.
        ``given``: (fitted rows, held-out rows) norms of the robot file as given.
        """
        zero = self.layout.zero_links()
        base, tool = self.base.copy(), self.tool.copy()
        if data.is_body:
            tool = np.tile(tool, (len(data.point_names), 1, 1))
        if estimate_base:
            _, W = self.model.poses(data, zero, np.eye(4), tool, 'fixed')
            base = starting_base(data.measured_in, W, data.position, data.rotation)
        tool = self.model.fitted_tools(data, zero, base, tool)
        given = (self.model.norms(self.model.rows_residual(data, zero, base, tool)),
                 self.model.norms(self.model.rows_residual(check, zero, base, tool)))
        if estimate_base or estimate_tool:
            # "Before" is the nominal robot registered to the data: the base and tool
            # fitted with the links as drawn.
            frames_only = sorted(set(pinned) | set(self.link_columns))
            nominal = self._analyse(data, frames_only, base, tool, tolerance)
            if nominal.free:
                base, tool = self._nominal_frames(data, nominal.free, base, tool,
                                                  max_rounds)
                tool = self.model.fitted_tools(data, zero, base, tool)
        return base, tool, given

    def _first_solution(self, data, pinned, ident, base, tool, tolerance, loss,
                        max_rounds, frames_estimated):
        """Return (identifiability, solution) of the first fit of ``ident.free``."""
        free = list(ident.free)
        solution = self._solve(data, free, self.layout.zero_vector(), base, tool, loss,
                               max_rounds)
        if frames_estimated and free:
            # The rule again at the estimated base and tool: a tool point off the
            # drawing's axis can make a parameter (weakly) identifiable that the
            # drawing's symmetry hid, or the other way round.
            again = self._analyse(data, pinned, solution.base, solution.tool, tolerance)
            if again.free != ident.free:
                ident, free = again, list(again.free)
                solution = self._solve(data, free, solution.x, solution.base,
                                       solution.tool, loss, max_rounds)
        return ident, solution

    def _refine(self, data, free, solution, loss, used, start_norms, max_rounds):
        """
        Refit until settled: with huber when ``auto`` finds outliers, without weak errors.

        Returns (free, solution, loss used, unsupported, solver iterations): the link
        errors the support rule drops are taken out of ``free`` and listed in
        ``unsupported`` ({parameter, label, reason}).
        """
        unsupported: List[dict] = []
        iterations = solution.iterations
        if loss == AUTO_LOSS and not self._outlier_rows(data, solution):
            probe = self._second_population(data, solution, free, max_rounds)
            iterations += probe.iterations if probe else 0
            solution, used = (probe, SECOND_POPULATION_LOSS) if probe else (solution, used)
        while True:
            if loss == AUTO_LOSS and used == 'linear' and self._outlier_rows(data, solution):
                used = 'huber'
            else:
                weak = self._least_supported(data, solution, free, start_norms)
                if weak is None:
                    break
                index, reason = weak
                free.remove(index)
                unsupported.append({'parameter': self.names[index],
                                    'label': self.layout.label(index),
                                    'reason': reason})
            solution = self._solve(data, free, solution.x, solution.base, solution.tool,
                                   used, max_rounds)
            iterations += solution.iterations
        return free, solution, used, unsupported, iterations

    def _outliers(self, rows, held, check, solution, free, r, holdout_r, threshold,
                  covariance) -> List[tuple]:
        """
        Return the rows beyond the robust threshold: (data row, position, orientation, held).

        A held-out row is a prediction: its threshold is scaled by sqrt(1 + h), h its
        leverage (:func:`~scrpe_ros.calibration.residual_statistics.prediction_leverage`).
        """
        leverage = np.zeros(check.count)
        if covariance is not None and check.count:
            J = self.model.rows_jacobian(check, solution.errors, solution.base,
                                         solution.tool)
            leverage = prediction_leverage(J[:, free], covariance,
                                           check.rows_per_measurement)
        after = self.model.norms(r)
        return sorted(
            [(int(rows[i]), *after[i], False) for i in
             np.flatnonzero(np.linalg.norm(r, axis=1) > threshold)]
            + [(int(held[i]), *self.model.norms(holdout_r)[i], True) for i in
               np.flatnonzero(np.linalg.norm(holdout_r, axis=1)
                              > threshold * np.sqrt(1 + leverage))])

    def _analyse(self, data, pinned, base, tool, tolerance) -> Identifiability:
        """Apply the identifiability rule at zero errors and the given base and tool."""
        links = not set(self.link_columns) <= set(pinned)
        J = self.model.zero_error_factor(data, base, tool, links)
        return analyse(J, self.names, pinned, tolerance, first=self.frame_columns)

    def _nominal_frames(self, data, free, base, tool, max_rounds):
        """
        Return base and tool fitted with the links as drawn (the "before" of a fit).

        The same for every error model (it fits no link error), so it is kept for the
        Identifier's life, as the model's Gram factors are
        (:meth:`~scrpe_ros.calibration.measurement_model.MeasurementModel.zero_error_factor`).
        """
        key = (data.q.tobytes(), data.position.tobytes(),
               None if data.rotation is None else data.rotation.tobytes(), self.weight,
               tuple(free), base.tobytes(), tool.tobytes(), max_rounds)
        if key not in self._frames:
            start = self._solve(data, free, self.layout.zero_vector(), base, tool,
                                'linear', max_rounds)
            self._frames[key] = (start.base, start.tool)
        base, tool = self._frames[key]
        return base.copy(), tool.copy()

    def _solve(self, data, free, x, base, tool, loss, max_rounds) -> Solution:
        """Fit the ``free`` columns from ``x`` on ``data``: :func:`relinearised_fit`."""
        return relinearised_fit(partial(self.model.rows_residual, data),
                                partial(self.model.fit_jacobian, data),
                                self.layout, self.robot.reach, free, x, base, tool, loss,
                                max_rounds)

    def _outlier_rows(self, data, solution: Solution) -> bool:
        """Return True when the fitted rows hold more outliers than chance gives."""
        r = self.model.rows_residual(data, solution.errors, solution.base, solution.tool)
        return more_outliers_than_chance(r)

    def _second_population(self, data, solution: Solution, free, max_rounds):
        """
        Return a fit from ``solution`` whose outliers are a second population, or None.

        The fit with :data:`SECOND_POPULATION_LOSS` (redescending: the rows of the
        other population pull it little); the rule of
        :func:`~scrpe_ros.calibration.residual_statistics.second_population`, in the
        frame of the modelled measurement (the tool's, a target's seen from it).
        """
        probe = self._solve(data, free, solution.x, solution.base, solution.tool,
                            SECOND_POPULATION_LOSS, max_rounds)
        tool = self.model.fitted_tools(data, probe.errors, probe.base, probe.tool)
        plain = replace(data, fit_points=False)
        r = self.model.rows_residual(plain, probe.errors, probe.base, tool)
        _, W = self.model.poses(plain, probe.errors, probe.base, tool)
        return probe if second_population(r, W[:, :3, :3]).size else None

    def _uncertainty(self, data, errors, base, tool, free, r, threshold):
        """(std (5N + 12,), NaN where not fitted; covariance of ``free`` or None)."""
        if not free or r.size <= len(free):
            return np.full(self.layout.size, np.nan), None
        Jf = self.model.fit_jacobian(data, errors, base, tool)[:, free]
        return parameter_uncertainty(Jf, r, threshold, free, self.layout.size)

    def _least_supported(self, data, solution: Solution, free, start_norms):
        """
        Return the fitted link error the data support least, with the reason, or None.

        The support rule (:func:`~scrpe_ros.calibration.identifiability.least_supported`) at the
        solution's uncertainty. When the residual before the fit is beyond the robot's
        reach, nothing is dropped: the data do not describe this robot, and
        :meth:`_check_result` says so.
        """
        if float(np.sqrt(np.mean(start_norms[:, 0] ** 2))) > self.robot.reach:
            return None
        r = self.model.rows_residual(data, solution.errors, solution.base, solution.tool)
        threshold = OUTLIER_QUANTILE[data.rows_per_measurement] * robust_sigma(r)
        std, _ = self._uncertainty(data, solution.errors, solution.base, solution.tool,
                                   free, r, threshold)
        return least_supported(self.robot, solution.x, std, free)

    def _check_explained(self, data, identifiable, free, solution, start_norms,
                         estimate_base):
        """
        Refuse a fit that explains nothing: every identifiable link error dropped.

        The support rule kept each link error the rows identify at zero (the data do
        not determine any of them): the errors file would be all zero, the residual
        that of the robot file. Such data do not describe this robot as measured (joint
        columns in another unit, another robot): refused with the unit hint.
        """
        links = set(self.link_columns)
        fitted = [k for k in identifiable if k in links]
        if not fitted or any(k in links for k in free):
            return
        before = float(np.sqrt(np.mean(start_norms[:, 0] ** 2))) / self.robot.length_scale
        after = self.model.norms(self.model.rows_residual(data, solution.errors,
                                                          solution.base, solution.tool))
        after = float(np.sqrt(np.mean(after[:, 0] ** 2))) / self.robot.length_scale
        unit = self.robot.length_unit
        raise ValueError(
            f'the fit explains nothing: the data determine none of the {len(fitted)} '
            f'identifiable link errors (each kept at zero; position RMS {before:.4g} '
            f'{unit} before, {after:.4g} {unit} after)'
            + (unit_hint(self.robot, data, solution.base, solution.tool, self.model,
                         register=estimate_base)
               or "; do the data come from this robot, in the robot file's units?"))

    def _check_result(self, data, errors, base, tool, free, tolerance, start_norms):
        """Refuse a fit that lost rank or left the small-error model (see module doc)."""
        if free:
            check_rank_at_fit(self.model.fit_jacobian(data, errors, base, tool)[:, free],
                              tolerance)
        check_small_errors(self.robot, errors, start_norms,
                           lambda: unit_hint(self.robot, data, base, tool, self.model))


def comparison_fit(identifier: Identifier, model: str, result: IdentificationResult,
                   limit: int = COMPARISON_ROWS, **options) -> IdentificationResult:
    """
    Fit ``model`` to compare it with ``result`` (another model fitted by ``identifier``).

    ``options`` are those of :meth:`Identifier.fit`. With more than ``limit`` fitted
    rows the comparison model is fitted on ``limit`` of them, evenly spaced, so that
    it adds a fraction of a large fit's time instead of doubling it; its
    ``residual_after`` is then that of all of ``result``'s fitted rows, so both models'
    RMS are over the same rows (the rest of the result describes the subsample).
    """
    rows = result.rows
    if rows.size <= limit:
        return identifier.fit(model, **options)
    sample = rows[np.linspace(0, rows.size - 1, limit).round().astype(int)]
    measured = identifier.model
    subsample = Identifier(measured.compiled, measured.jacobian, identifier.data.subset(sample),
                           identifier.weight, identifier.base, identifier.tool)
    fitted = subsample.fit(model, **dict(options, holdout=()))
    after = measured.norms(measured.rows_residual(identifier.data.subset(rows), fitted.errors,
                                                  fitted.base, fitted.tool))
    return replace(fitted, residual_after=after)

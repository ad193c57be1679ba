# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""scrpe_ros.calibration.least_squares against scipy: the same steps to the same minimum."""

from conftest import robot_path
import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.special import chdtri
from scipy.stats import chi
from scrpe_ros.calibration import relinearisation
from scrpe_ros.calibration.identification import Identifier
from scrpe_ros.calibration.least_squares import chi_square_isf, LOSS_FUNCTIONS, solve
from scrpe_ros.calibration.measurements import Measurements
from scrpe_ros.calibration.residual_statistics import OUTLIER_QUANTILE
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms
from scrpe_ros.model_loading import load_compiled_model, load_error_jacobian

#: Tolerances well above rounding, so that both solvers stop on the same test: at
#: identification's 1e-12 the last steps change the cost by 1e-15 of itself, and
#: scipy.linalg's SVD and NumPy's differ in the last bits.
TOLERANCES = {'ftol': 1e-10, 'xtol': 1e-10, 'gtol': 1e-10}


def scipy_fit(fun, jac, x0, **options):
    return least_squares(fun, x0, jac=jac, method='trf', x_scale='jac', **options)


def decay_problem(seed=0):
    """Return a decaying exponential with an offset: 40 noisy points, one 40 sigma off."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3.0, 40)
    y = 2.5 * np.exp(-1.3 * t) + 0.5 + rng.normal(0.0, 0.05, t.size)
    y[5] += 2.0

    def fun(x):
        return x[0] * np.exp(-x[1] * t) + x[2] - y

    def jac(x):
        e = np.exp(-x[1] * t)
        return np.stack([e, -x[0] * t * e, np.ones_like(t)], axis=1)
    return fun, jac


@pytest.mark.parametrize('loss', ['linear'] + sorted(LOSS_FUNCTIONS))
@pytest.mark.parametrize('f_scale', [1.0, 0.1])
def test_every_loss_takes_scipys_steps_to_its_minimum(loss, f_scale):
    fun, jac = decay_problem()
    ours = solve(fun, jac, [1.0, 1.0, 0.0], loss=loss, f_scale=f_scale, max_nfev=200,
                 **TOLERANCES)
    theirs = scipy_fit(fun, jac, [1.0, 1.0, 0.0], loss=loss, f_scale=f_scale,
                       max_nfev=200, **TOLERANCES)
    assert (ours.nfev, ours.njev, ours.status) == (theirs.nfev, theirs.njev, theirs.status)
    assert np.allclose(ours.x, theirs.x, rtol=0, atol=1e-12)
    assert ours.cost == pytest.approx(theirs.cost, rel=1e-12)
    # The robust losses really change the answer: the outlier pulls least squares.
    linear = solve(fun, jac, [1.0, 1.0, 0.0], **TOLERANCES)
    assert (loss == 'linear') == (np.abs(ours.x - linear.x).max() < 1e-9)


def test_rosenbrock_from_the_classic_start():
    def fun(x):
        return np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])

    def jac(x):
        return np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]])
    ours = solve(fun, jac, [-1.2, 1.0], **TOLERANCES)
    theirs = scipy_fit(fun, jac, [-1.2, 1.0], **TOLERANCES)
    assert np.allclose(ours.x, [1.0, 1.0], rtol=0, atol=1e-12)
    assert (ours.nfev, ours.status) == (theirs.nfev, theirs.status)


def test_rank_deficient_and_underdetermined_problems_match_scipy():
    """A column repeated (rank 2 of 3), and 2 residuals in 4 unknowns."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(30, 2))
    A = np.column_stack([A, A[:, 0]])
    b = rng.normal(size=30)
    wide = rng.normal(size=(2, 4))
    for matrix, rhs in ((A, b), (wide, np.array([1.0, -2.0]))):
        def fun(x, matrix=matrix, rhs=rhs):
            return matrix @ x + 0.1 * np.sin(x).sum() - rhs

        def jac(x, matrix=matrix):
            return matrix + 0.1 * np.cos(x)[None, :]
        x0 = np.full(matrix.shape[1], 0.3)
        ours = solve(fun, jac, x0, **TOLERANCES)
        theirs = scipy_fit(fun, jac, x0, **TOLERANCES)
        assert (ours.nfev, ours.status) == (theirs.nfev, theirs.status)
        assert ours.cost == pytest.approx(theirs.cost, rel=1e-10, abs=1e-20)


def test_a_step_into_non_finite_residuals_shrinks_the_region():
    """log(x) has no value below zero: a long first step lands there and is retried."""
    def fun(x):
        with np.errstate(invalid='ignore'):
            return np.array([np.log(x[0]) - 2.0, 0.1 * (x[0] - 5.0)])

    def jac(x):
        return np.array([[1.0 / x[0]], [0.1]])
    ours = solve(fun, jac, [0.05], **TOLERANCES)
    theirs = scipy_fit(fun, jac, [0.05], **TOLERANCES)
    assert ours.x[0] > 0 and ours.status > 0
    assert ours.x == pytest.approx(theirs.x, rel=1e-12)
    assert ours.nfev == theirs.nfev


def test_max_nfev_stops_with_status_zero():
    fun, jac = decay_problem()
    ours = solve(fun, jac, [1.0, 1.0, 0.0], max_nfev=3, **TOLERANCES)
    theirs = scipy_fit(fun, jac, [1.0, 1.0, 0.0], max_nfev=3, **TOLERANCES)
    assert (ours.nfev, ours.status) == (3, 0) == (theirs.nfev, theirs.status)
    assert np.allclose(ours.x, theirs.x, rtol=0, atol=1e-14)


@pytest.mark.parametrize('call, message', [
    (lambda f, j: solve(f, j, [1.0, 1.0, 0.0], loss='soft_l1'), 'unknown loss'),
    (lambda f, j: solve(f, j, [1.0, 1.0, 0.0], loss='huber', f_scale=0.0), 'f_scale'),
    (lambda f, j: solve(lambda x: np.full(3, np.nan), j, [1.0, 1.0, 0.0]), 'not finite'),
])
def test_bad_arguments_are_refused(call, message):
    fun, jac = decay_problem()
    with pytest.raises(ValueError, match=message):
        call(fun, jac)


def test_chi_square_quantile_equals_scipys():
    for k in range(1, 9):
        for p in np.logspace(-12, -0.01, 40):
            assert chi_square_isf(k, p) == pytest.approx(chdtri(k, p), rel=1e-13)
    # The per-row outlier thresholds: the chi distribution's 99.9 % quantiles.
    assert OUTLIER_QUANTILE == {k: pytest.approx(chi.isf(1e-3, k), rel=1e-13)
                                for k in (3, 6)}
    for k, p in ((0, 0.5), (2.5, 0.5), (3, 0.0), (3, 1.0)):
        with pytest.raises(ValueError):
            chi_square_isf(k, p)


def test_identification_fits_equal_scipys(monkeypatch):
    """The tracker-cell fit (base, tool, huber after outliers) with either solver."""
    robot = load_robot(robot_path('puma600'))
    model, jacobian = load_compiled_model(robot, 2, use_cache=False), \
        load_error_jacobian(robot, 2)
    rng = np.random.default_rng(41)
    truth = rng.uniform(0.5e-3, 1.5e-3, (6, 5)) * rng.choice([-1, 1], (6, 5))
    q = rng.uniform(-np.pi, np.pi, (80, 6))
    cell = frame_transforms(np.array([1.2, -0.4, 0.3, 0.05, -0.02, 0.7]))
    position = (cell @ exact_pose(robot, q, truth))[:, :3, 3] \
        + rng.normal(0.0, 20e-6, (80, 3))
    position[[7, 30]] += 3e-3
    data = Measurements(q=q, position=position)

    calls = {'ours': [], 'scipy': []}

    def counted(name, solver):
        def run(*args, **options):
            result = solver(*args, **options)
            calls[name].append((result.nfev, result.status > 0))
            return result
        return run

    def fit():
        return Identifier(model, jacobian, data).fit(estimate_base=True)
    monkeypatch.setattr(relinearisation, 'solve', counted('ours', relinearisation.solve))
    ours = fit()

    def with_scipy(fun, jac, x0, loss, f_scale, **options):
        return scipy_fit(fun, jac, x0, loss=loss, f_scale=f_scale, **options)
    monkeypatch.setattr(relinearisation, 'solve', counted('scipy', with_scipy))
    theirs = fit()
    assert ours.loss == theirs.loss == 'huber'
    # What the two methods share: the same solves (re-linearisation rounds, the huber
    # refit, the support rule's refits), each converged, and the same evaluations
    # while the steps are far from rounding (the first fit, from zero). At
    # identification's tolerances (1e-12) the last steps of a converged fit are
    # rounding: there the two stop a few evaluations apart, at the same minimum (from
    # the second fit on: its count moves with the last bit of a batch's sin and cos).
    assert len(calls['ours']) == len(calls['scipy']) > 2
    assert all(done for _, done in calls['ours'] + calls['scipy'])
    assert calls['ours'][:1] == calls['scipy'][:1]
    assert np.abs(ours.errors - theirs.errors).max() < 1e-10
    assert np.abs(ours.base - theirs.base).max() < 1e-10
    # Against the truth, a check an all-zero answer fails: the fitted model predicts
    # new configurations within 3x the noise (zero errors miss them by millimetres).
    check = rng.uniform(-np.pi, np.pi, (200, 6))
    actual = (cell @ exact_pose(robot, check, truth))[:, :3, 3]

    def miss(errors, base):
        T, dT = model.pose_and_delta(check, errors)
        points = (base @ (T + dT))[:, :3, 3]
        return float(np.sqrt(np.mean(np.sum((points - actual) ** 2, axis=1))))
    assert miss(ours.errors, ours.base) < 3 * 20e-6
    assert miss(np.zeros_like(truth), ours.base) > 100 * 20e-6

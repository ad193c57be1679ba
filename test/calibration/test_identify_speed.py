# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The shortcuts of identification (Gram factor, kept Jacobians, comparison subsample)."""

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.calibration.identifiability import analyse, gram_factor
from scrpe_ros.calibration.identification import comparison_fit, Identifier
from scrpe_ros.calibration.measurements import Measurements
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model, load_error_jacobian


@pytest.fixture(scope='module')
def puma():
    robot = load_robot(robot_path('puma600'))
    return robot, load_compiled_model(robot, 1, use_cache=False), load_error_jacobian(robot, 1)


def simulate(robot, count, seed, noise=20e-6):
    rng = np.random.default_rng(seed)
    errors = rng.uniform(0.5e-3, 1.5e-3, (6, 5)) * rng.choice([-1, 1], (6, 5))
    q = rng.uniform(-np.pi, np.pi, (count, robot.dof))
    position = exact_pose(robot, q, errors)[:, :3, 3] + rng.normal(0, noise, (count, 3))
    return Measurements(q=q, position=position)


def test_tall_jacobian_is_analysed_through_its_gram_factor():
    """Rank, kept columns and condition number as numpy's SVD gives them for J itself."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(5000, 8)) * np.array([1, 10, 0.1, 1, 1, 1, 1, 1])
    J[:, 3] = 2.0 * J[:, 1]           # a duplicate (scaled): one of 1 and 3 is kept
    J[:, 5] = J[:, 0] - 0.5 * J[:, 2]  # a combination
    J[:, 7] = 0.0                     # no effect
    names = [f'p{k}' for k in range(8)]
    result = analyse(J, names, pinned=[6])
    candidates = [0, 1, 2, 3, 4, 5, 7]
    assert result.rank == np.linalg.matrix_rank(J[:, candidates]) == 4
    assert np.linalg.matrix_rank(J[:, result.free]) == result.rank
    # Equal scaled norms keep the first column in the order of the parameters.
    assert 1 in result.free and 3 not in result.free
    scaled = J[:, result.free] / np.linalg.norm(J[:, result.free], axis=0)
    assert result.condition_number == pytest.approx(np.linalg.cond(scaled), rel=1e-9)
    R = gram_factor(J)
    assert R.shape == (8, 8)
    assert np.allclose(R.T @ R, J.T @ J, rtol=0, atol=1e-9 * np.abs(J.T @ J).max())
    assert {u['parameter'] for u in result.unidentifiable} == {'p3', 'p5', 'p7'}


def test_kept_jacobians_equal_fresh_ones(puma):
    """A repeated request returns the Jacobian computed afresh at those arguments."""
    robot, model, jacobian = puma
    data = simulate(robot, 40, seed=5)
    identifier = Identifier(model, jacobian, data)
    errors = np.full((6, 5), 1e-3)
    first = identifier.model.fit_jacobian(data, errors, np.eye(4), np.eye(4))
    other = identifier.model.fit_jacobian(data, 2 * errors, np.eye(4), np.eye(4))
    again = identifier.model.fit_jacobian(data, errors, np.eye(4), np.eye(4))
    assert again is first
    model = identifier.model
    assert np.array_equal(first, model.rows_jacobian(data, errors, np.eye(4), np.eye(4)))
    assert np.array_equal(other, model.rows_jacobian(data, 2 * errors, np.eye(4), np.eye(4)))
    frames = identifier.model.fit_jacobian(data, errors, np.eye(4), np.eye(4), links=False)
    columns = identifier.layout.frames
    assert np.array_equal(frames[:, columns], first[:, columns])
    assert not frames[:, identifier.layout.links].any()


def test_comparison_on_a_subsample_is_scored_on_every_fitted_row(puma):
    """The subsample fit's RMS over all rows: at least the full fit's, within 10 % of it."""
    robot, model, jacobian = puma
    data = simulate(robot, 400, seed=7)
    identifier = Identifier(model, jacobian, data)
    main = identifier.fit('hayati5')
    full = Identifier(model, jacobian, data).fit('dh4')
    sampled = comparison_fit(identifier, 'dh4', main, limit=150)
    assert sampled.residual_after.shape == main.residual_after.shape
    rms = np.sqrt(np.mean(sampled.residual_after[:, 0] ** 2))
    best = np.sqrt(np.mean(full.residual_after[:, 0] ** 2))
    # The residual of the subsample's errors, measured independently on every row.
    miss = np.linalg.norm(exact_pose(robot, data.q, sampled.errors)[:, :3, 3]
                          - data.position, axis=1)
    assert np.sqrt(np.mean(miss ** 2)) == pytest.approx(rms, rel=0.05)
    assert best * (1 - 1e-6) <= rms <= 1.1 * best
    assert comparison_fit(identifier, 'dh4', main, limit=400).residual_after.shape == \
        main.residual_after.shape

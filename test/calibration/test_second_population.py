# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A second population: part of a session measured with a marker 8 mm off the tool point.

The cell of :mod:`test_calibration_cell` (tracker frame metres away, tool point off the
drawing by mm, 20 um noise), simulated with the exact perturbed kinematics; 20 of its
80 rows see a marker 8 mm off in the tool frame (a tracker that swapped marker bodies).
"""

import numpy as np
import pytest
from scrpe_ros.calibration.identification import Identifier, split_holdout
from scrpe_ros.calibration.measurements import Measurements
from scrpe_ros.calibration.residual_statistics import OUTLIER_QUANTILE, second_population
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.rotations import frame_transforms
from test_calibration_cell import BASE, CAD_TOOL, puma, TOOL  # noqa: F401 (fixture)
from test_identify import NOISE, true_errors


def swapped_cell(robot, truth, seed, count=80, bad=20, offset=8e-3):
    """Return the cell's rows and the rows of the other marker (sorted)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, robot.dof))
    direction = rng.normal(size=3)
    other = TOOL @ frame_transforms(np.r_[offset * direction / np.linalg.norm(direction),
                                          0.0, 0.0, 0.0])
    rows = np.sort(rng.choice(count, bad, replace=False))
    T = BASE @ exact_pose(robot, q, truth)
    position = (T @ TOOL)[:, :3, 3]
    position[rows] = (T[rows] @ other)[:, :3, 3]
    position += rng.normal(0, NOISE, position.shape)
    return Measurements(q=q, position=position), rows


@pytest.mark.parametrize('seed', [0, 1, 2, 3])
def test_auto_names_exactly_the_rows_of_the_swapped_marker(puma, seed):  # noqa: F811
    robot, model, jacobian = puma
    truth = true_errors(seed)
    data, rows = swapped_cell(robot, truth, seed)
    identifier = Identifier(model, jacobian, data, tool=CAD_TOOL)
    options = {'estimate_base': True, 'estimate_tool': True}
    linear = identifier.fit(loss='linear', **options)
    # Least squares spreads the offset over every row: no row stands out.
    assert len(linear.outliers) < 5 and linear.sigma > 10 * NOISE
    result = identifier.fit(**options)
    assert result.loss_rule == 'auto' and result.loss == 'cauchy'
    assert [row for row, *_ in result.outliers] == rows.tolist()
    # Named with the offset they carry, the others fitted to the noise.
    assert all(7e-3 < position < 9e-3 for _, position, *_ in result.outliers)
    good = np.setdiff1d(np.arange(data.count), rows)
    assert result.rms(result.residual_after[good])['position'] < 2 * NOISE
    # The robot as the good rows see it: fresh postures predicted to the noise.
    q = np.random.default_rng(10 + seed).uniform(-np.pi, np.pi, (200, robot.dof))
    actual = (BASE @ exact_pose(robot, q, truth) @ TOOL)[:, :3, 3]
    T, dT = model.pose_and_delta(q, result.errors)
    predicted = (result.base @ (T + dT) @ result.tool)[:, :3, 3]
    assert np.sqrt(np.mean(np.sum((predicted - actual) ** 2, axis=1))) < 3 * NOISE


def test_held_out_rows_of_the_other_marker_are_named_too(puma):  # noqa: F811
    robot, model, jacobian = puma
    data, rows = swapped_cell(robot, true_errors(5), 5)
    _, held = split_holdout(data.count, 0.2)
    result = Identifier(model, jacobian, data, tool=CAD_TOOL).fit(
        estimate_base=True, estimate_tool=True, holdout=held)
    assert [row for row, *_ in result.outliers] == rows.tolist()
    assert {row for row, *_, flag in result.outliers if flag} == set(rows) & set(held)


def test_the_rule_tells_an_offset_population_from_gross_errors_and_tails():
    rng = np.random.default_rng(0)
    count, sigma = 90, 1e-3
    rotation = np.stack([frame_transforms(np.r_[0, 0, 0, v])[:3, :3]
                         for v in rng.normal(0, 1.0, (count, 3))])
    r = rng.normal(0, sigma, (count, 3))
    assert second_population(r, rotation).size == 0             # Gaussian noise
    t = OUTLIER_QUANTILE[3] * sigma
    bad = np.arange(0, count, 6)
    offset = np.array([3 * t, 0.0, 0.0])
    carried = r.copy()
    carried[bad] += np.einsum('mij,j->mi', rotation[bad], offset)
    assert second_population(carried, rotation).tolist() == bad.tolist()
    fixed = r.copy()
    fixed[bad] += offset                          # a tracker bumped: offset in its frame
    assert second_population(fixed, rotation).tolist() == bad.tolist()
    gross = r.copy()
    direction = rng.normal(size=(bad.size, 3))
    gross[bad] += 3 * t * direction / np.linalg.norm(direction, axis=1)[:, None]
    assert second_population(gross, rotation).size == 0         # all directions
    near = r.copy()
    near[bad] += np.einsum('mij,j->mi', rotation[bad], offset / 2.5)
    assert second_population(near, rotation).size == 0          # not beyond 2 t

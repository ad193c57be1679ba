# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A second population: part of a session measured with a marker 8 mm off the tool point.

The cell of :mod:`test_calibration_cell` (tracker frame metres away, tool point off the
drawing by mm, 20 um noise), simulated with the exact perturbed kinematics; 20 of its
80 rows see a marker 8 mm off in the tool frame (a tracker that swapped marker bodies).
"""

import csv
import json
import os

from conftest import ROOT
import numpy as np
import pytest
from scrpe_ros.calibration.identification import Identifier, split_holdout
from scrpe_ros.calibration.measurements import Measurements
from scrpe_ros.calibration.residual_statistics import OUTLIER_QUANTILE, second_population
from scrpe_ros.cli import main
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


def test_a_real_session_with_a_third_of_its_rows_off_by_a_marker_offset(tmp_path, capsys):
    """
    The TIAGo session of 2021-11-26 (FIGAROH's), a third of its rows moved 3 cm on the body.

    The rows picked read point 1 moved a fifth of the way to marker 2 (a point of the
    same rigid body: a coherent tool-frame offset of 3.2 cm, with the session's own
    noise of about 1 mm); the defaults name exactly those rows.
    """
    data = os.path.join(ROOT, 'test', 'data', 'tiago')
    robot = str(tmp_path / 'tiago.yaml')
    assert main(['import-urdf', os.path.join(data, 'tiago_arm_chain.urdf'), '--base',
                 'base_footprint', '--tip', 'wrist_ft_tool_link', '--output', robot]) == 0
    with open(os.path.join(data, 'qualisys_2021-11-26_static_postures.csv'),
              newline='') as stream:
        header, *rows = list(csv.reader(stream))
    bad = np.sort(np.random.default_rng(0).choice(len(rows), len(rows) // 3, replace=False))
    for row in bad:
        for axis in 'xyz':
            one, two = header.index(f'{axis}1'), header.index(f'{axis}2')
            value = float(rows[row][one])
            rows[row][one] = repr(value + 0.2 * (float(rows[row][two]) - value))
    session = tmp_path / 'session.csv'
    with open(session, 'w', newline='') as stream:
        csv.writer(stream).writerows([header] + rows)
    report = tmp_path / 'report.json'
    assert main(['identify', robot, str(session), '--point-columns', 'x1', 'y1', 'z1',
                 '--estimate-base', '--estimate-tool', '--output', str(tmp_path / 'e.yaml'),
                 '--output-robot', str(tmp_path / 'r.yaml'), '--report', str(report),
                 '--cache-dir', str(tmp_path)]) == 0
    capsys.readouterr()
    doc = json.loads(report.read_text())
    assert doc['loss'] == 'cauchy' and doc['loss_rule'] == 'auto'
    assert [o['row'] for o in doc['outliers']] == (bad + 1).tolist()

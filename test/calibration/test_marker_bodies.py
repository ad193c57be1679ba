# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A marker body of three points on the tool (``--point-columns`` x1 .. z3), simulated exactly.

The points are made here from the exact perturbed kinematics
(:func:`scrpe_ros.model.kinematics.exact_pose`) composed with the test's own point
offsets and measurement frame; each row leaves some points unseen.
"""

import csv
import json

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms
from test_identify import NOISE, true_errors

#: The body's three points in the robot file's tool frame (m): a few cm apart.
POINTS = np.array([[0.05, 0.0, 0.10], [0.0, 0.06, 0.12], [-0.04, -0.03, 0.09]])
#: The tracker's frame -> the robot's base.
TRACKER = frame_transforms(np.array([1.2, -0.4, 0.3, 0.2, -0.1, 2.5]))
NAMES = ['x1', 'y1', 'z1', 'x2', 'y2', 'z2', 'x3', 'y3', 'z3']


def body_csv(path, robot, truth, count, seed, noise=NOISE, unseen=0.25):
    """Write a body session: each point unseen in about ``unseen`` of the rows, never all."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, robot.dof))
    T = TRACKER @ exact_pose(robot, q, truth)
    points = np.einsum('mij,kj->mki', T[:, :3, :3], POINTS) + T[:, None, :3, 3]
    points = points + rng.normal(0, noise, points.shape)
    seen = rng.uniform(size=(count, 3)) > unseen
    seen[~seen.any(axis=1), rng.integers(0, 3)] = True
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(list(robot.joint_names) + NAMES)
        for i in range(count):
            cells = [repr(float(v)) for v in robot.joints_from_si(q[i])]
            for j in range(3):
                cells += [repr(float(v)) for v in points[i, j] / robot.length_scale] \
                    if seen[i, j] else ['', '', '']
            writer.writerow(cells)
    return seen


def test_three_point_body_is_recovered_to_the_noise(tmp_path, capsys):
    robot = load_robot(robot_path('puma600'))
    truth = true_errors(1)
    measured, clean = str(tmp_path / 'body.csv'), str(tmp_path / 'clean.csv')
    seen = body_csv(measured, robot, truth, 80, seed=2)
    assert 0 < (~seen).sum() and seen.any(axis=1).all()
    body_csv(clean, robot, truth, 200, seed=3, noise=0.0, unseen=0.0)
    report = tmp_path / 'report.json'
    status = main(['identify', robot_path('puma600'), measured, '--point-columns', *NAMES,
                   '--estimate-base', '--estimate-tool', '--validate', clean,
                   '--holdout', '0.2', '--output', str(tmp_path / 'e.yaml'),
                   '--output-robot', str(tmp_path / 'r.yaml'), '--report', str(report),
                   '--cache-dir', str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0, out
    doc = json.loads(report.read_text())
    assert doc['postures'] == 80 and doc['measurements'] == int(seen.sum())
    points = doc['tool_points']
    assert [p['point'] for p in points] == ['x1 y1 z1', 'x2 y2 z2', 'x3 y3 z3']
    assert [p['fitted'] for p in points] == pytest.approx(
        [seen[np.isin(np.arange(80), np.array(doc['holdout']['rows']) - 1, invert=True), j]
         .sum() for j in range(3)])
    # Each tool point where the body has it (to what the last link's errors trade off
    # with: a mm), in the robot file's last frame as its tool is.
    for point, truth_point in zip(points, POINTS):
        expected = (robot.tool_matrix() @ np.append(truth_point, 1.0))[:3]
        assert np.allclose(np.array(point['xyz']) * robot.length_scale, expected,
                           atol=3e-3), point
        assert point['residual_rms']['after'] < 2 * NOISE / robot.length_scale
        assert point['residual_rms']['before'] > 10 * point['residual_rms']['after']
    # What the trade-off leaves alone, the body's shape: its points' distances to each
    # other, to the noise.
    fitted = np.array([p['xyz'] for p in points]) * robot.length_scale
    for a, b in ((0, 1), (0, 2), (1, 2)):
        assert np.linalg.norm(fitted[a] - fitted[b]) == pytest.approx(
            np.linalg.norm(POINTS[a] - POINTS[b]), abs=NOISE / 2)
    # Overall: the residual of a least-squares fit, about noise * sqrt(3 (M - p) / M).
    rows = 3 * doc['fitted']
    p = doc['identifiability']['rank'] + 3 * len(points)
    expected = NOISE * np.sqrt((rows - p) / rows) * np.sqrt(3) / robot.length_scale
    assert doc['residual_rms']['after']['position'] == pytest.approx(expected, rel=0.25)
    assert doc['outliers'] == [], out
    # Fresh postures, every point, noise free: predicted within the noise.
    (check,) = doc['validation']
    assert check['after']['rms'] < NOISE / robot.length_scale
    assert check['before']['rms'] > 100 * check['after']['rms']
    assert [(p['point'], p['rows']) for p in check['points']] == [
        (name, 200) for name in ('x1 y1 z1', 'x2 y2 z2', 'x3 y3 z3')]
    assert all(p['after']['rms'] < NOISE / robot.length_scale for p in check['points'])
    assert all(r['holdout_rms']['after'] < 2 * NOISE / robot.length_scale for r in points)
    assert 'tool point x2 y2 z2: xyz' in out
    # The robot file written keeps the robot's tool: the tool points are the report's.
    written = load_robot(str(tmp_path / 'r.yaml'))
    assert np.allclose(written.tool_matrix(), robot.tool_matrix(), atol=1e-12)


def _write(path, header, rows):
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)


@pytest.mark.parametrize('case, message', [
    ('four names', '--point-columns takes 3 names per point'),
    ('no point', 'data row 2: no point measured'),
    ('part of a point', 'data row 1: point x2 y2 z2 has some cells empty'),
    ('no tool estimate', 'needs --estimate-tool'),
    ('measured in the tool', 'a marker body is measured in a fixed frame'),
    ('with orientation', "a marker body's points are positions"),
    ('not a number', 'data row 3'),
])
def test_bad_body_input_exits_2_with_one_line(case, message, tmp_path, capsys):
    robot = load_robot(robot_path('puma600'))
    measured = str(tmp_path / 'body.csv')
    body_csv(measured, robot, true_errors(1), 40, seed=4)
    with open(measured, newline='') as stream:
        header, *rows = list(csv.reader(stream))
    n = robot.dof
    if case == 'no point':
        rows[1][n:] = [''] * 9
    if case == 'part of a point':
        rows[0][n + 3:n + 6] = ['0.1', '', '0.2']
    if case == 'not a number':
        rows[2][n + 4] = 'seen'
    _write(measured, header, rows)
    names = NAMES[:4] if case == 'four names' else NAMES
    options = [] if case == 'no tool estimate' else ['--estimate-tool']
    options += {'measured in the tool': ['--measured-in', 'tool'],
                'with orientation': ['--orientation-columns', 'x1', 'y1', 'z1', 'x2']
                }.get(case, [])
    output = tmp_path / 'e.yaml'
    status = main(['identify', robot_path('puma600'), measured, '--point-columns', *names,
                   *options, '--output', str(output), '--output-robot',
                   str(tmp_path / 'r.yaml'), '--cache-dir', str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not output.exists()

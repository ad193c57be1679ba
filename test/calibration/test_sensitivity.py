# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Sensitivity sweeps against the paper's Figure 9 and the workspace map against FK."""

import csv
import io

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot

#: The documented command line of Figure 10 (README).
FIGURE_10 = ['sensitivity', 'planar3', '--errors', 'planar3', '--joints', '40', '20',
             '-70', '--order', '1', '--sweep', 'a2:0:1', '--sweep', 'theta2:0:1',
             '--relative']


def figure_9_position(errors_inch_deg: np.ndarray, joints_deg) -> np.ndarray:
    """Position error dp of the planar arm, the paper's Figure 9 (Dalpha = Dd = 0), inches."""
    a1 = a2 = a3 = 20.0
    t1, t2, t3 = np.radians(joints_deg)
    dth = np.radians(errors_inch_deg[:, 0])
    da = errors_inch_deg[:, 2]
    db = np.radians(errors_inch_deg[:, 4])
    s, c = np.sin, np.cos
    total = dth.sum()
    dp_x = (-a3 * total * s(t1 + t2 + t3) + da[2] * c(t1 + t2 + t3)
            - a2 * (dth[0] + dth[1]) * s(t1 + t2) + da[1] * c(t1 + t2)
            - a1 * dth[0] * s(t1) + da[0] * c(t1))
    dp_y = (a3 * total * c(t1 + t2 + t3) + da[2] * s(t1 + t2 + t3)
            + a2 * (dth[0] + dth[1]) * c(t1 + t2) + da[1] * s(t1 + t2)
            + a1 * dth[0] * c(t1) + da[0] * s(t1))
    dp_z = -a3 * (db[0] * c(t2 + t3) + db[1] * c(t3)) - a2 * db[0] * c(t2)
    return np.array([dp_x, dp_y, dp_z])


def read_csv(text: str):
    return list(csv.DictReader(io.StringIO(text)))


def run(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_figure_10_curves_are_the_papers_first_order_model(tmp_path, capsys, figures):
    plot = str(tmp_path / 'fig10.svg')
    status, out, _ = run(FIGURE_10 + ['--plot', plot, '--cache-dir', str(tmp_path)],
                         capsys)
    assert status == 0
    rows = read_csv(out)
    robot = load_robot(robot_path('planar3'))
    base = load_errors(errors_path('planar3'), robot) / robot.error_scales()
    curves = {}
    for row in rows:
        errors = base.copy()
        column = 2 if row['parameter'] == 'a2' else 0
        errors[1, column] = float(row['value'])
        expected = np.linalg.norm(figure_9_position(errors, [40, 20, -70]))
        assert float(row['position_error']) == pytest.approx(expected, rel=1e-9)
        # Relative to the nominal a2 = 20 inch and theta2 = 20 deg.
        assert float(row['relative']) == pytest.approx(float(row['value']) / 20)
        curves.setdefault(row['parameter'], []).append(
            (float(row['relative']), float(row['position_error']),
             float(row['orientation_error'])))
    a2, theta2 = np.array(curves['a2']), np.array(curves['theta2'])
    assert a2.shape == theta2.shape == (51, 3)
    assert a2[-1, 0] == pytest.approx(0.05) and theta2[-1, 0] == pytest.approx(0.05)
    # More sensitive to Da2 than to Dtheta2 as the ratio grows (the paper's finding).
    assert a2[-1, 1] > theta2[-1, 1]

    def slope(curve):
        return (curve[-1, 1] - curve[-11, 1]) / (curve[-1, 0] - curve[-11, 0])

    assert slope(a2) > slope(theta2) > 0
    # Far from the other errors' offset the growth is linear: equal increments.
    steps = np.diff(a2[25:, 1])
    assert np.allclose(steps, steps.mean(), rtol=1e-2)
    # Da2 does not rotate the end effector; Dtheta2 does.
    assert np.ptp(a2[:, 2]) < 1e-12
    assert theta2[-1, 2] > theta2[0, 2]
    assert open(plot).read(200).lstrip().startswith('<?xml')
    # The plotted curves are the table's: x the ratio, y both error magnitudes.
    position, orientation = figures[-1].axes
    for line, other in zip(position.lines, orientation.lines):
        curve = curves[line.get_label()[1:]]
        np.testing.assert_allclose(line.get_xdata(), np.array(curve)[:, 0], rtol=1e-9)
        np.testing.assert_allclose(line.get_ydata(), np.array(curve)[:, 1], rtol=1e-9)
        np.testing.assert_allclose(other.get_ydata(), np.array(curve)[:, 2], rtol=1e-9,
                                   atol=1e-15)
    assert sorted(line.get_label() for line in position.lines) == ['Da2', 'Dtheta2']


def test_workspace_contributions_equal_single_error_kinematics(tmp_path, capsys, figures):
    """Each contribution is the RMS position error that error alone causes."""
    csv_path = str(tmp_path / 'ranked.csv')
    status, _, _ = run(['sensitivity', 'puma600', '--errors', 'puma600', '--workspace',
                        '--samples', '200', '--csv', csv_path, '--plot',
                        str(tmp_path / 'ranked.png'), '--cache-dir', str(tmp_path)],
                       capsys)
    assert status == 0
    rows = read_csv(open(csv_path).read())
    robot = load_robot(robot_path('puma600'))
    errors = load_errors(errors_path('puma600'), robot)
    q = robot.sample_configurations(200, 0)
    names = [f'{k}{i}' for i in range(1, 7) for k in ('theta', 'd', 'a', 'alpha', 'beta')]
    nominal = exact_pose(robot, q)[:, :3, 3]
    values = [float(r['position_rms']) for r in rows]
    assert values == sorted(values, reverse=True)
    for row in rows[:8]:
        alone = np.zeros(30)
        k = names.index(row['parameter'])
        alone[k] = errors.flat[k]
        moved = exact_pose(robot, q, alone.reshape(6, 5))[:, :3, 3] - nominal
        expected = np.sqrt(np.mean(np.sum(moved ** 2, axis=1)))
        assert float(row['position_rms']) == pytest.approx(expected, rel=1e-3)
        assert int(row['rank']) == rows.index(row) + 1
    # The bars are the ranked contributions, in order.
    (axes,) = figures[-1].axes
    shown = [r for r in rows if float(r['position_rms']) > 0 or float(r['orientation_rms']) > 0]
    assert [t.get_text() for t in axes.get_xticklabels()] == [
        'D' + r['parameter'] for r in shown]
    np.testing.assert_allclose([bar.get_height() for bar in axes.patches],
                               [float(r['position_rms']) for r in shown], rtol=1e-9)


@pytest.mark.parametrize('extra, message', [
    (['--sweep', 'a2:0'], 'expected PARAM:START:STOP'),
    (['--sweep', 'gamma2:0:1'], "unknown error parameter 'gamma2'"),
    (['--sweep', 'a2:0:x'], "'x' is not a number"),
    (['--sweep', 'd2:0:1', '--relative'], 'the nominal d2 is 0'),
    (['--sweep', 'a2:0:1', '--workspace'], 'give either --sweep'),
    (['--sweep', 'a2:0:1', '--points', '1'], '--points must be at least 2'),
])
def test_bad_sweeps_exit_2_with_one_line(extra, message, tmp_path, capsys):
    status, _, err = run(['sensitivity', 'planar3', '--errors', 'planar3', '--joints',
                          '40', '20', '-70', '--cache-dir', str(tmp_path)] + extra, capsys)
    assert status == 2 and err.count('\n') == 1
    assert err.startswith('scrpe sensitivity: error:') and message in err

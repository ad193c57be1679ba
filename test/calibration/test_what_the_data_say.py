# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Sessions that contradict the model, and validation files the fit predicts worse."""

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.calibration.identifiability import CONTRADICTS, least_supported
from scrpe_ros.calibration.measurements import Measurements, write_measurements
from scrpe_ros.calibration.residual_statistics import repeat_noise
from scrpe_ros.cli import main
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms
from test_identify import NOISE, true_errors

TOOL = frame_transforms(np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0]))


def session(robot, count, seed, errors=None, moved=None, repeat=1):
    """Tool points, 20 um noise; ``moved``: every other configuration's marker there."""
    rng = np.random.default_rng(seed)
    q = np.repeat(rng.uniform(-np.pi, np.pi, (count, robot.dof)), repeat, axis=0)
    position = (exact_pose(robot, q, errors) @ TOOL)[:, :3, 3]
    if moved is not None:
        odd = (np.arange(q.shape[0]) // repeat) % 2 == 1
        position[odd] = (exact_pose(robot, q[odd], errors) @ moved)[:, :3, 3]
    return Measurements(q=q, position=position + rng.normal(0, NOISE, position.shape))


def test_a_link_error_pinned_far_beyond_its_bound_contradicts_the_model():
    robot = load_robot(robot_path('puma600'))
    layout = robot.layout
    x, std = layout.zero_vector(), np.full(layout.size, 1e-4)
    k = layout.index('theta3')
    x[k] = 0.2                          # bound 0.1 rad
    std[k] = 0.04                       # 5 standard deviations from zero
    index, reason = least_supported(robot, x, std, [k])
    assert index == k and CONTRADICTS in reason and '5.0 standard deviations' in reason
    std[k] = 0.08                       # 2.5: not pinned down
    index, reason = least_supported(robot, x, std, [k])
    assert CONTRADICTS not in reason and 'do not pin it down' in reason


def test_repeat_rows_give_the_noise():
    robot = load_robot(robot_path('puma600'))
    data = session(robot, 100, seed=1, repeat=2)
    assert repeat_noise(data.q, data.position) == pytest.approx(NOISE, rel=0.15)
    assert repeat_noise(data.q[::2], data.position[::2]) is None


def test_a_moved_marker_session_is_said_to_contradict_the_model(tmp_path, capsys):
    robot = load_robot(robot_path('puma600'))
    moved = frame_transforms(np.array([0.03, -0.02, 0.12, 0.0, 0.0, 0.0]))
    path = str(tmp_path / 'moved.csv')
    write_measurements(path, robot, session(robot, 40, 2, true_errors(1), moved, repeat=2))
    status = main(['identify', robot_path('puma600'), path, '--estimate-base',
                   '--estimate-tool', '--output', str(tmp_path / 'e.yaml'),
                   '--output-robot', str(tmp_path / 'r.yaml'), '--cache-dir',
                   str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0
    line = next(t for t in out.splitlines() if t.startswith('the data contradict'))
    assert 'the noise the repeat rows show' in line and 'a marker that moved' in line
    # A clean session with repeats says nothing of the kind.
    clean = str(tmp_path / 'clean.csv')
    write_measurements(clean, robot, session(robot, 40, 2, true_errors(1), repeat=2))
    assert main(['identify', robot_path('puma600'), clean, '--estimate-base',
                 '--estimate-tool', '--output', str(tmp_path / 'e.yaml'),
                 '--output-robot', str(tmp_path / 'r.yaml'), '--cache-dir',
                 str(tmp_path), '--force']) == 0
    assert 'contradict' not in capsys.readouterr().out


def test_a_validation_file_predicted_worse_is_named_and_exits_1(tmp_path, capsys):
    robot = load_robot(robot_path('puma600'))
    fitted, other = str(tmp_path / 'fitted.csv'), str(tmp_path / 'other.csv')
    write_measurements(fitted, robot, session(robot, 60, 3, true_errors(1)))
    # Another robot: the nominal one, whose file the errors fitted above make worse.
    write_measurements(other, robot, session(robot, 30, 4))
    errors = tmp_path / 'e.yaml'
    status = main(['identify', robot_path('puma600'), fitted, '--estimate-tool',
                   '--output', str(errors), '--output-robot', str(tmp_path / 'r.yaml'),
                   '--validate', other, '--cache-dir', str(tmp_path)])
    captured = capsys.readouterr()
    assert status == 1
    warning, = [t for t in captured.err.splitlines() if 'warning' in t]
    assert other in warning and 'not below its RMS before' in warning
    assert 'not to be trusted' in warning
    assert errors.exists()          # written, not to be trusted

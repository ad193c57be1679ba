# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A camera on the arm seeing a fixed board (``--measured-in tool``), simulated exactly.

The measurements are made here from the exact perturbed kinematics
(:func:`scrpe_ros.model.kinematics.exact_pose`), composed with the camera and the
board as the cell is built: M = inverse(T(q) . Camera) . Board.
"""

import json
import os

from cell_simulation import simulate_cell_recording, write_calibration_cell_bag
from conftest import free_domain, robot_path
import numpy as np
import pytest
from scrpe_ros.calibration.measurement_model import MeasurementModel
from scrpe_ros.calibration.measurements import Measurements, read_measurements, \
    write_measurements
from scrpe_ros.cli import main
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms, rotation_exp
from scrpe_ros.model_loading import load_compiled_model, load_error_jacobian
from test_capture import BIN, live_capture
from test_identify import NOISE, true_errors

#: The camera on the flange as built: 8 cm out, a few cm aside, turned 0.2-0.3 rad.
CAMERA = frame_transforms(np.array([0.03, -0.02, 0.08, 0.1, -0.2, 0.3]))
#: The board, fixed in the cell (robot file's world frame).
BOARD = frame_transforms(np.array([0.9, 0.4, -0.3, 2.8, 0.1, 0.5]))


def camera_data(robot, truth, count, seed, pose=True, noise=True):
    """Return the board's pose (or origin) in the camera frame, 20 um and 20 um / reach noise."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, robot.dof))
    M = np.linalg.inv(exact_pose(robot, q, truth) @ CAMERA) @ BOARD
    position, rotation = M[:, :3, 3], M[:, :3, :3]
    if noise:
        position = position + rng.normal(0, NOISE, position.shape)
        # Orientation noise that weighs as the position's (the default weight: reach).
        angle_noise = NOISE / robot.reach
        rotation = rotation_exp(rng.normal(0, angle_noise, (count, 3))) @ rotation
    return Measurements(q=q, position=position, rotation=rotation if pose else None,
                        measured_in='tool')


@pytest.mark.parametrize('pose', [True, False], ids=['pose', 'point'])
def test_tool_frame_jacobian_matches_finite_differences(pose):
    robot = load_robot(robot_path('puma600'))
    model = load_compiled_model(robot, 2, use_cache=False)
    errors = true_errors(4)
    q = np.random.default_rng(5).uniform(-np.pi, np.pi, (4, robot.dof))
    P = sum(model.pose_and_delta(q, errors))
    M = np.linalg.inv(P @ CAMERA) @ BOARD
    # Measured = modelled at the point of the derivative: the rotation log is exact there.
    data = Measurements(q=q, position=M[:, :3, 3], rotation=M[:, :3, :3] if pose else None,
                        measured_in='tool')
    fit = MeasurementModel(model, load_error_jacobian(robot, 2), data, 0.7, BOARD, CAMERA)
    J = fit.jacobian_matrix(errors)
    layout = robot.layout
    h = 1e-6
    for k in range(layout.size):
        def residual(step):
            x = np.zeros(layout.size)
            x[k] = step
            links, base, tool = robot.split_errors(x)
            return fit.residual(errors + links, BOARD @ frame_transforms(base),
                                CAMERA @ frame_transforms(tool)).ravel()
        numeric = -(residual(h) - residual(-h)) / (2 * h)
        # 2e-6: the fixed-frame Jacobian's own agreement at 1 mm / 1 mrad errors (its
        # second-order terms), entries of order 1.
        assert np.allclose(J[:, k], numeric, atol=2e-6), layout.names[k]


def identify_camera(measured, clean, tmp_path, capsys):
    """Identify ``measured`` with --measured-in tool (board and camera estimated): the report."""
    report = tmp_path / 'report.json'
    status = main(['identify', robot_path('puma600'), measured, '--measured-in', 'tool',
                   '--estimate-base', '--estimate-tool', '--validate', clean,
                   '--output', str(tmp_path / 'e.yaml'), '--output-robot',
                   str(tmp_path / 'r.yaml'), '--report', str(report),
                   '--cache-dir', str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0, out
    return json.loads(report.read_text()), out


@pytest.mark.parametrize('pose', [True, False], ids=['pose', 'point'])
def test_camera_on_the_arm_is_recovered_to_the_noise(pose, tmp_path, capsys):
    robot = load_robot(robot_path('puma600'))
    truth = true_errors(1)
    measured, clean = str(tmp_path / 'camera.csv'), str(tmp_path / 'clean.csv')
    write_measurements(measured, robot, camera_data(robot, truth, 80, seed=2, pose=pose))
    write_measurements(clean, robot, camera_data(robot, truth, 200, seed=3, pose=pose,
                                                 noise=False))
    doc, out = identify_camera(measured, clean, tmp_path, capsys)
    assert doc['measured_in'] == 'tool' and doc['orientation_measured'] == pose
    assert 'target' in doc and 'base' not in doc and 'target: xyz' in out
    # The board found where it is (to what the first link's errors trade off with).
    assert doc['target']['xyz'] == pytest.approx(BOARD[:3, 3], abs=5e-3)
    rows = 6 if pose else 3
    # Residual of a least-squares fit, position part: about noise * sqrt(3 (M - p) / M).
    p = doc['identifiability']['rank']
    expected = NOISE * np.sqrt(3 * (80 * rows - p) / (80 * rows))
    assert doc['residual_rms']['after']['position'] == pytest.approx(expected, rel=0.25)
    assert doc['outliers'] == [], out
    # Fresh postures, noise free: predicted within the noise, from cm before.
    (check,) = doc['validation']
    assert check['after']['rms'] < NOISE
    assert check['before']['rms'] > 100 * check['after']['rms']
    # The robot file written keeps the robot's base: the target is not part of it.
    written = load_robot(str(tmp_path / 'r.yaml'))
    assert np.allclose(written.base_matrix(), robot.base_matrix(), atol=1e-12)
    assert np.allclose(written.tool_matrix()[:3, 3], (robot.tool_matrix() @ CAMERA)[:3, 3],
                       atol=5e-3)


def test_a_camera_pose_captured_from_a_bag_is_identified_in_the_tool_frame(tmp_path, capsys):
    """The detector's PoseStamped (the board in the camera frame) -> capture -> identify."""
    robot = load_robot(robot_path('puma600'))
    truth = true_errors(4)
    recording = simulate_cell_recording(
        robot, plateaus=30, hold=1.2, errors=truth, noise=NOISE,
        angle_noise=NOISE / robot.reach, orientation=True, lag=0.02, seed=6,
        tool=CAMERA, target=BOARD)
    write_calibration_cell_bag(tmp_path / 'cell', recording, measured_topic='/camera/board')
    rows = str(tmp_path / 'camera.csv')
    assert main(['capture', robot_path('puma600'), '--bag', str(tmp_path / 'cell'),
                 '--measured', '/camera/board', '--lag', '0.02', '--output', rows]) == 0
    assert capsys.readouterr().out == '30 rows from 30 still segments (0 skipped)\n'
    data = read_measurements(rows, robot, measured_in='tool')
    # The rows are the board seen from the camera at each plateau, to the noise averaged.
    np.testing.assert_allclose(data.q, recording.truth.q, rtol=0, atol=1e-9)
    assert np.abs(data.position - recording.truth.position).max() < NOISE
    assert np.abs(data.rotation - recording.truth.rotation).max() < NOISE / robot.reach
    clean = str(tmp_path / 'clean.csv')
    write_measurements(clean, robot, camera_data(robot, truth, 200, seed=7, noise=False))
    doc, _ = identify_camera(rows, clean, tmp_path, capsys)
    assert doc['measured_in'] == 'tool' and doc['orientation_measured']
    assert doc['target']['xyz'] == pytest.approx(BOARD[:3, 3], abs=5e-3)
    (check,) = doc['validation']
    # Fresh postures predicted within the noise of one reading, from centimetres before.
    assert check['after']['rms'] < NOISE
    assert check['before']['rms'] > 100 * check['after']['rms']


def test_a_camera_pose_captured_live_over_dds(tmp_path, monkeypatch):
    """The detector's PoseStamped (frame: the camera) at real time: three holds."""
    robot = load_robot(robot_path('puma600'))
    truth = true_errors(4)
    domain = free_domain()
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    recording = simulate_cell_recording(
        robot, plateaus=3, hold=1.2, errors=truth, noise=NOISE,
        angle_noise=NOISE / robot.reach, orientation=True, lag=0.02, seed=8,
        tool=CAMERA, target=BOARD)
    rows = tmp_path / 'camera.csv'
    argv = [os.path.join(BIN, 'scrpe'), 'capture', robot_path('puma600'), '--measured',
            '/camera/board', '--lag', '0.02', '--output', str(rows), '--timeout', '120',
            '--count', '3']
    status, out, err = live_capture(argv, domain, recording, topics=['/camera/board'],
                                    frame_id='camera_color_optical_frame')
    assert status == 0, err
    assert out == '3 rows from 3 still segments (0 skipped)\n'
    data = read_measurements(str(rows), robot, measured_in='tool')
    np.testing.assert_allclose(data.q, recording.truth.q, rtol=0, atol=1e-9)
    # Best effort over DDS: the means of the readings that arrived, near the truth.
    assert np.abs(data.position - recording.truth.position).max() < NOISE
    assert np.abs(data.rotation - recording.truth.rotation).max() < NOISE / robot.reach

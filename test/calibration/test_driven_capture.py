# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe capture --drive``: the robot driven through postures, against a simulated cell.

The cell (test/support/simulated_controller.py) is a trajectory controller moving the
PUMA's joints to each trajectory's point over its time_from_start and publishing joint
states at 100 Hz, and a tracker publishing the tool point of the exact perturbed
kinematics (base frame) at 50 Hz with 10 um noise. Moves of 0.3 s, holds of 0.3 s.
"""

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time

from conftest import errors_path, free_domain, robot_path, ROOT
import numpy as np
import pytest
from scrpe_ros.calibration.capture_session import CaptureResult
from scrpe_ros.calibration.driven_postures import check_postures, move_time, PostureHold
from scrpe_ros.calibration.measurements import read_measurements
from scrpe_ros.cli import main
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from simulated_controller import SimulatedCell

BIN = os.path.dirname(sys.executable)
NOISE = 1e-5
TRAJECTORY = '/arm_controller/joint_trajectory'
UR5E_URDF = os.path.join(ROOT, 'config', 'urdf', 'ur5e.urdf')
#: Postures (deg) of the PUMA, robot file units.
POSTURES = np.array([[10, 20, 30, 40, 50, 60], [-10, -20, 15, 5, 25, -30],
                     [30, -40, 20, -15, 35, 10], [-25, 10, -20, 30, -45, 20]], dtype=float)


@pytest.fixture(scope='module')
def puma():
    robot = load_robot(robot_path('puma600'))
    return robot, load_errors(errors_path('puma600'), robot)


def limited_puma():
    """Return the PUMA's robot file with joint2 limited to [-30, 30] deg."""
    text = open(robot_path('puma600')).read()
    return text.replace('    alpha: 0\n  - name: joint3',
                        '    alpha: 0\n    limits: [-30, 30]\n  - name: joint3', 1)


def write_poses(path, robot, postures):
    """Write a posture CSV as plan-poses does (joint columns, empty x y z)."""
    lines = [','.join(list(robot.joint_names) + ['x', 'y', 'z'])]
    lines += [','.join([repr(float(v)) for v in row] + [''] * 3) for row in postures]
    path.write_text('\n'.join(lines) + '\n')
    return str(path)


def dds_env(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


class Run:
    """``scrpe capture --drive`` as a subprocess, its standard output read line by line."""

    def __init__(self, argv, domain):
        self.process = subprocess.Popen(argv, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True,
                                        env=dds_env(domain))
        self.lines = queue.SimpleQueue()
        self.out = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.put(line)

    def wait_for_line(self, text, timeout=120.0):
        """Return once a line ``text`` was printed (the lines read kept in ``out``)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f'no line {text!r} within {timeout} s: {self.out}')
            self.out.append(line)
            if line.strip() == text:
                return

    def finish(self, timeout=120.0):
        """Return (status, standard output, standard error) once it ended."""
        try:
            err = self.process.stderr.read()
            self.process.wait(timeout=timeout)
        finally:
            if self.process.poll() is None:
                self.process.kill()
                self.process.wait()
        self.reader.join(timeout=10)
        while not self.lines.empty():
            self.out.append(self.lines.get())
        return self.process.returncode, ''.join(self.out), err


def capture_argv(robot_file, poses, output, *extra):
    return [os.path.join(BIN, 'scrpe'), 'capture', robot_file, '--drive', poses,
            '--trajectory-topic', TRAJECTORY, '--measured', '/tracker/point',
            '--output', str(output), '--move-time', '0.3', '--settle', '0.3',
            '--timeout', '60'] + list(extra)


@pytest.fixture
def cell_of(puma):
    """Start a simulated cell (at the zero posture) on a free domain; closed after."""
    cells = []

    def start(robot=None, errors=None, **options):
        if robot is None:
            robot, errors = puma
        domain = free_domain()
        cell = SimulatedCell(domain, robot, np.zeros(robot.dof), errors, noise=NOISE,
                             **options)
        cells.append(cell)
        return cell, domain
    yield start
    for cell in cells:
        cell.close()


def check_rows(robot, errors, data, postures):
    """Joints exactly the postures; points the true tool point to the noise."""
    q = robot.joints_to_si(postures)
    assert data.count == len(postures)
    np.testing.assert_allclose(data.q, q, rtol=0, atol=1e-9)
    truth = exact_pose(robot, q, errors)[:, :3, 3]
    # About 15 readings per 0.3 s hold: the mean within 5 sigma of a single reading.
    error = np.abs(data.position - truth)
    assert error.max() < 5 * NOISE
    assert error.max() > 1e-8


def hold_was_sent(cell):
    """Check that the last trajectory is the hold: a latest published joint state, 0.1 s."""
    _, target, seconds, _ = cell.trajectories[-1]
    assert seconds == pytest.approx(0.1)
    assert min(np.abs(target - state).max() for state in cell.published) < 1e-12


# --------------------------------------------------------------------------- the core

def test_postures_outside_the_limits_are_named(write_yaml):
    text = limited_puma()
    robot = load_robot(write_yaml(text))
    q = robot.joints_to_si(POSTURES)
    with pytest.raises(ValueError) as refused:
        check_postures(robot, q, 'poses.csv')
    assert str(refused.value) == ('poses.csv: posture 3: joint2 = -40 deg is outside its '
                                  'limits [-30, 30]; nothing was moved')
    assert check_postures(robot, q[:2], 'poses.csv') == ['joint1', 'joint3', 'joint4',
                                                         'joint5', 'joint6']


def test_the_default_move_time_is_the_largest_joint_distance_at_the_safe_speed(puma):
    robot, _ = puma
    start = np.zeros(6)
    target = np.array([0.1, -0.5, 0.2, 0.0, 0.0, 0.3])
    assert move_time(robot, start, target) == pytest.approx(0.5 / 0.25)
    assert move_time(robot, start, start + 1e-3) == 1.0


def test_a_posture_is_settled_when_reached_and_still_and_its_readings_are_in(puma):
    robot, _ = puma
    names = list(robot.joint_names)
    target = np.full(6, 0.5)
    hold = PostureHold(names, target, settle=0.2)
    t0 = 10**18
    for k in range(10):  # moving towards the target, 100 Hz
        hold.add_joint_state(t0 + k * 10**7, names, list(target * k / 10))
    for k in range(10, 31):  # at the target for 0.2 s
        hold.add_joint_state(t0 + k * 10**7, names, list(target))
        hold.add_measurement(t0 + k * 10**7, (1.0, 2.0, 3.0 + 1e-5 * (k % 3)))
    assert hold.settled and hold.end_ns == t0 + 30 * 10**7
    assert not hold.readings_in
    hold.add_measurement(t0 + 31 * 10**7, (9.0, 9.0, 9.0))
    assert hold.readings_in
    result = hold.finish()
    assert isinstance(result, CaptureResult)
    np.testing.assert_allclose(result.measurements.q, [target], rtol=0, atol=0)
    z = np.mean([3.0 + 1e-5 * (k % 3) for k in range(10, 31)])
    np.testing.assert_allclose(result.measurements.position, [(1.0, 2.0, z)], rtol=0,
                               atol=1e-15)


def test_a_still_posture_away_from_the_target_is_not_settled(puma):
    robot, _ = puma
    names = list(robot.joint_names)
    hold = PostureHold(names, np.full(6, 0.5), settle=0.2)
    for k in range(50):
        hold.add_joint_state(10**18 + k * 10**7, names, [0.49] * 6)
    assert not hold.settled


# --------------------------------------------------------------------------- over DDS

def test_driven_capture_records_each_posture(tmp_path, puma, cell_of):
    robot, errors = puma
    cell, domain = cell_of()
    poses = write_poses(tmp_path / 'poses.csv', robot, POSTURES)
    run = Run(capture_argv(robot_path('puma600'), poses, tmp_path / 'm.csv'), domain)
    status, out, err = run.finish()
    assert status == 0, err
    assert out == ''.join(f'{k}/4 recorded\n' for k in range(1, 5)) + \
        '4 rows from 4 still segments (0 skipped)\n'
    assert err == ('scrpe capture: warning: no limits in the robot file for joint1 joint2 '
                   'joint3 joint4 joint5 joint6: not checked\n')
    check_rows(robot, errors, read_measurements(str(tmp_path / 'm.csv'), robot), POSTURES)
    # One trajectory per posture: the robot's joint names, the posture, 0.3 s.
    assert cell.wait_for_trajectories(4) == 4
    for (names, target, seconds, _), posture in zip(cell.trajectories, POSTURES):
        assert names == list(robot.joint_names) and seconds == pytest.approx(0.3)
        np.testing.assert_allclose(target, robot.joints_to_si(posture), rtol=0, atol=1e-12)


def test_a_posture_beyond_the_limits_moves_nothing(tmp_path, puma, cell_of, write_yaml):
    robot, _ = puma
    text = limited_puma()
    robot_file = write_yaml(text, 'limited.yaml')
    cell, domain = cell_of()
    poses = write_poses(tmp_path / 'poses.csv', robot, POSTURES)
    run = Run(capture_argv(robot_file, poses, tmp_path / 'm.csv'), domain)
    status, out, err = run.finish()
    assert (status, out) == (2, '')
    assert err.endswith(f'scrpe capture: error: {poses}: posture 3: joint2 = -40 deg is '
                        'outside its limits [-30, 30]; nothing was moved\n')
    assert not (tmp_path / 'm.csv').exists()
    # The command ended before it made a node: nothing can still arrive.
    assert cell.trajectories == []


def test_no_joint_state_before_the_first_move_is_exit_2(tmp_path, puma, cell_of):
    robot, _ = puma
    cell, domain = cell_of()
    cell.publishing_joints = False
    poses = write_poses(tmp_path / 'poses.csv', robot, POSTURES)
    argv = capture_argv(robot_path('puma600'), poses, tmp_path / 'm.csv')
    # Long enough for the tracker's discovery on a loaded machine (it comes first).
    argv[argv.index('--timeout') + 1] = '10'
    status, out, err = Run(argv, domain).finish()
    assert (status, out) == (2, '')
    assert err.endswith('scrpe capture: error: no joint state of every robot joint on '
                        '/joint_states within 10 s; nothing was moved\n')
    assert cell.trajectories == [] and not (tmp_path / 'm.csv').exists()


@pytest.mark.parametrize('stop', ['SIGINT', 'SIGTERM', 'lost'])
def test_a_stop_holds_the_robot_and_keeps_the_rows(tmp_path, puma, cell_of, stop):
    """Ctrl-C or SIGTERM after two rows, or joint states that stop at the third move."""
    robot, errors = puma
    cell, domain = cell_of(stop_joints_at=3 if stop == 'lost' else 0)
    poses = write_poses(tmp_path / 'poses.csv', robot, POSTURES)
    run = Run(capture_argv(robot_path('puma600'), poses, tmp_path / 'm.csv'), domain)
    run.wait_for_line('2/4 recorded')
    if stop != 'lost':
        run.process.send_signal(getattr(signal, stop))
    status, out, err = run.finish()
    assert status == 1, err
    recorded = out.count(' recorded\n')
    why = 'joint state stream lost' if stop == 'lost' else 'interrupted'
    # A signal may come as a third posture is recorded: the rows are the lines said.
    assert recorded == 2 if stop == 'lost' else 2 <= recorded <= 3
    assert out.endswith(f'{recorded + 1}/4 {why}: robot held at its measured position\n'
                        f'{recorded} rows from {recorded} still segments (0 skipped)\n')
    assert err.endswith(f'scrpe capture: warning: stopped ({why}) after {recorded} of 4 '
                        f'postures recorded; the robot was held; {tmp_path / "m.csv"} '
                        'holds them (exit status 1)\n')
    check_rows(robot, errors, read_measurements(str(tmp_path / 'm.csv'), robot),
               POSTURES[:recorded])
    assert cell.wait_for_trajectories(recorded + 2) == recorded + 2
    hold_was_sent(cell)


def test_a_posture_not_reached_holds_the_robot_and_keeps_the_rows(tmp_path, puma, cell_of):
    """The third move stops halfway (an obstacle): held, exit 1, the first two rows kept."""
    robot, errors = puma
    cell, domain = cell_of(blocked_at=3)
    poses = write_poses(tmp_path / 'poses.csv', robot, POSTURES)
    output = tmp_path / 'm.csv'
    status, out, err = Run(capture_argv(robot_path('puma600'), poses, output, '--timeout',
                                        '5'), domain).finish()
    assert status == 1, err
    assert out.endswith('2/4 recorded\n3/4 not reached within 5 s: robot held at its '
                        'measured position\n2 rows from 2 still segments (0 skipped)\n')
    assert err.endswith('scrpe capture: warning: stopped (not reached within 5 s) after 2 '
                        f'of 4 postures recorded; the robot was held; {output} holds them '
                        '(exit status 1)\n')
    check_rows(robot, errors, read_measurements(str(output), robot), POSTURES[:2])
    # Three moves, the fourth posture never sent, then the hold where the robot stopped.
    assert cell.wait_for_trajectories(4) == 4
    stopped_at = cell.trajectories[-1][3]
    np.testing.assert_allclose(stopped_at, 0.5 * (cell.trajectories[2][3]
                                                  + cell.trajectories[2][1]), atol=1e-9)
    hold_was_sent(cell)


# --------------------------------------------------------------------------- calibrate

def test_calibrate_end_to_end_recovers_the_errors(tmp_path, puma, cell_of):
    """Plan 16 postures, drive and identify: held-out RMS down from mm to the noise."""
    robot, errors = puma
    cell, domain = cell_of()
    plan = subprocess.run([os.path.join(BIN, 'scrpe'), 'plan-poses', robot_path('puma600'),
                           '--count', '16', '--position-only', '--output',
                           str(tmp_path / 'poses.csv')], capture_output=True, text=True)
    assert plan.returncode == 0, plan.stderr
    out_dir = tmp_path / 'cal'
    argv = [os.path.join(BIN, 'scrpe'), 'calibrate', robot_path('puma600'), '--drive',
            str(tmp_path / 'poses.csv'), '--trajectory-topic', TRAJECTORY, '--measured',
            '/tracker/point', '--output-dir', str(out_dir), '--move-time', '0.3',
            '--settle', '0.3', '--timeout', '60']
    status, out, err = Run(argv, domain).finish(timeout=300)
    assert status == 0, err
    assert '16 rows from 16 still segments (0 skipped)\n' in out
    assert sorted(os.listdir(out_dir)) == ['errors.yaml', 'fit.csv', 'held_out.csv',
                                           'measurements.csv', 'report.json', 'summary.md']
    assert out.endswith(f'{out_dir / "summary.md"}: errors: errors.yaml, report: '
                        'report.json\n')
    report = json.loads((out_dir / 'report.json').read_text())
    (held,) = report['validation']
    assert held['rows'] == 4 and report['fitted'] == 12
    # The errors move the tool by millimetres; calibrated, the held-out postures are
    # predicted to the noise (10 um per axis, about 17 um per point).
    assert held['before']['rms'] > 1e-3
    assert held['after']['rms'] < 5 * NOISE
    # The identified model predicts the true tool point of new postures to the noise.
    fitted = load_errors(str(out_dir / 'errors.yaml'), robot)
    q = robot.sample_configurations(50, seed=11)
    gap = exact_pose(robot, q, fitted)[:, :3, 3] - exact_pose(robot, q, errors)[:, :3, 3]
    assert np.linalg.norm(gap, axis=1).max() < 10 * NOISE
    summary = (out_dir / 'summary.md').read_text()
    assert f'| held-out rows (4, held_out.csv), RMS | {held["before"]["rms"]:.6g} | ' \
           f'{held["after"]["rms"]:.6g} |' in summary


def test_calibrate_writes_the_calibrated_urdf_and_pushes_the_errors(tmp_path, cell_of):
    """A UR5e from its URDF: calibrate --urdf --push; the URDF and the node take the fit."""
    from test_node import NodeProcess
    robot_file = tmp_path / 'ur5e.yaml'
    assert main(['import-urdf', UR5E_URDF, '--base', 'base_link', '--tip', 'tool0',
                 '--output', str(robot_file)]) == 0
    robot = load_robot(str(robot_file))
    errors = np.random.default_rng(8).normal(0.0, 5e-4, (robot.dof, 5))
    cell, domain = cell_of(robot, errors)
    assert main(['plan-poses', str(robot_file), '--count', '16', '--position-only',
                 '--output', str(tmp_path / 'poses.csv')]) == 0
    node = NodeProcess({'robot': str(robot_file), 'cache_dir': str(tmp_path / 'cache')},
                       domain)
    try:
        assert node.wait_for('ready:', 240), node.output()
        out_dir = tmp_path / 'cal'
        argv = [os.path.join(BIN, 'scrpe'), 'calibrate', str(robot_file), '--drive',
                str(tmp_path / 'poses.csv'), '--trajectory-topic', TRAJECTORY,
                '--measured', '/tracker/point', '--output-dir', str(out_dir),
                '--move-time', '0.3', '--settle', '0.3', '--timeout', '60', '--urdf',
                UR5E_URDF, '--base', 'base_link', '--tip', 'tool0', '--push',
                '/scrpe_node']
        status, out, err = Run(argv, domain).finish(timeout=400)
        assert status == 0, err
        assert out.endswith(f'{out_dir / "summary.md"}: errors: errors.yaml, report: '
                            'report.json; calibrated URDF: calibrated.urdf; errors pushed '
                            'to /scrpe_node\n')
        fitted = load_errors(str(out_dir / 'errors.yaml'), robot)
        report = json.loads((out_dir / 'report.json').read_text())
        assert report['validation'][0]['after']['rms'] < 5 * NOISE
        # The node corrects with the fitted errors now: what it reports equals the file.
        shown = tmp_path / 'shown.yaml'
        shown_by = subprocess.run([os.path.join(BIN, 'scrpe'), 'show-errors', '--node',
                                   '/scrpe_node', '--timeout', '60', '--output', str(shown)],
                                  capture_output=True, text=True, env=dds_env(domain))
        assert shown_by.returncode == 0, shown_by.stderr
        np.testing.assert_allclose(load_errors(str(shown), robot), fitted, rtol=1e-9,
                                   atol=1e-15)
        assert node.wait_for('error parameters updated', 30), node.output()
    finally:
        node.process.send_signal(signal.SIGINT)
        node.process.wait(60)
    # The calibrated URDF, imported again, is the robot with the fitted errors (exact).
    calibrated = tmp_path / 'calibrated.yaml'
    assert main(['import-urdf', str(out_dir / 'calibrated.urdf'), '--base', 'base_link',
                 '--tip', 'tool0', '--output', str(calibrated)]) == 0
    q = robot.sample_configurations(20, seed=4)
    np.testing.assert_allclose(exact_pose(load_robot(str(calibrated)), q),
                               exact_pose(robot, q, fitted), rtol=0, atol=1e-9)
    # ... and it predicts the true tool point of new postures to the noise.
    gap = exact_pose(robot, q, fitted)[:, :3, 3] - exact_pose(robot, q, errors)[:, :3, 3]
    assert np.linalg.norm(gap, axis=1).max() < 10 * NOISE


def test_calibrate_stops_at_the_failing_step_and_keeps_what_it_wrote(
        tmp_path, puma, cell_of):
    """Four postures, one held out: three rows cannot identify the errors."""
    robot, _ = puma
    cell, domain = cell_of()
    poses = write_poses(tmp_path / 'poses.csv', robot, POSTURES)
    out_dir = tmp_path / 'cal'
    argv = [os.path.join(BIN, 'scrpe'), 'calibrate', robot_path('puma600'), '--drive',
            poses, '--trajectory-topic', TRAJECTORY, '--measured', '/tracker/point',
            '--output-dir', str(out_dir), '--move-time', '0.3', '--settle', '0.3']
    status, out, err = Run(argv, domain).finish(timeout=300)
    assert status == 2
    assert out.endswith('4/4 recorded\n4 rows from 4 still segments (0 skipped)\n')
    assert err.splitlines()[-1].startswith('scrpe calibrate: error: identify: ')
    assert sorted(os.listdir(out_dir)) == ['fit.csv', 'held_out.csv', 'measurements.csv']
    assert read_measurements(str(out_dir / 'fit.csv'), robot).count == 3
    assert cell.wait_for_trajectories(4) == 4

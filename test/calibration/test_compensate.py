# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Compensated joint commands against the exact perturbed kinematics."""

import json

from conftest import robot_path
import numpy as np
import pytest
from scipy.optimize import minimize
from scrpe_ros.calibration.compensation import compensate
from scrpe_ros.cli import main
from scrpe_ros.evaluation.compiled import rotation_log
from scrpe_ros.evaluation.jacobians import pose_jacobian
from scrpe_ros.model.errors_file import errors_to_yaml_dict
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.yaml_files import write_yaml_atomic
from scrpe_ros.model_loading import load_compiled_model, load_joint_jacobian


@pytest.fixture(scope='module')
def puma():
    robot = load_robot(robot_path('puma600'))
    return (robot, load_compiled_model(robot, 2, use_cache=False),
            load_joint_jacobian(robot, 1))


def errors_1mm_1mrad(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return 1e-3 * rng.choice([-1.0, 1.0], (6, 5))


def exact_residual(robot, q, errors, q_c):
    """Exact perturbed pose at q minus the nominal pose at q_c: (position, rotation vector)."""
    actual, target = exact_pose(robot, q, errors), exact_pose(robot, q_c)
    return np.concatenate([actual[:3, 3] - target[:3, 3],
                           rotation_log(actual[:3, :3] @ target[:3, :3].T)])


def exact_miss(robot, q, errors, q_c):
    """Exact perturbed pose at q against the nominal pose at q_c: (m, rad)."""
    actual, target = exact_pose(robot, q, errors), exact_pose(robot, q_c)
    return (np.linalg.norm(actual[:3, 3] - target[:3, 3]),
            np.linalg.norm(rotation_log(actual[:3, :3] @ target[:3, :3].T)))


def test_joint_jacobian_matches_finite_differences(puma):
    robot, model, jacobian = puma
    errors = errors_1mm_1mrad(0)
    q = np.radians([10.0, 30.0, -40.0, 20.0, 50.0, -30.0])
    T, dT = model.pose_and_delta(q, errors)
    J = pose_jacobian(T + dT, jacobian.derivatives(q, errors))
    nominal = pose_jacobian(exact_pose(robot, q), joint_jacobian_exact(robot, q))
    # The first-order model's J is the exact J to O(errors): the difference (2.5e-3
    # measured at these 1e-3 errors) halves with the errors.
    difference = np.abs(J - nominal).max()
    assert 1e-4 < difference < 3e-3
    T_half, dT_half = model.pose_and_delta(q, errors / 2)
    J_half = pose_jacobian(T_half + dT_half, jacobian.derivatives(q, errors / 2))
    assert np.abs(J_half - nominal).max() == pytest.approx(difference / 2, rel=1e-3)
    h = 1e-6
    for k in range(6):
        up, down = q.copy(), q.copy()
        up[k] += h
        down[k] -= h
        numeric = (exact_pose(robot, up, errors)[:3, 3]
                   - exact_pose(robot, down, errors)[:3, 3]) / (2 * h)
        assert np.allclose(J[:3, k], numeric, atol=1e-5)


def joint_jacobian_exact(robot, q):
    """d(0T_N)/dq of the nominal kinematics by central differences, (3, 4, N)."""
    h = 1e-6
    out = np.empty((3, 4, robot.dof))
    for k in range(robot.dof):
        up, down = q.copy(), q.copy()
        up[k] += h
        down[k] -= h
        out[:, :, k] = (exact_pose(robot, up) - exact_pose(robot, down))[:3, :] / (2 * h)
    return out


def test_compensated_command_reaches_the_nominal_pose_exactly(puma):
    """1 mm / 1 mrad errors: the exact pose of the compensated q within 1e-6 m, rad."""
    robot, model, jacobian = puma
    rng = np.random.default_rng(1)
    for trial in range(5):
        errors = errors_1mm_1mrad(10 + trial)
        q_c = rng.uniform(-2.5, 2.5, 6)
        q_c[4] = rng.choice([-1, 1]) * rng.uniform(0.4, 2.0)
        result = compensate(model, jacobian, q_c, errors)
        assert result.converged and not result.near_singular
        position, orientation = exact_miss(robot, result.q, errors, q_c)
        assert position < 1e-6 and orientation < 1e-6
        # Without compensation the same command misses by millimetres.
        assert exact_miss(robot, q_c, errors, q_c)[0] > 5e-4
        assert result.residual_position < 1e-10


def test_wrist_singularity_is_reported_not_hidden(puma):
    """q5 = 0: flagged; position still reached, orientation residual stated truly."""
    robot, model, jacobian = puma
    errors = errors_1mm_1mrad(2)
    q_c = np.radians([10.0, 30.0, -40.0, 20.0, 0.0, -30.0])
    result = compensate(model, jacobian, q_c, errors)
    assert result.near_singular and not result.converged
    assert result.smallest_singular_value < 1e-2
    position, orientation = exact_miss(robot, result.q, errors, q_c)
    assert abs(position - result.residual_position) < 1e-6
    assert abs(orientation - result.residual_orientation) < 1e-6
    assert result.residual_orientation > 1e-4
    assert position < 1e-6
    # No wrist flip: the answer stays near the command.
    assert np.abs(result.q - q_c).max() < 0.05


def test_cli_json_in_file_units(tmp_path, capsys):
    robot = load_robot(robot_path('puma600'))
    errors = errors_1mm_1mrad(3)
    path = str(tmp_path / 'errors.yaml')
    write_yaml_atomic(path, errors_to_yaml_dict(robot, errors))
    command = [10.0, 30.0, -40.0, 20.0, 50.0, -30.0]
    argv = ['compensate', robot_path('puma600'), '--errors', path, '--cache-dir',
            str(tmp_path), '--json', '--joints'] + [str(v) for v in command]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    q = np.radians(doc['joints'])
    position, orientation = exact_miss(robot, q, np.array(errors), np.radians(command))
    assert position < 1e-6 and orientation < 1e-6
    assert doc['residual']['position'] < 1e-9
    assert not doc['near_singular']
    # Singular command (q5 = 0): these errors leave no solution within 0.2 rad (the
    # nearest is a wrist flip): a warning line on stderr with the residual, the JSON
    # still printed, the position reached without a flip.
    argv[-2] = '0'
    assert main(argv) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc['near_singular'] is True and doc['converged'] is False
    assert 'warning: no joint values within 0.2 rad' in captured.err
    q_c = np.radians(command[:4] + [0.0, command[5]])
    position, _ = exact_miss(robot, np.radians(doc['joints']), np.array(errors), q_c)
    assert position < 1e-6 and np.abs(np.radians(doc['joints']) - q_c).max() < 0.2


@pytest.mark.parametrize('joints, message', [
    (['1', '2'], 'has 6 joints, got 2 values'),
    (['1', '2', '3', '4', '5', 'x'], "'x' is not a number"),
])
def test_bad_joints_exit_2_with_one_line(joints, message, tmp_path, capsys):
    status = main(['compensate', robot_path('puma600'), '--cache-dir', str(tmp_path),
                   '--joints'] + joints)
    err = capsys.readouterr().err
    assert status == 2 and err.count('\n') == 1
    assert err.startswith('scrpe compensate: error:') and message in err


def test_seven_joint_arm_near_singular_configurations_reaches_the_pose():
    """q2 = q4 = +-3 deg (shoulder and elbow almost stretched): exact to 1e-6 m, rad."""
    import yaml
    from scrpe_ros.model.robot_file import parse_robot
    from test_model import SEVEN
    robot = parse_robot('seven', yaml.safe_load(SEVEN))
    model, jacobian = load_compiled_model(robot, 2, use_cache=False), load_joint_jacobian(robot, 1)
    rng = np.random.default_rng(5)
    for _ in range(6):
        errors = 1e-3 * rng.choice([-1.0, 1.0], (7, 5))
        errors[2, 1] = errors[4, 1] = 1e-3   # the arm 2 mm longer: the pose is reachable
        q_c = rng.uniform(-1.5, 1.5, 7)
        q_c[[1, 3]] = np.radians(3) * rng.choice([-1, 1], 2)
        result = compensate(model, jacobian, q_c, errors)
        assert result.near_singular and result.converged
        position, orientation = exact_miss(robot, result.q, errors, q_c)
        assert position < 1e-6 and orientation < 1e-6
        assert exact_miss(robot, q_c, errors, q_c)[0] > 1e-3
        # The smallest joint change: the nearest exact solution to q_c (SLSQP on the
        # exact kinematics, started at q_c) is no nearer.
        nearest = minimize(lambda q: np.sum((q - q_c) ** 2), q_c + 1e-3, method='SLSQP',
                           constraints=[{'type': 'eq', 'fun': lambda q: np.array(
                               exact_residual(robot, q, errors, q_c))}],
                           options={'ftol': 1e-14, 'maxiter': 200})
        assert np.abs(exact_residual(robot, nearest.x, errors, q_c)).max() < 1e-9
        assert np.linalg.norm(result.q - q_c) == pytest.approx(
            np.linalg.norm(nearest.x - q_c), rel=1e-4)
    # Stretched exactly and 2 mm shorter: the position is out of reach; reported.
    errors[2, 1] = errors[4, 1] = -1e-3
    q_c[[1, 3]] = 0.0
    result = compensate(model, jacobian, q_c, errors)
    assert not result.converged
    position, _ = exact_miss(robot, result.q, errors, q_c)
    assert abs(position - result.residual_position) < 1e-6
    assert 1e-3 < result.residual_position < 3e-3

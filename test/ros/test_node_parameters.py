# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's pure parameter validation and conversions (no rclpy, no DDS).

The load term's bound is checked against the test's own gravity torques
(:mod:`test_gravity_load`).
"""

import math

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.model.error_layout import ERROR_KEYS
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.gravity import BOUND_SAMPLES, largest_torques
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.ros.parameters import (check_error_names, check_error_update,
                                      check_error_values, check_live_settings,
                                      check_load_values, check_settings, ERROR_PARAMETERS,
                                      errors_from_parameters, fixed_reason,
                                      parameters_from_errors)
from test_gravity_load import own_torques, robot_text

BOUND_LENGTH = 0.05
BOUND_ANGLE = 0.1


def check(name, values, dof=3):
    return check_error_values(name, values, dof, BOUND_LENGTH, BOUND_ANGLE)


def test_parameter_names_follow_error_keys():
    assert ERROR_PARAMETERS == tuple('errors.' + k for k in ERROR_KEYS)
    assert ERROR_PARAMETERS == ('errors.theta', 'errors.d', 'errors.a', 'errors.alpha',
                                'errors.beta')


def test_round_trip_of_the_shipped_errors():
    robot = load_robot(robot_path('puma600'))
    errors = load_errors(errors_path('puma600'), robot)
    parameters = parameters_from_errors(errors)
    assert parameters['errors.theta'] == errors[:, 0].tolist()
    assert parameters['errors.beta'] == errors[:, 4].tolist()
    assert all(len(v) == robot.dof for v in parameters.values())
    assert np.array_equal(errors_from_parameters(parameters), errors)
    assert check_error_update(parameters, robot.dof, BOUND_LENGTH, BOUND_ANGLE) == ''


@pytest.mark.parametrize('name, values', [
    ('errors.theta', [0.1, -0.1, 0.0]),
    ('errors.d', [0.05, -0.05, 1e-3]),
    ('errors.a', [0, 0, 0]),
    ('errors.beta', (1e-4, 2e-4, -3e-4)),
])
def test_values_within_the_bound_are_accepted(name, values):
    assert check(name, values) == ''


@pytest.mark.parametrize('name, values, words', [
    ('errors.theta', [0.0, 0.0], ['3 values', 'got 2']),
    ('errors.d', [0.0] * 4, ['3 values', 'got 4']),
    ('errors.a', [0.0, math.nan, 0.0], ['errors.a[1]', 'finite']),
    ('errors.alpha', [0.0, 0.0, math.inf], ['errors.alpha[2]', 'finite']),
    ('errors.alpha', [0.0, -math.inf, 0.0], ['errors.alpha[1]', 'finite']),
    ('errors.d', [0.0, 0.0500001, 0.0], ['errors.d[1]', 'beyond', 'max_error_length']),
    ('errors.theta', [-0.1000001, 0.0, 0.0],
     ['errors.theta[0]', 'beyond', 'max_error_angle']),
    ('errors.theta', ['x', 0.0, 0.0], ['errors.theta[0]', 'number']),
    ('errors.theta', [True, 0.0, 0.0], ['errors.theta[0]', 'number']),
    ('errors.theta', 0.0, ['array']),
    ('errors.gamma', [0.0, 0.0, 0.0], ['unknown', 'errors.gamma']),
    ('theta', [0.0, 0.0, 0.0], ['unknown', "'theta'"]),
])
def test_bad_values_are_refused_with_a_reason(name, values, words):
    reason = check(name, values)
    assert reason
    assert '\n' not in reason
    for word in words:
        assert word in reason


def test_the_bound_depends_on_the_kind_of_error():
    """0.08 is a fine angle (rad) but not a fine length (m) with these bounds."""
    assert check('errors.alpha', [0.08, 0.0, 0.0]) == ''
    assert 'beyond' in check('errors.a', [0.08, 0.0, 0.0])


def test_an_update_is_refused_when_any_part_is_bad():
    good = [0.0, 0.0, 0.0]
    assert check_error_update({'errors.theta': good, 'errors.d': good}, 3,
                              BOUND_LENGTH, BOUND_ANGLE) == ''
    reason = check_error_update({'errors.theta': good, 'errors.d': [0.0, 1.0, 0.0]}, 3,
                                BOUND_LENGTH, BOUND_ANGLE)
    assert 'errors.d[1]' in reason
    reason = check_error_update({'errors.theta': good, 'bogus': good}, 3,
                                BOUND_LENGTH, BOUND_ANGLE)
    assert "'bogus'" in reason
    assert 'no parameters' in check_error_update({}, 3, BOUND_LENGTH, BOUND_ANGLE)


def test_names_of_an_update_request():
    assert check_error_names(['errors.a', 'errors.theta']) == ''
    assert 'twice' in check_error_names(['errors.a', 'errors.a'])
    assert "'robot'" in check_error_names(['errors.a', 'robot'])
    assert 'no parameters' in check_error_names([])


@pytest.mark.parametrize('arguments, words', [
    (('puma600', '', False, 0.05, 0.1), []),
    (('puma600', 'e.yaml', True, 0.05, 0.1), []),
    (('', '', False, 0.05, 0.1), []),  # neither: the node waits for robot_description
    (('puma600', '', False, 0.05, 0.1, '<robot/>'), ['robot or robot_description']),
    (('', '', False, 0.05, 0.1, '<robot/>'), []),
    (('puma600', '', True, 0.05, 0.1), ['persist_errors', 'errors_file']),
    (('puma600', '', False, 0.0, 0.1), ['max_error_length']),
    (('puma600', '', False, 0.05, math.nan), ['max_error_angle']),
])
def test_settings(arguments, words):
    reason = check_settings(*arguments)
    assert bool(reason) == bool(words)
    for word in words:
        assert word in reason


def test_base_and_tool_errors_are_six_values_with_their_own_bounds():
    assert check('errors.base', [0.05, 0.0, -0.05, 0.1, -0.1, 0.0]) == ''
    assert '6 values' in check('errors.tool', [0.0] * 3)
    # x, y, z are lengths, rx, ry, rz angles: 0.08 is fine as an angle only.
    assert check('errors.tool', [0.0, 0.0, 0.0, 0.08, 0.0, 0.0]) == ''
    reason = check('errors.tool', [0.0, 0.08, 0.0, 0.0, 0.0, 0.0])
    assert 'errors.tool[1] = 0.08 m is beyond' in reason and 'max_error_length' in reason
    reason = check('errors.base', [0.0, 0.0, 0.0, 0.0, 0.0, -0.2])
    assert 'errors.base[5] = -0.2 rad is beyond' in reason and 'max_error_angle' in reason
    assert check_error_names(['errors.base', 'errors.tool', 'errors.theta']) == ''


def test_parameters_of_the_full_error_vector_round_trip():
    robot = load_robot(robot_path('puma600'))
    vector = np.linspace(-1e-3, 1e-3, robot.error_count)
    parameters = parameters_from_errors(vector)
    assert parameters['errors.base'] == vector[30:36].tolist()
    assert parameters['errors.tool'] == vector[36:].tolist()
    assert parameters['errors.d'] == vector[1:30:5].tolist()
    assert np.array_equal(errors_from_parameters(parameters), vector)
    assert check_error_update(parameters, robot.dof, BOUND_LENGTH, BOUND_ANGLE) == ''


@pytest.mark.parametrize('values, reason', [
    ({'status_period': 0.1, 'marker_rate': 0.0, 'warn_position_error': 1}, ''),
    ({'status_period': 0.01, 'max_joint_age': 3600.0}, ''),
    ({'status_period': 0.005}, 'status_period must be from 0.01 to 3600, got 0.005'),
    ({'marker_rate': -1.0}, 'marker_rate must be from 0 to 1000, got -1'),
    ({'stale_timeout': math.inf}, 'stale_timeout must be finite, got inf'),
    ({'warn_orientation_error': math.nan}, 'warn_orientation_error must be finite, got nan'),
    ({'marker_scale': True}, 'marker_scale must be a number, got True'),
    ({'max_joint_age': '1'}, "max_joint_age must be a number, got '1'"),
    ({'status_period': 1.0, 'order': 1}, 'order is not a setting that changes at run time'),
])
def test_live_settings_are_checked_as_at_start_up(values, reason):
    assert check_live_settings(values) == reason


def test_a_fixed_setting_says_why():
    assert fixed_reason('robot') == ('robot is read-only: fixed at start-up: the model is '
                                     'derived for it')
    assert 'read-only: fixed at start-up:' in fixed_reason('qos_depth')
    assert fixed_reason('status_period') == ''
    assert fixed_reason('errors.theta') == ''


@pytest.fixture(scope='module')
def loaded4(tmp_path_factory):
    """Return the 4-joint arm with masses of :mod:`test_gravity_load` (j3 prismatic)."""
    path = tmp_path_factory.mktemp('loaded4') / 'loaded4.yaml'
    path.write_text(robot_text())
    return load_robot(str(path))


def test_the_bound_on_k_is_over_the_largest_torques_in_the_joint_ranges(loaded4):
    # The test's own torques (body by body) at the configurations the bound is over.
    q = loaded4.sample_configurations(BOUND_SAMPLES)
    ours = np.abs([own_torques(row) for row in q]).max(axis=0)
    np.testing.assert_allclose(largest_torques(loaded4), ours, rtol=1e-12, atol=1e-12)
    assert ours[0] < 1e-12 < ours[1]  # j1's axis is vertical: gravity has no torque on it
    assert np.array_equal(largest_torques(load_robot(robot_path('puma600'))), np.zeros(6))


def check_load(robot, values):
    return check_load_values(values, robot, largest_torques(robot), BOUND_LENGTH,
                             BOUND_ANGLE)


def test_the_load_term_is_checked_against_the_bound(loaded4):
    largest = largest_torques(loaded4)
    # j2 revolute (rad/N m, max_error_angle), j3 prismatic (m/N, max_error_length).
    within = [0.0, 0.999 * BOUND_ANGLE / largest[1], -0.999 * BOUND_LENGTH / largest[2], 0.0]
    assert check_load(loaded4, within) == ''
    assert check_load(loaded4, [5.0, 0.0, 0.0, 0.0]) == ''  # no torque: no deflection
    beyond = list(within)
    beyond[1] = -1.001 * BOUND_ANGLE / largest[1]
    reason = check_load(loaded4, beyond)
    assert reason.startswith(f'errors.gravity_load[1] = {beyond[1]:g} rad/N m (j2) times '
                             f'its largest gravity torque {largest[1]:.4g} N m is ')
    assert reason.endswith('beyond the small-error bound 0.1 rad (max_error_angle)')
    beyond = list(within)
    beyond[2] = 1.001 * BOUND_LENGTH / largest[2]
    assert check_load(loaded4, beyond).endswith(
        'beyond the small-error bound 0.05 m (max_error_length)')
    assert '(j3) times' in check_load(loaded4, beyond)


@pytest.mark.parametrize('values, reason', [
    ([0.0, 1e-5, 0.0], 'errors.gravity_load must have 4 values (one per joint), got 3'),
    ([0.0, math.nan, 0.0, 0.0], 'errors.gravity_load[1] must be finite, got nan'),
    ([0.0, 0.0, 0.0, -math.inf], 'errors.gravity_load[3] must be finite, got -inf'),
    ([0.0, True, 0.0, 0.0], 'errors.gravity_load[1] must be a number, got True'),
    (1e-5, 'errors.gravity_load must be an array of 4 numbers, got 1e-05'),
])
def test_bad_load_values_say_why(loaded4, values, reason):
    assert check_load(loaded4, values) == reason


def test_a_robot_without_masses_takes_no_load_term():
    robot = load_robot(robot_path('puma600'))
    assert check_load(robot, [0.0] * 6) == ''
    assert check_load(robot, [0.0, 1e-6, 0.0, 0.0, 0.0, 0.0]) == (
        "errors.gravity_load: the robot 'puma600' has no masses (inertial:), so no gravity "
        'torques for a load term (all values must be 0)')


def test_an_update_may_carry_the_load_term():
    assert check_error_names(['errors.theta', 'errors.gravity_load']) == ''
    # Checked against the robot's torques apart (check_load_values), not by the arrays' check.
    assert check_error_update({'errors.theta': [0.0] * 3, 'errors.gravity_load': [1.0]}, 3,
                              BOUND_LENGTH, BOUND_ANGLE) == ''
    assert 'errors.gravity_load' in check_error_names(['errors.gamma'])

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_node`` with an errors file that has a load term: its corrected poses apply it.

Checked against the test's own gravity torques and forward kinematics
(:mod:`test_gravity_load`), over real DDS; an accepted update keeps the term, in the
corrections and in the persisted file; ``scrpe update-errors`` sends the term with the
errors (``errors.gravity_load``, one update), ``scrpe show-errors`` lists it, and a bad
term is refused with nothing applied.
"""

import math
import os

from conftest import free_domain
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from scrpe_ros.model.errors_file import errors_file_data, read_errors_file
from scrpe_ros.model.robot_file import load_robot
from test_gravity_load import ERRORS, LOAD, own_pose, robot_text
from test_node import Client, error_parameters, NodeProcess
from test_node_client import scrpe
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = free_domain()


@pytest.fixture(scope='module')
def running(tmp_path_factory):
    directory = tmp_path_factory.mktemp('loaded_node')
    robot_file = directory / 'loaded4.yaml'
    robot_file.write_text(robot_text())
    robot = load_robot(str(robot_file))
    errors_file = directory / 'errors.yaml'
    errors_file.write_text(yaml.safe_dump(errors_file_data(robot, ERRORS, LOAD)))
    process = NodeProcess({'robot': str(robot_file), 'errors_file': str(errors_file),
                           'order': 2, 'cache_dir': str(directory / 'cache'),
                           'persist_errors': 'true'}, DOMAIN)
    previous = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    client = Client(DOMAIN)
    try:
        assert process.wait_for('ready:', 90), process.output()
        assert client.spin_until(
            lambda: client.publisher.get_subscription_count() > 0
            and all(s.get_publisher_count() > 0 for s in client.subscriptions))
        client.correct(robot.joint_names, np.zeros(4), timeout=30)
        yield robot, errors_file, client, process
    finally:
        client.close()
        process.stop()
        if previous is None:
            del os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = previous


def corrected(client, robot, q) -> np.ndarray:
    p = client.correct(robot.joint_names, q)['corrected_pose'].pose.position
    return np.array([p.x, p.y, p.z])


def test_the_node_applies_the_load_term(running):
    robot, _, client, _ = running
    rng = np.random.default_rng(21)
    for _ in range(8):
        q = np.append(rng.uniform(-2, 2, 2), [rng.uniform(-0.1, 0.3), rng.uniform(-2, 2)])
        np.testing.assert_allclose(corrected(client, robot, q), own_pose(q)[:3, 3],
                                   rtol=0, atol=1e-9)


def test_an_update_keeps_the_load_term(running):
    robot, errors_file, client, _ = running
    new = ERRORS.copy()
    new[:, 2] = [1e-4, -2e-4, 3e-4, -1e-4]
    result = client.update(error_parameters(new))
    assert result.successful, result.reason
    q = np.array([0.3, -1.1, 0.2, 0.7])
    np.testing.assert_allclose(corrected(client, robot, q), own_pose(q, LOAD, new)[:3, 3],
                               rtol=0, atol=1e-9)
    # Persisted with the term (written on a thread of its own: wait for the new errors).
    assert client.spin_until(lambda: np.allclose(
        read_errors_file(str(errors_file), robot)[0][:, 2], new[:, 2], atol=1e-15), 10)
    stored, load = read_errors_file(str(errors_file), robot)
    np.testing.assert_allclose([load[k] for k in LOAD], list(LOAD.values()), rtol=1e-11)


def pushed(directory, robot, errors, load, name='pushed.yaml') -> str:
    """Write an errors file (robot file units) with the load term ``load``; return its path."""
    path = directory / name
    path.write_text(yaml.safe_dump(errors_file_data(robot, errors, load)))
    return str(path)


def shown(directory, robot):
    """Return (errors, load term) as ``scrpe show-errors`` prints them (SI)."""
    status, out, err = scrpe('show-errors', domain=DOMAIN)
    assert status == 0, err
    path = directory / 'shown.yaml'
    path.write_text(out)
    return read_errors_file(str(path), robot)


def assert_load(load, expected):
    assert sorted(load) == sorted(expected), load
    np.testing.assert_allclose([load[k] for k in expected], list(expected.values()),
                               rtol=1e-11, atol=0)


#: Another load term (SI), on other joints than LOAD too.
NEW_LOAD = {'j2': -2e-5, 'j3': 1e-6, 'j4': 1.5e-5}


def test_update_errors_sends_the_load_term(running, tmp_path):
    robot, errors_file, client, _ = running
    new = ERRORS.copy()
    new[:, 2] = [-1e-4, 2e-4, -3e-4, 1e-4]
    status, out, err = scrpe('update-errors', pushed(tmp_path, robot, new, NEW_LOAD),
                             domain=DOMAIN)
    assert (status, err) == (0, ''), err
    k = ' '.join(f'{NEW_LOAD.get(name, 0.0):.9g}' for name in robot.joint_names)
    assert f'  errors.gravity_load [rad/N m, m/N prismatic]: {k}\n' in out
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = np.append(rng.uniform(-2, 2, 2), [rng.uniform(-0.1, 0.3), rng.uniform(-2, 2)])
        np.testing.assert_allclose(corrected(client, robot, q),
                                   own_pose(q, NEW_LOAD, new)[:3, 3], rtol=0, atol=1e-9)
    errors, load = shown(tmp_path, robot)
    np.testing.assert_allclose(errors, new, rtol=1e-10, atol=1e-15)
    assert_load(load, NEW_LOAD)
    # Persisted with the new term (on the writer thread: wait for it).
    assert client.spin_until(lambda: read_errors_file(str(errors_file), robot)[1].keys()
                             == NEW_LOAD.keys(), 10)
    assert_load(read_errors_file(str(errors_file), robot)[1], NEW_LOAD)


def test_a_file_without_the_term_clears_it(running, tmp_path):
    robot, errors_file, client, _ = running
    new = ERRORS.copy()
    new[:, 3] = [2e-4, -1e-4, 0.0, 1e-4]
    status, _, err = scrpe('update-errors', pushed(tmp_path, robot, new, {}), domain=DOMAIN)
    assert (status, err) == (0, ''), err
    q = np.array([-0.4, 0.9, 0.05, -1.3])
    np.testing.assert_allclose(corrected(client, robot, q), own_pose(q, {}, new)[:3, 3],
                               rtol=0, atol=1e-9)
    assert shown(tmp_path, robot)[1] == {}
    assert client.spin_until(lambda: read_errors_file(str(errors_file), robot)[1] == {}, 10)
    assert 'gravity_load' not in errors_file.read_text()


def test_the_standard_parameter_service_sets_the_term(running):
    robot, errors_file, client, _ = running
    result = client.update(error_parameters(ERRORS))
    assert result.successful, result.reason
    request = SetParameters.Request(parameters=[Parameter(
        'errors.gravity_load', Parameter.Type.DOUBLE_ARRAY,
        [LOAD.get(name, 0.0) for name in robot.joint_names]).to_parameter_msg()])
    results = client.call(client.set_client, request).results
    assert results[0].successful, results[0].reason
    q = np.array([1.1, -0.7, 0.25, 0.6])
    np.testing.assert_allclose(corrected(client, robot, q),
                               own_pose(q, LOAD, ERRORS)[:3, 3], rtol=0, atol=1e-9)
    # Persisted too (on the writer thread: wait for it), so the file is settled for
    # the tests that compare it before and after a refusal.
    assert client.spin_until(lambda: read_errors_file(str(errors_file), robot)[1].keys()
                             == LOAD.keys(), 10)
    assert_load(read_errors_file(str(errors_file), robot)[1], LOAD)


def refused_loads():
    theta = (ERRORS[:, 0] + 1e-4).tolist()
    return [
        ({'errors.gravity_load': [0.0, 1e-2, 0.0, 0.0]},
         'errors.gravity_load[1] = 0.01 rad/N m (j2) times its largest gravity torque'),
        ({'errors.gravity_load': [0.0, 0.0, 1e-3, 0.0]}, '(max_error_length)'),
        ({'errors.gravity_load': [0.0, math.nan, 0.0, 0.0]}, 'must be finite'),
        ({'errors.gravity_load': [0.0, 0.0, 0.0]}, 'must have 4 values'),
        # With the errors of the same update: none of them applied either.
        ({'errors.theta': theta, 'errors.gravity_load': [0.0, 5e-3, 0.0, 0.0]},
         'beyond the small-error bound 0.1 rad (max_error_angle)'),
    ]


@pytest.mark.parametrize('values, reason', refused_loads())
def test_a_bad_load_term_is_refused_and_nothing_applied(running, values, reason):
    robot, errors_file, client, _ = running
    before = errors_file.read_text()
    q = np.array([0.5, 1.2, 0.1, -0.9])
    result = client.update(values)
    assert not result.successful
    assert reason in result.reason, result.reason
    np.testing.assert_allclose(corrected(client, robot, q), own_pose(q)[:3, 3], rtol=0,
                               atol=1e-9)
    assert errors_file.read_text() == before


def test_update_errors_with_a_bad_load_term_exits_2(running, tmp_path):
    robot, errors_file, client, _ = running
    before = errors_file.read_text()
    new = ERRORS.copy()
    new[:, 2] = 1e-4
    path = pushed(tmp_path, robot, new, {'j4': 0.1})
    status, out, err = scrpe('update-errors', path, domain=DOMAIN)
    assert status == 2 and out == '', err
    assert len(err.strip().splitlines()) == 1
    assert 'refused the update: errors.gravity_load[3] = 0.1 rad/N m (j4)' in err
    q = np.array([-1.5, 0.3, 0.2, 1.9])
    np.testing.assert_allclose(corrected(client, robot, q), own_pose(q)[:3, 3], rtol=0,
                               atol=1e-9)
    errors, load = shown(tmp_path, robot)
    np.testing.assert_allclose(errors, ERRORS, rtol=1e-10, atol=1e-15)
    assert_load(load, LOAD)
    assert errors_file.read_text() == before

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_node`` with an errors file that has a load term: its corrected poses apply it.

Checked against the test's own gravity torques and forward kinematics
(:mod:`test_gravity_load`), over real DDS; an accepted update keeps the term, in the
corrections and in the persisted file; ``scrpe update-errors`` sends the geometric part
of a file with a term and says that the term is not sent.
"""

import os

from conftest import free_domain
import numpy as np
import pytest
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


def test_update_errors_sends_the_geometric_part_and_says_so(running, tmp_path):
    robot, _, client, _ = running
    new = ERRORS.copy()
    new[:, 2] = [-1e-4, 2e-4, -3e-4, 1e-4]
    path = tmp_path / 'pushed.yaml'
    path.write_text(yaml.safe_dump(errors_file_data(robot, new, LOAD)))
    status, out, err = scrpe('update-errors', str(path), domain=DOMAIN)
    assert status == 1, err
    assert 'gravity_load (j2 j3 j4) not sent' in err and len(err.strip().splitlines()) == 1
    # The geometric part is applied; the node's own term (from its errors_file) stays.
    q = np.array([-0.4, 0.9, 0.05, -1.3])
    np.testing.assert_allclose(corrected(client, robot, q), own_pose(q, LOAD, new)[:3, 3],
                               rtol=0, atol=1e-9)

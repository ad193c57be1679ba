# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""``~/joint_command`` -> ``~/compensated_joint_command`` of scrpe_node over real DDS."""

import os
import threading

from builtin_interfaces.msg import Time
from conftest import free_domain, robot_path
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from scrpe_ros.calibration.compensation import compensate
from scrpe_ros.evaluation.compiled import rotation_log
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
import scrpe_ros.ros.command_compensation as compensation_module
from sensor_msgs.msg import JointState
from test_node import Client, in_process_node, NodeProcess, write_errors

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = free_domain()


@pytest.fixture(scope='module')
def commander(tmp_path_factory):
    """Yield (robot, errors, send, process, client, command publisher, answers)."""
    directory = tmp_path_factory.mktemp('compensation')
    robot = load_robot(robot_path('puma600'))
    rng = np.random.default_rng(11)
    errors = write_errors(directory / 'errors.yaml', robot,
                          1e-3 * rng.choice([-1.0, 1.0], size=(6, 5)))
    process = NodeProcess({'robot': 'puma600', 'errors_file': str(directory / 'errors.yaml'),
                           'order': 2, 'cache_dir': str(directory / 'cache')}, DOMAIN)
    previous = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    client = Client(DOMAIN)
    reliable = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
    answers = []
    publisher = client.node.create_publisher(JointState, '/scrpe_node/joint_command',
                                             reliable)
    client.node.create_subscription(JointState, '/scrpe_node/compensated_joint_command',
                                    answers.append, reliable)
    try:
        assert process.wait_for('ready:', 90), process.output()
        assert client.spin_until(lambda: publisher.get_subscription_count() > 0, 30)

        def send(names, positions, sec, timeout=60.0):
            msg = JointState(name=list(names), position=[float(p) for p in positions],
                             velocity=[0.5] * len(names))
            msg.header.stamp = Time(sec=sec, nanosec=7)
            count = len(answers)
            publisher.publish(msg)
            assert client.spin_until(lambda: len(answers) > count, timeout), \
                process.output()
            return answers[-1]

        yield robot, errors, send, process, client, publisher, answers
    finally:
        client.close()
        process.stop()
        if previous is None:
            del os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = previous


def test_compensated_command_reaches_the_commanded_pose(commander):
    robot, errors, send, _ = commander[:4]
    q_c = np.array([0.3, -0.6, 0.4, 0.9, -0.7, 0.2])
    order = [3, 0, 5, 1, 4, 2]
    names = ['gripper'] + [robot.joint_names[k] for k in order]
    answer = send(names, [0.04] + q_c[order].tolist(), 21)
    assert list(answer.name) == names
    assert (answer.header.stamp.sec, answer.header.stamp.nanosec) == (21, 7)
    assert answer.position[0] == 0.04
    assert list(answer.velocity) == [0.5] * 7
    q = np.empty(6)
    q[order] = answer.position[1:]
    target = exact_pose(robot, q_c)
    uncompensated = exact_pose(robot, q_c, errors)
    reached = exact_pose(robot, q, errors)
    assert np.linalg.norm(uncompensated[:3, 3] - target[:3, 3]) > 1e-3
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-6
    assert np.linalg.norm(rotation_log(reached[:3, :3] @ target[:3, :3].T)) < 1e-6


def test_command_near_a_singularity_is_answered_and_reported(commander):
    robot, errors, send, process = commander[:4]
    q_c = np.array([0.3, -0.6, 0.4, 0.9, 0.0, 0.2])   # q5 = 0: the wrist singularity
    answer = send(robot.joint_names, q_c, 22)
    q = np.array(answer.position)
    target = exact_pose(robot, q_c)
    reached = exact_pose(robot, q, errors)
    before = np.linalg.norm(exact_pose(robot, q_c, errors)[:3, 3] - target[:3, 3])
    after = np.linalg.norm(reached[:3, 3] - target[:3, 3])
    # Reached exactly when joint values within 0.2 rad do; else the best q near q_c
    # (no wrist flip), far better than the uncompensated command, and a warning.
    assert after < before / 100
    assert np.abs(q - q_c).max() < 0.2
    orientation = np.linalg.norm(rotation_log(reached[:3, :3] @ target[:3, :3].T))
    if after > 1e-6 or orientation > 1e-6:
        assert process.wait_for('no joint values within 0.2 rad', 10), process.output()


def test_bad_joint_command_gets_no_answer_and_a_warning(commander):
    robot, errors, send, process = commander[:4]
    with pytest.raises(AssertionError):
        send(robot.joint_names[:5], [0.1] * 5, 23, timeout=2.0)
    assert process.wait_for('joint command ignored: missing joint joint6', 10)
    answer = send(robot.joint_names, [0.1] * 6, 24)
    assert answer.header.stamp.sec == 24


def test_a_command_naming_a_joint_twice_gets_no_answer(commander):
    robot, errors, send, process = commander[:4]
    # (its warning shares the throttle of the other bad commands' warnings)
    with pytest.raises(AssertionError):
        send(list(robot.joint_names) + ['joint3'], [0.1] * 6 + [0.4], 25, timeout=2.0)
    answer = send(robot.joint_names, [0.1] * 6, 26)
    assert answer.header.stamp.sec == 26


def test_joint_states_do_not_wait_for_a_slow_compensation(tmp_path, monkeypatch):
    """
    A state that comes while a compensation runs is corrected before it ends.

    In process, with the compensation held until the state's outputs are in: the
    overlap is forced, not left to which of two topics is delivered first.
    """
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    started, release = threading.Event(), threading.Event()

    def held(*args, **kwargs):
        started.set()
        assert release.wait(60)
        return compensate(*args, **kwargs)

    monkeypatch.setattr(compensation_module, 'compensate', held)
    robot = load_robot(robot_path('puma600'))

    def joint_state(sec, positions):
        msg = JointState(name=list(robot.joint_names), position=list(positions))
        msg.header.stamp = Time(sec=sec, nanosec=7)
        return msg

    q_c = [0.3, -0.6, 0.4, 0.9, 0.0, 0.2]  # the wrist singularity
    reliable = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
    with in_process_node(tmp_path, robot='puma600') as running:
        node, other, spin_until = running.node, running.other, running.spin_until
        poses, answers = [], []
        other.create_subscription(PoseStamped, '/scrpe_node/corrected_pose', poses.append,
                                  reliable)
        other.create_subscription(JointState, '/scrpe_node/compensated_joint_command',
                                  answers.append, reliable)
        commands = other.create_publisher(JointState, '/scrpe_node/joint_command',
                                          reliable)
        states = other.create_publisher(JointState, 'joint_states', reliable)
        try:
            assert spin_until(lambda: commands.get_subscription_count() > 0
                              and states.get_subscription_count() > 0
                              and len(node._plan) > 0)
            commands.publish(joint_state(27, q_c))
            assert spin_until(started.is_set)  # the compensation runs, and is held
            states.publish(joint_state(28, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]))
            assert spin_until(lambda: poses)
            assert poses[0].header.stamp.sec == 28 and answers == []
            release.set()
            assert spin_until(lambda: answers)
            # No errors: the compensated command is the command.
            assert answers[0].header.stamp.sec == 27
            assert np.allclose(answers[0].position, q_c, atol=1e-9)
        finally:
            release.set()

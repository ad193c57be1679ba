# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
scrpe_node from a URDF over real DDS: the robot_description parameter and topic.

The node takes the ur5e URDF (config/urdf/ur5e.urdf) as the parameter, or waits for
it on robot_description (transient local, published here before and after the node
starts); the base and tool errors go through the update service. Every output is
checked against the exact perturbed kinematics of the imported chain.
"""

import os
import threading

from conftest import errors_path, free_domain, ROOT
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                       ReliabilityPolicy)
from scrpe_ros.model.description import MAX_JOINTS
from scrpe_ros.model.kinematics import exact_pose
import scrpe_ros.ros.node as node_module
from scrpe_ros.urdf.urdf_import import chain_robot, parse_urdf, robot_from_urdf
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from test_node import BASE_FRAME, check_outputs, Client, in_process_node, NodeProcess
from test_urdf import LIMIT, long_chain, urdf
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PARAMETER_DOMAIN = free_domain()
TOPIC_DOMAIN = free_domain()
UR5E = os.path.join(ROOT, 'config', 'urdf', 'ur5e.urdf')
EXAMPLE = os.path.join(ROOT, 'config', 'scrpe_node_urdf.yaml')


def ur5e_text():
    with open(UR5E, encoding='utf-8') as stream:
        return stream.read()


def imported(text, base='base_link', tip='tool0'):
    return robot_from_urdf(parse_urdf(text, 'test'), base, tip)


def params_file(tmp_path, values):
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({'scrpe_node': {'ros__parameters': values}}))
    return ['--params-file', str(path)]


def start(tmp_path, domain, values):
    """Start the node on ``domain`` with ``values`` (as a params file)."""
    values = dict(values, cache_dir=str(tmp_path / 'cache'), base_frame=BASE_FRAME,
                  status_period=0.2)
    return NodeProcess({}, domain, params_file(tmp_path, values))


def connect(process, client, text='ready:'):
    assert process.wait_for(text, 90), process.output()
    assert client.spin_until(
        lambda: client.publisher.get_subscription_count() > 0
        and all(s.get_publisher_count() > 0 for s in client.subscriptions), 30)


def check_random(client, robot, errors, count=3, seed=0):
    rng = np.random.default_rng(seed)
    for q in rng.uniform(-3, 3, size=(count, robot.dof)):
        out = client.correct(list(robot.joint_names), q, timeout=30)
        check_outputs(out, robot, q, errors)


def test_robot_description_parameter_with_base_and_tool_errors(tmp_path):
    with open(EXAMPLE, encoding='utf-8') as stream:
        example = yaml.safe_load(stream)['/**']['ros__parameters']
    assert example['robot_description'] == ur5e_text()
    robot = imported(ur5e_text())
    process = start(tmp_path, PARAMETER_DOMAIN, example)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    client = Client(PARAMETER_DOMAIN)
    try:
        connect(process, client)
        errors = robot.error_vector()
        errors[30:36], errors[36:] = example['errors.base'], example['errors.tool']
        check_random(client, robot, errors)
        # The frame errors through the update service, with the same checks.
        tool = [0.001, -0.002, 0.0005, 0.003, -0.001, 0.002]
        assert client.update({'errors.tool': tool}).successful
        errors[36:] = tool
        check_random(client, robot, errors, seed=1)
        for values, reason in (({'errors.base': [0.0] * 5}, 'must have 6 values'),
                               ({'errors.base': [0.0, 0.0, 0.2, 0.0, 0.0, 0.0]},
                                'errors.base[2] = 0.2 m is beyond'),
                               ({'errors.tool': [0.0] * 5 + [0.5]}, 'errors.tool[5]')):
            result = client.update(values)
            assert not result.successful and reason in result.reason
        check_random(client, robot, errors, count=1, seed=2)
    finally:
        client.close()
        assert process.stop() == 0


#: robot_state_publisher's QoS for /robot_description: a late joiner gets the URDF.
TRANSIENT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def planar_text():
    return urdf(('j1', 'revolute', 'root', 'l1', '0 0 0.1', '0 0 0', '0 0 1', LIMIT.format(-3, 3)),
                ('j2', 'revolute', 'l1', 'l2', '0.3 0 0', '0 0 0', '0 0 1', ''),
                ('j3', 'prismatic', 'l2', 'l3', '0.25 0 0', '0 0 0', '1 0 0',
                 LIMIT.format(0, 0.2)),
                ('t', 'fixed', 'l3', 'tip', '0.05 0 0', '0 0 0', '', ''), name='planar')


def test_the_node_waits_for_robot_description_and_follows_it(tmp_path):
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    client = Client(TOPIC_DOMAIN)
    description = client.node.create_publisher(String, '/robot_description', TRANSIENT)
    # Published before the node exists: transient local delivers it when it joins.
    description.publish(String(data=ur5e_text()))
    d_errors = [0.001, -0.0005, 0.0002, 0.0, 0.0007, -0.001]
    process = None
    try:
        process = start(tmp_path, TOPIC_DOMAIN, {'errors.d': d_errors})
        assert process.wait_for('waiting for the robot description', 60), process.output()
        connect(process, client)
        robot = imported(ur5e_text())
        errors = robot.error_vector()
        errors[1:30:5] = d_errors
        check_random(client, robot, errors)

        # A new URDF with the same joints (another tool): model replaced, errors kept.
        longer = ur5e_text().replace(
            '<child link="tool0"/><origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>',
            '<child link="tool0"/><origin xyz="0.0 0.0 0.12" rpy="0.0 0.3 0.0"/>')
        assert longer != ur5e_text()
        description.publish(String(data=longer))
        assert process.wait_for('model replaced', 60), process.output()
        check_random(client, imported(longer), errors, seed=1)

        # Another joint count: errors set to zero, with a warning.
        description.publish(String(data=planar_text()))
        assert process.wait_for('error parameters set to zero', 60), process.output()
        planar = imported(planar_text(), 'root', 'tip')
        check_random(client, planar, planar.error_vector(), seed=2)

        # A bad URDF is one error line; the model stays.
        description.publish(String(data='<robot name="x"><link name="a"/>'))
        assert process.wait_for('not valid XML', 60), process.output()
        assert 'keeping the current model' in process.output()
        check_random(client, planar, planar.error_vector(), count=1, seed=3)
        # Two joints of one name (one JointState value would drive both): refused too.
        twice = planar_text().replace('name="j3"', 'name="j2"')
        logged = len(process.lines)
        description.publish(String(data=twice))
        assert process.wait_for("robot_description topic: joint 'j2': the name is used by an "
                                'earlier joint; keeping the current model', 60,
                                since=logged), process.output()
        check_random(client, planar, planar.error_vector(), count=1, seed=4)
        # One joint more than robot files allow: refused, the model left whole.
        logged = len(process.lines)
        description.publish(String(data=long_chain(MAX_JOINTS + 1)))
        assert process.wait_for(f'has {MAX_JOINTS + 1} joints; at most {MAX_JOINTS} are '
                                'supported', 60, since=logged), process.output()
        assert any(f'has {MAX_JOINTS + 1} joints' in line and 'keeping the current model'
                   in line for line in process.lines[logged:]), process.output()
        check_random(client, planar, planar.error_vector(), count=1, seed=5)
    finally:
        client.close()
        if process is not None:
            assert process.stop() == 0


def test_an_errors_file_of_another_robot_is_refused_for_the_urdf_that_comes(tmp_path):
    """errors_file of the PUMA, the ur5e URDF on the topic: one error line, still waiting."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    client = Client(TOPIC_DOMAIN)
    description = client.node.create_publisher(String, '/robot_description', TRANSIENT)
    description.publish(String(data=ur5e_text()))
    process = start(tmp_path, TOPIC_DOMAIN, {'errors_file': errors_path('puma600')})
    try:
        assert process.wait_for("made for robot 'puma600'", 60), process.output()
        line = [x for x in process.lines if "made for robot 'puma600'" in x][0]
        assert "not for 'ur5e' of robot_description topic" in line
        assert line.endswith('nominal parameters or units differ; still waiting')
        # No robot was taken: the node refuses errors as before its first robot.
        result = client.update({'errors.base': [0.0] * 6})
        assert not result.successful and 'waiting for the robot description' in result.reason
    finally:
        client.close()
        assert process.stop() == 0, process.output()


def test_a_waiting_node_ends_cleanly(tmp_path):
    """No robot yet: waiting, its parameters refused, SIGTERM ends it with status 0."""
    process = start(tmp_path, PARAMETER_DOMAIN, {})
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    client = Client(PARAMETER_DOMAIN)
    try:
        assert process.wait_for('waiting for the robot description', 60), process.output()
        result = client.update({'errors.base': [0.0] * 6})
        assert not result.successful and 'waiting for the robot description' in result.reason
    finally:
        client.close()
        assert process.stop() == 0, process.output()
    assert 'Traceback' not in process.output()


def test_a_new_description_is_loaded_while_the_old_model_corrects(tmp_path, monkeypatch):
    """
    The URDF import runs beside the executor: joint states are corrected meanwhile.

    In process, with the import of the second URDF held until a joint state has been
    corrected by the first model: the overlap is forced.
    """
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    hold, started, release = threading.Event(), threading.Event(), threading.Event()

    def held(*args, **kwargs):
        if hold.is_set():
            started.set()
            assert release.wait(60)
        return chain_robot(*args, **kwargs)

    monkeypatch.setattr(node_module, 'chain_robot', held)
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    with in_process_node(tmp_path) as running:
        node, other, spin_until = running.node, running.other, running.spin_until
        description = other.create_publisher(String, '/robot_description', TRANSIENT)
        states = other.create_publisher(JointState, 'joint_states', reliable)
        poses = []
        other.create_subscription(PoseStamped, '/scrpe_node/corrected_pose', poses.append,
                                  reliable)

        def corrected(robot, q, sec):
            msg = JointState(name=list(robot.joint_names), position=list(q))
            msg.header.stamp.sec = sec
            states.publish(msg)
            assert spin_until(lambda: poses and poses[-1].header.stamp.sec == sec)
            return np.array([getattr(poses[-1].pose.position, a) for a in 'xyz'])

        planar = imported(planar_text(), 'root', 'tip')
        ur5e = imported(ur5e_text())
        try:
            description.publish(String(data=planar_text()))
            assert spin_until(lambda: node._robot is not None)
            assert spin_until(lambda: len(node._plan) > 0 and states.get_subscription_count())
            hold.set()
            description.publish(String(data=ur5e_text()))
            assert spin_until(started.is_set)  # the second import runs, and is held
            q = [0.3, -0.4, 0.1]
            assert np.allclose(corrected(planar, q, 1), exact_pose(planar, q)[:3, 3],
                               atol=1e-12)
            release.set()
            assert spin_until(lambda: node._robot.name == ur5e.name)
            q = [0.1, -0.9, 0.4, 0.7, -0.3, 0.2]
            assert np.allclose(corrected(ur5e, q, 2), exact_pose(ur5e, q)[:3, 3], atol=1e-12)
        finally:
            release.set()


def test_a_description_over_the_robot_file_limit_is_refused():
    text = ur5e_text().replace('</robot>', '<!--' + 'x' * (1 << 20) + '--></robot>')
    with pytest.raises(ValueError) as info:
        parse_urdf(text, 'robot_description topic')
    assert str(info.value) == ('robot_description topic: larger than 1 MB, the limit of '
                               'robot files')

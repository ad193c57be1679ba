# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_node`` over real DDS: a subprocess of the installed executable.

The node runs puma600 with the second-order model and 1 mm / 1 mrad errors; this
module publishes joint states from its own rclpy node and checks every output
against the exact perturbed kinematics (:func:`scrpe_ros.model.kinematics.exact_pose`).
"""

import contextlib
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

from builtin_interfaces.msg import Time
from conftest import errors_path, free_domain, robot_path
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from scrpe_ros.correction.topics import MAGNITUDE_LAYOUT_LABEL
from scrpe_ros.model.description import robot_fingerprint
from scrpe_ros.model.errors_file import errors_to_yaml_dict, load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot, parse_robot
from scrpe_ros.model.yaml_files import write_yaml_atomic
from scrpe_ros.model_loading import load_compiled_model
from scrpe_ros.ros.demo import PRISMATIC_AMPLITUDE, REVOLUTE_AMPLITUDE, trajectory
from scrpe_ros.ros.node import ScrpeNode
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = free_domain()
SIGNAL_DOMAIN = free_domain()
DEMO_DOMAIN = free_domain()
PREFIX = 'arm_'
BASE_FRAME = 'test_base'
TOPICS = {'corrected_pose': PoseStamped, 'nominal_pose': PoseStamped,
          'pose_error': TwistStamped, 'error_magnitude': Float64MultiArray}
#: Small-error bounds the node is started with.
MAX_LENGTH = 0.01
MAX_ANGLE = 0.02


def executable(name: str, *fallback: str) -> list:
    """
    Return the command that runs the installed executable ``name``.

    It is looked for beside the running interpreter (any venv), then on PATH; else
    (a colcon install keeps it in lib/scrpe_ros) it is ``python *fallback``.
    """
    for script in (os.path.join(os.path.dirname(sys.executable), name), shutil.which(name)):
        if script and os.access(script, os.X_OK):
            return [script]
    return [sys.executable, *fallback]


def module_command(name: str) -> list:
    """Return the command of ``scrpe_node`` or ``scrpe_demo`` (else ``python -m`` its module)."""
    return executable(name, '-m', f'scrpe_ros.ros.{name[len("scrpe_"):]}')


def node_command():
    return module_command('scrpe_node')


class NodeProcess:
    """scrpe_node in a subprocess, its merged stdout/stderr collected by a thread."""

    def __init__(self, parameters: dict, domain: int, extra=(), command=None):
        command = list(command or node_command()) + ['--ros-args']
        for name, value in parameters.items():
            command += ['-p', f'{name}:={value}']
        command += list(extra)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   RCUTILS_COLORIZED_OUTPUT='0', PYTHONUNBUFFERED='1')
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True, env=env)
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append(line.rstrip('\n'))

    def output(self) -> str:
        return '\n'.join(self.lines)

    def wait_for(self, text: str, timeout: float = 60.0, since: int = 0) -> bool:
        """Wait for a line containing ``text`` (among the lines from index ``since``)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(text in line for line in self.lines[since:]):
                return True
            if self.process.poll() is not None:
                self._reader.join(2.0)
                return any(text in line for line in self.lines[since:])
            time.sleep(0.05)
        return False

    def stop(self, sig=signal.SIGTERM, timeout: float = 15.0) -> int:
        if self.process.poll() is None:
            self.process.send_signal(sig)
        try:
            rc = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            rc = self.process.wait()
        self._reader.join(2.0)
        return rc


class Client:
    """The test's own rclpy node: publishes joint states, collects the outputs."""

    def __init__(self, domain: int):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('scrpe_node_test', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        reliable = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE)
        self.publisher = self.node.create_publisher(JointState, 'joint_states', reliable)
        self.received = {topic: {} for topic in TOPICS}
        self.counts = dict.fromkeys(TOPICS, 0)
        self._in_flight = None
        self._closed = False
        self.subscriptions = [
            self.node.create_subscription(
                kind, f'/scrpe_node/{topic}',
                lambda msg, topic=topic: self._store(topic, msg), reliable)
            for topic, kind in TOPICS.items()]
        self.update_client = self.node.create_client(
            SetParametersAtomically, '/scrpe_node/update_error_parameters')
        self.set_client = self.node.create_client(SetParameters,
                                                  '/scrpe_node/set_parameters')
        self._next_stamp = 1000

    def _store(self, topic, msg):
        self.counts[topic] += 1
        if topic == 'error_magnitude':
            # Float64MultiArray has no header: it belongs to the state in flight (the
            # tests send one state at a time and wait for its outputs).
            key = self._in_flight
        else:
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.received[topic][key] = msg

    def spin_until(self, predicate, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def stamp(self) -> Time:
        self._next_stamp += 1
        return Time(sec=self._next_stamp, nanosec=123)

    def publish(self, names, positions, stamp=None) -> tuple:
        msg = JointState(name=list(names), position=[float(p) for p in positions])
        msg.header.stamp = self.stamp() if stamp is None else stamp
        msg.header.frame_id = 'ignored'
        self._in_flight = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.publisher.publish(msg)
        return self._in_flight, msg

    def has_all(self, key) -> bool:
        return all(key in self.received[topic] for topic in TOPICS)

    def correct(self, names, positions, timeout: float = 10.0) -> dict:
        """Publish one state; return its four outputs (re-sent if the first is lost)."""
        key, msg = self.publish(names, positions)
        deadline = time.monotonic() + timeout
        while not self.spin_until(lambda: self.has_all(key), 2.0):
            assert time.monotonic() < deadline, f'no output for the state {key}'
            self.publisher.publish(msg)
        return {topic: self.received[topic][key] for topic in TOPICS}

    def call(self, client, request, timeout: float = 10.0):
        assert client.wait_for_service(timeout_sec=timeout)
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout)
        return future.result()

    def update(self, values: dict):
        request = SetParametersAtomically.Request(parameters=[
            Parameter(name, Parameter.Type.DOUBLE_ARRAY, list(v)).to_parameter_msg()
            if isinstance(v, (list, tuple)) else
            Parameter(name, value=v).to_parameter_msg()
            for name, v in values.items()])
        return self.call(self.update_client, request).result

    def close(self):
        if self._closed:
            return
        self._closed = True
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def error_parameters(errors) -> dict:
    return {name: errors[:, k].tolist()
            for k, name in enumerate(['errors.theta', 'errors.d', 'errors.a',
                                      'errors.alpha', 'errors.beta'])}


def write_errors(path, robot, errors):
    write_yaml_atomic(str(path), errors_to_yaml_dict(robot, errors))
    return load_errors(str(path), robot)


class Setup:
    """What the module's node runs with; ``errors`` follows accepted updates."""

    robot = load_robot(robot_path('puma600'))
    names = [PREFIX + n for n in robot.joint_names]


@pytest.fixture(scope='module')
def running(tmp_path_factory):
    directory = tmp_path_factory.mktemp('scrpe_node')
    setup = Setup()
    signs = np.where(np.arange(30).reshape(6, 5) % 3 == 1, -1.0, 1.0)
    setup.errors_file = directory / 'errors.yaml'
    setup.errors = write_errors(setup.errors_file, setup.robot, 1e-3 * signs)
    setup.process = NodeProcess({
        'robot': 'puma600', 'errors_file': str(setup.errors_file), 'order': 2,
        'cache_dir': str(directory / 'cache'), 'base_frame': BASE_FRAME,
        'joint_prefix': PREFIX, 'persist_errors': 'true', 'status_period': 0.2,
        'max_error_length': MAX_LENGTH, 'max_error_angle': MAX_ANGLE}, DOMAIN)
    previous = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    setup.client = Client(DOMAIN)
    try:
        assert setup.process.wait_for('ready:', 90), setup.process.output()
        assert setup.client.spin_until(
            lambda: setup.client.publisher.get_subscription_count() > 0
            and all(s.get_publisher_count() > 0 for s in setup.client.subscriptions))
        setup.client.correct(setup.names, np.zeros(6), timeout=30)
        yield setup
    finally:
        setup.client.close()
        setup.rc = setup.process.stop()
        if previous is None:
            del os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = previous


def rotation(q) -> np.ndarray:
    """Quaternion message -> rotation matrix (independent of the package)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def position(p) -> np.ndarray:
    return np.array([p.x, p.y, p.z])


def vector(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def check_outputs(out: dict, robot, q, errors, key=None):
    """Every output of one state against the exact kinematics."""
    nominal = exact_pose(robot, q)
    actual = exact_pose(robot, q, errors)
    corrected, nominal_msg = out['corrected_pose'], out['nominal_pose']
    for msg in (corrected, nominal_msg, out['pose_error']):
        assert msg.header.frame_id == BASE_FRAME
        if key is not None:
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == key
    assert np.abs(position(nominal_msg.pose.position) - nominal[:3, 3]).max() < 1e-12
    assert np.abs(rotation(nominal_msg.pose.orientation) - nominal[:3, :3]).max() < 1e-12
    assert np.abs(position(corrected.pose.position) - actual[:3, 3]).max() < 1e-6
    assert np.abs(rotation(corrected.pose.orientation) - actual[:3, :3]).max() < 1e-6
    linear = vector(out['pose_error'].twist.linear)
    angular = vector(out['pose_error'].twist.angular)
    assert np.abs(linear - (position(corrected.pose.position)
                            - position(nominal_msg.pose.position))).max() < 1e-12
    relative = actual[:3, :3] @ nominal[:3, :3].T
    skew = 0.5 * np.array([relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0],
                           relative[1, 0] - relative[0, 1]])
    assert np.abs(angular - skew).max() < 1e-6
    magnitude = out['error_magnitude']
    assert [d.label for d in magnitude.layout.dim] == [MAGNITUDE_LAYOUT_LABEL]
    assert magnitude.layout.dim[0].size == 2
    assert np.allclose(magnitude.data, [np.linalg.norm(linear), np.linalg.norm(angular)],
                       rtol=1e-12, atol=0)
    assert abs(magnitude.data[0] - np.linalg.norm(actual[:3, 3] - nominal[:3, 3])) < 1e-6
    return linear


def test_corrected_pose_matches_the_exact_perturbed_kinematics(running):
    rng = np.random.default_rng(7)
    for q in rng.uniform(-math.pi, math.pi, size=(4, 6)):
        key, _ = running.client.publish(running.names, q)
        assert running.client.spin_until(lambda: running.client.has_all(key))
        out = {topic: running.client.received[topic][key] for topic in TOPICS}
        linear = check_outputs(out, running.robot, q, running.errors, key)
        # 1 mm errors on six links: the correction itself is of millimetres.
        assert 1e-4 < np.linalg.norm(linear) < 1e-2


def test_joints_in_any_order_with_extra_joints(running):
    q = np.array([0.3, -1.1, 0.7, 2.0, -0.4, 1.3])
    order = [4, 1, 5, 0, 3, 2]
    names = [running.names[i] for i in order] + ['gripper', 'joint1']
    positions = [q[i] for i in order] + [0.5, 9.0]
    names.insert(3, 'conveyor')
    positions.insert(3, -7.0)
    out = running.client.correct(names, positions)
    check_outputs(out, running.robot, q, running.errors)


def test_partial_joint_states_merge_by_name(running):
    """An arm whose joints come in two messages, a gripper's own JointState, a stale joint."""
    client, names = running.client, running.names
    logged = len(running.process.lines)
    sec = client.stamp().sec

    def at(ms):
        return Time(sec=sec, nanosec=ms * 1_000_000)

    q = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.6])
    gripper, _ = client.publish(['gripper'], [0.04], stamp=at(1))
    # Joints 4-6 were last set a second ago (the previous test's stamp): stale.
    stale, _ = client.publish(names[:3], q[:3], stamp=at(2))
    whole, _ = client.publish(names[3:] + ['gripper'], list(q[3:]) + [0.05], stamp=at(3))
    assert client.spin_until(lambda: client.has_all(whole))
    check_outputs({t: client.received[t][whole] for t in TOPICS}, running.robot, q,
                  running.errors, whole)
    # Each message that updates a robot joint gives the merged state ...
    q2 = q.copy()
    q2[1] = 0.25
    one, _ = client.publish(names[1:2], q2[1:2], stamp=at(400))
    assert client.spin_until(lambda: client.has_all(one))
    check_outputs({t: client.received[t][one] for t in TOPICS}, running.robot, q2,
                  running.errors, one)
    # ... until a joint's value is older than max_joint_age (0.5 s): joint 6 is from 3 ms.
    late, _ = client.publish(names[:5], q2[:5], stamp=at(600))
    after, _ = client.publish(names, q, stamp=at(610))
    assert client.spin_until(lambda: client.has_all(after))
    # Outputs of the earlier states would have come before those of ``after``: one
    # publisher per topic, in the order the node took the states.
    for topic in TOPICS:
        assert gripper not in client.received[topic] and stale not in client.received[topic]
        assert late not in client.received[topic]
    # None of these is a bad joint state: nothing is logged about them.
    assert 'joint state ignored' not in ''.join(running.process.lines[logged:])


@pytest.mark.parametrize('names, positions, problem', [
    (Setup.names, [0.1, 0.2, math.nan, 0.4, 0.5, 0.6],
     'non-finite position for ' + PREFIX + 'joint3'),
    (Setup.names, [0.1, 0.2, 0.3, 0.4, math.inf, 0.6],
     'non-finite position for ' + PREFIX + 'joint5'),
    (Setup.names, [0.1] * 5, '6 names but 5 positions'),
    (Setup.names, [], 'no positions (6 names; only velocities or efforts?)'),
    (Setup.names + Setup.names[1:2], [0.1] * 7, 'joint named twice: ' + Setup.names[1]),
])
def test_a_bad_joint_state_publishes_nothing(running, names, positions, problem):
    client = running.client
    counts = dict(client.counts)
    logged = len(running.process.lines)
    bad, _ = client.publish(names, positions)
    q = np.array([0.2, 0.1, -0.3, 0.5, 0.6, -0.7])
    key, _ = client.publish(running.names, q)
    assert client.spin_until(lambda: client.has_all(key))
    client.spin_until(lambda: False, 0.2)
    for topic in TOPICS:
        assert bad not in client.received[topic]
        assert client.counts[topic] == counts[topic] + 1, topic
    check_outputs({t: client.received[t][key] for t in TOPICS}, running.robot, q,
                  running.errors, key)
    # Throttled per problem: each distinct one is logged.
    assert running.process.wait_for(f'joint state ignored: {problem}', 5, since=logged), \
        running.process.output()
    assert running.process.process.poll() is None


def test_status_lines_report_the_corrected_pose(running):
    client = running.client
    q = np.array([0.5, 0.4, 0.3, 0.2, 0.1, 0.0])
    out = client.correct(running.names, q)
    count = len(running.process.lines)

    def status_lines():
        return [s for s in running.process.lines[count:] if 'corrected position' in s]
    assert client.spin_until(status_lines, 5.0)
    line = status_lines()[0]
    corrected = position(out['corrected_pose'].pose.position)
    expected = '[' + ' '.join(f'{v:.4f}' for v in corrected) + '] m'
    assert expected in line
    assert f'position error {out["error_magnitude"].data[0] * 1e3:.3f} mm' in line
    assert 'states/s' in line


def test_an_accepted_update_takes_effect_and_is_persisted(running):
    client = running.client
    rng = np.random.default_rng(3)
    new = np.column_stack([rng.uniform(-MAX_ANGLE, MAX_ANGLE, 6) / 10,
                           rng.uniform(-MAX_LENGTH, MAX_LENGTH, (6, 2)) / 10,
                           rng.uniform(-MAX_ANGLE, MAX_ANGLE, (6, 2)) / 10])
    result = client.update(error_parameters(new))
    assert result.successful, result.reason
    q = np.array([-0.3, 0.8, 0.2, -1.0, 0.9, 0.4])
    check_outputs(client.correct(running.names, q), running.robot, q, new)
    stored = load_errors(str(running.errors_file), running.robot)
    assert np.allclose(stored, new, rtol=1e-10, atol=1e-15)
    # The file is in the robot file's units: degrees for puma600's angles.
    raw = yaml.safe_load(running.errors_file.read_text())
    assert raw['errors'][0]['theta'] == pytest.approx(math.degrees(new[0, 0]), rel=1e-10)
    running.errors = stored

    partial = running.errors.copy()
    partial[:, 1] = [1e-4, -2e-4, 3e-4, -4e-4, 5e-4, -6e-4]
    result = client.update({'errors.d': partial[:, 1].tolist()})
    assert result.successful, result.reason
    check_outputs(client.correct(running.names, q), running.robot, q, partial)
    running.errors = load_errors(str(running.errors_file), running.robot)
    assert np.allclose(running.errors, partial, rtol=1e-10, atol=1e-15)


def refused_updates():
    good = [0.0] * 6
    return [
        ({'errors.theta': [0.0] * 5}, 'must have 6 values'),
        ({'errors.a': [0.0, 0.0, math.nan, 0.0, 0.0, 0.0]}, 'finite'),
        ({'errors.alpha': [math.inf] + good[1:]}, 'finite'),
        ({'errors.gamma': good}, 'unknown parameter'),
        ({'order': 1}, 'unknown parameter'),
        ({'errors.d': [0.0, 0.0, 0.0, 2 * MAX_LENGTH, 0.0, 0.0]}, 'max_error_length'),
        ({'errors.beta': [0.0, -2 * MAX_ANGLE, 0.0, 0.0, 0.0, 0.0]}, 'max_error_angle'),
        ({'errors.theta': good, 'errors.d': [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]}, 'beyond'),
        ({'errors.theta': 0.5}, 'type'),
        # puma600 has no masses: no gravity torques for a load term.
        ({'errors.gravity_load': [0.0, 1e-5, 0.0, 0.0, 0.0, 0.0]}, 'has no masses'),
        ({'errors.d': [1e-4] * 6, 'errors.gravity_load': [1e-6] * 6}, 'has no masses'),
    ]


@pytest.mark.parametrize('values, reason', refused_updates())
def test_a_refused_update_changes_nothing(running, values, reason):
    client = running.client
    before = running.errors_file.read_text()
    result = client.update(values)
    assert not result.successful
    assert reason in result.reason
    q = np.array([1.0, -0.5, 0.25, 0.3, -0.2, 0.1])
    check_outputs(client.correct(running.names, q), running.robot, q, running.errors)
    assert running.errors_file.read_text() == before


def test_an_update_that_cannot_be_persisted_is_refused(running):
    """persist_errors: an update the node cannot write back is refused, not only logged."""
    client = running.client
    # What the node persists names its robot: an update of its own (the current values
    # again) makes the node write the file, so the test holds alone too.
    result = client.update({'errors.d': running.errors[:, 1].tolist()})
    assert result.successful, result.reason
    raw = yaml.safe_load(running.errors_file.read_text())
    assert (raw['robot'], raw['fingerprint']) == ('puma600', robot_fingerprint(running.robot))
    directory = running.errors_file.parent
    moved = directory.with_name(directory.name + '_moved')
    directory.rename(moved)
    try:
        result = client.update({'errors.d': [1e-4] * 6})
    finally:
        moved.rename(directory)
    assert not result.successful
    assert result.reason == (f'{running.errors_file}: no such directory {directory}: errors '
                             'could not be persisted (persist_errors)')
    q = np.array([0.2, -0.4, 0.6, -0.8, 1.0, -1.2])
    check_outputs(client.correct(running.names, q), running.robot, q, running.errors)
    assert np.allclose(load_errors(str(running.errors_file), running.robot), running.errors,
                       rtol=1e-10, atol=1e-15)


def test_the_standard_parameter_service_validates_too(running):
    client = running.client
    request = SetParameters.Request(parameters=[
        Parameter('errors.a', Parameter.Type.DOUBLE_ARRAY,
                  [0.0, math.nan, 0.0, 0.0, 0.0, 0.0]).to_parameter_msg(),
        Parameter('order', value=1).to_parameter_msg()])
    results = client.call(client.set_client, request).results
    assert not results[0].successful and 'finite' in results[0].reason
    assert not results[1].successful and 'read-only' in results[1].reason
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    check_outputs(client.correct(running.names, q), running.robot, q, running.errors)


def run_failing(parameters: dict, timeout: float = 60.0, extra=()):
    process = NodeProcess(parameters, SIGNAL_DOMAIN, extra)
    rc = process.process.wait(timeout)
    process._reader.join(5.0)
    return rc, [line for line in process.lines if line.strip()]


@pytest.mark.parametrize('parameters, words', [
    ({'robot': '/nonexistent/robot.yaml'}, ['no such robot file']),
    ({'robot': 'no_such_robot'}, ['no_such_robot', 'no such robot file']),
    ({'robot': 'puma600', 'robot_description': 'x'}, ['robot or robot_description']),
    ({'robot_description': 'x'}, ['robot_description', 'not valid XML']),
    ({'robot': 'puma600', 'errors_file': errors_path('planar3')}, ['3 rows']),
    ({'robot': 'puma600', 'errors_file': '/nonexistent/errors.yaml'},
     ['no such error-parameter file']),
    ({'robot': 'puma600', 'errors_file': errors_path('puma600'),
      'max_error_angle': 0.0005}, ['beyond', 'max_error_angle']),
    ({'robot': 'puma600', 'persist_errors': 'true'}, ['errors_file']),
    ({'robot': 'ur5e', 'errors_file': errors_path('puma600')},
     ["made for robot 'puma600'", "not for 'ur5e'", 'nominal parameters or units differ']),
    # A place not even root can write (the node runs as root here).
    ({'robot': 'puma600', 'errors_file': '/proc/self/errors.yaml', 'persist_errors': 'true'},
     ['/proc/self/errors.yaml: cannot write in /proc/self', 'persist_errors']),
    ({'robot': 'puma600', 'order': 3}, ['order']),
    ({'robot': 'puma600', 'qos_overrides./joint_states.subscription.reliability': 'bogus'},
     ['Unexpected QoS override for policy `reliability`: `bogus`']),
    # Depths rmw cannot take (an OverflowError, a TypeError, an RCLError traceback).
    ({'robot': 'puma600', 'qos_overrides./joint_states.subscription.depth': -1},
     ['qos_overrides./joint_states.subscription.depth is -1: a depth is an integer '
      'from 1 to 1000000']),
    ({'robot': 'puma600', 'qos_overrides./joint_states.subscription.depth': 100000000000},
     ['qos_overrides./joint_states.subscription.depth is 100000000000: a depth']),
    ({'robot': 'puma600', 'qos_overrides./scrpe_node/nominal_pose.publisher.depth': 0},
     ['qos_overrides./scrpe_node/nominal_pose.publisher.depth is 0: a depth']),
])
def test_a_bad_start_exits_with_one_line(parameters, words):
    rc, lines = run_failing(parameters)
    assert rc == 2
    assert len(lines) == 1, lines
    assert lines[0].startswith('scrpe_node: error: ')
    for word in words:
        assert word in lines[0]


@pytest.mark.parametrize('extra, message', [
    (['-p', 'errors.d:=[0.1,0,0]'], "scrpe_node: error: bad --ros-args: Couldn't parse "
                                    "parameter override rule: '-p errors.d:=[0.1,0,0]'"),
    (['--bogus'], "scrpe_node: error: unknown --ros-args argument '--bogus'"),
])
def test_malformed_ros_args_are_one_line(extra, message):
    rc, lines = run_failing({'robot': 'planar3'}, extra=extra)
    assert rc == 2
    assert len(lines) == 1 and lines[0].startswith(message), lines


@pytest.mark.parametrize('command', ['scrpe_node', 'scrpe_demo'])
def test_the_executables_print_help(command):
    script = module_command(command)
    result = subprocess.run(script + ['--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stderr == ''
    assert result.stdout.startswith(f'usage: {command} --ros-args ')
    assert 'robot ' in result.stdout and 'joint_prefix' in result.stdout


def test_integer_values_for_double_parameters_are_accepted(tmp_path):
    robot = load_robot(robot_path('planar3'))
    errors = np.zeros((3, 5))
    errors[1, 0] = 0.5  # rad: beyond the default bound 0.1, within max_error_angle:=1
    errors[0, 2] = 0.002  # m of a1, which the integer errors.a override sets to zero
    write_errors(tmp_path / 'errors.yaml', robot, errors)
    process = NodeProcess({'robot': 'planar3', 'order': 1, 'cache_dir': str(tmp_path),
                           'errors_file': str(tmp_path / 'errors.yaml'),
                           'max_error_angle': 1, 'status_period': 2,
                           'errors.a': '[0, 0, 0]'}, SIGNAL_DOMAIN)
    client = Client(SIGNAL_DOMAIN)
    try:
        assert process.wait_for('ready:', 60), process.output()
        response = client.call(client.node.create_client(
            GetParameters, '/scrpe_node/get_parameters'), GetParameters.Request(
                names=['max_error_angle', 'status_period', 'errors.a']))
        assert [(v.type, parameter_value_to_python(v)) for v in response.values] == [
            (Parameter.Type.DOUBLE.value, 1.0), (Parameter.Type.DOUBLE.value, 2.0),
            (Parameter.Type.DOUBLE_ARRAY.value, [0.0, 0.0, 0.0])]
        # The outputs are those of the file's errors with a1 = 0 (the model's, first
        # order: 0.5 rad is far outside the small-error range).
        q = np.array([0.3, -0.6, 0.9])
        out = client.correct(list(robot.joint_names), q, timeout=30)
        model = load_compiled_model(robot, 1, cache_dir=str(tmp_path))
        expected = errors.copy()
        expected[0, 2] = 0.0

        def corrected(used):
            T, dT = model.pose_and_delta(q, used)
            return (T + dT)[:3, 3]
        got = position(out['corrected_pose'].pose.position)
        assert np.abs(got - corrected(expected)).max() < 1e-9
        assert np.abs(got - corrected(errors)).max() > 1e-3  # the file's a1 would show
    finally:
        client.close()
        assert process.stop(signal.SIGINT) == 0, process.output()


def test_waiting_for_joint_states_is_throttled(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = free_domain()
    process = NodeProcess({'robot': 'planar3', 'order': 1, 'status_period': 0.1,
                           'cache_dir': str(tmp_path)}, domain)
    client = Client(domain)
    reports = []
    client.node.create_subscription(DiagnosticArray, '/diagnostics', reports.append,
                                    QoSProfile(depth=100))
    try:
        assert process.wait_for('waiting for joint states', 60), process.output()
        # Twenty status periods (each one a /diagnostics report) after the first line.
        first = len(reports)
        assert client.spin_until(lambda: len(reports) >= first + 20, 60), len(reports)
    finally:
        client.close()
        process.stop(signal.SIGINT)
    # One line per throttle period (5 s) of the node's clock, however slow the machine.
    stamps = [float(re.search(r'\[(\d+\.\d+)\]', line).group(1))
              for line in process.lines if 'waiting for joint states' in line]
    assert stamps and all(b - a > 4.9 for a, b in zip(stamps, stamps[1:])), \
        process.output()


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_a_signal_ends_the_node_cleanly(tmp_path, sig):
    process = NodeProcess({'robot': 'planar3', 'order': 1, 'status_period': 0.1,
                           'cache_dir': str(tmp_path)}, SIGNAL_DOMAIN)
    assert process.wait_for('waiting for joint states', 60), process.output()
    rc = process.stop(sig)
    assert rc == 0, process.output()
    assert 'Traceback' not in process.output()


def test_the_demo_trajectory_stays_in_range_and_is_smooth():
    robot = parse_robot('mixed', {'joints': [
        {'type': 'revolute', 'theta': 0, 'd': 0, 'a': 0.3, 'alpha': 0},
        {'type': 'prismatic', 'theta': 0, 'd': 0, 'a': 0, 'alpha': 0},
        {'type': 'revolute', 'theta': 0, 'd': 0, 'a': 0.2, 'alpha': 0}]})
    times = np.linspace(0.0, 60.0, 3001)
    positions = np.array([trajectory(robot, t)[0] for t in times])
    assert np.abs(positions[:, [0, 2]]).max() <= REVOLUTE_AMPLITUDE
    assert np.abs(positions[:, [0, 2]]).max() > 0.95 * REVOLUTE_AMPLITUDE
    assert positions[:, 1].min() >= 0.0
    assert positions[:, 1].max() <= 2 * PRISMATIC_AMPLITUDE
    h = 1e-6
    for t in (0.0, 1.7, 12.3):
        velocity = trajectory(robot, t)[1]
        numeric = (trajectory(robot, t + h)[0] - trajectory(robot, t - h)[0]) / (2 * h)
        assert np.allclose(velocity, numeric, rtol=1e-6, atol=1e-8)
    # Different frequencies: the joints do not move in lockstep.
    assert abs(np.corrcoef(positions[:, 0], positions[:, 2])[0, 1]) < 0.5


def test_the_demo_publishes_the_trajectory_with_stamps():
    """scrpe_demo's states: prefixed names, and stamps that agree with the motion."""
    command = module_command('scrpe_demo')
    env = dict(os.environ, ROS_DOMAIN_ID=str(DEMO_DOMAIN),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    demo = subprocess.Popen(command + ['--ros-args', '-p', 'robot:=puma600', '-p',
                                       'rate:=100', '-p', f'joint_prefix:={PREFIX}'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DEMO_DOMAIN,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('scrpe_demo_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    states = []
    node.create_subscription(JointState, 'joint_states', states.append, 100)
    try:
        deadline = time.monotonic() + 30
        while len(states) < 20 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        demo.terminate()
        rc = demo.wait(15)
    assert rc == 0, demo.stderr.read()
    assert len(states) >= 20
    assert all(list(s.name) == Setup.names for s in states)
    t = np.array([s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in states])
    q = np.array([s.position for s in states])
    v = np.array([s.velocity for s in states])
    assert np.all(np.diff(t) > 0)
    assert np.abs(q).max() <= REVOLUTE_AMPLITUDE
    # Velocity is the derivative of position along the stamps (trapezoid rule), over
    # consecutive states one period (100 Hz) apart: on a loaded machine a state can be
    # late or lost (best effort), and over a longer gap the trapezoid rule's own error
    # (dt^2 times the motion's third derivative) exceeds the tolerance.
    dt = np.diff(t)[:, None]
    one_period = dt[:, 0] < 1.5 / 100
    assert one_period.sum() >= 10, dt[:, 0]
    assert np.allclose((np.diff(q, axis=0) / dt)[one_period],
                       (0.5 * (v[1:] + v[:-1]))[one_period], atol=2e-3)
    assert np.abs(v).max() > 0.05


def test_the_module_node_exits_cleanly_under_traffic(running):
    """Placed last: SIGTERM the shared node while it is busy with joint states."""
    for k in range(200):
        running.client.publish(running.names, np.full(6, 0.001 * k))
    rc = running.process.stop(signal.SIGTERM)
    assert rc == 0, running.process.output()
    assert 'Traceback' not in running.process.output()


class InProcess:
    """ScrpeNode and a test node (``other``) in one context, on one EventsExecutor."""

    def __init__(self, node, other, executor):
        self.node, self.other, self.executor = node, other, executor

    def spin_until(self, predicate, timeout: float = 60.0) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()


@contextlib.contextmanager
def in_process_node(tmp_path, listener: str = 'scrpe_node_test', **parameters):
    """
    Yield an :class:`InProcess` ScrpeNode (order 1, no markers, no status report).

    ``parameters`` are more node parameters (``robot='puma600'``); everything is torn
    down in order afterwards.
    """
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain(),
               signal_handler_options=SignalHandlerOptions.NO)
    values = dict({'order': 1, 'cache_dir': str(tmp_path / 'cache'), 'marker_rate': 0.0,
                   'status_period': 3600.0}, **parameters)
    node = ScrpeNode(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in values.items()])
    other = rclpy.create_node(listener, context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    executor.add_node(other)
    try:
        yield InProcess(node, other, executor)
    finally:
        executor.shutdown()
        node.destroy_node()
        other.destroy_node()
        rclpy.try_shutdown(context=context)


def test_only_outputs_with_subscribers_are_written(tmp_path, monkeypatch):
    """A subscriber that comes later is served from then on; one that leaves is not."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    reliable = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE)
    # No status report within the test: the plan changes on the matched events.
    with in_process_node(tmp_path, 'scrpe_node_listener', robot='puma600') as running:
        node, other = running.node, running.other

        def spin_until(predicate, timeout=10.0):
            return running.spin_until(predicate, timeout)

        def written():
            return sorted(stop for _, _, _, stop in node._plan)

        assert written() == []  # nobody listens yet: nothing is written
        poses = []
        subscription = other.create_subscription(
            PoseStamped, '/scrpe_node/nominal_pose', poses.append, reliable)
        assert spin_until(lambda: written() == [14])  # nominal pose: record[7:14]
        publisher = other.create_publisher(JointState, 'joint_states', reliable)
        assert spin_until(lambda: publisher.get_subscription_count() > 0)
        q = np.array([0.1, -0.4, 0.3, 0.2, -0.5, 0.6])
        deadline = time.monotonic() + 30
        while not poses:  # re-sent until one comes back (discovery may still run)
            assert time.monotonic() < deadline, 'no nominal pose came back'
            publisher.publish(JointState(name=list(Setup.robot.joint_names),
                                         position=q.tolist()))
            spin_until(lambda: bool(poses), 2.0)
        nominal = exact_pose(Setup.robot, q)
        assert np.abs(position(poses[-1].pose.position) - nominal[:3, 3]).max() < 1e-12
        other.destroy_subscription(subscription)
        assert spin_until(lambda: written() == [])


@pytest.mark.parametrize('parameters, frame', [
    ({'robot': 'ur5e'}, 'base'),                     # the robot file's frames.base
    ({'robot': 'ur5e', 'base_frame': 'world'}, 'world'),
    ({'robot': 'puma600'}, 'base_link')])            # no frames: as before
def test_outputs_are_labelled_with_the_robots_base_frame(tmp_path, parameters, frame):
    domain = free_domain()
    process = NodeProcess(dict(parameters, cache_dir=str(tmp_path)), domain)
    client = None
    try:
        assert process.wait_for(f'outputs in frame {frame}', 90), process.output()
        client = Client(domain)
        robot = load_robot(robot_path(parameters['robot']))
        out = client.correct(robot.joint_names, [0.1] * robot.dof)
        assert {out[topic].header.frame_id for topic in TOPICS
                if topic != 'error_magnitude'} == {frame}
    finally:
        if client is not None:
            client.close()
        process.stop()

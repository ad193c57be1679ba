# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's parts without DDS: hot path, errors writer, later answers, model, commands.

The hot path gets serialised JointStates and writes CDR bytes to stand-in publishers;
they are decoded with rclpy and checked against the exact perturbed kinematics. The
model-holder test builds a ScrpeNode in this process (no traffic) and breaks a
replacement half way.
"""

import concurrent.futures
import contextlib
import sys
import threading
import time
import types
import warnings

from conftest import free_domain, robot_path
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
import pytest
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from scrpe_ros.correction.health import HealthLimits, StreamHealth
from scrpe_ros.correction.pose_corrector import PoseCorrector
from scrpe_ros.model.errors_file import errors_file_data
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model, load_joint_jacobian
from scrpe_ros.ros import later_answer, spin
from scrpe_ros.ros.command_compensation import CommandCompensator
from scrpe_ros.ros.error_parameters import ErrorsWriter
from scrpe_ros.ros.joint_state_path import JointStatePath
from scrpe_ros.ros.later_answer import answer_later, LaterAnswer, Resender
from scrpe_ros.ros.model_holder import Model, ModelHolder, ModelSettings
from scrpe_ros.ros.node import ScrpeNode
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_gravity_load import ERRORS, LOAD, own_pose, robot_text
import yaml


class StandInPublisher:
    """What the hot path needs of a publisher: publish(bytes), a subscription count."""

    def __init__(self, subscribers: int):
        self.subscribers = subscribers
        self.written = []

    def publish(self, raw: bytes) -> None:
        self.written.append(raw)

    def get_subscription_count(self) -> int:
        return self.subscribers


@pytest.fixture(scope='module')
def planar3(tmp_path_factory):
    robot = load_robot(robot_path('planar3'))
    compiled = load_compiled_model(robot, 2, cache_dir=str(tmp_path_factory.mktemp('c')))
    return robot, compiled


def joint_state(names, q, sec=7, nanosec=9) -> bytes:
    msg = JointState(name=list(names), position=list(q))
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return serialize_message(msg)


def test_the_hot_path_writes_the_corrected_pose_of_each_state(planar3):
    robot, compiled = planar3
    errors = np.zeros((3, 5))
    errors[:, 0] = [1e-3, -2e-3, 1.5e-3]
    errors[:, 2] = [5e-4, -4e-4, 3e-4]
    corrector = PoseCorrector(robot, compiled, errors)
    outputs = [StandInPublisher(1), StandInPublisher(0), StandInPublisher(1),
               StandInPublisher(1)]
    health = StreamHealth(HealthLimits(0.005, 0.01, 1.0), time.monotonic())
    warnings = []
    path = JointStatePath(outputs, health, warnings.append)
    path.use(corrector, 'cell')
    assert [stop for _, _, _, stop in path.plan] == [7, 20, 22]  # nominal_pose unheard
    q = np.array([0.4, -0.7, 1.1])
    # Extra joints, any order: matched by name.
    path.on_joint_state(joint_state(['gripper', *reversed(robot.joint_names)],
                                    [9.0, *reversed(q)], 12, 345))
    corrected = deserialize_message(outputs[0].written[-1], PoseStamped)
    error = deserialize_message(outputs[2].written[-1], TwistStamped)
    magnitude = deserialize_message(outputs[3].written[-1], Float64MultiArray)
    assert outputs[1].written == []
    assert corrected.header.frame_id == 'cell'
    assert (corrected.header.stamp.sec, corrected.header.stamp.nanosec) == (12, 345)
    exact = exact_pose(robot, q, errors)
    nominal = exact_pose(robot, q)
    p = corrected.pose.position
    assert np.abs(np.array([p.x, p.y, p.z]) - exact[:3, 3]).max() < 1e-7
    dp = np.array([error.twist.linear.x, error.twist.linear.y, error.twist.linear.z])
    assert np.abs(dp - (exact[:3, 3] - nominal[:3, 3])).max() < 1e-7
    assert magnitude.data[0] == pytest.approx(np.linalg.norm(dp), rel=1e-12)
    # A subscriber comes to nominal_pose: written from the next state on.
    outputs[1].subscribers = 1
    path.refresh()
    path.on_joint_state(joint_state(robot.joint_names, q))
    nominal_msg = deserialize_message(outputs[1].written[-1], PoseStamped)
    n = nominal_msg.pose.position
    assert np.abs(np.array([n.x, n.y, n.z]) - nominal[:3, 3]).max() < 1e-12
    # A bad state: nothing written, counted, named once.
    before = [len(o.written) for o in outputs]
    path.on_joint_state(joint_state(robot.joint_names, [0.1, float('nan'), 0.2]))
    assert [len(o.written) for o in outputs] == before
    assert warnings == ['joint state ignored: non-finite position for ' + robot.joint_names[1]]
    assert health.report(time.monotonic()).rejected == 1
    # Inactive (lifecycle): nothing.
    path.active = False
    path.on_joint_state(joint_state(robot.joint_names, q))
    assert [len(o.written) for o in outputs] == before


def test_the_writer_writes_the_newest_and_answers_after_the_write():
    written, answers = [], []
    release = threading.Event()

    def write(robot, errors):
        release.wait(5.0)
        written.append(errors)

    writer = ErrorsWriter(write, lambda exc: f'failed: {exc}')
    try:
        writer.submit('robot', 1)
        deadline = time.monotonic() + 5
        while not writer._busy and time.monotonic() < deadline:  # the first write runs
            time.sleep(0.001)
        writer.after_written(lambda problem: answers.append((1, problem, list(written))))
        for k in (2, 3, 4):  # come during the first write: only the newest is written
            writer.submit('robot', k)
            writer.after_written(lambda problem, k=k: answers.append((k, problem,
                                                                      list(written))))
        assert answers == []
        release.set()
        assert writer.drain(5.0)
        deadline = time.monotonic() + 5
        while len(answers) < 4 and time.monotonic() < deadline:
            time.sleep(0.001)
        assert written == [1, 4]
        # Each answer came after a write that holds its update.
        assert answers == [(1, '', [1]), (2, '', [1, 4]), (3, '', [1, 4]), (4, '', [1, 4])]
        # Nothing waiting: answered at once.
        writer.after_written(lambda problem: answers.append(('now', problem)))
        assert answers[-1] == ('now', '')
    finally:
        release.set()
        writer.stop()


def test_a_failed_write_is_answered_with_its_reason():
    def write(robot, errors):
        raise PermissionError(13, 'Permission denied')

    writer = ErrorsWriter(write, lambda exc: f'errors.yaml: cannot write: {exc.strerror}')
    answers = []
    try:
        writer.submit('robot', 1)
        writer.after_written(answers.append)
        deadline = time.monotonic() + 5
        while not answers and time.monotonic() < deadline:
            time.sleep(0.001)
        assert answers == ['errors.yaml: cannot write: Permission denied']
    finally:
        writer.stop()


class StandInService:
    """send_response as rmw_fastrtps does it: dropped, with a warning, ``drops`` times."""

    def __init__(self, drops: int = 0):
        self.sent = []
        self.drops = drops

    def send_response(self, response, header):
        if self.drops:
            self.drops -= 1
            warnings.warn('failed to send response (timeout): client will not receive '
                          'response, at /project/src/rmw_response.cpp:153', RuntimeWarning)
            return
        self.sent.append((response, header))


class StandInLog:
    def __init__(self):
        self.warnings = []
        self.errors = []

    def warning(self, text, **throttle):
        self.warnings.append(text)

    def error(self, text, **throttle):
        self.errors.append(text)


@pytest.fixture
def resender():
    log = StandInLog()
    resender = Resender(log)
    resender.log = log
    yield resender
    resender.stop()


@pytest.mark.parametrize('answer_first', [False, True])
def test_a_later_answer_is_sent_once_both_sides_are_ready(answer_first, resender):
    service = StandInService()
    answer_later(service, resender)
    service.send_response('now', 'h0')  # a plain response goes out as before
    later = LaterAnswer('filled')
    if answer_first:
        later.send()
        assert service.sent == [('now', 'h0')]
    service.send_response(later, 'h1')  # what the executor does after the callback
    if not answer_first:
        assert service.sent == [('now', 'h0')]
        later.send()
    assert service.sent == [('now', 'h0'), ('filled', 'h1')]


def test_a_dropped_answer_is_sent_again_until_it_goes(resender, monkeypatch):
    """An answer rmw drops (its caller is not matched yet) is sent again."""
    monkeypatch.setattr(later_answer, 'RESEND_PERIOD_S', 0.001)
    service = StandInService(drops=3)
    answer_later(service, resender)
    answer_later(service, resender)  # twice: still one wrapper
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        service.send_response('answer', 'h1')
        deadline = time.monotonic() + 5
        while not service.sent and time.monotonic() < deadline:
            time.sleep(0.001)
    assert service.sent == [('answer', 'h1')] and service.drops == 0
    assert [str(w.message) for w in caught] == []  # the drops were handled, not shown
    assert resender.log.warnings == []
    # Another warning of the send is shown as it was.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        later_answer.try_send(lambda r, h: warnings.warn('other', UserWarning), 'x', 'h')
    assert [str(w.message) for w in caught] == ['other']


@pytest.mark.ros
def test_a_failed_replacement_leaves_the_old_model_whole(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain(),
               signal_handler_options=SignalHandlerOptions.NO)
    node = ScrpeNode(context=context, parameter_overrides=[
        Parameter('robot', value='planar3'), Parameter('order', value=1),
        Parameter('cache_dir', value=str(tmp_path)), Parameter('marker_rate', value=0.0)])
    try:
        robot, corrector, plan = node._robot, node._corrector, node._plan
        other = load_robot(robot_path('puma600'))

        def broken(_robot):
            raise ValueError('cannot derive this one')

        monkeypatch.setattr(node._holder, 'load', broken)
        with pytest.raises(ValueError, match='cannot derive this one'):
            node._install(other)
        assert node._robot is robot and node._corrector is corrector
        assert node._plan == plan and node._holder.model.robot is robot
        # Errors are still checked against the old robot: three values each.
        result = node.set_parameters([Parameter('errors.d', Parameter.Type.DOUBLE_ARRAY,
                                                [1e-4, 0.0, 0.0])])[0]
        assert result.successful, result.reason
        assert node._corrector.errors[robot.layout.column('d')].tolist() == [1e-4, 0.0, 0.0]
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


class StandInNode:
    """What the command compensator needs of a node: a logger and a context."""

    def __init__(self):
        self.log = StandInLog()
        self.context = types.SimpleNamespace(ok=lambda: True)

    def get_logger(self):
        return self.log


class Answers:
    """A stand-in publisher of JointStates that can be waited on."""

    def __init__(self):
        self.sent = []
        self._condition = threading.Condition()

    def publish(self, msg: JointState) -> None:
        with self._condition:
            self.sent.append(msg)
            self._condition.notify_all()

    def wait_for(self, count: int, timeout: float = 30.0) -> bool:
        with self._condition:
            return self._condition.wait_for(lambda: len(self.sent) >= count, timeout)


class Counter:
    """A count that can be waited on (from any thread)."""

    def __init__(self):
        self.count = 0
        self._condition = threading.Condition()

    def add(self) -> None:
        with self._condition:
            self.count += 1
            self._condition.notify_all()

    def wait(self, count: int, timeout: float) -> bool:
        with self._condition:
            return self._condition.wait_for(lambda: self.count >= count, timeout)


class Loading(concurrent.futures.Future):
    """A Jacobian still loading: counts the times it was asked for (``asked``)."""

    def __init__(self):
        super().__init__()
        self.asked = Counter()

    def result(self, timeout=None):
        try:
            return super().result(timeout)
        finally:
            self.asked.add()


@pytest.fixture(scope='module')
def puma(tmp_path_factory):
    robot = load_robot(robot_path('puma600'))
    cache = str(tmp_path_factory.mktemp('c'))
    compiled = load_compiled_model(robot, 2, cache_dir=cache)
    return robot, compiled, load_joint_jacobian(robot, 1, cache_dir=cache)


def command(names, q, sec) -> JointState:
    msg = JointState(name=list(names), position=[float(v) for v in q],
                     velocity=[0.25] * len(names), effort=[1.5] * len(names))
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, 3
    return msg


def test_a_joint_command_is_answered_with_the_compensated_joints(puma):
    robot, compiled, joint_jacobian = puma
    errors = 1e-3 * np.random.default_rng(5).choice([-1.0, 1.0], size=(6, 5))
    corrector = PoseCorrector(robot, compiled, errors)
    jacobian = Loading()  # still loading when the command comes
    holder = types.SimpleNamespace(model=Model(robot, corrector, jacobian))
    node, answers, rejected = StandInNode(), Answers(), []
    compensator = CommandCompensator(node, holder, answers, rejected.append)
    try:
        q_c = np.array([0.3, -0.6, 0.4, 0.9, -0.7, 0.2])
        order = [2, 5, 0, 4, 1, 3]
        names = ['finger'] + [robot.joint_names[k] for k in order]
        compensator.on_joint_command(command(names, [0.02, *q_c[order]], 31))
        # It waits for the Jacobian: the worker has asked for it twice, and no answer.
        assert jacobian.asked.wait(2, 30.0)
        assert answers.sent == []
        jacobian.set_result(joint_jacobian)
        assert answers.wait_for(1)
        answer = answers.sent[0]
        assert list(answer.name) == names
        assert (answer.header.stamp.sec, answer.header.stamp.nanosec) == (31, 3)
        assert answer.position[0] == 0.02  # a joint the model does not have: as sent
        assert list(answer.velocity) == [0.25] * 7 and list(answer.effort) == [1.5] * 7
        q = np.empty(6)
        q[order] = answer.position[1:]
        target = exact_pose(robot, q_c)
        reached = exact_pose(robot, q, errors)
        assert np.linalg.norm(exact_pose(robot, q_c, errors)[:3, 3] - target[:3, 3]) > 1e-3
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-6
        assert np.abs(reached[:3, :3] - target[:3, :3]).max() < 1e-6
        # A bad command: named, not answered; an inactive compensator answers nothing.
        compensator.on_joint_command(command(robot.joint_names[:5], q_c[:5], 32))
        assert rejected == ['joint command ignored: missing joint joint6']
        compensator.active = False
        compensator.on_joint_command(command(robot.joint_names, q_c, 33))
        # Neither was handed to the worker (it runs in order: the next answer is 34's).
        compensator.active = True
        compensator.on_joint_command(command(robot.joint_names, q_c, 34))
        assert answers.wait_for(2)
        assert [m.header.stamp.sec for m in answers.sent] == [31, 34]
        assert node.log.warnings == [] and node.log.errors == []
    finally:
        compensator.stop()


def test_a_command_is_not_compensated_when_the_jacobian_failed(puma):
    robot, compiled, _ = puma
    jacobian = concurrent.futures.Future()
    jacobian.set_exception(OSError('cache unreadable'))
    corrector = PoseCorrector(robot, compiled, np.zeros((6, 5)))
    holder = types.SimpleNamespace(model=Model(robot, corrector, jacobian))
    node, answers = StandInNode(), Answers()
    compensator = CommandCompensator(node, holder, answers, node.log.warning)
    try:
        compensator.on_joint_command(command(robot.joint_names, [0.1] * 6, 34))
        # Refused before the worker: nothing runs or waits there, nothing was answered.
        assert compensator._worker.idle() and answers.sent == []
        assert node.log.warnings == ['joint command ignored: the compensation Jacobian '
                                     'could not be loaded (cache unreadable)']
    finally:
        compensator.stop()


@pytest.mark.ros
def test_the_events_executor_is_kept_alive_after_its_node_stops(monkeypatch):
    """The node's executor outlives its spin (its destructor could abort the process)."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain(),
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('spun', context=context)
    node.create_subscription(JointState, 'joint_states', lambda message: None, 10)
    ticks = []

    def tick():
        ticks.append(time.monotonic())
        if len(ticks) == 3:
            context.try_shutdown()  # as Ctrl-C does
    node.create_timer(0.05, tick)
    before = list(spin.RETIRED_EXECUTORS)
    try:
        # Ended by the shutdown: as the loop sees it, or in the middle of a spin.
        with contextlib.suppress(ExternalShutdownException):
            spin.spin_events(node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert len(ticks) == 3
    (executor,) = [e for e in spin.RETIRED_EXECUTORS if not any(e is b for b in before)]
    # The list, the reference that outlives finalization, this name and the argument.
    assert sys.getrefcount(executor) >= 4


def test_a_new_load_term_reaches_the_poses_and_the_compensation(tmp_path):
    """One set_errors: the corrector and the compensation's Jacobian take the new term."""
    robot_file = tmp_path / 'loaded4.yaml'
    robot_file.write_text(robot_text())
    robot = load_robot(str(robot_file))
    holder = ModelHolder(ModelSettings(2, str(tmp_path / 'cache'), '', 1.0), print)
    model = holder.make(robot, holder.load(robot), ERRORS, LOAD)
    holder.use(model)
    new_load = {'j2': -2e-5, 'j4': 1.5e-5}
    new = ERRORS.copy()
    new[:, 2] = [-1e-4, 2e-4, -3e-4, 1e-4]
    holder.set_errors(new, new_load)
    assert holder.model.corrector is model.corrector  # the merged joint states stay
    q = np.array([0.4, -1.2, 0.15, 0.8])
    np.testing.assert_allclose(holder.corrector.record(q.tolist())[:3],
                               own_pose(q, new_load, new)[:3, 3], rtol=0, atol=1e-9)
    assert holder.model.jacobian.result(60).gravity_load == new_load
    answers = Answers()
    compensator = CommandCompensator(StandInNode(), holder, answers, print)
    try:
        q_c = np.array([0.3, -0.9, 0.1, 0.6])
        compensator.on_joint_command(command(robot.joint_names, q_c, 41))
        assert answers.wait_for(1)
        reached = own_pose(np.array(answers.sent[0].position), new_load, new)
        target = own_pose(q_c, {}, np.zeros((4, 5)))
        assert np.linalg.norm(own_pose(q_c, new_load, new)[:3, 3] - target[:3, 3]) > 1e-4
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-6
    finally:
        compensator.stop()
    # Without a term: the plain model and Jacobian again, no per-state torques.
    holder.set_errors(new, {})
    assert holder.corrector.compiled is model.compiled
    assert holder.model.jacobian is model.plain_jacobian


def test_the_load_term_parameter_follows_the_robot(tmp_path, monkeypatch):
    """errors.gravity_load: seeded by errors_file, set with the errors, dropped without masses."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    robot_file = tmp_path / 'loaded4.yaml'
    robot_file.write_text(robot_text())
    robot = load_robot(str(robot_file))
    errors_file = tmp_path / 'errors.yaml'
    errors_file.write_text(yaml.safe_dump(errors_file_data(robot, ERRORS, LOAD)))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain(),
               signal_handler_options=SignalHandlerOptions.NO)
    node = ScrpeNode(context=context, parameter_overrides=[
        Parameter('robot', value=str(robot_file)), Parameter('order', value=2),
        Parameter('errors_file', value=str(errors_file)),
        Parameter('cache_dir', value=str(tmp_path / 'cache')),
        Parameter('marker_rate', value=0.0)])
    try:
        def load_parameter():
            return list(node.get_parameter('errors.gravity_load').value)
        assert load_parameter() == [LOAD.get(name, 0.0) for name in robot.joint_names]
        assert node._holder.model.gravity_load == LOAD
        # The errors and the term of one atomic set are one update.
        new_load = {'j3': -1e-6, 'j4': 2e-5}
        new = ERRORS.copy()
        new[:, 0] += 1e-4
        result = node.set_parameters_atomically([
            Parameter('errors.theta', Parameter.Type.DOUBLE_ARRAY, new[:, 0].tolist()),
            Parameter('errors.gravity_load', Parameter.Type.DOUBLE_ARRAY,
                      [0.0, 0.0, -1e-6, 2e-5])])
        assert result.successful, result.reason
        q = np.array([0.2, -0.6, 0.1, 1.4])
        np.testing.assert_allclose(node._corrector.record(q.tolist())[:3],
                                   own_pose(q, new_load, new)[:3, 3], rtol=0, atol=1e-9)
        # A robot of the same joints without masses: the term is dropped, the errors kept.
        bare = yaml.safe_load(robot_text())
        del bare['payload']
        for joint in bare['joints']:
            del joint['inertial']
        bare_file = tmp_path / 'bare4.yaml'
        bare_file.write_text(yaml.safe_dump(bare))
        node._install(load_robot(str(bare_file)))
        assert load_parameter() == [0.0] * 4
        assert node._holder.model.gravity_load == {}
        np.testing.assert_allclose(node._corrector.record(q.tolist())[:3],
                                   own_pose(q, {}, new)[:3, 3], rtol=0, atol=1e-9)
        refused = node.set_parameters([Parameter('errors.gravity_load',
                                                 Parameter.Type.DOUBLE_ARRAY,
                                                 [0.0, 1e-5, 0.0, 0.0])])[0]
        assert not refused.successful and 'has no masses' in refused.reason
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)

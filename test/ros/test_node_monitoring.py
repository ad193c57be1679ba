# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""``/diagnostics`` and ``~/markers`` of scrpe_node over real DDS."""

import contextlib
import time

from conftest import free_domain, robot_path
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model, load_joint_jacobian
from test_node import BASE_FRAME, Client, error_parameters, NodeProcess, position, \
    write_errors
from visualization_msgs.msg import MarkerArray

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = free_domain()
PERIOD = 0.2
STALE = 0.5
WARN_POSITION = 0.002
WARN_ORIENTATION = 0.004
MARKER_RATE = 5.0
MARKER_SCALE = 50.0
#: Errors well under the warning thresholds (checked below) and well over them.
SMALL = 1e-4 * np.where(np.arange(30).reshape(6, 5) % 3 == 1, -1.0, 1.0)
LARGE = 40 * SMALL
CONFIGURATIONS = np.random.default_rng(5).uniform(-np.pi, np.pi, (8, 6))


class Monitor(Client):
    """The test client, also listening to /diagnostics and ~/markers (arrival times)."""

    def __init__(self, domain: int):
        super().__init__(domain)
        self.statuses = []
        self.markers = []
        reliable = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE)
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda msg: self.statuses.append((time.monotonic(), msg)), reliable)
        self.node.create_subscription(
            MarkerArray, '/scrpe_node/markers',
            lambda msg: self.markers.append((time.monotonic(), msg)), reliable)

    def feed(self, names, until, rate: float = 50.0, timeout: float = 60.0):
        """
        Publish CONFIGURATIONS in turn at ``rate`` until ``until(start, sent)``.

        Returns the start and end times and what was sent [(stamp key, q)].

        Conditions on what arrived, not on durations: a loaded machine may fit fewer
        status periods into a second than an idle one.
        """
        start = time.monotonic()
        sent = []
        while not until(start, sent):
            assert time.monotonic() - start < timeout, 'the node did not report in time'
            q = CONFIGURATIONS[len(sent) % len(CONFIGURATIONS)]
            key, _ = self.publish(names, q)
            sent.append((key, q))
            self.spin_until(lambda: False, 1.0 / rate)
        return start, time.monotonic(), sent

    def settled(self, start: float, key: str = 'accepted'):
        """
        Return the statuses of periods that lay wholly after ``start`` and saw only ``key``.

        ``key`` is accepted or rejected: periods that counted a state of that kind and
        none of the other (on a loaded machine a period may get no state at all, which
        is the stale case, or a late one from before ``start``).
        """
        other = 'rejected' if key == 'accepted' else 'accepted'
        return [msg.status[0] for t, msg in self.statuses
                if start + 2 * PERIOD <= t and values(msg.status[0])[key] != '0'
                and values(msg.status[0])[other] == '0']

    def feed_until_settled(self, names, count: int, key: str = 'accepted'):
        """
        Feed until ``count`` settled statuses came and every configuration was sent.

        Returns the settled statuses and what was sent.
        """
        start, _, sent = self.feed(names, lambda start, sent: len(
            self.settled(start, key)) >= count and len(sent) >= len(CONFIGURATIONS))
        return self.settled(start, key), sent


def values(status: DiagnosticStatus) -> dict:
    return {kv.key: kv.value for kv in status.values}


@contextlib.contextmanager
def node_and_monitor(parameters: dict, domain: int, names):
    """Start scrpe_node and a Monitor in ``domain``; yield both once the node answers."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        process = NodeProcess(parameters, domain)
        client = Monitor(domain)
        try:
            assert process.wait_for('ready:', 90), process.output()
            assert client.spin_until(lambda: client.publisher.get_subscription_count() > 0
                                     and all(s.get_publisher_count() > 0
                                             for s in client.subscriptions), 30)
            client.correct(list(names), CONFIGURATIONS[0], timeout=30)
            yield process, client
        finally:
            client.close()
            process.stop()


@pytest.fixture(scope='module')
def monitored(tmp_path_factory):
    directory = tmp_path_factory.mktemp('monitoring')
    robot = load_robot(robot_path('puma600'))
    # A warm cache: the node reports model_source cache. The joint Jacobian too: a node
    # that derives it in its background thread while the test feeds it starves its
    # executor of the GIL, and a loaded machine then saw a period with no state accepted.
    load_compiled_model(robot, 2, cache_dir=str(directory / 'cache'))
    load_joint_jacobian(robot, 1, cache_dir=str(directory / 'cache'))
    write_errors(directory / 'errors.yaml', robot, SMALL)
    parameters = {
        'robot': 'puma600', 'errors_file': str(directory / 'errors.yaml'),
        'cache_dir': str(directory / 'cache'), 'base_frame': BASE_FRAME,
        'status_period': PERIOD, 'stale_timeout': STALE,
        'warn_position_error': WARN_POSITION, 'warn_orientation_error': WARN_ORIENTATION,
        # An integer for a double parameter, as users type it.
        'marker_rate': MARKER_RATE, 'marker_scale': int(MARKER_SCALE)}
    with node_and_monitor(parameters, DOMAIN, robot.joint_names) as (process, client):
        yield robot, client, process


def magnitudes(robot, errors):
    """Exact position and orientation errors (m, rad) at CONFIGURATIONS."""
    nominal = exact_pose(robot, CONFIGURATIONS)
    actual = exact_pose(robot, CONFIGURATIONS, errors)
    position_error = np.linalg.norm(actual[:, :3, 3] - nominal[:, :3, 3], axis=-1)
    relative = np.einsum('kij,klj->kil', actual[:, :3, :3], nominal[:, :3, :3])
    angle = np.arccos(np.clip((np.trace(relative, axis1=1, axis2=2) - 1) / 2, -1, 1))
    return position_error, angle


def test_the_thresholds_separate_the_two_error_sets(monitored):
    robot = monitored[0]
    small, large = magnitudes(robot, SMALL), magnitudes(robot, LARGE)
    assert small[0].max() < WARN_POSITION / 3 and small[1].max() < WARN_ORIENTATION / 3
    assert large[0].min() > WARN_POSITION and large[1].min() > WARN_ORIENTATION


def test_ok_while_fed(monitored):
    robot, client, _ = monitored
    statuses, sent = client.feed_until_settled(list(robot.joint_names), 3)
    for status in statuses:
        assert status.level == DiagnosticStatus.OK, status.message
        assert status.name == 'scrpe_node: pose correction'
        assert status.hardware_id == 'puma600'
        kv = values(status)
        assert int(kv['accepted']) > 0
        assert float(kv['rate_hz']) > 0
        assert (kv['order'], kv['model_source'], kv['robot']) == ('2', 'cache', 'puma600')
    # Once the last state's outputs are in, the second status after reports its errors,
    # and the largest since start.
    last_key = sent[-1][0]
    assert client.spin_until(lambda: client.has_all(last_key), 30)
    count = len(client.statuses)
    assert client.spin_until(lambda: len(client.statuses) > count + 1, 30)
    kv = values(client.statuses[-1][1].status[0])
    last_q = sent[-1][1]
    nominal, actual = exact_pose(robot, last_q), exact_pose(robot, last_q, SMALL)
    assert float(kv['position_error_m']) == pytest.approx(
        np.linalg.norm(actual[:3, 3] - nominal[:3, 3]), rel=1e-5)
    largest = max(np.linalg.norm(position(msg.pose.position) - position(
        client.received['nominal_pose'][key].pose.position))
        for key, msg in client.received['corrected_pose'].items())
    assert float(kv['max_position_error_m']) == pytest.approx(largest, rel=1e-7)
    assert float(kv['max_position_error_m']) < WARN_POSITION


def test_warn_on_a_stale_stream(monitored):
    robot, client, _ = monitored
    _, sent = client.feed_until_settled(list(robot.joint_names), 1)
    last_key = sent[-1][0]
    assert client.spin_until(lambda: client.has_all(last_key), 30)
    # Every state is in; the first status that finds the last one older than
    # stale_timeout warns.
    quiet = len(client.statuses)

    def stale():
        return [msg.status[0] for _, msg in client.statuses[quiet:]
                if float(values(msg.status[0])['last_state_age_s']) > STALE]
    assert client.spin_until(lambda: len(stale()) >= 2, 30)
    for status in stale():
        assert status.level == DiagnosticStatus.WARN
        assert 'no usable joint state for' in status.message
        assert values(status)['accepted'] == '0'


def test_warn_on_a_large_error(monitored):
    robot, client, _ = monitored
    assert client.update(error_parameters(LARGE)).successful
    try:
        statuses, sent = client.feed_until_settled(list(robot.joint_names), 3)
        for status in statuses:
            assert status.level == DiagnosticStatus.WARN
            assert 'over warn_position_error 2 mm' in status.message
            assert 'over warn_orientation_error 4 mrad' in status.message
        # The largest since start is the largest configuration's (to the model's
        # third-order residual, about 1e-6 m at these errors): once every
        # configuration has been sent, and its output is in.
        assert client.spin_until(lambda: client.has_all(sent[-1][0]), 30)
        count = len(client.statuses)
        assert client.spin_until(lambda: len(client.statuses) > count + 1, 30)
        largest = magnitudes(robot, LARGE)[0].max()
        assert float(values(client.statuses[-1][1].status[0])['max_position_error_m']) == \
            pytest.approx(largest, abs=2e-6)
    finally:
        assert client.update(error_parameters(SMALL)).successful


def test_error_when_every_state_is_rejected(monitored):
    robot, client, _ = monitored
    names = list(robot.joint_names)
    bad = list(CONFIGURATIONS[0][:5]) + [float('nan')]
    start = time.monotonic()
    while len(client.settled(start, 'rejected')) < 2:
        assert time.monotonic() - start < 60, 'the node did not report in time'
        client.publish(names, bad)
        client.spin_until(lambda: False, 0.02)
    for status in client.settled(start, 'rejected'):
        assert status.level == DiagnosticStatus.ERROR
        assert 'joint states of the last' in status.message
        assert 'rejected' in status.message
        assert int(values(status)['rejected']) > 0
    # Fed again, it recovers.
    statuses, _ = client.feed_until_settled(list(robot.joint_names), 2)
    assert all(s.level == DiagnosticStatus.OK for s in statuses)


def test_markers_have_stable_ids_at_the_limited_rate(monitored):
    robot, client, _ = monitored
    client.markers.clear()
    start, end, sent = client.feed(list(robot.joint_names),
                                   lambda start, _: time.monotonic() - start >= 2.0)
    # Markers still on their way are waited for, not slept for.
    assert client.spin_until(lambda: len(client.markers) >= 2, 30)
    arrivals = [t for t, _ in client.markers]
    assert 2 <= len(arrivals) < len(sent)
    # Published at most MARKER_RATE per second between the first state and the last
    # marker (one monotonic clock on this machine).
    assert len(arrivals) <= 1 + MARKER_RATE * (arrivals[-1] - start)
    for _, array in client.markers:
        markers = array.markers
        assert [(m.ns, m.id) for m in markers] == [
            ('scrpe_node/nominal', 0), ('scrpe_node/corrected', 0),
            ('scrpe_node/error', 0)]
        assert [m.type for m in markers] == [2, 2, 0]
        assert all(m.header.frame_id == BASE_FRAME for m in markers)
        stamp = (markers[0].header.stamp.sec, markers[0].header.stamp.nanosec)
        nominal = position(client.received['nominal_pose'][stamp].pose.position)
        corrected = position(client.received['corrected_pose'][stamp].pose.position)
        assert np.array_equal(position(markers[0].pose.position), nominal)
        assert np.array_equal(position(markers[1].pose.position), corrected)
        tail, tip = (position(p) for p in markers[2].points)
        assert np.array_equal(tail, nominal)
        assert np.allclose(tip - tail, MARKER_SCALE * (corrected - nominal), atol=1e-12)
        # The arrow is the position error the exact kinematics give, scaled.
        q = dict(sent)[stamp]
        dp = exact_pose(robot, q, SMALL)[:3, 3] - exact_pose(robot, q)[:3, 3]
        assert np.abs((tip - tail) / MARKER_SCALE - dp).max() < 1e-9


def test_sim_time_without_clock_warns_once_and_keeps_reporting(tmp_path):
    """use_sim_time with no /clock: a throttled warning; statuses go on (steady timer)."""
    domain = free_domain()
    parameters = {'robot': 'planar3', 'cache_dir': str(tmp_path), 'marker_rate': 0.0,
                  'status_period': PERIOD, 'use_sim_time': 'true'}
    warning = 'use_sim_time is true: waiting for /clock (nothing has come on it yet)'
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        process = NodeProcess(parameters, domain)
        client = Monitor(domain)
        try:
            assert process.wait_for(warning, 90), process.output()
            assert client.spin_until(lambda: len(client.statuses) >= 3, 30)
            # Three periods are well inside the 5 s throttle: one warning line.
            assert sum(warning in line for line in process.lines) == 1, process.output()
            status = client.statuses[-1][1].status[0]
            assert status.hardware_id == 'planar3'
            assert client.statuses[-1][1].header.stamp.sec == 0  # ROS time, no /clock
        finally:
            client.close()
            process.stop()


@pytest.mark.parametrize('use_fqn, name', [(False, 'scrpe_node: pose correction'),
                                           (True, '/arm/scrpe_node: pose correction')])
def test_diagnostics_name_follows_diagnostic_updater_use_fqn(tmp_path, use_fqn, name):
    """Two nodes in different namespaces report apart with use_fqn, as diagnostic_updater."""
    domain = free_domain()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        process = NodeProcess({'robot': 'puma600', 'cache_dir': str(tmp_path),
                               'status_period': PERIOD,
                               'diagnostic_updater.use_fqn': str(use_fqn).lower()},
                              domain, extra=['-r', '__ns:=/arm'])
        client = Monitor(domain)
        try:
            assert process.wait_for('ready:', 90), process.output()
            assert client.spin_until(lambda: len(client.statuses) >= 2, 30)
            assert {msg.status[0].name for _, msg in client.statuses} == {name}
        finally:
            client.close()
            process.stop()


def test_qos_overrides_of_the_input_and_an_output(tmp_path):
    """qos_overrides.<topic>.<subscription|publisher>.<policy>, as robot_state_publisher."""
    from rclpy.qos import QoSDurabilityPolicy
    domain = free_domain()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        process = NodeProcess({
            'robot': 'puma600', 'cache_dir': str(tmp_path),
            'qos_overrides./joint_states.subscription.reliability': 'reliable',
            'qos_overrides./scrpe_node/corrected_pose.publisher.durability':
                'transient_local',
            # Misspelt: a topic the node has not, a policy it does not override.
            'qos_overrides./joint_state.subscription.depth': 50,
            'qos_overrides./scrpe_node/corrected_pose.publisher.deadline': 5}, domain)
        client = Monitor(domain)
        try:
            assert process.wait_for('ready:', 90), process.output()
            # The unknown overrides are named, once, before the node is ready.
            (warning,) = [line for line in process.lines if 'qos_overrides' in line]
            assert warning.endswith(
                'unknown qos_overrides ignored (no such topic, or a policy the node does '
                'not override): qos_overrides./joint_state.subscription.depth, '
                'qos_overrides./scrpe_node/corrected_pose.publisher.deadline'), warning
            assert warning.startswith('[WARN]')
            node = client.node
            assert client.spin_until(
                lambda: node.get_subscriptions_info_by_topic('/joint_states')
                and node.get_publishers_info_by_topic('/scrpe_node/corrected_pose'), 30)
            (joint_states,) = node.get_subscriptions_info_by_topic('/joint_states')
            assert joint_states.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE
            (pose,) = node.get_publishers_info_by_topic('/scrpe_node/corrected_pose')
            assert pose.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
            (nominal,) = node.get_publishers_info_by_topic('/scrpe_node/nominal_pose')
            assert nominal.qos_profile.durability == QoSDurabilityPolicy.VOLATILE
        finally:
            client.close()
            process.stop()

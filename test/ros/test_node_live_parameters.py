# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Thresholds and rates set while the node runs (``ros2 param set``), over real DDS.

Both executables, scrpe_node and scrpe_lifecycle_node (configured and active), with
the same parameters: a live change is accepted and applied from the next states on
(a lower warning threshold warns, a new status_period sets the cadence, marker_rate 0
removes ~/markers, max_joint_age ages the next states), a bad value is refused with the
reason and changes nothing, a read-only parameter is refused saying why it is fixed.
"""

import contextlib
import math
import statistics

from builtin_interfaces.msg import Time
from conftest import free_domain, robot_path
from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import Transition
import numpy as np
import pytest
from rcl_interfaces.srv import (DescribeParameters, GetParameters, SetParameters,
                                SetParametersAtomically)
from rclpy.parameter import Parameter, parameter_value_to_python
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model, load_joint_jacobian
from test_lifecycle_node import LIFECYCLE, Manager
from test_node import BASE_FRAME, NodeProcess, write_errors
from test_node_monitoring import CONFIGURATIONS, magnitudes, PERIOD, SMALL, values

pytestmark = [pytest.mark.ros, pytest.mark.slow]

WARN_POSITION = 0.002
WARN_ORIENTATION = 0.004
#: Long enough that a test's pauses never make the stream stale.
STALE = 30.0
NAMES = list(load_robot(robot_path('puma600')).joint_names)


@pytest.fixture(scope='module', params=['scrpe_node', 'scrpe_lifecycle_node'])
def live(request, tmp_path_factory):
    """(process, client, lifecycle) of a running node with SMALL errors."""
    directory = tmp_path_factory.mktemp('live')
    robot = load_robot(robot_path('puma600'))
    load_compiled_model(robot, 2, cache_dir=str(directory / 'cache'))
    load_joint_jacobian(robot, 1, cache_dir=str(directory / 'cache'))
    write_errors(directory / 'errors.yaml', robot, SMALL)
    parameters = {
        'robot': 'puma600', 'errors_file': str(directory / 'errors.yaml'),
        'cache_dir': str(directory / 'cache'), 'base_frame': BASE_FRAME,
        'status_period': PERIOD, 'stale_timeout': STALE,
        'warn_position_error': WARN_POSITION, 'warn_orientation_error': WARN_ORIENTATION,
        'marker_rate': 5.0}
    lifecycle = request.param == 'scrpe_lifecycle_node'
    domain = free_domain()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        process = NodeProcess(parameters, domain, command=LIFECYCLE if lifecycle else None)
        client = Manager(domain)
        try:
            if lifecycle:
                assert client.transition(Transition.TRANSITION_CONFIGURE), process.output()
                assert client.transition(Transition.TRANSITION_ACTIVATE), process.output()
            assert process.wait_for('ready:', 90), process.output()
            assert client.spin_until(lambda: client.publisher.get_subscription_count() > 0
                                     and all(s.get_publisher_count() > 0
                                             for s in client.subscriptions), 30)
            client.correct(NAMES, CONFIGURATIONS[0], timeout=30)
            yield process, client, lifecycle
        finally:
            client.close()
            process.stop()


def set_parameters(client, **settings) -> list:
    """Send a SetParameters request (as ``ros2 param set``): one result per parameter."""
    request = SetParameters.Request(parameters=[
        Parameter(name, value=value).to_parameter_msg() for name, value in settings.items()])
    return client.call(client.set_client, request).results


def get_parameters(client, *names) -> list:
    response = client.call(client.node.create_client(
        GetParameters, '/scrpe_node/get_parameters'), GetParameters.Request(names=names))
    return [parameter_value_to_python(v) for v in response.values]


@contextlib.contextmanager
def restored(client, **settings):
    """Set ``settings`` (each must be accepted); set them back to the start's afterwards."""
    before = dict(zip(settings, get_parameters(client, *settings)))
    results = set_parameters(client, **settings)
    try:
        assert all(r.successful for r in results), [r.reason for r in results]
        yield
    finally:
        assert all(r.successful for r in set_parameters(client, **before))


def test_a_lower_warning_threshold_warns_from_the_next_states(live):
    process, client, _ = live
    statuses, _ = client.feed_until_settled(NAMES, 2)
    assert all(s.level == DiagnosticStatus.OK for s in statuses), statuses
    # Under the smallest position error of the states fed: every one is over it.
    threshold = float(magnitudes(load_robot(robot_path('puma600')), SMALL)[0].min() / 2)
    since = len(process.lines)
    with restored(client, warn_position_error=threshold):
        assert get_parameters(client, 'warn_position_error') == [threshold]
        assert process.wait_for(f'set warn_position_error = {threshold:g}', 30, since)
        statuses, _ = client.feed_until_settled(NAMES, 2)
        for status in statuses:
            assert status.level == DiagnosticStatus.WARN
            assert f'over warn_position_error {threshold * 1e3:.4g} mm' in status.message
            assert 'warn_orientation_error' not in status.message
    # Set back, the same states are OK again.
    statuses, _ = client.feed_until_settled(NAMES, 2)
    assert all(s.level == DiagnosticStatus.OK for s in statuses), statuses


def status_gaps(client, count: int) -> list:
    """Return the gaps (s, the node's stamps) between ``count`` statuses after the next one."""
    start = len(client.statuses)
    assert client.spin_until(lambda: len(client.statuses) >= start + count + 1, 60)
    stamps = [msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
              for _, msg in client.statuses[start + 1:start + count + 1]]
    return list(np.diff(stamps))


def test_a_new_status_period_sets_the_cadence_at_once(live):
    """The status timer follows the parameter: gaps of 0.1 s, then of 1 s (an integer)."""
    process, client, _ = live
    since = len(process.lines)
    with restored(client, status_period=0.1):
        assert process.wait_for('set status_period = 0.1', 30, since)
        fast = statistics.median(status_gaps(client, 8))
        # `ros2 param set ... status_period 1` sends an integer: taken as 1.0.
        results = set_parameters(client, status_period=1)
        assert results[0].successful, results[0].reason
        assert get_parameters(client, 'status_period') == [1.0]
        slow = statistics.median(status_gaps(client, 4))
    # Ten times apart: a loaded machine may stretch the gaps, but not by three, and a
    # timer never fires early.
    assert slow > 3 * fast, (fast, slow)
    assert slow > 0.9, (fast, slow)


@pytest.mark.parametrize('name, value, reason', [
    ('status_period', -1.0, 'status_period must be from 0.01 to 3600, got -1'),
    ('status_period', 0, 'status_period must be from 0.01 to 3600, got 0'),
    ('warn_position_error', math.nan, 'warn_position_error must be finite, got nan'),
    ('marker_rate', 'fast', "marker_rate must be a number, got 'fast'"),
    ('max_joint_age', 1e9, 'max_joint_age must be from 1e-06 to 3600, got 1e+09'),
])
def test_a_bad_value_is_refused_with_the_reason(live, name, value, reason):
    _, client, _ = live
    before = get_parameters(client, name)
    result, = set_parameters(client, **{name: value})
    assert not result.successful
    assert result.reason == reason
    assert get_parameters(client, name) == before


def test_a_read_only_parameter_is_refused_saying_why(live):
    _, client, _ = live
    result, = set_parameters(client, order=1)
    assert not result.successful
    assert result.reason == 'order is read-only: fixed at start-up: the model is derived for it'
    # All or nothing: a live setting beside a read-only one is not set either.
    before = get_parameters(client, 'status_period')
    request = SetParametersAtomically.Request(parameters=[
        Parameter('status_period', value=0.5).to_parameter_msg(),
        Parameter('robot', value='planar3').to_parameter_msg()])
    response = client.call(client.node.create_client(
        SetParametersAtomically, '/scrpe_node/set_parameters_atomically'), request)
    assert not response.result.successful
    assert response.result.reason == ('robot is read-only: fixed at start-up: the model is '
                                      'derived for it')
    assert get_parameters(client, 'status_period') == before
    # The descriptors say it too (ros2 param describe).
    response = client.call(client.node.create_client(
        DescribeParameters, '/scrpe_node/describe_parameters'),
        DescribeParameters.Request(names=['order', 'qos_depth', 'status_period']))
    order, depth, period = response.descriptors
    assert order.read_only and order.additional_constraints == \
        'fixed at start-up: the model is derived for it'
    assert depth.read_only and 'fixed at start-up' in depth.additional_constraints
    assert not period.read_only and period.additional_constraints == ''


def test_marker_rate_zero_removes_the_markers_and_a_rate_brings_them_back(live):
    _, client, _ = live
    subscription = [s for s in client.node.subscriptions
                    if s.topic_name == '/scrpe_node/markers'][0]
    assert subscription.get_publisher_count() == 1
    with restored(client, marker_rate=0.0):
        assert client.spin_until(lambda: subscription.get_publisher_count() == 0, 30)
        assert all(r.successful for r in set_parameters(client, marker_rate=20.0))
        assert client.spin_until(lambda: subscription.get_publisher_count() == 1, 30)
        client.markers.clear()
        client.feed(NAMES, lambda start, sent: len(client.markers) >= 2)


def test_max_joint_age_ages_the_next_states(live):
    """A partial state 2 s after the last full one: a pose under 5 s, stale under 0.5 s."""
    _, client, _ = live
    names, q = NAMES, CONFIGURATIONS[1]

    def partial_after_full(base: int):
        """Publish a full state at base s, then joint 1 alone 2 s later (stamps)."""
        full_key = client.publish(names, q, Time(sec=base, nanosec=0))[0]
        assert client.spin_until(lambda: client.has_all(full_key), 30)
        return client.publish(names[:1], q[:1], Time(sec=base + 2, nanosec=0))

    with restored(client, max_joint_age=5.0):
        key, msg = partial_after_full(100_000)
        while not client.spin_until(lambda: client.has_all(key), 2.0):
            client.publisher.publish(msg)   # best effort: sent again until it comes
    with restored(client, max_joint_age=0.5):
        count = len(client.statuses)
        key, msg = partial_after_full(200_000)

        def stale_counted():
            return any(int(values(m.status[0])['stale']) > 0
                       for _, m in client.statuses[count:])
        while not client.spin_until(stale_counted, 2.0):
            client.publisher.publish(msg)
        assert not any(key in client.received[topic] for topic in client.received)

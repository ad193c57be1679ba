# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
scrpe_lifecycle_node driven through the lifecycle_msgs services over real DDS.

configure loads the model (a bad parameter leaves it unconfigured with the reason),
activate starts correcting, deactivate stops it (joint states ignored, /diagnostics
says inactive), cleanup releases the model and its topics; activated again it corrects
as scrpe_node does (checked against the exact perturbed kinematics).
"""

import re
import time

from conftest import free_domain, robot_path
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
from scrpe_ros.model.errors_file import load_errors, starting_errors
from scrpe_ros.model.robot_file import load_robot
from test_node import BASE_FRAME, check_outputs, executable, NodeProcess, TOPICS
from test_node_monitoring import Monitor, values

pytestmark = pytest.mark.slow

LIFECYCLE = executable('scrpe_lifecycle_node', '-c', 'import sys; from '
                       'scrpe_ros.ros.lifecycle_node import main; sys.exit(main())')


class Manager(Monitor):
    """The test client, also a lifecycle manager of /scrpe_node."""

    def __init__(self, domain):
        super().__init__(domain)
        self.change = self.node.create_client(ChangeState, '/scrpe_node/change_state')
        self.get = self.node.create_client(GetState, '/scrpe_node/get_state')

    def state(self) -> int:
        return self.call(self.get, GetState.Request()).current_state.id

    def transition(self, transition: int) -> bool:
        request = ChangeState.Request()
        request.transition.id = transition
        return self.call(self.change, request).success


def ignored_count(manager) -> int:
    """Return the newest ``ignored_while_inactive`` of /diagnostics (-1 before any)."""
    counts = [int(values(m.status[0])['ignored_while_inactive'])
              for _, m in manager.statuses if m.status[0].message == 'inactive (lifecycle)']
    return counts[-1] if counts else -1


def ignored_while_inactive(manager, names, q, count: int) -> list:
    """
    Publish ``count`` states to the inactive node; return their keys once it ignored them.

    The node counts each state it ignores (/diagnostics: ``ignored_while_inactive``);
    a state the best-effort input lost is sent again (and counted again) until the
    count has reached the states sent.
    """
    start = len(manager.statuses)
    keys = []
    for sent in range(1, count + 1):
        key, msg = manager.publish(names, q)
        keys.append(key)

        def counted():
            return any(m.status[0].message == 'inactive (lifecycle)'
                       and int(values(m.status[0])['ignored_while_inactive']) >= sent
                       for _, m in manager.statuses[start:])
        deadline = time.monotonic() + 60
        while not manager.spin_until(counted, 2.0):
            assert time.monotonic() < deadline, 'the inactive node counted nothing'
            manager.publisher.publish(msg)
    return keys


def test_lifecycle_states_over_dds(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = free_domain()
    errors = tmp_path / 'none.yaml'
    process = NodeProcess({'robot': 'puma600', 'cache_dir': str(tmp_path),
                           'errors_file': str(errors), 'status_period': 0.2,
                           'base_frame': BASE_FRAME}, domain,
                          command=LIFECYCLE)
    manager = Manager(domain)
    try:
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        # A missing errors file: configure fails, the reason logged, still unconfigured.
        assert not manager.transition(Transition.TRANSITION_CONFIGURE)
        assert process.wait_for(f'configure failed: {errors}', 30), process.output()
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        errors.write_text('errors:\n' + '  - {theta: 0.05, d: 0.0004, a: -0.0003}\n' * 6)
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.state() == State.PRIMARY_STATE_INACTIVE
        # Inactive: joint states are ignored, counted, and /diagnostics says so.
        names = [f'joint{i}' for i in range(1, 7)]
        keys = ignored_while_inactive(manager, names, [0.1] * 6, 3)
        since = len(process.lines)
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        assert manager.state() == State.PRIMARY_STATE_ACTIVE
        assert process.wait_for('active: correcting joint states (', 30, since)
        activated = [line for line in process.lines[since:] if 'active: correcting' in line]
        logged = re.search(r'\((\d+) joint states ignored while inactive\)$', activated[0])
        assert logged and int(logged[1]) >= max(len(keys), ignored_count(manager)), activated
        q = np.array([0.4, -0.3, 0.2, 0.1, 0.5, -0.6])
        out = manager.correct(names, q)
        robot = load_robot(robot_path('puma600'))
        check_outputs(out, robot, q, load_errors(str(errors), robot))
        # The ignored states' outputs would have come before this one's on each topic.
        assert not any(key in manager.received[topic] for topic in TOPICS for key in keys)
        assert manager.transition(Transition.TRANSITION_DEACTIVATE)
        # The count starts again at each deactivation.
        keys = ignored_while_inactive(manager, names, q, 2)
        assert not any(key in manager.received[topic] for topic in TOPICS for key in keys)
        # cleanup releases the topics: the outputs have no publisher any more.
        assert manager.transition(Transition.TRANSITION_CLEANUP)
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert manager.spin_until(lambda: all(
            s.get_publisher_count() == 0 for s in manager.subscriptions), 10)
        # ... and configure + activate bring it back, with errors_file read again.
        errors.write_text('errors:\n' + '  - {theta: -0.02, d: 0.0002, a: 0.0001}\n' * 6)
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        check_outputs(manager.correct(names, q, timeout=30), robot, q,
                      load_errors(str(errors), robot))
        # shutdown from active ends it cleanly.
        assert manager.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert process.process.poll() is None
    finally:
        manager.close()
        process.stop()


def test_shutdown_before_configure_keeps_the_lifecycle_services(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = free_domain()
    process = NodeProcess({'robot': 'puma600', 'cache_dir': str(tmp_path)}, domain,
                          command=LIFECYCLE)
    manager = Manager(domain)
    try:
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert manager.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
        # The node's own services answer still: nothing of the lifecycle was destroyed.
        assert manager.state() == State.PRIMARY_STATE_FINALIZED
        assert 'Traceback' not in process.output()
    finally:
        manager.close()
        process.stop()


def test_an_invalid_transition_is_refused_and_the_node_stays(tmp_path, monkeypatch):
    """
    A ChangeState by id for a transition the state has not: success false, state kept.

    As a lifecycle manager sends it (by id, no label): activate while unconfigured,
    configure twice, cleanup while active. rclcpp nodes answer false; the node must
    neither die nor leave the caller waiting, and it still corrects afterwards.
    """
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = free_domain()
    process = NodeProcess({'robot': 'puma600', 'cache_dir': str(tmp_path),
                           'base_frame': BASE_FRAME}, domain, command=LIFECYCLE)
    manager = Manager(domain)
    try:
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert not manager.transition(Transition.TRANSITION_ACTIVATE)
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert process.wait_for('transition activate (3) refused: not available in state '
                                'unconfigured', 30), process.output()
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert not manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.state() == State.PRIMARY_STATE_INACTIVE
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        assert not manager.transition(Transition.TRANSITION_CLEANUP)
        assert not manager.transition(77)  # no such transition at all
        assert manager.state() == State.PRIMARY_STATE_ACTIVE
        names = [f'joint{i}' for i in range(1, 7)]
        q = np.array([0.4, -0.3, 0.2, 0.1, 0.5, -0.6])
        robot = load_robot(robot_path('puma600'))
        check_outputs(manager.correct(names, q, timeout=30), robot, q, starting_errors(robot))
        assert process.process.poll() is None
        assert 'Traceback' not in process.output()
    finally:
        manager.close()
        process.stop()


def test_a_configure_that_fails_on_a_qos_depth_logs_why(tmp_path, monkeypatch):
    """A QoS override depth rmw cannot take: configure fails, one line says why."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = free_domain()
    process = NodeProcess({'robot': 'puma600', 'cache_dir': str(tmp_path),
                           'qos_overrides./joint_states.subscription.depth': 100000000000},
                          domain, command=LIFECYCLE)
    manager = Manager(domain)
    try:
        assert not manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert process.wait_for('configure failed: qos_overrides./joint_states.subscription.'
                                'depth is 100000000000: a depth is an integer from 1 to '
                                '1000000', 30), process.output()
        assert 'Traceback' not in process.output()
        assert process.process.poll() is None
    finally:
        manager.close()
        process.stop()

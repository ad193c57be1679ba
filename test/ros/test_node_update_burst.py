# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node under a burst of concurrent error updates while joint states flow.

``scrpe_node`` runs in a subprocess with ``persist_errors:=true``; this module sends
50 ``~/update_error_parameters`` calls at once from 50 threads (alternating two kinds
of update, as two errors files would: ``errors.theta`` with ``errors.d``, and
``errors.a``), each with values of its own, while it publishes joint states at 200 Hz.
Every call must be answered as accepted, the node must have applied each (its log),
the joint-state outputs must keep coming, and afterwards the node's parameters, its
corrected poses (against the exact perturbed kinematics) and the persisted file must
all be the last update of each kind, the one answered last.
"""

import threading
import time

from conftest import free_domain
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from sensor_msgs.msg import JointState
from test_node import NodeProcess, robot_path, write_errors

pytestmark = [pytest.mark.ros, pytest.mark.slow]

UPDATES = 50
#: Joint states per second while the updates come.
RATE = 200.0
#: Each call's timeout, s.
CALL_TIMEOUT_S = 30.0


def update_values(k: int, dof: int) -> dict:
    """Update ``k``'s values (SI): theta and d for even ``k``, a for odd, all its own."""
    scale = (k + 1) * 1e-5
    ramp = np.arange(1, dof + 1) * scale
    if k % 2 == 0:
        return {'errors.theta': list(ramp), 'errors.d': list(-ramp)}
    return {'errors.a': list(ramp / 2)}


class Burst:
    """The test's rclpy side: joint states out, corrected poses in, update calls."""

    def __init__(self, domain: int, robot):
        self.robot = robot
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('scrpe_burst_test', context=self.context)
        reliable = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE)
        self.poses = []  # (arrival time, stamp sec, message)
        self.node.create_subscription(PoseStamped, '/scrpe_node/corrected_pose',
                                      self._on_pose, reliable)
        self.states = self.node.create_publisher(JointState, 'joint_states', reliable)
        # Every answer kept until taken: 50 come at once.
        self.update = self.node.create_client(
            SetParametersAtomically, '/scrpe_node/update_error_parameters',
            qos_profile=QoSProfile(history=QoSHistoryPolicy.KEEP_ALL,
                                   reliability=QoSReliabilityPolicy.RELIABLE))
        self.get = self.node.create_client(GetParameters, '/scrpe_node/get_parameters')
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._running = True
        self._threads = [threading.Thread(target=self._spin, daemon=True),
                         threading.Thread(target=self._publish, daemon=True)]
        self.q = np.array([0.3, -0.5, 0.7])
        for thread in self._threads:
            thread.start()

    def _on_pose(self, msg):
        self.poses.append((time.monotonic(), msg.header.stamp.sec, msg))

    def _spin(self):
        while self._running:
            self.executor.spin_once(timeout_sec=0.02)

    def _publish(self):
        sec = 0
        while self._running:
            sec += 1
            msg = JointState(name=list(self.robot.joint_names), position=self.q.tolist())
            msg.header.stamp.sec = sec
            self.states.publish(msg)
            time.sleep(1.0 / RATE)

    def call(self, client, request, timeout: float = CALL_TIMEOUT_S):
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.005)
        return future

    def parameters(self, names):
        future = self.call(self.get, GetParameters.Request(names=list(names)))
        assert future.done(), 'get_parameters was not answered'
        return {name: parameter_value_to_python(value)
                for name, value in zip(names, future.result().values)}

    def close(self):
        self._running = False
        for thread in self._threads:
            thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_a_burst_of_updates_is_served_beside_the_joint_states(tmp_path):
    robot = load_robot(robot_path('planar3'))
    errors_file = tmp_path / 'errors.yaml'
    write_errors(errors_file, robot, np.zeros((robot.dof, 5)))
    domain = free_domain()
    process = NodeProcess({'robot': 'planar3', 'order': 2, 'cache_dir': str(tmp_path / 'c'),
                           'errors_file': str(errors_file), 'persist_errors': 'true',
                           'status_period': 5.0}, domain)
    burst = None
    try:
        assert process.wait_for('ready:', 90), process.output()
        burst = Burst(domain, robot)
        assert burst.update.wait_for_service(timeout_sec=30)
        deadline = time.monotonic() + 30
        while not burst.poses:
            assert time.monotonic() < deadline, 'no corrected pose came back'
            time.sleep(0.05)

        answered = []  # update numbers, in the order their answers came
        futures = [None] * UPDATES
        start = threading.Barrier(UPDATES)

        def send(k):
            request = SetParametersAtomically.Request(parameters=[
                Parameter(name, Parameter.Type.DOUBLE_ARRAY, values).to_parameter_msg()
                for name, values in update_values(k, robot.dof).items()])
            start.wait()
            future = burst.update.call_async(request)
            # Run on the executor's thread as each answer is taken: in answer order.
            future.add_done_callback(lambda _, k=k: answered.append(k))
            futures[k] = future

        began = time.monotonic()
        senders = [threading.Thread(target=send, args=(k,)) for k in range(UPDATES)]
        for sender in senders:
            sender.start()
        for sender in senders:
            sender.join(CALL_TIMEOUT_S)
        deadline = time.monotonic() + CALL_TIMEOUT_S
        while len(answered) < UPDATES and time.monotonic() < deadline:
            time.sleep(0.01)
        ended = time.monotonic()

        # Every call answered, every one accepted (applied once: counted at the end).
        assert sorted(answered) == list(range(UPDATES))
        results = [future.result().result for future in futures]
        assert all(result.successful for result in results), \
            [result.reason for result in results if not result.successful]

        # The joint states kept coming through the burst (how fast, and the longest
        # gap, are benchmarks/update_burst.py's: no timing in a test).
        assert any(began <= t <= ended for t, _, _ in burst.poses)

        # The last update of each kind is what the node has, uses and persisted.
        last_even = [k for k in answered if k % 2 == 0][-1]
        last_odd = [k for k in answered if k % 2 == 1][-1]
        expected = update_values(last_even, robot.dof)
        expected.update(update_values(last_odd, robot.dof))
        now = burst.parameters(['errors.theta', 'errors.d', 'errors.a'])
        for name, values in expected.items():
            assert np.allclose(now[name], values, rtol=0, atol=1e-15), name
        errors = np.zeros((robot.dof, 5))
        errors[:, 0], errors[:, 1], errors[:, 2] = (expected['errors.theta'],
                                                    expected['errors.d'],
                                                    expected['errors.a'])
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            stored = load_errors(str(errors_file), robot)
            if np.allclose(stored, errors, rtol=1e-10, atol=1e-15):
                break
            time.sleep(0.05)
        assert np.allclose(stored, errors, rtol=1e-10, atol=1e-15)
        # The node is still reachable and corrects with the last errors.
        count = len(burst.poses)
        deadline = time.monotonic() + 10
        while len(burst.poses) < count + 5:
            assert time.monotonic() < deadline, 'the corrected poses stopped'
            time.sleep(0.01)
        exact = exact_pose(robot, burst.q, errors)
        position = burst.poses[-1][2].pose.position
        # Second order: what is left is third order in errors of 1.5 mrad at most.
        assert np.allclose([position.x, position.y, position.z], exact[:3, 3], atol=1e-7)
        assert 'scrpe_node' in burst.node.get_node_names()
        # Its whole log, once it has ended: each update applied (and logged) once.
        process.stop()
        assert process.output().count('error parameters updated') == UPDATES
    finally:
        if burst is not None:
            burst.close()
        process.stop()

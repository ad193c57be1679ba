# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A simulated robot cell over DDS: a trajectory controller and a tracker, for driven capture.

:class:`SimulatedCell` is one rclpy node in its own context, spun on a thread of the
test process. As a joint_trajectory_controller does, it takes
trajectory_msgs/msg/JointTrajectory on ``trajectory_topic`` and moves its joints from
where they are to the last point over that point's ``time_from_start`` (linearly),
publishing sensor_msgs/msg/JointState at ``joint_rate`` Hz; as a laser tracker does, it
publishes geometry_msgs/msg/PointStamped at ``tracker_rate`` Hz: the tool point of the
exact perturbed kinematics (:func:`scrpe_ros.model.kinematics.exact_pose`) at its
current joints, with Gaussian ``noise`` (m per axis). Both stamped with the wall clock.
Every trajectory received is kept (:attr:`trajectories`), with the joints at its
arrival (:meth:`wait_for_trajectories` waits for them); :attr:`publishing_joints`
off stops the joint states (a lost stream), as does the ``stop_joints_at``-th
trajectory; :attr:`published` keeps the latest states.
"""

import collections
import threading
import time

import numpy as np
from scrpe_ros.model.kinematics import exact_pose


class SimulatedCell:
    """The test's controller and tracker (module docstring)."""

    def __init__(self, domain: int, robot, start, errors=None, noise: float = 1e-5,
                 trajectory_topic: str = '/arm_controller/joint_trajectory',
                 measured_topic: str = '/tracker/point', joint_rate: float = 100.0,
                 tracker_rate: float = 50.0, stop_joints_at: int = 0, blocked_at: int = 0,
                 seed: int = 0):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, QoSReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from geometry_msgs.msg import PointStamped
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory
        self.robot, self.errors, self.noise = robot, errors, noise
        self.rng = np.random.default_rng(seed)
        self.lock = threading.Lock()
        self.arrived = threading.Condition(self.lock)
        self.start_q = np.asarray(start, dtype=float)
        self.target_q, self.move_start, self.move_time = self.start_q, 0.0, 0.0
        self.trajectories = []  # (names, positions, time_from_start s, joints at arrival)
        self.publishing_joints = True
        self.stop_joints_at = stop_joints_at
        #: The move (1-based) that stops halfway, as against an obstacle (0: none).
        self.blocked_at = blocked_at
        self.published = collections.deque(maxlen=200)  # the latest joint states sent
        self.types = JointState, PointStamped
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('simulated_cell', context=self.context)
        reliable = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
        self.joints = self.node.create_publisher(JointState, 'joint_states', reliable)
        self.tracker = self.node.create_publisher(PointStamped, measured_topic, reliable)
        self.node.create_subscription(JointTrajectory, trajectory_topic, self._trajectory,
                                      reliable)
        self.node.create_timer(1.0 / joint_rate, self._publish_joints)
        self.node.create_timer(1.0 / tracker_rate, self._publish_point)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def joints_now(self) -> np.ndarray:
        """Return the joints (SI) at this moment of the current move."""
        with self.lock:
            if self.move_time <= 0:
                return self.target_q.copy()
            s = min(1.0, (time.monotonic() - self.move_start) / self.move_time)
            return self.start_q + s * (self.target_q - self.start_q)

    def _trajectory(self, message) -> None:
        point = message.points[-1]
        seconds = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
        order = [list(message.joint_names).index(n) for n in self.robot.joint_names]
        target = np.array([point.positions[i] for i in order])
        now = self.joints_now()
        with self.lock:
            self.trajectories.append((list(message.joint_names), target, seconds, now))
            if len(self.trajectories) == self.blocked_at:
                target = now + 0.5 * (target - now)
            self.start_q, self.target_q = now, target
            self.move_start, self.move_time = time.monotonic(), seconds
            if len(self.trajectories) == self.stop_joints_at:
                self.publishing_joints = False
            self.arrived.notify_all()

    def wait_for_trajectories(self, count: int, timeout: float = 10.0) -> int:
        """
        Wait until ``count`` trajectories have arrived (or ``timeout`` s); return how many.

        A command's last trajectory (the hold) is acknowledged by DDS before the command
        exits, but its callback here may run a moment after: wait for it, not for a time.
        """
        with self.arrived:
            self.arrived.wait_for(lambda: len(self.trajectories) >= count, timeout)
            return len(self.trajectories)

    def _stamp(self, message) -> None:
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(time.time_ns(),
                                                                        10**9)

    def _publish_joints(self) -> None:
        if not self.publishing_joints:
            return
        JointState, _ = self.types
        message = JointState(name=list(self.robot.joint_names),
                             position=[float(v) for v in self.joints_now()])
        self._stamp(message)
        self.joints.publish(message)
        self.published.append(np.array(message.position))

    def _publish_point(self) -> None:
        _, PointStamped = self.types
        point = exact_pose(self.robot, self.joints_now(), self.errors)[:3, 3] \
            + self.rng.normal(0.0, self.noise, 3)
        message = PointStamped()
        message.header.frame_id = 'tracker'
        message.point.x, message.point.y, message.point.z = map(float, point)
        self._stamp(message)
        self.tracker.publish(message)

    def close(self) -> None:
        import rclpy
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

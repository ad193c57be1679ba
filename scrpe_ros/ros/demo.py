# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_demo``: a smooth joint trajectory on ``joint_states`` for trying the node.

Every joint follows its own sinusoid (a different frequency and phase per joint, so
the arm visits a spread of configurations): revolute joints swing
:data:`REVOLUTE_AMPLITUDE` rad about their zero, prismatic joints move between 0 and
2 * :data:`PRISMATIC_AMPLITUDE` m. Parameters: ``robot`` (YAML path or shipped name),
``rate`` (Hz, default 50), ``joint_prefix``.
"""

import math
import sys

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from .spin import accept_integers, spin_until_shutdown
from ..model.description import RobotDescription
from ..model.robot_file import load_robot
from ..resources import resolve

#: Swing of a revolute joint about its zero, rad.
REVOLUTE_AMPLITUDE = 0.8
#: Half the stroke of a prismatic joint, m (it moves over [0, 2 * amplitude]).
PRISMATIC_AMPLITUDE = 0.05
#: Frequency of joint 1, Hz; joint i runs at BASE_FREQUENCY * (1 + 0.37 * i).
BASE_FREQUENCY = 0.1
HELP = """
usage: scrpe_demo --ros-args [-p robot:=ROBOT] [-p rate:=HZ] [-p joint_prefix:=PREFIX]

Publishes a smooth joint trajectory of the robot on joint_states, for trying scrpe_node.

parameters:
  robot          robot YAML path or shipped name (default puma600)
  rate           joint states per second, Hz (default 50)
  joint_prefix   prepended to the robot file's joint names (default none)
"""


def trajectory(robot: RobotDescription, t: float):
    """
    Joint positions and velocities (SI, model order, shapes (N,)) at time ``t`` s.

    q_i(t) = c_i + A_i sin(2 pi f_i t + phi_i), with f_i = BASE_FREQUENCY (1 + 0.37 i)
    and phi_i = 0.9 i; c_i = 0 (revolute) or A_i (prismatic).
    """
    index = np.arange(robot.dof)
    revolute = np.array([j.revolute for j in robot.joints])
    amplitude = np.where(revolute, REVOLUTE_AMPLITUDE, PRISMATIC_AMPLITUDE)
    center = np.where(revolute, 0.0, PRISMATIC_AMPLITUDE)
    omega = 2 * math.pi * BASE_FREQUENCY * (1 + 0.37 * index)
    phase = omega * t + 0.9 * index
    return center + amplitude * np.sin(phase), amplitude * omega * np.cos(phase)


class TrajectoryDemo(Node):
    """Publishes :func:`trajectory` on ``joint_states`` at ``rate`` Hz."""

    def __init__(self, **kwargs):
        super().__init__('scrpe_demo', **kwargs)
        accept_integers(self, ('rate',))
        self.declare_parameter('robot', 'puma600', ParameterDescriptor(
            description='Robot YAML path, or the name of a shipped robot.',
            read_only=True))
        self.declare_parameter('rate', 50.0, ParameterDescriptor(
            description='Joint states per second, Hz.', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.1, to_value=10000.0,
                                                     step=0.0)]))
        self.declare_parameter('joint_prefix', '', ParameterDescriptor(
            description="Prepended to the robot file's joint names.", read_only=True))
        self._robot = load_robot(resolve(self.get_parameter('robot').value, 'robots'))
        prefix = self.get_parameter('joint_prefix').value
        self._names = [prefix + name for name in self._robot.joint_names]
        self._publisher = self.create_publisher(JointState, 'joint_states', 10)
        self._start = self.get_clock().now()
        rate = self.get_parameter('rate').value
        self._timer = self.create_timer(1.0 / rate, self._publish)
        self.get_logger().info(f'publishing {self._robot.name} joint states at {rate:g} Hz '
                               f'on {self._publisher.topic_name}')

    def _publish(self) -> None:
        now = self.get_clock().now()
        positions, velocities = trajectory(self._robot,
                                           (now - self._start).nanoseconds * 1e-9)
        msg = JointState(name=self._names, position=positions.tolist(),
                         velocity=velocities.tolist())
        msg.header.stamp = now.to_msg()
        self._publisher.publish(msg)


def main(args=None) -> int:
    """Publish until Ctrl-C or SIGTERM; a bad robot exits 2 with one line."""
    return spin_until_shutdown(TrajectoryDemo, 'scrpe_demo', args, HELP)


if __name__ == '__main__':
    sys.exit(main())

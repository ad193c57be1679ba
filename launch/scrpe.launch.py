# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Launch scrpe_node with config/scrpe_node.yaml, and optionally scrpe_demo.

    ros2 launch scrpe_ros scrpe.launch.py errors_file:=puma600
    ros2 launch scrpe_ros scrpe.launch.py robot:=ur5e demo:=false
    ros2 launch scrpe_ros scrpe.launch.py robot:='' demo:=false
    ros2 launch scrpe_ros scrpe.launch.py namespace:=cell1 use_sim_time:=true log_level:=debug

The last one takes the robot from the URDF that robot_state_publisher publishes on
``/robot_description`` (or pass ``params_file:=`` a copy of config/scrpe_node_urdf.yaml
with ``robot_description``, ``base_link`` and ``tip_link`` set).

The arguments override the parameters file; every other parameter comes from
``params_file`` (default: the installed config/scrpe_node.yaml, keyed ``/**`` so that it
applies in any ``namespace``). ``use_sim_time`` and ``log_level`` reach both nodes.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    """Return the node (and the demo) with the parameters file and the arguments."""
    params_file = LaunchConfiguration('params_file')
    robot = LaunchConfiguration('robot')
    namespace = LaunchConfiguration('namespace')
    use_sim_time = LaunchConfiguration('use_sim_time')
    log_level = ['--log-level', LaunchConfiguration('log_level')]
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare('scrpe_ros'), 'config', 'scrpe_node.yaml']),
            description='Parameters file of scrpe_node.'),
        DeclareLaunchArgument('robot', default_value='puma600',
                              description='Robot YAML path or shipped robot name.'),
        DeclareLaunchArgument('errors_file', default_value='',
                              description='Error-parameter YAML path or shipped name of '
                                          "the robot's errors (default none: the robot "
                                          "file's errors:, else zero)."),
        DeclareLaunchArgument('demo', default_value='true',
                              description='Also run scrpe_demo (a joint trajectory).'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='Namespace of both nodes (topics and services '
                                          'follow it).'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='Use /clock (simulation or bag time).'),
        DeclareLaunchArgument('log_level', default_value='info',
                              description='Log level: debug, info, warn, error or fatal.'),
        Node(package='scrpe_ros', executable='scrpe_node', name='scrpe_node',
             namespace=namespace, output='screen', emulate_tty=True, ros_arguments=log_level,
             parameters=[params_file, {'robot': robot,
                                       'errors_file': LaunchConfiguration('errors_file'),
                                       'use_sim_time': use_sim_time}]),
        Node(package='scrpe_ros', executable='scrpe_demo', name='scrpe_demo',
             namespace=namespace, output='screen', ros_arguments=log_level,
             parameters=[{'robot': robot, 'use_sim_time': use_sim_time}],
             condition=IfCondition(LaunchConfiguration('demo'))),
    ])

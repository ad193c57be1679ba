# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe show-errors``: the current errors of a running scrpe_node, as an errors file.

Reads the node's ``errors.*`` parameters (SI) and prints them in its robot file's
units, the format ``scrpe identify`` writes and ``scrpe update-errors`` reads: the
load term ``errors.gravity_load`` as ``gravity_load:`` (with ``mass_fingerprint:``)
when it is not all zero.
rclpy is imported only when the command runs (:mod:`scrpe_ros.ros.client`).
"""

from .common import add_force_argument, add_node_arguments, add_output_argument, \
    check_outputs, ros_module, warn, write_output
from ..model.errors_file import errors_file_data
from ..model.yaml_files import yaml_text


def add_parser(sub) -> None:
    p = sub.add_parser(
        'show-errors', help="print a running scrpe_node's errors as an errors file",
        description='Print the current errors.* parameters of a running scrpe_node as '
                    "an errors file in its robot file's units.")
    add_node_arguments(p)
    add_output_argument(p, 'ERRORS.yaml',
                        text='write the file here instead of printing it')
    add_force_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    check_outputs(args, args.output)
    client = ros_module('client')
    with client.NodeClient(args.node, args.timeout,
                           lambda message: warn(args, message)) as node:
        robot = client.node_robot(node, args.robot)
        errors, load = client.node_errors(node, robot, load=True)
    header = (f'Error parameters of {node.node} ({robot.name}; {robot.length_unit}, '
              f'{robot.angle_unit}), read by scrpe show-errors')
    write_output(yaml_text(errors_file_data(robot, errors, load), header), args.output)
    return 0

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe update-errors ERRORS.yaml``: push an errors file into a running scrpe_node.

The file is in the robot file's units (as ``scrpe identify`` writes it); it is
converted to the SI values of the node's ``errors.*`` parameters and sent to
``<node>/update_error_parameters`` in one all-or-nothing call. The node's robot (its
units, joints and fingerprint) comes from the node itself; a file made for another
robot is refused unless ``--force``. rclpy is imported only when the command runs
(:mod:`scrpe_ros.ros.client`).

The load term (``gravity_load:``) goes with them, as ``errors.gravity_load`` (k per
joint, SI, 0 where the file has none): the node then corrects with exactly the file's
errors and load term, from the same update. A file without one sets the node's to zero.
"""

import sys

from .common import add_force_argument, add_node_arguments, errors_file, ros_module, warn
from ..model.error_layout import ANGLE_KEYS, FRAMES
from ..model.robot_file import load_robot
from ..resources import resolve


def add_parser(sub) -> None:
    p = sub.add_parser(
        'update-errors', help='push an errors file into a running scrpe_node',
        description='Read an errors file (robot file units, as scrpe identify writes '
                    "it), convert it to the node's SI errors.* parameters (its "
                    'gravity_load: as errors.gravity_load) and send them to '
                    '<node>/update_error_parameters, all or nothing. Exit '
                    'status 0 when the node accepted them (and, with persist_errors, '
                    'wrote them to its errors file), 1 when it applied them but could '
                    'not write them or did not answer in time, 2 when it refused them.')
    p.add_argument('errors', metavar='ERRORS.yaml',
                   help="error parameters in the robot file's units (or a shipped name)")
    add_node_arguments(p)
    add_force_argument(p, outputs=False, errors=True)
    p.set_defaults(run=run)


def run(args) -> int:
    client = ros_module('client')
    path = resolve(args.errors, 'errors')
    robot = load_robot(resolve(args.robot, 'robots')) if args.robot else None
    # With --robot a bad file is reported before the node is looked for.
    errors, load = errors_file(args, path, robot, load=True) if robot is not None \
        else (None, {})
    with client.NodeClient(args.node, args.timeout,
                           lambda message: warn(args, message)) as node:
        robot = client.node_robot(node, args.robot)
        if errors is None:
            errors, load = errors_file(args, path, robot, load=True)
        try:
            accepted, reason, sent = client.push_errors(node, robot, errors, load)
        except client.UnknownOutcome as exc:
            # Not a failure: never say an update failed that may have been applied.
            print(f'scrpe update-errors: unknown: {exc}', file=sys.stderr)
            return 1
    if not accepted:
        raise ValueError(f'{node.node} refused the update: {reason}')
    # Accepted with a reason: applied, but its errors file could not be written
    # (persist_errors and a full disk): lost when the node restarts.
    if reason:
        print(f'{node.node} applied the errors of {args.errors} ({robot.name}, '
              f'{robot.dof} joints), not persisted, in SI:')
    else:
        print(f'{node.node} accepted the errors of {args.errors} ({robot.name}, '
              f'{robot.dof} joints), in SI:')
    for name, values in sent.items():
        print(f'  {name} [{sent_unit(name)}]: ' + ' '.join(f'{v:.9g}' for v in values))
    if reason:
        sys.stdout.flush()
        print(f'scrpe update-errors: not persisted: {node.node} {reason} (the node '
              'corrects with them until it restarts, then with what its errors file holds: '
              'send them again once it can be written)', file=sys.stderr)
        return 1
    return 0


def sent_unit(name: str) -> str:
    """Return the SI unit of a sent parameter's values, as the output shows it."""
    key = name.split('.', 1)[1]
    if key == 'gravity_load':
        return 'rad/N m, m/N prismatic'
    return 'x y z m, rx ry rz rad' if key in FRAMES else 'rad' if key in ANGLE_KEYS else 'm'

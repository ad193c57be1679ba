# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe import-urdf URDF --base LINK [--tip LINK] --output ROBOT.yaml [--units m|mm]``.

Writes the robot file whose exact kinematics equal the URDF's from ``--base`` to
``--tip`` (:mod:`scrpe_ros.urdf.urdf_import`; without ``--tip``, the one leaf below ``--base``).
"""

from .common import add_force_argument, add_output_argument, check_outputs
from ..model.yaml_files import write_yaml_atomic
from ..urdf.urdf_import import read_urdf, robot_from_urdf, yaml_dict


def add_parser(sub) -> None:
    p = sub.add_parser('import-urdf', help='robot file from a URDF (or .xacro)',
                       description='Turn the chain of a URDF between two links into a '
                                   'robot file (classic DH with base and tool) with the '
                                   "same kinematics; joint names and values are the URDF's.")
    p.add_argument('urdf', metavar='URDF', help='URDF file (.urdf, or .xacro with the '
                                                'xacro package installed)')
    p.add_argument('--base', required=True, metavar='LINK', help='base link of the chain')
    p.add_argument('--tip', metavar='LINK',
                   help='tip link (tool point; default: the one leaf link below --base, '
                        "as the node's tip_link)")
    add_output_argument(p, 'ROBOT.yaml', 'robot file to write', required=True)
    p.add_argument('--units', choices=('m', 'mm'), default='m',
                   help='length unit of the robot file (default m; angles in rad)')
    add_force_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    check_outputs(args, args.output)
    urdf = read_urdf(args.urdf)
    tip = args.tip or urdf.default_tip(args.base)
    robot = robot_from_urdf(urdf, args.base, tip, args.units)
    write_yaml_atomic(args.output, yaml_dict(robot), header=(
        f'{robot.name}: {args.base} -> {tip} of {args.urdf} (scrpe import-urdf)\n'
        "classic DH with base and tool, exact to the URDF; joint values are the URDF's"))
    print(f'{args.output}: {robot.name}, {robot.dof} joints '
          f'({", ".join(robot.joint_names)})')
    return 0

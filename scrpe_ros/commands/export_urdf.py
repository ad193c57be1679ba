# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe export-urdf URDF --base LINK --tip LINK --errors E.yaml --output OUT``.

Writes the URDF with the chain's joint origins calibrated, or those origins as a
kinematics YAML (:mod:`scrpe_ros.urdf.urdf_export`), or ur_description's kinematics
file of a ur_description chain (:mod:`scrpe_ros.urdf.ur_kinematics`).

An errors file with a load term (``gravity_load:``) is written without it (a URDF has
no place for an error that depends on the configuration): one warning line with the
position RMS it leaves out over sampled configurations, exit status 1.
"""

import sys

import numpy as np

from .common import add_errors_argument, add_force_argument, add_output_argument, \
    check_outputs, errors_from_args, write_output
from ..model.gravity import loaded_errors
from ..model.kinematics import exact_pose
from ..model.yaml_files import write_yaml_atomic
from ..urdf.ur_kinematics import check_ur_chain, ur_kinematics
from ..urdf.urdf_export import calibrated_origins, calibrated_urdf_text, check_error_range, \
    kinematics_yaml, largest_change
from ..urdf.urdf_import import parse_urdf, read_urdf_source, robot_from_urdf


def add_parser(sub) -> None:
    p = sub.add_parser('export-urdf', help='calibrated URDF (or kinematics YAML) from a URDF '
                                           'and errors',
                       description='Write the URDF with the joint origins of the chain '
                                   'from --base to --tip changed so that its kinematics '
                                   "equal scrpe's exact corrected kinematics (evaluate "
                                   '--order exact of the chain import-urdf makes), base '
                                   'and tool errors included; everything else is kept. '
                                   "Or (--format ur) ur_description's kinematics file "
                                   'that builds that chain.')
    p.add_argument('urdf', metavar='URDF', help='URDF file (.urdf, or .xacro with the '
                                                'xacro package installed: written expanded)')
    p.add_argument('--base', required=True, metavar='LINK', help='base link of the chain')
    p.add_argument('--tip', required=True, metavar='LINK', help='tip link (tool point)')
    add_errors_argument(p, required=True,
                        text='error parameters of the chain as import-urdf imports it '
                             '(a path, or a shipped name: ur5e_urdf)')
    p.add_argument('--units', choices=('m', 'mm'), default='m',
                   help='length unit of the errors, as import-urdf --units (default m; '
                        'angles in rad)')
    add_output_argument(p, 'CALIBRATED.urdf', 'file to write', required=True)
    p.add_argument('--format', choices=('urdf', 'yaml', 'ur'), default='urdf',
                   help='urdf: the whole URDF (default); yaml: the origins of the chain '
                        "joints only, keyed by joint name, in ur_description's "
                        "default_kinematics.yaml shape; ur: ur_description's kinematics "
                        'file itself (shoulder .. wrist_3 and hash, for ur_robot_driver '
                        'as kinematics_params_file), of the chain base_link -> tool0 of a '
                        'URDF ur_description made, with a tcp entry (tool0 -> TCP) for '
                        "the errors after wrist_3's rotation")
    add_force_argument(p, errors=True)
    p.set_defaults(run=run)


def run(args) -> int:
    check_outputs(args, args.output)
    source = read_urdf_source(args.urdf)
    urdf = parse_urdf(source.text, args.urdf)
    if args.format == 'ur':
        check_ur_chain(urdf, args.base, args.tip)
    robot = robot_from_urdf(urdf, args.base, args.tip, args.units)
    errors, gravity_load = errors_from_args(
        args, robot, lambda errors, source: check_error_range(robot, errors, source),
        load=True)
    status = _write(args, source, urdf, robot, errors)
    if not gravity_load:
        return status
    rms, largest = load_left_out(robot, errors, gravity_load)
    print(f'scrpe export-urdf: warning: {args.errors}: the load term gravity_load '
          f'({" ".join(gravity_load)}) has no URDF form: {args.output} holds the geometric '
          f'errors only, which leaves out {rms * 1e3:.3g} mm RMS ({largest * 1e3:.3g} mm '
          f'at most) of tool position over {LEFT_OUT_SAMPLES} configurations within the '
          'joint limits (exit status 1)', file=sys.stderr)
    return 1


#: Configurations (uniform within the joint limits, ±pi without) the left-out RMS is over.
LEFT_OUT_SAMPLES = 1000


def load_left_out(robot, errors, gravity_load) -> tuple:
    """Return (RMS, largest) tool position change (m) the load term makes, over samples."""
    rng = np.random.default_rng(0)
    low = np.array([j.limits[0] if j.limits else -np.pi for j in robot.joints])
    high = np.array([j.limits[1] if j.limits else np.pi for j in robot.joints])
    q = rng.uniform(low, high, size=(LEFT_OUT_SAMPLES, robot.dof))
    moved = exact_pose(robot, q, loaded_errors(robot, errors, gravity_load, q))
    change = np.linalg.norm(moved[:, :3, 3] - exact_pose(robot, q, errors)[:, :3, 3], axis=1)
    return float(np.sqrt(np.mean(change ** 2))), float(change.max())


def _write(args, source, urdf, robot, errors) -> int:
    """Write the calibrated URDF (or YAML, or ur kinematics) of the geometric errors."""
    origins = calibrated_origins(urdf, args.base, args.tip, robot, errors, args.errors)
    if args.format == 'ur':
        return _write_ur(args, urdf, robot, errors, origins)
    if args.format == 'yaml':
        write_yaml_atomic(args.output, kinematics_yaml(origins), header=(
            f'joint origins of {args.base} -> {args.tip} of {args.urdf}, calibrated with '
            f'{args.errors} (scrpe export-urdf)\n'
            'per URDF joint: origin xyz (m) and rpy (rad) relative to its parent link'))
    else:
        # In the URDF's encoding and line-ending style (CRLF, CR or LF), as it was.
        write_output(calibrated_urdf_text(source.text, args.urdf, origins), args.output,
                     source.encoding, newline='')
    changed = [o.joint for o in origins if o.changed]
    length, angle = largest_change(urdf, origins)
    print(f'{args.output}: {len(changed)} of {len(origins)} joint origins of '
          f'{args.base} -> {args.tip} changed ({", ".join(changed) or "none"}); largest '
          f'change {length * 1e3:.4g} mm, {angle * 1e3:.4g} mrad')
    return 0


def _write_ur(args, urdf, robot, errors, origins) -> int:
    result = ur_kinematics(urdf, args.base, args.tip, robot, errors, origins)
    header = (f"ur_description kinematics (ur_robot_driver's kinematics_params_file) of "
              f'{args.base} -> {args.tip} of {args.urdf},\ncalibrated with {args.errors} '
              '(scrpe export-urdf --format ur); m, rad')
    if result.tcp is not None:
        header += ("\ntcp: tool0 -> TCP, what the six entries cannot hold (wrist_3's a, "
                   "alpha, beta and the tool error): the controller's TCP")
    write_output(result.text(header), args.output)
    print(f'{args.output}: ur_description kinematics of {args.base} -> {args.tip}, '
          f'hash {result.hash}')
    if result.tcp is not None:
        pose = ', '.join(f'{v:.6g}' for v in result.tcp_pose())
        print(f"{args.output}: tcp: wrist_3's a, alpha, beta and the tool error act after "
              "wrist_3's rotation, which the kinematics cannot hold: set the controller's "
              f'TCP to the tcp entry, p[{pose}] (m, rotation vector rad)')
    return 0

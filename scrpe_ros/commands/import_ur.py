# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe import-ur CALIBRATION.conf --model ur10e --output ROBOT.yaml``.

Reads a Universal Robots calibration.conf and writes the calibrated robot exactly;
``--fit-errors`` also writes the nominal model's small errors that reproduce it (see
:mod:`scrpe_ros.urdf.ur_calibration`).
"""

import json

from .common import add_cache_arguments, add_force_argument, add_order_argument, \
    add_output_argument, check_outputs, write_output
from ..model.errors_file import errors_file_data
from ..model.robot_file import load_robot
from ..model.yaml_files import write_yaml_atomic
from ..model_loading import load_compiled_model, load_error_jacobian
from ..resources import resolve
from ..urdf.ur_calibration import calibrated_robot, exact_yaml_dict, fit_small_errors, \
    parse_calibration


def add_parser(sub) -> None:
    p = sub.add_parser('import-ur', help='robot file from a UR calibration.conf',
                       description='Turn a Universal Robots factory calibration (DH '
                                   'deltas in calibration.conf) into an exact robot '
                                   'file, and optionally into small errors of the '
                                   'nominal model.')
    p.add_argument('calibration', metavar='CALIBRATION.conf',
                   help='calibration.conf from the controller')
    p.add_argument('--model', required=True, metavar='ROBOT',
                   help='nominal robot the deltas apply to (ur5e, ur10e or a path)')
    add_output_argument(p, 'ROBOT.yaml', required=True,
                        text='calibrated robot (m / rad, full precision)')
    p.add_argument('--name', default='', help='robot name (default MODEL_calibrated)')
    p.add_argument('--fit-errors', metavar='ERRORS.yaml',
                   help='also fit nominal + small five-parameter errors to the '
                        'calibrated robot and write them (nominal robot file units)')
    add_order_argument(p, what='model order of the fit')
    p.add_argument('--samples', type=int, default=200,
                   help='configurations of the fit, and as many to validate it '
                        '(default 200)')
    p.add_argument('--report', metavar='REPORT.json', help='write the fit report as JSON')
    add_force_argument(p)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def run(args) -> int:
    if args.report and not args.fit_errors:
        raise ValueError('--report describes the fit: give --fit-errors too')
    if args.samples < 10:
        raise ValueError('--samples must be at least 10')
    check_outputs(args, args.output, args.fit_errors, args.report)
    nominal = load_robot(resolve(args.model))
    try:
        with open(args.calibration, encoding='utf-8') as stream:
            text = stream.read()
    except FileNotFoundError:
        raise ValueError(f'{args.calibration}: no such calibration file') from None
    except UnicodeDecodeError:
        raise ValueError(f'{args.calibration}: not a text file') from None
    deltas = parse_calibration(text, args.calibration)
    robot = calibrated_robot(nominal, deltas, args.name, args.calibration)
    write_yaml_atomic(args.output, exact_yaml_dict(robot),
                      header=f'{robot.name}: {nominal.name} with the DH deltas of '
                             f'{args.calibration}\n(exact calibrated DH, m / rad, full '
                             'precision; large d on near-parallel axes are expected)')
    print(f'{args.output}: {robot.name} ({nominal.name} + '
          f'{", ".join(sorted(deltas))})')
    if not args.fit_errors:
        return 0
    compiled = load_compiled_model(nominal, args.order, cache_dir=args.cache_dir,
                                   use_cache=not args.no_cache)
    jacobian = load_error_jacobian(nominal, args.order, cache_dir=args.cache_dir,
                                   use_cache=not args.no_cache)
    fit = fit_small_errors(compiled, jacobian, robot, args.samples)
    write_yaml_atomic(args.fit_errors, errors_file_data(nominal, fit.result.errors),
                      header=f'Small errors of {nominal.name} fitted to {robot.name} '
                             f'(hayati5, order {args.order})\nvalidation: position RMS '
                             f'{fit.validation["position_rms"]:.3g} m, orientation RMS '
                             f'{fit.validation["orientation_rms"]:.3g} rad')
    print(f'{args.fit_errors}: {fit.result.identifiability.rank} errors of '
          f'{nominal.name}; residual on {args.samples} new configurations: position '
          f'RMS {fit.validation["position_rms"]:.3g} m (max '
          f'{fit.validation["position_max"]:.3g}), orientation RMS '
          f'{fit.validation["orientation_rms"]:.3g} rad (max '
          f'{fit.validation["orientation_max"]:.3g})')
    if args.report:
        fit_rms = fit.result.rms(fit.result.residual_after)
        write_output(json.dumps({
            'robot': robot.name, 'nominal': nominal.name, 'order': args.order,
            'samples': args.samples, 'identified': fit.result.identifiability.rank,
            'unidentifiable': fit.result.identifiability.unidentifiable,
            'fit_residual_rms_m_rad': fit_rms, 'validation_m_rad': fit.validation},
            indent=2) + '\n', args.report)
    return 0

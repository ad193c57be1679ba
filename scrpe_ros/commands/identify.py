"""
``scrpe identify ROBOT.yaml MEASUREMENTS.csv``: calibrate the error parameters.

MEASUREMENTS.csv (robot file units): a header row, then one row per measured
configuration: the N joint values (columns named by joint name or q1..qN), x, y, z of
the measured end-effector position and optionally qx, qy, qz, qw (orientation).
Writes an errors YAML like config/errors/*.yaml; the rule for parameters that the data
cannot determine is in :mod:`scrpe_ros.identification`.
"""

import json

from .common import add_cache_arguments, add_robot_argument, robot_from_args, \
    write_output
from ..identification import DEFAULT_TOLERANCE, Identifier, MODELS, read_measurements, \
    report_document
from ..pipeline import load_compiled_model, load_error_jacobian
from ..robot import errors_to_yaml_dict, write_yaml_atomic


def add_parser(sub) -> None:
    p = sub.add_parser('identify', help='identify error parameters from measured poses',
                       description='Estimate the 5N error parameters from measured '
                                   'end-effector poses by iterated least squares on '
                                   'the derived model; both error models are fitted and '
                                   'compared, the chosen one is written.')
    add_robot_argument(p)
    p.add_argument('measurements', metavar='MEASUREMENTS.csv',
                   help='joint values, x y z [qx qy qz qw] per row (robot file units)')
    p.add_argument('--order', type=int, choices=(1, 2), default=1,
                   help='model order (default 1: its O(eps^2) model error, ~1e-6 m for '
                        'mm/mrad errors, is far below measurement noise)')
    p.add_argument('--model', choices=MODELS, default='hayati5',
                   help='hayati5: five errors per link; dh4: classic DH, beta fixed at 0 '
                        '(default hayati5)')
    p.add_argument('--fix', nargs='+', default=[], metavar='PARAM',
                   help='pin parameters at zero (theta3 beta2 d1 ...)')
    p.add_argument('--tolerance', type=float, default=DEFAULT_TOLERANCE,
                   help='pivot tolerance of the identifiability rule '
                        f'(default {DEFAULT_TOLERANCE:g})')
    p.add_argument('--orientation-weight', type=float, default=None, metavar='L',
                   help='length units per radian for orientation residuals '
                        "(default: the robot's reach, sum of |a| + |d|)")
    p.add_argument('--output', required=True, metavar='ERRORS.yaml',
                   help='identified errors (robot file units)')
    p.add_argument('--report', metavar='REPORT.json', help='write the JSON report')
    p.add_argument('--plot', metavar='FILE.png',
                   help='residual per measurement before and after (PNG, SVG, PDF)')
    add_cache_arguments(p)
    p.set_defaults(run=run)


def plot_residuals(path: str, robot, result) -> None:
    """Position residual per measurement before and after, log scale."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    index = np.arange(1, result.residual_before.shape[0] + 1)
    figure, axes = plt.subplots(figsize=(8, 4.5))
    axes.semilogy(index, result.residual_before[:, 0] / robot.length_scale, 'o-',
                  label='before (nominal model)')
    axes.semilogy(index, result.residual_after[:, 0] / robot.length_scale, 's-',
                  label=f'after ({result.model})')
    axes.set_xlabel('measurement')
    axes.set_ylabel(f'position residual [{robot.length_unit}]')
    axes.set_title(f'{robot.name}: identification residuals')
    axes.grid(True, which='both', alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def run(args) -> int:
    robot = robot_from_args(args)
    data = read_measurements(args.measurements, robot)
    if args.orientation_weight is not None and not args.orientation_weight > 0:
        raise ValueError('--orientation-weight must be positive')
    if not 0 < args.tolerance < 1:
        raise ValueError('--tolerance must be between 0 and 1')
    weight = None if args.orientation_weight is None \
        else args.orientation_weight * robot.length_scale
    compiled = load_compiled_model(robot, args.order, cache_dir=args.cache_dir,
                                   use_cache=not args.no_cache)
    jacobian = load_error_jacobian(robot, args.order, cache_dir=args.cache_dir,
                                   use_cache=not args.no_cache)
    identifier = Identifier(compiled, jacobian, data, weight)
    result = identifier.fit(args.model, args.fix, args.tolerance)
    others = [identifier.fit(m, args.fix, args.tolerance) for m in MODELS
              if m != args.model]
    doc = report_document(robot, result, data, args.order, others)
    write_yaml_atomic(args.output, errors_to_yaml_dict(robot, result.errors),
                      header=f'Identified by scrpe identify ({args.model}, order '
                             f'{args.order}) from {args.measurements}\nrobot file units '
                             f'({robot.length_unit}, {robot.angle_unit})')
    if args.report:
        write_output(json.dumps(doc, indent=2) + '\n', args.report)
    if args.plot:
        plot_residuals(args.plot, robot, result)
    before, after = doc['residual_rms']['before'], doc['residual_rms']['after']
    ident = doc['identifiability']
    print(f'{robot.name}: {data.count} measurements, {ident["rank"]} of '
          f'{ident["parameters"]} parameters identified ({args.model}, order '
          f'{args.order}), condition number {ident["condition_number"]:.3g}')
    print(f'position RMS {before["position"]:.6g} -> {after["position"]:.6g} '
          f'{robot.length_unit}' + (f'; orientation RMS {before["orientation"]:.6g} -> '
                                    f'{after["orientation"]:.6g} {robot.angle_unit}'
                                    if data.rotation is not None else ''))
    for model in doc['comparison']['models']:
        print(f'  {model["model"]}: position RMS '
              f'{model["residual_rms"]["position"]:.6g} {robot.length_unit}')
    print(f'better fit: {doc["comparison"]["better"]} (x'
          f'{doc["comparison"]["position_rms_ratio"] or float("nan"):.3g})')
    return 0

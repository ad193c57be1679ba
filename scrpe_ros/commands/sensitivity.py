# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
r"""
``scrpe sensitivity``: one-at-a-time sweeps and the workspace map of the errors.

Sweeps (the paper's Figure 10)::

    scrpe sensitivity planar3 --errors planar3 --joints 40 20 -70 --order 1 \\
        --sweep a2:0:1 --sweep theta2:0:1 --relative --plot fig10.png --csv fig10.csv

Workspace map (ranked contributions of the errors over random configurations)::

    scrpe sensitivity puma600 --errors puma600 --workspace --samples 1000 \\
        --plot ranked.png --csv ranked.csv
"""

import csv
import io
import sys

import numpy as np

from .common import add_cache_arguments, add_errors_argument, add_force_argument, \
    add_joints_argument, add_order_argument, add_robot_argument, check_outputs, \
    errors_from_args, parse_joints, robot_from_args, seed_value, SENSITIVITY_ORDER, \
    warn, write_output
from .plots import check_plot_path, save_figure
from ..calibration import sensitivity
from ..calibration.sensitivity import is_angle, nominal_value, parse_sweep, sweep, unit_errors, \
    workspace_contributions
from ..evaluation.jacobians import parameter_index
from ..evaluation.loaded import with_load
from ..model.error_layout import describe_violations, small_error_violations
from ..model_loading import load_compiled_model, load_error_jacobian


def add_parser(sub) -> None:
    p = sub.add_parser('sensitivity', help='sensitivity sweeps and workspace error map',
                       description='One-at-a-time sweeps of error parameters at a '
                                   'configuration (|dT| against the parameter), or the '
                                   'ranked contribution of each error over the '
                                   'workspace. Robot file units throughout.')
    add_robot_argument(p)
    add_errors_argument(p)
    add_joints_argument(p, text='configuration of the sweeps (robot file units)')
    p.add_argument('--sweep', action='append', default=[], metavar='PARAM:START:STOP',
                   help='sweep one error, e.g. a2:0:1 (repeat for more curves)')
    p.add_argument('--relative', action='store_true',
                   help='plot against the error relative to the nominal parameter '
                        '(Da2/a2; Dtheta2/theta2 with theta2 the joint angle)')
    p.add_argument('--points', type=int, default=51, help='points per sweep (default 51)')
    p.add_argument('--workspace', action='store_true',
                   help='rank the errors by their RMS contribution over random '
                        'configurations instead of sweeping')
    p.add_argument('--samples', type=int, default=1000,
                   help='configurations of the workspace map (default 1000, at most '
                        f'{sensitivity.MAX_SAMPLES})')
    p.add_argument('--seed', type=seed_value, default=0, help='random seed (default 0)')
    p.add_argument('--per-unit', action='store_true',
                   help='workspace map per one file unit of each error instead of '
                        'the given errors')
    add_order_argument(p, default=SENSITIVITY_ORDER, note='as in the paper')
    p.add_argument('--plot', metavar='FILE', help='plot file (PNG, SVG, PDF by extension)')
    p.add_argument('--csv', metavar='FILE', help='data as CSV (default: standard output)')
    add_force_argument(p, errors=True)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def _csv_text(header, rows) -> str:
    stream = io.StringIO()
    writer = csv.writer(stream, lineterminator='\n')
    writer.writerow(header)
    writer.writerows(rows)
    return stream.getvalue()


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _unit(robot, name: str) -> str:
    return robot.angle_unit if is_angle(robot, name) else robot.length_unit


def run_sweeps(args, robot, compiled, errors) -> str:
    if not args.joints:
        raise ValueError('--sweep needs --joints (the configuration)')
    values = parse_joints(args, robot)
    if args.points < 2:
        raise ValueError('--points must be at least 2')
    q = robot.joints_to_si(values)
    sweeps = []
    for text in args.sweep:
        name, start, stop = parse_sweep(text, robot)
        scale = robot.angle_scale if _unit(robot, name) == robot.angle_unit \
            else robot.length_scale
        if args.relative and nominal_value(robot, name, q) == 0:
            raise ValueError(f'--relative: the nominal {name} is 0 at this '
                             'configuration; sweep it without --relative')
        result = sweep(compiled, q, errors, name, np.linspace(start, stop, args.points) * scale)
        bad = np.flatnonzero(~(np.isfinite(result.position_error)
                               & np.isfinite(result.orientation_error)))
        if bad.size:
            raise ValueError(f'--sweep {text}: the result is not finite at D{name} = '
                             f'{result.values[bad[0]] / scale:g} {_unit(robot, name)} (an '
                             'error too large for floating point?)')
        sweeps.append((result, scale))
        # The farther end beyond the small-error bound: one warning line, as for --errors.
        end = robot.layout.zero_vector()
        end[parameter_index(name, robot)] = (start if abs(start) > abs(stop) else stop) * scale
        violations = small_error_violations(end, layout=robot.layout)
        if violations:
            warn(args, f'--sweep {text}: {describe_violations(robot, violations)}')
    rows = []
    for result, scale in sweeps:
        for k in range(result.values.size):
            rows.append([result.parameter, f'{result.values[k] / scale:.12g}',
                         f'{result.relative[k]:.12g}',
                         f'{result.position_error[k] / robot.length_scale:.12g}',
                         f'{result.orientation_error[k] / robot.angle_scale:.12g}'])
    if args.plot:
        plt = _pyplot()
        figure, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        for result, scale in sweeps:
            x = result.relative if args.relative else result.values / scale
            label = f'D{result.parameter}'
            axes[0].plot(x, result.position_error / robot.length_scale, label=label)
            axes[1].plot(x, result.orientation_error / robot.angle_scale, label=label)
        xlabel = 'error / nominal parameter' if args.relative \
            else 'error [' + ', '.join(sorted({_unit(robot, r.parameter)
                                               for r, _ in sweeps})) + ']'
        for ax, what, unit in ((axes[0], 'position error |dp|', robot.length_unit),
                               (axes[1], 'orientation error', robot.angle_unit)):
            ax.set_xlabel(xlabel)
            ax.set_ylabel(f'{what} [{unit}]')
            ax.grid(True, alpha=0.3)
            ax.legend()
        figure.suptitle(f'{robot.name}: one-at-a-time sensitivity, order {args.order}, '
                        f'joints {" ".join(args.joints)}')
        figure.tight_layout()
        save_figure(figure, args.plot)
    summary = []
    for result, scale in sweeps:
        ends = [0, -1]
        value = ' .. '.join(f'{result.values[k] / scale:.4g}' for k in ends)
        ratio = ' .. '.join(f'{result.relative[k]:.4g}' for k in ends)
        position = ' .. '.join(f'{result.position_error[k] / robot.length_scale:.4g}'
                               for k in ends)
        orientation = ' .. '.join(
            f'{result.orientation_error[k] / robot.angle_scale:.4g}' for k in ends)
        summary.append(f'D{result.parameter} {value} {_unit(robot, result.parameter)} '
                       f'(relative {ratio}): position error {position} '
                       f'{robot.length_unit}, orientation error {orientation} '
                       f'{robot.angle_unit}')
    return _csv_text(['parameter', 'value', 'relative', 'position_error',
                      'orientation_error'], rows), summary


def run_workspace(args, robot, compiled, errors) -> str:
    if args.samples < 1:
        raise ValueError('--samples must be at least 1')
    if args.samples > sensitivity.MAX_SAMPLES:
        raise ValueError(f'--samples {args.samples}: at most {sensitivity.MAX_SAMPLES} '
                         'configurations (the RMS over more changes little)')
    if args.per_unit:
        errors = unit_errors(robot)
    elif not np.any(errors.vector):
        raise ValueError('all error parameters are zero: give --errors or --per-unit')
    Q = robot.sample_configurations(args.samples, args.seed)
    jacobian = with_load(load_error_jacobian(robot, args.order, cache_dir=args.cache_dir,
                                             use_cache=not args.no_cache),
                         getattr(compiled, 'gravity_load', {}))
    ranked = workspace_contributions(compiled, jacobian, errors, Q)
    scales = dict(zip((c.parameter for c in ranked), [
        robot.angle_scale if _unit(robot, c.parameter) == robot.angle_unit
        else robot.length_scale for c in ranked]))
    rows = [[k + 1, c.parameter, f'{c.error / scales[c.parameter]:.12g}',
             f'{c.position / robot.length_scale:.12g}',
             f'{c.orientation / robot.angle_scale:.12g}'] for k, c in enumerate(ranked)]
    if args.plot:
        plt = _pyplot()
        shown = [c for c in ranked if c.position > 0 or c.orientation > 0]
        figure, axes = plt.subplots(figsize=(max(6, 0.35 * len(shown) + 2), 4.5))
        axes.bar([f'D{c.parameter}' for c in shown],
                 [c.position / robot.length_scale for c in shown])
        axes.set_ylabel(f'RMS position error from the parameter [{robot.length_unit}]')
        axes.set_title(f'{robot.name}: contribution of each error over {args.samples} '
                       'random configurations' + (' (per unit error)' if args.per_unit
                                                  else ''))
        axes.tick_params(axis='x', rotation=90)
        axes.grid(True, axis='y', alpha=0.3)
        figure.tight_layout()
        save_figure(figure, args.plot)
    top = ', '.join(f'D{c.parameter} {c.position / robot.length_scale:.3g}'
                    for c in ranked[:5])
    summary = [f'largest RMS position contributions over {args.samples} configurations '
               f'({robot.length_unit}): {top}']
    return _csv_text(['rank', 'parameter', 'error', 'position_rms', 'orientation_rms'],
                     rows), summary


def run(args) -> int:
    check_outputs(args, args.plot, args.csv)
    check_plot_path(args.plot)
    robot = robot_from_args(args)
    if args.workspace == bool(args.sweep):
        raise ValueError('give either --sweep PARAM:START:STOP (with --joints) or '
                         '--workspace')
    errors, gravity_load = errors_from_args(args, robot, load=True)
    compiled = with_load(load_compiled_model(robot, args.order, cache_dir=args.cache_dir,
                                             use_cache=not args.no_cache), gravity_load)
    text, summary = run_workspace(args, robot, compiled, errors) if args.workspace \
        else run_sweeps(args, robot, compiled, errors)
    write_output(text, args.csv)
    # The summary: on standard output when the data went to a file, else beside it.
    stream = sys.stdout if args.csv else sys.stderr
    for line in summary:
        print(line, file=stream)
    return 0

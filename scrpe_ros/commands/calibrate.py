# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe calibrate ROBOT --drive POSES.csv --trajectory-topic T --measured T --output-dir DIR``.

The whole calibration loop in one command, each step the command of its name run
in this process (its parser's defaults, its checks, its messages):

1. ``scrpe capture --drive`` (:mod:`scrpe_ros.commands.driven_capture`): the robot
   driven through the postures, DIR/measurements.csv;
2. the rows split (``--validate-fraction``, a seeded random share held out:
   DIR/fit.csv and DIR/held_out.csv) and ``scrpe identify`` on the fitted rows with
   its defaults, the held-out rows scored by its ``--validate``: DIR/errors.yaml and
   DIR/report.json;
3. with ``--urdf``, ``scrpe export-urdf``: DIR/calibrated.urdf;
4. with ``--push NODE``, ``scrpe update-errors`` to the running node.

DIR/summary.md says what was done and the position error on the held-out postures
before (nominal) and after (calibrated). The first step that fails stops the loop
with its message (prefixed with the step's name); what was written stays.
"""

import argparse
import json
import os

from .common import add_force_argument, add_robot_argument, robot_from_args
from .driven_capture import add_capture_rule_arguments, add_drive_arguments, capture_driven
from ..calibration.identification import split_holdout
from ..calibration.measurements import read_measurements, write_measurements
from ..files import atomic_open
from ..urdf.urdf_import import parse_urdf, read_urdf_text, robot_from_urdf

#: The files the command writes in DIR.
FILES = {'measurements': 'measurements.csv', 'fit': 'fit.csv', 'held_out': 'held_out.csv',
         'errors': 'errors.yaml', 'report': 'report.json', 'urdf': 'calibrated.urdf',
         'summary': 'summary.md'}
DEFAULT_VALIDATE_FRACTION = 0.25


def add_parser(sub) -> None:
    p = sub.add_parser(
        'calibrate', help='drive, capture, identify, export and push in one command',
        description='Drive the robot through the postures of POSES.csv and record a '
                    'row at each (scrpe capture --drive), identify the errors from a '
                    "share of the rows with identify's defaults and score the rest "
                    '(identify --validate), write the calibrated URDF (export-urdf, '
                    'with --urdf) and push the errors to a running scrpe_node '
                    '(update-errors, with --push). The measured topic is read in the '
                    "robot's base frame. Stops at the first step that fails.")
    add_robot_argument(p)
    add_drive_arguments(p, required=True)
    p.add_argument('--measured', required=True, metavar='TOPIC',
                   help="the measuring system's topic (PointStamped or PoseStamped, m, "
                        "in the robot's base frame)")
    p.add_argument('--output-dir', required=True, metavar='DIR',
                   help='where the measurements, fit and held-out rows, errors, report, '
                        'calibrated URDF and summary.md go (made if missing)')
    p.add_argument('--validate-fraction', type=float, default=DEFAULT_VALIDATE_FRACTION,
                   metavar='F', help='share of the postures held out of the fit and '
                                     'scored before and after (default '
                                     f'{DEFAULT_VALIDATE_FRACTION:g}; 0: none)')
    p.add_argument('--urdf', metavar='URDF',
                   help='the URDF ROBOT was imported from (scrpe import-urdf): write it '
                        'calibrated (needs --base and --tip)')
    p.add_argument('--base', metavar='LINK', help='with --urdf: base link of the chain')
    p.add_argument('--tip', metavar='LINK', help='with --urdf: tip link of the chain')
    p.add_argument('--push', metavar='NODE',
                   help='push the errors into this running scrpe_node (update-errors)')
    add_capture_rule_arguments(p)
    add_force_argument(p)
    p.set_defaults(run=run)


def run_step(name: str, module, argv) -> int:
    """Run the command ``name`` (its ``module``) on ``argv``; its ValueError named."""
    parser = argparse.ArgumentParser(prog=f'scrpe {name}')
    module.add_parser(parser.add_subparsers(dest='command'))
    args = parser.parse_args([name] + [str(a) for a in argv])
    args.command = 'calibrate'
    try:
        return module.run(args) or 0
    except ValueError as exc:
        raise ValueError(f'{name}: {exc}') from None


def _check(args, paths) -> None:
    """Refuse bad options and existing outputs before anything moves."""
    if not 0 <= args.validate_fraction < 1:
        raise ValueError('--validate-fraction must be at least 0 and below 1, got '
                         f'{args.validate_fraction:g}')
    if args.urdf is not None:
        if args.base is None or args.tip is None:
            raise ValueError('--urdf needs --base and --tip (the chain ROBOT was imported '
                             'from)')
        robot_from_urdf(parse_urdf(read_urdf_text(args.urdf), args.urdf), args.base,
                        args.tip)
    elif args.base is not None or args.tip is not None:
        raise ValueError('--base and --tip go with --urdf')
    if os.path.exists(args.output_dir) and not os.path.isdir(args.output_dir):
        raise ValueError(f'{args.output_dir}: not a directory')
    if not args.force:
        for path in paths.values():
            if os.path.exists(path):
                raise ValueError(f'{path}: already exists; not overwriting (--force '
                                 'replaces it)')


def run(args) -> int:
    from . import export_urdf, identify, update_errors
    paths = {key: os.path.join(args.output_dir, name) for key, name in FILES.items()}
    _check(args, paths)
    robot = robot_from_args(args)
    os.makedirs(args.output_dir, exist_ok=True)
    try:
        status, captured = capture_driven(args, robot, paths['measurements'])
    except ValueError as exc:
        raise ValueError(f'capture: {exc}') from None
    if status:
        return status
    data = captured.measurements
    fitted, held = split_holdout(data.count, args.validate_fraction)
    write_measurements(paths['fit'], robot, data.subset(fitted))
    validate = []
    if held.size:
        write_measurements(paths['held_out'], robot, data.subset(held))
        validate = ['--validate', paths['held_out']]
    force = ['--force'] if args.force else []
    run_step('identify', identify, [args.robot, paths['fit'], '--output', paths['errors'],
                                    '--report', paths['report']] + validate + force)
    done = [f'errors: {FILES["errors"]}, report: {FILES["report"]}']
    write_summary(paths, robot, args, len(fitted), done)
    if args.urdf is not None:
        run_step('export-urdf', export_urdf, [
            args.urdf, '--base', args.base, '--tip', args.tip, '--errors', paths['errors'],
            '--units', robot.length_unit, '--output', paths['urdf']] + force)
        done.append(f'calibrated URDF: {FILES["urdf"]}')
        write_summary(paths, robot, args, len(fitted), done)
    if args.push is not None:
        status = run_step('update-errors', update_errors,
                          [paths['errors'], '--node', args.push, '--robot', args.robot,
                           '--timeout', repr(args.timeout)])
        if status:
            return status
        done.append(f'errors pushed to {args.push}')
        write_summary(paths, robot, args, len(fitted), done)
    print(f'{paths["summary"]}: ' + '; '.join(done))
    return 0


def write_summary(paths, robot, args, fitted: int, done) -> None:
    """Write DIR/summary.md: the rows, the held-out errors before and after, the files."""
    with open(paths['report'], encoding='utf-8') as stream:
        report = json.load(stream)
    unit = robot.length_unit
    rms = report['residual_rms']
    lines = [f'# scrpe calibrate: {robot.name}', '',
             f'- postures: {args.drive}; rows recorded: '
             f'{read_measurements(paths["measurements"], robot).count} '
             f'({FILES["measurements"]})',
             f'- fitted: {fitted} rows ({FILES["fit"]}), model {report.get("model")}, '
             f'order {report.get("order")}', '',
             f'| position error ({unit}) | before (nominal) | after (calibrated) |',
             '|---|---|---|',
             f'| fitted rows, RMS | {rms["before"]["position"]:.6g} | '
             f'{rms["after"]["position"]:.6g} |']
    for entry in report.get('validation', ()):
        lines += [f'| held-out rows ({entry["rows"]}, {FILES["held_out"]}), RMS | '
                  f'{entry["before"]["rms"]:.6g} | {entry["after"]["rms"]:.6g} |',
                  f'| held-out rows, max | {entry["before"]["max"]:.6g} | '
                  f'{entry["after"]["max"]:.6g} |']
    if not report.get('validation'):
        lines.append('| held-out rows | none (--validate-fraction 0) | |')
    lines += [''] + [f'- {item}' for item in done]
    with atomic_open(paths['summary'], encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe plan-poses ROBOT.yaml --count N --output POSES.csv``: configurations to measure.

Writes N configurations chosen from M random candidates (within the joint limits) so
that the identification is well conditioned (:mod:`scrpe_ros.calibration.pose_planning`), as a CSV
with the joint columns ``scrpe identify`` reads and empty x, y, z (and qx, qy, qz, qw
unless ``--position-only``) columns to fill in with the measurements.
"""

import csv
import json

from .common import add_cache_arguments, add_force_argument, add_output_argument, \
    add_robot_argument, check_outputs, robot_from_args, seed_value, write_output
from ..calibration.measurements import POSITION_COLUMNS, QUATERNION_COLUMNS
from ..calibration.pose_planning import DEFAULT_CANDIDATES, MAX_CANDIDATES, plan_poses
from ..files import atomic_open
from ..model_loading import load_compiled_model, load_error_jacobian


def add_parser(sub) -> None:
    p = sub.add_parser('plan-poses', help='choose the configurations to measure',
                       description='Choose N of M random configurations that make the '
                                   'identification best conditioned (noise amplification '
                                   'index, condition number) and write them as a '
                                   'measurement CSV with empty x, y, z.')
    add_robot_argument(p)
    p.add_argument('--count', type=int, required=True, metavar='N',
                   help='number of configurations to plan')
    add_output_argument(p, 'POSES.csv', required=True,
                        text='the planned configurations (robot file units)')
    p.add_argument('--candidates', type=int, default=DEFAULT_CANDIDATES, metavar='M',
                   help=f'random candidate configurations (default {DEFAULT_CANDIDATES}, at '
                        f'most {MAX_CANDIDATES})')
    p.add_argument('--seed', type=seed_value, default=0, metavar='S',
                   help='seed of the candidate draw (default 0)')
    p.add_argument('--estimate-base', action='store_true',
                   help='plan for identify --estimate-base')
    p.add_argument('--estimate-tool', action='store_true',
                   help='plan for identify --estimate-tool')
    p.add_argument('--position-only', action='store_true',
                   help='plan for position measurements (default: position and '
                        'orientation)')
    p.add_argument('--report', metavar='R.json',
                   help='write the figures of the chosen and of random sets (JSON)')
    add_force_argument(p)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def run(args) -> int:
    check_outputs(args, args.output, args.report)
    if args.count < 1:
        raise ValueError(f'--count must be positive, got {args.count}')
    if args.candidates < 1:
        raise ValueError(f'--candidates must be positive, got {args.candidates}')
    robot = robot_from_args(args)
    compiled = load_compiled_model(robot, 2, cache_dir=args.cache_dir,
                                   use_cache=not args.no_cache)
    plan = plan_poses(compiled, load_error_jacobian(robot, 2), args.count,
                      candidates=args.candidates, seed=args.seed,
                      estimate_base=args.estimate_base, estimate_tool=args.estimate_tool,
                      position_only=args.position_only)
    measured = list(POSITION_COLUMNS) + ([] if args.position_only
                                         else list(QUATERNION_COLUMNS))
    with atomic_open(args.output, newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(list(robot.joint_names) + measured)
        for row in robot.joints_from_si(plan.q):
            writer.writerow([repr(float(v)) for v in row] + [''] * len(measured))
    doc = {'robot': robot.name, 'count': args.count, 'candidates': args.candidates,
           'seed': args.seed, 'position_only': args.position_only,
           'estimate_base': args.estimate_base, 'estimate_tool': args.estimate_tool,
           'parameters': plan.parameters,
           'chosen': {'index': plan.index, 'condition_number': plan.condition_number,
                      'smallest_singular_value': plan.smallest_singular_value},
           'random': plan.random, 'exchange_sweeps': plan.sweeps}
    if args.report:
        write_output(json.dumps(doc, indent=2) + '\n', args.report)
    print(f'{robot.name}: {args.count} of {args.candidates} candidate configurations for '
          f'{len(plan.parameters)} identifiable parameters')
    print(f'noise amplification index {plan.index:.4g} (random sets of {args.count}: '
          f'median {plan.random["index_median"]:.4g}, best {plan.random["index_best"]:.4g})'
          f'; condition number {plan.condition_number:.4g} (median '
          f'{plan.random["condition_number_median"]:.4g}, best '
          f'{plan.random["condition_number_best"]:.4g})')
    return 0

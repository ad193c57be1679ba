# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe compensate ROBOT.yaml --errors E.yaml --joints V...``: compensated command.

Prints the joint values at which the actual robot (nominal + errors) reaches the pose
the nominal robot reaches at the commanded values; see :mod:`scrpe_ros.calibration.compensation`.
"""

import json
import sys

from .common import add_cache_arguments, add_errors_argument, add_force_argument, \
    add_joints_argument, add_order_argument, add_robot_argument, errors_from_args, \
    parse_joints, robot_from_args
from ..calibration.compensation import compensate, SEARCH_RADIUS, SINGULAR_THRESHOLD
from ..evaluation.loaded import with_load
from ..model_loading import load_compiled_model, load_joint_jacobian


def add_parser(sub) -> None:
    p = sub.add_parser('compensate', help='compensate a joint command for the errors',
                       description='Find the joint values at which the actual robot '
                                   '(nominal + errors, derived model) reaches the '
                                   'nominal pose of the commanded joint values.')
    add_robot_argument(p)
    add_errors_argument(p)
    add_joints_argument(p, required=True,
                        text='the N commanded joint values (robot file units)')
    add_order_argument(p, what='model order of the actual robot')
    p.add_argument('--singular-threshold', type=float, default=SINGULAR_THRESHOLD,
                   help='weighted smallest singular value of J below which the '
                        'command is near-singular: only solutions within '
                        f'{SEARCH_RADIUS:g} rad count (default {SINGULAR_THRESHOLD:g})')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    add_force_argument(p, outputs=False, errors=True)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def run(args) -> int:
    robot = robot_from_args(args)
    values = parse_joints(args, robot)
    if not args.singular_threshold > 0:
        raise ValueError('--singular-threshold must be positive')
    errors, gravity_load = errors_from_args(args, robot, load=True)
    compiled = with_load(load_compiled_model(robot, args.order, cache_dir=args.cache_dir,
                                             use_cache=not args.no_cache), gravity_load)
    # The first-order J steers the Newton steps; the residual is the chosen order's.
    jacobian = with_load(load_joint_jacobian(robot, 1, cache_dir=args.cache_dir,
                                             use_cache=not args.no_cache), gravity_load)
    result = compensate(compiled, jacobian, robot.joints_to_si(values), errors,
                        singular_threshold=args.singular_threshold)
    joints = robot.joints_from_si(result.q).tolist()
    residual = {'position': result.residual_position / robot.length_scale,
                'orientation': result.residual_orientation / robot.angle_scale}
    if not result.converged and robot.dof >= 6:
        print(f'scrpe compensate: warning: no joint values within {SEARCH_RADIUS:g} rad of '
              f'the command reach its pose (smallest weighted singular value '
              f'{result.smallest_singular_value:.3g}); the best found leave '
              f'{residual["position"]:.3g} {robot.length_unit}, '
              f'{residual["orientation"]:.3g} {robot.angle_unit}', file=sys.stderr)
    if args.json:
        print(json.dumps({'robot': robot.name, 'order': args.order,
                          'units': {'length': robot.length_unit,
                                    'angle': robot.angle_unit},
                          'commanded': values, 'joints': joints, 'residual': residual,
                          'iterations': result.iterations, 'converged': result.converged,
                          'near_singular': result.near_singular,
                          'smallest_singular_value': result.smallest_singular_value}))
        return 0
    print(f'{robot.name}: compensated joints ({robot.angle_unit} / {robot.length_unit}):')
    print(' '.join(f'{v:.10g}' for v in joints))
    print(f'residual: position {residual["position"]:.3g} {robot.length_unit}, '
          f'orientation {residual["orientation"]:.3g} {robot.angle_unit} '
          f'({result.iterations} iterations'
          f'{"" if result.converged else ", not converged"})')
    return 0

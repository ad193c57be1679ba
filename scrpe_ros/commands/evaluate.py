"""``scrpe evaluate ROBOT.yaml --joints ...``: the model's numbers at one configuration."""

import json
import math

import numpy as np

from .common import add_cache_arguments, add_errors_argument, add_force_argument, \
    add_robot_argument, errors_from_args, parse_number, robot_from_args
from ..compiled import evaluate_exact
from ..pipeline import load_compiled_model


def add_parser(sub) -> None:
    p = sub.add_parser('evaluate', help='evaluate nominal pose, dT and corrected pose',
                       description='Evaluate the derived model at one configuration; '
                                   "joint values and results in the robot file's units.")
    add_robot_argument(p)
    p.add_argument('--joints', nargs='+', required=True, metavar='V',
                   help='the N joint values (robot file units)')
    add_errors_argument(p)
    p.add_argument('--order', choices=('1', '2', 'exact'), default='2',
                   help='model order, or exact perturbed kinematics (default 2)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    add_force_argument(p, outputs=False, errors=True)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def to_file_units(robot, T: np.ndarray) -> list:
    """Convert a 4x4 in SI to a nested list with the translation in robot units."""
    out = np.array(T, dtype=float)
    out[:3, 3] /= robot.length_scale
    return out.tolist()


def result_document(robot, result, order) -> dict:
    """Build the evaluate --json object (robot file units)."""
    return {'robot': robot.name, 'order': order,
            'units': {'length': robot.length_unit, 'angle': robot.angle_unit},
            'nominal': to_file_units(robot, result.nominal),
            'dT': to_file_units(robot, result.dT),
            'corrected': to_file_units(robot, result.corrected),
            'position_error': float(result.position_error) / robot.length_scale,
            'orientation_error': float(result.orientation_error) / robot.angle_scale}


def run(args) -> int:
    robot = robot_from_args(args)
    if len(args.joints) != robot.dof:
        raise ValueError(f'--joints: {robot.name} has {robot.dof} joints, '
                         f'got {len(args.joints)} values')
    values = [parse_number(v, f'--joints value {i + 1}') for i, v in enumerate(args.joints)]
    q = robot.joints_to_si(values)
    errors = errors_from_args(args, robot)
    if args.order == 'exact':
        result = evaluate_exact(robot, q, errors)
        order = 'exact'
    else:
        model = load_compiled_model(robot, int(args.order), cache_dir=args.cache_dir,
                                    use_cache=not args.no_cache)
        result = model.evaluate(q, errors)
        order = int(args.order)
    doc = result_document(robot, result, order)
    if not np.all(np.isfinite(np.array([doc['nominal'], doc['dT'], doc['corrected']]))) \
            or not all(map(math.isfinite, (doc['position_error'],
                                           doc['orientation_error']))):
        raise ValueError('the result is not finite (a joint value or error too large for '
                         'floating point?)')
    if args.json:
        print(json.dumps(doc, allow_nan=False))
        return 0
    units = doc['units']
    np.set_printoptions(precision=6, suppress=True, linewidth=100)
    print(f'{robot.name}, order {order}, joints {values} '
          f'({units["angle"]} / {units["length"]})')
    for key in ('nominal', 'dT', 'corrected'):
        print(f'{key}:\n{np.array(doc[key])}')
    print(f'position error:    {doc["position_error"]:.6g} {units["length"]}')
    print(f'orientation error: {doc["orientation_error"]:.6g} {units["angle"]}')
    return 0

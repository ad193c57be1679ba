"""
``scrpe evaluate ROBOT.yaml --joints ...``: the model's numbers at one configuration.

``--csv Q.csv [--output P.csv]``: every configuration of a table (joint columns by name,
:mod:`scrpe_ros.calibration.measurements`), nominal and corrected pose per row, in one process.
"""

import json
import math

import numpy as np

from .common import add_cache_arguments, add_errors_argument, add_force_argument, \
    add_joints_argument, add_order_argument, add_output_argument, add_robot_argument, \
    check_outputs, errors_from_args, EXACT, parse_joints, robot_from_args, write_output
from ..calibration.measurements import read_configurations
from ..evaluation.compiled import evaluate_exact
from ..model.rotations import rotation_to_quaternion
from ..model_loading import load_compiled_model

#: Pose columns of ``--csv`` output, after the joints: nominal_x ... corrected_qw.
POSE_COLUMNS = tuple(f'{pose}_{c}' for pose in ('nominal', 'corrected')
                     for c in ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw'))


def add_parser(sub) -> None:
    p = sub.add_parser('evaluate', help='evaluate nominal pose, dT and corrected pose',
                       description='Evaluate the derived model at one configuration; '
                                   "joint values and results in the robot file's units.")
    add_robot_argument(p)
    where = p.add_mutually_exclusive_group(required=True)
    add_joints_argument(where)
    where.add_argument('--csv', metavar='Q.csv',
                       help='a table of configurations (joint columns by name or q1..qN, '
                            'robot file units; other columns ignored): one output row each')
    add_output_argument(p, 'P.csv', 'with --csv: write the table here (default standard '
                        'output)')
    add_errors_argument(p)
    add_order_argument(p, exact=True)
    p.add_argument('--json', action='store_true', help='print one JSON object')
    add_force_argument(p, errors=True)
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


def table_text(robot, q: np.ndarray, result) -> str:
    """Return the --csv table: joints, nominal and corrected pose, magnitudes (file units)."""
    joints = robot.joints_from_si(q)
    poses = [np.hstack([T[:, :3, 3] / robot.length_scale,
                        rotation_to_quaternion(T[:, :3, :3])])
             for T in (result.nominal, result.corrected)]
    table = np.hstack([joints] + poses + [
        np.asarray(result.position_error).reshape(-1, 1) / robot.length_scale,
        np.asarray(result.orientation_error).reshape(-1, 1) / robot.angle_scale])
    if not np.all(np.isfinite(table)):
        row = int(np.flatnonzero(~np.all(np.isfinite(table), axis=1))[0]) + 1
        raise ValueError(f'data row {row}: the result is not finite (a joint value or '
                         'error too large for floating point?)')
    header = list(robot.joint_names) + list(POSE_COLUMNS) + [
        'position_error', 'orientation_error']
    # Joints as read (15 digits undo the unit round trip), results to full precision.
    line = ','.join(['%.15g'] * robot.dof + ['%.17g'] * (table.shape[1] - robot.dof))
    return ','.join(header) + '\n' + ''.join(line % tuple(r) + '\n' for r in table.tolist())


def run_table(args, robot) -> int:
    """Evaluate --csv: every row of the table in one batch."""
    check_outputs(args, args.output)
    q, table = read_configurations(args.csv, robot)
    errors = errors_from_args(args, robot)
    if args.order == EXACT:
        result = evaluate_exact(robot, q, errors)
    else:
        model = load_compiled_model(robot, args.order, cache_dir=args.cache_dir,
                                    use_cache=not args.no_cache)
        result = model.evaluate(q, errors)
    text = table_text(robot, q, result)
    write_output(text, args.output)
    if args.output:
        print(f'{args.output}: {q.shape[0]} configuration{"s" if q.shape[0] != 1 else ""}, '
              f'order {args.order} '
              f'({robot.length_unit}, {robot.angle_unit})'
              + (f'; ignored columns {" ".join(table.ignored)}' if table.ignored else ''))
    return 0


def run(args) -> int:
    robot = robot_from_args(args)
    if args.csv is not None:
        if args.json:
            raise ValueError('--json is for one configuration (--joints); --csv writes a '
                             'table')
        return run_table(args, robot)
    if args.output:
        raise ValueError('--output is for --csv tables')
    values = parse_joints(args, robot)
    q = robot.joints_to_si(values)
    errors = errors_from_args(args, robot)
    order = args.order
    if order == EXACT:
        result = evaluate_exact(robot, q, errors)
    else:
        model = load_compiled_model(robot, order, cache_dir=args.cache_dir,
                                    use_cache=not args.no_cache)
        result = model.evaluate(q, errors)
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

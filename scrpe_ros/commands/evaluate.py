# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe evaluate ROBOT.yaml --joints ...``: the model's numbers at one configuration.

``--csv Q.csv [--output P.csv]``: every configuration of a table (joint columns by name,
:mod:`scrpe_ros.calibration.measurements`), nominal and corrected pose per row, in one process.
"""

import json
import math
import shutil
import sys
import tempfile

import numpy as np

from .common import add_cache_arguments, add_errors_argument, add_force_argument, \
    add_joints_argument, add_order_argument, add_output_argument, add_robot_argument, \
    check_outputs, errors_from_args, EXACT, parse_joints, robot_from_args
from ..calibration.measurements import configuration_chunks
from ..evaluation.loaded import exact_with_load, with_load
from ..files import atomic_open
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


def table_header(robot) -> str:
    """Return the header line of the --csv table."""
    return ','.join(list(robot.joint_names) + list(POSE_COLUMNS) + [
        'position_error', 'orientation_error']) + '\n'


def table_rows(robot, q: np.ndarray, result, first_row: int = 1) -> str:
    """Return rows of the --csv table: joints, nominal and corrected pose, magnitudes."""
    joints = robot.joints_from_si(q)
    poses = [np.hstack([T[:, :3, 3] / robot.length_scale,
                        rotation_to_quaternion(T[:, :3, :3])])
             for T in (result.nominal, result.corrected)]
    table = np.hstack([joints] + poses + [
        np.asarray(result.position_error).reshape(-1, 1) / robot.length_scale,
        np.asarray(result.orientation_error).reshape(-1, 1) / robot.angle_scale])
    if not np.all(np.isfinite(table)):
        row = int(np.flatnonzero(~np.all(np.isfinite(table), axis=1))[0]) + first_row
        raise ValueError(f'data row {row}: the result is not finite (a joint value or '
                         'error too large for floating point?)')
    # Joints as read (15 digits undo the unit round trip), results to full precision.
    line = ','.join(['%.15g'] * robot.dof + ['%.17g'] * (table.shape[1] - robot.dof))
    return ''.join(line % tuple(r) + '\n' for r in table.tolist())


def table_text(robot, q: np.ndarray, result) -> str:
    """Return the --csv table: joints, nominal and corrected pose, magnitudes (file units)."""
    return table_header(robot) + table_rows(robot, q, result)


#: Configurations ``scrpe evaluate --csv`` reads, evaluates and writes at a time: its
#: memory is bounded by this, not by the table's length.
TABLE_CHUNK = 20_000


def run_table(args, robot) -> int:
    """Evaluate --csv: the table in chunks of TABLE_CHUNK rows (bounded memory)."""
    check_outputs(args, args.output)
    with configuration_chunks(args.csv, robot, TABLE_CHUNK) as (table, chunks):
        errors, gravity_load = errors_from_args(args, robot, load=True)
        if args.order == EXACT:
            evaluate = exact_with_load(robot, gravity_load)
        else:
            evaluate = with_load(load_compiled_model(
                robot, args.order, cache_dir=args.cache_dir, use_cache=not args.no_cache),
                gravity_load).evaluate
        # Standard output gets the table only once it is whole (nothing half-written):
        # it is spooled to an unnamed temporary file, not held in memory.
        with (atomic_open(args.output, encoding='utf-8') if args.output
              else tempfile.TemporaryFile('w+', encoding='utf-8')) as stream:
            stream.write(table_header(robot))
            count = 0
            for first_row, q in chunks:
                stream.write(table_rows(robot, q, evaluate(q, errors), first_row))
                count += q.shape[0]
            if not args.output:
                stream.seek(0)
                shutil.copyfileobj(stream, sys.stdout)
    if args.output:
        print(f'{args.output}: {count} configuration{"s" if count != 1 else ""}, '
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
    errors, gravity_load = errors_from_args(args, robot, load=True)
    order = args.order
    if order == EXACT:
        result = exact_with_load(robot, gravity_load)(q, errors)
    else:
        model = with_load(load_compiled_model(robot, order, cache_dir=args.cache_dir,
                                              use_cache=not args.no_cache), gravity_load)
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

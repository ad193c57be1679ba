# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe capture ROBOT --measured TOPIC [TOPIC ...] --output M.csv [--bag BAG]``: from ROS.

One row per still segment of the joint states (:mod:`scrpe_ros.calibration.capture_session`): the
joints
averaged over it and the readings of the measured topic (a tracker's PointStamped or a
mocap PoseStamped) averaged over the same interval shifted by ``--lag``, written as the
CSV ``scrpe identify`` reads. From a bag (:mod:`scrpe_ros.bag.capture_reader`) or, without
``--bag``, live over DDS (:mod:`scrpe_ros.ros.live_capture`, imported only then).
"""

import sys

from .common import add_force_argument, add_output_argument, add_robot_argument, \
    check_outputs, robot_from_args, ros_module, warn
from .driven_capture import add_drive_arguments, capture_driven
from ..bag.capture_reader import capture_from_bag
from ..calibration.capture_session import CaptureSession, DEFAULT_LAG, DEFAULT_MAX_ANGLE_SPREAD, \
    DEFAULT_MAX_SPREAD, DEFAULT_MIN_STILL, DEFAULT_STILL
from ..calibration.measurements import write_measurements
from ..calibration.multi_capture import MultiCaptureSession


def add_parser(sub) -> None:
    p = sub.add_parser(
        'capture', help='calibration measurements from a bag or live topics',
        description='Find the still segments of the joint states (every robot joint '
                    'within --still for at least --min-still s), average the joints '
                    'over each and the measured topic (geometry_msgs/msg/PointStamped, '
                    'or PoseStamped for orientations too) over the same interval '
                    'shifted by --lag, and write one row per segment as the CSV '
                    '`scrpe identify` reads (robot file units). From a rosbag2 bag with '
                    '--bag, else live until --count rows, --timeout or Ctrl-C. Header '
                    'stamps are used throughout.')
    add_robot_argument(p)
    p.add_argument('--measured', required=True, nargs='+', metavar='TOPIC',
                   help="the measuring system's topic (PointStamped or PoseStamped, "
                        'in m; the type is read from the bag or the live topic); several: '
                        'the points of one marker body, columns x1 y1 z1 x2 y2 z2 ..., a '
                        "point left empty in a posture without that topic's measurement")
    add_output_argument(p, 'M.csv', required=True,
                        text='the measurement CSV (robot file units)')
    p.add_argument('--bag', metavar='BAG',
                   help='read a rosbag2 bag (directory, sqlite3 or mcap) instead of '
                        'subscribing')
    p.add_argument('--joint-states', default='/joint_states', metavar='TOPIC',
                   help='sensor_msgs/msg/JointState topic (default /joint_states; '
                        'names in any order, messages carrying parts of the robot merged '
                        'by name, other joints ignored)')
    p.add_argument('--still', type=float, default=DEFAULT_STILL, metavar='RAD',
                   help='largest motion (max - min) of every joint in a still segment, '
                        "SI: rad, or m for a prismatic joint, whatever the robot file's "
                        f'units (default {DEFAULT_STILL:g})')
    p.add_argument('--min-still', type=float, default=DEFAULT_MIN_STILL, metavar='S',
                   help=f'shortest still segment, s (default {DEFAULT_MIN_STILL:g}); one '
                        'still for half of it or more is counted as too short')
    p.add_argument('--lag', type=float, default=DEFAULT_LAG, metavar='S',
                   help="the measuring system's stamps are S seconds later than the "
                        f"robot's (default {DEFAULT_LAG:g})")
    p.add_argument('--max-spread', type=float, default=DEFAULT_MAX_SPREAD, metavar='M',
                   help='skip a segment whose readings lie further than M metres from '
                        f'their median (default {DEFAULT_MAX_SPREAD:g}): not still')
    p.add_argument('--max-angle-spread', type=float, default=DEFAULT_MAX_ANGLE_SPREAD,
                   metavar='RAD',
                   help='PoseStamped: skip a segment with a reading turned more than RAD '
                        f'from their mean orientation (default {DEFAULT_MAX_ANGLE_SPREAD:g})')
    p.add_argument('--count', type=int, metavar='N',
                   help='stop after N rows (live: then write them)')
    p.add_argument('--timeout', type=float, metavar='S',
                   help='live: stop after S seconds and write what there is (default: '
                        'until --count rows or Ctrl-C); with --drive: the wait for the '
                        'topics before the first move and for each posture after its '
                        'move time (default 30)')
    p.add_argument('--allow-damaged', action='store_true',
                   help='use what a damaged bag still holds (exit status 1; a warning '
                        'says what was lost) instead of refusing it (status 2)')
    add_drive_arguments(p)
    add_force_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    check_outputs(args, args.output)
    if args.bag is not None and args.timeout is not None:
        raise ValueError('--timeout applies to a live capture (without --bag)')
    if args.timeout is not None and not args.timeout > 0:
        raise ValueError(f'--timeout must be positive, got {args.timeout}')
    robot = robot_from_args(args)
    multi = len(args.measured) > 1
    if args.drive is not None:
        if multi:
            raise ValueError('--drive takes one --measured topic')
        args.measured = args.measured[0]
        if args.bag is not None or args.count is not None:
            raise ValueError('--drive records one row per posture: without --bag or --count')
        return capture_driven(args, robot, args.output)[0]
    if args.trajectory_topic is not None:
        raise ValueError('--trajectory-topic applies to a driven capture (--drive)')
    options = {'still': args.still, 'min_still': args.min_still, 'lag': args.lag,
               'max_spread': args.max_spread, 'max_angle_spread': args.max_angle_spread,
               'source': args.joint_states}
    measured = args.measured if multi else args.measured[0]
    session = MultiCaptureSession(robot.joint_names, measured, args.count, **options) \
        if multi else CaptureSession(robot.joint_names, measured=measured,
                                     max_rows=args.count, **options)
    summary, stopped = None, ''
    if args.bag is not None:
        summary = capture_from_bag(args.bag, session, measured, args.joint_states,
                                   allow_damaged=args.allow_damaged)
    else:
        stopped = ros_module('live_capture').capture_live(
            session, measured, args.joint_states, timeout=args.timeout,
            on_row=lambda rows: print(f'scrpe capture: row {rows} recorded', file=sys.stderr,
                                      flush=True))
    try:
        result = session.finish()
        measurements = result.checked_measurements()
    except ValueError:
        _warn_skipped(args, session)  # before the error line: it may be the cause
        raise
    write_measurements(args.output, robot, measurements)
    _warn_skipped(args, session)
    print(result.summary_line())
    if summary is not None and summary.damaged:
        warn(args, f'{args.bag}: {summary.damage_text()}; the rows are from what could '
                   'be read (exit status 1)')
        return 1
    if args.count and stopped in ('timeout', 'interrupted') and result.rows < args.count:
        # The rows are good; what was asked for was not had: said, and not status 0.
        warn(args, f'stopped ({stopped}) with {result.rows} of the {args.count} rows '
                   '--count asked for (exit status 1)')
        return 1
    return 0


def _warn_skipped(args, session) -> None:
    """Say how many joint states and readings were skipped as bad, if any were."""
    if session.bad_joint_states or session.bad_measurements:
        warn(args, f'{session.bad_joint_states} joint states and '
                   f'{session.bad_measurements} readings skipped (unequal lengths, a joint '
                   'named twice, non-finite values)')

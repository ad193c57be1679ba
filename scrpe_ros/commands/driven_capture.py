# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe capture ROBOT --drive POSES.csv --trajectory-topic TOPIC ...``: the driven capture.

The options :func:`add_drive_arguments` adds to ``scrpe capture`` (and ``scrpe
calibrate``), and :func:`capture_driven`: the postures read and checked against the
joint limits, the robot driven through them (:mod:`scrpe_ros.ros.driven_capture`,
imported only then), the rows written (temporary file + rename) and the summary line.
"""

from .common import ros_module, warn
from ..calibration.capture_session import DEFAULT_LAG, DEFAULT_MAX_SPREAD, DEFAULT_STILL
from ..calibration.driven_postures import check_postures, DEFAULT_REACH, DEFAULT_SETTLE, \
    DEFAULT_TIMEOUT, MIN_MOVE_TIME, SAFE_JOINT_SPEED, SAFE_PRISMATIC_SPEED
from ..calibration.measurements import read_configurations, write_measurements


def add_drive_arguments(p, required: bool = False) -> None:
    """--drive, --trajectory-topic, --move-time, --settle (and, with ``required``, more)."""
    p.add_argument('--drive', metavar='POSES.csv', required=required,
                   help='drive the robot through the postures of this CSV (joint columns '
                        'by name, robot file units, as plan-poses writes them) and record '
                        'one row at each')
    p.add_argument('--trajectory-topic', metavar='TOPIC', required=required,
                   help='with --drive: trajectory_msgs/msg/JointTrajectory topic (a '
                        "joint_trajectory_controller's ~/joint_trajectory)")
    p.add_argument('--move-time', type=float, metavar='S',
                   help='with --drive: time_from_start of each move (default: the largest '
                        f'joint distance at {SAFE_JOINT_SPEED:g} rad/s, '
                        f'{SAFE_PRISMATIC_SPEED:g} m/s for a prismatic joint, at least '
                        f'{MIN_MOVE_TIME:g} s)')
    p.add_argument('--settle', type=float, default=DEFAULT_SETTLE, metavar='S',
                   help='with --drive: how long the joints stay still (--still) at the '
                        f'posture before it is recorded (default {DEFAULT_SETTLE:g} s)')


def add_capture_rule_arguments(p) -> None:
    """--joint-states, --still, --lag, --max-spread as ``scrpe capture`` has them."""
    p.add_argument('--joint-states', default='/joint_states', metavar='TOPIC',
                   help='sensor_msgs/msg/JointState topic (default /joint_states)')
    p.add_argument('--still', type=float, default=DEFAULT_STILL, metavar='RAD',
                   help=f'largest joint motion while still, SI (default {DEFAULT_STILL:g})')
    p.add_argument('--lag', type=float, default=DEFAULT_LAG, metavar='S',
                   help="the measuring system's stamps are S s later than the robot's "
                        f'(default {DEFAULT_LAG:g})')
    p.add_argument('--max-spread', type=float, default=DEFAULT_MAX_SPREAD, metavar='M',
                   help='skip a posture whose readings lie further than M metres from '
                        f'their median (default {DEFAULT_MAX_SPREAD:g})')
    p.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT, metavar='S',
                   help='seconds to wait for the topics before the first move and for '
                        'each posture after its move time (default '
                        f'{DEFAULT_TIMEOUT:g})')


def capture_driven(args, robot, output: str):
    """
    Drive, record and write ``output``; return (status, CaptureResult).

    Status 0, or 1 when the run stopped early (the rows so far written). Bad input,
    a posture outside the limits and topics missing before the first move are a
    ValueError: nothing moved, nothing written.
    """
    for name in ('move_time', 'settle', 'timeout'):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise ValueError(f'--{name.replace("_", "-")} must be positive, got {value:g}')
    if args.trajectory_topic is None:
        raise ValueError("--drive needs --trajectory-topic (the controller's "
                         'JointTrajectory topic)')
    timeout = DEFAULT_TIMEOUT if args.timeout is None else args.timeout
    postures, _ = read_configurations(args.drive, robot)
    unlimited = check_postures(robot, postures, args.drive)
    if unlimited:
        warn(args, f'no limits in the robot file for {" ".join(unlimited)}: not checked')
    driver = ros_module('driven_capture')
    driven = driver.drive_postures(
        robot, postures, args.trajectory_topic, args.measured, args.joint_states,
        move=args.move_time, timeout=timeout, settle=args.settle, still=args.still,
        lag=args.lag, max_spread=args.max_spread, reach=max(DEFAULT_REACH, args.still),
        report=lambda line: print(line, flush=True))
    result = driven.capture_result()
    if result.measurements is not None:
        write_measurements(output, robot, result.measurements)
    print(result.summary_line())
    if driven.stopped:
        kept = f'{output} holds them' if result.rows else 'nothing written'
        warn(args, f'stopped ({driven.stopped}) after {result.rows} of {len(postures)} '
                   f'postures recorded; the robot was held; {kept} (exit status 1)')
        return 1, result
    result.checked_measurements()
    return 0, result

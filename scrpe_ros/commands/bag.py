# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe bag ROBOT.yaml INPUT_BAG --output OUTPUT_BAG``: offline correction.

``scrpe bag INPUT_BAG --robot ROBOT.yaml ...`` (the first spelling) is the same.
``scrpe bag ROBOT.yaml BAG [BAG ...] --output-dir DIR [--jobs N | --scheduler ADDRESS]``
corrects many bags at once (:mod:`scrpe_ros.bag.fleet`), each as a single run would.
"""

import argparse
import math
import os
import sys

from .bag_many import bag_settings, run_many
from .common import add_cache_arguments, add_errors_argument, add_force_argument, \
    add_order_argument, add_robot_argument, check_outputs, robot_option_or_positional, \
    terminable
from .plots import check_plot_path, write_plot
from .progress import ProgressBar
from ..bag.fleet import compiled_model_for, correct_bag
from ..bag.writing import BagOptions, COMPRESSION_FORMATS, COMPRESSION_MODES, MAX_SPLIT_DURATION, \
    MIN_SPLIT_DURATION, MIN_SPLIT_SIZE
from ..correction.outputs import OUTPUTS
from ..correction.pose_corrector import DEFAULT_MAX_JOINT_AGE


def add_parser(sub) -> None:
    p = sub.add_parser(
        'bag', help='correct every joint state of a rosbag2 into a new bag',
        description='Read the sensor_msgs/msg/JointState messages of a rosbag2 bag '
                    '(sqlite3 or mcap) and write a new bag, in the same storage, with '
                    'the topics the live node publishes ('
                    f'{", ".join(output.name for output in OUTPUTS)} under /scrpe_node), '
                    'each message with '
                    "the input's header stamp at the input's bag time. Bad joint "
                    'states are skipped and counted.')
    add_robot_argument(p, option=True)
    p.add_argument('inputs', metavar='INPUT_BAG', nargs='+',
                   help='rosbag2 directory (or .db3/.mcap); several with --output-dir')
    add_errors_argument(p)
    add_order_argument(p)
    p.add_argument('--topic', default='/joint_states',
                   help='joint-state topic in the input (default /joint_states)')
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument('--output', metavar='OUTPUT_BAG',
                       help='new bag directory (must not exist unless --force)')
    where.add_argument('--output-dir', metavar='DIR',
                       help="correct every INPUT_BAG into DIR/NAME (NAME: the input's "
                            'name), each as a single run would, and write DIR/summary.csv '
                            '(created if missing; a bag that fails is reported, the others '
                            'finish, exit status 1)')
    p.add_argument('--jobs', type=int, default=0, metavar='N',
                   help='with --output-dir: bags corrected at once, in worker processes '
                        '(default: one per core)')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='with --output-dir: run the bags on the Dask distributed '
                        'scheduler at ADDRESS (tcp://host:8786, or the scheduler file '
                        'NAME.json that dask scheduler --scheduler-file writes), whose '
                        'workers read and write the same paths (pip install '
                        'scrpe_ros[cluster])')
    p.add_argument('--base-frame', default='',
                   help="frame_id of the output messages (default: the robot's base "
                        "frame, the robot file's frames.base or a URDF's base link, "
                        'else base_link)')
    p.add_argument('--max-joint-age', type=float, default=DEFAULT_MAX_JOINT_AGE,
                   metavar='S',
                   help='joint states merge by name (a robot whose joints come in several '
                        'messages); a merged state with a joint value older than S s is '
                        f'skipped as stale (default {DEFAULT_MAX_JOINT_AGE:g})')
    p.add_argument('--joint-prefix', default='',
                   help="prefix of the joint names in the bag (as the node's joint_prefix)")
    p.add_argument('--node-name', default='scrpe_node',
                   help='the output topics are /NODE_NAME/... (default scrpe_node)')
    p.add_argument('--csv', metavar='FILE',
                   help='also write one CSV row per processed message (SI units)')
    p.add_argument('--plot', metavar='FILE.png',
                   help='also plot both error magnitudes over time')
    p.add_argument('--allow-damaged', action='store_true',
                   help='process what a damaged bag still holds (an mcap file cut short, '
                        'a split bag short of a part, ...; exit status 1, the summary says '
                        'what was lost) instead of refusing it (status 2)')
    p.add_argument('--compression-mode', choices=COMPRESSION_MODES, default='none',
                   help='compress each message or each storage file of the output, as '
                        'ros2 bag record does (default none)')
    p.add_argument('--compression-format', choices=COMPRESSION_FORMATS, default='zstd',
                   help='compressor for --compression-mode (default zstd)')
    p.add_argument('--max-bag-size', type=byte_count, default=0, metavar='BYTES',
                   help='start a new part of the output when one reaches this size, '
                        f'at least {MIN_SPLIT_SIZE}; 1e9 is read as 1000000000 '
                        '(default 0: no splitting)')
    p.add_argument('--max-bag-duration', type=float, default=0.0, metavar='S',
                   help='start a new part of the output before one would span more than '
                        f'S seconds of bag time, from {MIN_SPLIT_DURATION:g} to '
                        f'{MAX_SPLIT_DURATION:g} (default 0: no splitting)')
    add_force_argument(p, errors=True)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def byte_count(text: str) -> int:
    """Return ``--max-bag-size``: a whole number of bytes, also as 1e9 or 2.5e6."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number of bytes') from None
    if not (math.isfinite(value) and value == int(value)):
        raise argparse.ArgumentTypeError(f'{text!r} is not a whole number of bytes')
    return int(value)


@terminable
def run(args) -> int:
    if args.output_dir and args.robot_option is not None and args.robot is not None:
        args.inputs.insert(0, args.robot)  # BAG BAG ... --robot ROBOT.yaml
        args.robot = None
    robot_option_or_positional(args, 'INPUT_BAG')
    options = BagOptions(args.compression_mode, args.compression_format,
                         args.max_bag_size, args.max_bag_duration)
    if args.output_dir:
        return run_many(args, options)
    if len(args.inputs) > 1:
        raise ValueError(f'{len(args.inputs)} input bags and one --output: several bags '
                         'take --output-dir DIR')
    if args.jobs or args.scheduler:
        raise ValueError('--jobs and --scheduler go with --output-dir')
    args.input = args.inputs[0]
    check_outputs(args, args.csv, args.plot, bags=[args.output], inputs=[args.input])
    check_plot_path(args.plot)
    robot, errors, settings = bag_settings(args, options)
    compiled_model_for(robot, settings)
    summary = correct_bag(robot, errors, settings, args.input, args.output,
                          csv_path=args.csv, progress=ProgressBar())
    if args.plot:
        write_plot(args.plot, summary, title=f'{robot.name}, order {args.order}: '
                                             f'{os.path.basename(args.input)}')
    print(summary.summary_line())
    if summary.damaged:
        print(f'scrpe bag: warning: {args.input}: {summary.damage_text()}; the output '
              'holds what could be read (exit status 1)', file=sys.stderr)
        return 1
    return 0

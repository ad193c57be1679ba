# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe bag ROBOT.yaml INPUT_BAG --output OUTPUT_BAG``: offline correction.

``scrpe bag INPUT_BAG --robot ROBOT.yaml ...`` (the first spelling) is the same.
"""

import argparse
import math
import os
import sys

from .common import add_cache_arguments, add_errors_argument, add_force_argument, \
    add_order_argument, add_output_argument, add_robot_argument, check_outputs, \
    errors_from_args, robot_from_args, robot_option_or_positional, terminate_as_interrupt, \
    Terminated
from .plots import check_plot_path, write_plot
from .progress import ProgressBar
from ..bag.processing import process_bag
from ..bag.writing import BagOptions, COMPRESSION_FORMATS, COMPRESSION_MODES, MAX_SPLIT_DURATION, \
    MIN_SPLIT_DURATION, MIN_SPLIT_SIZE
from ..correction.outputs import OUTPUTS
from ..correction.pose_corrector import DEFAULT_MAX_JOINT_AGE, PoseCorrector
from ..evaluation.loaded import with_load
from ..model.description import output_frame
from ..model_loading import load_compiled_model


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
    p.add_argument('input', metavar='INPUT_BAG', help='rosbag2 directory (or .db3/.mcap)')
    add_errors_argument(p)
    add_order_argument(p)
    p.add_argument('--topic', default='/joint_states',
                   help='joint-state topic in the input (default /joint_states)')
    add_output_argument(p, 'OUTPUT_BAG', 'new bag directory (must not exist unless --force)',
                        required=True)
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


def run(args) -> int:
    with terminate_as_interrupt():
        try:
            return _run(args)
        except Terminated as signalled:
            return signalled.status


def _run(args) -> int:
    robot_option_or_positional(args, 'INPUT_BAG')
    options = BagOptions(args.compression_mode, args.compression_format,
                         args.max_bag_size, args.max_bag_duration)
    check_outputs(args, args.csv, args.plot, bags=[args.output], inputs=[args.input])
    check_plot_path(args.plot)
    if not (args.max_joint_age > 0 and math.isfinite(args.max_joint_age)):
        raise ValueError(f'--max-joint-age must be positive and finite, got '
                         f'{args.max_joint_age:g}')
    robot = robot_from_args(args)
    errors, gravity_load = errors_from_args(args, robot, load=True)
    model = with_load(load_compiled_model(robot, args.order, cache_dir=args.cache_dir,
                                          use_cache=not args.no_cache), gravity_load)
    corrector = PoseCorrector(robot, model, errors, prefix=args.joint_prefix,
                              max_joint_age=args.max_joint_age)
    summary = process_bag(args.input, args.output, corrector, topic=args.topic,
                          base_frame=output_frame(robot, args.base_frame),
                          node_name=args.node_name,
                          csv_path=args.csv, progress=ProgressBar(), replace=args.force,
                          allow_damaged=args.allow_damaged, options=options)
    if args.plot:
        write_plot(args.plot, summary, title=f'{robot.name}, order {args.order}: '
                                             f'{os.path.basename(args.input)}')
    print(summary.summary_line())
    if summary.damaged:
        print(f'scrpe bag: warning: {args.input}: {summary.damage_text()}; the output '
              'holds what could be read (exit status 1)', file=sys.stderr)
        return 1
    return 0

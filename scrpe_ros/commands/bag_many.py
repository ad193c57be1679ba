# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe bag ROBOT.yaml BAG [BAG ...] --output-dir DIR [--jobs N | --scheduler ADDRESS]``.

Every bag is corrected into ``DIR/NAME`` as ``scrpe bag ROBOT.yaml BAG --output
DIR/NAME`` would (:mod:`scrpe_ros.bag.fleet`), one summary line each as it finishes;
``DIR/summary.csv`` has one row per bag. A bag that fails is one error line and the
others finish (exit status 1).
"""

import math
import os
import sys

from .common import check_outputs, errors_from_args, robot_from_args, write_output
from ..bag.fleet import BagJob, BagSettings, compiled_model_for, output_name, run_jobs, \
    summary_table
from ..bag.writing import BagOptions
from ..model.description import output_frame

SUMMARY = 'summary.csv'


def bag_settings(args, options: BagOptions):
    """Return the robot, its SI errors and the :class:`BagSettings` of the arguments."""
    if not (args.max_joint_age > 0 and math.isfinite(args.max_joint_age)):
        raise ValueError(f'--max-joint-age must be positive and finite, got '
                         f'{args.max_joint_age:g}')
    robot = robot_from_args(args)
    errors, gravity_load = errors_from_args(args, robot, load=True)
    settings = BagSettings(order=args.order, topic=args.topic,
                           base_frame=output_frame(robot, args.base_frame),
                           node_name=args.node_name, joint_prefix=args.joint_prefix,
                           max_joint_age=args.max_joint_age,
                           allow_damaged=args.allow_damaged, replace=args.force,
                           options=options, cache_dir=args.cache_dir,
                           use_cache=not args.no_cache,
                           gravity_load=tuple(sorted(gravity_load.items())))
    return robot, errors, settings


def output_paths(inputs, directory: str) -> list:
    """Return DIR/NAME for each input; two inputs of one name are refused."""
    seen = {}
    for path in inputs:
        name = output_name(path)
        if name in seen:
            raise ValueError(f'two input bags are named {name} ({seen[name]} and {path}): '
                             f'their outputs would both be {os.path.join(directory, name)}')
        seen[name] = path
    return [os.path.join(directory, output_name(path)) for path in inputs]


def _make_directory(directory: str) -> bool:
    """Create the output directory if it is missing (not its parents); True if made."""
    if os.path.isdir(directory):
        return False
    if os.path.lexists(directory):
        raise ValueError(f'{directory}: not a directory (--output-dir)')
    parent = os.path.dirname(os.path.abspath(directory))
    if not os.path.isdir(parent):
        raise ValueError(f'{directory}: its directory {parent} does not exist')
    os.mkdir(directory)
    return True


def run_many(args, options: BagOptions) -> int:
    """Correct every input bag into ``--output-dir``; print a line per bag, the table."""
    if args.csv or args.plot:
        raise ValueError("--csv and --plot name one bag's files: with --output-dir, "
                         "DIR/summary.csv has every bag's figures")
    if args.jobs < 0:
        raise ValueError(f'--jobs must be 0 (one per core) or more, got {args.jobs}')
    if args.jobs and args.scheduler:
        raise ValueError('--jobs and --scheduler: the cluster decides the workers; give one')
    directory = args.output_dir
    outputs = output_paths(args.inputs, directory)
    made = _make_directory(directory)
    table = os.path.join(directory, SUMMARY)
    try:
        check_outputs(args, table, bags=outputs, inputs=args.inputs)
        robot, errors, settings = bag_settings(args, options)
        compiled_model_for(robot, settings)  # derived once, here, on a cache miss
        jobs = [BagJob(robot, errors, settings, path, output)
                for path, output in zip(args.inputs, outputs)]
        outcomes = run_jobs(jobs, workers=args.jobs, scheduler=args.scheduler or '',
                            done=_report)
    except BaseException:
        # Refused, the cluster out of reach, interrupted: the bags written are whole
        # and stay; a directory made for nothing goes.
        if made and not os.listdir(directory):
            os.rmdir(directory)
        raise
    write_output(summary_table(outcomes), table)
    failed = sum(1 for outcome in outcomes if outcome.error)
    damaged = sum(1 for outcome in outcomes if outcome.damage and not outcome.error)
    print(f'{len(outcomes) - failed} of {len(outcomes)} bags written'
          + (f' ({damaged} damaged)' if damaged else '')
          + (f', {failed} failed' if failed else '') + f' -> {table}')
    return 1 if failed or damaged else 0


def _report(outcome) -> None:
    if outcome.error:
        print(f'scrpe bag: error: {outcome.error}', file=sys.stderr, flush=True)
        return
    print(outcome.line, flush=True)
    if outcome.damage:
        print(f'scrpe bag: warning: {outcome.input_bag}: {outcome.damage}; the output holds '
              'what could be read', file=sys.stderr, flush=True)

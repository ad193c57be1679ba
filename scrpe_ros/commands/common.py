"""Arguments and helpers shared by the subcommands."""

import argparse
import importlib
import os
import sys

from ..files import atomic_open, is_special
from ..resources import resolve
from ..robot import describe_violations, load_robot, RobotDescription, \
    small_error_violations, starting_errors


def add_robot_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('robot', metavar='ROBOT.yaml',
                        help='robot description (a path, or a shipped name: puma600)')


def add_errors_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--errors', metavar='ERRORS.yaml',
                        help="error parameters in the robot file's units "
                             "(default: the robot file's errors: key, else zero)")


def add_cache_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--cache-dir', metavar='DIR',
                        help='model cache directory (default $XDG_CACHE_HOME/scrpe_ros '
                             'or ~/.cache/scrpe_ros)')
    parser.add_argument('--no-cache', action='store_true',
                        help='derive the model in memory; neither read nor write the cache')


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--force', action='store_true',
                        help='replace output files (and output bags) that exist '
                             '(default: refuse them before any work)')


def check_outputs(args, *paths) -> None:
    """
    Check every output path before any work: the one rule for all commands.

    Each path's directory must exist; a path that exists is refused unless ``--force``
    (``args.force``); two outputs may not be the same file. None entries are skipped.
    A symbolic link stands for its target (which is replaced, the link kept), a
    device or FIFO for itself (written through): :func:`scrpe_ros.files.atomic_open`.
    """
    force = getattr(args, 'force', False)
    seen = {}
    for path in paths:
        if not path:
            continue
        real = os.path.realpath(path)
        directory = os.path.dirname(real)
        if not os.path.isdir(directory):
            raise ValueError(f'{path}: no such directory {directory}')
        if is_special(real):
            if not os.access(real, os.W_OK):
                raise ValueError(f'{path}: cannot write it')
        elif not os.access(directory, os.W_OK | os.X_OK):
            raise ValueError(f'{path}: cannot write in {directory}')
        if real in seen:
            raise ValueError(f'{path}: given for two outputs ({seen[real]} too)')
        seen[real] = path
        if os.path.lexists(path) and not force:
            raise ValueError(f'{path}: already exists; not overwriting (--force replaces it)')


def robot_from_args(args) -> RobotDescription:
    return load_robot(resolve(args.robot))


def warn(args, message: str) -> None:
    """Print ``scrpe CMD: warning: MESSAGE`` on standard error."""
    print(f'scrpe {args.command}: warning: {message}', file=sys.stderr)


def errors_from_args(args, robot: RobotDescription):
    """
    SI errors (N, 5) from --errors, the robot file, or zeros (robot.starting_errors).

    Errors beyond the small-error bound (the node's defaults, which it refuses) are one
    warning line: the numbers are computed, but the model is not valid there.
    """
    path = resolve(args.errors, 'errors') if getattr(args, 'errors', None) else ''
    errors = starting_errors(robot, path)
    violations = small_error_violations(errors)
    if violations:
        warn(args, f'{path or robot.source}: {describe_violations(robot, violations)}')
    return errors


def write_output(text: str, path) -> None:
    """Print, or write ``path`` through a temporary file and a rename."""
    if not path:
        print(text, end='')
        return
    with atomic_open(path, encoding='utf-8') as stream:
        stream.write(text)


def parse_number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f'{what}: {text!r} is not a number') from None
    if value != value or value in (float('inf'), float('-inf')):
        raise ValueError(f'{what}: {text!r} is not finite')
    return value


def add_node_arguments(parser: argparse.ArgumentParser) -> None:
    """--node, --robot and --timeout of the commands that talk to a running scrpe_node."""
    parser.add_argument('--node', default='/scrpe_node',
                        help='the running node (default /scrpe_node)')
    parser.add_argument('--robot', metavar='ROBOT.yaml',
                        help="the node's robot file or shipped name (default: the file "
                             'its robot parameter names)')
    parser.add_argument('--timeout', type=float, default=5.0, metavar='S',
                        help='seconds to wait for the node (default 5)')


def ros_module(name: str):
    """Return ``scrpe_ros.ros.<name>``, imported now: it needs rclpy, other commands not."""
    try:
        return importlib.import_module(f'scrpe_ros.ros.{name}')
    except ImportError as exc:
        raise ValueError(f'this command needs rclpy and the ROS 2 message packages '
                         f'({exc}); source a ROS 2 Jazzy setup or use the package '
                         'venv') from None

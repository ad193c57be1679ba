# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Arguments and helpers shared by the subcommands."""

import argparse
import contextlib
import functools
import importlib
import os
import signal
import sys
import threading
from typing import Callable, Sequence

from ..files import atomic_open, unwritable_reason
from ..model.description import ErrorsForAnotherRobot, RobotDescription
from ..model.error_layout import describe_violations, small_error_violations
from ..model.errors_file import read_error_values, starting_values
from ..model.robot_file import load_robot
from ..resources import resolve


#: The model orders; ``scrpe evaluate --order`` also takes :data:`EXACT`.
ORDERS = (1, 2)
#: ``--order exact``: the exact perturbed kinematics instead of a model.
EXACT = 'exact'
#: ``--order``'s default: the second-order model, the one the node runs.
DEFAULT_ORDER = 2
#: ... except in ``scrpe sensitivity``, whose sweeps reproduce the paper's Figure 10,
#: computed with the first-order model.
SENSITIVITY_ORDER = 1
ROBOT_HELP = 'robot description (a path, or a shipped name: puma600)'


def add_robot_argument(parser: argparse.ArgumentParser, option: bool = False) -> None:
    """
    Add the robot: a positional ``ROBOT.yaml`` (a path, or a shipped name).

    ``option``: ``--robot ROBOT.yaml`` is accepted as well and the positional may then
    be left out (``scrpe bag``'s first spelling, ``scrpe bag INPUT_BAG --robot R``);
    :func:`robot_option_or_positional` sorts the two out after parsing.
    """
    if not option:
        parser.add_argument('robot', metavar='ROBOT.yaml', help=ROBOT_HELP)
        return
    parser.add_argument('robot', metavar='ROBOT.yaml', nargs='?', help=ROBOT_HELP)
    parser.add_argument('--robot', dest='robot_option', metavar='ROBOT.yaml',
                        help='the robot, as an option (then the positional ROBOT.yaml is '
                             'left out)')


def robot_option_or_positional(args, then: str) -> None:
    """
    Sort out ``ROBOT.yaml THEN`` and ``THEN --robot ROBOT.yaml`` (add_robot_argument).

    Sets ``args.robot``, or raises ValueError: the robot given twice, or missing
    (``then`` names the other positional in the message).
    """
    if args.robot_option is not None:
        if args.robot is not None:
            raise ValueError(f'the robot is given twice ({args.robot} and --robot '
                             f'{args.robot_option})')
        args.robot = args.robot_option
    elif args.robot is None:
        raise ValueError(f'the robot is missing: ROBOT.yaml {then} (or {then} --robot '
                         'ROBOT.yaml)')


def add_errors_argument(parser: argparse.ArgumentParser, required: bool = False,
                        text: str = '') -> None:
    """--errors ERRORS.yaml: the error parameters, in the robot file's units."""
    parser.add_argument('--errors', metavar='ERRORS.yaml', required=required,
                        help=text or "error parameters in the robot file's units "
                                     "(default: the robot file's errors: key, else zero)")


def order_value(choices):
    """Return the ``type`` of --order: '1' -> 1, '2' -> 2, 'exact' -> 'exact'."""
    def value(text: str):
        for choice in choices:
            if text == str(choice):
                return choice
        raise argparse.ArgumentTypeError(
            f'invalid choice: {text!r} (choose from {", ".join(map(str, choices))})')
    return value


def seed_value(text: str) -> int:
    """Argparse type of a random seed: a non-negative integer (argparse names the option)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a non-negative integer, got {text!r}') \
            from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'expected a non-negative integer, got {text!r}')
    return value


def add_order_argument(parser: argparse.ArgumentParser, default: int = DEFAULT_ORDER,
                       exact: bool = False, what: str = 'model order',
                       note: str = '') -> None:
    """
    --order 1|2 (``exact``: also 'exact'), read as the int 1 or 2 (or 'exact').

    ``default`` is :data:`DEFAULT_ORDER` but for ``scrpe sensitivity``
    (:data:`SENSITIVITY_ORDER`); ``what`` and ``note`` make the help.
    """
    choices = ORDERS + ((EXACT,) if exact else ())
    what = f'{what}, or exact perturbed kinematics' if exact else what
    parser.add_argument('--order', type=order_value(choices), default=default,
                        metavar='{' + ','.join(map(str, choices)) + '}',
                        help=f'{what} (default {default}{", " + note if note else ""})')


def add_joints_argument(parser, required: bool = False,
                        text: str = 'the N joint values (robot file units)') -> None:
    """--joints V1 ... VN: one configuration, robot file units (read by parse_joints)."""
    parser.add_argument('--joints', nargs='+', required=required, metavar='V', help=text)


def parse_joints(args, robot: RobotDescription) -> list:
    """Return --joints as N floats in file units, or raise ValueError naming the problem."""
    if len(args.joints) != robot.dof:
        raise ValueError(f'--joints: {robot.name} has {robot.dof} joints, '
                         f'got {len(args.joints)} values')
    return [parse_number(v, f'--joints value {i + 1}') for i, v in enumerate(args.joints)]


def add_output_argument(parser: argparse.ArgumentParser, metavar: str, text: str,
                        required: bool = False) -> None:
    """--output FILE: one rule for all (check_outputs, then write_output or atomic_open)."""
    parser.add_argument('--output', metavar=metavar, required=required, help=text)


def add_cache_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--cache-dir', metavar='DIR',
                        help='model cache directory (default $XDG_CACHE_HOME/scrpe_ros '
                             'or ~/.cache/scrpe_ros)')
    parser.add_argument('--no-cache', action='store_true',
                        help='derive the model in memory; neither read nor write the cache')


def add_force_argument(parser: argparse.ArgumentParser, outputs: bool = True,
                       errors: bool = False) -> None:
    """--force: replace existing ``outputs``; use an errors file of another robot."""
    what = []
    if outputs:
        what.append('replace output files (and output bags) that exist (default: refuse '
                    'them before any work)')
    if errors:
        what.append('use an errors file made for another robot, with a warning '
                    '(default: refuse it)')
    parser.add_argument('--force', action='store_true', help='; '.join(what))


def check_outputs(args, *paths, bags: Sequence = (), inputs: Sequence = ()) -> None:
    """
    Check every output path before any work: the one rule for all commands.

    Each path's directory must exist; a path that exists is refused unless ``--force``
    (``args.force``); two outputs may not be the same file. None entries are skipped.
    A symbolic link stands for its target (which is replaced, the link kept), a
    device or FIFO for itself (written through): :func:`scrpe_ros.files.atomic_open`.
    A file output (``paths``) that is a directory is refused, ``--force`` or not.
    ``bags`` are output bags (directories): ``--force`` replaces only a bag, never
    anything else nor one of ``inputs`` (:func:`scrpe_ros.bag.storage.replace_refusal`).
    """
    force = getattr(args, 'force', False)
    seen = {}
    bags = [path for path in bags if path]
    for path in bags + list(paths):
        if not path:
            continue
        reason = unwritable_reason(path)
        if reason:
            raise ValueError(reason)
        real = os.path.realpath(path)
        if real in seen:
            raise ValueError(f'{path}: given for two outputs ({seen[real]} too)')
        seen[real] = path
        if path not in bags and os.path.isdir(path):
            raise ValueError(f'{path}: is a directory; not overwriting it')
        if os.path.lexists(path) and not force:
            raise ValueError(f'{path}: already exists; not overwriting (--force replaces it)')
        if path in bags:
            from ..bag.writing import replace_refusal
            reason = replace_refusal(path, inputs)
            if reason:
                raise ValueError(reason)


def robot_from_args(args) -> RobotDescription:
    return load_robot(resolve(args.robot))


def warn(args, message: str) -> None:
    """Print ``scrpe CMD: warning: MESSAGE`` on standard error."""
    print(f'scrpe {args.command}: warning: {message}', file=sys.stderr)


def errors_file(args, path: str, robot: RobotDescription, load: bool = False):
    """
    SI errors of the errors file ``path`` for ``robot`` (errors_file.read_error_values).

    ``load``: return (errors, gravity_load), the file's load term too ({} when none).

    A file made for another robot (its ``fingerprint:`` is not ``robot``'s) is refused
    with how to override it, or with ``--force`` (``args.force``) used after one
    warning line.
    """
    def other_robot(message: str) -> None:
        warn(args, f'{message}; used anyway (--force)')

    try:
        errors, gravity_load = read_error_values(
            path, robot, other_robot if getattr(args, 'force', False) else None)
    except ErrorsForAnotherRobot as exc:
        raise ValueError(f'{exc} (--force uses it anyway)') from None
    return (errors, gravity_load) if load else errors


def errors_from_args(args, robot: RobotDescription, check=None, load: bool = False):
    """
    SI errors from --errors, the robot file, or zeros (errors_file.starting_values).

    The errors are :class:`~scrpe_ros.model.error_layout.ErrorValues`.

    ``load``: return (errors, gravity_load), the errors file's load term too ({} when
    there is none), for the commands that apply it
    (:func:`scrpe_ros.evaluation.loaded.with_load`).

    --errors goes through :func:`errors_file` (another robot's file is refused unless
    --force). ``check(errors, source)``, if given, may refuse them (a ValueError)
    before anything is said. Errors beyond the small-error bound (the node's
    defaults, which it refuses) are one warning line: the numbers are computed, but
    the model is not valid there.
    """
    path = resolve(args.errors, 'errors') if getattr(args, 'errors', None) else ''
    errors, gravity_load = errors_file(args, path, robot, load=True) if path \
        else starting_values(robot)
    if check is not None:
        check(errors, path or robot.source)
    violations = small_error_violations(errors, layout=robot.layout)
    if violations:
        warn(args, f'{path or robot.source}: {describe_violations(robot, violations)}')
    return (errors, gravity_load) if load else errors


def write_output(text: str, path, encoding: str = 'utf-8', newline=None) -> None:
    """
    Print, or write ``path`` through a temporary file and a rename.

    ``encoding`` and ``newline`` go to open() (``newline=''`` writes the text's line
    endings as they are).
    """
    if not path:
        print(text, end='')
        return
    with atomic_open(path, encoding=encoding, newline=newline) as stream:
        stream.write(text)


def write_outputs(outputs) -> None:
    """
    Write every output or none: each (path, str or bytes) to its temporary, renamed at the end.

    An exception while writing any of them removes every temporary: no output is
    replaced. (A device or descriptor is written through, as by :func:`atomic_open`.)
    """
    with contextlib.ExitStack() as stack:
        for path, data in outputs:
            stream = stack.enter_context(atomic_open(path, 'wb'))
            stream.write(data.encode('utf-8') if isinstance(data, str) else data)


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
                        help="the node's robot file or shipped name, checked against "
                             'the robot the node publishes on NODE/robot (default: that '
                             'robot)')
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


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where Ctrl-C raises KeyboardInterrupt (its cleanup runs)."""

    def __init__(self, number: int):
        super().__init__(signal.Signals(number).name)
        #: The exit status a shell gives a process killed by this signal.
        self.status = 128 + number


#: Ctrl-C's exit status (128 + SIGINT), as the command line returns it.
INTERRUPTED = 130


@contextlib.contextmanager
def terminate_as_interrupt(signals=(signal.SIGTERM, signal.SIGHUP)):
    """
    Within the block, ``signals`` raise :class:`Terminated` in the main thread.

    So a command killed by SIGTERM (a service manager, ``timeout``, ``kill``) or SIGHUP
    (its terminal closed) cleans up as on Ctrl-C: temporaries removed, nothing
    half-written left. After the first, the signals are ignored until the block ends,
    so that the cleanup is not cut short. Outside the main thread it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(number, frame):
        for name in previous:
            signal.signal(name, signal.SIG_IGN)
        raise Terminated(number)

    # A signal ignored already (SIGHUP under nohup) stays ignored.
    previous = {name: signal.signal(name, handler) for name in signals
                if signal.getsignal(name) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for name, action in previous.items():
            signal.signal(name, action)


def terminable(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Return ``run`` with SIGTERM and SIGHUP taken as Ctrl-C; a signal's status ends it."""
    @functools.wraps(run)
    def run_until_signalled(args) -> int:
        with terminate_as_interrupt():
            try:
                return run(args)
            except Terminated as signalled:
                return signalled.status
    return run_until_signalled

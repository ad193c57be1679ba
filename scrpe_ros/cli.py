# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``scrpe`` command line: derive, evaluate and the rest.

Each subcommand lives in ``scrpe_ros.commands.<name>`` with ``add_parser(sub)`` and
``run(args)``. Bad input raises ``ValueError`` in the core; here it becomes one line
on standard error and exit status 2.
"""

import argparse
import copy
import importlib
import os
import re
import sys

#: Subcommand name -> module under scrpe_ros.commands.
COMMANDS = {
    'derive': 'derive',
    'evaluate': 'evaluate',
    'interactive': 'interactive',
    'bag': 'bag',
    'replay': 'replay',
    'capture': 'capture',
    'identify': 'identify',
    'calibrate': 'calibrate',
    'plan-poses': 'plan_poses',
    'compensate': 'compensate',
    'sensitivity': 'sensitivity',
    'import-ur': 'import_ur',
    'import-urdf': 'import_urdf',
    'export-urdf': 'export_urdf',
    'bench': 'bench',
    'update-errors': 'update_errors',
    'show-errors': 'show_errors',
}


#: What argparse reads as a negative number rather than an option: its own pattern
#: takes '-1' and '-.5' but not '-1e-05' or '-1.'.
NEGATIVE_NUMBER = re.compile(r'^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$',
                             re.IGNORECASE)

#: The exit status of a command whose reader left (``| head``), as SIGPIPE gives.
BROKEN_PIPE = 128 + 13


class ParseFailure(Exception):
    """A parse :class:`Parser` tried failed: the message argparse would have shown."""


class Parser(argparse.ArgumentParser):
    """
    An ArgumentParser (and subcommand parsers) that reads -1e-05 as a number.

    A subcommand's options may also come between its positionals, as in ROS tools:
    ``scrpe bag ROBOT.yaml --output OUT IN.bag``, which argparse alone refuses (the one
    word before ``--output`` is taken for INPUT_BAG, the optional ROBOT.yaml left
    empty, and IN.bag is left over). So a subcommand parser parses as argparse does
    and, only if that fails, again with argparse's intermixed parsing (every option
    first, then the words left as the positionals), which it takes when that reads the
    whole command line or leaves fewer words over. What argparse reads is read as
    before; what neither reads gets argparse's message. (``parse_intermixed_args``
    refuses a parser with subcommands, so ``scrpe`` itself parses as argparse does.)
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER
        #: Set while a parse is tried: error() raises ParseFailure instead of exiting.
        self._trying = False

    def error(self, message):
        """Print the usage and ``message``, exit 2; raise ParseFailure in a trial."""
        if self._trying:
            raise ParseFailure(message)
        super().error(message)

    def parse_known_args(self, args=None, namespace=None):
        """Parse as argparse does, or else with options and positionals intermixed."""
        if self._subparsers is not None or self._trying:
            return super().parse_known_args(args, namespace)
        args = sys.argv[1:] if args is None else list(args)
        plain = self._try(super().parse_known_args, args, namespace)
        if isinstance(plain, tuple) and not plain[1]:
            return plain
        try:
            mixed = self._try(self.parse_known_intermixed_args, args, namespace)
        except TypeError:
            # A parser argparse cannot intermix (a positional taking the rest of the
            # line, or one in a mutually exclusive group): argparse's answer stands.
            mixed = None
        if isinstance(mixed, tuple) and (not mixed[1] or isinstance(plain, tuple)
                                         and len(mixed[1]) < len(plain[1])):
            return mixed  # all read, or fewer words left over (the ones named)
        if isinstance(plain, ParseFailure):
            self.error(str(plain))
        return plain

    def _try(self, parse, args, namespace):
        """Return ``parse``'s (namespace, extras), or the ParseFailure it raised."""
        self._trying = True
        try:
            return parse(args, copy.copy(namespace))
        except ParseFailure as failure:
            return failure
        finally:
            self._trying = False


def build_parser(command=None) -> argparse.ArgumentParser:
    """
    Build the parser; with ``command``, import only that subcommand's module.

    (So that ``scrpe evaluate`` does not pay for SymPy or matplotlib, which other
    subcommands import.)
    """
    parser = Parser(
        prog='scrpe', description='Symbolic robot pose-error models (SCRPE) for ROS 2.')
    parser.add_argument('--version', action='version', version=f'scrpe {version()}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    names = [command] if command in COMMANDS else list(COMMANDS)
    for name in names:
        importlib.import_module(f'scrpe_ros.commands.{COMMANDS[name]}').add_parser(sub)
    return parser


def version() -> str:
    """Return the installed package's version."""
    from .evaluation.cache import package_version
    return package_version()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    from .commands.progress import Elapsed
    from .model_loading import set_derivation_progress
    set_derivation_progress(Elapsed)
    try:
        status = args.run(args) or 0
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        # The reader stopped reading (`| head`): stop quietly, as other tools do, and
        # keep the interpreter's last flush from reporting it again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return BROKEN_PIPE
    except (ValueError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f'scrpe {args.command}: error: {message}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())

"""
The ``scrpe`` command line: derive, evaluate and the rest.

Each subcommand lives in ``scrpe_ros.commands.<name>`` with ``add_parser(sub)`` and
``run(args)``. Bad input raises ``ValueError`` in the core; here it becomes one line
on standard error and exit status 2.
"""

import argparse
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


class Parser(argparse.ArgumentParser):
    """An ArgumentParser (and subcommand parsers) that reads -1e-05 as a number."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER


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
    from .cache import package_version
    return package_version()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    from .commands.progress import Elapsed
    from .pipeline import set_derivation_progress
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

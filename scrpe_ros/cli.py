"""
The ``scrpe`` command line: derive, evaluate and the rest.

Each subcommand lives in ``scrpe_ros.commands.<name>`` with ``add_parser(sub)`` and
``run(args)``. Bad input raises ``ValueError`` in the core; here it becomes one line
on standard error and exit status 2.
"""

import argparse
import importlib
import sys

#: Subcommand name -> module under scrpe_ros.commands.
COMMANDS = {
    'derive': 'derive',
    'evaluate': 'evaluate',
}


class UsageError(ValueError):
    """Bad command-line input (exit status 2)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='scrpe', description='Symbolic robot pose-error models (SCRPE) for ROS 2.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name, module in COMMANDS.items():
        importlib.import_module(f'scrpe_ros.commands.{module}').add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args) or 0
    except (ValueError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f'scrpe {args.command}: error: {message}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())

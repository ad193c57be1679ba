# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe derive ROBOT.yaml``: print the symbolic model (A_i, 0T_N, dT) or code for it.

Formats: text (readable algebra), latex, fortran (FORTRAN 77 fixed form), c, python,
json. The code formats (c, python, fortran --subroutine) take SI inputs and carry the
robot's lengths in metres; the call convention is in :mod:`scrpe_ros.symbolic.printers`.
"""

from .common import add_cache_arguments, add_force_argument, add_order_argument, \
    add_output_argument, add_robot_argument, check_outputs, robot_from_args, warn, write_output
from ..symbolic.options import DEFAULT_FORM, default_show, DEFAULT_SIMPLIFY, \
    FORMAT_OPTIONS, FORMATS, FORMS, Selection, SHOW_CHOICES, SIMPLIFY_LEVELS
from ..symbolic.render import render


def add_parser(sub) -> None:
    p = sub.add_parser('derive', help='derive and print the symbolic pose-error model',
                       description='Derive A_i, 0T_N and dT = [dn do da dp] '
                                   '(Eqs. 4-16) and print them.')
    add_robot_argument(p)
    add_order_argument(p)
    p.add_argument('--format', choices=FORMATS, default='text',
                   help='output format (default text)')
    p.add_argument('--form', choices=FORMS, default=DEFAULT_FORM,
                   help='text, latex: expanded (default: every entry multiplied out, the '
                        "paper's) or nested (deltaA_i, 0T_i, iT_N as named matrices, dT as "
                        'sums of their products, Eqs. 15-16)')
    p.add_argument('--simplify', choices=SIMPLIFY_LEVELS, default=DEFAULT_SIMPLIFY,
                   help=f'simplification level (default {DEFAULT_SIMPLIFY}: the concise '
                        'compound-angle form)')
    p.add_argument('--numeric', action='store_true',
                   help="substitute the robot's lengths (file units) for a1, d4, ... "
                        '(c, python and fortran --subroutine always have them, in metres)')
    p.add_argument('--subs', nargs='+', default=[], metavar='NAME=VALUE',
                   help='substitute chosen symbols, robot file units (a2=20 theta1=40)')
    p.add_argument('--show', nargs='+', choices=SHOW_CHOICES, default=None,
                   help='what to print (default: A T0N dT; code formats: dT; they can '
                        'print T0N dT1 dT2 dT)')
    p.add_argument('--short-trig', action='store_true',
                   help="text, latex: the paper's short forms s1 = sin(theta1), "
                        'c23 = cos(theta2 + theta3), with a legend')
    p.add_argument('--subroutine', action='store_true',
                   help='fortran: a SUBROUTINE per matrix (Q, E and the outputs as '
                        'DOUBLE PRECISION arguments) instead of bare assignments')
    add_output_argument(p, 'FILE', 'write to FILE instead of stdout')
    add_force_argument(p)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def ignored_options(args) -> list:
    """Return the warnings for options that ``--format`` ignores (one line each)."""
    out = []
    for option, formats in FORMAT_OPTIONS.items():
        value = getattr(args, option)
        if value and value != DEFAULT_FORM and args.format not in formats:
            flag = '--' + option.replace('_', '-')
            out.append(f'{flag} applies to --format {" and ".join(formats)}; ignored '
                       f'for --format {args.format}')
    return out


def run(args) -> int:
    check_outputs(args, args.output)
    for message in ignored_options(args):
        warn(args, message)
    robot = robot_from_args(args)
    show = tuple(args.show) if args.show else default_show(args.format)
    selection = Selection(show=show, short_trig=args.short_trig,
                          subroutine=args.subroutine, form=args.form)
    text = render(robot, args.order, args.format, selection, args.simplify,
                  numeric=args.numeric, subs=args.subs, cache_dir=args.cache_dir,
                  use_cache=not args.no_cache)
    write_output(text, args.output)
    return 0

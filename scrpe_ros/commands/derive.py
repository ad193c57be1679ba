"""``scrpe derive ROBOT.yaml``: print the symbolic model (A_i, 0T_N, dT)."""

import sympy as sp

from .common import add_cache_arguments, add_robot_argument, robot_from_args, \
    write_output
from ..model import DEFAULT_SIMPLIFY, SIMPLIFY_LEVELS
from ..pipeline import symbolic_model
from ..printers import DEFAULT_SHOW, PRINTERS, Selection, SHOW_CHOICES

_ANGLE_PREFIXES = ('theta', 'alpha', 'beta', 'Dtheta', 'Dalpha', 'Dbeta')


def add_parser(sub) -> None:
    p = sub.add_parser('derive', help='derive and print the symbolic pose-error model',
                       description='Derive A_i, 0T_N and dT = [dn do da dp] '
                                   '(Eqs. 4-16) and print them.')
    add_robot_argument(p)
    p.add_argument('--order', type=int, choices=(1, 2), default=2,
                   help='first- or second-order model (default 2)')
    p.add_argument('--format', choices=sorted(PRINTERS), default='text',
                   help='output format (default text)')
    p.add_argument('--simplify', choices=SIMPLIFY_LEVELS, default=DEFAULT_SIMPLIFY,
                   help=f'simplification level (default {DEFAULT_SIMPLIFY}: the concise '
                        'compound-angle form)')
    p.add_argument('--numeric', action='store_true',
                   help='substitute the robot\'s lengths (file units) for a1, d4, ...')
    p.add_argument('--subs', nargs='+', default=[], metavar='NAME=VALUE',
                   help='substitute chosen symbols, robot file units (a2=20 theta1=40)')
    p.add_argument('--show', nargs='+', choices=SHOW_CHOICES, default=list(DEFAULT_SHOW),
                   help='what to print (default: A T0N dT)')
    p.add_argument('--output', metavar='FILE', help='write to FILE instead of stdout')
    add_cache_arguments(p)
    p.set_defaults(run=run)


def parse_subs(items, model) -> dict:
    """NAME=VALUE pairs in robot file units -> SymPy substitutions."""
    known = {s.name: s for s in model.joint_symbols + model.flat_errors}
    known.update({s.name: s for s in model.length_values})
    angle_scale = model.robot.angle_scale
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or name not in known:
            choices = ', '.join(sorted(known))
            raise ValueError(f'--subs {item!r}: expected NAME=VALUE with NAME one of '
                             f'{choices}')
        try:
            number = sp.Rational(value) if '.' not in value and 'e' not in value.lower() \
                else sp.Float(value)
        except (TypeError, ValueError):
            raise ValueError(f'--subs {item!r}: {value!r} is not a number') from None
        if name.startswith(_ANGLE_PREFIXES) and model.robot.angle_unit == 'deg':
            number = number * sp.pi / 180 if isinstance(number, sp.Rational) \
                else number * angle_scale
        out[known[name]] = number
    return out


def run(args) -> int:
    robot = robot_from_args(args)
    model = symbolic_model(robot, args.order, args.simplify)
    subs = model.numeric_subs(robot.length_scale) if args.numeric else {}
    subs.update(parse_subs(args.subs, model))
    text = PRINTERS[args.format](model, Selection(show=tuple(args.show), subs=subs))
    write_output(text, args.output)
    return 0

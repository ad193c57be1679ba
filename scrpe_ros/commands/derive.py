"""
``scrpe derive ROBOT.yaml``: print the symbolic model (A_i, 0T_N, dT) or code for it.

Formats: text (readable algebra), latex, fortran (FORTRAN 77 fixed form), c, python,
json. The code formats (c, python, fortran --subroutine) take SI inputs and carry the
robot's lengths in metres; the call convention is in :mod:`scrpe_ros.printers`.
"""

import math
import os

from .common import add_cache_arguments, add_force_argument, add_robot_argument, \
    check_outputs, robot_from_args, warn, write_output
from ..pipeline import load_compiled_model, load_symbolic_model
from ..symbolic.options import DEFAULT_FORM, default_show, DEFAULT_SIMPLIFY, FORMATS, FORMS, \
    Selection, self_contained, SHOW_CHOICES, SIMPLIFY_LEVELS

_ANGLE_PREFIXES = ('theta', 'alpha', 'beta', 'Dtheta', 'Dalpha', 'Dbeta')
#: The options only some formats use: option -> those formats.
FORMAT_OPTIONS = {'short_trig': ('text', 'latex'), 'subroutine': ('fortran',),
                  'form': ('text', 'latex')}


def add_parser(sub) -> None:
    p = sub.add_parser('derive', help='derive and print the symbolic pose-error model',
                       description='Derive A_i, 0T_N and dT = [dn do da dp] '
                                   '(Eqs. 4-16) and print them.')
    add_robot_argument(p)
    p.add_argument('--order', type=int, choices=(1, 2), default=2,
                   help='first- or second-order model (default 2)')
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
    p.add_argument('--output', metavar='FILE', help='write to FILE instead of stdout')
    add_force_argument(p)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def parse_subs(items, robot, length_scale: float = 1.0) -> dict:
    """
    NAME=VALUE pairs in robot file units -> {SymPy symbol: SymPy number}.

    Angles become radians; lengths are multiplied by ``length_scale`` (1: stay in file
    units, as --numeric; the robot's metres per unit: SI, for generated code).
    """
    if not items:
        return {}
    import sympy as sp
    from ..symbolic.model import robot_symbols
    from ..symbolic.printers import exact_float
    joint_symbols, error_symbols, _, lengths = robot_symbols(robot)
    known = {s.name: s for s in joint_symbols + tuple(x for row in error_symbols
                                                      for x in row)}
    known.update({s.name: s for s in lengths})
    angle_scale = robot.angle_scale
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
        except (TypeError, ValueError, ZeroDivisionError):
            raise ValueError(f'--subs {item!r}: {value!r} is not a number') from None
        if not number.is_finite or not math.isfinite(float(number)):
            raise ValueError(f'--subs {item!r}: {value!r} is not finite')
        if name.startswith(_ANGLE_PREFIXES):
            if robot.angle_unit == 'deg':
                number = number * sp.pi / 180 if isinstance(number, sp.Rational) \
                    else number * angle_scale
        elif length_scale != 1.0:
            number = exact_float(float(number) * length_scale)
        out[known[name]] = number
    return out


def keep_symbolic_entry(robot, order: int, cache_dir=None) -> None:
    """Derive and store the symbolic model (for the other formats) if the cache has none."""
    from ..cache import default_cache_dir, entry_key, entry_path
    key, _ = entry_key(robot, 'symbolic', order, DEFAULT_SIMPLIFY)
    if not os.path.exists(entry_path(cache_dir or default_cache_dir(), 'symbolic', key)):
        load_symbolic_model(robot, order, DEFAULT_SIMPLIFY, cache_dir=cache_dir)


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
    text = render_model(robot, args.order, args.format, selection, args.simplify,
                        numeric=args.numeric, subs=args.subs, cache_dir=args.cache_dir,
                        use_cache=not args.no_cache)
    write_output(text, args.output)
    return 0


def render_model(robot, order: int, fmt: str, selection: Selection,
                 simplify: str = DEFAULT_SIMPLIFY, numeric: bool = False, subs=(),
                 cache_dir=None, use_cache: bool = True) -> str:
    """
    Return the text of ``robot``'s model in ``fmt`` (the one path of derive and interactive).

    ``selection`` says what to show and how (its ``form``, ``short_trig``,
    ``subroutine``); ``numeric`` substitutes the robot's lengths, ``subs`` are
    ``NAME=VALUE`` texts (``--subs``). Code is printed from the compiled model's own
    program; text and LaTeX in the nested form, and the default expanded text, are made
    from the SymEngine products without SymPy (quicker than reading the SymPy model
    back from the cache, which is still stored for the other formats); the rest comes
    from the symbolic model through the cache.
    """
    # The programs (code, JSON's program) take SI values.
    selection.si_subs = {s.name: float(v) for s, v in
                         parse_subs(subs, robot, robot.length_scale).items()}
    fast_text = (fmt == 'text' and simplify == DEFAULT_SIMPLIFY
                 and selection.form == DEFAULT_FORM)
    if self_contained(fmt, selection):
        from ..symbolic.codegen import program_code
        model = load_compiled_model(robot, order, cache_dir=cache_dir, use_cache=use_cache)
        return program_code(fmt, model, selection.show, selection.si_subs)
    if selection.form == 'nested' and fmt in ('text', 'latex') or fast_text:
        from ..symbolic.expanded import expanded_text, nested_text, TermModel
        if fast_text and use_cache:
            keep_symbolic_entry(robot, order, cache_dir)
        values = {s.name: v for s, v in parse_subs(subs, robot).items()}
        if numeric:
            values = dict(((name, v / robot.length_scale) for name, v in
                           TermModel(robot, order).length_values.items()), **values)
        model = TermModel(robot, order, values)
        if fmt == 'text':
            return (nested_text if selection.form == 'nested' else expanded_text)(
                model, selection)
    else:
        model = load_symbolic_model(robot, order, simplify, cache_dir=cache_dir,
                                    use_cache=use_cache)
        values = model.numeric_subs(robot.length_scale) if numeric else {}
        values.update(parse_subs(subs, robot))
        selection.subs = values
    from ..symbolic.printers import PRINTERS
    return PRINTERS[fmt](model, selection)

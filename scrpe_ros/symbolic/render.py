# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The one renderer of the model: ``render(robot, order, format, selection, ...)``.

What ``scrpe derive`` and ``scrpe interactive`` print comes from here: code from the
compiled model's own program (:mod:`scrpe_ros.symbolic.codegen`), text and LaTeX in the
nested form (and the default expanded text) from the SymEngine products
(:mod:`scrpe_ros.symbolic.expanded`), every other format from the symbolic model
through the cache (:data:`scrpe_ros.symbolic.printers.PRINTERS`). Which formats exist
and which options they take is in :mod:`scrpe_ros.symbolic.options`.
"""

import math
import os

from .options import DEFAULT_FORM, DEFAULT_SHOW, DEFAULT_SIMPLIFY, Selection, \
    self_contained
from ..model_loading import load_compiled_model, load_symbolic_model

_ANGLE_PREFIXES = ('theta', 'alpha', 'beta', 'Dtheta', 'Dalpha', 'Dbeta')
#: Most terms of an expanded form printed from the SymEngine terms (the default text),
#: as :func:`scrpe_ros.symbolic.expanded.expanded_size` estimates them: about 20 MB of
#: text (a 10-joint arm, second order), where an unlimited one grows exponentially with
#: the chain (docs/performance.md). The nested form and the code formats have no such
#: limit.
EXPANDED_TERMS_LIMIT = 200_000
#: Most terms of an expanded form SymPy prints (LaTeX, JSON, plain FORTRAN, text at the
#: levels none and full) or the cache keeps for them: SymPy takes far more time and
#: memory per term than the SymEngine text (docs/performance.md).
SYMPY_TERMS_LIMIT = 20_000
#: What to use instead, by format.
_SMALLER = {'text': '--form nested', 'latex': '--form nested', 'fortran': '--subroutine',
            'json': '--format c or python (the compiled program)'}


def parse_subs(items, robot, length_scale: float = 1.0) -> dict:
    """
    NAME=VALUE pairs in robot file units -> {SymPy symbol: SymPy number}.

    Angles become radians; lengths are multiplied by ``length_scale`` (1: stay in file
    units, as --numeric; the robot's metres per unit: SI, for generated code).
    """
    if not items:
        return {}
    # SymPy only here: the expanded text and the code formats run without it.
    import sympy as sp
    from .model import robot_symbols
    from .printers import exact_float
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


def check_expanded_size(model, fmt: str, show, limit: float) -> None:
    """
    Refuse an expanded form estimated over ``limit`` terms, before any of it is formed.

    ``model`` is a :class:`~scrpe_ros.symbolic.expanded.TermModel` (its products are
    kept for the text); ValueError names the estimate and what to use instead.
    """
    from .expanded import expanded_size
    terms, characters, complete = expanded_size(model, show, limit)
    if terms > limit:
        robot = model.robot
        size = 'about' if complete else 'more than'
        raise ValueError(f'the expanded {fmt} of {robot.name} ({robot.dof} joints, order '
                         f'{model.order}) would have {size} {terms:,.0f} terms '
                         f'(~{characters / 1e6:,.0f} MB), over the limit of {limit:,}: '
                         f'use {_SMALLER[fmt]}')


def _keep_symbolic_entry(robot, order: int, cache_dir=None) -> None:
    """Derive and store the symbolic model (for the other formats) if the cache has none."""
    from ..evaluation.cache import default_cache_dir, entry_key, entry_path
    key, _ = entry_key(robot, 'symbolic', order, DEFAULT_SIMPLIFY)
    if not os.path.exists(entry_path(cache_dir or default_cache_dir(), 'symbolic', key)):
        load_symbolic_model(robot, order, DEFAULT_SIMPLIFY, cache_dir=cache_dir)


def render(robot, order: int, fmt: str, selection: Selection,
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
        from .codegen import program_code
        model = load_compiled_model(robot, order, cache_dir=cache_dir, use_cache=use_cache)
        return program_code(fmt, model, selection.show, selection.si_subs)
    from .expanded import expanded_size, expanded_text, nested_text, TermModel
    if selection.form == 'nested' and fmt in ('text', 'latex') or fast_text:
        values = {s.name: v for s, v in parse_subs(subs, robot).items()}
        if numeric:
            values = dict(((name, v / robot.length_scale) for name, v in
                           TermModel(robot, order).length_values.items()), **values)
        model = TermModel(robot, order, values)
        if fast_text:
            check_expanded_size(model, fmt, selection.show, EXPANDED_TERMS_LIMIT)
            # The other formats' SymPy model is kept in the cache where they take it.
            plain = TermModel(robot, order) if values else model
            if use_cache and expanded_size(plain, DEFAULT_SHOW, SYMPY_TERMS_LIMIT)[0] \
                    <= SYMPY_TERMS_LIMIT:
                _keep_symbolic_entry(robot, order, cache_dir)
        if fmt == 'text':
            return (nested_text if selection.form == 'nested' else expanded_text)(
                model, selection)
    else:
        check_expanded_size(TermModel(robot, order), fmt, selection.show, SYMPY_TERMS_LIMIT)
        model = load_symbolic_model(robot, order, simplify, cache_dir=cache_dir,
                                    use_cache=use_cache)
        values = model.numeric_subs(robot.length_scale) if numeric else {}
        values.update(parse_subs(subs, robot))
        selection.subs = values
    from .printers import PRINTERS
    return PRINTERS[fmt](model, selection)

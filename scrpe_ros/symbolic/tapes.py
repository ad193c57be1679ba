# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Tapes (:mod:`scrpe_ros.evaluation.tape`) made from SymPy and SymEngine expressions."""

from typing import Sequence

import symengine as se

from ..evaluation.tape import prune_tape, rename_tree, TapeError


def tree_from_sympy(expr) -> list:
    """Turn a SymPy expression into a tree (numbers become floats)."""
    import sympy as sp
    if expr.is_Symbol:
        return ['s', expr.name]
    if expr.is_number:
        return ['n', float(expr)]
    if expr.is_Add:
        return ['+'] + [tree_from_sympy(a) for a in expr.args]
    if expr.is_Mul:
        return ['*'] + [tree_from_sympy(a) for a in expr.args]
    if expr.is_Pow:
        base, exp = expr.args
        if exp.is_Integer:
            return ['^', tree_from_sympy(base), int(exp)]
        if exp == sp.Rational(1, 2):
            raise TapeError('square roots are not supported in tapes')
    if isinstance(expr, (sp.sin, sp.cos)):
        return [type(expr).__name__, tree_from_sympy(expr.args[0])]
    raise TapeError(f'cannot put {type(expr).__name__} on a tape')


def tree_from_symengine(expr) -> list:
    """
    Turn a SymEngine expression into a tree (constant subtrees become floats).

    The same node kinds as :func:`tree_from_sympy`.
    """
    if isinstance(expr, se.Symbol):
        return ['s', str(expr)]
    args = [tree_from_symengine(a) for a in expr.args]
    if all(a[0] == 'n' for a in args):
        # No symbol below (a number, pi, sqrt(2)/2, sin(pi/12)): one float. Found from
        # the leaves up; asking each node for its free symbols made this quadratic.
        return ['n', float(expr)]
    if isinstance(expr, (se.Add, se.Mul)):
        return ['+' if isinstance(expr, se.Add) else '*'] + args
    if isinstance(expr, se.Pow):
        if isinstance(expr.args[1], se.Integer):
            return ['^', args[0], int(expr.args[1])]
        raise TapeError('only integer powers are supported in tapes')
    if isinstance(expr, (se.sin, se.cos)):
        return [type(expr).__name__, args[0]]
    raise TapeError(f'cannot put {type(expr).__name__} on a tape')


def build_tape(outputs: Sequence, inputs: Sequence[str], subs=None) -> dict:
    """
    Common-subexpression-eliminated tape of SymPy ``outputs`` over ``inputs``.

    ``subs`` ({symbol: number}) is applied first. (Substitution and elimination are
    SymEngine's, much faster than SymPy's on these models.)
    """
    values = {se.Symbol(s.name): se.sympify(v) for s, v in (subs or {}).items()}
    replacements, reduced = se.cse([se.sympify(e).xreplace(values) if values
                                    else se.sympify(e) for e in outputs])
    return _tape(replacements, reduced, inputs)


def gradient_tape(outputs: Sequence, inputs: Sequence[str], variables: Sequence[str]) -> dict:
    """
    Tape of d(output)/d(x) for x in ``variables``, for each of ``outputs`` (that order).

    Reverse-mode differentiation of the eliminated program of ``outputs`` (SymEngine
    expressions over ``inputs``): each temporary's adjoint, one per output, is the sum
    over its uses of the user's adjoint times the partial derivative, and the adjoints
    and partials are temporaries themselves. The program grows with the model's
    program (x 7 for a 30-joint chain, second order), where differentiating the
    expressions and eliminating again grew with a high power of the joint count
    (docs/performance.md). With fewer
    variables than outputs (the joints of a chain of up to 11) forward differentiation
    gives the shorter program, as the textbook rule has it: each output is
    differentiated and eliminated again.
    """
    if len(variables) < len(outputs):
        return build_tape([se.diff(e, se.Symbol(x)) for x in variables for e in outputs],
                          inputs)
    replacements, reduced = se.cse([se.sympify(e) for e in outputs])
    wanted = {se.Symbol(x) for x in variables}
    live = set(wanted)
    for target, expression in replacements:
        if not live.isdisjoint(expression.free_symbols):
            live.add(target)
    adjoints: dict = {}
    temps: list = []
    # A partial or adjoint the program computes already (cos(theta1)) is not made again.
    named: dict = {expression: target for target, expression in replacements}

    def bound(value):
        """Return ``value`` if it is a symbol or a number, else its temporary (one each)."""
        if isinstance(value, (se.Symbol, se.Number)):
            return value
        if value not in named:
            named[value] = se.Symbol(f'g{len(temps)}')
            temps.append((named[value], value))
        return named[value]

    def propagate(expression, seeds) -> None:
        """Add ``seeds`` ({output: adjoint}) times d expression / d s to each live s."""
        for symbol in sorted(expression.free_symbols & live, key=str):
            partial = bound(expression.diff(symbol))
            row = adjoints.setdefault(symbol, {})
            for k, seed in seeds.items():
                term = seed * partial
                row[k] = row[k] + term if k in row else term

    for k, expression in enumerate(reduced):
        propagate(expression, {k: se.Integer(1)})
    for target, expression in reversed(replacements):
        seeds = adjoints.pop(target, None)
        if seeds:
            propagate(expression, {k: bound(value) for k, value in seeds.items()})
    zero = se.Integer(0)
    derivatives = [adjoints.get(x, {}).get(k, zero) for x in map(se.Symbol, variables)
                   for k in range(len(reduced))]
    # Temporaries that only the values of dead ends needed are left out.
    tape = _tape(list(replacements) + temps, derivatives, inputs)
    return prune_tape(tape, range(len(derivatives)))


def _tape(replacements, reduced, inputs: Sequence[str]) -> dict:
    """Make the tape of SymEngine temporaries (symbol, expression) and outputs."""
    taken = set(inputs)
    names = {}
    for sym, _ in replacements:
        name = str(sym)
        while name in taken:
            name += '_'
        taken.add(name)
        if name != str(sym):
            names[str(sym)] = name
    temps = [[str(sym), tree_from_symengine(e)] for sym, e in replacements]
    outputs = [tree_from_symengine(se.sympify(e)) for e in reduced]
    if names:
        temps = [[names.get(t, t), rename_tree(tree, names)] for t, tree in temps]
        outputs = [rename_tree(tree, names) for tree in outputs]
    return {'inputs': list(inputs), 'temps': temps, 'outputs': outputs}

"""Tapes (:mod:`scrpe_ros.tape`) made from SymPy and SymEngine expressions."""

from typing import Sequence

import symengine as se

from ..tape import rename_tree, TapeError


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
    if not expr.free_symbols:
        return ['n', float(expr)]
    if isinstance(expr, se.Symbol):
        return ['s', str(expr)]
    if isinstance(expr, (se.Add, se.Mul)):
        kind = '+' if isinstance(expr, se.Add) else '*'
        return [kind] + [tree_from_symengine(a) for a in expr.args]
    if isinstance(expr, se.Pow):
        base, exp = expr.args
        if isinstance(exp, se.Integer):
            return ['^', tree_from_symengine(base), int(exp)]
        raise TapeError('only integer powers are supported in tapes')
    if isinstance(expr, (se.sin, se.cos)):
        return [type(expr).__name__, tree_from_symengine(expr.args[0])]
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

"""Straight-line programs ("tapes") made from SymPy expressions, and their code.

A tape is plain data: a list of temporaries and outputs, each an expression tree of
whitelisted node kinds over named inputs. It is what the compiled model is built from
and what the model cache stores; loading one from JSON validates every node, so a
cache file can never smuggle code in. Python source is printed from the validated
tree by :func:`python_source` (text from a file never reaches the source).

Tree nodes (JSON lists):
``["s", name]`` input or earlier temporary, ``["n", float]``, ``["+", x, y, ...]``,
``["*", x, y, ...]``, ``["^", x, int]``, ``["sin", x]``, ``["cos", x]``.
"""

import math
import re
from typing import Dict, List, Sequence, Tuple

_NAME = re.compile(r'^[A-Za-z_][A-Za-z0-9_]{0,40}$')
_KINDS = frozenset(('s', 'n', '+', '*', '^', 'sin', 'cos'))
_MAX_DEPTH = 200


class TapeError(ValueError):
    """A tape that does not validate."""


def tree_from_sympy(expr) -> list:
    """SymPy expression -> tree (numbers become floats)."""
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


def make_tape(outputs: Sequence, inputs: Sequence[str]) -> dict:
    """Common-subexpression-eliminated tape of SymPy ``outputs`` over ``inputs``."""
    import sympy as sp
    replacements, reduced = sp.cse(list(outputs), symbols=sp.numbered_symbols('t'),
                                   optimizations='basic', order='none')
    return {'inputs': list(inputs),
            'temps': [[sym.name, tree_from_sympy(e)] for sym, e in replacements],
            'outputs': [tree_from_sympy(sp.sympify(e)) for e in reduced]}


def _check_tree(tree, known: set, depth: int = 0) -> None:
    if depth > _MAX_DEPTH:
        raise TapeError('expression nested too deeply')
    if not isinstance(tree, list) or not tree or tree[0] not in _KINDS:
        raise TapeError(f'bad node {str(tree)[:40]!r}')
    kind, args = tree[0], tree[1:]
    if kind == 's':
        if len(args) != 1 or not isinstance(args[0], str) or args[0] not in known:
            raise TapeError(f'unknown name in {str(tree)[:40]!r}')
    elif kind == 'n':
        if (len(args) != 1 or isinstance(args[0], bool)
                or not isinstance(args[0], (int, float)) or not math.isfinite(args[0])):
            raise TapeError(f'bad number in {str(tree)[:40]!r}')
    elif kind == '^':
        if (len(args) != 2 or isinstance(args[1], bool) or not isinstance(args[1], int)
                or abs(args[1]) > 64):
            raise TapeError(f'bad power in {str(tree)[:40]!r}')
        _check_tree(args[0], known, depth + 1)
    else:
        if kind in ('sin', 'cos') and len(args) != 1:
            raise TapeError(f'{kind} takes one argument')
        if not args:
            raise TapeError(f'empty {kind}')
        for arg in args:
            _check_tree(arg, known, depth + 1)


def validate_tape(tape) -> dict:
    """Check a tape loaded from anywhere; return it or raise TapeError."""
    if not isinstance(tape, dict) or set(tape) != {'inputs', 'temps', 'outputs'}:
        raise TapeError('tape must have inputs, temps and outputs')
    known = set()
    for name in tape['inputs']:
        if not isinstance(name, str) or not _NAME.match(name) or name in known:
            raise TapeError(f'bad input name {str(name)[:40]!r}')
        known.add(name)
    if not isinstance(tape['temps'], list) or not isinstance(tape['outputs'], list):
        raise TapeError('temps and outputs must be lists')
    for item in tape['temps']:
        if (not isinstance(item, list) or len(item) != 2 or not isinstance(item[0], str)
                or not _NAME.match(item[0]) or item[0] in known):
            raise TapeError(f'bad temporary {str(item)[:40]!r}')
        _check_tree(item[1], known)
        known.add(item[0])
    for tree in tape['outputs']:
        _check_tree(tree, known)
    return tape


def _print(tree, fn: str) -> str:
    kind, args = tree[0], tree[1:]
    if kind == 's':
        return args[0]
    if kind == 'n':
        return repr(float(args[0]))
    if kind == '+':
        return '(' + ' + '.join(_print(a, fn) for a in args) + ')'
    if kind == '*':
        return '(' + '*'.join(_print(a, fn) for a in args) + ')'
    if kind == '^':
        base = _print(args[0], fn)
        power = args[1]
        if power == 1:
            return base
        if power == 2:
            return f'({base}*{base})'
        if power == -1:
            return f'(1.0/{base})'
        return f'(({base})**{power})'
    return f'{fn}{kind}({_print(args[0], fn)})'


def python_source(tape: dict, name: str, prologue: Sequence[str] = (),
                  vector: bool = False) -> str:
    """Python source of ``def name(q, e)`` evaluating the tape's outputs as a tuple.

    ``vector`` selects NumPy (arrays of any shape, broadcast) instead of math.
    """
    fn = '_np.' if vector else '_m.'
    lines = [f'def {name}(q, e):']
    lines += ['    ' + line for line in prologue]
    for target, tree in tape['temps']:
        lines.append(f'    {target} = {_print(tree, fn)}')
    lines.append('    return (' + ', '.join(_print(t, fn) for t in tape['outputs']) + ',)')
    return '\n'.join(lines) + '\n'


def compile_functions(sources: Dict[str, str]) -> Dict[str, object]:
    """Compile printed sources (ours, from validated trees) into functions."""
    import numpy as np
    namespace = {'_m': math, '_np': np}
    for src in sources.values():
        exec(compile(src, '<scrpe_ros model>', 'exec'), namespace)  # noqa: S102
    return {name: namespace[name] for name in sources}


def tape_size(tape: dict) -> Tuple[int, int]:
    """(temporaries, outputs)."""
    return len(tape['temps']), len(tape['outputs'])


__all__: List[str] = ['TapeError', 'make_tape', 'validate_tape', 'python_source',
                      'compile_functions', 'tree_from_sympy', 'tape_size']

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Straight-line programs ("tapes"): validation and the Python code printed from them.

A tape is plain data: a list of temporaries and outputs, each an expression tree of
whitelisted node kinds over named inputs (made from SymPy/SymEngine expressions by
:mod:`scrpe_ros.symbolic.tapes`). It is what the compiled model is built from
and what the model cache stores; loading one from JSON validates every node, so a
cache file can never smuggle code in. Python source is printed from the validated
tree by :func:`python_source` (text from a file never reaches the source).

Tree nodes (JSON lists) are those of the tape form of :mod:`scrpe_ros.evaluation.trees`:
``["s", name]`` input or earlier temporary, ``["n", float]``, ``["+", x, y, ...]``,
``["*", x, y, ...]``, ``["^", x, int]``, ``["sin", x]``, ``["cos", x]``.
"""

import keyword
import math
import re
from typing import Dict, List, Sequence, Tuple

from .trees import check_tree, TAPE, tree_names, TreeError

#: Names on a tape: identifiers that cannot start with '_' (kept for the printer's
#: own names), are no keyword and not the generated functions' arguments.
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]{0,40}$')
_RESERVED = frozenset(('q', 'e', 's')) | frozenset(keyword.kwlist)


class TapeError(TreeError):
    """A tape that does not validate."""


def _check_tree(tree, known: set) -> None:
    try:
        check_tree(tree, known, TAPE)
    except TreeError as exc:
        raise TapeError(str(exc)) from None


def _good_name(name) -> bool:
    return isinstance(name, str) and bool(_NAME.match(name)) and name not in _RESERVED


def validate_tape(tape) -> dict:
    """Check a tape loaded from anywhere; return it or raise TapeError."""
    if not isinstance(tape, dict) or set(tape) != {'inputs', 'temps', 'outputs'}:
        raise TapeError('tape must have inputs, temps and outputs')
    known = set()
    for name in tape['inputs']:
        if not _good_name(name) or name in known:
            raise TapeError(f'bad input name {str(name)[:40]!r}')
        known.add(name)
    if not isinstance(tape['temps'], list) or not isinstance(tape['outputs'], list):
        raise TapeError('temps and outputs must be lists')
    for item in tape['temps']:
        if (not isinstance(item, list) or len(item) != 2 or not _good_name(item[0])
                or item[0] in known):
            raise TapeError(f'bad temporary {str(item)[:40]!r}')
        _check_tree(item[1], known)
        known.add(item[0])
    for tree in tape['outputs']:
        _check_tree(tree, known)
    return tape


class Dialect:
    """
    How a tree prints in one language: numbers, sin/cos calls, integer powers.

    This one prints Python (``prefix`` names the math module, ``_m.`` or ``_np.``);
    the code printers of :mod:`scrpe_ros.symbolic.printers` subclass it for C and
    FORTRAN.
    """

    def __init__(self, prefix: str = '_m.'):
        self.prefix = prefix

    def number(self, value: float) -> str:
        """Print a finite float so that it reads back as the same double."""
        return repr(float(value))

    def call(self, kind: str, argument: str) -> str:
        """Print sin(x) or cos(x)."""
        return f'{self.prefix}{kind}({argument})'

    def power(self, base: str, power: int) -> str:
        """Print an integer power of ``base`` (exact products for 2 and -1)."""
        if power == 1:
            return base
        if power == 2:
            return f'({base}*{base})'
        if power == -1:
            return f'({self.number(1.0)}/{base})'
        return f'(({base})**{power})'


PYTHON, NUMPY = Dialect('_m.'), Dialect('_np.')


def _term(tree, dialect: Dialect) -> Tuple[str, str]:
    """
    (sign, text) of a summand, so that ``a + (-1.0*b)`` prints as ``a - b``.

    IEEE negation is exact, so the printed subtraction gives the same number.
    """
    if (tree[0] == '*' and len(tree) > 2 and tree[1][0] == 'n'
            and float(tree[1][1]) < 0):
        coefficient = -float(tree[1][1])
        rest = [print_tree(a, dialect) for a in tree[2:]]
        if coefficient != 1.0:
            rest.insert(0, dialect.number(coefficient))
        return '-', '*'.join(rest) if len(rest) > 1 else rest[0]
    return '+', print_tree(tree, dialect)


def print_tree(tree, dialect: Dialect = PYTHON) -> str:
    """Print one validated tree as an expression of ``dialect``'s language."""
    kind, args = tree[0], tree[1:]
    if kind == 's':
        return args[0]
    if kind == 'n':
        return dialect.number(args[0])
    if kind == '+':
        terms = [_term(a, dialect) for a in args]
        text = terms[0][1] if terms[0][0] == '+' else '-' + terms[0][1]
        for sign, part in terms[1:]:
            text += f' {sign} {part}'
        return '(' + text + ')'
    if kind == '*':
        if len(args) == 2 and args[0] == ['n', -1.0]:
            return f'(-{print_tree(args[1], dialect)})'
        return '(' + '*'.join(print_tree(a, dialect) for a in args) + ')'
    if kind == '^':
        return dialect.power(print_tree(args[0], dialect), args[1])
    return dialect.call(kind, print_tree(args[0], dialect))


def prune_tape(tape: dict, outputs: Sequence[int]) -> dict:
    """Return the tape of the chosen outputs only, without the temporaries they do not use."""
    kept = [tape['outputs'][k] for k in outputs]
    needed: set = set()
    for tree in kept:
        tree_names(tree, needed)
    temps = []
    for target, tree in reversed(tape['temps']):
        if target in needed:
            temps.append([target, tree])
            tree_names(tree, needed)
    return {'inputs': list(tape['inputs']), 'temps': temps[::-1], 'outputs': kept}


def _fold_zero(tree, zeros: set):
    """Return ``tree`` with the names in ``zeros`` set to 0, folded (None if it is 0)."""
    kind = tree[0]
    if kind == 's':
        return None if tree[1] in zeros else tree
    if kind == 'n':
        return None if tree[1] == 0 else tree
    if kind == '^':
        base = _fold_zero(tree[1], zeros)
        return None if base is None else ['^', base, tree[2]]
    args = [_fold_zero(arg, zeros) for arg in tree[1:]]
    if kind == '*':
        return None if any(arg is None for arg in args) else ['*'] + args
    if kind == '+':
        args = [arg for arg in args if arg is not None]
        return None if not args else args[0] if len(args) == 1 else ['+'] + args
    if args[0] is None:
        return None if kind == 'sin' else ['n', 1.0]
    return [kind, args[0]]


def zero_inputs(tape: dict, names: Sequence[str]) -> dict:
    """Return the tape with the inputs ``names`` fixed at 0, its terms in them dropped."""
    zeros = set(names)
    temps = []
    for target, tree in tape['temps']:
        folded = _fold_zero(tree, zeros)
        if folded is None:
            zeros.add(target)
        else:
            temps.append([target, folded])
    outputs = [_fold_zero(tree, zeros) or ['n', 0.0] for tree in tape['outputs']]
    return {'inputs': list(tape['inputs']), 'temps': temps, 'outputs': outputs}


def split_stages(tape: dict, early_inputs: Sequence[str]):
    """
    Split a tape into the part that depends on ``early_inputs`` only and the rest.

    Returns (early temporaries, late temporaries, early names the late part uses).
    The early part is computed once per value of those inputs (the error parameters
    of a running node change rarely, its joint values every message).
    """
    early_names = set(early_inputs)
    early, late = [], []
    for target, tree in tape['temps']:
        if tree_names(tree, set()) <= early_names:
            early.append([target, tree])
            early_names.add(target)
        else:
            late.append([target, tree])
    used: set = set()
    for _, tree in late:
        tree_names(tree, used)
    for tree in tape['outputs']:
        tree_names(tree, used)
    exported = [name for name in list(early_inputs) + [t for t, _ in early]
                if name in used]
    return early, late, exported


def function_source(name: str, args: str, prologue: Sequence[str], temps, returns,
                    vector: bool = False) -> str:
    """Python source of ``def name(args)`` computing ``temps`` and returning a tuple."""
    dialect = NUMPY if vector else PYTHON
    lines = [f'def {name}({args}):']
    lines += ['    ' + line for line in prologue]
    for target, tree in temps:
        lines.append(f'    {target} = {print_tree(tree, dialect)}')
    lines.append('    return (' + ''.join(print_tree(t, dialect) + ', ' for t in returns)
                 + ')')
    return '\n'.join(lines) + '\n'


def python_source(tape: dict, name: str, prologue: Sequence[str] = (),
                  vector: bool = False) -> str:
    """
    Python source of ``def name(q, e)`` evaluating the tape's outputs as a tuple.

    ``vector`` selects NumPy (arrays of any shape, broadcast) instead of math.
    """
    return function_source(name, 'q, e', prologue, tape['temps'], tape['outputs'],
                           vector)


def rename_tree(tree, mapping: Dict[str, str]):
    """Return the tree with the names in ``mapping`` replaced."""
    if tree[0] == 's':
        return ['s', mapping.get(tree[1], tree[1])]
    if tree[0] == 'n':
        return tree
    if tree[0] == '^':
        return ['^', rename_tree(tree[1], mapping), tree[2]]
    return [tree[0]] + [rename_tree(a, mapping) for a in tree[1:]]


def reuse_names(temps, returns):
    """
    Rename temporaries so that dead ones give their names to new ones.

    The same arithmetic; with NumPy arrays it keeps the working set (and the
    allocator's cache) small instead of holding every temporary to the end.
    """
    defined = {target for target, _ in temps}
    last: Dict[str, int] = {}
    for index, (_, tree) in enumerate(temps):
        for name in tree_names(tree, set()):
            last[name] = index
    for tree in returns:
        for name in tree_names(tree, set()):
            last[name] = len(temps)
    mapping: Dict[str, str] = {}
    free: List[str] = []
    out = []
    for index, (target, tree) in enumerate(temps):
        out.append([None, rename_tree(tree, mapping)])
        for name in sorted(tree_names(tree, set()) & defined):
            if last[name] == index:
                free.append(mapping[name])
        register = free.pop() if free else f'_r{len(out) - 1}'
        mapping[target] = register
        out[-1][0] = register
        if target not in last:
            free.append(register)
    return out, [rename_tree(t, mapping) for t in returns]


def compile_functions(sources: Dict[str, str]) -> Dict[str, object]:
    """Compile printed sources (ours, from validated trees) into functions."""
    import numpy as np
    namespace = {'_m': math, '_np': np}
    for src in sources.values():
        exec(compile(src, '<scrpe_ros model>', 'exec'), namespace)  # noqa: S102
    return {name: namespace[name] for name in sources}


__all__: List[str] = ['Dialect', 'TapeError', 'validate_tape', 'python_source',
                      'compile_functions', 'print_tree', 'prune_tape', 'rename_tree',
                      'split_stages', 'function_source', 'tree_names', 'reuse_names']

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Expression trees: the one grammar of the JSON trees in tapes and in the model cache.

A tree is a JSON list whose first element names its kind:

- ``["s", name]``: a symbol (a tape's input or earlier temporary, a model symbol);
- a number: ``["n", float]`` in tapes; ``["i", int]``, ``["q", p, q]`` (the rational
  p/q, q > 0), ``["f", float]`` and ``["pi"]`` in exact (symbolic) entries;
- ``["+", x, ...]`` and ``["*", x, ...]``: sum and product of one or more trees;
- ``["^", x, k]``: a power, k an integer literal (|k| <= 64) in tapes, a tree in exact
  entries;
- ``["sin", x]``, ``["cos", x]``.

Two forms use the grammar: :data:`TAPE` (the compiled programs, :mod:`scrpe_ros.evaluation.tape`)
and :data:`EXACT` (symbolic models in the cache, :mod:`scrpe_ros.symbolic.cached_models`).
:func:`check_tree` accepts exactly these nodes over a given set of names and nothing
else (no unknown kind, no name it was not given, no string where a number belongs), so
a tree from a file can be trusted before anything is built from it.
"""

from dataclasses import dataclass
import math

#: Kinds every form has: symbols, sums, products, powers, sin and cos.
OPERATORS = frozenset(('+', '*'))
FUNCTIONS = frozenset(('sin', 'cos'))
#: The largest integer an exact entry may hold.
MAX_INT = 10 ** 30


class TreeError(ValueError):
    """A tree that is not of the grammar (the message names the node)."""


@dataclass(frozen=True)
class TreeForm:
    """Which numbers a form writes, how it writes exponents, how deep it may nest."""

    numbers: frozenset
    tree_exponent: bool
    max_depth: int


TAPE = TreeForm(numbers=frozenset(('n',)), tree_exponent=False, max_depth=200)
EXACT = TreeForm(numbers=frozenset(('i', 'q', 'f', 'pi')), tree_exponent=True,
                 max_depth=400)


def _bad(what: str, tree) -> TreeError:
    return TreeError(f'{what} {str(tree)[:40]!r}')


def _float(value) -> bool:
    return (not isinstance(value, bool) and isinstance(value, (int, float))
            and math.isfinite(value))


def _int(value, limit: int) -> bool:
    return not isinstance(value, bool) and isinstance(value, int) and abs(value) <= limit


def _check_number(kind: str, args: list, tree) -> None:
    if kind in ('n', 'f'):
        ok = len(args) == 1 and _float(args[0])
    elif kind == 'i':
        ok = len(args) == 1 and _int(args[0], MAX_INT)
    elif kind == 'q':
        ok = len(args) == 2 and _int(args[0], MAX_INT) and _int(args[1], MAX_INT) \
            and args[1] > 0
    else:
        ok = not args
    if not ok:
        raise _bad('bad number in', tree)


def check_tree(tree, names, form: TreeForm, depth: int = 0) -> None:
    """Check one tree of ``form`` over the symbol ``names``; raise TreeError if bad."""
    if depth > form.max_depth:
        raise TreeError('expression nested too deeply')
    if not isinstance(tree, list) or not tree or not isinstance(tree[0], str):
        raise _bad('bad node', tree)
    kind, args = tree[0], tree[1:]
    if kind == 's':
        if len(args) != 1 or not isinstance(args[0], str) or args[0] not in names:
            raise _bad('unknown name in', tree)
    elif kind in form.numbers:
        _check_number(kind, args, tree)
    elif kind == '^':
        if len(args) != 2:
            raise _bad('bad power', tree)
        if form.tree_exponent:
            check_tree(args[1], names, form, depth + 1)
        elif not _int(args[1], 64):
            raise _bad('bad power', tree)
        check_tree(args[0], names, form, depth + 1)
    elif kind in OPERATORS or kind in FUNCTIONS:
        if not args or (kind in FUNCTIONS and len(args) != 1):
            raise _bad(f'{kind} with {len(args)} arguments in', tree)
        for arg in args:
            check_tree(arg, names, form, depth + 1)
    else:
        raise _bad('bad node', tree)


def tree_names(tree, out: set) -> set:
    """Add the names a (checked) tree refers to to ``out``; return ``out``."""
    kind = tree[0]
    if kind == 's':
        out.add(tree[1])
    elif kind in OPERATORS or kind in FUNCTIONS:
        for arg in tree[1:]:
            tree_names(arg, out)
    elif kind == '^':
        tree_names(tree[1], out)
        if isinstance(tree[2], list):
            tree_names(tree[2], out)
    return out

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Symbolic models in the model cache: exact JSON trees, whitelisted on loading.

The entry layout, checksum and atomic writing are :mod:`scrpe_ros.evaluation.cache`'s; this module
turns an :class:`~scrpe_ros.symbolic.model.ErrorModel` into plain trees and back, and
self-checks every stored matrix against the exact kinematics.
"""

import math
from typing import Dict

import numpy as np
import sympy as sp

from .model import ErrorModel, frame_error_symbols, robot_frames, robot_symbols
from ..evaluation.cache import CacheError, check_against_exact, self_check_compare, \
    SELF_CHECK_FIRST, self_check_rng, self_check_sample, SELF_CHECK_SCALE, SELF_CHECK_SECOND
from ..evaluation.trees import check_tree, EXACT, TreeError
from ..model.description import RobotDescription
from ..model.error_layout import ErrorValues
from ..model.kinematics import dh_parameters, link_transforms


def tree_from_sympy(expr) -> list:
    """Turn a SymPy expression into an exact-form tree (:mod:`scrpe_ros.evaluation.trees`)."""
    if expr.is_Symbol:
        return ['s', expr.name]
    if expr.is_Integer:
        return ['i', int(expr)]
    if expr.is_Rational:
        return ['q', int(expr.p), int(expr.q)]
    if expr.is_Float:
        if expr._prec != 53:
            raise CacheError('only double-precision Floats can be cached')
        return ['f', float(expr)]
    if expr is sp.pi:
        return ['pi']
    if expr.is_Add or expr.is_Mul:
        return ['+' if expr.is_Add else '*'] + [tree_from_sympy(a) for a in expr.args]
    if expr.is_Pow:
        return ['^', tree_from_sympy(expr.base), tree_from_sympy(expr.exp)]
    if isinstance(expr, (sp.sin, sp.cos)):
        return [type(expr).__name__, tree_from_sympy(expr.args[0])]
    raise CacheError(f'cannot cache {type(expr).__name__}')


def sympy_from_tree(tree, symbols: Dict[str, object]):
    """
    Rebuild a SymPy expression from a tree, accepting only whitelisted nodes.

    The exact form of :mod:`scrpe_ros.evaluation.trees` over the symbols of this robot's model:
    anything else (an unknown kind, an unknown name such as ``__import__``, a string
    where a number belongs) is rejected with a CacheError before anything is built; no
    string is ever parsed as an expression.
    """
    try:
        check_tree(tree, symbols, EXACT)
    except TreeError as exc:
        raise CacheError(str(exc)) from None
    return _build(tree, symbols)


def _build(tree, symbols: Dict[str, object]):
    """Build the SymPy expression of a checked tree."""
    kind, args = tree[0], tree[1:]
    if kind == 's':
        return symbols[args[0]]
    if kind == 'i':
        return sp.Integer(args[0])
    if kind == 'q':
        return sp.Rational(args[0], args[1])
    if kind == 'f':
        return sp.Float(float(args[0]))
    if kind == 'pi':
        return sp.pi
    children = [_build(a, symbols) for a in args]
    if kind == '+':
        return sp.Add(*children)
    if kind == '*':
        return sp.Mul(*children)
    if kind == '^':
        return sp.Pow(*children)
    return (sp.sin if kind == 'sin' else sp.cos)(children[0])


def evaluate_tree(tree, values: Dict[str, float]) -> float:
    """Evaluate a validated tree at numeric symbol ``values`` (the self-check)."""
    kind = tree[0]
    if kind == 's':
        return values[tree[1]]
    if kind in ('i', 'f'):
        return float(tree[1])
    if kind == 'q':
        return tree[1] / tree[2]
    if kind == 'pi':
        return math.pi
    if kind == '+':
        return math.fsum(evaluate_tree(a, values) for a in tree[1:])
    if kind == '*':
        out = 1.0
        for a in tree[1:]:
            out *= evaluate_tree(a, values)
        return out
    if kind == '^':
        return evaluate_tree(tree[1], values) ** evaluate_tree(tree[2], values)
    return (math.sin if kind == 'sin' else math.cos)(evaluate_tree(tree[1], values))


_MATRICES = ('A', 'T0N', 'dT1', 'dT2', 'delta_A')


def _matrix_trees(M) -> list:
    return [tree_from_sympy(M[r, c]) for r in range(4) for c in range(4)]


def symbolic_payload(model) -> dict:
    """Store the matrices of an ErrorModel as exact trees (16 per 4x4, row-major)."""
    return {'A': [_matrix_trees(A) for A in model.A],
            'T0N': _matrix_trees(model.T0N), 'dT1': _matrix_trees(model.dT1),
            'dT2': None if model.dT2 is None else _matrix_trees(model.dT2),
            'delta_A': [[_matrix_trees(first), _matrix_trees(second)]
                        for first, second in model.delta_A]}


def _numeric(trees, values) -> np.ndarray:
    return np.array([evaluate_tree(t, values) for t in trees]).reshape(4, 4)


def _check_symbolic(robot: RobotDescription, order: int, payload: dict, joint_symbols,
                    error_symbols, lengths, rng=None, frame_errors=()) -> None:
    """Numeric self-check of every stored matrix against exact kinematics."""
    rng = rng or self_check_rng()
    base = {s.name: v for s, v in lengths.items()}
    flat = [s.name for row in error_symbols for s in row] + [s.name for s in frame_errors]

    def values(q, errors):
        out = dict(base)
        for joint, symbol, value in zip(robot.joints, joint_symbols, q):
            out[symbol.name] = value + (joint.theta if joint.revolute else joint.d)
        out.update(zip(flat, np.asarray(errors, dtype=float).ravel().tolist()))
        return out

    def parts(q, errors):
        v = values(q, errors)
        second = _numeric(payload['dT2'], v) if order == 2 else np.zeros((4, 4))
        return _numeric(payload['T0N'], v), _numeric(payload['dT1'], v), second

    check_against_exact(robot, order, parts, rng, samples=2, frames=bool(frame_errors))
    q, direction, size = self_check_sample(robot, rng, bool(frame_errors))
    direction = ErrorValues.of(robot.layout, direction).links
    s = SELF_CHECK_SCALE
    params = dh_parameters(robot, q)
    v = values(q, s * direction)
    for i in range(robot.dof):
        A = link_transforms(*params[i])
        self_check_compare(f'A{i + 1}', _numeric(payload['A'][i], v), A, 1e-9 * size)
        plus = link_transforms(*(params[i] + s * direction[i]))
        minus = link_transforms(*(params[i] - s * direction[i]))
        inverse = np.linalg.inv(A)
        first, second = (_numeric(t, v) for t in payload['delta_A'][i])
        self_check_compare(f'deltaA{i + 1}(1)', first, inverse @ (plus - minus) / 2,
                           SELF_CHECK_FIRST * s * size)
        self_check_compare(f'deltaA{i + 1}(2)', second, inverse @ ((plus + minus) / 2 - A),
                           SELF_CHECK_SECOND * (s * size) ** 2)


def symbolic_from_payload(robot: RobotDescription, order: int, simplify: str,
                          payload: dict, rng=None):
    """Parse (whitelist), self-check and rebuild the ErrorModel of a symbolic entry."""
    if not isinstance(payload, dict) or set(payload) != set(_MATRICES):
        raise CacheError('bad symbolic entry')
    joint_symbols, error_symbols, _, lengths = robot_symbols(robot)
    frame_errors = ()
    if robot.has_frames:
        lengths.update(robot_frames(robot)[2])
        frame_errors = frame_error_symbols()
    symbols = {s.name: s for s in joint_symbols}
    symbols.update({s.name: s for row in error_symbols for s in row})
    symbols.update({s.name: s for s in frame_errors})
    symbols.update({s.name: s for s in lengths})
    n = robot.dof

    def matrix_list(trees, count):
        if not isinstance(trees, list) or len(trees) != count:
            raise CacheError('bad symbolic entry')
        return trees

    for name in ('T0N', 'dT1') + (('dT2',) if order == 2 else ()):
        matrix_list(payload[name], 16)
    if order == 1 and payload['dT2'] is not None:
        raise CacheError('bad symbolic entry')
    for trees in matrix_list(payload['A'], n):
        matrix_list(trees, 16)
    for pair in matrix_list(payload['delta_A'], n):
        for trees in matrix_list(pair, 2):
            matrix_list(trees, 16)

    def matrix(trees):
        return sp.Matrix(4, 4, [sympy_from_tree(t, symbols) for t in trees])

    # Whitelist first (nothing is evaluated before every node has been checked).
    A = [matrix(trees) for trees in payload['A']]
    T0N, dT1 = matrix(payload['T0N']), matrix(payload['dT1'])
    dT2 = matrix(payload['dT2']) if order == 2 else None
    delta_A = [(matrix(first), matrix(second)) for first, second in payload['delta_A']]
    _check_symbolic(robot, order, payload, joint_symbols, error_symbols, lengths, rng,
                    frame_errors)
    return ErrorModel(robot=robot, order=order, simplify=simplify,
                      joint_symbols=joint_symbols, error_symbols=error_symbols,
                      length_values=lengths, A=A, T0N=T0N, dT1=dT1, dT2=dT2,
                      delta_A=delta_A, frame_error_symbols=frame_errors)

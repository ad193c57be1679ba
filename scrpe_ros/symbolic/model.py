# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The symbolic pose-error model (Vira, Gill & Tunstel 1990, Eqs. 4-16).

Builders here are pure functions from a :class:`RobotDescription` to SymPy objects;
nothing here prints, reads files or imports rclpy.

Symbols
-------
``theta{i}`` / ``d{i}``
    The DH joint variable of joint i (revolute: the angle, prismatic: the offset),
    *including* the file's offset, so ``theta_i = q_i + theta_offset_i``.
``a{i}``, ``d{i}``
    Non-zero constant lengths stay symbols; zero lengths vanish.
``Dtheta{i} Dd{i} Da{i} Dalpha{i} Dbeta{i}``
    The five small error parameters of link i.
``base_x base_y base_z``, ``tool_x tool_y tool_z``
    The non-zero translations of the base and tool transforms (their rotations are
    numbers, exact for multiples of 15 deg).
``Dbase_x Dbase_y Dbase_z Dbase_rx Dbase_ry Dbase_rz``, ``Dtool_x ... Dtool_rz``
    The small displacement of the base and of the tool, each in its own frame:
    base . D(e) with D = Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx) (:mod:`scrpe_ros.model.description`).
    The printed model has them when the robot file has a ``base:`` or a ``tool:``;
    the compiled model (:mod:`scrpe_ros.symbolic.motion`) always has them.

Structure
---------
Each link contributes a differential transform deltaA_i = A_i^-1 dA_i (Eq. 10), split
into first- and second-order parts (Eqs. 11, 12) taken at the link's nominal
parameters (so a non-zero nominal beta is right too). deltaA_i depends on a_i, alpha_i
and beta_i only, never on theta_i or d_i. The per-link terms of Eqs. 15-16,
premultiplied by 0T_N (Eq. 14), need no inverse:

    dT(1) = sum_i 0T_i deltaA_i(1) iT_N
    dT(2) = sum_i 0T_i deltaA_i(2) iT_N + sum_{i<j} 0T_i deltaA_i(1) iT_j deltaA_j(1) jT_N

so every term is a product of partial chains iT_j (Eq. 3), each short and, at the
default level, in compound-angle form. With a base B and a tool E the chain is
B A_1 ... A_N E, and the base and the tool are two more members of it, each with its
differential transform deltaB = D(e_base) - I, deltaE = D(e_tool) - I to second
order (:func:`frame_differentials`). :func:`scrpe_ros.symbolic.motion.derive_motion_outputs`
gives the same model in differential-motion form for the compiled evaluation.

Speed: at the default 'fast' level the products are formed and expanded in SymEngine
as polynomials in c_i = cos(theta_i), s_i = sin(theta_i), and the terms are then
combined pairwise by the sum formulas into compound angles (:func:`concise_entries`,
what SymPy's TR10i does, on a polynomial representation) before they become SymPy
expressions; 'none' and 'full' stay in SymPy throughout.
"""

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import sympy as sp
from sympy.simplify.fu import TR10i

from . import links
from .links import delta_transforms, error_sums, partial_products, symengine_chain
from .options import DEFAULT_SIMPLIFY, SIMPLIFY_LEVELS
from .trig import concise_entries
from ..model.description import RobotDescription

#: The paper's names of the entries of dT = [dn do da dp] (rows x, y, z).
ENTRY_NAMES = tuple(f'{col}_{row}' for col in ('dn', 'do', 'da', 'dp') for row in 'xyz')


def exact_angle(value: float) -> sp.Expr:
    """Return a nominal angle in radians as SymPy: exact for multiples of 15 deg."""
    return links.exact_angle(value, sp)


def link_transform(theta, d, a, alpha, beta) -> sp.Matrix:
    """A_i = Rot(z,theta) Trans(0,0,d) Trans(a,0,0) Rot(x,alpha) Rot(y,beta) (Eq. 4)."""
    return links.link_transform(theta, d, a, alpha, beta, lib=sp)


def robot_symbols(robot: RobotDescription):
    """(joint symbols, error symbols, per-joint nominal values, length values), SymPy."""
    return links.robot_symbols(robot, lib=sp)


def differential_transforms(a, alpha, beta, errors: Sequence[sp.Symbol]
                            ) -> Tuple[sp.Matrix, sp.Matrix]:
    """:func:`delta_transforms` as SymPy matrices, in the caller's symbols."""
    symbols = set().union(*(sp.sympify(x).free_symbols for x in (a, alpha, beta)))
    symbols |= set(errors)
    # SymEngine drops assumptions: give the caller's symbols back.
    real = {sp.Symbol(s.name): s for s in symbols if s != sp.Symbol(s.name)}
    return tuple(sp.Matrix(4, 4, [sp.sympify(x).xreplace(real) for x in M])
                 for M in delta_transforms(a, alpha, beta, errors))


def frame_transform(x, y, z, roll, pitch, yaw) -> sp.Matrix:
    """Trans(x, y, z) Rz(yaw) Ry(pitch) Rx(roll), the robot file's base/tool form."""
    return links.frame_transform(x, y, z, roll, pitch, yaw, lib=sp)


def frame_error_symbols() -> Tuple[sp.Symbol, ...]:
    """Dbase_x ... Dbase_rz, Dtool_x ... Dtool_rz: the 12 frame errors, in vector order."""
    return links.frame_error_symbols(sp)


def frame_differentials(errors: Sequence[sp.Symbol]) -> Tuple[sp.Matrix, sp.Matrix]:
    """
    First- and second-order parts of D(e) - I for one frame's six errors, SymPy.

    :func:`scrpe_ros.symbolic.links.frame_deltas` in the caller's symbols.
    """
    named = {sp.Symbol(e.name): e for e in errors}
    return tuple(sp.Matrix(4, 4, [sp.sympify(x).xreplace(named) for x in M])
                 for M in links.frame_deltas(errors))


def robot_frames(robot: RobotDescription):
    """
    Return the base and tool of ``robot`` as SymPy 4x4s (identity where there is none).

    Non-zero translations are the symbols base_x ... tool_z (SI values returned in
    ``lengths``); rotations are numbers, exact for multiples of 15 deg. Returns
    (base, tool, lengths).
    """
    lengths: Dict[sp.Symbol, float] = {}
    matrices = []
    for key, frame in (('base', robot.base), ('tool', robot.tool)):
        if frame is None:
            matrices.append(sp.eye(4))
            continue
        xyz = []
        for axis, value in zip('xyz', frame.xyz):
            if value == 0:
                xyz.append(sp.Integer(0))
                continue
            symbol = sp.Symbol(f'{key}_{axis}', real=True)
            lengths[symbol] = value
            xyz.append(symbol)
        matrices.append(frame_transform(*xyz, *(exact_angle(a) for a in frame.rpy)))
    if any(x.has(sp.Float) for M in matrices for x in M):
        # Some angle is not exact: sqrt(3)/2 next to 0.819 prints better as 0.866.
        matrices = [M.applyfunc(lambda x: x.evalf() if x.is_number and not
                                x.is_Rational else x) for M in matrices]
    return matrices[0], matrices[1], lengths


def _concise_trig(expr: sp.Expr) -> sp.Expr:
    """Cheap compound-angle form: c1*c2 - s1*s2 -> cos(theta1 + theta2)."""
    expr = sp.expand(expr)
    if not expr.has(sp.sin, sp.cos):
        return expr
    return TR10i(expr)


def _group_by_monomial(expr: sp.Expr, errors: Sequence[sp.Symbol]):
    """Split an expanded expression into {error monomial: coefficient}."""
    groups: Dict[sp.Expr, List[sp.Expr]] = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        coeff, monomial = term.as_independent(*errors, as_Add=False)
        groups.setdefault(monomial, []).append(coeff)
    return {mono: sp.Add(*parts) for mono, parts in groups.items()}


def simplify_entry(expr: sp.Expr, errors: Sequence[sp.Symbol], level: str) -> sp.Expr:
    """Simplify one dT entry at ``level`` (see SIMPLIFY_LEVELS)."""
    if level == 'none':
        return expr
    groups = _group_by_monomial(expr, errors)
    simplify = _concise_trig if level == 'fast' else sp.trigsimp
    out = []
    for monomial, coeff in groups.items():
        coeff = simplify(coeff)
        if coeff != 0:
            out.append(coeff * monomial)
    return sp.Add(*out)


def _derive_fast(order, joint_symbols, error_symbols, nominal, deltas, lengths,
                 frames=None, frame_errors=()):
    """0T_N, dT(1), dT(2) at the 'fast' level: SymEngine products, then combined."""
    matrices, _ = symengine_chain(order, joint_symbols, nominal, deltas, frames)
    flat = [s for row in error_symbols for s in row] + list(frame_errors)
    symbols = list(joint_symbols) + list(lengths)
    out = [sp.Matrix(4, 4, concise_entries(list(M), joint_symbols, flat, symbols))
           for M in matrices]
    return out[0], out[1], out[2] if order == 2 else None


@dataclass
class ErrorModel:
    """
    The derived symbolic model of one robot (see the module docstring).

    Matrices are 4x4 SymPy matrices; ``dT`` is dT(1) (+ dT(2) for order 2), the
    change of 0T_N in base coordinates, columns [dn do da dp]. With frames (the robot
    file has a base or a tool) ``T0N`` is base . A_1 ... A_N . tool and dT includes
    the frame errors ``frame_error_symbols`` (else that tuple is empty).
    """

    robot: RobotDescription
    order: int
    simplify: str
    joint_symbols: Tuple[sp.Symbol, ...]
    error_symbols: Tuple[Tuple[sp.Symbol, ...], ...]
    length_values: Dict[sp.Symbol, float]
    A: List[sp.Matrix]
    T0N: sp.Matrix
    dT1: sp.Matrix
    dT2: Optional[sp.Matrix] = None
    delta_A: List[Tuple[sp.Matrix, sp.Matrix]] = field(default_factory=list, repr=False)
    frame_error_symbols: Tuple[sp.Symbol, ...] = ()

    @property
    def dT(self) -> sp.Matrix:
        return self.dT1 if self.dT2 is None else self.dT1 + self.dT2

    @property
    def flat_errors(self) -> Tuple[sp.Symbol, ...]:
        """Return the error symbols in error-vector order: links, then base and tool (if any)."""
        return tuple(s for row in self.error_symbols for s in row) + self.frame_error_symbols

    def iTN(self, i: int) -> sp.Matrix:
        """iT_N = A_{i+1} ... A_N (Eq. 3), i = 0..N (NT_N = I)."""
        out = sp.eye(4)
        for A in reversed(self.A[i:]):
            out = (A * out).applyfunc(_concise_trig)
        return out

    def numeric_subs(self, scale: float = 1.0) -> Dict[sp.Symbol, sp.Float]:
        """Length symbol -> value, in SI divided by ``scale`` (metres per unit)."""
        return {s: sp.Float(v / scale, 15) for s, v in self.length_values.items()}


def derive_error_model(robot: RobotDescription, order: int = 2,
                       simplify: str = DEFAULT_SIMPLIFY) -> ErrorModel:
    """
    Derive A_i, 0T_N and dT of ``robot`` to first or second order (Eqs. 4-16).

    With a base or a tool in the robot file, the chain is base . A_1 ... A_N . tool
    and the 12 frame errors are in the model (see the module docstring).
    """
    if order not in (1, 2):
        raise ValueError(f'order must be 1 or 2, got {order!r}')
    if simplify not in SIMPLIFY_LEVELS:
        raise ValueError(f'simplify must be one of {", ".join(SIMPLIFY_LEVELS)}, '
                         f'got {simplify!r}')
    joint_symbols, error_symbols, nominal, lengths = robot_symbols(robot)
    A = [link_transform(*m) for m in nominal]
    deltas = [differential_transforms(m[2], m[3], m[4], errs)
              for m, errs in zip(nominal, error_symbols)]
    frame_errors: Tuple[sp.Symbol, ...] = ()
    frames = None
    if robot.has_frames:
        base, tool, frame_lengths = robot_frames(robot)
        lengths.update(frame_lengths)
        frame_errors = frame_error_symbols()
        frames = ((base, frame_differentials(frame_errors[:6])),
                  (tool, frame_differentials(frame_errors[6:])))
    common = {'robot': robot, 'order': order, 'simplify': simplify,
              'joint_symbols': joint_symbols, 'error_symbols': error_symbols,
              'length_values': lengths, 'A': A, 'delta_A': deltas,
              'frame_error_symbols': frame_errors}
    if simplify == 'fast':
        T0N, dT1, dT2 = _derive_fast(order, joint_symbols, error_symbols, nominal, deltas,
                                     lengths, frames, frame_errors)
        return ErrorModel(T0N=T0N, dT1=dT1, dT2=dT2, **common)
    chain, chain_deltas = list(A), list(deltas)
    if frames is not None:
        chain = [frames[0][0]] + chain + [frames[1][0]]
        chain_deltas = [frames[0][1]] + chain_deltas + [frames[1][1]]
    # iT_j kept in compound-angle form as the products grow.
    between = partial_products(chain, sp.eye(4), lambda T: T.applyfunc(_concise_trig))
    T0N = between[0][len(chain)]
    flat = [s for row in error_symbols for s in row] + list(frame_errors)

    def entry(e):
        return simplify_entry(e, flat, simplify)

    dT1, dT2 = error_sums(order, lambda i, j: between[i][j], chain_deltas,
                          lambda: sp.zeros(4))
    dT1 = dT1.applyfunc(entry)
    if dT2 is not None:
        dT2 = dT2.applyfunc(entry)
    return ErrorModel(T0N=T0N, dT1=dT1, dT2=dT2, **common)

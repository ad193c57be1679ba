# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The robot's links as SymEngine expressions: the builders under every symbolic form.

Link transforms (Eq. 4), the per-link differential transforms deltaA_i (Eqs. 8-12),
the symbols of a robot and the chain of partial products iT_j (Eqs. 2-3, 15-16).
SymEngine by default; the builders that take ``lib`` make SymPy objects with
``lib=sympy`` (:mod:`scrpe_ros.symbolic.model` does). Nothing here imports SymPy, so
the expanded and nested text forms (:mod:`scrpe_ros.symbolic.expanded`) start quickly.
"""

import functools
import math
from typing import Dict

import symengine as se

from ..model.description import RobotDescription
from ..model.error_layout import ERROR_KEYS, FRAME_ERROR_NAMES

ERROR_PREFIXES = tuple('D' + k for k in ERROR_KEYS)


def exact_angle(value: float, lib=se):
    """
    Return a nominal angle in radians: exact for multiples of 15 deg.

    ``lib`` is :mod:`symengine` (the default) or :mod:`sympy`, for every builder here
    that takes it.
    """
    steps = value / (math.pi / 12)
    if abs(steps - round(steps)) < 1e-9:
        return lib.pi * lib.Rational(int(round(steps)), 12)
    return lib.Float(value)


def link_transform(theta, d, a, alpha, beta, lib=se):
    """A_i = Rot(z,theta) Trans(0,0,d) Trans(a,0,0) Rot(x,alpha) Rot(y,beta) (Eq. 4)."""
    ct, st = lib.cos(theta), lib.sin(theta)
    ca, sa = lib.cos(alpha), lib.sin(alpha)
    cb, sb = lib.cos(beta), lib.sin(beta)
    return lib.Matrix([
        [ct * cb - st * sa * sb, -st * ca, ct * sb + st * sa * cb, a * ct],
        [st * cb + ct * sa * sb, ct * ca, st * sb - ct * sa * cb, a * st],
        [-ca * sb, sa, ca * cb, d],
        [0, 0, 0, 1]])


@functools.lru_cache(maxsize=None)
def _generic_deltas():
    """deltaA(1), deltaA(2) at symbolic (a, alpha, beta) and errors E0..E4 (SymEngine)."""
    m = se.symbols('theta_ d_ a_ alpha_ beta_')
    errs = se.symbols('E0_ E1_ E2_ E3_ E4_')
    A = link_transform(*m, lib=se)
    at_zero = {m[0]: 0, m[1]: 0}
    ca, sa, cb, sb = se.cos(m[3]), se.sin(m[3]), se.cos(m[4]), se.sin(m[4])
    # Rigid inverse of A(0, 0, a, alpha, beta): [[R^T, -R^T p], [0, 1]], p = (a, 0, 0).
    R = se.DenseMatrix([[cb, 0, sb], [sa * sb, ca, -sa * cb], [-ca * sb, sa, ca * cb]])
    A_inv = se.eye(4)
    for r in range(3):
        for c in range(3):
            A_inv[r, c] = R[c, r]
        A_inv[r, 3] = -R[0, r] * m[2]
    first = se.zeros(4, 4)
    second = se.zeros(4, 4)
    for k in range(5):
        dk = A.diff(m[k])
        first += dk.subs(at_zero) * errs[k]
        for h in range(5):
            second += dk.diff(m[h]).subs(at_zero) * (errs[k] * errs[h] / 2)
    return m[2:], errs, (A_inv * first).expand(), (A_inv * second).expand()


def delta_transforms(a, alpha, beta, errors):
    """
    deltaA(1), deltaA(2) of one link at nominal (a, alpha, beta), SymEngine (Eqs. 8-12).

    ``errors`` are the link's (Dtheta, Dd, Da, Dalpha, Dbeta). theta and d are set to
    zero: deltaA does not depend on them. (Derived once for symbolic parameters, then
    substituted.)
    """
    parameters, errs, first, second = _generic_deltas()
    values = dict(zip(parameters, (se.sympify(x) for x in (a, alpha, beta))))
    values.update(zip(errs, (se.sympify(e) for e in errors)))
    return first.subs(values).expand(), second.subs(values).expand()


def frame_error_symbols(lib=se) -> tuple:
    """Dbase_x ... Dbase_rz, Dtool_x ... Dtool_rz: the 12 frame errors, in vector order."""
    return tuple(lib.Symbol('D' + name) for name in FRAME_ERROR_NAMES)


def frame_transform(x, y, z, roll, pitch, yaw, lib=se):
    """Trans(x, y, z) Rz(yaw) Ry(pitch) Rx(roll), the robot file's base/tool form."""
    def rotation(axis, angle):
        c, s_ = lib.cos(angle), lib.sin(angle)
        return {'x': lib.Matrix([[1, 0, 0], [0, c, -s_], [0, s_, c]]),
                'y': lib.Matrix([[c, 0, s_], [0, 1, 0], [-s_, 0, c]]),
                'z': lib.Matrix([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])}[axis]

    R = rotation('z', yaw) * rotation('y', pitch) * rotation('x', roll)
    return lib.Matrix([[R[r, 0], R[r, 1], R[r, 2], (x, y, z)[r]] for r in range(3)]
                      + [[0, 0, 0, 1]])


@functools.lru_cache(maxsize=None)
def _generic_frame_deltas():
    """D(e) - I to first and second order at e = 0, for symbols E0_ .. E5_ (SymEngine)."""
    errors = se.symbols('E0_ E1_ E2_ E3_ E4_ E5_')
    D = frame_transform(*errors)
    zero = dict.fromkeys(errors, 0)
    first = se.zeros(4, 4)
    second = se.zeros(4, 4)
    for ek in errors:
        dk = D.diff(ek)
        first += dk.subs(zero) * ek
        for eh in errors:
            second += dk.diff(eh).subs(zero) * (ek * eh / 2)
    return errors, first.expand(), second.expand()


def frame_deltas(errors):
    """
    First- and second-order parts of D(e) - I for one frame's six errors (SymEngine).

    D(x, y, z, rx, ry, rz) = Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx), expanded at e = 0:
    the frame's counterpart of deltaA(1), deltaA(2) (Eqs. 10-12).
    """
    generic, first, second = _generic_frame_deltas()
    values = dict(zip(generic, (se.sympify(e) for e in errors)))
    return first.subs(values), second.subs(values)


def robot_symbols(robot: RobotDescription, lib=se):
    """(joint symbols, error symbols, per-joint nominal values, length values)."""
    def real(name):
        return se.Symbol(name) if lib is se else lib.Symbol(name, real=True)

    joint_symbols = []
    error_symbols = []
    nominal = []
    lengths: Dict[object, float] = {}
    for i, joint in enumerate(robot.joints, start=1):
        error_symbols.append(tuple(lib.Symbol(f'{p}{i}') for p in ERROR_PREFIXES))

        def length(value, name):
            if value == 0:
                return lib.Integer(0)
            symbol = real(name)
            lengths[symbol] = value
            return symbol

        a = length(joint.a, f'a{i}')
        if joint.revolute:
            q = real(f'theta{i}')
            theta, d = q, length(joint.d, f'd{i}')
        else:
            q = real(f'd{i}')
            theta, d = exact_angle(joint.theta, lib), q
        joint_symbols.append(q)
        nominal.append((theta, d, a, exact_angle(joint.alpha, lib),
                        exact_angle(joint.beta, lib)))
    return tuple(joint_symbols), tuple(error_symbols), nominal, lengths


def raw_links(joint_symbols, nominal) -> list:
    """
    Return the A_i as SymEngine matrices in the symbols ``_c{i}``, ``_s{i}`` (i from 0).

    ``_c{i}``, ``_s{i}`` stand for the cosine and sine of joint i's variable (revolute
    joints; a prismatic joint's fixed angle stays a number).
    """
    raw_A = []
    t = se.Symbol('_t')
    for i, m in enumerate(nominal):
        theta = m[0]
        if theta in joint_symbols:
            ct, st = se.Symbol(f'_c{i}'), se.Symbol(f'_s{i}')
        else:
            ct, st = se.cos(se.sympify(theta)), se.sin(se.sympify(theta))
        raw = link_transform(t, *(se.sympify(x) for x in m[1:]), lib=se)
        raw_A.append(raw.subs({se.cos(t): ct, se.sin(t): st}))
    return raw_A


def symengine_chain(order: int, joint_symbols, nominal, deltas, frames=None):
    """
    Build 0T_N, dT(1) and dT(2) (Eqs. 2, 15, 16) as SymEngine matrices.

    The per-link terms 0T_i deltaA_i iT_N and 0T_i deltaA_i iT_j deltaA_j jT_N are
    summed, with the cosine and sine of joint i's variable as the symbols ``_c{i}`` and
    ``_s{i}`` (i from 0), the partial chains iT_j multiplied out (what the 'fast' level
    combines into compound angles). ``frames``, if given, is ((B, deltaB), (E, deltaE)):
    the base and the tool, two more members of the chain with their own differential
    transforms. ``nominal``, ``deltas`` and ``frames`` may be SymPy or SymEngine.
    Returns ([0T_N, dT(1), dT(2) if order 2], iT_j as ``between[i][j]``).
    """
    raw_A = raw_links(joint_symbols, nominal)
    deltas = list(deltas)
    if frames is not None:
        (base, base_delta), (tool, tool_delta) = frames
        raw_A = [se.DenseMatrix(base.tolist())] + raw_A + [se.DenseMatrix(tool.tolist())]
        deltas = [base_delta] + deltas + [tool_delta]
    D = [tuple(se.DenseMatrix(x.tolist()) for x in pair) for pair in deltas]
    between = partial_products(raw_A, se.eye(4), lambda T: T.expand())
    dT1, dT2 = error_sums(order, lambda i, j: between[i][j], D, lambda: se.zeros(4, 4))
    matrices = [between[0][len(raw_A)], dT1] + ([dT2] if order == 2 else [])
    return matrices, between


def partial_products(chain, eye, tidy) -> list:
    """
    Return ``between`` with ``between[i][j]`` = iT_j = A_{i+1} ... A_j (Eq. 3).

    ``chain`` is A_1 ... A_n (with the base first and the tool last, when the robot has
    them), ``eye`` the 4x4 identity of the matrices' library and ``tidy`` what is done
    to each product as it grows (expanded, or combined into compound angles).
    """
    n = len(chain)
    between = [[None] * (n + 1) for _ in range(n + 1)]
    for i in range(n + 1):
        T = eye
        between[i][i] = T
        for j in range(i + 1, n + 1):
            T = tidy(T * chain[j - 1])
            between[i][j] = T
    return between


def error_sums(order: int, between, deltas, zeros):
    """
    Return dT(1) and dT(2) (None at order 1): Eqs. 15-16 premultiplied by 0T_N.

    0T_N (iT_N)^-1 deltaA_i iT_N = 0T_i deltaA_i iT_N, so dT(1) sums the terms
    0T_i deltaA(1)_i iT_N and dT(2) the terms 0T_i deltaA(2)_i iT_N and
    0T_i deltaA(1)_i iT_j deltaA(1)_j jT_N (i < j). ``between(i, j)`` is iT_j (from
    :func:`partial_products`, or made as needed), ``deltas[i - 1]`` = (deltaA(1)_i,
    deltaA(2)_i), in whichever library ``zeros()`` makes its 4x4 zero matrix: the one
    home of the sums for the SymEngine chain (the default level), the expanded and
    nested text (:mod:`scrpe_ros.symbolic.expanded`) and SymPy (levels none and full).
    """
    n = len(deltas)
    dT1 = zeros()
    for i in range(1, n + 1):
        dT1 += between(0, i) * deltas[i - 1][0] * between(i, n)
    if order != 2:
        return dT1, None
    dT2 = zeros()
    for i in range(1, n + 1):
        left = between(0, i) * deltas[i - 1][0]
        dT2 += between(0, i) * deltas[i - 1][1] * between(i, n)
        for j in range(i + 1, n + 1):
            dT2 += left * between(i, j) * deltas[j - 1][0] * between(j, n)
    return dT1, dT2

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The model in differential-motion (adjoint) form: what the compiled model is built from.

Derived symbolically (SymEngine) from the per-link deltaA_i of
:func:`scrpe_ros.symbolic.model.differential_transforms` (Eqs. 10-12); the tests check
that it equals :func:`scrpe_ros.symbolic.model.derive_error_model`.
"""

import symengine as se

from .links import delta_transforms, frame_deltas, frame_error_symbols, frame_transform, \
    link_transform, robot_symbols
from ..model.description import RobotDescription


def _vee(M) -> list:
    """Twist (omega, v) of a 4x4 [[hat(omega), v], [0, 0]]."""
    return [M[2, 1], M[0, 2], M[1, 0], M[0, 3], M[1, 3], M[2, 3]]


def _cross(x, y) -> list:
    return [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2],
            x[0] * y[1] - x[1] * y[0]]


def _rotate(M, x) -> list:
    return [sum((M[r, c] * x[c] for c in range(3)), se.Integer(0)) for r in range(3)]


def link_twists(a, alpha, beta, errors):
    """
    Differential motions of one link from its deltaA (Eqs. 11, 12), as twists.

    Returns (X1, X2) with deltaA(1) = hat(X1) and deltaA(2) = hat(X2) + hat(X1)^2 / 2,
    both (omega, v) in link frame i, SymEngine: deltaA(2) minus half the square of
    deltaA(1) is again a differential motion (a twist), which the second-order sum
    carries as six numbers instead of a 4x4 matrix.
    """
    return _twists(delta_transforms(a, alpha, beta, errors))


def _twists(differentials):
    """(X1, X2) of a (first, second) pair of differential transforms (see link_twists)."""
    first, second = (se.DenseMatrix(M.tolist()) for M in differentials)
    return _vee(first), _vee((second - first * first / 2).expand())


def _frame(frame):
    """Return a robot Frame's (or None's) rotation (SymEngine 3x3) and translation (SI)."""
    if frame is None:
        return se.eye(3), [se.Integer(0)] * 3
    T = frame_transform(*(se.RealDouble(x) for x in frame.xyz),
                        *(se.RealDouble(x) for x in frame.rpy))
    return T[:3, :3], [T[r, 3] for r in range(3)]


def _accumulate(order, S, K, X1, X2):
    """Add one member's twists to the carried sums S and K (Eq. 16's cross terms in K)."""
    if order == 2:
        half_w = [x / 2 for x in X1[:3]]
        half_v = [x / 2 for x in X1[3:]]
        bracket = _cross(S[:3], half_w) + [x + y for x, y in zip(
            _cross(S[:3], half_v), _cross(S[3:], half_w))]
        K = [K[k] + X2[k] + bracket[k] for k in range(6)]
    return [S[k] + X1[k] for k in range(6)], K


def derive_motion_outputs(robot: RobotDescription, order: int):
    """
    Return the expressions the compiled model is printed from, lengths in SI.

    The top three rows of T = base 0T_N tool, then of dT, as SymEngine expressions
    over the joint variables (``theta{i}``/``d{i}``) and the 5N + 12 errors (links,
    then base and tool: ``Dbase_x`` ... ``Dtool_rz``), derived from the per-link
    deltaA_i (Eqs. 10-12) and the frames' D(e) - I
    (:func:`scrpe_ros.symbolic.links.frame_deltas`) in differential-motion
    (adjoint) form: with X_i = (iT)^-1 deltaA_i iT the terms of Eqs. 15 and 16
    carried into the tool frame member by member (base, links, tool),

        deltaT(1) + deltaT(2) = hat(S + K) + hat(S)^2 / 2,   S = sum_i X1_i,
        K = sum_i X2_i + 1/2 sum_{i<j} [X1_i, X1_j],

    and dT = T deltaT (Eq. 14). The same model as :func:`derive_error_model`
    (the tests compare them); common-subexpression elimination turns it into a
    short program. Returns (outputs, joint names, error names).
    """
    parts, joint_names, error_names = derive_motion_parts(robot, order)
    return parts['T0N'] + parts['dT'], joint_names, error_names


def derive_motion_parts(robot: RobotDescription, order: int):
    """
    Return 0T_N, dT(1), dT(2) and dT of :func:`derive_motion_outputs`, by name.

    ``{'T0N': [...], 'dT1': [...], 'dT2': [...], 'dT': [...]}``, each the top three
    rows (12 SymEngine expressions, row-major); ``dT2`` is None for order 1. dT(1) is
    0T_N hat(S), dT(2) the rest (K and hat(S)^2 / 2), so dT(1) + dT(2) is dT.
    Returns (parts, joint names, error names).
    """
    joint_symbols, error_symbols, nominal, lengths = robot_symbols(robot)
    frame_errors = frame_error_symbols()
    values = {s: se.RealDouble(v) for s, v in lengths.items()}
    zero = se.Integer(0)
    R, p = _frame(robot.base)
    S, K = _accumulate(order, [zero] * 6, [zero] * 6,
                       *_twists(frame_deltas(frame_errors[:6])))
    for m, errs in zip(nominal, error_symbols):
        theta, d, a, alpha, beta = (se.sympify(x).xreplace(values) for x in m)
        ct, st = se.cos(theta), se.sin(theta)
        C = link_transform(0, 0, 0, alpha, beta)[:3, :3]
        Rz = se.DenseMatrix([[ct, -st, 0], [st, ct, 0], [0, 0, 1]])
        p = [p[r] + sum((R[r, c] * x for c, x in enumerate(Rz * se.DenseMatrix(
            [a, 0, d]))), zero) for r in range(3)]
        R = R * Rz * C

        def to_link(twist):
            """Ad(A_i^-1) of a twist in frame i-1: (C^T Rz^T w, C^T (Rz^T v - t x Rz^T w))."""
            w = _rotate(Rz.T, twist[:3])
            v = _rotate(Rz.T, twist[3:])
            arm = _cross([a, zero, d], w)
            return _rotate(C.T, w) + _rotate(C.T, [v[k] - arm[k] for k in range(3)])

        S = to_link(S)
        if order == 2:
            K = to_link(K)
        S, K = _accumulate(order, S, K, *link_twists(a, m[3], m[4], errs))
    tool_R, tool_p = _frame(robot.tool)

    def to_tool(twist):
        """Ad(E^-1) of a twist in the flange frame: (R^T w, R^T (v - p x w))."""
        arm = _cross(tool_p, twist[:3])
        return (_rotate(tool_R.T, twist[:3])
                + _rotate(tool_R.T, [twist[3 + k] - arm[k] for k in range(3)]))

    p = [p[r] + sum((R[r, c] * tool_p[c] for c in range(3)), zero) for r in range(3)]
    R = R * tool_R
    S = to_tool(S)
    if order == 2:
        K = to_tool(K)
    S, K = _accumulate(order, S, K, *_twists(frame_deltas(frame_errors[6:])))
    w, v = S[:3], S[3:]
    first = _pose_change(R, w, v)
    if order == 2:
        spin = [w[k] + K[k] for k in range(3)]
        wv = _cross(w, v)
        translation = [v[k] + K[3 + k] + wv[k] / 2 for k in range(3)]
        square = [[(w[r] * w[c] - (w[0] ** 2 + w[1] ** 2 + w[2] ** 2 if r == c else 0)) / 2
                   for c in range(3)] for r in range(3)]
        total = _pose_change(R, spin, translation, square)
        second = _pose_change(R, K[:3], [K[3 + k] + wv[k] / 2 for k in range(3)], square)
    else:
        total, second = first, None
    pose = [x for r in range(3) for x in [R[r, 0], R[r, 1], R[r, 2], p[r]]]
    return ({'T0N': pose, 'dT1': first, 'dT2': second, 'dT': total},
            [s.name for s in joint_symbols],
            [s.name for row in error_symbols for s in row] + [s.name for s in frame_errors])


def _pose_change(R, spin, translation, square=None) -> list:
    """Top rows of 0T_N [[hat(spin) + square, translation], [0, 0]] (Eq. 14), row-major."""
    zero = se.Integer(0)
    hat = [[zero, -spin[2], spin[1]], [spin[2], zero, -spin[0]],
           [-spin[1], spin[0], zero]]
    dR = R * se.DenseMatrix([[hat[r][c] + (square[r][c] if square else zero)
                              for c in range(3)] for r in range(3)])
    dp = _rotate(R, translation)
    return [x for r in range(3) for x in [dR[r, 0], dR[r, 1], dR[r, 2], dp[r]]]

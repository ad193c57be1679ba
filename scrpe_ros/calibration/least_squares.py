# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Nonlinear least squares with robust losses: a trust-region Gauss-Newton in NumPy.

Identification solves small, dense problems (at most 5N + 12 columns, a few thousand to
a few hundred thousand rows) with an analytic Jacobian; what it needs of a solver is the
trust-region reflective method of :func:`scipy.optimize.least_squares` without bounds:
steps from the SVD of the column-scaled Jacobian, the Levenberg-Marquardt parameter
found by Moré's iteration, the radius grown and shrunk by the ratio of actual to
predicted reduction, scaling by the Jacobian's column norms (``x_scale='jac'``), and the
robust losses' rescaling of residuals and Jacobian (Triggs et al., "Bundle
Adjustment - A Modern Synthesis", 2000). :func:`solve` is that method, on the same
stopping rules (``ftol``, ``xtol``, ``gtol``, ``max_nfev``), so a fit reaches the same
minimum as scipy's (test/calibration/test_least_squares.py compares the two). It is written
here because importing scipy.optimize takes longer than a whole small fit.

:func:`chi_square_isf` is the chi-square quantile that the outlier test needs, for the
same reason (scipy.special's import costs as much).
"""

from dataclasses import dataclass
import math
from typing import Callable, Optional

import numpy as np

EPS = np.finfo(float).eps


@dataclass
class Fit:
    """
    A solution: ``x``, ``cost`` (half the sum of the loss), evaluations and status.

    ``status``: 0 ``max_nfev`` reached, 1 ``gtol``, 2 ``ftol``, 3 ``xtol``, 4 both
    ``ftol`` and ``xtol`` held (scipy's numbering; > 0 is converged).
    """

    x: np.ndarray
    cost: float
    nfev: int
    njev: int
    status: int


def _huber(z: np.ndarray) -> tuple:
    mask = z <= 1.0
    far = np.where(mask, 1.0, z)
    return (np.where(mask, z, 2.0 * far ** 0.5 - 1.0), np.where(mask, 1.0, far ** -0.5),
            np.where(mask, 0.0, -0.5 * far ** -1.5))


def _cauchy(z: np.ndarray) -> tuple:
    t = 1.0 + z
    return np.log1p(z), 1.0 / t, -1.0 / t ** 2


#: rho(z) of z = (f / f_scale)^2 and its first two derivatives, per loss.
LOSS_FUNCTIONS = {'huber': _huber, 'cauchy': _cauchy}


class _Loss:
    """The cost of residuals and their robust rescaling (identity for ``linear``)."""

    def __init__(self, loss: str, f_scale: float):
        if loss != 'linear' and loss not in LOSS_FUNCTIONS:
            raise ValueError(f'unknown loss {loss!r} (expected linear, '
                             f'{", ".join(LOSS_FUNCTIONS)})')
        if not f_scale > 0:
            raise ValueError(f'f_scale must be positive, not {f_scale!r}')
        self.rho = LOSS_FUNCTIONS.get(loss)
        self.f_scale = float(f_scale)

    def cost(self, f: np.ndarray) -> float:
        """Return half the sum of the loss of ``f``."""
        if self.rho is None:
            return 0.5 * float(np.dot(f, f))
        return 0.5 * self.f_scale ** 2 * float(np.sum(self.rho((f / self.f_scale) ** 2)[0]))

    def rescale(self, f: np.ndarray, J: np.ndarray) -> tuple:
        """Return (f, J) rescaled so that Gauss-Newton on them minimises the loss."""
        if self.rho is None:
            return f, J
        _, rho1, rho2 = self.rho((f / self.f_scale) ** 2)
        rho2 = rho2 / self.f_scale ** 2
        scale = rho1 + 2.0 * rho2 * f ** 2
        scale = np.sqrt(np.where(scale < EPS, EPS, scale))
        return f * (rho1 / scale), J * scale[:, None]


def _trust_region_step(uf, s, V, delta: float, alpha: Optional[float], full_rank: bool):
    """
    Return (step, alpha): the least-squares step of J = U s V^T within radius ``delta``.

    The Gauss-Newton step when J has full rank and it fits; otherwise the
    Levenberg-Marquardt step of the parameter alpha at which its norm is ``delta``
    (to 1 %), found by Moré's safeguarded Newton iteration from ``alpha``.
    """
    if full_rank:
        step = -V @ (uf / s)
        if np.linalg.norm(step) <= delta:
            return step, 0.0
    suf = s * uf

    def phi(a):
        denominator = s ** 2 + a
        norm = np.linalg.norm(suf / denominator)
        return norm - delta, -np.sum(suf ** 2 / denominator ** 3) / norm

    upper = np.linalg.norm(suf) / delta
    if full_rank:
        value, slope = phi(0.0)
        lower = -value / slope
    else:
        lower = 0.0
    if alpha is None or not full_rank and alpha == 0:
        alpha = max(0.001 * upper, math.sqrt(lower * upper))
    for _ in range(10):
        if alpha < lower or alpha > upper:
            alpha = max(0.001 * upper, math.sqrt(lower * upper))
        value, slope = phi(alpha)
        if value < 0:
            upper = alpha
        ratio = value / slope
        lower = max(lower, alpha - ratio)
        alpha -= (value + delta) * ratio / delta
        if abs(value) < 0.01 * delta:
            break
    step = -V @ (suf / (s ** 2 + alpha))
    return step * (delta / np.linalg.norm(step)), alpha


def solve(fun: Callable, jac: Callable, x0, loss: str = 'linear', f_scale: float = 1.0,
          ftol: float = 1e-8, xtol: float = 1e-8, gtol: float = 1e-8,
          max_nfev: Optional[int] = None) -> Fit:
    """
    Minimise the sum of loss(fun(x)^2) from ``x0``; ``jac(x)`` is fun's Jacobian.

    The method of scipy.optimize.least_squares(method='trf', x_scale='jac') without
    bounds (see the module's docstring), with its arguments' meaning and defaults;
    ``max_nfev`` defaults to 100 times the number of variables.
    """
    loss_function = _Loss(loss, f_scale)
    x = np.array(x0, dtype=float)
    n = x.size
    max_nfev = 100 * n if max_nfev is None else max_nfev
    f = np.asarray(fun(x), dtype=float)
    if not np.all(np.isfinite(f)):
        raise ValueError('the residuals at the starting point are not finite')
    nfev, njev = 1, 1
    J = np.asarray(jac(x), dtype=float)
    cost = loss_function.cost(f)
    f_h, J_h = loss_function.rescale(f, J)
    g = J_h.T @ f_h
    scale_inv = _column_norms(J_h)
    scale_inv[scale_inv == 0] = 1.0
    delta = float(np.linalg.norm(x * scale_inv)) or 1.0
    alpha = 0.0
    status = None
    while True:
        if n == 0 or np.linalg.norm(g, np.inf) < gtol:
            status = 1
        if status is not None or nfev >= max_nfev:
            break
        d = 1.0 / scale_inv
        Jd = J_h * d
        U, s, Vt = np.linalg.svd(Jd, full_matrices=False)
        V = Vt.T
        uf = U.T @ f_h
        full_rank = Jd.shape[0] >= n and s[-1] > EPS * Jd.shape[0] * s[0]
        reduction = -1.0
        while reduction <= 0 and nfev < max_nfev:
            step_h, alpha = _trust_region_step(uf, s, V, delta, alpha, full_rank)
            Js = Jd @ step_h
            predicted = -(0.5 * float(np.dot(Js, Js)) + float(np.dot(step_h, g * d)))
            step = d * step_h
            x_new = x + step
            f_new = np.asarray(fun(x_new), dtype=float)
            nfev += 1
            step_h_norm = float(np.linalg.norm(step_h))
            if not np.all(np.isfinite(f_new)):
                delta = 0.25 * step_h_norm
                continue
            cost_new = loss_function.cost(f_new)
            reduction = cost - cost_new
            if predicted > 0:
                ratio = reduction / predicted
            else:
                ratio = 1.0 if predicted == reduction == 0 else 0.0
            new_delta = delta
            if ratio < 0.25:
                new_delta = 0.25 * step_h_norm
            elif ratio > 0.75 and step_h_norm > 0.95 * delta:
                new_delta = 2.0 * delta
            status = _converged(reduction, cost, float(np.linalg.norm(step)),
                                float(np.linalg.norm(x)), ratio, ftol, xtol)
            if status is not None:
                break
            alpha *= delta / new_delta
            delta = new_delta
        if reduction > 0:
            x, f, cost = x_new, f_new, cost_new
            J = np.asarray(jac(x), dtype=float)
            njev += 1
            f_h, J_h = loss_function.rescale(f, J)
            g = J_h.T @ f_h
            scale_inv = np.maximum(scale_inv, _column_norms(J_h))
    return Fit(x=x, cost=cost, nfev=nfev, njev=njev, status=0 if status is None else status)


def _column_norms(J: np.ndarray) -> np.ndarray:
    return np.sum(J ** 2, axis=0) ** 0.5


def _converged(reduction, cost, step_norm, x_norm, ratio, ftol, xtol) -> Optional[int]:
    """Return the stopping status (2 ftol, 3 xtol, 4 both), None to go on."""
    f_held = reduction < ftol * cost and ratio > 0.25
    x_held = step_norm < xtol * (xtol + x_norm)
    if f_held and x_held:
        return 4
    if f_held:
        return 2
    if x_held:
        return 3
    return None


def _chi_square_sf(x: float, k: int) -> float:
    """Return P(X > x), X chi-square with ``k`` (a positive integer) degrees of freedom."""
    if x <= 0:
        return 1.0
    h = 0.5 * x
    if k % 2 == 0:
        term, total = 1.0, 1.0
        for i in range(1, k // 2):
            term *= h / i
            total += term
        return math.exp(-h) * total
    term = math.sqrt(h) * math.exp(-h) / math.gamma(1.5)
    total = math.erfc(math.sqrt(h))
    for i in range((k - 1) // 2):
        total += term
        term *= h / (i + 1.5)
    return total


def chi_square_isf(k: int, p: float) -> float:
    """
    Return x with P(X > x) = ``p``, X chi-square with ``k`` degrees of freedom.

    (scipy.special.chdtri(k, p)), for integer ``k`` >= 1 and 0 < ``p`` < 1, by
    bisection to the last bit.
    """
    if int(k) != k or k < 1:
        raise ValueError(f'degrees of freedom must be a positive integer, not {k!r}')
    if not 0.0 < p < 1.0:
        raise ValueError(f'probability must be in (0, 1), not {p!r}')
    low, high = 0.0, max(1.0, float(k))
    while _chi_square_sf(high, k) > p:
        low, high = high, 2.0 * high
    while True:
        middle = 0.5 * (low + high)
        if middle in (low, high):
            return middle
        if _chi_square_sf(middle, k) > p:
            low = middle
        else:
            high = middle

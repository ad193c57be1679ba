# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Statistics of identification residuals: robust sigma, outlier tests, uncertainties.

A residual ``r`` is (M, 3 or 6): per measured row the position difference (m) and,
with orientations, the weighted rotation vector (:mod:`scrpe_ros.calibration.identification`).
"""

import math

import numpy as np

from .least_squares import chi_square_isf

#: 99.9 % quantile of the norm of 3 and 6 standard normal components (chi distribution:
#: 4.0331 and 4.7390; the square root of the chi-square quantile).
OUTLIER_QUANTILE = {k: math.sqrt(chi_square_isf(k, 1e-3)) for k in (3, 6)}


def robust_sigma(residual: np.ndarray) -> float:
    """1.4826 x the median absolute deviation of the residual components."""
    values = np.asarray(residual, dtype=float).ravel()
    return float(1.4826 * np.median(np.abs(values - np.median(values))))


def more_outliers_than_chance(r: np.ndarray) -> bool:
    """
    Return True when the rows of ``r`` hold more outliers than chance gives.

    The test of the ``auto`` loss: a row beyond the quantile that Gaussian noise
    exceeds in one data set of this size with probability 0.1 % (chi distribution,
    Bonferroni over the rows), so that a large clean data set does not switch to
    the robust loss for the 0.1 % of its rows the per-row threshold lists.
    """
    # The chi-square quantile is the square of the chi one.
    per_row = r.shape[1]
    threshold = math.sqrt(chi_square_isf(per_row, 1e-3 / max(r.shape[0], 1))) \
        * robust_sigma(r)
    return bool(np.any(np.linalg.norm(r, axis=1) > threshold))


#: A second population (:func:`second_population`): at least this many rows, their
#: common offset beyond this many outlier thresholds, this share of them within one
#: threshold (plus this fraction of the offset: the carrying frame's orientation is
#: modelled only as well as the fit knows it) of it.
SECOND_POPULATION_ROWS, SECOND_POPULATION_SEPARATION, SECOND_POPULATION_SHARE = 3, 2.0, 0.8
SECOND_POPULATION_TURN = 0.05


def second_population(r: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """
    Return the rows of a second population among the outliers of ``r``, or none.

    ``r`` (M, 3 or 6): the residual of a robust fit; ``rotation`` (M, 3, 3): each
    row's modelled orientation of the frame that carries what is measured (the tool,
    or a target seen from the tool). The outliers (beyond t, the per-row 99.9 %
    threshold at the robust sigma) are a second population, one marker swapped or
    moved for part of a session, when one offset explains them: in the carrying
    frame (residuals turned by rotation^T) or in the measurement frame, their median
    offset m is beyond 2 t and, with m taken out, at least 80 % of them are within
    t + 0.05 |m| (the frame's modelled orientation is known to some mrad, not exactly);
    they are at least 3 and at most half of the rows. Tails of the noise and gross
    errors are not: their outliers lie just beyond t, or in all directions.
    """
    threshold = OUTLIER_QUANTILE[r.shape[1]] * robust_sigma(r)
    rows = np.flatnonzero(np.linalg.norm(r, axis=1) > threshold)
    if not SECOND_POPULATION_ROWS <= rows.size <= r.shape[0] // 2:
        return rows[:0]
    turn = np.swapaxes(rotation[rows], 1, 2)
    carried = np.concatenate([np.einsum('mij,mj->mi', turn, r[rows, k:k + 3])
                              for k in range(0, r.shape[1], 3)], axis=1)
    for offsets in (carried, r[rows]):
        m = np.median(offsets, axis=0)
        size = np.linalg.norm(m)
        agree = np.linalg.norm(offsets - m, axis=1) <= threshold + SECOND_POPULATION_TURN * size
        if size > SECOND_POPULATION_SEPARATION * threshold \
                and agree.mean() >= SECOND_POPULATION_SHARE:
            return rows
    return rows[:0]


def parameter_uncertainty(J_free: np.ndarray, r: np.ndarray, threshold: float,
                          free, size: int):
    """
    Return (std (``size``,), NaN where not fitted; covariance of ``free``).

    ``J_free``: the weighted Jacobian's ``free`` columns at the fit, (M * rows, F);
    rows of ``r`` beyond ``threshold`` are left out when enough remain.
    """
    std = np.full(size, np.nan)
    inlier = np.repeat(np.linalg.norm(r, axis=1) <= threshold, r.shape[1])
    Jf = J_free[inlier] if inlier.sum() > len(free) else J_free
    col = np.linalg.norm(Jf, axis=0)
    covariance = np.linalg.pinv((Jf / col).T @ (Jf / col)) / np.outer(col, col)
    std[free] = np.sqrt(np.maximum(np.diag(covariance), 0.0)) * robust_sigma(r)
    return std, covariance


def prediction_leverage(J_free: np.ndarray, covariance: np.ndarray,
                        per_row: int) -> np.ndarray:
    """
    Return each held-out row's leverage h: the mean variance the parameters add.

    A held-out row is a prediction: its residual also carries the uncertainty of the
    fitted parameters. ``J_free``: (M * per_row, F) at the fit.
    """
    Jh = J_free.reshape(-1, per_row, J_free.shape[1])
    return np.einsum('mrp,pq,mrq->m', Jh, covariance, Jh) / per_row


def repeat_noise(q: np.ndarray, position: np.ndarray, resolution: float = 1e-6):
    """
    Return the noise the repeat rows show: pooled deviation per position component.

    Rows whose joint values agree to ``resolution`` (rad or m) are one configuration
    measured again; None when no configuration was measured twice.
    """
    keys = np.round(np.asarray(q) / resolution).astype(np.int64)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.ravel()
    counts = np.bincount(group)
    if not (counts > 1).any():
        return None
    means = np.stack([np.bincount(group, position[:, k]) / counts for k in range(3)], 1)
    squares = float(np.sum((position - means[group]) ** 2))
    freedom = 3 * int(np.sum(counts - 1))
    return math.sqrt(squares / freedom)

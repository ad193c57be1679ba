# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The re-linearising solver of identification: link errors with small base and tool steps.

Each round fits the link errors and small base and tool corrections, folds the
corrections into the base and tool and starts again from zero, until they vanish; the
method and its frames are stated in :mod:`scrpe_ros.calibration.identification`.
"""

from dataclasses import dataclass
from typing import Callable, List, Sequence

import numpy as np

from .least_squares import solve
from .residual_statistics import robust_sigma
from ..model.error_layout import ErrorLayout, ErrorValues
from ..model.rotations import frame_transforms

#: Robust losses (:mod:`scrpe_ros.calibration.least_squares`) and their tuning constants k.
LOSSES = {'linear': None, 'huber': 1.345, 'cauchy': 2.385}
#: Largest folded base/tool correction (m, rad) at which the re-linearisation stops.
FRAME_TOLERANCE = 1e-10
#: The cost-reduction stop of a robust solve. A robust loss's fit converges linearly, and
#: a relative cost reduction below ftol leaves the estimates about sqrt(ftol) of their
#: size from the minimum: 1e-14 puts them within 1e-7 (the least-squares solves, which
#: converge quadratically, keep 1e-12).
ROBUST_FTOL = 1e-14


@dataclass
class Solution:
    """One re-linearised fit: ``x`` (5N + 12; link errors, zero frame part), base, tool."""

    x: np.ndarray
    base: np.ndarray
    tool: np.ndarray
    iterations: int
    converged: bool
    history: List[float]
    layout: ErrorLayout

    @property
    def errors(self) -> np.ndarray:
        """Return the link errors, (N, 5)."""
        return ErrorValues.from_vector(self.layout, self.x).links


def relinearised_fit(residual: Callable, jacobian: Callable, layout: ErrorLayout,
                     reach: float, free: Sequence[int], x: np.ndarray, base: np.ndarray,
                     tool: np.ndarray, loss: str, max_rounds: int) -> Solution:
    """
    Fit the ``free`` columns from ``x`` (5N + 12, link part used) by re-linearising.

    Each round fits the link errors and small base and tool corrections, folds the
    corrections into ``base`` and ``tool`` and starts again from zero corrections,
    until they vanish; a robust ``loss`` is scaled by the previous round's sigma
    (the first round is linear). ``residual(errors, base, tool)`` gives the weighted
    residual of the fitted rows, (M, rows); ``jacobian(errors, base, tool, links)``
    its Jacobian (:meth:`~scrpe_ros.calibration.identification.MeasurementModel.jacobian_matrix`);
    ``reach`` (m) floors the robust scale.
    """
    links = range(layout.size)[layout.links]
    x = np.array(x, dtype=float)
    x[layout.frames] = 0.0
    x[[k for k in links if k not in set(free)]] = 0.0
    free_links = [k for k in free if k in links]
    scale = None
    iterations, history, converged = 0, [], False
    k_loss = LOSSES[loss]
    for _ in range(max_rounds):
        def unpack(values, base=base, tool=tool):
            full = x.copy()
            full[free] = values
            step = ErrorValues.from_vector(layout, full)
            return (step.links, base @ frame_transforms(step.base),
                    tool @ frame_transforms(step.tool))

        def fun(values):
            return residual(*unpack(values)).ravel()

        def jac(values):
            return -jacobian(*unpack(values), bool(free_links))[:, free]

        robust = scale is not None and k_loss is not None
        solution = solve(fun, jac, x[free], loss=loss if robust else 'linear',
                         f_scale=scale if robust else 1.0,
                         ftol=ROBUST_FTOL if robust else 1e-12, xtol=1e-12, gtol=1e-12,
                         max_nfev=200)
        iterations += solution.nfev
        converged = solution.status > 0
        _, new_base, new_tool = unpack(solution.x)
        step = layout.zero_vector()
        step[free] = solution.x
        moved = float(np.abs(step[layout.frames]).max()) if free else 0.0
        x = layout.zero_vector()
        x[free_links] = step[free_links]
        base, tool = new_base, new_tool
        r = residual(ErrorValues.from_vector(layout, x).links, base, tool)
        history.append(float(np.sum(r ** 2)))
        sigma = max(robust_sigma(r), 1e-12 * reach)
        new_scale = None if k_loss is None else k_loss * sigma
        settled = (new_scale is None or scale is not None
                   and abs(new_scale - scale) <= 0.05 * scale)
        scale = new_scale
        if moved < FRAME_TOLERANCE and settled:
            break
    return Solution(x=x, base=base, tool=tool, iterations=iterations,
                    converged=converged, history=history, layout=layout)

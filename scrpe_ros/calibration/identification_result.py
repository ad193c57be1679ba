# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The result of an identification: errors, base and tool, with their statistics."""

from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from .identifiability import Identifiability
from ..model.error_layout import ErrorLayout, ErrorValues


@dataclass
class IdentificationResult:
    """
    Identified errors (SI, (N, 5)), base and tool (4x4), with their statistics.

    ``std`` (N, 5) is NaN for parameters kept at zero, ``frame_std`` (12,) likewise
    for the base and tool corrections (:data:`~scrpe_ros.model.error_layout.FRAME_ERROR_NAMES`,
    about the result);
    ``residual_before`` / ``residual_after`` are per fitted row (position m,
    orientation rad) norms, (M, 2), ``holdout_before`` / ``holdout_after`` the same
    for the held-out rows: "before" is the nominal robot registered to the data (the
    base and tool fitted with the links as drawn, when they are estimated);
    ``given_before`` / ``given_holdout`` are the robot file as given (after the rigid
    registration of ``estimate_base``). ``outliers``: (0-based data row, position m,
    orientation rad, held out) for the rows beyond the robust threshold.
    ``nominal_base`` / ``nominal_tool``: the base and tool of "before".
    ``unsupported``: the link errors the data do not support, kept at zero
    ({parameter, label, reason}). ``loss`` is the loss of the final fit, ``loss_rule``
    the one asked for (``auto`` chooses).
    """

    model: str
    errors: np.ndarray
    std: np.ndarray
    base: np.ndarray
    tool: np.ndarray
    frame_std: np.ndarray
    identifiability: Identifiability
    residual_before: np.ndarray
    residual_after: np.ndarray
    rows: np.ndarray
    holdout: np.ndarray
    holdout_before: np.ndarray
    holdout_after: np.ndarray
    iterations: int
    converged: bool
    orientation_weight: float
    loss: str
    sigma: float
    threshold: float
    outliers: List[tuple] = field(default_factory=list)
    history: List[float] = field(default_factory=list)
    unsupported: List[dict] = field(default_factory=list)
    loss_rule: str = ''
    given_before: Optional[np.ndarray] = None
    given_holdout: Optional[np.ndarray] = None
    nominal_base: Optional[np.ndarray] = None
    nominal_tool: Optional[np.ndarray] = None

    @property
    def values(self) -> ErrorValues:
        """Return the identified errors as :class:`ErrorValues` (no robot base or tool error)."""
        return ErrorValues.from_links(ErrorLayout.of_joints(len(self.errors)), self.errors)

    @staticmethod
    def rms(residual: np.ndarray) -> Dict[str, float]:
        """RMS over measurements of the position and orientation residual norms."""
        if residual.shape[0] == 0:
            return {'position': float('nan'), 'orientation': float('nan')}
        values = np.sqrt(np.mean(residual ** 2, axis=0))
        return {'position': float(values[0]), 'orientation': float(values[1])}

    @staticmethod
    def maximum(residual: np.ndarray) -> Dict[str, float]:
        """Largest position and orientation residual norm."""
        if residual.shape[0] == 0:
            return {'position': float('nan'), 'orientation': float('nan')}
        values = residual.max(axis=0)
        return {'position': float(values[0]), 'orientation': float(values[1])}

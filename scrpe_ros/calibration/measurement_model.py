# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The measured poses of a measurement set as one compiled model: residuals and Jacobians.

W_i = B . P(q_i, errors) . T (or inverse(P T) . G measured in the tool,
:mod:`scrpe_ros.calibration.measurement_frames`), the model of
:mod:`scrpe_ros.calibration.identification`. What a fit asks for: the residual rows
(measured minus model, orientation rows weighted), their norms, and their Jacobian with
respect to the link errors and the base and tool corrections, in blocks of
:data:`CHUNK_ROWS` rows so that the temporaries stay the size of one block.
"""

from dataclasses import replace
from typing import Dict, List, Optional

import numpy as np

from .identifiability import gram_factor
from .marker_bodies import normal_equations, point_tools, project_out_points, row_tools, \
    solve_points
from .measurement_frames import in_tool_frame, modelled_measurement, TOOL
from .measurements import Measurements
from ..evaluation.compiled import CompiledModel
from ..evaluation.jacobians import CompiledJacobian, pose_jacobian
from ..model.rotations import orthonormalize, rotation_log

#: Rows evaluated at once for residuals and Jacobians (bounds the temporaries).
CHUNK_ROWS = 2048
#: Jacobians a model keeps for repeated requests (each rows x (5N + 12)).
KEPT_JACOBIANS = 2


def row_blocks(data: Measurements):
    """Yield ``data`` in blocks of :data:`CHUNK_ROWS` rows."""
    for start in range(0, data.count, CHUNK_ROWS):
        yield data.subset(np.arange(start, min(start + CHUNK_ROWS, data.count)))


class MeasurementModel:
    """
    The measured poses W_i = B . P(q_i, errors) . T of a measurement set, one compiled model.

    For a marker body ``tool`` is a stack (k, 4, 4), one per point
    (:mod:`scrpe_ros.calibration.marker_bodies`); rows whose ``fit_points`` is set
    have their tool points fitted (variable projection) wherever a tool is given.

    Residuals (measured minus model, weighted rows) and their Jacobian with respect to
    the errors and the base and tool corrections, in blocks of :data:`CHUNK_ROWS`
    rows, with the Jacobians and Gram factors a fit asks for again kept.
    ``base`` and ``tool`` (4x4, SI; default identity) are the starting measurement
    frame -> model base and model tip -> measured point transforms, applied around
    the compiled model's pose.
    """

    def __init__(self, compiled: CompiledModel, jacobian: CompiledJacobian,
                 data: Measurements, orientation_weight: Optional[float] = None,
                 base: Optional[np.ndarray] = None, tool: Optional[np.ndarray] = None):
        if jacobian.wrt != 'errors' or jacobian.order != compiled.order:
            raise ValueError('identification needs the error Jacobian of the same model')
        self.robot = compiled.robot
        self.compiled = compiled
        self.jacobian = jacobian
        self.data = data
        self.weight = self.robot.reach if orientation_weight is None \
            else float(orientation_weight)
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        self.tool = np.eye(4) if tool is None else np.asarray(tool, dtype=float)
        self.layout = self.robot.layout
        self.names = list(self.layout.names)
        #: Column numbers of the link errors and of the base and tool corrections.
        self.link_columns = range(self.layout.size)[self.layout.links]
        self.frame_columns = range(self.layout.size)[self.layout.frames]
        self._factors: Dict[tuple, np.ndarray] = {}
        self._jacobians: List[tuple] = []

    def poses(self, data, errors, base, tool, measured_in=None):
        """(model poses P (M, 4, 4), modelled measurements W) of ``data``'s rows."""
        T, dT = self.compiled.pose_and_delta(data.q, errors)
        P = T + dT
        return P, modelled_measurement(measured_in or data.measured_in, base, P,
                                       row_tools(tool, data.point, data.count))

    def point_terms(self, data, errors, base):
        """Return a body's (A (M, 3, 3), c (M, 3)): modelled point A t + c of tool point t."""
        T, dT = self.compiled.pose_and_delta(data.q, errors)
        P = T + dT
        return base[:3, :3] @ P[:, :3, :3], P[:, :3, 3] @ base[:3, :3].T + base[:3, 3]

    def fitted_tools(self, data, errors, base, tool) -> np.ndarray:
        """
        Return ``tool``, or a body's least-squares tool points when ``data.fit_points``.

        The tool points of the rows ``data`` at ``errors`` and ``base``
        (:mod:`scrpe_ros.calibration.marker_bodies`), as a (k, 4, 4) stack.
        """
        if not data.fit_points:
            return tool
        k = len(data.point_names)
        N, rhs = np.zeros((k, 3, 3)), np.zeros((k, 3))
        for part in row_blocks(data):
            A, c = self.point_terms(part, errors, base)
            n, b = normal_equations(A, part.position - c, part.point, k)
            N, rhs = N + n, rhs + b
        return point_tools(solve_points(N, rhs))

    def rows_residual(self, data, errors, base, tool) -> np.ndarray:
        """:meth:`residual` of the rows ``data`` (another set, a subset) at ``base``, ``tool``."""
        if data.fit_points:
            return self.rows_residual(replace(data, fit_points=False), errors, base,
                                      self.fitted_tools(data, errors, base, tool))
        if data.count > CHUNK_ROWS:
            return np.concatenate([self.rows_residual(part, errors, base, tool)
                                   for part in row_blocks(data)])
        _, W = self.poses(data, errors, base, tool)
        r = data.position - W[:, :3, 3]
        if data.rotation is None:
            return r
        R = orthonormalize(W[:, :3, :3])
        rotvec = rotation_log(data.rotation @ np.swapaxes(R, -1, -2))
        return np.hstack([r, self.weight * rotvec])

    def residual(self, errors, base=None, tool=None) -> np.ndarray:
        """Measured minus model, weighted rows, shape (M, 3 or 6)."""
        return self.rows_residual(self.data, errors, self.base if base is None else base,
                                  self.tool if tool is None else tool)

    def norms(self, r: np.ndarray) -> np.ndarray:
        """Per row (position m, orientation rad) norms of residual rows ``r``."""
        rot = np.linalg.norm(r[:, 3:], axis=1) / self.weight if r.shape[1] == 6 \
            else np.zeros(r.shape[0])
        return np.stack([np.linalg.norm(r[:, :3], axis=1), rot], axis=1)

    def residual_norms(self, errors, base=None, tool=None) -> np.ndarray:
        """Per measurement (position m, orientation rad) residual norms, (M, 2)."""
        return self.norms(self.residual(errors, base, tool))

    def rows_jacobian(self, data, errors, base, tool, links: bool = True) -> np.ndarray:
        """
        d(model rows)/d(5N errors, base and tool corrections), weighted, (M * rows, 5N + 12).

        With ``links`` False the link columns are left at zero (not evaluated): a fit
        of the base and tool alone needs only theirs.

        World position p = R_B (p_P + R_P t_T) + t_B: a link error moves it by
        R_B (dp_P + w_P x R_P t_T) and turns it by R_B w_P; a base correction
        (v, w) by R_B (v + w x (p_P + R_P t_T)) and R_B w; a tool correction by R_W v
        and R_W w. A body's fitted tool points are projected out
        (:func:`~scrpe_ros.calibration.marker_bodies.project_out_points`).
        """
        if data.fit_points:
            tool = self.fitted_tools(data, errors, base, tool)
            plain = replace(data, fit_points=False)
            J = self.rows_jacobian(plain, errors, base, tool, links)
            A = np.concatenate([self.point_terms(part, errors, base)[0]
                                for part in row_blocks(plain)])
            return project_out_points(J, A, data.point, len(data.point_names))
        if data.count > CHUNK_ROWS:
            # Row blocks: the temporaries (derivatives, pose Jacobians) stay the size of
            # one block, only the result grows with the data.
            out = np.empty((data.count * data.rows_per_measurement, self.layout.size))
            row = 0
            for part in row_blocks(data):
                block = self.rows_jacobian(part, errors, base, tool, links)
                out[row:row + block.shape[0]] = block
                row += block.shape[0]
            return out
        # Measured in the tool: the Jacobian of W = P T, then of inverse(W) G.
        target, base = (base, np.eye(4)) if data.measured_in == TOOL else (None, base)
        P, W = self.poses(data, errors, base, tool, 'fixed')
        layout = self.layout
        R_B = base[:3, :3]
        arm = np.einsum('mij,mj->mi', orthonormalize(P[:, :3, :3]),
                        row_tools(tool, data.point, data.count)[:, :3, 3])
        tip = P[:, :3, 3] + arm
        m = data.count
        skew = np.zeros((m, 3, 3))
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -tip[:, 2], tip[:, 1], -tip[:, 0]
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = tip[:, 2], -tip[:, 1], tip[:, 0]
        R_W = orthonormalize(W[:, :3, :3])
        J = np.zeros((m, 6, layout.size))
        if links:
            D = pose_jacobian(P, self.jacobian.derivatives(data.q, errors)[..., layout.links])
            dp = D[:, :3, :] + np.cross(D[:, 3:, :], arm[:, :, None], axisa=1, axisb=1,
                                        axisc=1)
            J[:, :3, layout.links] = np.einsum('ij,mjk->mik', R_B, dp)
            J[:, 3:, layout.links] = np.einsum('ij,mjk->mik', R_B, D[:, 3:, :])
        # A frame correction (v, w) = (x, y, z, rx, ry, rz): rows (position, rotation).
        zero = np.zeros((m, 3, 3))
        rows_B = np.broadcast_to(R_B, (m, 3, 3))
        J[:, :, layout.base] = np.block([[rows_B, -R_B @ skew], [zero, rows_B]])
        J[:, :, layout.tool] = np.block([[R_W, zero], [zero, R_W]])
        if target is not None:
            J = in_tool_frame(J, W, target, layout)
        if data.rotation is None:
            J = J[:, :3, :]
        else:
            J[:, 3:, :] *= self.weight
        return J.reshape(-1, J.shape[-1])

    def jacobian_matrix(self, errors, base=None, tool=None) -> np.ndarray:
        """d(model rows)/d(errors, base, tool corrections), weighted, (M * rows, 5N + 12)."""
        return self.rows_jacobian(self.data, errors, self.base if base is None else base,
                                  self.tool if tool is None else tool)

    def prediction_norms(self, data: Measurements, errors: np.ndarray, base: np.ndarray,
                         tool: np.ndarray) -> np.ndarray:
        """Per row (position m, orientation rad) residual norms of other measurements."""
        return self.norms(self.rows_residual(data, errors, base, tool))

    def zero_error_factor(self, data, base, tool, links: bool = True) -> np.ndarray:
        """
        Return :func:`gram_factor` of the Jacobian at zero errors, base and tool.

        Kept for the model's life: the fits of several models on the same rows
        (the comparison of ``scrpe identify``) analyse the same Jacobians, and each
        factor is columns x columns, whatever the number of rows.
        """
        key = (data.q.tobytes(), data.rotation is None, data.measured_in, self.weight,
               None if data.point is None else data.point.tobytes(), data.fit_points,
               data.position.tobytes() if data.fit_points else None,
               np.asarray(base).tobytes(), np.asarray(tool).tobytes(), links)
        factor = self._factors.get(key)
        if factor is None:
            factor = gram_factor(self.fit_jacobian(data, self.layout.zero_links(), base,
                                                   tool, links))
            self._factors[key] = factor
        return factor

    def fit_jacobian(self, data, errors, base, tool, links: bool = True) -> np.ndarray:
        """
        Return :meth:`rows_jacobian`, kept for the next calls with the same arguments.

        A fit asks for the same Jacobian several times: the identifiability rule and
        the solver's first step (zero errors), the support rule, the uncertainty and
        the rank check (the result). The last :data:`KEPT_JACOBIANS` are kept (read
        only: callers take columns, which copies).
        """
        key = (id(data), np.asarray(errors).tobytes(), np.asarray(base).tobytes(),
               np.asarray(tool).tobytes(), links, self.weight)
        for k, (kept_key, _, J) in enumerate(self._jacobians):
            if kept_key == key:
                self._jacobians.append(self._jacobians.pop(k))
                return J
        J = self.rows_jacobian(data, errors, base, tool, links)
        # The data object is kept with its key so that its id cannot be reused.
        self._jacobians = self._jacobians[-(KEPT_JACOBIANS - 1):] + [(key, data, J)]
        return J

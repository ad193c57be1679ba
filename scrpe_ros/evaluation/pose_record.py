# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The pose record: one evaluation finished, as every output carries it.

From the top three rows of T (the nominal pose) and dT (the model's change of it), 12
floats each, row-major (:mod:`scrpe_ros.evaluation.compiled`'s call convention):
:func:`finish_components` finishes an evaluation (corrected pose, rotation vector,
error magnitudes), :func:`scrpe_ros.model.rotations.quaternion_from_entries` gives the
quaternions; :func:`record_values` puts them in :class:`PoseRecord`'s order, for one
state on floats (:func:`pose_record`, the node) or for a batch on arrays
(:meth:`scrpe_ros.evaluation.compiled.CompiledModel.records`, ``scrpe bag``): the same
arithmetic, written once. The outputs that carry its fields are
:data:`scrpe_ros.correction.outputs.OUTPUTS`.
"""

from typing import NamedTuple, Sequence, Tuple

from ..model.rotations import Arithmetic, FLOATS, quaternion_from_entries


def finish_components(T, D, lib: Arithmetic = FLOATS, steps: int = 3):
    """
    Finish an evaluation: corrected pose and magnitudes from T and dT top rows.

    The same arithmetic as :func:`scrpe_ros.evaluation.compiled.finish` (``steps`` Newton-Schulz
    polar steps, then the rotation vector of corrected R times nominal R^T), written on
    components so that one configuration runs on floats and a batch on 1-D arrays
    (``lib``), with the same numbers. Returns (corrected top rows (12), rotation vector
    (3), position error, orientation error).
    """
    T0, T1, T2, T3, T4, T5, T6, T7, T8, T9, T10, T11 = T
    D0, D1, D2, D3, D4, D5, D6, D7, D8, D9, D10, D11 = D
    sqrt = lib.sqrt
    x00, x01, x02 = T0 + D0, T1 + D1, T2 + D2
    x10, x11, x12 = T4 + D4, T5 + D5, T6 + D6
    x20, x21, x22 = T8 + D8, T9 + D9, T10 + D10
    for _ in range(steps):
        y00 = 1.5 - 0.5 * (x00 * x00 + x10 * x10 + x20 * x20)
        y11 = 1.5 - 0.5 * (x01 * x01 + x11 * x11 + x21 * x21)
        y22 = 1.5 - 0.5 * (x02 * x02 + x12 * x12 + x22 * x22)
        y01 = -0.5 * (x00 * x01 + x10 * x11 + x20 * x21)
        y02 = -0.5 * (x00 * x02 + x10 * x12 + x20 * x22)
        y12 = -0.5 * (x01 * x02 + x11 * x12 + x21 * x22)
        x00, x01, x02, x10, x11, x12, x20, x21, x22 = (
            x00 * y00 + x01 * y01 + x02 * y02, x00 * y01 + x01 * y11 + x02 * y12,
            x00 * y02 + x01 * y12 + x02 * y22,
            x10 * y00 + x11 * y01 + x12 * y02, x10 * y01 + x11 * y11 + x12 * y12,
            x10 * y02 + x11 * y12 + x12 * y22,
            x20 * y00 + x21 * y01 + x22 * y02, x20 * y01 + x21 * y11 + x22 * y12,
            x20 * y02 + x21 * y12 + x22 * y22)
    # relative = corrected R @ nominal R^T: rel[i][j] = row i of C . row j of R.
    rel01 = x00 * T4 + x01 * T5 + x02 * T6
    rel02 = x00 * T8 + x01 * T9 + x02 * T10
    rel10 = x10 * T0 + x11 * T1 + x12 * T2
    rel12 = x10 * T8 + x11 * T9 + x12 * T10
    rel20 = x20 * T0 + x21 * T1 + x22 * T2
    rel21 = x20 * T4 + x21 * T5 + x22 * T6
    trace = ((x00 * T0 + x01 * T1 + x02 * T2) + (x10 * T4 + x11 * T5 + x12 * T6)
             + (x20 * T8 + x21 * T9 + x22 * T10))
    v0, v1, v2 = 0.5 * (rel21 - rel12), 0.5 * (rel02 - rel20), 0.5 * (rel10 - rel01)
    s = sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    factor = lib.ratio(lib.atan2(s, 0.5 * (trace - 1.0)), s)
    w0, w1, w2 = v0 * factor, v1 * factor, v2 * factor
    corrected = (x00, x01, x02, T3 + D3, x10, x11, x12, T7 + D7, x20, x21, x22, T11 + D11)
    return (corrected, (w0, w1, w2), sqrt(D3 * D3 + D7 * D7 + D11 * D11),
            sqrt(w0 * w0 + w1 * w1 + w2 * w2))


class PoseRecord(NamedTuple):
    """
    What the node publishes for one joint state, as 22 floats (SI, base frame).

    In the order of the node's messages (:data:`OUTPUTS`): corrected pose (position m,
    quaternion x y z w, w >= 0), nominal pose (the same), pose error (dp m, rotation
    vector rad), error magnitudes (m, rad). A batch is an array (M, 22) of these
    columns (:meth:`scrpe_ros.evaluation.compiled.CompiledModel.records`).
    """

    corrected_x: float
    corrected_y: float
    corrected_z: float
    corrected_qx: float
    corrected_qy: float
    corrected_qz: float
    corrected_qw: float
    nominal_x: float
    nominal_y: float
    nominal_z: float
    nominal_qx: float
    nominal_qy: float
    nominal_qz: float
    nominal_qw: float
    dx: float
    dy: float
    dz: float
    rx: float
    ry: float
    rz: float
    position_error: float
    orientation_error: float

    # The groups by field name, not index: they stay right if the fields move.
    @property
    def corrected_position(self) -> Tuple[float, float, float]:
        return self.corrected_x, self.corrected_y, self.corrected_z

    @property
    def corrected_quaternion(self) -> Tuple[float, float, float, float]:
        return self.corrected_qx, self.corrected_qy, self.corrected_qz, self.corrected_qw

    @property
    def nominal_position(self) -> Tuple[float, float, float]:
        return self.nominal_x, self.nominal_y, self.nominal_z

    @property
    def nominal_quaternion(self) -> Tuple[float, float, float, float]:
        return self.nominal_qx, self.nominal_qy, self.nominal_qz, self.nominal_qw

    @property
    def position_delta(self) -> Tuple[float, float, float]:
        return self.dx, self.dy, self.dz

    @property
    def rotation_vector(self) -> Tuple[float, float, float]:
        return self.rx, self.ry, self.rz

    @property
    def magnitudes(self) -> Tuple[float, float]:
        return self.position_error, self.orientation_error


def record_values(T: Sequence, D: Sequence, lib: Arithmetic = FLOATS) -> tuple:
    """
    Return the 22 values of :class:`PoseRecord`, in its order, from T and dT top rows.

    Floats give floats (one state); with ``lib`` = :data:`scrpe_ros.model.rotations.ARRAYS`,
    1-D arrays (a batch) give 22 arrays, with the same numbers.
    """
    c, (w0, w1, w2), position, orientation = finish_components(T, D, lib)
    return (
        c[3], c[7], c[11],
        *quaternion_from_entries(c[0], c[1], c[2], c[4], c[5], c[6], c[8], c[9], c[10], lib),
        T[3], T[7], T[11],
        *quaternion_from_entries(T[0], T[1], T[2], T[4], T[5], T[6], T[8], T[9], T[10], lib),
        D[3], D[7], D[11], w0, w1, w2, position, orientation)


#: The error magnitudes' columns of a batch of records (M, 22): position m, orientation rad.
MAGNITUDES = slice(PoseRecord._fields.index('position_error'),
                   PoseRecord._fields.index('orientation_error') + 1)

_new_record = tuple.__new__


def pose_record(T: Sequence[float], D: Sequence[float]) -> PoseRecord:
    """Return the PoseRecord of T and dT top rows (12 floats each, row-major)."""
    return _new_record(PoseRecord, record_values(T, D))

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``scrpe identify --report`` document: an identification result in the robot file's units.

Built from an :class:`~scrpe_ros.calibration.identification_result.IdentificationResult` and the
measurements it was fitted to; data rows are numbered from 1, the first row after the
header. For a marker body the measurements, fitted rows and equations count the points
seen (one measurement a point a posture), outliers name their data row and point.
"""

import math
from typing import Optional, Sequence

import numpy as np

from .identifiability import Identifiability
from .identification_result import IdentificationResult
from .measurements import Measurements
from ..model.description import RobotDescription
from ..model.error_layout import FRAME_ERROR_KEYS, FRAME_ERROR_NAMES, FRAMES
from ..model.rotations import rpy_from_rotation


def frame_document(robot: RobotDescription, T: np.ndarray) -> dict:
    """Return a 4x4 (SI) as {xyz, rpy} in the robot file's units."""
    return {'xyz': [float(v / robot.length_scale) for v in T[:3, 3]],
            'rpy': [float(v / robot.angle_scale) for v in rpy_from_rotation(T[:3, :3])]}


def validation_entry(robot: RobotDescription, path: str, before: np.ndarray,
                     after: np.ndarray, data: Optional[Measurements] = None) -> dict:
    """
    One ``validation`` entry: the file, its rows and position {rms, max} (file units).

    For a marker body's ``data`` also ``points``: each point's rows, before and after.
    """
    def stats(norms):
        return {'rms': IdentificationResult.rms(norms)['position'] / robot.length_scale,
                'max': IdentificationResult.maximum(norms)['position'] / robot.length_scale}
    entry = {'file': path, 'rows': int(before.shape[0]), 'before': stats(before),
             'after': stats(after)}
    if data is not None and data.is_body:
        entry['points'] = [{'point': name, 'rows': int(np.sum(data.point == j)),
                            'before': stats(before[data.point == j]),
                            'after': stats(after[data.point == j])}
                           for j, name in enumerate(data.point_names)
                           if np.any(data.point == j)]
    return entry


def in_units(robot: RobotDescription, values: dict) -> dict:
    """Return {position, orientation} (m, rad) in the robot file's units."""
    return {'position': values['position'] / robot.length_scale,
            'orientation': values['orientation'] / robot.angle_scale}


def residual_stats(robot: RobotDescription, residual: np.ndarray) -> dict:
    """Return the {rms, max} of residual norms (M, 2) in the robot file's units."""
    return {'rms': in_units(robot, IdentificationResult.rms(residual)),
            'max': in_units(robot, IdentificationResult.maximum(residual))}


def identifiability_document(ident: Identifiability, counted: Sequence, pinned) -> dict:
    """Return the report's ``identifiability``: the rule, rank and what it kept at zero."""
    return {
        'rule': 'QR with column pivoting of the column-scaled, row-weighted '
                'Jacobian at the initial estimate (zero errors), base and tool '
                'columns first; parameters whose pivot is below '
                f'{ident.tolerance:g} times the first are kept at zero',
        'tolerance': ident.tolerance, 'rank': ident.rank,
        'parameters': len(counted),
        'condition_number': (ident.condition_number
                             if math.isfinite(ident.condition_number) else None),
        'fixed': [e.name for e in counted if e.index in pinned],
        'unidentifiable': [{'parameter': item['parameter'], 'reason': item['reason']}
                           for item in ident.unidentifiable],
        'trade_offs': [{'parameter': item['parameter'],
                        'with': item['combination']}
                       for item in ident.trade_offs(FRAME_ERROR_NAMES)]}


def parameter_documents(robot: RobotDescription, result: IdentificationResult) -> list:
    """Return the report's ``parameters``: each link error's value and std, file units."""
    layout = robot.layout
    names = layout.names[layout.links]
    scales = layout.scales()[layout.links]
    return [
        {'name': name, 'value': float(result.errors.ravel()[k] / scales[k]),
         'std': (None if math.isnan(result.std.ravel()[k])
                 else float(result.std.ravel()[k] / scales[k])),
         'identified': k in result.identifiability.free}
        for k, name in enumerate(names)]


def holdout_document(robot: RobotDescription, result: IdentificationResult,
                     flagged: set) -> dict:
    """Return the report's ``holdout``: its rows and residuals before and after."""
    h_before = residual_stats(robot, result.holdout_before)
    h_after = residual_stats(robot, result.holdout_after)
    clean = [i for i, row in enumerate(result.holdout) if row not in flagged]
    return {'rows': [int(r) + 1 for r in result.holdout],
            'rms': {'before': h_before['rms'], 'after': h_after['rms']},
            'max': {'before': h_before['max'], 'after': h_after['max']},
            'without_outliers': residual_stats(robot, result.holdout_after[clean])}


def frame_documents(robot: RobotDescription, result: IdentificationResult,
                    estimated: Sequence[str], measured_in: str = 'fixed') -> dict:
    """
    Return the estimated ``base`` and ``tool``: {xyz, rpy, std} in file units.

    Measured in the tool, the base's place is the target's: ``target``, its pose in the
    robot file's world frame.
    """
    frame_std = dict(zip(FRAMES, np.split(result.frame_std, len(FRAMES))))
    frame_scales = robot.layout.frame_scales()
    doc = {}
    base = ('target', result.base) if measured_in == 'tool' \
        else ('base', result.base @ robot.base_matrix())
    # A marker body's tool points are its own entry (:func:`body_document`).
    tool = None if result.tool.ndim == 3 else robot.tool_matrix() @ result.tool
    for (name, T), frame in ((base, 'base'), (('tool', tool), 'tool')):
        if frame in estimated and T is not None:
            std = frame_std[frame]
            doc[name] = dict(frame_document(robot, T), std={
                key: (None if math.isnan(v) else float(v / s))
                for key, v, s in zip(FRAME_ERROR_KEYS, std, frame_scales)})
    return doc


def body_document(robot: RobotDescription, result: IdentificationResult,
                  data: Measurements) -> dict:
    """
    Return a marker body's ``postures`` and ``tool_points``, {} for other data.

    Each tool point: its columns, xyz in the robot file's last frame (as its tool),
    file units, and its rows' position RMS before and after (fitted, held out).
    """
    if data.point is None:
        return {}
    fitted, held = data.point[result.rows], data.point[result.holdout]

    def rms(norms):
        return IdentificationResult.rms(norms)['position'] / robot.length_scale

    points = []
    for j, name in enumerate(data.point_names):
        xyz = (robot.tool_matrix() @ result.tool[j])[:3, 3] / robot.length_scale
        entry = {'point': name, 'xyz': [float(v) for v in xyz],
                 'fitted': int(np.sum(fitted == j)),
                 'residual_rms': {'before': rms(result.residual_before[fitted == j]),
                                  'after': rms(result.residual_after[fitted == j])}}
        if result.holdout.size:
            entry['holdout_rms'] = {'before': rms(result.holdout_before[held == j]),
                                    'after': rms(result.holdout_after[held == j])}
        points.append(entry)
    return {'postures': int(data.posture.max()) + 1, 'tool_points': points}


def comparison_document(robot: RobotDescription, result: IdentificationResult,
                        others: Sequence[IdentificationResult]) -> dict:
    """Return the report's ``comparison`` of ``result`` with the ``others`` models."""
    def summary(res):
        return {'model': res.model,
                'identified': res.identifiability.rank - len(res.unsupported),
                'residual_rms': in_units(robot, res.rms(res.residual_after))}

    models = [summary(result)] + [summary(o) for o in others]
    best = min(models, key=lambda m: m['residual_rms']['position'])
    worst = max(models, key=lambda m: m['residual_rms']['position'])
    best_rms = best['residual_rms']['position']
    return {
        'models': models, 'better': best['model'],
        'position_rms_ratio': (worst['residual_rms']['position'] / best_rms
                               if best_rms > 0 else None)}


def report_document(robot: RobotDescription, result: IdentificationResult,
                    data: Measurements, order: int,
                    others: Sequence[IdentificationResult] = (),
                    estimated: Sequence[str] = (), validation: Sequence[dict] = ()) -> dict:
    """
    Build the identify --report JSON object (values in robot file units).

    Data rows are numbered from 1, the first row after the header. ``estimated``
    names the frames estimated ('base', 'tool'); ``validation``: entries of
    :func:`validation_entry` for other measurement files.
    """
    layout = robot.layout
    # The parameters of this fit: the link errors and those of the estimated frames.
    counted = [e for e in layout.entries if not e.frame or e.frame in estimated]
    before = residual_stats(robot, result.residual_before)
    after = residual_stats(robot, result.residual_after)
    flagged = {row for row, *_ in result.outliers}
    inliers = [i for i, row in enumerate(result.rows) if row not in flagged]
    doc = {
        'robot': robot.name, 'model': result.model, 'order': order,
        'units': {'length': robot.length_unit, 'angle': robot.angle_unit},
        'measurements': data.count, 'fitted': int(result.rows.size),
        'orientation_measured': data.rotation is not None,
        'equations': int(result.rows.size) * data.rows_per_measurement,
        'orientation_weight_per_rad': result.orientation_weight / robot.length_scale,
        'loss': result.loss,
        'robust_sigma': result.sigma / robot.length_scale,
        'identifiability': identifiability_document(
            result.identifiability, counted, set(result.identifiability.pinned)),
        'parameters': parameter_documents(robot, result),
        'before': 'the nominal robot registered to the data' if estimated
                  else 'the robot file as given',
        'residual_rms': {'before': before['rms'], 'after': after['rms']},
        'residual_max': {'before': before['max'], 'after': after['max']},
        'residual_without_outliers': residual_stats(robot, result.residual_after[inliers]),
        'outlier_threshold': result.threshold / robot.length_scale,
        'outliers': [dict({'row': int(data.data_rows([row])[0]) + 1,
                           'position': position / robot.length_scale,
                           'orientation': orientation / robot.angle_scale,
                           'held_out': bool(held)},
                          **({'point': data.point_names[data.point[row]]}
                             if data.is_body else {}))
                     for row, position, orientation, held in result.outliers],
        'unsupported': [{'parameter': item['parameter'], 'reason': item['reason']}
                        for item in result.unsupported],
        'loss_rule': result.loss_rule or result.loss,
        'iterations': result.iterations, 'converged': result.converged}
    if estimated and result.given_before is not None:
        doc['robot_file_as_given'] = residual_stats(robot, result.given_before)
    if validation:
        doc['validation'] = list(validation)
    if result.holdout.size:
        doc['holdout'] = holdout_document(robot, result, flagged)
        if data.is_body:
            doc['holdout']['rows'] = [int(r) + 1 for r in
                                      np.unique(data.data_rows(result.holdout))]
    doc.update(body_document(robot, result, data))
    doc['measured_in'] = data.measured_in
    doc.update(frame_documents(robot, result, estimated, data.measured_in))
    if others:
        doc['comparison'] = comparison_document(robot, result, others)
    return doc

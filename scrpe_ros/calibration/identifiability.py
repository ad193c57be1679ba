# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Which error parameters a measurement set determines: the identifiability and support rules.

Identifiability rule (stated once, reported with every result): the Jacobian over the
fitted rows at the initial estimate, rows weighted as in the fit, columns scaled to
unit norm, is factorised by QR with column pivoting (Businger-Golub; the base and tool
columns pivoted before the link errors, so that a link parameter that trades off
against the base or tool is the one reported); a parameter whose pivot |R_kk| falls
below ``tolerance * |R_11|`` (default 1e-6), or whose column is zero, cannot be told
apart from the parameters pivoted before it and is kept at zero (:func:`analyse`).

Support rule: a fitted link error whose estimate is beyond the node's small-error
bound (:data:`scrpe_ros.model.error_layout.MAX_ERROR_LENGTH`,
:data:`~scrpe_ros.model.error_layout.MAX_ERROR_ANGLE`)
or whose standard deviation exceeds :data:`SUPPORT` times it is not supported by the
data: the worst is kept at zero; one beyond the bound whose standard deviation is below
:data:`DETERMINED` times it is a real error of the robot file, refused
(:func:`least_supported`). The fit that applies both is
:mod:`scrpe_ros.calibration.identification`.

Data that cannot identify what the robot's structure allows is refused (``ValueError``,
the ``check_`` functions): too few distinct configurations, a rank below that of a rich
random set, a rank lost at the fitted errors, a fitted link error beyond its bound.
"""

from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from .measurements import Measurements
from ..model.description import RobotDescription
from ..model.error_layout import small_error_violations

#: Error models: hayati5 (all five per link), dh4 (classic DH, beta pinned to 0),
#: offsets (joint offsets only: theta of revolute, d of prismatic joints).
MODELS = ('hayati5', 'dh4', 'offsets')
DEFAULT_TOLERANCE = 1e-6
#: A link error whose standard deviation exceeds this fraction of its small-error
#: bound is not determined by the data: it is kept at zero.
SUPPORT = 0.5
#: A link error beyond its bound whose standard deviation is below this fraction of
#: the bound is a real, large error of the robot file: refused, not dropped.
DETERMINED = 0.1
#: A link error beyond its bound this many standard deviations from zero is not weakly
#: determined: the data contradict the model (a moved marker, mixed sessions ...).
CONTRADICTION = 3.0
#: The words the support rule ends a contradicting error's reason with.
CONTRADICTS = ('the data contradict the model here rather than failing to pin it down '
               '(a marker that moved, the wrong robot file, mixed sessions?)')


def pivoted_qr(A: np.ndarray, first: Sequence[int] = (), first_threshold: float = 0.0):
    """
    QR with column pivoting (Businger-Golub): the largest remaining column first.

    Columns in ``first`` are pivoted before all others, as long as the largest of
    them left keeps a norm above ``first_threshold``. Returns (order, diagonal, R):
    the column order, |R_kk| in that order (zero-padded to the number of columns) and
    R of the columns in ``order``.
    """
    A = np.asarray(A, dtype=float)
    work = A.copy()
    remaining = list(range(A.shape[1]))
    preferred = [j for j in first if j in remaining]
    order = []
    while remaining and len(order) < min(A.shape):
        pool = preferred or remaining
        norms = np.linalg.norm(work[:, pool], axis=0)
        # Columns of equal norm (a parameter that duplicates another, e.g. d5 and
        # alpha5 of the PUMA's nominal geometry) go in the pool's order, not the
        # order rounding gives them.
        best = int(np.flatnonzero(norms >= norms.max() * (1 - 1e-9))[0])
        if preferred and norms[best] <= first_threshold:
            preferred = []
            continue
        if norms[best] == 0:
            break
        j = pool[best]
        remaining.remove(j)
        if preferred:
            preferred.remove(j)
        order.append(j)
        q = work[:, j] / norms[best]
        for _ in range(2):
            work[:, remaining] -= np.outer(q, q @ work[:, remaining])
    order += remaining
    R = np.linalg.qr(A[:, order], mode='r')
    diagonal = np.zeros(A.shape[1])
    diagonal[:min(R.shape)] = np.abs(np.diag(R))
    return order, diagonal, R


@dataclass
class Identifiability:
    """Which parameters the measured set determines (see the module docstring)."""

    free: List[int]
    rank: int
    condition_number: float
    tolerance: float
    pinned: List[int]
    unidentifiable: List[dict]

    def trade_offs(self, against: Sequence[str]) -> List[dict]:
        """Return the unidentifiable parameters that combine with one of ``against``."""
        return [item for item in self.unidentifiable
                if any(name in against for name in item.get('combination', ()))]


def pinned_columns(robot: RobotDescription, model: str, fixed: Sequence[str],
                   estimate_base: bool, estimate_tool: bool,
                   free: Sequence[str] = ()) -> List[int]:
    """
    Columns kept at zero: the model's, base and tool unless estimated, ``fixed``.

    dh4 pins the betas, offsets every link error but theta of a revolute and d of a
    prismatic joint; ``free`` takes parameters out of that set. ValueError when a
    parameter is both fixed and freed, or when every parameter is pinned.
    """
    if model not in MODELS:
        raise ValueError(f'unknown error model {model!r} (expected '
                         f'{", ".join(MODELS)})')
    layout = robot.layout
    columns = range(layout.size)
    pinned = set()
    if model == 'dh4':
        pinned |= set(columns[layout.column('beta')])
    if model == 'offsets':
        joints = robot.joints
        pinned |= {e.index for e in layout.entries if not e.frame
                   and e.key != ('theta' if joints[e.joint].revolute else 'd')}
    if not estimate_base:
        pinned |= set(columns[layout.base])
    if not estimate_tool:
        pinned |= set(columns[layout.tool])
    freed = {layout.index(name): name for name in free}
    both = [name for name in fixed if layout.index(name) in freed]
    if both:
        raise ValueError(f'{both[0]} is given to both --fix and --free: pin it or fit it')
    pinned -= set(freed)
    pinned |= {layout.index(name) for name in fixed}
    if len(pinned) == layout.size:
        raise ValueError('every error parameter is fixed (--fix, the model and the base '
                         'and tool not estimated): nothing to identify')
    return sorted(pinned)


def analyse(J: np.ndarray, names: Sequence[str], pinned: Sequence[int],
            tolerance: float = DEFAULT_TOLERANCE, first: Sequence[int] = ()
            ) -> Identifiability:
    """
    Apply the identifiability rule to the weighted Jacobian J (rows, columns).

    Every step (column norms, pivoted QR, singular values) depends on J only through
    J^T J, so J may be any matrix with the same Gram matrix, such as the R factor of
    its QR (:func:`gram_factor`); a tall J is reduced to it first.
    """
    J = gram_factor(J)
    candidates = [k for k in range(J.shape[1]) if k not in set(pinned)]
    norms = np.linalg.norm(J[:, candidates], axis=0)
    scale = norms.max() if norms.size and norms.max() > 0 else 1.0
    unidentifiable = [{'parameter': names[k], 'reason': 'no effect on the measured pose'}
                      for k, nrm in zip(candidates, norms) if nrm <= 1e-12 * scale]
    active = [k for k, nrm in zip(candidates, norms) if nrm > 1e-12 * scale]
    free: List[int] = []
    if active:
        scaled = J[:, active] / np.linalg.norm(J[:, active], axis=0)
        preferred = [i for i, k in enumerate(active) if k in set(first)]
        order, diagonal, R = pivoted_qr(scaled, preferred, 10 * tolerance)
        kept = diagonal > tolerance * diagonal[0]
        rank = int(np.argmin(kept)) if not kept.all() else len(kept)
        free = sorted(active[i] for i in order[:rank])
        for pos in range(rank, len(order)):
            k = active[order[pos]]
            # The dropped column in terms of the kept ones: R11^-1 R12.
            coefficients = np.linalg.lstsq(R[:rank, :rank], R[:rank, pos], rcond=None)[0]
            terms = sorted(((c, names[active[order[i]]]) for i, c in enumerate(coefficients)
                            if abs(c) > 0.05), key=lambda t: -abs(t[0]))[:4]
            combo = ' '.join(f'{c:+.3g}*{n}' for c, n in terms) or '0'
            unidentifiable.append({
                'parameter': names[k],
                'reason': 'cannot be told apart from the parameters before it '
                          f'(pivot {diagonal[pos] / diagonal[0]:.2e} of the first; '
                          f'scaled column ~ {combo})',
                'combination': [n for _, n in terms]})
        singular = np.linalg.svd(J[:, free] / np.linalg.norm(J[:, free], axis=0),
                                 compute_uv=False)
        condition = float(singular[0] / singular[-1])
    else:
        rank, condition = 0, float('inf')
    unidentifiable.sort(key=lambda item: list(names).index(item['parameter']))
    return Identifiability(free=free, rank=rank, condition_number=condition,
                           tolerance=tolerance, pinned=sorted(pinned),
                           unidentifiable=unidentifiable)


def gram_factor(J: np.ndarray) -> np.ndarray:
    """
    Return a square matrix with the Gram matrix of ``J`` (rows, columns): R of J = QR.

    J itself when it has no more rows than columns. R (columns x columns) keeps every
    column norm and inner product of J (Householder QR is backward stable column by
    column), at the size of the parameters instead of the data.
    """
    J = np.asarray(J, dtype=float)
    if J.shape[0] <= J.shape[1]:
        return J
    return np.linalg.qr(J, mode='r')


def check_enough_configurations(data: Measurements, needed: int) -> None:
    """Refuse rows with fewer independent equations than ``needed`` parameters need."""
    per_row = data.rows_per_measurement
    distinct = data.distinct_configurations()
    if distinct * per_row <= needed:
        raise ValueError(
            f'{data.count} measurements at {distinct} distinct configuration'
            f'{"s" if distinct != 1 else ""} give {distinct * per_row} independent '
            f'equations, fewer than the {needed + 1} that {needed} identifiable '
            f'parameters need: measure at least {needed // per_row + 1} distinct '
            'configurations')


def check_structural_rank(ident: Identifiability, structure: Identifiability) -> None:
    """Refuse rows that determine fewer parameters than the robot's ``structure`` allows."""
    needed = structure.rank
    if ident.rank < needed:
        lost = {item['parameter'] for item in structure.unidentifiable}
        missing = [item['parameter'] for item in ident.unidentifiable
                   if item['parameter'] not in lost]
        raise ValueError(
            f'the measured configurations determine {ident.rank} of the {needed} '
            "parameters the robot's structure allows (not determined: "
            f'{", ".join(missing[:6]) or "?"}): measure more varied configurations '
            'or --fix them')


def check_rank_at_fit(J_free: np.ndarray, tolerance: float) -> None:
    """Refuse a fit whose Jacobian's fitted columns ``J_free`` lost rank at the result."""
    singular = np.linalg.svd(J_free / np.linalg.norm(J_free, axis=0), compute_uv=False)
    if singular[-1] <= tolerance * singular[0]:
        raise ValueError(
            'at the fitted errors the measured configurations no longer '
            'determine the parameters (smallest scaled singular value '
            f'{singular[-1] / singular[0]:.2g} of the largest): measure more '
            'varied configurations or --fix some parameters')


def check_small_errors(robot: RobotDescription, errors: np.ndarray, start_norms: np.ndarray,
                       hint: Callable[[], str]) -> None:
    """
    Refuse identified link ``errors`` (N, 5) beyond the small-error bounds.

    ``start_norms``: the residual norms before the fit, (M, 2); ``hint()`` the unit
    hint added to the message (asked for only when refusing).
    """
    violations = small_error_violations(errors, layout=robot.layout)
    if not violations:
        return
    worst = max(violations, key=lambda v: abs(v.value) / v.bound)
    angle = worst.bound_name == 'max_error_angle'
    scale = robot.angle_scale if angle else robot.length_scale
    unit = robot.angle_unit if angle else robot.length_unit
    message = (f'identified {worst.name} = {worst.value / scale:.4g} '
               f'{unit} is beyond the small-error bound {worst.bound / scale:g} {unit} '
               f'({worst.bound_name})')
    before = float(np.sqrt(np.mean(start_norms[:, 0] ** 2)))
    arm = robot.reach
    message += (f'; the residual before the fit ({before / robot.length_scale:.4g} '
                f"{robot.length_unit} RMS) is beyond the robot's reach "
                f'({arm / robot.length_scale:.4g} {robot.length_unit})'
                + hint())
    raise ValueError(message)


def least_supported(robot: RobotDescription, x: np.ndarray, std: np.ndarray,
                    free: Sequence[int]) -> Optional[Tuple[int, str]]:
    """
    Return the fitted link error the data support least, with the reason, or None.

    ``x``, ``std``: the estimate and its standard deviation (5N + 12, SI); ``free``:
    the fitted columns. A link error is unsupported when its estimate leaves the
    small-error model (beyond :data:`~scrpe_ros.model.error_layout.MAX_ERROR_LENGTH` /
    ``MAX_ERROR_ANGLE``) or its standard deviation exceeds :data:`SUPPORT` times that
    bound; the worst (largest ratio) is returned. ValueError when the data determine
    it beyond the bound (:data:`DETERMINED`).
    """
    layout = robot.layout
    bounds = layout.bounds()
    link_columns = range(layout.size)[layout.links]
    links = [k for k in free if k in link_columns]
    if not links:
        return None
    values = np.abs(x[links]) / bounds[links]
    spread = np.nan_to_num(std[links]) / (SUPPORT * bounds[links])
    worst = int(np.argmax(np.maximum(values, spread)))
    if max(values[worst], spread[worst]) <= 1.0:
        return None
    k = links[worst]
    angle = layout.entries[k].angle
    scale = robot.angle_scale if angle else robot.length_scale
    unit = robot.angle_unit if angle else robot.length_unit
    if values[worst] >= spread[worst]:
        if std[k] < DETERMINED * bounds[k]:
            # Not a weak parameter: the data pin a large error down. The nominal
            # robot is wrong there; dropping the parameter would hide it.
            raise ValueError(
                f'the data determine {layout.label(k)} = '
                f'{x[k] / scale:.4g} {unit} (standard deviation '
                f'{std[k] / scale:.2g} {unit}), beyond the small-error bound '
                f'{bounds[k] / scale:.4g} {unit}: the robot file is off there (a '
                "joint's zero position or a nominal length or angle); correct it "
                'and identify again')
        reason = (f'its estimate {x[k] / scale:.4g} {unit} would leave the '
                  f'small-error model (bound {bounds[k] / scale:.4g} {unit}) and the '
                  f'data do not pin it down (standard deviation {std[k] / scale:.2g} '
                  f'{unit})')
        if abs(x[k]) >= CONTRADICTION * std[k]:
            reason = (f'its estimate {x[k] / scale:.4g} {unit} is '
                      f'{abs(x[k]) / std[k]:.1f} standard deviations from zero and beyond '
                      f'the small-error bound {bounds[k] / scale:.4g} {unit}: '
                      + CONTRADICTS)
    else:
        reason = (f'its uncertainty {std[k] / scale:.3g} {unit} is of the order of the '
                  f'small-error bound {bounds[k] / scale:.4g} {unit}: the data do not '
                  'determine it')
    return k, reason

"""
Identification of the error parameters (and the cell's base and tool) from measurements.

The measured pose of row i is modelled as

    W_i = B . P(q_i, errors) . T,

P = base . 0T_N . tool + dT the derived model of the robot file (:mod:`scrpe_ros.compiled`,
at the chosen order), B the measurement frame -> robot file's base and T the tool
correction (robot file's tool -> measured point or frame), identity at the start.
B and T are large transforms: they are estimated by re-linearising, i.e. small
corrections (x, y, z, rx, ry, rz: B <- B . D, T <- T . D with D = Trans(x, y, z)
Rz(rz) Ry(ry) Rx(rx), the frame errors of :mod:`scrpe_ros.robot`) are fitted with the
link errors, folded into B and T, and fitted again from zero until they vanish; the
robot file's base and tool become B . base and tool . T. ``--estimate-base`` starts B
from a rigid registration (Kabsch) of the nominal model's points to the measured ones.
When B or T is estimated, they are first fitted with the links as drawn: that nominal
robot registered to the data is "before", and the start of the full fit.

Solver: :func:`scipy.optimize.least_squares` (trust-region reflective, the variant of
Levenberg-Marquardt that takes robust losses; steps scaled by the Jacobian's column
norms), on the analytic Jacobian of the derived model (:mod:`scrpe_ros.jacobians`),
re-evaluated at every step, so the second-order model is re-linearised too. The loss
``auto`` (the default) is least squares, refitted with huber only when the outlier test
below finds outliers among the fitted rows; ``huber`` and ``cauchy`` work on each
residual component
scaled by ``k * sigma``, sigma = 1.4826 x the median absolute deviation of the
residual components of the previous pass (k = 1.345 for huber, 2.385 for cauchy); the
first pass is linear. A row is an *outlier* when the norm of its (weighted) residual
exceeds the 99.9 % quantile of that norm under Gaussian noise of deviation sigma
(4.03 sigma for positions, 4.74 sigma with orientations; for a held-out row, a
prediction, sigma sqrt(1 + h) with h its leverage, the mean variance the parameters'
uncertainty adds to its components): reported, down-weighted by the loss, never
dropped.

Identifiability rule (stated once, reported with every result): the Jacobian over the
fitted rows at the initial estimate, rows weighted as in the fit, columns scaled to
unit norm, is factorised by QR with column pivoting (Businger-Golub; the base and tool
columns pivoted before the link errors, so that a link parameter that trades off
against the base or tool is the one reported); a parameter whose pivot |R_kk| falls
below ``tolerance * |R_11|`` (default 1e-6), or whose column is zero, cannot be told
apart from the parameters pivoted before it and is kept at zero. Parameters pinned
with ``fixed`` are left out before the factorisation.

Support rule: a fitted link error whose estimate is beyond the node's small-error
bound (:data:`scrpe_ros.robot.MAX_ERROR_LENGTH`, :data:`~scrpe_ros.robot.MAX_ERROR_ANGLE`)
or whose standard deviation exceeds :data:`SUPPORT` times it is not supported by the
data: the worst is kept at zero (listed in ``unsupported`` with the reason) and the fit
done again, until none is left; one beyond the bound whose standard deviation is below
:data:`DETERMINED` times it is a real error of the robot file, refused.

Data that cannot identify what the robot's structure allows is refused
(``ValueError``): too few distinct configurations, a rank below that of a rich random
set, a rank lost at the fitted errors, a link error determined beyond the bound (above),
or a residual before the fit beyond the robot's reach (with a unit hint).

Residual rows per measurement: the position difference (m) and, when orientations
were measured, the rotation vector of R_measured R_model^T (rad) times
``orientation_weight`` (m per rad; default the robot's reach,
:attr:`~scrpe_ros.robot.RobotDescription.reach`), so a radian weighs as much as a
displacement at the end of the arm.
"""

from dataclasses import dataclass, field, replace
import math
from typing import Dict, List, Optional, Sequence

import numpy as np

from .compiled import CompiledModel
from .errors import ErrorLayout, FRAME_ERROR_KEYS, FRAME_ERROR_NAMES, FRAMES
from .jacobians import CompiledJacobian, pose_jacobian
from .measurements import Measurements, POSITION_COLUMNS, QUATERNION_COLUMNS, \
    read_measurements, write_measurements
from .robot import LENGTH_UNITS, RobotDescription, small_error_violations
from .rotations import frame_transforms, orthonormalize, rotation_log, rpy_from_rotation

__all__ = ['Identifier', 'IdentificationResult', 'Measurements', 'POSITION_COLUMNS',
           'QUATERNION_COLUMNS', 'read_measurements', 'write_measurements']

#: Error models: hayati5 (all five per link), dh4 (classic DH, beta pinned to 0),
#: offsets (joint offsets only: theta of revolute, d of prismatic joints).
MODELS = ('hayati5', 'dh4', 'offsets')
#: Robust losses (scipy.optimize.least_squares) and their tuning constants k.
LOSSES = {'linear': None, 'huber': 1.345, 'cauchy': 2.385}
#: The default: least squares, refitted with huber only when outliers are found.
AUTO_LOSS = 'auto'
DEFAULT_LOSS = AUTO_LOSS
DEFAULT_TOLERANCE = 1e-6
#: A link error whose standard deviation exceeds this fraction of its small-error
#: bound is not determined by the data: it is kept at zero.
SUPPORT = 0.5
#: A link error beyond its bound whose standard deviation is below this fraction of
#: the bound is a real, large error of the robot file: refused, not dropped.
DETERMINED = 0.1
#: The small corrections of the base and the tool, after the 5N link errors.
FRAME_KEYS = FRAME_ERROR_KEYS
FRAME_NAMES = FRAME_ERROR_NAMES
#: 99.9 % quantile of the norm of 3 and 6 standard normal components (chi distribution).
OUTLIER_QUANTILE = {3: 4.0331, 6: 4.7392}
#: Rows evaluated at once for residuals and Jacobians (bounds the temporaries).
CHUNK_ROWS = 2048
#: Jacobians an Identifier keeps for repeated requests (each rows x (5N + 12)).
KEPT_JACOBIANS = 2
#: Most rows the comparison model of ``scrpe identify`` is fitted on (comparison_fit).
COMPARISON_ROWS = 250
#: Largest folded base/tool correction (m, rad) at which the re-linearisation stops.
FRAME_TOLERANCE = 1e-10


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


def registration(model_points: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """
    Rigid transform B (4x4) minimising sum |measured - B model_points|^2 (Kabsch).

    ``model_points``, ``measured``: (M, 3). ValueError when the points do not span a
    plane (the rotation is then undetermined).
    """
    p_mean, m_mean = model_points.mean(axis=0), measured.mean(axis=0)
    H = (model_points - p_mean).T @ (measured - m_mean)
    U, s, Vt = np.linalg.svd(H)
    if s[1] <= 1e-9 * max(s[0], 1e-300):
        raise ValueError('the measured points lie on a line: the measurement frame '
                         'cannot be registered; measure configurations that span '
                         'the workspace')
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    out = np.eye(4)
    out[:3, :3] = Vt.T @ D @ U.T
    out[:3, 3] = m_mean - out[:3, :3] @ p_mean
    return out


def robust_sigma(residual: np.ndarray) -> float:
    """1.4826 x the median absolute deviation of the residual components."""
    values = np.asarray(residual, dtype=float).ravel()
    return float(1.4826 * np.median(np.abs(values - np.median(values))))


def split_holdout(count: int, fraction: float, seed: int = 0):
    """(fitted rows, held-out rows), 0-based and sorted: a random ``fraction`` held out."""
    if not 0 <= fraction < 1:
        raise ValueError(f'--holdout must be at least 0 and below 1, got {fraction:g}')
    held = int(round(fraction * count))
    if fraction > 0 and held == 0:
        held = 1
    order = np.random.default_rng(seed).permutation(count)
    return np.sort(order[held:]), np.sort(order[:held])


@dataclass
class IdentificationResult:
    """
    Identified errors (SI, (N, 5)), base and tool (4x4), with their statistics.

    ``std`` (N, 5) is NaN for parameters kept at zero, ``frame_std`` (12,) likewise
    for the base and tool corrections (:data:`FRAME_NAMES`, about the result);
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


class Identifier:
    """
    Fits errors (and base and tool) to measurements with one compiled model.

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
        self._frames: Dict[tuple, tuple] = {}
        self._jacobians: List[tuple] = []

    def _poses(self, data, errors, base, tool):
        T, dT = self.compiled.pose_and_delta(data.q, errors)
        P = T + dT
        return P, base @ P @ tool

    def _residual(self, data, errors, base, tool) -> np.ndarray:
        if data.count > CHUNK_ROWS:
            return np.concatenate([self._residual(part, errors, base, tool)
                                   for part in _chunks(data)])
        _, W = self._poses(data, errors, base, tool)
        r = data.position - W[:, :3, 3]
        if data.rotation is None:
            return r
        R = orthonormalize(W[:, :3, :3])
        rotvec = rotation_log(data.rotation @ np.swapaxes(R, -1, -2))
        return np.hstack([r, self.weight * rotvec])

    def residual(self, errors, base=None, tool=None) -> np.ndarray:
        """Measured minus model, weighted rows, shape (M, 3 or 6)."""
        return self._residual(self.data, errors, self.base if base is None else base,
                              self.tool if tool is None else tool)

    def _norms(self, r: np.ndarray) -> np.ndarray:
        rot = np.linalg.norm(r[:, 3:], axis=1) / self.weight if r.shape[1] == 6 \
            else np.zeros(r.shape[0])
        return np.stack([np.linalg.norm(r[:, :3], axis=1), rot], axis=1)

    def residual_norms(self, errors, base=None, tool=None) -> np.ndarray:
        """Per measurement (position m, orientation rad) residual norms, (M, 2)."""
        return self._norms(self.residual(errors, base, tool))

    def _jacobian(self, data, errors, base, tool, links: bool = True) -> np.ndarray:
        """
        d(model rows)/d(5N errors, base and tool corrections), weighted, (M * rows, 5N + 12).

        With ``links`` False the link columns are left at zero (not evaluated): a fit
        of the base and tool alone needs only theirs.

        World position p = R_B (p_P + R_P t_T) + t_B: a link error moves it by
        R_B (dp_P + w_P x R_P t_T) and turns it by R_B w_P; a base correction
        (v, w) by R_B (v + w x (p_P + R_P t_T)) and R_B w; a tool correction by R_W v
        and R_W w.
        """
        if data.count > CHUNK_ROWS:
            # Row blocks: the temporaries (derivatives, pose Jacobians) stay the size of
            # one block, only the result grows with the data.
            out = np.empty((data.count * data.rows_per_measurement, self.layout.size))
            row = 0
            for part in _chunks(data):
                block = self._jacobian(part, errors, base, tool, links)
                out[row:row + block.shape[0]] = block
                row += block.shape[0]
            return out
        P, W = self._poses(data, errors, base, tool)
        layout = self.layout
        R_B = base[:3, :3]
        arm = np.einsum('mij,j->mi', orthonormalize(P[:, :3, :3]), tool[:3, 3])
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
        if data.rotation is None:
            J = J[:, :3, :]
        else:
            J[:, 3:, :] *= self.weight
        return J.reshape(-1, J.shape[-1])

    def jacobian_matrix(self, errors, base=None, tool=None) -> np.ndarray:
        """d(model rows)/d(errors, base, tool corrections), weighted, (M * rows, 5N + 12)."""
        return self._jacobian(self.data, errors, self.base if base is None else base,
                              self.tool if tool is None else tool)

    def rich_analysis(self, pinned: Sequence[int], tolerance: float, base=None,
                      tool=None) -> Identifiability:
        """
        Analyse what a rich measurement set identifies on this robot.

        The identifiability rule applied to 10 x 5N random configurations measured
        like the data (position only, or position and orientation).
        """
        q = self.robot.sample_configurations(50 * self.robot.dof, seed=0)
        rich = Measurements(q=q, position=np.zeros((q.shape[0], 3)),
                            rotation=None if self.data.rotation is None
                            else np.tile(np.eye(3), (q.shape[0], 1, 1)))
        J = self._zero_error_factor(rich, self.base if base is None else base,
                                    self.tool if tool is None else tool)
        return analyse(J, self.names, pinned, tolerance, first=self.frame_columns)

    def pinned(self, model: str, fixed: Sequence[str], estimate_base: bool,
               estimate_tool: bool, free: Sequence[str] = ()) -> List[int]:
        """
        Columns kept at zero: the model's, base and tool unless estimated, ``fixed``.

        dh4 pins the betas, offsets every link error but theta of a revolute and d of a
        prismatic joint; ``free`` takes parameters out of that set (``fixed`` wins).
        """
        if model not in MODELS:
            raise ValueError(f'unknown error model {model!r} (expected '
                             f'{", ".join(MODELS)})')
        columns = range(self.layout.size)
        pinned = set()
        if model == 'dh4':
            pinned |= set(columns[self.layout.column('beta')])
        if model == 'offsets':
            joints = self.robot.joints
            pinned |= {e.index for e in self.layout.entries if not e.frame
                       and e.key != ('theta' if joints[e.joint].revolute else 'd')}
        if not estimate_base:
            pinned |= set(columns[self.layout.base])
        if not estimate_tool:
            pinned |= set(columns[self.layout.tool])
        pinned -= {self.layout.index(name) for name in free}
        pinned |= {self.layout.index(name) for name in fixed}
        return sorted(pinned)

    def fit(self, model: str = 'hayati5', fixed: Sequence[str] = (),
            tolerance: float = DEFAULT_TOLERANCE, loss: str = DEFAULT_LOSS,
            estimate_base: bool = False, estimate_tool: bool = False,
            holdout: Sequence[int] = (), max_rounds: int = 12,
            free: Sequence[str] = ()) -> IdentificationResult:
        """
        Identify the errors with ``model`` (see MODELS), ``fixed`` pinned at zero.

        ``free``: parameters the model pins that are fitted all the same. ``holdout``:
        0-based rows left out of the fit and evaluated before and after. ``loss``
        ``auto``: least squares, refitted with the huber loss when the outlier test
        finds outliers among the fitted rows.
        """
        if loss not in LOSSES and loss != AUTO_LOSS:
            raise ValueError(f'unknown loss {loss!r} (expected {AUTO_LOSS}, '
                             f'{", ".join(LOSSES)})')
        layout = self.layout
        pinned = self.pinned(model, fixed, estimate_base, estimate_tool, free)
        held = np.unique(np.asarray(holdout, dtype=int))
        rows = np.setdiff1d(np.arange(self.data.count), held)
        data = self.data.subset(rows)
        check = self.data.subset(held)
        per_row = data.rows_per_measurement
        structure = self.rich_analysis(pinned, tolerance)
        needed = structure.rank
        distinct = data.distinct_configurations()
        if distinct * per_row <= needed:
            raise ValueError(
                f'{data.count} measurements at {distinct} distinct configuration'
                f'{"s" if distinct != 1 else ""} give {distinct * per_row} independent '
                f'equations, fewer than the {needed + 1} that {needed} identifiable '
                f'parameters need: measure at least {needed // per_row + 1} distinct '
                'configurations')
        zero = layout.zero_links()
        base, tool = self.base.copy(), self.tool.copy()
        if estimate_base:
            _, W = self._poses(data, zero, np.eye(4), tool)
            base = registration(W[:, :3, 3], data.position)
        given = (self._norms(self._residual(data, zero, base, tool)),
                 self._norms(self._residual(check, zero, base, tool)))
        if estimate_base or estimate_tool:
            # "Before" is the nominal robot registered to the data: the base and tool
            # fitted with the links as drawn.
            frames_only = sorted(set(pinned) | set(self.link_columns))
            nominal = self._analyse(data, frames_only, base, tool, tolerance)
            if nominal.free:
                base, tool = self._nominal_frames(data, nominal.free, base, tool,
                                                  max_rounds)
        nominal_frames = (base.copy(), tool.copy())
        ident = self._analyse(data, pinned, base, tool, tolerance)
        if ident.rank < needed:
            lost = {item['parameter'] for item in structure.unidentifiable}
            missing = [item['parameter'] for item in ident.unidentifiable
                       if item['parameter'] not in lost]
            raise ValueError(
                f'the measured configurations determine {ident.rank} of the {needed} '
                "parameters the robot's structure allows (not determined: "
                f'{", ".join(missing[:6]) or "?"}): measure more varied configurations '
                'or --fix them')
        start_norms = self._norms(self._residual(data, zero, base, tool))
        holdout_before = self._norms(self._residual(check, zero, base, tool))
        free = list(ident.free)
        used = 'linear' if loss == AUTO_LOSS else loss
        solution = self._solve(data, free, layout.zero_vector(), base, tool, used, max_rounds)
        if (estimate_base or estimate_tool) and free:
            # The rule again at the estimated base and tool: a tool point off the
            # drawing's axis can make a parameter (weakly) identifiable that the
            # drawing's symmetry hid, or the other way round.
            again = self._analyse(data, pinned, solution.base, solution.tool, tolerance)
            if again.free != ident.free:
                ident, free = again, list(again.free)
                solution = self._solve(data, free, solution.x, solution.base,
                                       solution.tool, used, max_rounds)
        unsupported: List[dict] = []
        iterations = solution.iterations
        while True:
            if loss == AUTO_LOSS and used == 'linear' and self._outlier_rows(data, solution):
                used = 'huber'
            else:
                weak = self._least_supported(data, solution, free, start_norms)
                if weak is None:
                    break
                index, reason = weak
                free.remove(index)
                unsupported.append({'parameter': self.names[index],
                                    'label': layout.label(index),
                                    'reason': reason})
            solution = self._solve(data, free, solution.x, solution.base, solution.tool,
                                   used, max_rounds)
            iterations += solution.iterations
        errors, base, tool = solution.errors, solution.base, solution.tool
        self._check_result(data, errors, base, tool, free, tolerance, start_norms)
        r = self._residual(data, errors, base, tool)
        sigma = robust_sigma(r)
        threshold = OUTLIER_QUANTILE[per_row] * sigma
        after = self._norms(r)
        holdout_r = self._residual(check, errors, base, tool)
        std, covariance = self._uncertainty(data, errors, base, tool, free, r, threshold)
        leverage = np.zeros(check.count)
        if covariance is not None and check.count:
            # A held-out row is a prediction: its residual also carries the
            # uncertainty of the fitted parameters (its leverage).
            Jh = self._jacobian(check, errors, base, tool)[:, free].reshape(
                check.count, per_row, len(free))
            leverage = np.einsum('mrp,pq,mrq->m', Jh, covariance, Jh) / per_row
        outliers = sorted(
            [(int(rows[i]), *after[i], False) for i in
             np.flatnonzero(np.linalg.norm(r, axis=1) > threshold)]
            + [(int(held[i]), *self._norms(holdout_r)[i], True) for i in
               np.flatnonzero(np.linalg.norm(holdout_r, axis=1)
                              > threshold * np.sqrt(1 + leverage))])
        ident.free = sorted(free)
        return IdentificationResult(
            model=model, errors=errors.copy(), std=layout.split(std)[0], base=base,
            tool=tool, frame_std=std[layout.frames], identifiability=ident,
            residual_before=start_norms, residual_after=after, rows=rows, holdout=held,
            holdout_before=holdout_before, holdout_after=self._norms(holdout_r),
            iterations=iterations, converged=solution.converged,
            orientation_weight=self.weight, loss=used, sigma=sigma, threshold=threshold,
            outliers=outliers, history=solution.history, unsupported=unsupported,
            loss_rule=loss, given_before=given[0], given_holdout=given[1],
            nominal_base=nominal_frames[0], nominal_tool=nominal_frames[1])

    def prediction_norms(self, data: Measurements, errors: np.ndarray, base: np.ndarray,
                         tool: np.ndarray) -> np.ndarray:
        """Per row (position m, orientation rad) residual norms of other measurements."""
        return self._norms(self._residual(data, errors, base, tool))

    def _analyse(self, data, pinned, base, tool, tolerance) -> Identifiability:
        """Apply the identifiability rule at zero errors and the given base and tool."""
        links = not set(self.link_columns) <= set(pinned)
        J = self._zero_error_factor(data, base, tool, links)
        return analyse(J, self.names, pinned, tolerance, first=self.frame_columns)

    def _nominal_frames(self, data, free, base, tool, max_rounds):
        """
        Return base and tool fitted with the links as drawn (the "before" of a fit).

        The same for every error model (it fits no link error), so it is kept for the
        Identifier's life, as :meth:`_zero_error_factor` is.
        """
        key = (data.q.tobytes(), data.position.tobytes(),
               None if data.rotation is None else data.rotation.tobytes(), self.weight,
               tuple(free), base.tobytes(), tool.tobytes(), max_rounds)
        if key not in self._frames:
            start = self._solve(data, free, self.layout.zero_vector(), base, tool,
                                'linear', max_rounds)
            self._frames[key] = (start.base, start.tool)
        base, tool = self._frames[key]
        return base.copy(), tool.copy()

    def _zero_error_factor(self, data, base, tool, links: bool = True) -> np.ndarray:
        """
        Return :func:`gram_factor` of the Jacobian at zero errors, base and tool.

        Kept for the Identifier's life: the fits of several models on the same rows
        (the comparison of ``scrpe identify``) analyse the same Jacobians, and each
        factor is columns x columns, whatever the number of rows.
        """
        key = (data.q.tobytes(), data.rotation is None, self.weight,
               np.asarray(base).tobytes(), np.asarray(tool).tobytes(), links)
        factor = self._factors.get(key)
        if factor is None:
            factor = gram_factor(self._fit_jacobian(data, self.layout.zero_links(), base,
                                                    tool, links))
            self._factors[key] = factor
        return factor

    def _fit_jacobian(self, data, errors, base, tool, links: bool = True) -> np.ndarray:
        """
        Return :meth:`_jacobian`, kept for the next calls with the same arguments.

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
        J = self._jacobian(data, errors, base, tool, links)
        # The data object is kept with its key so that its id cannot be reused.
        self._jacobians = self._jacobians[-(KEPT_JACOBIANS - 1):] + [(key, data, J)]
        return J

    def _solve(self, data, free, x, base, tool, loss, max_rounds) -> 'Solution':
        """
        Fit the ``free`` columns from ``x`` (5N + 12, link part used) by re-linearising.

        Each round fits the link errors and small base and tool corrections, folds the
        corrections into ``base`` and ``tool`` and starts again from zero corrections,
        until they vanish; a robust ``loss`` is scaled by the previous round's sigma
        (the first round is linear).
        """
        from scipy.optimize import least_squares
        layout, links = self.layout, self.link_columns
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
                errors, base_step, tool_step = layout.split(full)
                return (errors, base @ frame_transforms(base_step),
                        tool @ frame_transforms(tool_step))

            def fun(values):
                return self._residual(data, *unpack(values)).ravel()

            def jac(values):
                return -self._fit_jacobian(data, *unpack(values), bool(free_links))[:, free]

            robust = scale is not None and k_loss is not None
            solution = least_squares(fun, x[free], jac=jac, method='trf', x_scale='jac',
                                     loss=loss if robust else 'linear',
                                     f_scale=scale if robust else 1.0,
                                     ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=200)
            iterations += solution.nfev
            converged = solution.status > 0
            _, new_base, new_tool = unpack(solution.x)
            step = layout.zero_vector()
            step[free] = solution.x
            moved = float(np.abs(step[layout.frames]).max()) if free else 0.0
            x = layout.zero_vector()
            x[free_links] = step[free_links]
            base, tool = new_base, new_tool
            r = self._residual(data, layout.split(x)[0], base, tool)
            history.append(float(np.sum(r ** 2)))
            sigma = max(robust_sigma(r), 1e-12 * self.robot.reach)
            new_scale = None if k_loss is None else k_loss * sigma
            settled = (new_scale is None or scale is not None
                       and abs(new_scale - scale) <= 0.05 * scale)
            scale = new_scale
            if moved < FRAME_TOLERANCE and settled:
                break
        return Solution(x=x, base=base, tool=tool, iterations=iterations,
                        converged=converged, history=history, layout=layout)

    def _outlier_rows(self, data, solution: 'Solution') -> bool:
        """
        Return True when the fitted rows hold more outliers than chance gives.

        The test of ``auto``: a row beyond the quantile that Gaussian noise exceeds
        in one data set of this size with probability 0.1 % (chi distribution,
        Bonferroni over the rows), so that a large clean data set does not switch to
        the robust loss for the 0.1 % of its rows the per-row threshold lists.
        """
        # chdtri: the chi-square quantile, the square of the chi one (scipy.stats'
        # chi.isf gives the same number but costs its 0.9 s import).
        from scipy.special import chdtri
        r = self._residual(data, solution.errors, solution.base, solution.tool)
        per_row = data.rows_per_measurement
        threshold = math.sqrt(chdtri(per_row, 1e-3 / max(data.count, 1))) \
            * robust_sigma(r)
        return bool(np.any(np.linalg.norm(r, axis=1) > threshold))

    def _uncertainty(self, data, errors, base, tool, free, r, threshold):
        """(std (5N + 12,), NaN where not fitted; covariance of ``free`` or None)."""
        std = np.full(self.layout.size, np.nan)
        if not free or r.size <= len(free):
            return std, None
        per_row = data.rows_per_measurement
        Jf = self._fit_jacobian(data, errors, base, tool)[:, free]
        inlier = np.repeat(np.linalg.norm(r, axis=1) <= threshold, per_row)
        Jf = Jf[inlier] if inlier.sum() > len(free) else Jf
        col = np.linalg.norm(Jf, axis=0)
        covariance = np.linalg.pinv((Jf / col).T @ (Jf / col)) / np.outer(col, col)
        std[free] = np.sqrt(np.maximum(np.diag(covariance), 0.0)) * robust_sigma(r)
        return std, covariance

    def _least_supported(self, data, solution: 'Solution', free, start_norms):
        """
        Return the fitted link error the data support least, with the reason, or None.

        A link error is unsupported when its estimate leaves the small-error model
        (beyond :data:`~scrpe_ros.robot.MAX_ERROR_LENGTH` / ``MAX_ERROR_ANGLE``) or its
        standard deviation exceeds :data:`SUPPORT` times that bound; the worst (largest
        ratio) is returned. When the residual before the fit is beyond the robot's
        reach, nothing is dropped: the data do not describe this robot, and
        :meth:`_check_result` says so.
        """
        if float(np.sqrt(np.mean(start_norms[:, 0] ** 2))) > self.robot.reach:
            return None
        r = self._residual(data, solution.errors, solution.base, solution.tool)
        threshold = OUTLIER_QUANTILE[data.rows_per_measurement] * robust_sigma(r)
        std, _ = self._uncertainty(data, solution.errors, solution.base, solution.tool,
                                   free, r, threshold)
        bounds = self.layout.bounds()
        links = [k for k in free if k in self.link_columns]
        if not links:
            return None
        values = np.abs(solution.x[links]) / bounds[links]
        spread = np.nan_to_num(std[links]) / (SUPPORT * bounds[links])
        worst = int(np.argmax(np.maximum(values, spread)))
        if max(values[worst], spread[worst]) <= 1.0:
            return None
        k = links[worst]
        angle = self.layout.entries[k].angle
        scale = self.robot.angle_scale if angle else self.robot.length_scale
        unit = self.robot.angle_unit if angle else self.robot.length_unit
        if values[worst] >= spread[worst]:
            if std[k] < DETERMINED * bounds[k]:
                # Not a weak parameter: the data pin a large error down. The nominal
                # robot is wrong there; dropping the parameter would hide it.
                raise ValueError(
                    f'the data determine {self.layout.label(k)} = '
                    f'{solution.x[k] / scale:.4g} {unit} (standard deviation '
                    f'{std[k] / scale:.2g} {unit}), beyond the small-error bound '
                    f'{bounds[k] / scale:.4g} {unit}: the robot file is off there (a '
                    "joint's zero position or a nominal length or angle); correct it "
                    'and identify again')
            reason = (f'its estimate {solution.x[k] / scale:.4g} {unit} would leave the '
                      f'small-error model (bound {bounds[k] / scale:.4g} {unit}) and the '
                      f'data do not pin it down (standard deviation {std[k] / scale:.2g} '
                      f'{unit})')
        else:
            reason = (f'its uncertainty {std[k] / scale:.3g} {unit} is of the order of the '
                      f'small-error bound {bounds[k] / scale:.4g} {unit}: the data do not '
                      'determine it')
        return k, reason

    def _check_result(self, data, errors, base, tool, free, tolerance, start_norms):
        """Refuse a fit that lost rank or left the small-error model (see module doc)."""
        if free:
            Jf = self._fit_jacobian(data, errors, base, tool)[:, free]
            singular = np.linalg.svd(Jf / np.linalg.norm(Jf, axis=0), compute_uv=False)
            if singular[-1] <= tolerance * singular[0]:
                raise ValueError(
                    'at the fitted errors the measured configurations no longer '
                    'determine the parameters (smallest scaled singular value '
                    f'{singular[-1] / singular[0]:.2g} of the largest): measure more '
                    'varied configurations or --fix some parameters')
        violations = small_error_violations(errors, layout=self.layout)
        if not violations:
            return
        robot = self.robot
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
                    + unit_hint(robot, data, base, tool, self))
        raise ValueError(message)


def comparison_fit(identifier: Identifier, model: str, result: IdentificationResult,
                   limit: int = COMPARISON_ROWS, **options) -> IdentificationResult:
    """
    Fit ``model`` to compare it with ``result`` (another model fitted by ``identifier``).

    ``options`` are those of :meth:`Identifier.fit`. With more than ``limit`` fitted
    rows the comparison model is fitted on ``limit`` of them, evenly spaced, so that
    it adds a fraction of a large fit's time instead of doubling it; its
    ``residual_after`` is then that of all of ``result``'s fitted rows, so both models'
    RMS are over the same rows (the rest of the result describes the subsample).
    """
    rows = result.rows
    if rows.size <= limit:
        return identifier.fit(model, **options)
    sample = rows[np.linspace(0, rows.size - 1, limit).round().astype(int)]
    subsample = Identifier(identifier.compiled, identifier.jacobian,
                           identifier.data.subset(sample), identifier.weight,
                           identifier.base, identifier.tool)
    fitted = subsample.fit(model, **dict(options, holdout=()))
    after = identifier._norms(identifier._residual(identifier.data.subset(rows),
                                                   fitted.errors, fitted.base, fitted.tool))
    return replace(fitted, residual_after=after)


def _chunks(data: Measurements):
    """Yield ``data`` in blocks of :data:`CHUNK_ROWS` rows."""
    for start in range(0, data.count, CHUNK_ROWS):
        yield data.subset(np.arange(start, min(start + CHUNK_ROWS, data.count)))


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
        return self.layout.split(self.x)[0]


def unit_hint(robot: RobotDescription, data: Measurements, base, tool,
              identifier: Identifier) -> str:
    """Suggest the length unit the measured positions seem to be in, or ''."""
    _, W = identifier._poses(data, robot.layout.zero_links(), base, tool)
    model = np.linalg.norm(W[:, :3, 3] - W[:, :3, 3].mean(axis=0), axis=1).mean()
    measured = np.linalg.norm(data.position - data.position.mean(axis=0), axis=1).mean()
    if not model > 0 or not measured > 0:
        return ": are the positions in the robot file's units?"
    ratio = measured / model
    for unit, factor in LENGTH_UNITS.items():
        if abs(math.log(ratio * factor / robot.length_scale)) < math.log(1.5) \
                and unit != robot.length_unit:
            return (f": the measured points spread {ratio:.4g}x the model's; are the "
                    f'positions in {unit} rather than {robot.length_unit}?')
    return (f": the measured points spread {ratio:.4g}x the model's; are the positions "
            f"in the robot file's units ({robot.length_unit})?")


def frame_document(robot: RobotDescription, T: np.ndarray) -> dict:
    """Return a 4x4 (SI) as {xyz, rpy} in the robot file's units."""
    return {'xyz': [float(v / robot.length_scale) for v in T[:3, 3]],
            'rpy': [float(v / robot.angle_scale) for v in rpy_from_rotation(T[:3, :3])]}


def validation_entry(robot: RobotDescription, path: str, before: np.ndarray,
                     after: np.ndarray) -> dict:
    """One ``validation`` entry: the file, its rows and position {rms, max} (file units)."""
    def stats(norms):
        return {'rms': IdentificationResult.rms(norms)['position'] / robot.length_scale,
                'max': IdentificationResult.maximum(norms)['position'] / robot.length_scale}
    return {'file': path, 'rows': int(before.shape[0]), 'before': stats(before),
            'after': stats(after)}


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
    names = layout.names[layout.links]
    scales = layout.scales()[layout.links]
    ident = result.identifiability
    units = {'length': robot.length_unit, 'angle': robot.angle_unit}
    frame_scales = layout.frame_scales()
    # The parameters of this fit: the link errors and those of the estimated frames.
    counted = [e for e in layout.entries if not e.frame or e.frame in estimated]
    pinned = set(ident.pinned)

    def in_units(values):
        return {'position': values['position'] / robot.length_scale,
                'orientation': values['orientation'] / robot.angle_scale}

    def stats(residual):
        return {'rms': in_units(IdentificationResult.rms(residual)),
                'max': in_units(IdentificationResult.maximum(residual))}

    def summary(res):
        return {'model': res.model,
                'identified': res.identifiability.rank - len(res.unsupported),
                'residual_rms': in_units(res.rms(res.residual_after))}

    before, after = stats(result.residual_before), stats(result.residual_after)
    flagged = {row for row, *_ in result.outliers}
    inliers = [i for i, row in enumerate(result.rows) if row not in flagged]
    doc = {
        'robot': robot.name, 'model': result.model, 'order': order, 'units': units,
        'measurements': data.count, 'fitted': int(result.rows.size),
        'orientation_measured': data.rotation is not None,
        'equations': int(result.rows.size) * data.rows_per_measurement,
        'orientation_weight_per_rad': result.orientation_weight / robot.length_scale,
        'loss': result.loss,
        'robust_sigma': result.sigma / robot.length_scale,
        'identifiability': {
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
                           for item in ident.trade_offs(FRAME_NAMES)]},
        'parameters': [
            {'name': name, 'value': float(result.errors.ravel()[k] / scales[k]),
             'std': (None if math.isnan(result.std.ravel()[k])
                     else float(result.std.ravel()[k] / scales[k])),
             'identified': k in ident.free}
            for k, name in enumerate(names)],
        'before': 'the nominal robot registered to the data' if estimated
                  else 'the robot file as given',
        'residual_rms': {'before': before['rms'], 'after': after['rms']},
        'residual_max': {'before': before['max'], 'after': after['max']},
        'residual_without_outliers': stats(result.residual_after[inliers]),
        'outlier_threshold': result.threshold / robot.length_scale,
        'outliers': [{'row': row + 1, 'position': position / robot.length_scale,
                      'orientation': orientation / robot.angle_scale,
                      'held_out': bool(held)}
                     for row, position, orientation, held in result.outliers],
        'unsupported': [{'parameter': item['parameter'], 'reason': item['reason']}
                        for item in result.unsupported],
        'loss_rule': result.loss_rule or result.loss,
        'iterations': result.iterations, 'converged': result.converged}
    if estimated and result.given_before is not None:
        doc['robot_file_as_given'] = stats(result.given_before)
    if validation:
        doc['validation'] = list(validation)
    if result.holdout.size:
        h_before, h_after = stats(result.holdout_before), stats(result.holdout_after)
        clean = [i for i, row in enumerate(result.holdout) if row not in flagged]
        doc['holdout'] = {'rows': [int(r) + 1 for r in result.holdout],
                          'rms': {'before': h_before['rms'], 'after': h_after['rms']},
                          'max': {'before': h_before['max'], 'after': h_after['max']},
                          'without_outliers': stats(result.holdout_after[clean])}
    frame_std = dict(zip(FRAMES, np.split(result.frame_std, len(FRAMES))))
    for frame, T in (('base', result.base @ robot.base_matrix()),
                     ('tool', robot.tool_matrix() @ result.tool)):
        if frame in estimated:
            std = frame_std[frame]
            doc[frame] = dict(frame_document(robot, T), std={
                key: (None if math.isnan(v) else float(v / s))
                for key, v, s in zip(FRAME_KEYS, std, frame_scales)})
    if others:
        models = [summary(result)] + [summary(o) for o in others]
        best = min(models, key=lambda m: m['residual_rms']['position'])
        worst = max(models, key=lambda m: m['residual_rms']['position'])
        best_rms = best['residual_rms']['position']
        doc['comparison'] = {
            'models': models, 'better': best['model'],
            'position_rms_ratio': (worst['residual_rms']['position'] / best_rms
                                   if best_rms > 0 else None)}
    return doc

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Joint-command compensation: make the actual robot reach the nominal pose.

Given commanded joint values q_c, which the nominal model takes to the pose
P = 0T_N(q_c), and the error parameters, find q such that the derived model of the
actual robot, 0T_N(q) + dT(q, errors) (Eqs. 13-14), reaches P, with the smallest joint
change. Damped least squares (Levenberg-Marquardt) on the derived model:

    dq = -J^T (J J^T + lambda I)^-1 r,    r = (p(q) - p_P, log(R(q) R_P^T)),

with lambda divided by 10 after a step that lowers |r| and multiplied by 10 after one
that does not, so the step is Gauss-Newton away from singularities and a short,
gradient-like one near them (where J loses rank and the plain pseudo-inverse step
would be a wrist flip). J is the Jacobian of (position, rotation vector) of the model
pose with respect to q (:func:`scrpe_ros.model_loading.load_joint_jacobian`); it only
steers: the residual, and so the answer, is that of ``compiled`` (use the second-order
model: its O(eps^3) model error, ~1e-9 m for mm/mrad errors, is far below anything
measurable).

Minimal change: steps are minimum-norm (the J^T form), and once the pose is reached a
redundant arm (N > 6) is moved along the null space of J towards q_c, so the answer is
the nearest solution to q_c. Joint limits (where the robot file gives them) are kept
by clipping every trial. Near a singularity of q_c (weighted smallest singular value
below ``singular_threshold``) only solutions within ``radius`` of q_c count (a farther
one is a flip), and since at an exact singularity the first-order model cannot see the
lost direction, a search that does not reach the pose is restarted from nearby points
(deterministic, within ``radius``); the nearest solution found is returned. Only when
none is found is the result ``converged = False``, with the best q within reach of
q_c (position first, no flip) and its residual.

Rows are weighted as (position / L, rotation) with L the robot's reach (prismatic
columns times L), so the singular values of the weighted J are dimensionless.
"""

from dataclasses import dataclass

import numpy as np

from ..evaluation.compiled import CompiledModel
from ..evaluation.jacobians import CompiledJacobian, pose_jacobian
from ..model.error_layout import ErrorValues
from ..model.rotations import orthonormalize, rotation_log

#: Weighted smallest singular value of J below which a configuration is near-singular.
SINGULAR_THRESHOLD = 1e-2
#: Residual at which the iteration stops: metres and radians.
TOLERANCE = 1e-12
#: Residual below which the pose counts as reached: metres and radians.
REACHED = 1e-9
#: Row weights of the fallback when the pose cannot be reached: position first.
POSITION_FIRST = np.array([1e3] * 3 + [1.0] * 3)
#: How far (rad, or m / reach for prismatic joints) from q_c solutions are searched.
SEARCH_RADIUS = 0.2


@dataclass
class CompensationResult:
    """
    Compensated joint values (SI) and what the model says they achieve.

    ``residual_position`` (m) and ``residual_orientation`` (rad) are the distance of
    the model's actual pose at ``q`` from the nominal pose of q_c. ``converged``: the
    residual fell below :data:`REACHED` (a robot with fewer than six joints reaches
    only the poses its joints span: then ``converged`` is False and the residual is
    the least-squares one). ``near_singular``: the weighted J at q_c had a singular
    value below the threshold (``smallest_singular_value``); informative only.
    """

    q: np.ndarray
    residual_position: float
    residual_orientation: float
    iterations: int
    converged: bool
    near_singular: bool
    smallest_singular_value: float


def pose_residual(pose: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(position difference m, rotation vector of R R_target^T rad), shape (6,)."""
    R = orthonormalize(pose[:3, :3])
    return np.concatenate([pose[:3, 3] - target[:3, 3],
                           rotation_log(R @ target[:3, :3].T)])


def joint_limits(robot):
    """(low, high) SI arrays of the robot's joint limits; +-inf where none is given."""
    limits = [j.limits or (-np.inf, np.inf) for j in robot.joints]
    low, high = np.array(limits, dtype=float).T
    return low, high


class _Search:
    """Damped least squares from one start (see the module docstring)."""

    def __init__(self, compiled, jacobian, q_c, errors, tolerance):
        robot = compiled.robot
        self.compiled, self.jacobian, self.errors = compiled, jacobian, errors
        self.q_c = q_c
        self.tolerance = tolerance
        length = robot.reach
        self.weights = np.array([1 / length] * 3 + [1.0] * 3)
        self.column_scale = np.array([1.0 if j.revolute else 1 / length
                                      for j in robot.joints])
        self.low, self.high = joint_limits(robot)
        self.target, _ = compiled.pose_and_delta(q_c)
        self.redundant = robot.dof > 6
        self.evaluations = 0

    def state(self, q):
        T, dT = self.compiled.pose_and_delta(q, self.errors)
        pose = T + dT
        return pose, pose_residual(pose, self.target)

    def weighted_jacobian(self, pose, q):
        J = pose_jacobian(pose, self.jacobian.derivatives(q, self.errors))
        return J * self.weights[:, None] / self.column_scale[None, :]

    def reached(self, r, level) -> bool:
        return bool(np.linalg.norm(r[:3]) < level and np.linalg.norm(r[3:]) < level)

    def run(self, start, max_iterations: int):
        """
        Damped least squares from ``start``; returns (q, residual).

        The damping is mu |r| (Levenberg-Marquardt with the Yamashita-Fukushima /
        Fan choice: Gauss-Newton steps as the residual vanishes, short ones where J
        is near-singular and |r| is not small), mu adapted by the step's success.
        A redundant arm that has reached the pose is then moved towards q_c
        along the solutions (:meth:`nearest`).
        """
        q, r = self.descend(start, max_iterations)
        if self.redundant and self.reached(r, REACHED):
            q, r = self.nearest(q, r, max_iterations)
        return q, r

    def descend(self, start, max_iterations: int):
        weights = self.weights
        q = np.clip(start, self.low, self.high)
        pose, r = self.state(q)
        size = np.linalg.norm(r * weights)
        mu = 1.0
        for _ in range(max_iterations):
            if self.reached(r, self.tolerance):
                break
            self.evaluations += 1
            Jw = self.weighted_jacobian(pose, q)
            rw = r * weights
            for _ in range(20):
                step = -Jw.T @ np.linalg.solve(Jw @ Jw.T + mu * size * np.eye(6), rw)
                blocked = self.blocked(q, step)
                if blocked.any():
                    # A joint at its limit that the step pushes beyond is held there,
                    # and the others take over what it cannot do.
                    Jb = Jw * ~blocked
                    step = -Jb.T @ np.linalg.solve(Jb @ Jb.T + mu * size * np.eye(6), rw)
                trial_q = np.clip(q + step / self.column_scale, self.low, self.high)
                trial_pose, trial_r = self.state(trial_q)
                trial_size = np.linalg.norm(trial_r * weights)
                if trial_size < size:
                    mu = max(mu / 4, 1e-8)
                    break
                mu *= 4
            else:
                break
            q, pose, r, size = trial_q, trial_pose, trial_r, trial_size
        return q, r

    def truncated(self, start, max_iterations: int, threshold: float):
        """
        Best q near ``start`` when the pose cannot be reached near q_c.

        Newton steps on the directions whose weighted singular value is at least
        ``threshold`` (the others would take joint motions of order residual / s, a
        wrist flip for a 1 mrad error), position first within them, so what cannot be
        reached is left mostly in orientation.
        """
        q = np.clip(start, self.low, self.high)
        pose, r = self.state(q)
        size = np.linalg.norm(r * self.weights)
        for _ in range(max_iterations):
            if self.reached(r, self.tolerance):
                break
            self.evaluations += 1
            J = pose_jacobian(pose, self.jacobian.derivatives(q, self.errors))
            step = self._truncated_step(J, r, threshold)
            blocked = self.blocked(q, step)
            if blocked.any():
                step = self._truncated_step(J * ~blocked, r, threshold)
            for _ in range(40):
                trial_q = np.clip(q + step, self.low, self.high)
                trial_pose, trial_r = self.state(trial_q)
                trial_size = np.linalg.norm(trial_r * self.weights)
                if trial_size < size:
                    break
                step = step / 2
            else:
                break
            q, pose, r, size = trial_q, trial_pose, trial_r, trial_size
        return q, r

    def _truncated_step(self, J, r, threshold):
        _, s, Vt = np.linalg.svd(J * self.weights[:, None] / self.column_scale,
                                 full_matrices=False)
        kept = Vt[s >= threshold].T
        step = -kept @ np.linalg.lstsq((J * POSITION_FIRST[:, None] / self.column_scale)
                                       @ kept, r * POSITION_FIRST, rcond=None)[0]
        return step / self.column_scale

    def blocked(self, q, step):
        """Joints at a limit that ``step`` (either scaling) would push beyond it."""
        return ((q <= self.low) & (step < 0)) | ((q >= self.high) & (step > 0))

    def nearest(self, q, r, max_iterations: int):
        """Move a solution towards q_c along the null space of J, re-reaching the pose."""
        def distance(x):
            return np.linalg.norm((x - self.q_c) * self.column_scale)

        for _ in range(30):
            pose, _ = self.state(q)
            Jw = self.weighted_jacobian(pose, q)
            _, s, Vt = np.linalg.svd(Jw)
            null = Vt[int(np.sum(s > 1e-6 * s[0])):].T
            pull = null @ (null.T @ ((self.q_c - q) * self.column_scale))
            if np.linalg.norm(pull) < 1e-9:
                break
            for alpha in (1.0, 0.5, 0.25, 0.1):
                moved, moved_r = self.descend(q + alpha * pull / self.column_scale,
                                              max_iterations)
                if self.reached(moved_r, REACHED) and distance(moved) < distance(q) - 1e-12:
                    q, r = moved, moved_r
                    break
            else:
                break
        return q, r


def compensate(compiled: CompiledModel, jacobian: CompiledJacobian, q_c, errors,
               max_iterations: int = 50, tolerance: float = TOLERANCE,
               singular_threshold: float = SINGULAR_THRESHOLD,
               radius: float = SEARCH_RADIUS) -> CompensationResult:
    """Joint values q (SI, (N,)) nearest q_c at which the actual robot reaches its pose."""
    robot = compiled.robot
    if jacobian.wrt != 'joints':
        raise ValueError('compensation needs the joint Jacobian (jacobians.load_joint_jacobian)')
    q_c = np.asarray(q_c, dtype=float)
    if q_c.shape != (robot.dof,) or not np.all(np.isfinite(q_c)):
        raise ValueError(f'commanded joint values must be {robot.dof} finite numbers')
    errors = ErrorValues.of(robot.layout, errors).vector
    search = _Search(compiled, jacobian, q_c, errors, tolerance)
    pose, _ = search.state(q_c)
    smallest = float(np.linalg.svd(search.weighted_jacobian(pose, q_c),
                                   compute_uv=False)[-1])

    def within(q):
        # Away from singularities the solution found is the regular continuation of
        # q_c, however large the errors; near one, only solutions within the radius
        # count (farther ones are flips). A redundant arm's self-motion is free.
        return search.redundant or smallest >= singular_threshold or \
            bool(np.abs((q - q_c) * search.column_scale).max() <= radius)

    if robot.dof < 6:
        # Fewer than six joints reach only the poses they span: position first, what
        # is left over stays in orientation; nothing to search for.
        best_q, best_r = search.truncated(q_c, max_iterations, singular_threshold)
    else:
        best_q, best_r = search.run(q_c, max_iterations)
    if robot.dof >= 6 and not (search.reached(best_r, REACHED) and within(best_q)):
        # Restarts near q_c: at a singularity the lost direction is invisible to J.
        rng = np.random.default_rng(0)
        solutions = []
        for scale in (0.02, 0.05, 0.1, radius):
            for _ in range(2):
                offset = rng.uniform(-scale, scale, robot.dof) / search.column_scale
                q, r = search.run(q_c + offset, max_iterations)
                if search.reached(r, REACHED) and within(q):
                    solutions.append((np.linalg.norm((q - q_c) * search.column_scale),
                                      q, r))
            if solutions:
                break
        if solutions:
            _, best_q, best_r = min(solutions, key=lambda item: item[0])
        else:
            best_q, best_r = search.truncated(q_c, max_iterations, singular_threshold)
            # The best within the radius: damped least squares held inside it.
            box = radius / search.column_scale
            low, high = search.low, search.high
            search.low, search.high = np.maximum(low, q_c - box), np.minimum(high, q_c + box)
            q, r = search.descend(q_c, max_iterations)
            search.low, search.high = low, high
            if np.linalg.norm(r * search.weights * POSITION_FIRST) < \
                    np.linalg.norm(best_r * search.weights * POSITION_FIRST):
                best_q, best_r = q, r
    return CompensationResult(
        q=best_q, residual_position=float(np.linalg.norm(best_r[:3])),
        residual_orientation=float(np.linalg.norm(best_r[3:])),
        iterations=search.evaluations,
        converged=bool(search.reached(best_r, REACHED) and within(best_q)),
        near_singular=bool(smallest < singular_threshold),
        smallest_singular_value=smallest)

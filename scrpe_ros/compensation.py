"""
Joint-command compensation: make the actual robot reach the nominal pose.

Given commanded joint values q_c, which the nominal model takes to the pose
P = 0T_N(q_c), and the error parameters, find q such that the derived model of the
actual robot, 0T_N(q) + dT(q, errors) (Eqs. 13-14), reaches P. Newton iteration on the
derived model,

    q <- q - J(q)^+ r(q),    r = (p(q) - p_P, log(R(q) R_P^T)),

where J is the Jacobian of (position, rotation vector) of the model pose with respect
to q (:func:`scrpe_ros.jacobians.load_joint_jacobian`). J only steers the iteration: the
residual, and so the answer, is that of ``compiled`` (use the second-order model: its
O(eps^3) model error, ~1e-9 m for mm/mrad errors, is far below anything measurable); a
first-order J still converges in a few steps, because it differs from the exact one by
O(eps).

Rows are weighted as (position / L, rotation) with L the robot's reach (prismatic
columns times L), so the singular values of the weighted J are dimensionless. Below
``singular_threshold`` the configuration is reported near-singular, and the steps
leave out those directions (truncated pseudo-inverse): the result is the best q near
q_c, and the part of the pose error along the lost directions stays in the reported
residual instead of being chased through the singularity. Within the remaining
directions the step puts position first, so what cannot be reached is left
mostly in orientation. Joints with ``limits`` in the robot file stay within them
(each trial q is clipped to the limits; what the clipping costs stays in the
residual).
"""

from dataclasses import dataclass

import numpy as np

from .compiled import CompiledModel
from .jacobians import CompiledJacobian, pose_jacobian
from .rotations import orthonormalize, rotation_log

#: Weighted smallest singular value of J below which a configuration is near-singular.
SINGULAR_THRESHOLD = 1e-2
#: Row weights (per m, per rad) of the step within the well-conditioned directions.
POSITION_FIRST = np.array([1e3] * 3 + [1.0] * 3)
#: Residual at which the iteration stops: metres and radians.
TOLERANCE = 1e-12


@dataclass
class CompensationResult:
    """
    Compensated joint values (SI) and what the model says they achieve.

    ``residual_position`` (m) and ``residual_orientation`` (rad) are the distance of
    the model's actual pose at ``q`` from the nominal pose of q_c. ``converged``: the
    residual fell below the tolerance (a robot with fewer than six joints reaches
    only the poses its joints span: then ``converged`` is False and the residual is
    the least-squares one). ``near_singular``: the weighted J had a
    singular value below the threshold on the way (``smallest_singular_value`` is the
    smallest seen); q may then be far from q_c (a wrist flip), or the pose out of
    reach, as the residual says.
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


def _step(J, r, weights, column_scale, singular_threshold) -> np.ndarray:
    """Return the Newton step -J^+ r, truncated below the threshold, position first."""
    _, s, Vt = np.linalg.svd(J * weights[:, None] / column_scale[None, :],
                             full_matrices=False)
    # Joint directions below the threshold are left alone: following them would
    # take joint motions of order residual / s, a wrist flip for a 1 mrad error.
    # In the rest, position comes first (where not all of the pose can be
    # reached, what is left over is orientation).
    kept = Vt[s >= singular_threshold].T
    step = -kept @ np.linalg.lstsq((J * POSITION_FIRST[:, None] / column_scale) @ kept,
                                   r * POSITION_FIRST, rcond=None)[0]
    return step / column_scale


def compensate(compiled: CompiledModel, jacobian: CompiledJacobian, q_c, errors,
               max_iterations: int = 30, tolerance: float = TOLERANCE,
               singular_threshold: float = SINGULAR_THRESHOLD) -> CompensationResult:
    """Joint values q (SI, (N,)) at which the actual robot reaches the pose of q_c."""
    robot = compiled.robot
    if jacobian.wrt != 'joints':
        raise ValueError('compensation needs the joint Jacobian (jacobians.load_joint_jacobian)')
    q_c = np.asarray(q_c, dtype=float)
    if q_c.shape != (robot.dof,) or not np.all(np.isfinite(q_c)):
        raise ValueError(f'commanded joint values must be {robot.dof} finite numbers')
    errors = np.asarray(errors, dtype=float)
    length = robot.reach
    weights = np.array([1 / length] * 3 + [1.0] * 3)
    column_scale = np.array([1.0 if j.revolute else 1 / length for j in robot.joints])
    target, _ = compiled.pose_and_delta(q_c)

    def state(q):
        T, dT = compiled.pose_and_delta(q, errors)
        pose = T + dT
        return pose, pose_residual(pose, target)

    limits = [j.limits or (-np.inf, np.inf) for j in robot.joints]
    low, high = np.array(limits).T

    q = q_c.copy()
    pose, r = state(q)
    size = np.linalg.norm(r * weights)
    smallest = np.inf
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        if np.linalg.norm(r[:3]) < tolerance and np.linalg.norm(r[3:]) < tolerance:
            iterations -= 1
            break
        J = pose_jacobian(pose, jacobian.derivatives(q, errors))
        smallest = min(smallest, np.linalg.svd(J * weights[:, None] / column_scale[None, :],
                                               compute_uv=False)[-1])
        step = _step(J, r, weights, column_scale, singular_threshold)
        # A joint at its limit that the step would push beyond is held there, and
        # the others take over what it cannot do.
        blocked = ((q <= low) & (step < 0)) | ((q >= high) & (step > 0))
        if blocked.any():
            step = _step(J * ~blocked, r, weights, column_scale, singular_threshold)
        for _ in range(40):
            trial_q = np.clip(q + step, low, high)
            trial_pose, trial_r = state(trial_q)
            trial_size = np.linalg.norm(trial_r * weights)
            if trial_size < size:
                break
            step = step / 2
        else:
            break
        q, pose, r, size = trial_q, trial_pose, trial_r, trial_size
    converged = np.linalg.norm(r[:3]) < tolerance and np.linalg.norm(r[3:]) < tolerance
    return CompensationResult(
        q=q, residual_position=float(np.linalg.norm(r[:3])),
        residual_orientation=float(np.linalg.norm(r[3:])), iterations=iterations,
        converged=bool(converged), near_singular=bool(smallest < singular_threshold),
        smallest_singular_value=float(smallest))

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Compiled Jacobians of the derived model, for calibration and compensation.

The pose of the model is P(q, errors) = 0T_N + dT (Eqs. 2, 14). Its derivatives are
taken symbolically (SymEngine) from the same expressions the compiled model is
printed from (:func:`scrpe_ros.symbolic.motion.derive_motion_outputs`), put on a tape
(:mod:`scrpe_ros.evaluation.tape`) by :mod:`scrpe_ros.symbolic.build` and compiled, so the
Jacobians are those of the derived model itself, not finite differences.

Call convention (as for :mod:`scrpe_ros.evaluation.compiled`):

    D = jacobian.derivatives(q, errors)

``q`` SI, shape (N,) or (M, N); ``errors`` SI, (N, 5) or (5N + 12,) as for
:mod:`scrpe_ros.evaluation.compiled`. ``D`` has shape (..., 3, 4, K): the derivative of the top
three rows of P with respect to the K variables, which are the 5N + 12 errors of the
full error vector for :func:`load_error_jacobian` (Dtheta1, Dd1, Da1, Dalpha1, Dbeta1,
Dtheta2, ..., DbetaN, then the base's x, y, z, rx, ry, rz and the tool's; names from
:func:`parameter_names`: theta1 ... betaN, base_x ... base_rz, tool_x ... tool_rz),
or the N joint values for :func:`load_joint_jacobian`. :func:`pose_jacobian` turns D
into the 6 x K Jacobian of
(position, rotation vector in base coordinates).

For the first-order model the error Jacobian does not depend on the errors; for the
second-order model it does, which is why it takes them.
"""

from functools import partial
from typing import List, Optional, Sequence

import numpy as np

from .compiled import full_vector, joint_array, joint_offsets, joint_prologue, native_backend
from .native import stage_programs
from .tape import compile_functions, python_source, split_stages
from ..model.description import RobotDescription
from ..model.rotations import orthonormalize

#: Which variables a Jacobian is taken with respect to.
VARIABLES = ('errors', 'joints')


def parameter_names(robot: RobotDescription) -> List[str]:
    """
    Names of the 5N + 12 error parameters in Jacobian column order.

    theta1, d1, ... betaN, base_x, ..., base_rz, tool_x, ..., tool_rz
    (:attr:`scrpe_ros.model.error_layout.ErrorLayout.names`).
    """
    return list(robot.layout.names)


def parameter_index(name: str, robot: RobotDescription) -> int:
    """
    Column of the error parameter ``name``; ValueError if unknown.

    ``theta3``, ``Da2``, ``base_z``, or ``JOINT.PARAM`` with the robot's joint name
    (``arm_5_joint.alpha``: the alpha error of that joint); :meth:`ErrorLayout.index`.
    """
    return robot.layout.index(name)


class CompiledJacobian:
    """
    Derivatives of the model pose 0T_N + dT (see the module docstring).

    ``backend`` as for :class:`scrpe_ros.evaluation.compiled.CompiledModel`: the native path
    computes the error-only part of the tape once per error vector, the Python path
    prints the whole tape as NumPy code; the attribute says which runs.
    """

    def __init__(self, robot: RobotDescription, order: int, wrt: str, tape: dict,
                 joint_names: Sequence[str], error_names: Sequence[str],
                 backend: Optional[str] = None):
        self.robot = robot
        self.order = order
        self.wrt = wrt
        self.tape = tape
        self.joint_names = tuple(joint_names)
        self.error_names = tuple(error_names)
        self.columns = len(error_names) if wrt == 'errors' else len(joint_names)
        native = native_backend(backend)
        self.backend = 'python' if native is None else 'native'
        self._native = None
        if native is not None:
            early, late, exported = split_stages(tape, self.error_names)
            self._native = native.Model(
                *stage_programs(native, self.joint_names, joint_offsets(robot),
                                self.error_names, early, late, exported, tape['outputs']),
                pose=False, joints=partial(joint_array, dof=robot.dof),
                errors=partial(full_vector, layout=robot.layout),
                link_shape=robot.layout.link_shape)
            return
        self._vector = compile_functions({'jacobian': python_source(
            tape, 'jacobian', jacobian_prologue(robot, joint_names, error_names),
            vector=True)})['jacobian']

    def derivatives(self, q, errors=None) -> np.ndarray:
        """dP/dx for the top rows of the pose, shape (..., 3, 4, K)."""
        q = joint_array(q, self.robot.dof)
        block = np.atleast_2d(q)
        if self._native is not None:
            out = self._native.outputs(block, errors)
        else:
            e = full_vector(errors, layout=self.robot.layout)
            out = np.empty((block.shape[0], 12 * self.columns))
            for k, column in enumerate(self._vector(np.ascontiguousarray(block.T),
                                                    e.tolist())):
                out[:, k] = column
        out = out.reshape(block.shape[0], self.columns, 3, 4).transpose(0, 2, 3, 1)
        return out[0] if q.ndim == 1 else out


def jacobian_prologue(robot: RobotDescription, joint_names, error_names) -> List[str]:
    """Bind the tape's inputs: DH variable = q + offset, errors from the flat list."""
    return joint_prologue(robot, joint_names) + [f'{name} = e[{k}]'
                                                 for k, name in enumerate(error_names)]


def pose_jacobian(pose: np.ndarray, derivatives: np.ndarray) -> np.ndarray:
    """
    Jacobian of (position, rotation vector) from derivatives of the pose's top rows.

    ``pose``: (..., 4, 4) (its rotation is orthonormalised first); ``derivatives``:
    (..., 3, 4, K). Returns (..., 6, K): rows 0-2 the position derivative, rows 3-5
    the angular rate in base coordinates, vee of the skew part of (dR/dx) R^T.
    """
    R = orthonormalize(pose[..., :3, :3])
    dR = derivatives[..., :3, :3, :]
    # W[..., i, j, k] = sum_l dR[..., i, l, k] R[..., j, l]
    W = np.einsum('...ilk,...jl->...ijk', dR, R)
    omega = 0.5 * np.stack([W[..., 2, 1, :] - W[..., 1, 2, :],
                            W[..., 0, 2, :] - W[..., 2, 0, :],
                            W[..., 1, 0, :] - W[..., 0, 1, :]], axis=-2)
    return np.concatenate([derivatives[..., :3, 3, :], omega], axis=-2)

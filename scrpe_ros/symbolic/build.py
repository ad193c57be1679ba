# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Build the compiled programs (tapes) from the derived symbolic model.

:func:`build_compiled_model` is the model the node, bags and the command line evaluate;
:func:`build_error_jacobian` and :func:`build_joint_jacobian` its derivatives. Everything here
needs SymEngine; :mod:`scrpe_ros.model_loading` loads the results through the cache.
"""

import symengine as se

from .motion import derive_motion_outputs, derive_motion_parts
from .tapes import build_tape, gradient_tape
from ..evaluation.compiled import CompiledModel
from ..evaluation.jacobians import CompiledJacobian, VARIABLES
from ..model.description import RobotDescription


def build_compiled_model(robot: RobotDescription, order: int = 2) -> CompiledModel:
    """
    Compile the derived model of ``robot``: the one the node, bags and CLI evaluate.

    The expressions are those of :func:`scrpe_ros.symbolic.motion.derive_motion_outputs` (the
    symbolic model in differential-motion form, lengths in SI); SymEngine's
    common-subexpression elimination makes the tape (205 temporaries for PUMA 600,
    second order).
    """
    outputs, joint_names, error_names = derive_motion_outputs(robot, order)
    return CompiledModel(robot, order, build_tape(outputs, joint_names + error_names),
                         joint_names, error_names)


def build_programs(robot: RobotDescription, order: int, items, subs=None) -> dict:
    """
    Straight-line programs of the matrices ``items`` (T0N, dT1, dT2, dT), for printing.

    Derived with the compiled model (:func:`derive_motion_parts`: the same expressions
    for T0N and dT), each a tape over the joint variables and errors with 12 outputs
    (top three rows, row-major), lengths in SI. ``subs`` ({name: number}, SI) fixes
    joint variables or errors before the elimination. Returns {item: tape}.
    """
    if order == 1 and 'dT2' in items:
        raise ValueError('dT2 needs a second-order model (--order 2)')
    parts, joint_names, error_names = derive_motion_parts(robot, order)
    values = {se.Symbol(name): se.sympify(value) for name, value in (subs or {}).items()}
    return {item: build_tape([e.xreplace(values) if values else e for e in parts[item]],
                             joint_names + error_names) for item in items}


def _compile(robot: RobotDescription, order: int, wrt: str) -> CompiledJacobian:
    """Differentiate the compiled model's program (reverse mode) and compile that."""
    if wrt not in VARIABLES:
        raise ValueError(f'wrt must be one of {", ".join(VARIABLES)}, got {wrt!r}')
    outputs, joint_names, error_names = derive_motion_outputs(robot, order)
    pose, delta = outputs[:12], outputs[12:]
    if wrt == 'errors':
        # 0T_N does not depend on the errors.
        entries, variables = delta, error_names
    else:
        entries, variables = [p + d for p, d in zip(pose, delta)], joint_names
    tape = gradient_tape(entries, joint_names + error_names, variables)
    return CompiledJacobian(robot, order, wrt, tape, joint_names, error_names)


def build_error_jacobian(robot: RobotDescription, order: int = 1) -> CompiledJacobian:
    """Compiled d(0T_N + dT)/d(errors) of the derived model of ``robot``."""
    return _compile(robot, order, 'errors')


def build_joint_jacobian(robot: RobotDescription, order: int = 1) -> CompiledJacobian:
    """Compiled d(0T_N + dT)/dq of the derived model of ``robot``."""
    return _compile(robot, order, 'joints')

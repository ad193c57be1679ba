# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
From a robot description to a symbolic or compiled model, through the cache.

The one place the command line, the node, bag processing and calibration get their
models from, so that they all evaluate the same compiled expressions.

The compiled model is printed from the derived symbolic model
(:func:`scrpe_ros.symbolic.build.build_compiled_model`), and so are its Jacobians for
calibration and compensation; the printable model comes from
:func:`scrpe_ros.symbolic.model.derive_error_model`. All go through the model cache
(:mod:`scrpe_ros.evaluation.cache`) unless ``use_cache`` is false. A cache hit of the compiled
model or of a Jacobian needs neither SymPy nor SymEngine, so a warm process that
evaluates, corrects, compensates or identifies starts quickly.
"""

import contextlib
from typing import Callable, ContextManager, Optional

from .evaluation.cache import cached, compiled_from_payload, compiled_payload, \
    jacobian_from_payload, jacobian_payload
from .evaluation.compiled import CompiledModel
from .evaluation.jacobians import CompiledJacobian
from .model.description import RobotDescription


def _no_progress(what: str) -> ContextManager:
    return contextlib.nullcontext()


#: Makes the context a derivation runs in, given a one-line description of it; the
#: command line sets it to show progress on a terminal (:func:`set_derivation_progress`).
_progress: Callable[[str], ContextManager] = _no_progress


def set_derivation_progress(factory: Callable[[str], ContextManager]) -> None:
    """Run every derivation inside ``factory(description)`` (the command line's progress)."""
    global _progress
    _progress = factory


def _deriving(what: str, robot: RobotDescription, order: int, build: Callable):
    with _progress(f'deriving the order-{order} {what} of {robot.name} '
                   f'({robot.dof} joints)'):
        return build()


def load_symbolic_model(robot: RobotDescription, order: int = 2,
                        simplify: Optional[str] = None, cache_dir: Optional[str] = None,
                        use_cache: bool = True, warn: Optional[Callable[[str], None]] = None):
    """
    Return the derived symbolic :class:`~scrpe_ros.symbolic.model.ErrorModel` of ``robot``.

    ``simplify`` defaults to :data:`scrpe_ros.symbolic.model.DEFAULT_SIMPLIFY`.
    """
    from .symbolic.cached_models import symbolic_from_payload, symbolic_payload
    from .symbolic.model import DEFAULT_SIMPLIFY, derive_error_model
    simplify = simplify or DEFAULT_SIMPLIFY
    if order not in (1, 2):
        raise ValueError(f'order must be 1 or 2, got {order!r}')

    def build():
        return _deriving('model', robot, order,
                         lambda: derive_error_model(robot, order, simplify))

    if not use_cache:
        return build()
    return cached(robot, 'symbolic', order, simplify, build, symbolic_payload,
                  lambda payload: symbolic_from_payload(robot, order, simplify, payload),
                  cache_dir, warn)


def load_compiled_model(robot: RobotDescription, order: int = 2,
                        cache_dir: Optional[str] = None, use_cache: bool = True,
                        warn: Optional[Callable[[str], None]] = None) -> CompiledModel:
    """
    Return the compiled model of ``robot`` (orders 1, 2), from the cache if there.

    ``warn`` receives one line per cache problem (default: standard error).
    """
    if order not in (1, 2):
        raise ValueError(f'order must be 1 or 2, got {order!r}')

    def build():
        from .symbolic.build import build_compiled_model
        return _deriving('compiled model', robot, order,
                         lambda: build_compiled_model(robot, order))

    if not use_cache:
        return build()
    return cached(robot, 'compiled', order, None, build, compiled_payload,
                  lambda payload: compiled_from_payload(robot, order, payload),
                  cache_dir, warn)


def _load_jacobian(robot: RobotDescription, order: int, wrt: str,
                   cache_dir: Optional[str], use_cache: bool,
                   warn: Optional[Callable[[str], None]],
                   compiled: Optional[CompiledModel] = None) -> CompiledJacobian:
    """
    Load the Jacobian ``wrt`` errors or joints, through the cache like the model.

    ``compiled``: the caller's compiled model of the same robot and order, if it has
    loaded one (it is not loaded a second time to check the Jacobian against).
    """
    if order not in (1, 2):
        raise ValueError(f'order must be 1 or 2, got {order!r}')

    def build():
        from .symbolic.build import build_error_jacobian, build_joint_jacobian
        build_jacobian = build_error_jacobian if wrt == 'errors' else build_joint_jacobian
        what = 'error Jacobian' if wrt == 'errors' else 'joint Jacobian'
        return _deriving(what, robot, order, lambda: build_jacobian(robot, order))

    if not use_cache:
        return build()
    # A cached Jacobian is checked against the compiled model of the same order, so
    # that one is loaded (and cached) first, also when the Jacobian is built: a warm
    # start then finds both.
    if compiled is None or compiled.robot is not robot or compiled.order != order:
        compiled = load_compiled_model(robot, order, cache_dir=cache_dir, warn=warn)
    return cached(robot, f'{wrt}-jacobian', order, None, build, jacobian_payload,
                  lambda payload: jacobian_from_payload(compiled, wrt, payload),
                  cache_dir, warn)


def load_error_jacobian(robot: RobotDescription, order: int = 2,
                        cache_dir: Optional[str] = None, use_cache: bool = True,
                        warn: Optional[Callable[[str], None]] = None,
                        compiled: Optional[CompiledModel] = None) -> CompiledJacobian:
    """
    Compiled d(0T_N + dT)/d(errors) of the derived model of ``robot``, cached.

    ``compiled``: the model of ``robot`` at ``order`` already loaded, if any.
    """
    return _load_jacobian(robot, order, 'errors', cache_dir, use_cache, warn, compiled)


def load_joint_jacobian(robot: RobotDescription, order: int = 2,
                        cache_dir: Optional[str] = None, use_cache: bool = True,
                        warn: Optional[Callable[[str], None]] = None) -> CompiledJacobian:
    """Compiled d(0T_N + dT)/dq of the derived model of ``robot``, cached."""
    return _load_jacobian(robot, order, 'joints', cache_dir, use_cache, warn)

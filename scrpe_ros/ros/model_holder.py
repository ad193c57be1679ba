# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The model the node corrects with, and its replacement from a new robot_description.

:class:`ModelHolder` holds the robot, its
:class:`~scrpe_ros.correction.pose_corrector.PoseCorrector`
(the compiled model and the errors) and the compensation Jacobian (loaded beside the
executor); :class:`DescriptionLoader` imports a URDF from the ``robot_description``
topic and loads (or derives) its model on a worker thread, so that the joint states
(and Ctrl-C) never wait for it, and hands the result to the executor, where the node
installs it. Everything a new model needs is made before it replaces the old one, in
one assignment: a replacement that fails leaves the old model whole.
"""

import concurrent.futures
from dataclasses import dataclass, field, replace
import functools
import threading
from typing import Callable, Optional

from rclpy.clock import Clock, ClockType
from std_msgs.msg import String

from .worker import BoundedWorker
from ..correction.pose_corrector import PoseCorrector
from ..evaluation.compiled import CompiledModel
from ..evaluation.loaded import with_load
from ..model.description import RobotDescription
from ..model_loading import load_compiled_model, load_joint_jacobian


@dataclass(frozen=True)
class ModelSettings:
    """How models are made: ``order`` (1, 2), ``cache_dir`` ('' the default), matching."""

    order: int
    cache_dir: str
    joint_prefix: str
    max_joint_age: float


def loaded_future(jacobian: concurrent.futures.Future,
                  gravity_load: dict) -> concurrent.futures.Future:
    """Return a Future of ``jacobian``'s result with the load term (itself without one)."""
    if not gravity_load:
        return jacobian
    out = concurrent.futures.Future()

    def done(future):
        if future.exception() is not None:
            out.set_exception(future.exception())
        else:
            out.set_result(with_load(future.result(), gravity_load))
    jacobian.add_done_callback(done)
    return out


@dataclass(frozen=True)
class Model:
    """One robot's model, ready to correct: all of it or none of it is in use."""

    robot: RobotDescription
    corrector: PoseCorrector
    #: The compensation Jacobian with the load term, loading (a Future of a compiled
    #: Jacobian).
    jacobian: concurrent.futures.Future
    #: The compiled model and the Jacobian (a Future) without the load term.
    compiled: CompiledModel = None
    plain_jacobian: concurrent.futures.Future = None
    #: The load term in use, {JOINT: k SI}.
    gravity_load: dict = field(default_factory=dict)

    @property
    def facts(self) -> tuple:
        """(key, text) pairs for /diagnostics that do not change while this model runs."""
        compiled = self.corrector.compiled
        return (('robot', self.robot.name), ('order', str(compiled.order)),
                ('model_source', compiled.source))


class ModelHolder:
    """
    The node's current :class:`Model` (None until it has a robot) and how models are made.

    ``robot`` is the robot the error parameters are checked against: the model's, or,
    while a new model is being installed, the new one's.
    """

    def __init__(self, settings: ModelSettings, warn: Callable[[str], None]):
        self.settings = settings
        self._warn = warn
        self.model: Optional[Model] = None
        self.robot: Optional[RobotDescription] = None

    @property
    def corrector(self) -> Optional[PoseCorrector]:
        return None if self.model is None else self.model.corrector

    def load(self, robot: RobotDescription) -> CompiledModel:
        """Load (from the cache, else derive) the compiled model of ``robot``."""
        return load_compiled_model(robot, self.settings.order,
                                   cache_dir=self.settings.cache_dir or None, warn=self._warn)

    def make(self, robot: RobotDescription, compiled: CompiledModel, errors,
             gravity_load: Optional[dict] = None) -> Model:
        """
        Return the :class:`Model` of ``robot`` with ``errors`` (SI), not yet in use.

        ``gravity_load`` ({JOINT: k SI}, the errors file's load term) is applied to the
        corrected poses and the compensation (:func:`~scrpe_ros.evaluation.loaded.with_load`).

        The compensation Jacobian is loaded (derived, when it is not cached yet) on a
        thread of its own, so that neither start-up nor the joint states wait for it;
        the first joint command does if it comes early.
        """
        settings = self.settings
        load = dict(gravity_load or {})
        corrector = PoseCorrector(robot, with_load(compiled, load), errors,
                                  prefix=settings.joint_prefix,
                                  max_joint_age=settings.max_joint_age)
        jacobian = concurrent.futures.ThreadPoolExecutor(max_workers=1).submit(
            lambda: load_joint_jacobian(robot, 1, cache_dir=settings.cache_dir or None,
                                        warn=self._warn))
        return Model(robot, corrector, loaded_future(jacobian, load), compiled, jacobian,
                     load)

    def set_errors(self, errors, gravity_load: dict) -> None:
        """
        Correct with ``errors`` and the load term ``gravity_load`` (SI) from the next state.

        One update: the corrector takes both in one step (and the compensation its
        Jacobian with the same term); the joint states merged so far are kept.
        """
        model = self.model
        load = dict(gravity_load)
        if load == model.gravity_load:
            model.corrector.set_errors(errors)
            return
        model.corrector.set_errors(errors, with_load(model.compiled, load))
        self.model = replace(model, jacobian=loaded_future(model.plain_jacobian, load),
                             gravity_load=load)

    def use(self, model: Model) -> None:
        """Correct with ``model`` from the next joint state on."""
        self.robot = model.robot
        self.model = model

    def release(self) -> None:
        """Forget the model (lifecycle cleanup)."""
        self.model = None
        self.robot = None


class DescriptionLoader:
    """
    URDFs from ``robot_description`` -> (robot, compiled model), off the executor.

    ``import_urdf(text)`` returns the robot of a URDF (ValueError when it cannot be
    used); ``install(robot, compiled)`` runs on the executor with what the worker made
    (by a timer the worker fires: this EventsExecutor has no guard conditions). Of
    several URDFs that come during one import only the newest waits. A URDF of the
    robot already in use is not loaded again.
    """

    def __init__(self, node, holder: ModelHolder, qos,
                 import_urdf: Callable[[str], RobotDescription],
                 install: Callable[[RobotDescription, CompiledModel], None]):
        self._holder = holder
        self._import_urdf = import_urdf
        self._install = install
        self._log = node.get_logger()
        self._worker = BoundedWorker('robot_description', 1, self._failed)
        self._loaded = None
        self._lock = threading.Lock()
        self._context = node.context
        self._apply_timer = node.create_timer(0.0, self._apply, autostart=False,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.subscription = node.create_subscription(String, 'robot_description',
                                                     self._on_description, qos)

    def keeping(self) -> str:
        """Say what the node goes on with after a URDF it cannot use."""
        return 'still waiting' if self._holder.robot is None else 'keeping the current model'

    def _on_description(self, msg: String) -> None:
        """Hand a URDF to the worker (the job keeps its worker: a cleanup may replace it)."""
        worker = self._worker
        worker.submit(functools.partial(self._load, msg.data, worker))

    def _load(self, text: str, worker: BoundedWorker) -> None:
        """Import a URDF and load its model (on the worker)."""
        current = self._holder.robot
        try:
            robot = self._import_urdf(text)
        except ValueError as exc:
            self._log.error(f'{exc}; {self.keeping()}')
            return
        if current is not None and robot.structure() == current.structure() \
                and robot.joint_names == current.joint_names:
            return
        compiled = self._holder.load(robot)
        if worker.stopping():
            return
        with self._lock:
            self._loaded = (robot, compiled)
        self._apply_timer.reset()

    def _apply(self) -> None:
        """Install what the worker loaded (on the executor)."""
        self._apply_timer.cancel()
        with self._lock:
            loaded, self._loaded = self._loaded, None
        if loaded is not None:
            self._install(*loaded)

    def _failed(self, exc: BaseException) -> None:
        if self._worker.stopping() or not self._context.ok():
            return
        self._log.error(f'robot description failed: {type(exc).__name__}: {exc}; '
                        f'{self.keeping()}')

    def stop(self) -> None:
        """Stop the worker; a derivation under way is not waited for (a daemon thread)."""
        self._worker.stop(timeout=0.5)

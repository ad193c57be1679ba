# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_node``: joint states in, corrected end-effector poses out.

Subscribes ``joint_states`` (sensor_msgs/JointState, matched by joint name; extra
joints are ignored, any order) and publishes, for every usable state, with the state's
header stamp and ``frame_id`` = ``base_frame`` (each output only while it has
subscribers):

- ``~/corrected_pose`` (geometry_msgs/PoseStamped): nominal + dT (Eq. 14);
- ``~/nominal_pose`` (geometry_msgs/PoseStamped): 0T_N (Eq. 2);
- ``~/pose_error`` (geometry_msgs/TwistStamped): dp (m) and rotation vector (rad);
- ``~/error_magnitude`` (std_msgs/Float64MultiArray): [position error m,
  orientation error rad], one dimension labelled
  ``position_error_m,orientation_error_rad``.

It also subscribes ``~/joint_command`` (sensor_msgs/JointState): commanded joint values
q_c, which the nominal model takes to a pose P; it publishes
``~/compensated_joint_command`` (same type, names and stamp) with the values at which
the robot with its errors reaches P (:func:`scrpe_ros.calibration.compensation.compensate`, on the
derived model, damped least squares). A command whose pose no joint values within
0.2 rad reach is still answered, with the best q found, and a warning giving the
residual.

Once per ``status_period`` it publishes its health on ``/diagnostics``
(diagnostic_msgs/DiagnosticArray, one status ``<node name>: pose correction``; the
verdict is :mod:`scrpe_ros.correction.health`'s) and, at most ``marker_rate`` times a second,
``~/markers`` (visualization_msgs/MarkerArray: :mod:`scrpe_ros.ros.markers`).

The robot comes from ``robot`` (a robot YAML), or from ``robot_description`` (URDF
text, the chain from ``base_link`` to ``tip_link``: :mod:`scrpe_ros.urdf.urdf_import`); with
neither, the node waits for the URDF on ``robot_description`` (std_msgs/String,
reliable, transient local, as robot_state_publisher publishes it), starts correcting
when it comes, and replaces the model when a new one comes (the errors are kept when
the joint count matches, else zeroed with a warning).

It publishes the robot it runs as a robot file (YAML, its own units) on ``~/robot``
(std_msgs/String, reliable, transient local), whenever it starts with one: what
``scrpe update-errors`` and ``scrpe show-errors`` read errors files against.

The error parameters are the parameters ``errors.theta``, ``errors.d``, ``errors.a``,
``errors.alpha``, ``errors.beta`` (double arrays of length N, SI), ``errors.base``,
``errors.tool`` (double[6]: x, y, z, rx, ry, rz, SI) and the load term
``errors.gravity_load`` (double[N], k per joint, rad/N m or m/N). They change through
``~/update_error_parameters`` (rcl_interfaces/SetParametersAtomically) or the standard
parameter services, all-or-nothing, validated by :mod:`scrpe_ros.ros.parameters`.
The numbers come from :func:`scrpe_ros.model_loading.load_compiled_model` and
:class:`scrpe_ros.correction.pose_corrector.PoseCorrector`, the same path as ``scrpe bag``.

The node is wired from parts, each in a module of its own: the parameter table
(:mod:`.parameter_table`, declared by :mod:`.settings`), the model holder and the URDF
loader (:mod:`.model_holder`), the error parameters (:mod:`.error_parameters`), the
parameters that change while it runs (:mod:`.live_parameters`), the
hot path (:mod:`.joint_state_path`), the compensation of joint commands
(:mod:`.command_compensation`) and the status (:mod:`.status`). Everything but the hot
path and the compensation of a joint command runs on the executor's one thread, in the
order the events come; the slow parts (a URDF's import and model, the compensation,
writing the errors file) run on worker threads of their own
(:class:`~scrpe_ros.ros.worker.BoundedWorker`), so that the joint states never wait for
them. The managed (lifecycle) form of the node is :mod:`.lifecycle_node`.
"""

import copy
import sys
import time
import warnings

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (HistoryPolicy, QoSDurabilityPolicy, QoSPolicyKind, QoSProfile,
                       QoSReliabilityPolicy)
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from .command_compensation import CommandCompensator
from .diagnostics import DIAGNOSTICS_TOPIC
from .error_parameters import ErrorParameters, kept_load
from .joint_state_path import JointStatePath
from .later_answer import answer_later, Resender
from .live_parameters import HEALTH_SETTINGS, LiveParameters
from .markers import MarkerStream
from .messages import message_class
from .model_holder import DescriptionLoader, ModelHolder, ModelSettings
from .parameter_table import help_text, LIVE, NODE_NAME
from .parameters import (check_error_update, check_live_settings, check_settings,
                         error_values_from_parameters, LOAD_PARAMETER, parameters_from_errors,
                         UPDATE_PARAMETERS)
from .settings import declare_settings
from .spin import spin_until_shutdown
from .status import StatusReporter, ThrottledWarnings, WARNING_THROTTLE_S
from ..correction.health import HealthLimits, StreamHealth
from ..correction.outputs import OUTPUTS
from ..correction.topics import MAX_QOS_DEPTH
from ..model.description import output_frame
from ..model.errors_file import starting_values
from ..model.gravity import load_vector
from ..model.robot_file import load_robot
from ..model.yaml_files import yaml_text
from ..resources import resolve
from ..urdf.urdf_import import chain_robot

HELP = '\n' + help_text()
#: QoS of the joint_states subscription and the pose outputs can be overridden as
#: robot_state_publisher's: qos_overrides./joint_states.subscription.depth:=50,
#: qos_overrides./scrpe_node/corrected_pose.publisher.reliability:=best_effort, ...:
#: rclpy's default policies (history, depth, reliability) and durability.
OVERRIDDEN_POLICIES = (QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY,
                       QoSPolicyKind.DURABILITY)


def overridable(parameter_prefix: str) -> QoSOverridingOptions:
    """
    Return the QoS overriding options of one topic (``qos_overrides.<topic>.<kind>``).

    The overridden depth is checked (a ValueError naming the parameter): rmw refuses
    -1 or 1e11 with an RCLError, an OverflowError or a TypeError.
    """
    def check(qos: QoSProfile):
        depth = qos.depth
        if not (isinstance(depth, int) and 1 <= depth <= MAX_QOS_DEPTH):
            raise ValueError(f'{parameter_prefix}.depth is {depth}: a depth is an integer '
                             f'from 1 to {MAX_QOS_DEPTH}')
        return SetParametersResult(successful=True)
    return QoSOverridingOptions(policy_kinds=OVERRIDDEN_POLICIES, callback=check)


#: Seconds a thread holding the GIL keeps it while another waits (the node sets it).
GIL_SWITCH_INTERVAL_S = 0.0005


def joint_state_qos(depth: int) -> QoSProfile:
    """Sensor-data QoS (best effort, volatile, keep last ``depth``) for joint states."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=QoSReliabilityPolicy.BEST_EFFORT,
                      durability=QoSDurabilityPolicy.VOLATILE)


#: The URDF topic, as robot_state_publisher publishes it: reliable, transient local.
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=QoSReliabilityPolicy.RELIABLE,
                             durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
#: The outputs: reliable, keep last 10.
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.VOLATILE)
#: The update service's requests: reliable, and all of them kept until taken. The
#: services' default (keep last 10) drops requests when more than ten callers send at
#: once (fifty ``scrpe update-errors``, say), and a dropped request is a
#: caller that times out.
UPDATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                        reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.VOLATILE)
#: Publisher events the node does not handle (the other side reports a QoS mismatch).
QUIET = PublisherEventCallbacks(use_default_callbacks=False)


def error_parameters(robot, errors, gravity_load: dict) -> list:
    """
    Return the errors.* parameters of ``errors`` (SI, or {name: values}) and the load term.

    ``errors`` None: the load term (``errors.gravity_load``) only.
    """
    values = {} if errors is None else errors if isinstance(errors, dict) \
        else parameters_from_errors(errors, robot.layout, frames=True)
    values = {**values, LOAD_PARAMETER: load_vector(robot, gravity_load).tolist()}
    return [Parameter(name, Parameter.Type.DOUBLE_ARRAY, v) for name, v in values.items()]


def error_descriptor(description: str) -> ParameterDescriptor:
    """Return the descriptor of an error parameter: settable at run time."""
    return ParameterDescriptor(description=description, read_only=False)


class ScrpeNode(LiveParameters, Node):
    """
    The online pose corrector (see the module docstring for its interface).

    It wires its parts: ``_holder`` (the model), ``_errors`` (errors.*), ``_path``
    (the joint-state hot path), ``_status`` (the status report), ``_compensator``
    (joint commands, compensated on a worker) and, without a robot parameter,
    ``_descriptions`` (URDFs from the topic).
    """

    #: Whether the constructor brings everything up (the lifecycle node: on_configure).
    BRING_UP_AT_START = True

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        declare_settings(self, UPDATE_PARAMETERS)
        self.add_pre_set_parameters_callback(self._as_doubles)
        self._log = self.get_logger()
        # Every service's answers are sent again while rmw drops them (later_answer.py).
        self._resender = Resender(self._log)
        self._answer_later_all()
        self._active = self.BRING_UP_AT_START
        self._kept = self._entity_ids()
        # A lifecycle configure after a cleanup reads errors_file again.
        self._reread_errors = False
        self._holder = self._errors = self._path = None
        self._compensator = self._descriptions = None
        self._callbacks_added = False
        if self.BRING_UP_AT_START:
            self._bring_up()

    # What the node corrects with, as the tests read it.
    @property
    def _robot(self):
        return None if self._holder is None else self._holder.robot

    @property
    def _corrector(self):
        return None if self._holder is None else self._holder.corrector

    @property
    def _jacobian(self):
        model = None if self._holder is None else self._holder.model
        return None if model is None else model.jacobian

    @property
    def _plan(self) -> tuple:
        return () if self._path is None else self._path.plan

    def _value(self, name: str):
        return self.get_parameter(name).value

    def _bring_up(self) -> None:
        """
        Check the parameters, load the robot and its model, create every ROS entity.

        A ValueError (a bad parameter, robot or errors file) leaves nothing running.
        """
        value = self._value
        reason = check_settings(value('robot'), value('errors_file'),
                                value('persist_errors'), value('max_error_length'),
                                value('max_error_angle'), value('robot_description')) \
            or check_live_settings({name: value(name) for name in LIVE})
        if reason:
            raise ValueError(reason)
        self._problems = ThrottledWarnings(self._log, WARNING_THROTTLE_S)
        self._errors = ErrorParameters(
            self, error_descriptor,
            resolve(value('errors_file'), 'errors') if value('errors_file') else '',
            value('persist_errors'), value('max_error_length'), value('max_error_angle'),
            NODE_NAME)
        reason = self._errors.persist_problem()
        if reason:
            raise ValueError(reason)
        self._holder = ModelHolder(ModelSettings(
            value('order'), value('cache_dir'), value('joint_prefix'), value('max_joint_age')),
            self._log.warning)
        self._facts = ()
        self._health = StreamHealth(self._health_limits(), time.monotonic())
        self._marker_publisher = None
        self._robot_topic = self.create_publisher(String, '~/robot', DESCRIPTION_QOS,
                                                  event_callbacks=QUIET)
        self._path = JointStatePath(self._create_outputs(), self._health, self._problems.warn,
                                    self._marker_stream_factory())
        self._path.active = self._active
        if value('robot'):
            self._install(load_robot(resolve(value('robot'), 'robots')))
        elif value('robot_description'):
            self._install(self._robot_from_urdf(value('robot_description'),
                                                'parameter robot_description'))
        self._status = StatusReporter(
            self, self._health, self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                      OUTPUT_QOS, event_callbacks=QUIET),
            value('diagnostic_updater.use_fqn'))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._callbacks_added = True
        self._update_service = self.create_service(
            SetParametersAtomically, '~/update_error_parameters',
            self._update_error_parameters, qos_profile=UPDATE_QOS)
        # An accepted update is answered once it is persisted (persist_errors), by the
        # errors file's writer thread; the executor goes on meanwhile.
        answer_later(self._update_service, self._resender)
        self._joint_states = self.create_subscription(
            JointState, 'joint_states', self._path.on_joint_state,
            joint_state_qos(value('qos_depth')), raw=True,
            qos_overriding_options=overridable(
                f'qos_overrides.{self.resolve_topic_name("joint_states")}.subscription'),
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self._compensator = CommandCompensator(self, self._holder, self.create_publisher(
            JointState, '~/compensated_joint_command', OUTPUT_QOS, event_callbacks=QUIET),
            self._problems.warn)
        self._compensator.active = self._active
        self._joint_commands = self.create_subscription(
            JointState, '~/joint_command', self._compensator.on_joint_command, OUTPUT_QOS)
        self._warn_unknown_qos_overrides()
        self._status_timer = self._create_status_timer()
        if self._holder.robot is None:
            # The URDF comes on the topic; it is imported and its model loaded beside
            # the executor, the current model correcting meanwhile.
            self._descriptions = DescriptionLoader(
                self, self._holder, DESCRIPTION_QOS,
                lambda text: self._robot_from_urdf(text, 'robot_description topic'),
                self._install_description)
            self._log.info(f'waiting for the robot description (URDF) on '
                           f'{self._descriptions.subscription.topic_name}')
            return
        self._log_ready()

    def _warn_unknown_qos_overrides(self) -> None:
        """
        Warn, naming them, of ``qos_overrides.*`` that no QoS of the node took.

        rclpy declares only the overrides of the topics and policies the node offers
        (:func:`overridable`); the others (a misspelt topic, ``deadline``) would be
        ignored without a word.
        """
        unknown = sorted(name for name in self._parameter_overrides
                         if name.startswith('qos_overrides.') and not self.has_parameter(name))
        if unknown:
            self._log.warning('unknown qos_overrides ignored (no such topic, or a policy the '
                              f'node does not override): {", ".join(unknown)}')

    def _create_outputs(self) -> tuple:
        """
        Create the publishers of the pose outputs, in ``OUTPUTS`` order.

        ``OUTPUTS`` is :data:`scrpe_ros.correction.outputs.OUTPUTS`.

        Their only QoS-event handler is "matched": an output nobody subscribes to is
        not written (a write costs time per state even with no reader). No
        handlers on the joint_states input: the other side of a QoS mismatch reports
        it anyway.
        """
        matched = self._matched_events()
        # A copy of the profile each: rclpy writes the overrides into the one it is given.
        return tuple(self.create_publisher(
            message_class(output.msgtype), '~/' + output.name, copy.copy(OUTPUT_QOS),
            event_callbacks=matched, qos_overriding_options=overridable(
                f'qos_overrides.{self.resolve_topic_name("~/" + output.name)}.publisher'))
            for output in OUTPUTS)

    def _matched_events(self) -> PublisherEventCallbacks:
        """Return the event handlers of an output: "matched" only (:meth:`_create_outputs`)."""
        return PublisherEventCallbacks(matched=self._on_output_matched,
                                       use_default_callbacks=False)

    def _marker_stream_factory(self):
        """
        Return frame -> the ~/markers stream of that frame (None without markers).

        The ~/markers publisher is made when marker_rate is over 0, and destroyed at 0.
        """
        rate, scale = self._value('marker_rate'), self._value('marker_scale')
        if rate > 0 and self._marker_publisher is None:
            self._marker_publisher = self.create_publisher(
                MarkerArray, '~/markers', OUTPUT_QOS, event_callbacks=self._matched_events())
        elif rate == 0 and self._marker_publisher is not None:
            self.destroy_publisher(self._marker_publisher)
            self._marker_publisher = None
        publisher = self._marker_publisher
        if publisher is None:
            return None
        return lambda frame: MarkerStream(publisher, frame, self.get_name(), rate, scale)

    def _health_limits(self) -> HealthLimits:
        """Return the thresholds of the verdict, as the parameters say now."""
        return HealthLimits(*(self._value(name) for name in HEALTH_SETTINGS))

    def _create_status_timer(self):
        """Return the status timer, once per status_period (as the parameter says now)."""
        # On the steady clock: with use_sim_time and no /clock, a ROS-time timer would
        # never fire, and the status line that says so would never come.
        return self.create_timer(self._value('status_period'), self._report_status,
                                 clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_output_matched(self, _info=None) -> None:
        """Refresh what the hot path writes: a subscriber came or went on an output."""
        if self._path is not None:
            self._path.refresh()

    def _robot_from_urdf(self, text: str, source: str):
        """Return the chain base_link -> tip_link of URDF text (defaults: root, leaf)."""
        return chain_robot(text, source, self._value('base_link'), self._value('tip_link'))

    def _install(self, robot, compiled=None) -> None:
        """
        Correct with ``robot`` and its model (``compiled``; None: load it now).

        The first time, the errors.* parameters are declared (errors_file, else the
        robot file's errors, else zero; overrides win). Later (a new URDF), the
        errors are kept when the joint count matches, else zeroed with a warning (the
        load term too, and when the new robot has no masses).
        The new model is made whole before it replaces the old one; on any failure
        (a ValueError that says why) the old one stays.
        """
        errors, holder = self._errors, self._holder
        previous = holder.robot
        # Read before the robot changes: a file that does not fit it leaves none set.
        reread = errors.declared and self._reread_errors
        starting, load = starting_values(robot, errors.errors_file) \
            if not errors.declared or reread else (None, None)
        if load is None:
            load = kept_load(robot, errors.current_load(previous), self._log)
        self._reread_errors = False
        holder.robot = robot  # what errors.* are checked against from here on
        try:
            if starting is not None and reread:
                self.set_parameters(error_parameters(robot, starting, load))
            elif starting is not None:
                errors.declare(robot, starting, load)
                load = errors.current_load(robot)  # an override wins
            initial = errors.values()
            zeroed = previous is not None and previous.dof != robot.dof
            if zeroed:
                initial = parameters_from_errors(None, robot.layout, frames=True)
            reason = check_error_update(initial, robot.dof, errors.max_error_length,
                                        errors.max_error_angle) \
                or errors.check_load(load_vector(robot, load).tolist(), robot)
            if reason:
                raise ValueError(f'{errors.errors_file or "the errors.* parameters"}: '
                                 f'{reason}')
            model = holder.make(robot, holder.load(robot) if compiled is None else compiled,
                                error_values_from_parameters(initial, robot.layout), load)
            frame = output_frame(robot, self._value('base_frame'))
        except BaseException:
            holder.robot = previous
            raise
        holder.use(model)
        self._path.use(model.corrector, frame)
        self._facts = model.facts + (('base_frame', frame),)
        # What clients read the node's errors files against (scrpe update-errors).
        self._robot_topic.publish(String(data=yaml_text(robot.to_yaml_dict())))
        if zeroed:
            self._log.warning(f'the new robot has {robot.dof} joints, the old one '
                              f'{previous.dof}: error parameters set to zero')
            self.set_parameters_atomically(error_parameters(robot, initial, load))
        elif load != errors.current_load(robot):  # dropped for a new robot
            self.set_parameters_atomically(error_parameters(robot, None, load))

    def _install_description(self, robot, compiled) -> None:
        """Start with, or replace the model by, a URDF's (on the executor)."""
        first = self._holder.model is None
        try:
            self._install(robot, compiled)
        except ValueError as exc:
            self._log.error(f'{exc}; {self._descriptions.keeping()}')
            return
        except Exception as exc:  # noqa: B902 (one line, the old model corrects on)
            self._log.error(f'robot description failed: {type(exc).__name__}: {exc}; '
                            f'{self._descriptions.keeping()}')
            return
        if first:
            self._log_ready()
        else:
            self._log.info(f'new robot description: robot {robot.name} ({robot.dof} '
                           'joints), model replaced')

    def _log_ready(self) -> None:
        robot = self._holder.robot
        self._log.info(
            f'ready: robot {robot.name} ({robot.dof} joints), order '
            f'{self._value("order")} ({self._holder.corrector.compiled.backend} evaluation), '
            f'errors from '
            f'{self._errors.errors_file or "parameters"}, listening on '
            f'{self._joint_states.topic_name}, outputs in frame {self._path.frame}')

    def _report_status(self) -> None:
        """Report the status (once per status_period): /diagnostics and the status line."""
        self._path.refresh()  # as a safety net for a missed "matched" event
        robot = self._holder.robot
        self._status.report(
            None if robot is None else robot.name, self._facts, self._active,
            '' if self._descriptions is None else self._descriptions.subscription.topic_name,
            self._joint_states.topic_name, self._path.ignored)

    def _set_active(self, active: bool) -> int:
        """
        Correct joint states (and commands) or ignore them (lifecycle).

        Returns how many joint states were ignored since the last change (the count
        starts again at 0).
        """
        self._active = active
        ignored = 0
        if self._path is not None:
            ignored, self._path.ignored = self._path.ignored, 0
            self._path.active = active
        if self._compensator is not None:
            self._compensator.active = active
        return ignored

    def _stop_workers(self) -> None:
        """Stop the threads: the running compensation and the errors file's write end first."""
        if self._compensator is not None:
            self._compensator.stop()
        if self._errors is not None:
            self._errors.stop()
        if self._descriptions is not None:
            self._descriptions.stop()

    def destroy_node(self):
        """Stop the workers, then the node."""
        self._stop_workers()
        self._resender.stop()
        return super().destroy_node()

    def _answer_later_all(self) -> None:
        """Send the answers of every service of the node through the resender."""
        for service in self.services:
            answer_later(service, self._resender)

    def _entity_ids(self) -> set:
        """Return the ids of the node's publishers, subscriptions, services and timers."""
        return {id(e) for e in (*self.publishers, *self.subscriptions, *self.services,
                                *self.timers)}

    def _tear_down(self) -> None:
        """Destroy what :meth:`_bring_up` made and release the model (lifecycle cleanup)."""
        self._stop_workers()
        self._compensator = self._descriptions = None
        kept = self._kept
        for entities, destroy in ((self.publishers, self.destroy_publisher),
                                  (self.subscriptions, self.destroy_subscription),
                                  (self.services, self.destroy_service),
                                  (self.timers, self.destroy_timer)):
            for entity in [e for e in entities if id(e) not in kept]:
                destroy(entity)
        if self._callbacks_added:
            self.remove_on_set_parameters_callback(self._validate_parameters)
            self.remove_post_set_parameters_callback(self._apply_parameters)
            self._callbacks_added = False
        if self._holder is not None:
            self._holder.release()
        self._path = None


def prepare_process() -> None:
    """Set what the node's process runs with (both executables)."""
    # A compensation on the command worker holds the GIL in its Python parts; a short
    # switch interval hands it to the joint-state stream sooner than the default.
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    # An override depth of 0 is refused in one line (overridable); rclpy's warning
    # before it would be a second.
    warnings.filterwarnings('ignore', message='A zero depth with KEEP_LAST',
                            category=UserWarning)


def main(args=None) -> int:
    """Run the node until Ctrl-C or SIGTERM; a bad robot or errors file exits 2."""
    prepare_process()
    return spin_until_shutdown(ScrpeNode, NODE_NAME, args, HELP)


if __name__ == '__main__':
    sys.exit(main())

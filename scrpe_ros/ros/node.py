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
the robot with its errors reaches P (:func:`scrpe_ros.compensation.compensate`, on the
derived model, damped least squares). A command whose pose no joint values within
0.2 rad reach is still answered, with the best q found, and a warning giving the
residual.

Once per ``status_period`` it publishes its health on ``/diagnostics``
(diagnostic_msgs/DiagnosticArray, one status ``<node name>: pose correction``; the
verdict is :mod:`scrpe_ros.health`'s) and, at most ``marker_rate`` times a second,
``~/markers`` (visualization_msgs/MarkerArray: :mod:`scrpe_ros.ros.markers`).

The robot comes from ``robot`` (a robot YAML), or from ``robot_description`` (URDF
text, the chain from ``base_link`` to ``tip_link``: :mod:`scrpe_ros.urdf`); with
neither, the node waits for the URDF on ``robot_description`` (std_msgs/String,
reliable, transient local, as robot_state_publisher publishes it), starts correcting
when it comes, and replaces the model when a new one comes (the errors are kept when
the joint count matches, else zeroed with a warning).

It publishes the robot it runs as a robot file (YAML, its own units) on ``~/robot``
(std_msgs/String, reliable, transient local), whenever it starts with one: what
``scrpe update-errors`` and ``scrpe show-errors`` read errors files against.

The error parameters are the parameters ``errors.theta``, ``errors.d``, ``errors.a``,
``errors.alpha``, ``errors.beta`` (double arrays of length N, SI) and ``errors.base``,
``errors.tool`` (double[6]: x, y, z, rx, ry, rz, SI). They change through
``~/update_error_parameters`` (rcl_interfaces/SetParametersAtomically) or the standard
parameter services, all-or-nothing, validated by :mod:`scrpe_ros.ros.parameters`.
The numbers come from :func:`scrpe_ros.pipeline.load_compiled_model` and
:class:`scrpe_ros.correction.PoseCorrector`, the same path as ``scrpe bag``.
"""

import concurrent.futures
import copy
import dataclasses
import functools
import math
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (HistoryPolicy, QoSDurabilityPolicy, QoSPolicyKind, QoSProfile,
                       QoSReliabilityPolicy)
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from .diagnostics import diagnostic_array, DIAGNOSTICS_TOPIC
from .markers import MarkerStream
from .messages import message_class
from .parameters import (ALL_ERROR_PARAMETERS, check_error_names, check_error_update,
                         check_settings, error_parameter_key, ERROR_PARAMETERS,
                         errors_from_parameters, FRAME_ERROR_PARAMETERS,
                         parameters_from_errors)
from .spin import accept_integers, spin_until_shutdown
from .worker import BoundedWorker
from ..cdr import JointStateDecoder, output_encoders
from ..compensation import compensate, SEARCH_RADIUS
from ..correction import BadJointState, DEFAULT_MAX_JOINT_AGE, PoseCorrector, \
    SkippedJointState, STALE
from ..files import unwritable_reason
from ..health import HealthLimits, OK, StreamHealth
from ..outputs import OUTPUTS
from ..pipeline import load_compiled_model, load_joint_jacobian
from ..resources import resolve
from ..robot import (ANGLE_KEYS, errors_file_data, load_robot, MAX_ERROR_ANGLE,
                     MAX_ERROR_LENGTH, output_frame, starting_errors, write_yaml_atomic,
                     yaml_text)
from ..urdf import chain_robot

NODE_NAME = 'scrpe_node'
HELP = f"""
usage: {NODE_NAME} --ros-args [-p robot:=ROBOT] [-p NAME:=VALUE ...] [--params-file FILE]

Joint states in (joint_states), corrected end-effector poses out (~/corrected_pose,
~/nominal_pose, ~/pose_error, ~/error_magnitude); ~/joint_command in,
~/compensated_joint_command out; service ~/update_error_parameters; health on
/diagnostics, RViz markers on ~/markers, its robot (a robot file) on ~/robot. The
pose outputs and the markers are written only while they have subscribers.

parameters (ROS units, m and rad):
  robot               robot YAML path or shipped name
  robot_description   URDF text instead of robot (with base_link, tip_link); with
                      neither, the URDF is awaited on the robot_description topic
  base_link, tip_link the chain of the URDF (default: its root and its single leaf)
  errors_file         error-parameter YAML (robot file units); seeds errors.*; one
                      made for another robot (its fingerprint) is refused
  order               model order, 1 or 2 (default 2)
  cache_dir           model cache directory (default: the user cache)
  base_frame          frame_id of every output (default: the robot's base frame, the
                      robot file's frames.base or the URDF's base link, else base_link)
  joint_prefix        prepended to the robot's joint names when matching
  max_joint_age       joint states merge by name (robot_state_publisher's rule); a
                      merged state with a joint value older than this is stale, s
                      (default {DEFAULT_MAX_JOINT_AGE:g})
  qos_depth           depth of the joint_states subscription (default 10)
  max_error_length    small-error bound on errors.d, errors.a, m (default {MAX_ERROR_LENGTH})
  max_error_angle     small-error bound on errors.theta/alpha/beta, rad (default {MAX_ERROR_ANGLE})
  persist_errors      write accepted updates back to errors_file (default false);
                      updates are refused while it cannot be written
  status_period       seconds between status lines and /diagnostics (default 1.0)
  warn_position_error /diagnostics warns over this position error, m (default 0.005)
  warn_orientation_error
                      /diagnostics warns over this orientation error, rad (default 0.01)
  stale_timeout       /diagnostics warns after this long without a usable state, s (default 1.0)
  marker_rate         most ~/markers messages per second, 0: none (default 10)
  marker_scale        ~/markers error arrow length per metre of error (default 100)
  diagnostic_updater.use_fqn
                      name the /diagnostics status /namespace/node (default false)
  qos_overrides./joint_states.subscription.depth|reliability|history|durability
  qos_overrides./NODE/corrected_pose.publisher....
                      QoS overrides of the input and each pose output, as
                      robot_state_publisher takes them (default: qos_depth, and
                      reliable depth 10)
  errors.theta, errors.d, errors.a, errors.alpha, errors.beta
                      the error parameters, N values each, SI
  errors.base, errors.tool
                      base and tool errors x, y, z, rx, ry, rz, SI
"""
LIFECYCLE_HELP = """
scrpe_lifecycle_node: scrpe_node as a managed node (node name scrpe_node). It starts
unconfigured; configure (lifecycle_msgs/srv/ChangeState on ~/change_state) checks the
parameters and loads the model, activate starts correcting, deactivate stops it,
cleanup releases the model. Everything else is scrpe_node's:
"""
#: QoS of the joint_states subscription and the pose outputs can be overridden as
#: robot_state_publisher's: qos_overrides./joint_states.subscription.depth:=50,
#: qos_overrides./scrpe_node/corrected_pose.publisher.reliability:=best_effort, ...:
#: rclpy's default policies (history, depth, reliability) and durability.
OVERRIDABLE = QoSOverridingOptions(policy_kinds=(
    QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY,
    QoSPolicyKind.DURABILITY))
#: The double (and double array) parameters, which integer values may set.
DOUBLE_PARAMETERS = ('max_error_length', 'max_error_angle', 'status_period', 'max_joint_age',
                     'warn_position_error', 'warn_orientation_error', 'stale_timeout',
                     'marker_rate', 'marker_scale') + ALL_ERROR_PARAMETERS
#: Seconds between two warnings about unusable joint states.
WARNING_THROTTLE_S = 5.0
#: Joint commands that wait for the command worker at most (as the topic's QoS depth).
COMMAND_DEPTH = 10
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


def _descriptor(description: str, read_only: bool = True, **ranges) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, read_only=read_only, **ranges)


def _float_range(low: float, high: float) -> dict:
    return {'floating_point_range': [FloatingPointRange(from_value=low, to_value=high,
                                                        step=0.0)]}


def _integer_range(low: int, high: int) -> dict:
    return {'integer_range': [IntegerRange(from_value=low, to_value=high, step=1)]}


class ThrottledWarnings:
    """
    Log each distinct warning at most once per ``period`` s (steady time).

    rclpy throttles per call site: a second problem within the period (a missing
    joint after a NaN) would never be named.
    """

    #: Distinct messages remembered; beyond, the memory starts again.
    LIMIT = 64

    def __init__(self, logger, period: float):
        self._logger = logger
        self._period = period
        self._last = {}

    def warn(self, message: str) -> None:
        now = time.monotonic()
        last = self._last.get(message)
        if last is not None and now - last < self._period:
            return
        if len(self._last) >= self.LIMIT:
            self._last.clear()
        self._last[message] = now
        self._logger.warning(message)


class ScrpeNode(Node):
    """The online pose corrector (see the module docstring for its interface)."""

    #: Whether the constructor brings everything up (the lifecycle node: on_configure).
    BRING_UP_AT_START = True

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._declare_settings()
        self._declare_monitoring()
        self._log = self.get_logger()
        self._active = self.BRING_UP_AT_START
        self._kept = self._entity_ids()
        # errors.* are declared once (the first robot's) and outlive a lifecycle cleanup.
        self._errors_declared = False
        self._reread_errors = False
        if self.BRING_UP_AT_START:
            self._bring_up()

    def _bring_up(self) -> None:
        """
        Check the parameters, load the robot and its model, create every ROS entity.

        A ValueError (a bad parameter, robot or errors file) leaves nothing running.
        """
        value = self._value
        reason = check_settings(value('robot'), value('errors_file'),
                                value('persist_errors'), value('max_error_length'),
                                value('max_error_angle'), value('robot_description'))
        if reason:
            raise ValueError(reason)
        self._problems = ThrottledWarnings(self._log, WARNING_THROTTLE_S)
        self._max_error_length = value('max_error_length')
        self._max_error_angle = value('max_error_angle')
        self._errors_file = (resolve(value('errors_file'), 'errors')
                             if value('errors_file') else '')
        self._persist = value('persist_errors')
        reason = self._persist_problem()
        if reason:
            raise ValueError(reason)
        self._robot = None
        self._corrector = None
        self._jacobian = None
        self._facts = ()
        self._outputs = ()
        self._steps = ()
        self._marker_stream = None
        self._frame = ''
        self._decode = JointStateDecoder()
        self._health = StreamHealth(HealthLimits(
            value('warn_position_error'), value('warn_orientation_error'),
            value('stale_timeout')), time.monotonic())
        self._robot_topic = self.create_publisher(
            String, '~/robot', DESCRIPTION_QOS,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        if value('robot'):
            self._start(load_robot(resolve(value('robot'), 'robots')))
        elif value('robot_description'):
            self._start(self._robot_from_urdf(value('robot_description'),
                                              'parameter robot_description'))

        # The outputs' only QoS-event handler is "matched": an output nobody subscribes
        # to is not written (a write costs 10-20 us per state here even with no reader).
        # No handlers on the joint_states input: the other side of a QoS mismatch
        # reports it anyway.
        matched = PublisherEventCallbacks(matched=self._on_matched,
                                          use_default_callbacks=False)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self._outputs = tuple(
            # A copy each: rclpy writes the overrides into the profile it is given.
            self.create_publisher(message_class(output.msgtype), '~/' + output.name,
                                  copy.copy(OUTPUT_QOS), event_callbacks=matched,
                                  qos_overriding_options=OVERRIDABLE)
            for output in OUTPUTS)
        self._plan = ()
        self._diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                  OUTPUT_QOS, event_callbacks=quiet)
        self._markers = None
        self._marker_publisher = None
        if value('marker_rate') > 0:
            self._marker_publisher = self.create_publisher(
                MarkerArray, '~/markers', OUTPUT_QOS, event_callbacks=matched)
        self._label_outputs(self._robot)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._callbacks_added = True
        self._update_service = self.create_service(
            SetParametersAtomically, '~/update_error_parameters',
            self._update_error_parameters)
        self._joint_states = self.create_subscription(
            JointState, 'joint_states', self._on_joint_state,
            joint_state_qos(value('qos_depth')), raw=True,
            qos_overriding_options=OVERRIDABLE,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self._command_worker = BoundedWorker('joint_command', COMMAND_DEPTH,
                                             self._command_failed)
        self._compensated = self.create_publisher(
            JointState, '~/compensated_joint_command', OUTPUT_QOS, event_callbacks=quiet)
        self._joint_commands = self.create_subscription(
            JointState, '~/joint_command', self._on_joint_command, OUTPUT_QOS)
        # On the steady clock: with use_sim_time and no /clock, a ROS-time timer would
        # never fire, and the status line that says so would never come.
        self._status_timer = self.create_timer(value('status_period'), self._report_status,
                                               clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._description = None
        if self._robot is None:
            # A URDF is parsed, imported and its model loaded (derived, for a new robot)
            # on a worker of its own, so that the joint states (and Ctrl-C) never wait
            # for it; the current model corrects meanwhile. The newest URDF waits there,
            # an older waiting one is dropped. The result is applied on the executor,
            # by a timer the worker fires (this EventsExecutor has no guard conditions).
            self._description_worker = BoundedWorker('robot_description', 1,
                                                     self._description_failed)
            self._loaded = None
            self._loaded_lock = threading.Lock()
            self._apply_timer = self.create_timer(
                0.0, self._apply_loaded_description, autostart=False,
                clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._description = self.create_subscription(
                String, 'robot_description', self._on_robot_description, DESCRIPTION_QOS)
            self._log.info(f'waiting for the robot description (URDF) on '
                           f'{self._description.topic_name}')
            return
        self._log_ready()

    def _output_frame(self, robot) -> str:
        """Return the outputs' frame_id (:func:`scrpe_ros.robot.output_frame`)."""
        return output_frame(robot, self._value('base_frame'))

    def _label_outputs(self, robot) -> None:
        """
        Build the output encoders (and markers) for the frame of ``robot``.

        The outputs go out as CDR bytes made by the encoders scrpe bag writes with: the
        same bytes, without building and converting four messages a state. Their
        frame_id is fixed in the bytes, so a new robot (URDF) with another base frame
        gets new encoders.
        """
        frame = self._output_frame(robot)
        if frame == self._frame or not self._outputs:
            return
        self._frame = frame
        # Each output carries its row's slice of the pose record (the table's fields).
        self._steps = tuple((publisher, encoder.encode_one, output.start, output.stop)
                            for publisher, encoder, output in zip(
                                self._outputs, output_encoders(frame), OUTPUTS))
        if self._marker_publisher is not None:
            self._marker_stream = MarkerStream(
                self._marker_publisher, frame, self.get_name(), self._value('marker_rate'),
                self._value('marker_scale'))
        self._on_matched()

    def _entity_ids(self) -> set:
        """Return the ids of the node's publishers, subscriptions, services and timers."""
        return {id(e) for e in (*self.publishers, *self.subscriptions, *self.services,
                                *self.timers)}

    def _tear_down(self) -> None:
        """Destroy what :meth:`_bring_up` made and release the model (lifecycle cleanup)."""
        for worker in (getattr(self, '_command_worker', None),
                       getattr(self, '_description_worker', None)):
            if worker is not None:
                worker.stop(timeout=0.5)
        self._command_worker = self._description_worker = None
        kept = self._kept
        for entities, destroy in ((self.publishers, self.destroy_publisher),
                                  (self.subscriptions, self.destroy_subscription),
                                  (self.services, self.destroy_service),
                                  (self.timers, self.destroy_timer)):
            for entity in [e for e in entities if id(e) not in kept]:
                destroy(entity)
        if getattr(self, '_callbacks_added', False):
            self.remove_on_set_parameters_callback(self._validate_parameters)
            self.remove_post_set_parameters_callback(self._apply_parameters)
            self._callbacks_added = False
        self._robot = self._corrector = self._jacobian = None
        self._outputs, self._steps, self._plan, self._frame = (), (), (), ''
        self._marker_stream = self._markers = None

    def _log_ready(self) -> None:
        robot = self._robot
        self._log.info(
            f'ready: robot {robot.name} ({robot.dof} joints), order '
            f'{self._value("order")}, errors from {self._errors_file or "parameters"}, '
            f'listening on {self._joint_states.topic_name}, outputs in frame {self._frame}')

    def _robot_from_urdf(self, text: str, source: str):
        """Return the chain base_link -> tip_link of URDF text (defaults: root, leaf)."""
        return chain_robot(text, source, self._value('base_link'), self._value('tip_link'))

    def _start(self, robot, model=None) -> None:
        """
        Load the model of ``robot`` (unless given: ``model``) and start correcting with it.

        The first time, the errors.* parameters are declared (errors_file, else the
        robot file's errors, else zero; overrides win). Later (a new URDF), the
        errors are kept when the joint count matches, else zeroed with a warning.
        """
        value = self._value
        previous = self._robot
        # Read before the robot changes: a file that does not fit it leaves none set.
        # A lifecycle configure after a cleanup reads errors_file again.
        reread = self._errors_declared and self._reread_errors
        starting = starting_errors(robot, self._errors_file) \
            if not self._errors_declared or reread else None
        self._reread_errors = False
        self._robot = robot
        if starting is not None and reread:
            self.set_parameters([
                Parameter(name, Parameter.Type.DOUBLE_ARRAY, values) for name, values
                in parameters_from_errors(robot.error_vector(starting)).items()])
        elif starting is not None:
            self._declare_errors(starting)
            self._errors_declared = True
        initial = {name: value(name) for name in ALL_ERROR_PARAMETERS}
        zeroed = previous is not None and previous.dof != robot.dof
        if zeroed:
            initial = parameters_from_errors(robot.layout.zero_vector(), robot.layout)
        reason = check_error_update(initial, robot.dof, self._max_error_length,
                                    self._max_error_angle)
        if reason:
            self._robot = previous
            source = self._errors_file or 'the errors.* parameters'
            raise ValueError(f'{source}: {reason}')
        if model is None:
            model = load_compiled_model(robot, value('order'),
                                        cache_dir=value('cache_dir') or None,
                                        warn=self.get_logger().warning)
        self._corrector = PoseCorrector(robot, model, errors_from_parameters(initial),
                                        prefix=value('joint_prefix'),
                                        max_joint_age=value('max_joint_age'))
        self._label_outputs(robot)
        # What clients read the node's errors files against (scrpe update-errors).
        self._robot_topic.publish(String(data=yaml_text(robot.to_yaml_dict())))
        self._facts = (('robot', robot.name), ('order', str(model.order)),
                       ('model_source', model.source),
                       ('base_frame', self._output_frame(robot)))
        # The compensation Jacobian is loaded (derived, when it is not cached yet) beside
        # the executor, so that neither start-up nor the joint_states stream waits for
        # it; the first joint command does if it comes early.
        self._jacobian = concurrent.futures.ThreadPoolExecutor(max_workers=1).submit(
            load_joint_jacobian, robot, 1, cache_dir=value('cache_dir') or None,
            warn=self.get_logger().warning)
        if zeroed:
            self._log.warning(f'the new robot has {robot.dof} joints, the old one '
                              f'{previous.dof}: error parameters set to zero')
            self.set_parameters([Parameter(name, Parameter.Type.DOUBLE_ARRAY, values)
                                 for name, values in initial.items()])

    def _on_robot_description(self, msg: String) -> None:
        """Hand a URDF from robot_description to the description worker."""
        text = msg.data
        # The job keeps the worker it runs on: a lifecycle cleanup may replace it.
        worker = self._description_worker
        worker.submit(lambda: self._load_description(text, worker))

    def _keeping(self) -> str:
        return 'still waiting' if self._robot is None else 'keeping the current model'

    def _load_description(self, text: str, worker: BoundedWorker) -> None:
        """Import a URDF and load its model (on the description worker ``worker``)."""
        current = self._robot
        try:
            robot = self._robot_from_urdf(text, 'robot_description topic')
        except ValueError as exc:
            self._log.error(f'{exc}; {self._keeping()}')
            return
        if current is not None and robot.structure() == current.structure() \
                and robot.joint_names == current.joint_names:
            return
        model = load_compiled_model(robot, self._value('order'),
                                    cache_dir=self._value('cache_dir') or None,
                                    warn=self.get_logger().warning)
        if worker.stopping():
            return
        with self._loaded_lock:
            self._loaded = (robot, model)
        self._apply_timer.reset()

    def _apply_loaded_description(self) -> None:
        """Start with, or replace the model by, what the worker loaded (on the executor)."""
        self._apply_timer.cancel()
        with self._loaded_lock:
            loaded, self._loaded = self._loaded, None
        if loaded is None:
            return
        robot, model = loaded
        current = self._robot
        try:
            self._start(robot, model)
        except ValueError as exc:
            self._log.error(f'{exc}; {self._keeping()}')
            return
        if current is None:
            self._log_ready()
        else:
            self._log.info(f'new robot description: robot {robot.name} ({robot.dof} '
                           'joints), model replaced')

    def _description_failed(self, exc: BaseException) -> None:
        worker = self._description_worker
        if worker is None or worker.stopping() or not self.context.ok():
            return
        self._log.error(f'robot description failed: {type(exc).__name__}: {exc}; '
                        f'{self._keeping()}')

    def _value(self, name: str):
        return self.get_parameter(name).value

    def _declare_settings(self) -> None:
        accept_integers(self, DOUBLE_PARAMETERS)
        self.declare_parameter('robot', '', _descriptor(
            'Robot YAML path, or the name of a shipped robot (puma600, ur5e, ...).'))
        self.declare_parameter('robot_description', '', _descriptor(
            'URDF text, instead of robot: the chain from base_link to tip_link. With '
            'neither, the URDF is awaited on the robot_description topic.'))
        self.declare_parameter('base_link', '', _descriptor(
            "Base link of the URDF's chain; empty: the URDF's root link."))
        self.declare_parameter('tip_link', '', _descriptor(
            "Tip link of the URDF's chain; empty: the single leaf below base_link."))
        self.declare_parameter('errors_file', '', _descriptor(
            'Error-parameter YAML path or shipped name (robot file units); its values '
            "seed the errors.* parameters. Empty: the robot file's errors, else zero. A "
            'file made for another robot (its fingerprint) is refused.'))
        self.declare_parameter('order', 2, _descriptor(
            'Order of the error model: 1 (Eq. 15) or 2 (Eq. 15 + 16).',
            **_integer_range(1, 2)))
        self.declare_parameter('cache_dir', '', _descriptor(
            'Directory of the compiled-model cache; empty: the default.'))
        self.declare_parameter('base_frame', '', _descriptor(
            "frame_id of every output; empty: the robot's base frame (the robot file's "
            "frames.base, the URDF's base link), else base_link."))
        self.declare_parameter('joint_prefix', '', _descriptor(
            "Prepended to the robot file's joint names when matching joint states."))
        self.declare_parameter('max_joint_age', DEFAULT_MAX_JOINT_AGE, _descriptor(
            'Joint states merge by name (several publishers, e.g. an arm and a gripper); '
            'a merged state with a joint value older than this (s, header stamps) is '
            'stale: no pose, counted in /diagnostics.', **_float_range(1e-6, 3600.0)))
        self.declare_parameter('qos_depth', 10, _descriptor(
            'History depth of the best-effort joint_states subscription.',
            **_integer_range(1, 1000)))
        self.declare_parameter('max_error_length', MAX_ERROR_LENGTH, _descriptor(
            'Small-error bound for length errors (errors.d, errors.a), m.',
            **_float_range(0.0, 1.0)))
        self.declare_parameter('max_error_angle', MAX_ERROR_ANGLE, _descriptor(
            'Small-error bound for angle errors (errors.theta, alpha, beta), rad.',
            **_float_range(0.0, math.pi)))
        self.declare_parameter('persist_errors', False, _descriptor(
            'Write accepted error parameters back to errors_file (atomically); updates '
            'are refused while it cannot be written.'))
        self.declare_parameter('status_period', 1.0, _descriptor(
            'Seconds between two status lines.', **_float_range(0.01, 3600.0)))

    def _declare_monitoring(self) -> None:
        """Parameters of /diagnostics and ~/markers."""
        self.declare_parameter('warn_position_error', 0.005, _descriptor(
            '/diagnostics warns when a position error is over this, m.',
            **_float_range(0.0, 1.0)))
        self.declare_parameter('warn_orientation_error', 0.01, _descriptor(
            '/diagnostics warns when an orientation error is over this, rad.',
            **_float_range(0.0, math.pi)))
        self.declare_parameter('stale_timeout', 1.0, _descriptor(
            '/diagnostics warns when no usable joint state came for this long, s.',
            **_float_range(0.0, 3600.0)))
        self.declare_parameter('marker_rate', 10.0, _descriptor(
            'Most ~/markers messages per second; 0: no markers.',
            **_float_range(0.0, 1000.0)))
        self.declare_parameter('marker_scale', 100.0, _descriptor(
            'Length of the ~/markers error arrow per metre of position error.',
            **_float_range(0.0, 1e6)))
        self.declare_parameter('diagnostic_updater.use_fqn', False, _descriptor(
            "Name the /diagnostics status with the node's fully qualified name "
            '(/namespace/name: pose correction), as diagnostic_updater does.'))

    def _declare_errors(self, errors) -> None:
        """errors.* from the file (or zero); parameter overrides take precedence."""
        dof = self._robot.dof
        defaults = parameters_from_errors(self._robot.layout.vector(errors), self._robot.layout)
        for name in ERROR_PARAMETERS:
            key = error_parameter_key(name)
            unit = 'rad' if key in ANGLE_KEYS else 'm'
            self.declare_parameter(name, defaults[name], _descriptor(
                f'{key} errors of the {dof} links, base to tip, {unit}.', read_only=False))
        for name in FRAME_ERROR_PARAMETERS:
            self.declare_parameter(name, defaults[name], _descriptor(
                f'{error_parameter_key(name)} errors x, y, z (m), rx, ry, rz (rad): a '
                'small displacement of that frame in its own axes.', read_only=False))

    def _validate_parameters(self, parameters) -> SetParametersResult:
        """On-set callback: validation only, no side effects."""
        changes = {p.name: p.value for p in parameters if p.name in ALL_ERROR_PARAMETERS}
        if not changes:
            return SetParametersResult(successful=True)
        if self._robot is None:
            return SetParametersResult(successful=False, reason='no robot yet (waiting '
                                       'for the robot description)')
        reason = check_error_update(changes, self._robot.dof, self._max_error_length,
                                    self._max_error_angle) or self._persist_problem()
        return SetParametersResult(successful=not reason, reason=reason)

    def _apply_parameters(self, parameters) -> None:
        """Post-set callback: the validated errors.* take effect, all at once."""
        if not any(p.name in ALL_ERROR_PARAMETERS for p in parameters) \
                or self._corrector is None or self._corrector.robot is not self._robot:
            return
        errors = errors_from_parameters({name: self._value(name)
                                         for name in ALL_ERROR_PARAMETERS})
        self._corrector.set_errors(errors)
        changed = ', '.join(p.name for p in parameters if p.name in ALL_ERROR_PARAMETERS)
        self._log.info(f'error parameters updated ({changed})')
        if self._persist:
            try:
                self._write_errors(errors)
            except OSError as exc:
                self._log.error(f'{self._errors_file}: cannot write error parameters: '
                                f'{exc.strerror or exc}')

    def _persist_problem(self) -> str:
        """'' unless persist_errors is on and errors_file cannot be written (why then)."""
        if not self._persist:
            return ''
        reason = unwritable_reason(self._errors_file)
        return f'{reason}: errors could not be persisted (persist_errors)' if reason else ''

    def _write_errors(self, errors) -> None:
        robot = self._robot
        write_yaml_atomic(self._errors_file, errors_file_data(robot, errors), header=(
            f'Error parameters of {robot.name} ({robot.length_unit}, '
            f'{robot.angle_unit}), written by {NODE_NAME} on update.'))

    def _update_error_parameters(self, request, response):
        """~/update_error_parameters: errors.* only, all or nothing."""
        reason = check_error_names([p.name for p in request.parameters])
        if not reason and self._robot is None:
            reason = 'no robot yet (waiting for the robot description)'
        if reason:
            response.result = SetParametersResult(successful=False, reason=reason)
            return response
        parameters = [Parameter.from_parameter_msg(p) for p in request.parameters]
        response.result = self.set_parameters_atomically(parameters)
        return response

    def _on_joint_state(self, raw: bytes) -> None:
        """One serialised JointState in, the four outputs out as CDR bytes."""
        corrector = self._corrector
        if corrector is None or not self._active:
            return
        try:
            sec, nanosec, names, positions = self._decode(raw)
            q = corrector.merge(names, positions, sec * 1_000_000_000 + nanosec)
        except SkippedJointState as skipped:
            # A gripper's message, or a state that waits for a joint: not an error.
            if skipped.reason == STALE:
                self._health.stale()
            return
        except ValueError as exc:  # BadJointState, or bytes that do not decode
            self._health.reject()
            self._problems.warn(f'joint state ignored: {exc}')
            return
        record = corrector.record(q)
        for publish, encode, start, stop in self._plan:  # the outputs with subscribers
            publish(encode(sec, nanosec, record[start:stop]))
        now = time.monotonic()
        self._health.accept(record, now)
        if self._markers is not None:
            self._markers.offer(record, sec, nanosec, now)

    def _on_joint_command(self, msg: JointState) -> None:
        """
        ~/joint_command -> ~/compensated_joint_command (same names and stamp).

        The command is checked here and compensated on the command worker: a
        compensation takes milliseconds (near a singularity, with restarts, up to a
        second), and the joint_states stream must not wait for it.
        """
        corrector = self._corrector
        if corrector is None or not self._active:
            return
        try:
            q_c = corrector.joint_vector(msg.name, msg.position)
        except BadJointState as exc:
            self._problems.warn(f'joint command ignored: {exc}')
            return
        jacobian = self._jacobian
        if jacobian.done() and jacobian.exception() is not None:
            self._log.warning(f'joint command ignored: the compensation Jacobian could not '
                              f'be loaded ({jacobian.exception()})',
                              throttle_duration_sec=WARNING_THROTTLE_S)
            return
        job = functools.partial(self._compensate, msg, q_c, corrector, corrector.errors,
                                jacobian)
        if not self._command_worker.submit(job):
            waiting = '' if jacobian.done() else ' (the compensation Jacobian is still loading)'
            self._log.warning(
                f'joint commands come faster than they are compensated{waiting}: the '
                f'oldest waiting one was dropped ({COMMAND_DEPTH} wait at most)',
                throttle_duration_sec=WARNING_THROTTLE_S)

    def _compensate(self, msg: JointState, q_c, corrector, errors, jacobian) -> None:
        """Compensate one checked command and publish it (on the command worker)."""
        worker = self._command_worker
        while True:  # the Jacobian of a new robot may still be loading
            try:
                joint_jacobian = jacobian.result(timeout=0.2)
                break
            except concurrent.futures.TimeoutError:
                if worker.stopping():
                    return
        result = compensate(corrector.compiled, joint_jacobian, q_c, errors)
        if worker.stopping() or not self.context.ok():
            return  # shutting down: nobody to answer
        if not result.converged and corrector.compiled.robot.dof >= 6:
            self._log.warning(
                f'joint command: no joint values within {SEARCH_RADIUS:g} rad reach its pose '
                f'(smallest weighted singular value {result.smallest_singular_value:.2g}): '
                f'best joint values sent, {result.residual_position * 1e3:.3g} mm and '
                f'{result.residual_orientation * 1e3:.3g} mrad left over',
                throttle_duration_sec=WARNING_THROTTLE_S)
        out = JointState()
        out.header = msg.header
        out.name = list(msg.name)
        positions = list(msg.position)
        index = {name: k for k, name in enumerate(msg.name)}
        for name, value in zip(corrector.names, result.q):
            positions[index[name]] = float(value)
        out.position = positions
        out.velocity = list(msg.velocity)
        out.effort = list(msg.effort)
        self._compensated.publish(out)

    def _command_failed(self, exc: BaseException) -> None:
        if self._command_worker.stopping() or not self.context.ok():
            return  # the context went down under a running compensation
        self._log.error(f'joint command failed: {type(exc).__name__}: {exc}',
                        throttle_duration_sec=WARNING_THROTTLE_S)

    def destroy_node(self):
        """Stop the workers (a running compensation ends first), then the node."""
        worker = getattr(self, '_command_worker', None)
        if worker is not None:
            worker.stop()
        worker = getattr(self, '_description_worker', None)
        if worker is not None:
            # A derivation is not waited for: the worker is a daemon thread.
            worker.stop(timeout=0.5)
        return super().destroy_node()

    def _on_matched(self, _info=None) -> None:
        """
        Write only the outputs (and markers) that have subscribers from now on.

        Called when a subscriber comes or goes on any of them (the "matched" QoS event)
        and, as a safety net, with each status report; the counts are read from the
        publishers, not from the event.
        """
        self._plan = tuple((publisher.publish, encode, start, stop)
                           for publisher, encode, start, stop in self._steps
                           if publisher.get_subscription_count())
        stream = self._marker_stream
        self._markers = stream if stream is not None and stream.listened() else None

    def _report_status(self) -> None:
        self._on_matched()
        if self.get_clock().now().nanoseconds == 0:
            # Only ROS time under use_sim_time starts at zero, until /clock speaks.
            self._log.warning('use_sim_time is true: waiting for /clock (nothing has come '
                              'on it yet)', throttle_duration_sec=WARNING_THROTTLE_S)
        report = self._health.report(time.monotonic())
        if not self._active:
            report = dataclasses.replace(report, level=OK, message='inactive (lifecycle)')
        robot_name = self._robot.name if self._robot is not None else '(no robot yet)'
        name = self.get_fully_qualified_name() if self._value('diagnostic_updater.use_fqn') \
            else self.get_name()
        self._diagnostics.publish(diagnostic_array(
            report, name, robot_name, self._facts,
            self.get_clock().now().to_msg()))
        if self._robot is None:
            self._log.info(f'waiting for the robot description on '
                           f'{self._description.topic_name}',
                           throttle_duration_sec=WARNING_THROTTLE_S)
            return
        rate = report.rate_hz
        rejected = f', {report.rejected} rejected' if report.rejected else ''
        last = report.last
        if last is None:
            self._log.info(f'waiting for joint states on {self._joint_states.topic_name}'
                           f'{rejected}', throttle_duration_sec=WARNING_THROTTLE_S)
            return
        x, y, z = last.corrected_position
        qx, qy, qz, qw = last.corrected_quaternion
        position_error, orientation_error = last.magnitudes
        self._log.info(
            f'corrected position [{x:.4f} {y:.4f} {z:.4f}] m, quaternion '
            f'[{qx:.4f} {qy:.4f} {qz:.4f} {qw:.4f}], position error '
            f'{position_error * 1e3:.3f} mm, orientation error '
            f'{orientation_error * 1e3:.3f} mrad, {rate:.0f} states/s{rejected}')


class ScrpeLifecycleNode(LifecycleNodeMixin, ScrpeNode):
    """
    scrpe_node as a managed (lifecycle) node: same parameters, topics and service.

    configure checks every parameter and loads (or derives) the model, creating the
    topics and the service (a failure leaves it unconfigured, the reason logged);
    activate starts correcting; deactivate stops it (joint states ignored,
    /diagnostics says inactive); cleanup releases the model and the topics.
    """

    BRING_UP_AT_START = False

    def __init__(self, **kwargs):
        ScrpeNode.__init__(self, **kwargs)
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        # The lifecycle services (and the parameter ones) outlive every cleanup.
        self._kept = self._entity_ids()

    def on_configure(self, state) -> TransitionCallbackReturn:
        self._reread_errors = True
        try:
            self._bring_up()
        except (ValueError, OSError, ParameterException, RuntimeError) as exc:
            # RuntimeError: rclpy's word for a bad qos_overrides value.
            self._log.error(f'configure failed: {exc}')
            self._tear_down()
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._active = True
        self._log.info('active: correcting joint states')
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._active = False
        self._log.info('inactive: joint states ignored')
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._tear_down()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._active = False
        self._tear_down()
        return TransitionCallbackReturn.SUCCESS


def main(args=None) -> int:
    """Run the node until Ctrl-C or SIGTERM; a bad robot or errors file exits 2."""
    # A compensation on the command worker holds the GIL in its Python parts; a short
    # switch interval (default 5 ms) hands it to the joint-state stream within 0.5 ms.
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    return spin_until_shutdown(ScrpeNode, NODE_NAME, args, HELP)


def lifecycle_main(args=None) -> int:
    """Run the lifecycle node (unconfigured until configure) until Ctrl-C or SIGTERM."""
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    return spin_until_shutdown(ScrpeLifecycleNode, 'scrpe_lifecycle_node', args,
                               LIFECYCLE_HELP + HELP)


if __name__ == '__main__':
    sys.exit(main())

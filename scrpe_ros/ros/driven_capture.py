# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The driven side of ``scrpe capture --drive``: move the robot to each posture, record it.

For each posture (SI), a trajectory_msgs/msg/JointTrajectory of one point (the robot's
joint names, the posture, zero velocities, ``time_from_start`` the move time) goes to
the trajectory topic (a joint_trajectory_controller's ``~/joint_trajectory``); the
joint states and the measured topic are watched by a
:class:`~scrpe_ros.calibration.driven_postures.PostureHold` until the posture is settled
and its readings are in, and the next posture follows. Before the first move there
must be a measured topic's publisher, a joint state naming every robot joint (the
first move starts from it) and a subscriber of the trajectory topic, each within
``timeout`` s (else a ValueError: nothing moved).

Ctrl-C, SIGTERM, a joint state stream that stops for :data:`LOST_STREAM` s and a
posture not settled within ``timeout`` s after its move time stop the run: a
trajectory holding the latest measured joint state is sent (:data:`HOLD_TIME` s) and
the rows so far are returned, with why it stopped. rclpy's own signal handling is off
(it would shut the context down before the hold could be sent).
"""

import queue
import signal
import threading
import time
from typing import Callable, Optional

from builtin_interfaces.msg import Duration
import numpy as np
import rclpy
from rclpy.duration import Duration as RclpyDuration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .live_capture import CAPTURE_QOS, joint_state_sample, POLL, queued, \
    wait_for_measured_type
from .messages import message_class
from .spin import stop_spinning
from ..calibration.capture_session import decode_reading
from ..calibration.driven_postures import DrivenResult, move_time, PostureHold, RECORDED
from ..correction.pose_corrector import BadJointState, JointMerger, SkippedJointState

#: Seconds without a joint state after which the stream counts as lost.
LOST_STREAM = 2.0
#: The time_from_start of the hold trajectory (s): a short stop at the measured position.
HOLD_TIME = 0.1
#: Seconds a settled posture waits for a reading stamped after it (then evaluated as is).
READING_WAIT = 2.0
#: Seconds the hold waits for its delivery to be acknowledged, before the node goes.
ACK_WAIT = 2.0
#: Trajectory commands: reliable, as joint_trajectory_controller subscribes.
COMMAND_QOS = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)

INTERRUPTED = 'interrupted'
LOST = 'joint state stream lost'


def _duration(seconds: float) -> Duration:
    sec = int(seconds)
    return Duration(sec=sec, nanosec=int(round((seconds - sec) * 1e9)))


class DrivenCell:
    """The node's subscriptions and publisher; samples queued for the calling thread."""

    def __init__(self, node, joint_names, trajectory_topic, joint_topic, measured_topic,
                 msgtype):
        self.node = node
        self.joint_names = list(joint_names)
        self.msgtype = msgtype
        self.samples = queue.SimpleQueue()
        self.merger = JointMerger(joint_names, max_joint_age=None)
        self.current: Optional[np.ndarray] = None
        self.last_joint_time = None
        self.publisher = node.create_publisher(JointTrajectory, trajectory_topic, COMMAND_QOS)
        node.create_subscription(JointState, joint_topic, self._joint_state, CAPTURE_QOS)
        node.create_subscription(message_class(msgtype), measured_topic, self._reading,
                                 CAPTURE_QOS)

    def _joint_state(self, message) -> None:
        self.samples.put(joint_state_sample(message))

    def _reading(self, message) -> None:
        self.samples.put(('reading', decode_reading(message, self.msgtype)))

    def feed(self, hold: Optional[PostureHold], wait: float) -> None:
        """Hand the queued samples to ``hold`` (and the current state), waiting ``wait`` s."""
        for kind, sample in queued(self.samples, wait):
            if kind == 'joints':
                self.last_joint_time = time.monotonic()
                try:
                    self.current = np.array(self.merger.merge(sample[1], sample[2], sample[0]))
                except (BadJointState, SkippedJointState):
                    continue
                if hold is not None:
                    hold.add_joint_state(*sample)
            elif hold is not None:
                hold.add_measurement(*sample)

    def send(self, q, seconds: float) -> None:
        """Publish a one-point trajectory to ``q`` (SI) in ``seconds``, ending at rest."""
        point = JointTrajectoryPoint(positions=[float(v) for v in q],
                                     velocities=[0.0] * len(self.joint_names),
                                     time_from_start=_duration(seconds))
        self.publisher.publish(JointTrajectory(joint_names=self.joint_names, points=[point]))

    def hold(self) -> None:
        """Stop the robot where it is (the latest measured state), delivered if it can be."""
        if self.current is not None:
            self.send(self.current, HOLD_TIME)
            self.publisher.wait_for_all_acked(RclpyDuration(seconds=ACK_WAIT))


class _Stop:
    """SIGINT and SIGTERM set a flag (main thread only), restored on exit."""

    def __init__(self):
        self.event = threading.Event()
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._set)
        return self.event

    def _set(self, number, frame) -> None:
        self.event.set()

    def __exit__(self, *exc):
        for number, handler in self._previous.items():
            signal.signal(number, handler)


def _wait_until(condition: Callable[[], bool], cell: DrivenCell, deadline: float,
                stop: threading.Event, message: str) -> None:
    while not condition():
        if stop.is_set():
            raise ValueError(f'interrupted: {message}; nothing was moved')
        if time.monotonic() > deadline:
            raise ValueError(f'{message}; nothing was moved')
        cell.feed(None, POLL)


def _start(cell: DrivenCell, timeout: float, stop: threading.Event, joint_topic: str,
           trajectory_topic: str) -> None:
    """Wait for a whole joint state and a trajectory subscriber (ValueError after timeout)."""
    deadline = time.monotonic() + timeout
    _wait_until(lambda: cell.current is not None, cell, deadline, stop,
                f'no joint state of every robot joint on {joint_topic} within {timeout:g} s')
    _wait_until(lambda: cell.publisher.get_subscription_count() > 0, cell, deadline, stop,
                f'no subscriber of {trajectory_topic} within {timeout:g} s')


def _drive_one(cell: DrivenCell, hold: PostureHold, seconds: float, timeout: float,
               stop: threading.Event) -> str:
    """Move to ``hold``'s target and wait for its row: '' when in, else why it stopped."""
    cell.send(hold.target, seconds)
    deadline = time.monotonic() + seconds + timeout
    settled_at = None
    while True:
        cell.feed(hold, POLL)
        if stop.is_set():
            return INTERRUPTED
        if time.monotonic() - cell.last_joint_time > LOST_STREAM:
            return LOST
        if hold.settled:
            settled_at = settled_at or time.monotonic()
            if hold.readings_in or time.monotonic() - settled_at > READING_WAIT:
                return ''
        elif time.monotonic() > deadline:
            return f'not reached within {timeout:g} s'


def _drive_all(cell, robot, postures, result, move, timeout, stop, report,
               hold_options) -> None:
    """Drive to each posture in turn; on a stop, hold the robot and say why."""
    total = len(postures)
    for k, target in enumerate(postures):
        hold = PostureHold(robot.joint_names, target, **hold_options)
        seconds = move if move is not None else move_time(robot, cell.current, target)
        why = _drive_one(cell, hold, seconds, timeout, stop)
        if why:
            cell.hold()
            result.stopped = why
            report(f'{k + 1}/{total} {why}: robot held at its measured position')
            return
        said = result.add(hold.finish())
        report(f'{k + 1}/{total} ' + (RECORDED if said == RECORDED else f'skipped: {said}'))


def drive_postures(robot, postures, trajectory_topic: str, measured_topic: str,
                   joint_topic: str = 'joint_states', move: Optional[float] = None,
                   timeout: float = 30.0, report: Callable[[str], None] = print,
                   **hold_options) -> DrivenResult:
    """
    Drive ``robot`` through ``postures`` (SI, (M, N)) and capture a row at each.

    ``move``: the move time (s; None: :func:`move_time` from the current state);
    ``hold_options``: settle, still, lag, max_spread, reach of
    :class:`PostureHold`. Prints one line per posture through ``report``. A ValueError
    before the first move (nothing moved); otherwise the result, ``stopped`` saying why
    it ended early.
    """
    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('scrpe_driven_capture', context=context,
                             start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    result = DrivenResult()
    with _Stop() as stop:
        try:
            executor.add_node(node)
            spinner.start()
            msgtype = wait_for_measured_type(node, measured_topic,
                                             time.monotonic() + timeout, timeout, stop)
            cell = DrivenCell(node, robot.joint_names, trajectory_topic, joint_topic,
                              measured_topic, msgtype)
            _start(cell, timeout, stop, joint_topic, trajectory_topic)
            try:
                _drive_all(cell, robot, postures, result, move, timeout, stop, report,
                           hold_options)
            except BaseException:
                cell.hold()
                raise
        finally:
            stop_spinning(executor, spinner, node, context)
    return result

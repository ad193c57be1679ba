# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The live side of ``scrpe capture``: joint states and a tracker's readings over DDS.

Subscribes to the joint states and, once a publisher of the measured topic shows its
type (geometry_msgs/msg/PointStamped or PoseStamped), to the readings; the callbacks
only queue the decoded samples, and the calling thread feeds them to the
:class:`scrpe_ros.calibration.capture_session.CaptureSession` (the detector ``scrpe capture`` runs
on a
bag too) until it has its ``max_rows`` rows (``--count``), ``timeout`` s have passed, or Ctrl-C.
SIGTERM and SIGHUP (a service manager stopping it, the terminal closed) stop it as Ctrl-C
does: the rows so far are kept.
"""

import queue
import signal
import threading
import time
from typing import Callable, Optional

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from .messages import message_class
from .spin import stop_spinning
from ..calibration.capture_session import decode_reading, measured_type

#: Sensor streams: best effort (matches reliable and best-effort publishers), deep
#: enough that a burst while the main thread evaluates a segment is not dropped.
CAPTURE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=QoSReliabilityPolicy.BEST_EFFORT)
#: How often the main thread looks at the clock and the row count (s).
POLL = 0.05


def joint_state_sample(message) -> tuple:
    """Return ('joints', (stamp ns, names, positions)) of a JointState, as queued."""
    stamp = message.header.stamp.sec * 10**9 + message.header.stamp.nanosec
    return 'joints', (stamp, list(message.name), list(message.position))


def queued(samples: queue.SimpleQueue, wait: float, most: Optional[int] = None):
    """Yield up to ``most`` (kind, sample) of ``samples``, waiting ``wait`` s for the first."""
    count = 0
    while most is None or count < most:
        try:
            yield samples.get(timeout=wait) if wait else samples.get_nowait()
        except queue.Empty:
            return
        wait, count = 0.0, count + 1


class _Inbox:
    """What the subscriptions received, in arrival order, for the main thread."""

    def __init__(self, msgtypes):
        self.samples = queue.SimpleQueue()
        self.msgtypes = list(msgtypes)

    def joint_state(self, message) -> None:
        self.samples.put(joint_state_sample(message))

    def reading(self, channel: int):
        """Return the callback of measured topic ``channel``."""
        def receive(message) -> None:
            self.samples.put(('reading', (channel,) + decode_reading(
                message, self.msgtypes[channel])))
        return receive

    def feed(self, session, wait: float, most: int = 1000) -> None:
        """Hand up to ``most`` queued samples to ``session``, waiting ``wait`` s for one."""
        for kind, sample in queued(self.samples, wait, most):
            if kind == 'joints':
                session.add_joint_state(*sample)
            else:
                session.add_reading(*sample)


def wait_for_measured_type(node, topic: str, deadline: Optional[float], timeout,
                           stop: Optional[threading.Event] = None) -> str:
    """
    Return the type a publisher of ``topic`` announces; ValueError after ``deadline``.

    Also a ValueError once ``stop`` (if given) is set: interrupted.
    """
    name = node.resolve_topic_name(topic)
    while True:
        types = dict(node.get_topic_names_and_types()).get(name)
        if types:
            return measured_type(types, name)
        if stop is not None and stop.is_set():
            raise ValueError(f'interrupted before a publisher of {name} appeared')
        if deadline is not None and time.monotonic() > deadline:
            raise ValueError(f'no publisher of {name} appeared within {timeout:g} s')
        time.sleep(POLL)


class _StopSignals:
    """
    SIGINT, SIGTERM and SIGHUP as Ctrl-C, while in a ``with`` block (main thread only).

    Until :attr:`collecting` is set, a signal raises KeyboardInterrupt (nothing is
    captured yet); after, it only sets :attr:`received`, which the collecting loop
    looks at, so a sample is never half fed to the session.
    """

    NAMES = ('SIGINT', 'SIGTERM', 'SIGHUP')

    def __init__(self):
        self.received: Optional[int] = None
        self.collecting = False
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for name in self.NAMES:
                number = getattr(signal, name, None)
                if number is not None:
                    self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc_info):
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous = {}

    def _handle(self, number, frame) -> None:
        self.received = number
        if not self.collecting:
            raise KeyboardInterrupt


def capture_live(session, measured_topic, joint_topic: str = 'joint_states',
                 timeout: Optional[float] = None,
                 on_row: Optional[Callable[[int], None]] = None) -> str:
    """
    Feed ``session`` live data until it is full (``max_rows``), ``timeout`` s or Ctrl-C.

    Returns why it stopped ('count', 'timeout' or 'interrupted': Ctrl-C, SIGTERM or
    SIGHUP). ``measured_topic``: a topic, or a list of them (a
    :class:`~scrpe_ros.calibration.multi_capture.MultiCaptureSession`). ``on_row(rows)``
    is called each time rows are added. A measured topic
    that no publisher announces before the timeout (or a signal), or one of another
    type than PointStamped / PoseStamped, is a ValueError.
    """
    with _StopSignals() as stop:
        return _capture(session, measured_topic, joint_topic, timeout, on_row, stop)


def _capture(session, measured_topic, joint_topic, timeout, on_row, stop) -> str:
    deadline = None if timeout is None else time.monotonic() + timeout
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node('scrpe_capture', context=context,
                             start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    spinner = None
    try:
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        measured = [measured_topic] if isinstance(measured_topic, str) else measured_topic
        msgtypes = []
        for topic in measured:
            try:
                msgtypes.append(wait_for_measured_type(node, topic, deadline, timeout))
            except KeyboardInterrupt:
                raise ValueError(f'interrupted before a publisher of {topic} '
                                 'appeared') from None
        inbox = _Inbox(msgtypes)
        node.create_subscription(JointState, joint_topic, inbox.joint_state, CAPTURE_QOS)
        for channel, (topic, msgtype) in enumerate(zip(measured, msgtypes)):
            node.create_subscription(message_class(msgtype), topic, inbox.reading(channel),
                                     CAPTURE_QOS)
        stop.collecting = True
        return _collect(session, inbox, deadline, context, stop, on_row)
    finally:
        stop_spinning(executor, spinner, node, context)


def _collect(session, inbox: _Inbox, deadline, context, stop: _StopSignals,
             on_row=None) -> str:
    """Feed the session until it is full, the deadline or a signal; then what is queued."""
    reason, rows = 'interrupted', session.rows
    while context.ok() and stop.received is None:
        inbox.feed(session, wait=POLL)
        now = session.evaluate_ready()
        for row in range(rows + 1, now + 1) if on_row is not None else ():
            on_row(row)
        rows = now
        if session.full:
            return 'count'
        if deadline is not None and time.monotonic() > deadline:
            reason = 'timeout'
            break
    # What arrived before the stop belongs to the capture (the last hold's readings).
    inbox.feed(session, wait=0.0)
    return reason

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The publishing side of ``scrpe replay``: a bag's joint states into a running node.

Publishes serialised JointStates unchanged, with their original timing scaled by
``rate`` or, with ``fast``, one after the other as soon as the node has answered the
previous one (a message the node skips gets no answer; replay moves on after a short
wait), and collects the node's output topics as raw CDR bytes. Before the first
message, probes (the bag's first states with another stamp, their answers dropped)
make sure the node hears us and we hear it, so no message is lost to DDS discovery.
"""

import collections
import statistics
import struct
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from .messages import message_class
from .spin import check_log_directory, stop_spinning

#: Wait for an answer in fast mode: this many times the median latency so far ...
ANSWER_FACTOR = 20
#: ... and at least this long (s); a skipped message costs this much.
MIN_ANSWER_WAIT = 0.05
#: The node is done when nothing has arrived for this long after the last message (s).
QUIET = 1.0
#: Wait for the answer to one probe (s) before trying the next.
PROBE_WAIT = 0.5
#: After the first answer to a probe, wait for this long without arrivals (s).
PROBE_QUIET = 0.3
#: Header stamp of the probes (sec, nanosec): far from any recording's stamps.
PROBE_STAMP = (1, 234567890)
#: Interrupted (Ctrl-C, SIGTERM): wait at most this long for the answers on their way (s).
INTERRUPT_DRAIN = 2.0
#: ... and stop once nothing has arrived for this long after the interrupt (s).
INTERRUPT_QUIET = 0.5


def with_stamp(raw: bytes, sec: int, nanosec: int) -> bytes:
    """Replace the stamp of a serialised message that starts with a Header (CDR)."""
    little = raw[1] == 1
    order = '<' if little else '>'
    return raw[:4] + struct.pack(order + 'iI', sec, nanosec) + raw[12:]


class _Recorder:
    """Collects (receive time ns, topic index, CDR bytes) from the raw subscriptions."""

    def __init__(self, count: int):
        self.lock = threading.Lock()
        self.received = []
        self.counts = [0] * count
        self.last = time.monotonic()
        self.answered = threading.Condition(self.lock)
        #: Joint states published so far (kept here, so that an interrupt keeps it).
        self.published = 0

    def callback(self, index: int):
        def store(data: bytes) -> None:
            with self.lock:
                self.received.append((time.time_ns(), index, data))
                self.counts[index] += 1
                self.last = time.monotonic()
                self.answered.notify_all()
        return store


def _probe(publisher, recorder, messages, node_name: str, deadline: float) -> None:
    """
    Publish the bag's states with a probe stamp until the node answers on every topic.

    Seeing each other's endpoints on one side of DDS does not mean the other side has
    matched them yet (best-effort joint_states, and the node's publishers towards our
    subscriptions): messages sent meanwhile are lost, more of them on a loaded machine.
    An answer on all topics proves both directions; the probes' outputs are dropped.
    """
    candidates = [raw for _, raw in messages[:64]]
    k = 0
    while candidates:
        if time.monotonic() > deadline:
            raise ValueError(f'{node_name} answered none of the first {len(candidates)} '
                             f'joint states within the timeout')
        publisher.publish(with_stamp(candidates[k % len(candidates)], *PROBE_STAMP))
        k += 1
        with recorder.lock:
            if recorder.answered.wait_for(lambda: min(recorder.counts) > 0,
                                          timeout=PROBE_WAIT):
                break
    # Answers to earlier probes may still be on their way: wait for quiet, then forget.
    while True:
        with recorder.lock:
            quiet = time.monotonic() - recorder.last > PROBE_QUIET
            even = len(set(recorder.counts)) == 1
            if quiet and even or time.monotonic() > deadline:
                recorder.received.clear()
                recorder.counts = [0] * len(recorder.counts)
                return
        time.sleep(0.02)


def _drain(recorder, limit: float = INTERRUPT_DRAIN) -> None:
    """
    After an interrupt: let answers on their way arrive (``limit`` s at most).

    Done when all topics have as many answers and nothing has arrived for
    :data:`INTERRUPT_QUIET` since the interrupt.
    """
    start = time.monotonic()
    end = start + limit
    try:
        while time.monotonic() < end:
            with recorder.lock:
                quiet = time.monotonic() - max(recorder.last, start) > INTERRUPT_QUIET
                even = len(set(recorder.counts)) == 1
            if quiet and even:
                return
            time.sleep(0.02)
    except KeyboardInterrupt:
        return  # a second Ctrl-C: stop waiting, keep what came


def publisher_qos(profile: str, depth: int) -> QoSProfile:
    """
    Return the joint-state publisher's QoS: 'default' (reliable), 'sensor_data' (best effort).

    Both keep the last ``depth`` messages and are volatile, as rmw's default and
    sensor-data profiles are.
    """
    reliability = {'default': QoSReliabilityPolicy.RELIABLE,
                   'sensor_data': QoSReliabilityPolicy.BEST_EFFORT}[profile]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=QoSDurabilityPolicy.VOLATILE)


def replay(messages, topics, publish_topic: str, node_name: str, fast: bool,
           rate: float, timeout: float, qos_profile: str = 'default', qos_depth: int = 10,
           subscribers: int = 1):
    """
    Publish ``messages`` [(bag time ns, CDR bytes)] and record ``topics`` [(name, type)].

    The joint states go out with :func:`publisher_qos` of ``qos_profile``, ``qos_depth``,
    once ``subscribers`` subscriptions (the node's, and any others asked for: an
    observer, a recorder) have matched the publisher.

    Returns (received [(receive time ns, topic index, CDR bytes)] in receive order,
    message count per topic, joint states published, the KeyboardInterrupt that
    stopped the replay or None). Interrupted (Ctrl-C, or SIGTERM turned into one)
    while publishing or waiting for the last answers, it waits up to
    :data:`INTERRUPT_DRAIN` for the answers on their way and returns what was
    received; interrupted before the first message, it raises. Raises ValueError when
    no node answers within ``timeout`` s.
    """
    recorder = _Recorder(len(topics))
    interrupted = None

    check_log_directory()
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    executor = SingleThreadedExecutor(context=context)
    node = rclpy.create_node('scrpe_replay', context=context)
    spinner = None
    try:
        publisher = node.create_publisher(JointState, publish_topic,
                                          publisher_qos(qos_profile, qos_depth))
        record_qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                reliability=QoSReliabilityPolicy.RELIABLE)
        subscriptions = [node.create_subscription(message_class(msgtype), topic,
                                                  recorder.callback(k), record_qos, raw=True)
                         for k, (topic, msgtype) in enumerate(topics)]
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()

        deadline = time.monotonic() + timeout
        _wait_for_matches(publisher, subscriptions, subscribers, node_name, deadline,
                          timeout)
        _probe(publisher, recorder, messages, node_name, deadline)

        try:
            _publish(publisher, recorder, messages, fast, rate)
            _wait_until_quiet(recorder, timeout)
        except KeyboardInterrupt as exc:
            interrupted = exc
            _drain(recorder)
    finally:
        stop_spinning(executor, spinner, node, context)

    with recorder.lock:
        received = sorted(recorder.received, key=lambda item: item[0])
        counts = list(recorder.counts)
    return received, counts, recorder.published, interrupted


def _wait_for_matches(publisher, subscriptions, subscribers: int, node_name: str,
                      deadline: float, timeout: float) -> None:
    """Wait until ``subscribers`` subscriptions and every recorded topic have matched."""
    while publisher.get_subscription_count() < subscribers or \
            any(s.get_publisher_count() < 1 for s in subscriptions):
        if time.monotonic() > deadline:
            others = f' (and {subscribers - 1} other subscriptions)' \
                if subscribers > 1 else ''
            raise ValueError(f'no {node_name}{others} subscribed to '
                             f'{publisher.topic_name} and publishing within '
                             f'{timeout:g} s')
        time.sleep(0.02)


def _publish(publisher, recorder: _Recorder, messages, fast: bool, rate: float) -> None:
    """
    Publish ``messages``: ``fast``, each once the last is answered; else at ``rate``.

    Fast: the wait for an answer is :data:`ANSWER_FACTOR` times the median latency so
    far (at least :data:`MIN_ANSWER_WAIT`); at a rate, the bag's own timing, scaled.
    """
    latencies = collections.deque(maxlen=64)
    start_wall = time.monotonic()
    first_time = messages[0][0] if messages else 0
    for bag_time, raw in messages:
        if fast:
            with recorder.lock:
                before = recorder.counts[0]
            sent = time.monotonic()
            publisher.publish(raw)
            recorder.published += 1
            wait = max(MIN_ANSWER_WAIT, ANSWER_FACTOR * statistics.median(latencies)
                       if latencies else 1.0)
            with recorder.lock:
                if recorder.answered.wait_for(lambda: recorder.counts[0] > before,
                                              timeout=wait):
                    latencies.append(time.monotonic() - sent)
        else:
            due = start_wall + (bag_time - first_time) * 1e-9 / rate
            pause = due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            publisher.publish(raw)
            recorder.published += 1


def _wait_until_quiet(recorder: _Recorder, timeout: float) -> None:
    """Wait (up to ``timeout`` s) until the answers stop and every topic has as many."""
    finish = time.monotonic() + timeout
    while time.monotonic() < finish:
        with recorder.lock:
            quiet = time.monotonic() - recorder.last > QUIET
            even = len(set(recorder.counts)) == 1
        if quiet and even:
            break
        time.sleep(0.02)

"""
``scrpe replay INPUT_BAG --record OUTPUT_BAG``: a bag's joint states through the live node.

Publishes the bag's JointStates (their serialised bytes, unchanged) on ``joint_states``
into a running ``scrpe_node``, with their original timing scaled by ``--rate`` or, with
``--fast``, one after the other as soon as the node has answered the previous one (a
message the node skips gets no answer; replay moves on after a short wait), and
records the node's four output topics into a new bag (same storage as the input).
rclpy is imported here only, inside :func:`run`.
"""

import collections
import os
import statistics
import threading
import time

from ..bag import atomic_bag_writer, JOINT_STATE, open_joint_state_bag, output_topics, \
    storage_of, typestore

#: Wait for an answer in --fast mode: this many times the median latency so far ...
ANSWER_FACTOR = 20
#: ... and at least this long (s); a skipped message costs this much.
MIN_ANSWER_WAIT = 0.05
#: The node is done when nothing has arrived for this long after the last message (s).
QUIET = 1.0


def add_parser(sub) -> None:
    p = sub.add_parser(
        'replay', help='replay a bag into a running scrpe_node and record its outputs',
        description='Publish the JointStates of a rosbag2 bag into a running scrpe_node '
                    'and record what it publishes (corrected_pose, nominal_pose, '
                    'pose_error, error_magnitude) into a new bag.')
    p.add_argument('input', metavar='INPUT_BAG', help='rosbag2 directory (or .db3/.mcap)')
    p.add_argument('--topic', default='/joint_states',
                   help='joint-state topic in the input bag (default /joint_states)')
    timing = p.add_mutually_exclusive_group()
    timing.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor on the bag times (default 1.0)')
    timing.add_argument('--fast', action='store_true',
                        help='as fast as the node answers, one message at a time')
    p.add_argument('--record', required=True, metavar='OUTPUT_BAG',
                   help="new bag directory for the node's outputs (must not exist)")
    p.add_argument('--timeout', type=float, default=10.0, metavar='S',
                   help='seconds to wait for the node to appear and to finish (default 10)')
    p.add_argument('--publish-topic', default='joint_states',
                   help="topic to publish on (default joint_states, the node's input)")
    p.add_argument('--node-name', default='scrpe_node',
                   help='name of the node whose outputs are recorded (default scrpe_node)')
    p.set_defaults(run=run)


def _read_input(path, topic):
    with open_joint_state_bag(path, topic) as (reader, connections):
        storage = storage_of(reader)
        messages = [(t, bytes(raw)) for _, t, raw in reader.messages(connections)]
    return storage, messages


class _Recorder:
    """Collects (receive time ns, topic index, CDR bytes) from the raw subscriptions."""

    def __init__(self, count: int):
        self.lock = threading.Lock()
        self.received = []
        self.counts = [0] * count
        self.last = time.monotonic()
        self.answered = threading.Condition(self.lock)

    def callback(self, index: int):
        def store(data: bytes) -> None:
            with self.lock:
                self.received.append((time.time_ns(), index, data))
                self.counts[index] += 1
                self.last = time.monotonic()
                if index == 0:
                    self.answered.notify_all()
        return store


def run(args) -> int:
    if os.path.exists(args.record):
        raise ValueError(f'{args.record}: already exists; not overwriting')
    if not args.fast and not args.rate > 0:
        raise ValueError(f'--rate must be positive, got {args.rate}')
    if not args.timeout > 0:
        raise ValueError(f'--timeout must be positive, got {args.timeout}')
    storage, messages = _read_input(args.input, args.topic)

    try:
        from geometry_msgs.msg import PoseStamped, TwistStamped
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, QoSReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
    except ImportError as exc:
        raise ValueError(f'replay needs rclpy and the ROS 2 message packages ({exc}); '
                         'source a ROS 2 Jazzy setup or use the package venv') from None
    classes = {'geometry_msgs/msg/PoseStamped': PoseStamped,
               'geometry_msgs/msg/TwistStamped': TwistStamped,
               'std_msgs/msg/Float64MultiArray': Float64MultiArray}
    topics = output_topics(args.node_name)
    recorder = _Recorder(len(topics))

    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    executor = SingleThreadedExecutor(context=context)
    node = rclpy.create_node('scrpe_replay', context=context)
    spinner = None
    try:
        publisher = node.create_publisher(
            JointState, args.publish_topic,
            QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE))
        record_qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                reliability=QoSReliabilityPolicy.RELIABLE)
        subscriptions = [node.create_subscription(classes[msgtype], topic,
                                                  recorder.callback(k), record_qos, raw=True)
                         for k, (topic, msgtype) in enumerate(topics)]
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()

        deadline = time.monotonic() + args.timeout
        while publisher.get_subscription_count() < 1 or \
                any(s.get_publisher_count() < 1 for s in subscriptions):
            if time.monotonic() > deadline:
                raise ValueError(f'no {args.node_name} subscribed to '
                                 f'{publisher.topic_name} and publishing within '
                                 f'{args.timeout:g} s')
            time.sleep(0.02)
        time.sleep(0.2)  # let both ends finish matching before the first message

        latencies = collections.deque(maxlen=64)
        start_wall = time.monotonic()
        first_time = messages[0][0] if messages else 0
        for bag_time, raw in messages:
            if args.fast:
                with recorder.lock:
                    before = recorder.counts[0]
                sent = time.monotonic()
                publisher.publish(raw)
                wait = max(MIN_ANSWER_WAIT, ANSWER_FACTOR * statistics.median(latencies)
                           if latencies else 1.0)
                with recorder.lock:
                    if recorder.answered.wait_for(lambda: recorder.counts[0] > before,
                                                  timeout=wait):
                        latencies.append(time.monotonic() - sent)
            else:
                due = start_wall + (bag_time - first_time) * 1e-9 / args.rate
                pause = due - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
                publisher.publish(raw)

        finish = time.monotonic() + args.timeout
        while time.monotonic() < finish:
            with recorder.lock:
                quiet = time.monotonic() - recorder.last > QUIET
                even = len(set(recorder.counts)) == 1
            if quiet and even:
                break
            time.sleep(0.02)
    finally:
        # The spinning thread must have left the executor before rclpy goes away, or
        # the process aborts at exit.
        executor.shutdown(timeout_sec=2.0)
        if spinner is not None:
            spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)

    with recorder.lock:
        received = sorted(recorder.received, key=lambda item: item[0])
        counts = list(recorder.counts)
    store = typestore()
    with atomic_bag_writer(args.record, storage) as writer:
        connections = [writer.add_connection(topic, msgtype, typestore=store)
                       for topic, msgtype in topics]
        for receive_time, index, data in received:
            writer.write(connections[index], receive_time, data)
    per_topic = ', '.join(f'{topic.rsplit("/", 1)[-1]} {n}'
                          for (topic, _), n in zip(topics, counts))
    print(f'published {len(messages)} {JOINT_STATE} on {args.publish_topic}; '
          f'recorded {per_topic} -> {args.record} ({storage})')
    return 0

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe replay INPUT_BAG --record OUTPUT_BAG``: a bag's joint states through the live node.

Publishes the bag's JointStates (their serialised bytes, unchanged) on ``joint_states``
into a running ``scrpe_node``, with their original timing scaled by ``--rate`` or, with
``--fast``, one after the other as soon as the node has answered the previous one (a
message the node skips gets no answer; replay moves on after a short wait), and
records the node's output topics (:data:`scrpe_ros.correction.outputs.OUTPUTS`) into a new bag
(same storage as the input).
rclpy is imported only by :mod:`scrpe_ros.ros.replay`, when the command runs.
"""

import math
import sys

from .common import add_force_argument, check_outputs, INTERRUPTED, ros_module, \
    terminable
from ..bag.message_types import typestore
from ..bag.storage import open_joint_state_bag, storage_of
from ..bag.writing import atomic_bag_writer
from ..correction.outputs import output_topics, OUTPUTS
from ..correction.topics import JOINT_STATE, MAX_QOS_DEPTH

#: --qos-profile names and their history depths (rmw's default and sensor-data profiles).
QOS_DEPTHS = {'default': 10, 'sensor_data': 5}
#: The longest replay --rate may ask for (s of wall time for the bag's span): 115 days.
MAX_REPLAY_S = 1e7


def add_parser(sub) -> None:
    p = sub.add_parser(
        'replay', help='replay a bag into a running scrpe_node and record its outputs',
        description='Publish the JointStates of a rosbag2 bag into a running scrpe_node '
                    'and record what it publishes '
                    f'({", ".join(output.name for output in OUTPUTS)}) into a new bag.')
    p.add_argument('input', metavar='INPUT_BAG', help='rosbag2 directory (or .db3/.mcap)')
    p.add_argument('--topic', default='/joint_states',
                   help='joint-state topic in the input bag (default /joint_states)')
    timing = p.add_mutually_exclusive_group()
    timing.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor on the bag times (default 1.0)')
    timing.add_argument('--fast', action='store_true',
                        help='as fast as the node answers, one message at a time')
    p.add_argument('--record', required=True, metavar='OUTPUT_BAG',
                   help="new bag directory for the node's outputs (must not exist "
                        'unless --force)')
    p.add_argument('--timeout', type=float, default=10.0, metavar='S',
                   help='seconds to wait for the node to appear and to finish (default 10)')
    p.add_argument('--publish-topic', default='joint_states',
                   help="topic to publish on (default joint_states, the node's input)")
    p.add_argument('--node-name', default='scrpe_node',
                   help='name of the node whose outputs are recorded (default scrpe_node)')
    p.add_argument('--qos-profile', choices=tuple(QOS_DEPTHS), default='default',
                   help='QoS of the joint-state publisher: default (reliable, volatile) '
                        'or sensor_data (best effort, as drivers publish); default default')
    p.add_argument('--qos-depth', type=int, metavar='N',
                   help="history depth of the publisher (default: the profile's, "
                        f'{QOS_DEPTHS["default"]} for default, {QOS_DEPTHS["sensor_data"]} '
                        'for sensor_data)')
    p.add_argument('--wait-for-subscribers', type=int, default=1, metavar='N',
                   help='start once N subscriptions have matched the joint-state '
                        "publisher: the node's and N-1 others (an observer, a recorder; "
                        'default 1)')
    add_force_argument(p)
    p.set_defaults(run=run)


def _read_input(path, topic):
    with open_joint_state_bag(path, topic) as (reader, connections):
        storage = storage_of(reader)
        messages = [(t, bytes(raw)) for _, t, raw in reader.messages(connections)]
    return storage, messages


@terminable
def run(args) -> int:
    check_outputs(args, bags=[args.record], inputs=[args.input])
    if not args.fast and not (args.rate > 0 and math.isfinite(args.rate)):
        raise ValueError(f'--rate must be positive, got {args.rate}')
    if not args.timeout > 0:
        raise ValueError(f'--timeout must be positive, got {args.timeout}')
    if args.wait_for_subscribers < 1:
        raise ValueError(f'--wait-for-subscribers must be at least 1, got '
                         f'{args.wait_for_subscribers}')
    depth = QOS_DEPTHS[args.qos_profile] if args.qos_depth is None else args.qos_depth
    if not 1 <= depth <= MAX_QOS_DEPTH:
        raise ValueError(f'--qos-depth must be from 1 to {MAX_QOS_DEPTH}, got {depth}')
    storage, messages = _read_input(args.input, args.topic)
    if not args.fast and messages:
        span = (max(t for t, _ in messages) - messages[0][0]) * 1e-9
        if span / args.rate > MAX_REPLAY_S:
            raise ValueError(f'--rate {args.rate:g}: the replay of {span:.3g} s of bag time '
                             f'would take {span / args.rate:.3g} s (at most '
                             f'{MAX_REPLAY_S:g} s)')

    replay = ros_module('replay').replay
    topics = output_topics(args.node_name)
    received, counts, published, interrupted = replay(
        messages, topics, args.publish_topic, args.node_name, fast=args.fast,
        rate=args.rate, timeout=args.timeout, qos_profile=args.qos_profile,
        qos_depth=depth, subscribers=args.wait_for_subscribers)
    # Interrupted, the record bag is written whole of what was recorded so far.
    store = typestore()
    with atomic_bag_writer(args.record, storage, replace=args.force,
                           protect=[args.input]) as writer:
        connections = [writer.add_connection(topic, msgtype, typestore=store)
                       for topic, msgtype in topics]
        for receive_time, index, data in received:
            writer.write(connections[index], receive_time, data)
    per_topic = ', '.join(f'{topic.rsplit("/", 1)[-1]} {n}'
                          for (topic, _), n in zip(topics, counts))
    of = '' if published == len(messages) else f' of {len(messages)}'
    print(f'published {published}{of} {JOINT_STATE} on {args.publish_topic}; '
          f'recorded {per_topic} -> {args.record} ({storage})')
    if interrupted is not None:
        print(f'scrpe replay: interrupted ({str(interrupted) or "SIGINT"}) after {published} of '
              f'{len(messages)} joint states; {args.record} holds what was recorded',
              file=sys.stderr)
        return getattr(interrupted, 'status', INTERRUPTED)
    return 0

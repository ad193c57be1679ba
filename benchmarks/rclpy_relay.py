# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A bare rclpy relay shaped like ``scrpe_node``, for ``node_latency.py --relay``.

It subscribes to ``joint_states`` as the node does (bytes, the node's QoS) and, for each
state, publishes those of the node's four outputs that have subscribers (as the node),
with the node's QoS, as fixed CDR bytes with the state's stamp copied in: no decoding,
no model, no encoding. What it costs per
state is what rclpy and Fast DDS cost on the machine, the floor under any Python node.

    .venv/bin/python benchmarks/rclpy_relay.py --ros-args -p qos_depth:=10
"""

import signal
import sys

import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.serialization import serialize_message
from scrpe_ros.correction.outputs import OUTPUTS
from scrpe_ros.ros.messages import message_class
from scrpe_ros.ros.node import joint_state_qos, NODE_NAME, OUTPUT_QOS
from sensor_msgs.msg import JointState


def main() -> int:
    rclpy.init(args=sys.argv)
    node = rclpy.create_node(NODE_NAME, allow_undeclared_parameters=True,
                             automatically_declare_parameters_from_overrides=True)
    depth = node.get_parameter_or('qos_depth', None)
    depth = depth.value if depth is not None and depth.value else 10
    steps, plan = [], []

    def on_matched(_info=None) -> None:
        # As the node: only the outputs somebody subscribes to are written.
        plan[:] = [(publisher.publish, template, stamped)
                   for publisher, template, stamped in steps
                   if publisher.get_subscription_count()]

    for output in OUTPUTS:
        kind = message_class(output.msgtype)
        publisher = node.create_publisher(
            kind, '~/' + output.name, OUTPUT_QOS,
            event_callbacks=PublisherEventCallbacks(matched=on_matched,
                                                    use_default_callbacks=False))
        message = kind()
        stamped = hasattr(message, 'header')
        if stamped:
            message.header.frame_id = 'base_link'
        else:  # the error magnitudes: one number per field
            message.data = [0.0] * len(output.fields)
        steps.append((publisher, bytearray(serialize_message(message)), stamped))
    on_matched()

    def relay(raw: bytes) -> None:
        stamp = raw[4:12]  # a header's stamp follows the 4-byte CDR encapsulation
        for publish, template, stamped in plan:
            if stamped:
                template[4:12] = stamp
            publish(bytes(template))

    node.create_subscription(JointState, 'joint_states', relay, joint_state_qos(depth),
                             raw=True)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=1.0)
    except KeyboardInterrupt:
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

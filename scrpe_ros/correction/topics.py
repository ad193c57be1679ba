# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Message types as rosbag2 and rosbags spell them, and the error-magnitude labels.

No ROS packages here, so that ``scrpe bag`` can write the node's messages byte for
byte without importing a message package. What the node publishes (topic names, the
record fields each carries, CSV columns) is the table :data:`scrpe_ros.correction.outputs.OUTPUTS`.
"""

from typing import List, Tuple

JOINT_STATE = 'sensor_msgs/msg/JointState'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
POINT_STAMPED = 'geometry_msgs/msg/PointStamped'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
FLOAT64_MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'

#: The largest QoS history depth the node's qos_overrides and ``scrpe replay --qos-depth``
#: take (rmw fails on larger ones with a traceback, from 2**31 on).
MAX_QOS_DEPTH = 1_000_000

#: Entries of the error-magnitude message: [position m, orientation rad].
MAGNITUDE_LABELS = ('position_error_m', 'orientation_error_rad')
#: Label of the error-magnitude array's one dimension: its two entries, in order.
MAGNITUDE_LAYOUT_LABEL = ','.join(MAGNITUDE_LABELS)


def magnitude_layout_fields() -> Tuple[List[Tuple[str, int, int]], int]:
    """Return the error-magnitude layout as ([(label, size, stride)], data_offset)."""
    size = len(MAGNITUDE_LABELS)
    return [(MAGNITUDE_LAYOUT_LABEL, size, size)], 0

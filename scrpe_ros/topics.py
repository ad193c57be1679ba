"""
What the node publishes, as plain data: the one table the node, the bag and replay use.

No ROS packages here: the message types are named as rosbag2 and rosbags spell them,
and the error-magnitude layout is described by its labels, so that ``scrpe bag`` can
write the same messages byte for byte without importing a message package.
"""

from typing import List, Tuple

JOINT_STATE = 'sensor_msgs/msg/JointState'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
POINT_STAMPED = 'geometry_msgs/msg/PointStamped'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
FLOAT64_MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'

#: The node's output topics (relative to its name) and their types, in writing order.
OUTPUT_TOPICS = (
    ('corrected_pose', POSE_STAMPED),
    ('nominal_pose', POSE_STAMPED),
    ('pose_error', TWIST_STAMPED),
    ('error_magnitude', FLOAT64_MULTI_ARRAY),
)

#: Entries of the error-magnitude message: [position m, orientation rad].
MAGNITUDE_LABELS = ('position_error_m', 'orientation_error_rad')
#: Label of the error-magnitude array's one dimension: its two entries, in order.
MAGNITUDE_LAYOUT_LABEL = ','.join(MAGNITUDE_LABELS)


def output_topics(node_name: str = 'scrpe_node') -> List[Tuple[str, str]]:
    """List (topic, type) of what the node named ``node_name`` publishes."""
    return [(f'/{node_name}/{name}', msgtype) for name, msgtype in OUTPUT_TOPICS]


def magnitude_layout_fields() -> Tuple[List[Tuple[str, int, int]], int]:
    """Return the error-magnitude layout as ([(label, size, stride)], data_offset)."""
    size = len(MAGNITUDE_LABELS)
    return [(MAGNITUDE_LAYOUT_LABEL, size, size)], 0

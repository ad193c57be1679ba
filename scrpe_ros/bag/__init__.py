"""
Offline processing of rosbag2 bags with rosbags: no rclpy, no ROS message packages.

- ``message_types``: a rosbags typestore of the few message types (their bytes are
  :mod:`scrpe_ros.correction.cdr`'s, which the node shares);
- ``storage``: opening sqlite3 and mcap bags, and joint-state bags written;
- ``writing``: writing bags atomically and fast, compressed and split;
- ``recovery``: reading truncated mcap files and split bags short of a part;
- ``series``: the columns of messages kept between chunks, spooled to disk;
- ``processing``: :func:`process_bag`, joint states in, the node's topics out;
- ``capture_reader``: the bag side of ``scrpe capture``.
"""

from . import message_types, processing, recovery, storage, writing
from .message_types import full_typestore, MESSAGE_DEFINITIONS, template_message, typestore
from .processing import BagSummary, csv_header, process_bag, read_messages
from .recovery import damage_of
from .storage import bag_files, joint_state_cdr, JointStateSample, open_joint_state_bag, \
    storage_of, synthetic_joint_states, write_joint_state_bag
from .writing import atomic_bag_writer, BagOptions, COMPRESSION_FORMATS, COMPRESSION_MODES, \
    MIN_SPLIT_SIZE, STORAGES, write_many
from ..correction.cdr import FixedLayoutEncoder, JointStateDecoder
from ..correction.outputs import OUTPUT_TOPICS, output_topics
from ..correction.topics import FLOAT64_MULTI_ARRAY, JOINT_STATE, POSE_STAMPED, TWIST_STAMPED

__all__ = ['message_types', 'processing', 'recovery', 'storage', 'writing', 'BagOptions',
           'bag_files',
           'COMPRESSION_FORMATS', 'COMPRESSION_MODES', 'damage_of', 'MIN_SPLIT_SIZE',
           'FLOAT64_MULTI_ARRAY', 'POSE_STAMPED', 'TWIST_STAMPED',
           'atomic_bag_writer', 'BagSummary', 'csv_header', 'FixedLayoutEncoder',
           'full_typestore', 'JOINT_STATE', 'joint_state_cdr', 'JointStateDecoder',
           'JointStateSample', 'MESSAGE_DEFINITIONS', 'open_joint_state_bag',
           'OUTPUT_TOPICS', 'output_topics', 'process_bag', 'read_messages', 'storage_of',
           'STORAGES', 'synthetic_joint_states', 'template_message', 'typestore',
           'write_joint_state_bag', 'write_many']

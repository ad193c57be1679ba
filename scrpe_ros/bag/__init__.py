# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline processing of rosbag2 bags with rosbags: no rclpy, no ROS message packages.

- ``message_types``: a rosbags typestore of the few message types (their bytes are
  :mod:`scrpe_ros.correction.cdr`'s, which the node shares);
- ``storage``: opening sqlite3 and mcap bags, and joint-state bags written;
- ``writing``: writing bags atomically and fast, compressed and split;
- ``recovery``: reading truncated mcap files and split bags short of a part;
- ``series``: the columns of messages kept between chunks, spooled to disk;
- ``processing``: ``process_bag``, joint states in, the node's topics out;
- ``capture_reader``: the bag side of ``scrpe capture``.
"""

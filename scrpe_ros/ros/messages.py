# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The rclpy message class of a type named as rosbag2 spells it (the output table's)."""

import importlib


def message_class(msgtype: str):
    """Return the class of ``package/msg/Name`` (geometry_msgs/msg/PoseStamped, ...)."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The rosbags side of the message types: a typestore of them, and rosbags messages.

The bytes the node and ``scrpe bag`` write and read are :mod:`scrpe_ros.correction.cdr`'s, with
no rosbags; bags need the types' definitions (:func:`typestore`, for the connections),
and the tests build reference messages with :func:`template_message` to check those
bytes against rosbags' serialiser. No ROS packages: the types come from a rosbags
typestore of :data:`MESSAGE_DEFINITIONS`.
"""

from typing import Sequence

import numpy as np

from ..correction.topics import FLOAT64_MULTI_ARRAY, JOINT_STATE, magnitude_layout_fields, \
    POINT_STAMPED, POSE_STAMPED, TWIST_STAMPED

#: The definitions (ROS 2 Jazzy) of the types read and written here. A typestore of
#: just these builds in a tenth of the time of the whole Jazzy store, with the same
#: message definitions and type hashes (checked in the tests).
MESSAGE_DEFINITIONS = {
    'builtin_interfaces/msg/Time': 'int32 sec\nuint32 nanosec\n',
    'std_msgs/msg/Header': 'builtin_interfaces/Time stamp\nstring frame_id\n',
    JOINT_STATE: 'std_msgs/Header header\nstring[] name\nfloat64[] position\n'
                 'float64[] velocity\nfloat64[] effort\n',
    'geometry_msgs/msg/Point': 'float64 x\nfloat64 y\nfloat64 z\n',
    'geometry_msgs/msg/Quaternion': 'float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n',
    'geometry_msgs/msg/Pose': 'Point position\nQuaternion orientation\n',
    POSE_STAMPED: 'std_msgs/Header header\nPose pose\n',
    POINT_STAMPED: 'std_msgs/Header header\nPoint point\n',
    'geometry_msgs/msg/Vector3': 'float64 x\nfloat64 y\nfloat64 z\n',
    'geometry_msgs/msg/Twist': 'Vector3 linear\nVector3 angular\n',
    TWIST_STAMPED: 'std_msgs/Header header\nTwist twist\n',
    'std_msgs/msg/MultiArrayDimension': 'string label\nuint32 size\nuint32 stride\n',
    'std_msgs/msg/MultiArrayLayout': 'MultiArrayDimension[] dim\nuint32 data_offset\n',
    FLOAT64_MULTI_ARRAY: 'MultiArrayLayout layout\nfloat64[] data\n',
}

_TYPESTORE = None


def typestore():
    """Return a rosbags typestore of :data:`MESSAGE_DEFINITIONS` (built once)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import get_typestore, get_types_from_msg, Stores
        store = get_typestore(Stores.EMPTY)
        types = {}
        for name, text in MESSAGE_DEFINITIONS.items():
            types.update(get_types_from_msg(text, name))
        store.register(types)
        _TYPESTORE = store
    return _TYPESTORE


def full_typestore():
    """Return the whole ROS 2 Jazzy typestore of rosbags (for reading any bag)."""
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


# --------------------------------------------------------------------------- encoding

def header(ts, sec: int, nanosec: int, frame_id: str):
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def template_message(msgtype: str, frame_id: str, sec: int, nanosec: int,
                     values: Sequence[float]):
    """
    Build a rosbags message of an output type with the given stamp and values.

    ``values``: PoseStamped (x, y, z, qx, qy, qz, qw), PointStamped (x, y, z),
    TwistStamped (linear xyz, angular xyz), Float64MultiArray the two magnitudes (no
    header, no frame).
    """
    ts = typestore()
    t = ts.types
    v = [float(x) for x in values]
    if msgtype == POINT_STAMPED:
        return t[POINT_STAMPED](header=header(ts, sec, nanosec, frame_id),
                                point=t['geometry_msgs/msg/Point'](x=v[0], y=v[1], z=v[2]))
    if msgtype == POSE_STAMPED:
        return t[POSE_STAMPED](
            header=header(ts, sec, nanosec, frame_id),
            pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=v[0], y=v[1], z=v[2]),
                orientation=t['geometry_msgs/msg/Quaternion'](x=v[3], y=v[4], z=v[5],
                                                              w=v[6])))
    if msgtype == TWIST_STAMPED:
        Vector3 = t['geometry_msgs/msg/Vector3']
        return t[TWIST_STAMPED](
            header=header(ts, sec, nanosec, frame_id),
            twist=t['geometry_msgs/msg/Twist'](linear=Vector3(x=v[0], y=v[1], z=v[2]),
                                               angular=Vector3(x=v[3], y=v[4], z=v[5])))
    if msgtype == FLOAT64_MULTI_ARRAY:
        dims, offset = magnitude_layout_fields()
        Dimension = t['std_msgs/msg/MultiArrayDimension']
        layout = t['std_msgs/msg/MultiArrayLayout'](
            dim=[Dimension(label=label, size=size, stride=stride)
                 for label, size, stride in dims], data_offset=offset)
        return t[FLOAT64_MULTI_ARRAY](layout=layout, data=np.array(v, dtype=np.float64))
    raise ValueError(f'no fixed layout for {msgtype}')

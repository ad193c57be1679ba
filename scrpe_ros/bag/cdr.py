"""
CDR encoding and decoding of the few message types scrpe_ros reads and writes.

Each shortcut here is checked against rosbags' own serialiser and deserialiser in
the tests (test/bag/test_bag.py). No ROS packages: the types come from a rosbags
typestore of :data:`MESSAGE_DEFINITIONS`.
"""

import struct
from typing import Dict, Sequence, Tuple

import numpy as np

from ..topics import FLOAT64_MULTI_ARRAY, JOINT_STATE, magnitude_layout_fields, \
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


#: Number of float64 values at the end of each output type.
TAIL_VALUES = {POSE_STAMPED: 7, TWIST_STAMPED: 6, FLOAT64_MULTI_ARRAY: 2}


class FixedLayoutEncoder:
    """
    CDR bytes of many messages of one type that differ only in stamp and values.

    The bytes of such a message are: 4-byte encapsulation, (for stamped types) sec
    int32 and nanosec uint32, a prefix that is the same for every message (frame_id,
    padding, layout), then ``count`` little-endian float64 values. The template is
    serialised once by rosbags; :meth:`encode` fills a record array.
    """

    def __init__(self, msgtype: str, frame_id: str = 'base_link'):
        ts = typestore()
        self.msgtype = msgtype
        self.count = TAIL_VALUES[msgtype]
        self.stamped = msgtype != FLOAT64_MULTI_ARRAY
        probe_values = [1.0 + k / 8 for k in range(self.count)]
        raw = bytes(ts.serialize_cdr(template_message(msgtype, frame_id, 12345, 678,
                                                      probe_values), msgtype))
        if raw[:2] != b'\x00\x01':
            raise ValueError('expected little-endian CDR from the typestore')
        self.size = len(raw)
        tail = self.size - 8 * self.count
        self.template = np.frombuffer(raw, dtype=np.uint8).copy()
        if self.stamped:
            self.dtype = np.dtype({'names': ['sec', 'nanosec', 'values'],
                                   'formats': ['<i4', '<u4', ('<f8', (self.count,))],
                                   'offsets': [4, 8, tail], 'itemsize': self.size})
        else:
            self.dtype = np.dtype({'names': ['values'],
                                   'formats': [('<f8', (self.count,))],
                                   'offsets': [tail], 'itemsize': self.size})
        # One message is one struct: encapsulation, stamp, the fixed middle, the values.
        if self.stamped:
            self._head, self._middle = raw[:4], raw[12:tail]
            self._one = struct.Struct(f'<4siI{len(self._middle)}s{self.count}d').pack
        else:
            self._head = raw[:tail]
            self._one = struct.Struct(f'<{tail}s{self.count}d').pack
        check = self.encode(np.array([12345]), np.array([678]), np.array([probe_values]))
        if check[0] != raw or self.encode_one(12345, 678, probe_values) != raw:
            raise ValueError(f'{msgtype} does not have a fixed layout')

    def encode_one(self, sec: int, nanosec: int, values: Sequence[float]) -> bytes:
        """Serialise one message (the node's hot path): the same bytes as :meth:`encode`."""
        if self.stamped:
            return self._one(self._head, sec, nanosec, self._middle, *values)
        return self._one(self._head, *values)

    def encode(self, sec: np.ndarray, nanosec: np.ndarray, values: np.ndarray) -> list:
        """Serialise messages (list of bytes) for stamps (M,), (M,) and values (M, count)."""
        m = len(values)
        buffer = np.empty((m, self.size), dtype=np.uint8)
        buffer[:] = self.template
        records = buffer.view(self.dtype).reshape(m)
        if self.stamped:
            records['sec'] = sec
            records['nanosec'] = nanosec
        records['values'] = values
        blob = buffer.tobytes()
        n = self.size
        return [blob[k:k + n] for k in range(0, m * n, n)]


# --------------------------------------------------------------------------- decoding

_STAMP_AND_FRAME = struct.Struct('<iII')
_UINT32 = struct.Struct('<I')


class JointStateDecoder:
    """
    Header stamp, names and positions of serialised JointStates, without the rest.

    A field reader for little-endian CDR that stops after ``position``; rosbags'
    ``deserialize_cdr`` builds the whole message (header, three arrays) and costs
    several times as much. Name blocks already seen are kept (a driver sends the same
    names every time, and equal bytes parse to equal names), so most messages cost
    one slice and one dictionary look-up before the positions. Big-endian data goes to
    rosbags. Malformed data raises ValueError.
    """

    #: Name blocks kept (a recorder has one; shuffled test data has more).
    MAX_BLOCKS = 1024

    def __init__(self):
        self._blocks: Dict[int, Dict[bytes, Tuple[str, ...]]] = {}
        self._kept = 0
        self._doubles: Dict[int, struct.Struct] = {}

    def __call__(self, raw) -> Tuple[int, int, Tuple[str, ...], Sequence[float]]:
        try:
            if raw[0] != 0 or raw[1] != 1:
                return self._rosbags(raw)
            sec, nanosec, frame_length = _STAMP_AND_FRAME.unpack_from(raw, 4)
            # CDR aligns relative to the end of the 4-byte encapsulation header.
            start = 16 + frame_length
            start += -start & 3
            names = None
            for length, blocks in self._blocks.items():
                names = blocks.get(raw[start:start + length])
                if names is not None:
                    end = start + length
                    break
            if names is None:
                names, end = self._read_names(raw, start)
            end += -end & 3
            (count,) = _UINT32.unpack_from(raw, end)
            end += 4
            if count:
                end += -(end - 4) & 7
            doubles = self._doubles.get(count)
            if doubles is None:
                doubles = self._doubles.setdefault(count, struct.Struct(f'<{count}d'))
            return sec, nanosec, names, doubles.unpack_from(raw, end)
        except (struct.error, IndexError, UnicodeDecodeError) as exc:
            raise ValueError(f'undecodable JointState ({exc})') from None

    def _read_names(self, raw, start: int):
        (count,) = _UINT32.unpack_from(raw, start)
        position = start + 4
        names = []
        for _ in range(count):
            position += -position & 3
            (length,) = _UINT32.unpack_from(raw, position)
            if length == 0 or position + 4 + length > len(raw):
                raise struct.error('string past the end of the message')
            names.append(bytes(raw[position + 4:position + 3 + length]).decode())
            position += 4 + length
        names = tuple(names)
        if self._kept < self.MAX_BLOCKS:
            block = bytes(raw[start:position])
            self._blocks.setdefault(len(block), {})[block] = names
            self._kept += 1
        return names, position

    @staticmethod
    def _rosbags(raw):
        try:
            message = typestore().deserialize_cdr(raw, JOINT_STATE)
        except Exception as exc:
            raise ValueError(f'undecodable JointState ({exc})') from None
        stamp = message.header.stamp
        return stamp.sec, stamp.nanosec, tuple(message.name), message.position

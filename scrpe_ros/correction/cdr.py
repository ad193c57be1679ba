# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
CDR bytes of the messages scrpe_ros writes and the joint states it reads, no ROS package.

The node (:mod:`scrpe_ros.ros.node`) and ``scrpe bag`` (:mod:`scrpe_ros.bag`) write
their outputs with :class:`FixedLayoutEncoder` and read joint states with
:class:`JointStateDecoder`; neither needs rosbags or a message package, so the node
starts without rosbags and ``scrpe bag`` without ROS. The tests check both against
rosbags' serialiser and deserialiser, each way (test/bag/test_bag.py).

Plain CDR (XCDR1) as rmw writes it: a 4-byte encapsulation header (0, 1 little-endian
or 0, 0 big-endian, then two zero bytes), then the fields in order, each aligned to
its own size counted from the end of the header; a string is a uint32 length (with
its terminating NUL), the bytes and the NUL; a sequence a uint32 count, then its items.
"""

import struct
from typing import Callable, Dict, List, Sequence, Tuple

import numpy as np

from .outputs import Output, OUTPUTS
from .topics import FLOAT64_MULTI_ARRAY, JOINT_STATE, MAGNITUDE_LABELS, POINT_STAMPED, \
    POSE_STAMPED, TWIST_STAMPED

#: Little-endian CDR's encapsulation header.
LITTLE_ENDIAN = b'\x00\x01\x00\x00'


class CdrWriter:
    """Little-endian CDR, field by field, after the encapsulation header."""

    def __init__(self):
        self.data = bytearray(LITTLE_ENDIAN)
        #: Whether the message starts with a std_msgs/Header (its stamp at bytes 4-12).
        self.stamped = False

    def align(self, size: int) -> None:
        self.data += bytes(-(len(self.data) - 4) % size)

    def uint32(self, value: int) -> None:
        self.align(4)
        self.data += struct.pack('<I', value)

    def string(self, text: str) -> None:
        raw = text.encode() + b'\x00'
        self.uint32(len(raw))
        self.data += raw

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        """std_msgs/Header: builtin_interfaces/Time stamp, string frame_id."""
        self.stamped = len(self.data) == len(LITTLE_ENDIAN)
        self.align(4)
        self.data += struct.pack('<iI', sec, nanosec)
        self.string(frame_id)


def _stamped(count: int) -> Callable[[CdrWriter, str, Sequence[str]], int]:
    """Return the prefix of a Header, then ``count`` float64 (PoseStamped: 7, ...)."""
    def prefix(writer: CdrWriter, frame_id: str, labels: Sequence[str]) -> int:
        writer.header(0, 0, frame_id)
        return count
    return prefix


def _multi_array(writer: CdrWriter, frame_id: str, labels: Sequence[str]) -> int:
    """std_msgs/Float64MultiArray: one dimension labelled with its entries, comma-joined."""
    writer.uint32(1)  # layout.dim: one MultiArrayDimension
    writer.string(','.join(labels))
    writer.uint32(len(labels))  # size
    writer.uint32(len(labels))  # stride
    writer.uint32(0)  # layout.data_offset
    writer.uint32(len(labels))  # data: the count, then the values
    return len(labels)


#: The output message types: write what comes before the float64 values (a Header,
#: a layout), return how many values follow. A new output type is one entry here.
PREFIXES: Dict[str, Callable[[CdrWriter, str, Sequence[str]], int]] = {
    POSE_STAMPED: _stamped(7),
    POINT_STAMPED: _stamped(3),
    TWIST_STAMPED: _stamped(6),
    FLOAT64_MULTI_ARRAY: _multi_array,
}


class FixedLayoutEncoder:
    """
    CDR bytes of many messages of one type that differ only in stamp and values.

    The bytes of such a message are: 4-byte encapsulation, (for stamped types) sec
    int32 and nanosec uint32, a prefix that is the same for every message (frame_id,
    padding, layout), then ``count`` little-endian float64 values. The prefix is
    written once (:data:`PREFIXES`); :meth:`encode` fills a record array, and
    :meth:`encode_one` packs one struct. ``labels``: the entries of a
    Float64MultiArray (default the error magnitudes'); other types ignore them.
    """

    def __init__(self, msgtype: str, frame_id: str = 'base_link',
                 labels: Sequence[str] = MAGNITUDE_LABELS):
        if msgtype not in PREFIXES:
            raise ValueError(f'no fixed layout for {msgtype}')
        writer = CdrWriter()
        self.msgtype = msgtype
        self.count = PREFIXES[msgtype](writer, frame_id, labels)
        self.stamped = writer.stamped
        writer.align(8)
        raw = bytes(writer.data)
        tail = len(raw)
        self.size = tail + 8 * self.count
        self.template = np.frombuffer(raw + bytes(8 * self.count), dtype=np.uint8).copy()
        if self.stamped:
            self.dtype = np.dtype({'names': ['sec', 'nanosec', 'values'],
                                   'formats': ['<i4', '<u4', ('<f8', (self.count,))],
                                   'offsets': [4, 8, tail], 'itemsize': self.size})
            # One message is one struct: encapsulation, stamp, the fixed middle, values.
            self._head, self._middle = raw[:4], raw[12:tail]
            self._one = struct.Struct(f'<4siI{len(self._middle)}s{self.count}d').pack
        else:
            self.dtype = np.dtype({'names': ['values'],
                                   'formats': [('<f8', (self.count,))],
                                   'offsets': [tail], 'itemsize': self.size})
            self._head = raw
            self._one = struct.Struct(f'<{tail}s{self.count}d').pack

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


def output_encoder(output: Output, frame_id: str) -> FixedLayoutEncoder:
    """Return the encoder of one output row: its type, labels, and one value per field."""
    encoder = FixedLayoutEncoder(output.msgtype, frame_id, output.labels)
    if encoder.count != len(output.fields):
        raise ValueError(f'output {output.name}: {output.msgtype} carries {encoder.count} '
                         f'values, the row names {len(output.fields)} fields')
    return encoder


def output_encoders(frame_id: str) -> List[FixedLayoutEncoder]:
    """Return the encoder of each row of :data:`scrpe_ros.correction.outputs.OUTPUTS`, in order."""
    return [output_encoder(output, frame_id) for output in OUTPUTS]


# --------------------------------------------------------------------------- decoding

class _Order:
    """The structs of one byte order, and the name blocks seen in it."""

    def __init__(self, order: str):
        self.stamp_and_frame = struct.Struct(order + 'iII')
        self.uint32 = struct.Struct(order + 'I')
        self.order = order
        self.doubles: Dict[int, struct.Struct] = {}
        self.blocks: Dict[int, Dict[bytes, Tuple[str, ...]]] = {}


class JointStateDecoder:
    """
    Header stamp, names and positions of serialised JointStates, without the rest.

    A field reader for CDR (either byte order) that stops after ``position``; building
    the whole message (header, three arrays) costs several times as much. Name blocks
    already seen are kept (a driver sends the same names every time, and equal bytes
    parse to equal names), so most messages cost one slice and one dictionary look-up
    before the positions. Malformed data (or another encapsulation) raises ValueError.
    """

    #: Name blocks kept (a recorder has one; shuffled test data has more).
    MAX_BLOCKS = 1024
    #: The message type read.
    msgtype = JOINT_STATE

    def __init__(self):
        self._orders = (_Order('>'), _Order('<'))  # encapsulation byte 1: 0 BE, 1 LE
        self._kept = 0

    def __call__(self, raw) -> Tuple[int, int, Tuple[str, ...], Sequence[float]]:
        try:
            if raw[0] != 0 or raw[1] > 1:
                raise ValueError(f'unsupported encapsulation {bytes(raw[:2]).hex()}')
            order = self._orders[raw[1]]
            sec, nanosec, frame_length = order.stamp_and_frame.unpack_from(raw, 4)
            # CDR aligns relative to the end of the 4-byte encapsulation header.
            start = 16 + frame_length
            start += -start & 3
            names = None
            for length, blocks in order.blocks.items():
                names = blocks.get(raw[start:start + length])
                if names is not None:
                    end = start + length
                    break
            if names is None:
                names, end = self._read_names(raw, start, order)
            end += -end & 3
            (count,) = order.uint32.unpack_from(raw, end)
            end += 4
            if count:
                end += -(end - 4) & 7
            doubles = order.doubles.get(count)
            if doubles is None:
                doubles = order.doubles.setdefault(count,
                                                   struct.Struct(f'{order.order}{count}d'))
            return sec, nanosec, names, doubles.unpack_from(raw, end)
        except (struct.error, IndexError, UnicodeDecodeError, ValueError) as exc:
            raise ValueError(f'undecodable JointState ({exc})') from None

    def _read_names(self, raw, start: int, order: _Order):
        (count,) = order.uint32.unpack_from(raw, start)
        position = start + 4
        names = []
        for _ in range(count):
            position += -position & 3
            (length,) = order.uint32.unpack_from(raw, position)
            if length == 0 or position + 4 + length > len(raw):
                raise struct.error('string past the end of the message')
            names.append(bytes(raw[position + 4:position + 3 + length]).decode())
            position += 4 + length
        names = tuple(names)
        if self._kept < self.MAX_BLOCKS:
            block = bytes(raw[start:position])
            order.blocks.setdefault(len(block), {})[block] = names
            self._kept += 1
        return names, position

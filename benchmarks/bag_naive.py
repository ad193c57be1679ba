# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The straightforward script that ``scrpe bag`` is measured against.

Reads each JointState with rosbags, matches the joints by name, computes the exact
perturbed forward kinematics in NumPy (scrpe_ros.model.kinematics.exact_pose) for that one
message and writes one PoseStamped per message. No batching, no templates.

    .venv/bin/python benchmarks/bag_naive.py INPUT_BAG OUTPUT_BAG --robot puma600 \
        --errors puma600
"""

import argparse
import math
import sys

import numpy as np
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import get_typestore, Stores
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.resources import resolve


def rotation_to_quaternion(R):
    """Quaternion (x, y, z, w) of a rotation matrix, the textbook way."""
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2,
                      R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2,
                      R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2,
                      R[1, 0] - R[0, 1])
    return x, y, z, w


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('input')
    parser.add_argument('output')
    parser.add_argument('--robot', required=True)
    parser.add_argument('--errors')
    parser.add_argument('--topic', default='/joint_states')
    args = parser.parse_args(argv)
    robot = load_robot(resolve(args.robot))
    errors = load_errors(resolve(args.errors, 'errors'), robot) if args.errors else None
    ts = get_typestore(Stores.ROS2_JAZZY)
    PoseStamped = ts.types['geometry_msgs/msg/PoseStamped']
    Pose = ts.types['geometry_msgs/msg/Pose']
    Point = ts.types['geometry_msgs/msg/Point']
    Quaternion = ts.types['geometry_msgs/msg/Quaternion']
    Header = ts.types['std_msgs/msg/Header']
    written = skipped = 0
    with Reader(args.input) as reader, Writer(args.output, version=9) as writer:
        out = writer.add_connection('/scrpe_node/corrected_pose', PoseStamped.__msgtype__,
                                    typestore=ts)
        connections = [c for c in reader.connections if c.topic == args.topic]
        for _, time, raw in reader.messages(connections):
            message = ts.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
            lookup = dict(zip(message.name, message.position))
            if len(message.name) != len(message.position) or \
                    any(n not in lookup for n in robot.joint_names):
                skipped += 1
                continue
            q = np.array([lookup[n] for n in robot.joint_names])
            if not np.all(np.isfinite(q)):
                skipped += 1
                continue
            T = exact_pose(robot, q, errors)
            x, y, z, w = rotation_to_quaternion(T)
            pose = PoseStamped(
                header=Header(stamp=message.header.stamp, frame_id='base_link'),
                pose=Pose(position=Point(x=T[0, 3], y=T[1, 3], z=T[2, 3]),
                          orientation=Quaternion(x=x, y=y, z=z, w=w)))
            writer.write(out, time, ts.serialize_cdr(pose, PoseStamped.__msgtype__))
            written += 1
    print(f'naive: wrote {written}, skipped {skipped}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

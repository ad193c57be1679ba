# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe bag`` against rosbags + chunked NumPy exact kinematics, time and peak memory.

The bags are made with rosbags itself (Writer, serialize_cdr): puma600 joint states at
500 Hz, one driver's name order plus a gripper joint. The peer reads each message with
rosbags' deserialiser, evaluates the exact perturbed and nominal kinematics
(:func:`scrpe_ros.model.kinematics.exact_pose`) a chunk of 4096 at a time in NumPy and writes
the same four topics as ``scrpe bag`` with rosbags' serialiser and Writer. Both run as
whole processes; wall time and peak RSS (os.wait4 of the child) per run, median of
``--repeat``. Memory is measured at two bag lengths for every output ``scrpe bag``
writes (sqlite3, mcap, with CSV and plot, compressed, split): flat means the peak at
the longer bag within 20 % of the shorter one's.

    .venv/bin/python benchmarks/bag_peer.py [--messages 200000 2000000] [--repeat 3]
"""

import argparse
import os
import shutil
import statistics
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from children import print_table, run_child  # noqa: E402, I100 (beside this file)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)
CHUNK = 4096
SIZES = (200_000, 2_000_000)
QUICK_SIZES = (20_000, 200_000)
#: Output forms of scrpe bag measured for memory: (label, storage, extra arguments).
FORMS = (
    ('sqlite3', 'sqlite3', []),
    ('mcap', 'mcap', []),
    ('sqlite3 + csv + plot', 'sqlite3', ['--csv', '{work}/out.csv', '--plot',
                                         '{work}/out.png']),
    ('mcap, file compression', 'mcap', ['--compression-mode', 'file']),
    ('sqlite3, message compression', 'sqlite3', ['--compression-mode', 'message']),
    ('mcap, split 64 MB', 'mcap', ['--max-bag-size', str(64 << 20)]),
)


def make_bag(path: str, count: int, storage: str) -> None:
    """Write ``count`` JointStates with rosbags (puma600 and a gripper joint, 500 Hz)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState = ts.types['sensor_msgs/msg/JointState']
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    names = [f'joint{k}' for k in range(1, 7)] + ['gripper_finger_joint']
    rng = np.random.default_rng(7)
    phases, freqs = rng.uniform(0, 2 * np.pi, 7), rng.uniform(0.1, 0.5, 7)
    plugin = StoragePlugin.SQLITE3 if storage == 'sqlite3' else StoragePlugin.MCAP
    start = 1_700_000_000 * 10**9
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connection = writer.add_connection('/joint_states', JointState.__msgtype__,
                                           typestore=ts)
        for first in range(0, count, CHUNK):
            k = np.arange(first, min(first + CHUNK, count))
            values = np.sin(2 * np.pi * freqs * (k[:, None] / 500.0) + phases)
            for i, row in zip(k.tolist(), values):
                stamp = start + i * 2_000_000
                message = JointState(
                    header=Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9),
                                  frame_id=''),
                    name=names, position=row, velocity=np.zeros(0), effort=np.zeros(0))
                writer.write(connection, stamp + 100_000,
                             ts.serialize_cdr(message, JointState.__msgtype__))


def quaternions(R: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of rotation matrices (M, 3, 3), w >= 0 (Shepperd's method)."""
    m = R.shape[0]
    out = np.empty((m, 4))
    trace = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    w = np.sqrt(np.maximum(1 + trace, 0)) / 2
    x = np.sqrt(np.maximum(1 + R[:, 0, 0] - R[:, 1, 1] - R[:, 2, 2], 0)) / 2
    y = np.sqrt(np.maximum(1 - R[:, 0, 0] + R[:, 1, 1] - R[:, 2, 2], 0)) / 2
    z = np.sqrt(np.maximum(1 - R[:, 0, 0] - R[:, 1, 1] + R[:, 2, 2], 0)) / 2
    out[:, 0] = np.copysign(x, R[:, 2, 1] - R[:, 1, 2])
    out[:, 1] = np.copysign(y, R[:, 0, 2] - R[:, 2, 0])
    out[:, 2] = np.copysign(z, R[:, 1, 0] - R[:, 0, 1])
    out[:, 3] = w
    return out


def rotation_vectors(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (M, 3) of rotation matrices (M, 3, 3) (small angles fine)."""
    angle = np.arccos(np.clip((R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1) / 2, -1, 1))
    axis = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0],
                     R[:, 1, 0] - R[:, 0, 1]], axis=1)
    factor = np.where(angle > 1e-12, angle / (2 * np.sin(np.maximum(angle, 1e-12))), 0.5)
    return axis * factor[:, None]


def peer(args) -> int:
    """Correct a bag with rosbags and NumPy exact kinematics, chunk by chunk."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    from scrpe_ros.model.errors_file import load_errors
    from scrpe_ros.model.kinematics import exact_pose
    from scrpe_ros.model.robot_file import load_robot
    from scrpe_ros.resources import resolve
    robot = load_robot(resolve(args.robot))
    errors = load_errors(resolve(args.errors, 'errors'), robot)
    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    Header = t['std_msgs/msg/Header']
    Point, Quaternion = t['geometry_msgs/msg/Point'], t['geometry_msgs/msg/Quaternion']
    Vector3 = t['geometry_msgs/msg/Vector3']
    pose_type, twist_type = 'geometry_msgs/msg/PoseStamped', 'geometry_msgs/msg/TwistStamped'
    array_type = 'std_msgs/msg/Float64MultiArray'
    layout = t['std_msgs/msg/MultiArrayLayout'](dim=[t['std_msgs/msg/MultiArrayDimension'](
        label='position_m, orientation_rad', size=2, stride=2)], data_offset=0)
    written = 0
    mcap = any(name.endswith('.mcap') for name in os.listdir(args.input))
    plugin = StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3
    with Reader(args.input) as reader, \
            Writer(args.output, version=9, storage_plugin=plugin) as writer:
        topics = [('corrected_pose', pose_type), ('nominal_pose', pose_type),
                  ('pose_error', twist_type), ('error_magnitude', array_type)]
        out = [writer.add_connection(f'/scrpe_node/{name}', msgtype, typestore=ts)
               for name, msgtype in topics]
        connections = [c for c in reader.connections if c.topic == '/joint_states']

        def flush(chunk):
            nonlocal written
            q = np.array([row for _, row, _ in chunk])
            exact, nominal = exact_pose(robot, q, errors), exact_pose(robot, q)
            delta = exact[:, :3, 3] - nominal[:, :3, 3]
            turn = rotation_vectors(exact[:, :3, :3] @ np.swapaxes(nominal[:, :3, :3], 1, 2))
            magnitudes = np.stack([np.linalg.norm(delta, axis=1),
                                   np.linalg.norm(turn, axis=1)], axis=1)
            poses = [(exact[:, :3, 3], quaternions(exact[:, :3, :3])),
                     (nominal[:, :3, 3], quaternions(nominal[:, :3, :3]))]
            for i, (time_ns, _, stamp) in enumerate(chunk):
                header = Header(stamp=stamp, frame_id='base_link')
                for connection, (p, o) in zip(out, poses):
                    message = t[pose_type](header=header, pose=t['geometry_msgs/msg/Pose'](
                        position=Point(x=p[i, 0], y=p[i, 1], z=p[i, 2]),
                        orientation=Quaternion(x=o[i, 0], y=o[i, 1], z=o[i, 2], w=o[i, 3])))
                    writer.write(connection, time_ns, ts.serialize_cdr(message, pose_type))
                twist = t[twist_type](header=header, twist=t['geometry_msgs/msg/Twist'](
                    linear=Vector3(x=delta[i, 0], y=delta[i, 1], z=delta[i, 2]),
                    angular=Vector3(x=turn[i, 0], y=turn[i, 1], z=turn[i, 2])))
                writer.write(out[2], time_ns, ts.serialize_cdr(twist, twist_type))
                array = t[array_type](layout=layout, data=magnitudes[i])
                writer.write(out[3], time_ns, ts.serialize_cdr(array, array_type))
            written += len(chunk)

        chunk = []
        for _, time_ns, raw in reader.messages(connections):
            message = ts.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')
            lookup = dict(zip(message.name, message.position))
            try:
                row = [lookup[name] for name in robot.joint_names]
            except KeyError:
                continue
            chunk.append((time_ns, row, message.header.stamp))
            if len(chunk) == CHUNK:
                flush(chunk)
                chunk = []
        if chunk:
            flush(chunk)
    print(f'peer: wrote {written} x 4')
    return 0


def measured(command):
    """Return (wall s, peak RSS MB, CPU s) of ``command`` run as a child."""
    child = run_child(command, keep='stderr')
    return child.wall, child.peak_mb, child.cpu


def scrpe_command(source, output, work, extra=()):
    """Return the scrpe bag command line (model cache in work/cache)."""
    return [os.path.join(BIN, 'scrpe'), 'bag', source, '--robot', 'puma600', '--errors',
            'puma600', '--output', output, '--force', '--cache-dir',
            os.path.join(work, 'cache')] + [a.format(work=work) for a in extra]


def measure(quick: bool = False, sizes=None, repeat: int = 3, forms=FORMS) -> list:
    """
    Time and memory of scrpe bag and of the peer; a list of dicts {name, ours, peer, unit}.

    Throughput (messages/s, median of ``repeat``) of scrpe bag and the peer on sqlite3
    at the longest size; peak RSS (MB) of each output form at each size (one run each
    after the timed ones; the peer's for the plain storages).
    """
    sizes = sizes or (QUICK_SIZES if quick else SIZES)
    figures = []
    work = tempfile.mkdtemp(prefix='scrpe_bag_peer_')
    try:
        sources = {}
        for storage in ('sqlite3', 'mcap'):
            for n in sizes:
                sources[storage, n] = os.path.join(work, f'in_{storage}_{n}')
                make_bag(sources[storage, n], n, storage)
        output = os.path.join(work, 'out')
        measured(scrpe_command(sources['sqlite3', sizes[0]], output, work))
        for storage in ('sqlite3', 'mcap'):
            n = sizes[-1]
            source = sources[storage, n]
            ours = [measured(scrpe_command(source, output, work)) for _ in range(repeat)]
            theirs = []
            for _ in range(repeat):
                shutil.rmtree(output, ignore_errors=True)
                theirs.append(measured([sys.executable, os.path.abspath(__file__), 'peer',
                                        source, output]))
            figures.append({'name': f'scrpe bag {n} msgs, {storage}: throughput',
                            'ours': n / statistics.median(r[0] for r in ours),
                            'peer': n / statistics.median(r[0] for r in theirs),
                            'unit': 'msg/s'})
            figures.append({'name': f'scrpe bag {n} msgs, {storage}: CPU throughput',
                            'ours': n / statistics.median(r[2] for r in ours),
                            'peer': n / statistics.median(r[2] for r in theirs),
                            'unit': 'msg/CPU s'})
            figures.append({'name': f'scrpe bag {n} msgs, {storage}: peak RSS',
                            'ours': statistics.median(r[1] for r in ours),
                            'peer': statistics.median(r[1] for r in theirs), 'unit': 'MB'})
        for label, storage, extra in forms:
            peaks = [measured(scrpe_command(sources[storage, n], output, work, extra))[1]
                     for n in sizes]
            figures.append({'name': f'scrpe bag peak RSS {sizes[-1]} vs {sizes[0]} msgs, '
                                    f'{label}', 'ours': peaks[-1], 'peer': peaks[0],
                            'unit': 'MB', 'note': 'peer column: scrpe at the shorter bag'})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return figures


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    sub = parser.add_subparsers(dest='step')
    p = sub.add_parser('peer', help='the rosbags + NumPy peer on one bag')
    p.add_argument('input')
    p.add_argument('output')
    p.add_argument('--robot', default='puma600')
    p.add_argument('--errors', default='puma600')
    parser.add_argument('--messages', type=int, nargs='+', default=None)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--quick', action='store_true', help=f'sizes {QUICK_SIZES}')
    args = parser.parse_args(argv)
    if args.step == 'peer':
        return peer(args)
    figures = measure(args.quick, args.messages, args.repeat)
    print(f'scrpe bag vs rosbags + chunked NumPy exact FK: medians of {args.repeat} '
          'whole-process runs (peak RSS rows: ours = longer bag, peer column = shorter)')
    print_table(figures)
    return 0


if __name__ == '__main__':
    sys.exit(main())

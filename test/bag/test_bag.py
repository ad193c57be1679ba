# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""``scrpe bag``: rosbag2 joint states in, the node's topics out, checked value by value."""

import io
import math
import os

from conftest import errors_path, robot_path, ROOT
import numpy as np
import pytest
from scrpe_ros.bag import message_types, processing
from scrpe_ros.bag.message_types import full_typestore, MESSAGE_DEFINITIONS, template_message, \
    typestore
from scrpe_ros.bag.processing import BagSummary, process_bag, read_messages
from scrpe_ros.bag.storage import bag_files, synthetic_joint_states, write_joint_state_bag
from scrpe_ros.bag.writing import atomic_bag_writer, BagOptions, write_many
from scrpe_ros.cli import main as cli_main
from scrpe_ros.commands.progress import ProgressBar
from scrpe_ros.correction.cdr import FixedLayoutEncoder, JointStateDecoder
from scrpe_ros.correction.outputs import output_topics
from scrpe_ros.correction.pose_corrector import PoseCorrector
from scrpe_ros.correction.topics import FLOAT64_MULTI_ARRAY, JOINT_STATE, POSE_STAMPED, \
    TWIST_STAMPED
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model

DATA = os.path.join(ROOT, 'test', 'data')
EXAMPLE_BAG = os.path.join(DATA, 'planar3_joint_states')
#: The recipe of test/data/planar3_joint_states (see test/data/README.md).
EXAMPLE_RECIPE = {'count': 60, 'rate_hz': 50.0, 'bad_every': 10, 'seed': 3}


@pytest.fixture(scope='module')
def planar():
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    return robot, errors, load_compiled_model(robot, 2)


@pytest.fixture(scope='module')
def corrector(planar):
    robot, errors, model = planar
    return PoseCorrector(robot, model, errors)


def quaternion_rotation_vector(q_to, q_from):
    """Rotation vector of q_to * conj(q_from), quaternions (x, y, z, w): independent path."""
    x1, y1, z1, w1 = q_to
    x2, y2, z2, w2 = -q_from[0], -q_from[1], -q_from[2], q_from[3]
    v = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                  w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    if w < 0:
        v, w = -v, -w
    s = np.linalg.norm(v)
    return v * (2 * math.atan2(s, w) / s) if s > 0 else v


def stamp_ns(message):
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


def make_input(path, robot, storage, count=120, bad_every=7, seed=1):
    samples = synthetic_joint_states(robot.joint_names, count, rate_hz=200.0,
                                     amplitude=1.2, bad_every=bad_every, seed=seed)
    write_joint_state_bag(path, samples, storage=storage)
    return samples


def good_samples(samples, robot, max_age_ns=500_000_000):
    """
    Return the poses a correct merge gives, with q in model order (independent of the package).

    robot_state_publisher's rule: bad messages (unequal lengths, a non-finite robot
    joint) merge nothing; the others update the robot joints they name; a message that
    updates one gives the merged state once every joint is known and none is older
    than ``max_age_ns``.
    """
    out, latest = [], {}
    for s in samples:
        if len(s.names) != len(s.positions):
            continue
        update = {n: v for n, v in zip(s.names, s.positions) if n in robot.joint_names}
        if not update or not all(np.isfinite(list(update.values()))):
            continue
        latest.update({n: (v, s.stamp_ns) for n, v in update.items()})
        if len(latest) == robot.dof and all(
                s.stamp_ns - stamp <= max_age_ns for _, stamp in latest.values()):
            out.append((s, np.array([latest[n][0] for n in robot.joint_names])))
    return out


def test_encoder_matches_rosbags_serializer():
    ts = typestore()
    rng = np.random.default_rng(5)
    for frame in ('base_link', 'w', 'a_much_longer_frame_name'):
        for msgtype in (POSE_STAMPED, TWIST_STAMPED, FLOAT64_MULTI_ARRAY):
            encoder = FixedLayoutEncoder(msgtype, frame)
            values = rng.normal(size=(9, encoder.count))
            sec = rng.integers(0, 2**31 - 1, 9)
            nanosec = rng.integers(0, 10**9, 9)
            encoded = encoder.encode(sec, nanosec, values)
            for k in range(9):
                message = template_message(msgtype, frame, int(sec[k]), int(nanosec[k]),
                                           values[k])
                assert encoded[k] == bytes(ts.serialize_cdr(message, msgtype))


def test_small_typestore_equals_jazzy():
    small, full = typestore(), full_typestore()
    for name in MESSAGE_DEFINITIONS:
        assert small.generate_msgdef(name, ros_version=2) == \
            full.generate_msgdef(name, ros_version=2)
        assert small.hash_rihs01(name) == full.hash_rihs01(name)
    message = template_message(POSE_STAMPED, 'base_link', 3, 4, range(7))
    assert bytes(small.serialize_cdr(message, POSE_STAMPED)) == \
        bytes(full.serialize_cdr(full.types[POSE_STAMPED](
            header=full.types['std_msgs/msg/Header'](
                stamp=full.types['builtin_interfaces/msg/Time'](sec=3, nanosec=4),
                frame_id='base_link'),
            pose=full.types['geometry_msgs/msg/Pose'](
                position=full.types['geometry_msgs/msg/Point'](x=0.0, y=1.0, z=2.0),
                orientation=full.types['geometry_msgs/msg/Quaternion'](
                    x=3.0, y=4.0, z=5.0, w=6.0))), POSE_STAMPED))


def test_joint_state_decoder_matches_rosbags():
    ts = typestore()
    JointState = ts.types[JOINT_STATE]
    rng = np.random.default_rng(8)
    decode = JointStateDecoder()
    raws = []
    for k in range(60):
        count = int(rng.integers(0, 5))
        names = [f'j{"x" * int(rng.integers(0, 6))}{i}' for i in range(count)]
        message = JointState(
            header=message_types.header(
                ts, int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9)),
                'f' * int(rng.integers(0, 7))),
            name=names if k % 5 else names[::-1],
            position=rng.normal(size=count + (k % 3 == 0)),
            velocity=rng.normal(size=int(rng.integers(0, 3))), effort=np.zeros(0))
        little = k % 7 != 3
        raws.append((bytes(ts.serialize_cdr(message, JOINT_STATE,
                                            little_endian=little)), message))
    for raw, message in raws + raws:  # the second pass hits the kept name blocks
        sec, nanosec, names, positions = decode(raw)
        assert (sec, nanosec) == (message.header.stamp.sec, message.header.stamp.nanosec)
        assert names == tuple(message.name)
        np.testing.assert_array_equal(np.asarray(positions), message.position)
    with pytest.raises(ValueError, match='undecodable'):
        decode(raws[1][0][:30])
    with pytest.raises(ValueError, match='undecodable'):
        decode(b'\x07\x07\x00\x00' + raws[1][0][4:])


def parts_by_duration(times, duration_ns) -> int:
    """Count the parts ros2 bag record's rule makes: a new one before passing the span."""
    parts, low, high = 0, None, None
    for time in times:
        if low is None or max(high, time) - min(low, time) > duration_ns:
            parts, low, high = parts + 1, time, time
        low, high = min(low, time), max(high, time)
    return parts


WRITE_OPTIONS = {'plain': BagOptions(), 'file': BagOptions(compression_mode='file'),
                 'message': BagOptions(compression_mode='message'),
                 'split': BagOptions(max_bag_duration=300.0)}


@pytest.mark.parametrize('form', sorted(WRITE_OPTIONS))
@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_write_many_equals_message_by_message(tmp_path, storage, form):
    """The bulk writer gives the bag Writer.write gives (mcap: the same bytes)."""
    from rosbags.rosbag2 import Reader
    ts = full_typestore()
    rng = np.random.default_rng(2)
    batches = []
    # Crosses 1 MiB chunk ends inside and between calls; fewer messages where the
    # message-by-message side is slow (a compression or a part check per message).
    sizes = (3, 9000, 1, 14000) if form in ('plain', 'file') else (3, 4000, 1, 5000)
    for n in sizes:
        times = sorted(rng.integers(0, 10**12, n).tolist())
        columns = [[rng.bytes(size) for _ in range(n)] for size in (60, 84, 12)]
        batches.append((times, columns))
    contents = []
    for name, bulk in (('bulk', True), ('single', False)):
        (tmp_path / name).mkdir()
        path = tmp_path / name / 'out'  # same name: the name is inside the mcap file
        with atomic_bag_writer(path, storage, options=WRITE_OPTIONS[form]) as writer:
            connections = [writer.add_connection(f'/t{k}', 'std_msgs/msg/Empty',
                                                 typestore=ts) for k in range(3)]
            for times, columns in batches:
                if bulk:
                    write_many(writer, connections, times, columns)
                else:
                    for i, time in enumerate(times):
                        for k in range(3):
                            writer.write(connections[k], time, columns[k][i])
        with Reader(path) as reader:
            contents.append(([(c.topic, t, bytes(d)) for c, t, d in reader.messages()],
                             reader.message_count, reader.start_time, reader.end_time))
    assert contents[0] == contents[1]
    assert contents[0][1] == 3 * sum(sizes)
    files = bag_files(tmp_path / 'bulk' / 'out')
    assert files == bag_files(tmp_path / 'single' / 'out')
    assert len(files) == (parts_by_duration(sum((t for t, _ in batches), []), 300e9)
                          if form == 'split' else 1)
    assert form != 'split' or len(files) > 4
    if storage == 'mcap':
        for name in files:
            assert (tmp_path / 'bulk' / 'out' / name).read_bytes() == \
                (tmp_path / 'single' / 'out' / name).read_bytes()


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_bag_outputs_against_exact_kinematics(tmp_path, planar, corrector, storage):
    robot, errors, _ = planar
    samples = make_input(tmp_path / 'in', robot, storage)
    summary = process_bag(tmp_path / 'in', tmp_path / 'out', corrector,
                          csv_path=str(tmp_path / 'out.csv'))
    good = good_samples(samples, robot)
    assert summary.processed == len(good)
    assert summary.skipped_total == len(samples) - len(good)
    # A message without one of the arm's joints is merged, not refused.
    assert set(summary.skipped) == {'non-finite position', 'unequal lengths'}
    assert any(not set(robot.joint_names) <= set(s.names) for s, _ in good)
    assert summary.storage == storage
    with open(tmp_path / 'out' / 'metadata.yaml') as stream:
        assert f'storage_identifier: {storage}' in stream.read()

    out = read_messages(tmp_path / 'out')
    assert sorted(out) == sorted(t for t, _ in output_topics())
    for topic, msgtype in output_topics():
        assert len(out[topic]) == len(good)
        assert all(type(m).__msgtype__ == msgtype for _, m in out[topic])
    corrected = out['/scrpe_node/corrected_pose']
    nominal = out['/scrpe_node/nominal_pose']
    twist = out['/scrpe_node/pose_error']
    magnitude = out['/scrpe_node/error_magnitude']
    for k, (sample, q) in enumerate(good):
        for topic in ('/scrpe_node/corrected_pose', '/scrpe_node/nominal_pose',
                      '/scrpe_node/pose_error'):
            time, message = out[topic][k]
            assert time == sample.bag_time_ns
            assert stamp_ns(message) == sample.stamp_ns
            assert message.header.frame_id == 'base_link'
        assert magnitude[k][0] == sample.bag_time_ns
        T_nominal = exact_pose(robot, q)
        T_actual = exact_pose(robot, q, errors)
        n = nominal[k][1].pose
        c = corrected[k][1].pose
        p_nominal = np.array([n.position.x, n.position.y, n.position.z])
        p_corrected = np.array([c.position.x, c.position.y, c.position.z])
        q_nominal = np.array([n.orientation.x, n.orientation.y, n.orientation.z,
                              n.orientation.w])
        q_corrected = np.array([c.orientation.x, c.orientation.y, c.orientation.z,
                                c.orientation.w])
        np.testing.assert_allclose(p_nominal, T_nominal[:3, 3], atol=1e-12)
        # Second-order model, errors ~1.6 mm / 1.7 mrad: residual ~ e^3 * reach.
        np.testing.assert_allclose(p_corrected, T_actual[:3, 3], atol=1e-7)
        t = twist[k][1].twist
        linear = np.array([t.linear.x, t.linear.y, t.linear.z])
        angular = np.array([t.angular.x, t.angular.y, t.angular.z])
        np.testing.assert_allclose(linear, p_corrected - p_nominal, atol=1e-15)
        np.testing.assert_allclose(angular, quaternion_rotation_vector(q_corrected,
                                                                       q_nominal), atol=1e-12)
        data = magnitude[k][1].data
        assert data[0] == pytest.approx(np.linalg.norm(linear), abs=1e-15)
        assert data[1] == pytest.approx(np.linalg.norm(angular), abs=1e-15)
        # The node evaluates one message at a time: the same numbers to 1e-12.
        single = corrector.record(q.tolist())
        np.testing.assert_allclose(p_corrected, single.corrected_position, atol=1e-12)
        np.testing.assert_allclose(q_corrected, single.corrected_quaternion, atol=1e-12)

    layout = magnitude[0][1].layout
    assert [(d.label, d.size, d.stride) for d in layout.dim] == \
        [('position_error_m,orientation_error_rad', 2, 2)]
    assert layout.data_offset == 0

    rows = (tmp_path / 'out.csv').read_text().splitlines()
    header = rows[0].split(',')
    assert len(rows) == len(good) + 1
    assert header[:4] == ['stamp', 'joint1', 'joint2', 'joint3']
    last = dict(zip(header, rows[-1].split(',')))
    sample, q = good[-1]
    sec, nanosec = divmod(sample.stamp_ns, 10**9)
    assert last['stamp'] == f'{sec}.{nanosec:09d}'
    assert float(last['joint2']) == q[1]
    assert float(last['corrected_x']) == corrected[-1][1].pose.position.x
    assert float(last['nominal_qw']) == nominal[-1][1].pose.orientation.w
    assert float(last['orientation_error_rad']) == magnitude[-1][1].data[1]


def test_summary_statistics(tmp_path, planar, corrector):
    robot = planar[0]
    make_input(tmp_path / 'in', robot, 'sqlite3', count=50)
    summary = process_bag(tmp_path / 'in', tmp_path / 'out', corrector)
    values = np.array([m.data for _, m in
                       read_messages(tmp_path / 'out')['/scrpe_node/error_magnitude']])
    stats = summary.statistics()
    for k, key in enumerate(('position_mm', 'orientation_mrad')):
        column = values[:, k] * 1e3
        assert stats[key] == pytest.approx((column.max(), column.mean(),
                                            np.percentile(column, 95)), rel=1e-12)
    line = summary.summary_line()
    assert line.startswith(f'processed {summary.processed}; skipped {summary.skipped_total} (')
    assert f'max {stats["position_mm"][0]:.6g}' in line
    assert f'p95 {stats["orientation_mrad"][2]:.6g}' in line


def test_joint_prefix_and_node_name(tmp_path, planar):
    robot, errors, model = planar
    samples = synthetic_joint_states(['ur_' + n for n in robot.joint_names], 10,
                                     bad_every=0)
    write_joint_state_bag(tmp_path / 'in', samples, topic='/robot/joint_states')
    corrector = PoseCorrector(robot, model, errors, prefix='ur_')
    summary = process_bag(tmp_path / 'in', tmp_path / 'out', corrector,
                          topic='/robot/joint_states', base_frame='world',
                          node_name='arm_corrector')
    out = read_messages(tmp_path / 'out')
    assert summary.processed == 10
    assert sorted(out) == sorted(t for t, _ in output_topics('arm_corrector'))
    pose = out['/arm_corrector/nominal_pose'][3][1]
    assert pose.header.frame_id == 'world'
    lookup = dict(zip(samples[3].names, samples[3].positions))
    q = np.array([lookup['ur_' + n] for n in robot.joint_names])
    np.testing.assert_allclose([pose.pose.position.x, pose.pose.position.y],
                               exact_pose(robot, q)[:2, 3], atol=1e-12)


def test_failure_midway_leaves_nothing(tmp_path, planar, monkeypatch):
    robot, errors, model = planar
    make_input(tmp_path / 'in', robot, 'sqlite3', count=40)

    class Failing(PoseCorrector):
        calls = 0

        def correct_batch(self, Q):
            Failing.calls += 1
            if Failing.calls == 2:
                raise OSError('disk full')
            return super().correct_batch(Q)

    monkeypatch.setattr(processing, 'CHUNK', 8)
    with pytest.raises(OSError):
        process_bag(tmp_path / 'in', tmp_path / 'out', Failing(robot, model, errors),
                    csv_path=str(tmp_path / 'out.csv'))
    assert sorted(os.listdir(tmp_path)) == ['in']


def run_cli(argv, capsys):
    status = cli_main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture(scope='module')
def input_bag(tmp_path_factory, planar):
    path = tmp_path_factory.mktemp('input') / 'in'
    make_input(path, planar[0], 'mcap', count=30)
    return str(path)


@pytest.fixture(scope='module')
def string_bag(tmp_path_factory):
    """Write a bag whose /joint_states carries std_msgs/msg/String."""
    path = tmp_path_factory.mktemp('string') / 'in'
    ts = full_typestore()
    with atomic_bag_writer(path) as writer:
        connection = writer.add_connection('/joint_states', 'std_msgs/msg/String',
                                           typestore=ts)
        message = ts.types['std_msgs/msg/String'](data='hello')
        writer.write(connection, 1, ts.serialize_cdr(message, 'std_msgs/msg/String'))
    return str(path)


@pytest.mark.parametrize('case', ['missing', 'text file', 'empty directory', 'no topic',
                                  'wrong type', 'output exists', 'bad robot', 'damaged'])
def test_bad_inputs(tmp_path, capsys, input_bag, string_bag, case):
    output = tmp_path / 'out'
    source, topic, robot = input_bag, '/joint_states', robot_path('planar3')
    if case == 'missing':
        source = str(tmp_path / 'nothing')
        expected = 'no such bag'
    elif case == 'text file':
        source = str(tmp_path / 'notes.txt')
        (tmp_path / 'notes.txt').write_text('not a bag\n')
        expected = 'not a readable rosbag2 bag'
    elif case == 'empty directory':
        source = str(tmp_path / 'empty')
        os.mkdir(source)
        expected = (f'{source}: not a rosbag2 bag: no metadata.yaml in it (scrpe bag reads '
                    'a bag folder as ros2 bag record writes it: metadata.yaml and .db3 or '
                    '.mcap files, or a folder of one storage file)')
    elif case == 'no topic':
        topic = '/arm/joint_states'
        expected = 'no topic /arm/joint_states (topics: /joint_states)'
    elif case == 'wrong type':
        source = string_bag
        expected = 'has type std_msgs/msg/String, expected sensor_msgs/msg/JointState'
    elif case == 'output exists':
        output.mkdir()
        (output / 'keep.txt').write_text('mine')
        expected = 'already exists; not overwriting'
    elif case == 'bad robot':
        robot = str(tmp_path / 'robot.yaml')
        (tmp_path / 'robot.yaml').write_text('name: x\njoints: []\n')
        expected = f'{robot}: joints: must be a non-empty list, one entry per joint'
    else:
        source = str(tmp_path / 'damaged')
        make_input(source, load_robot(robot), 'sqlite3', count=400)
        database = os.path.join(source, 'damaged.db3')
        with open(database, 'r+b') as stream:
            stream.seek(os.path.getsize(database) // 2)
            stream.write(b'\xff' * 20000)
        expected = 'not a readable rosbag2 bag'
    before = sorted(os.listdir(tmp_path))
    status, out, err = run_cli(['bag', source, '--robot', robot, '--order', '1',
                                '--topic', topic, '--output', str(output)], capsys)
    assert status == 2
    assert out == ''
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('scrpe bag: error: ')
    assert expected in lines[0]
    assert sorted(os.listdir(tmp_path)) == before
    if case == 'output exists':
        assert os.listdir(output) == ['keep.txt']


def test_storage_error_while_reading_is_one_line():
    import sqlite3

    def messages():
        yield 1
        raise sqlite3.DatabaseError('database disk image is malformed\nmore')

    summary = BagSummary(output='out', storage='sqlite3', expected=3)
    assert list(processing.read_chunks(messages(), 8, summary)) == [[1]]
    assert summary.damage == 'reading stopped: database disk image is malformed'
    assert summary.damaged


def test_cli_summary_csv_and_plot(tmp_path, capsys, input_bag, figures):
    from matplotlib import image
    status, out, err = run_cli(
        ['bag', input_bag, '--robot', robot_path('planar3'), '--errors',
         errors_path('planar3'), '--order', '1', '--output', str(tmp_path / 'out'),
         '--csv', str(tmp_path / 'out.csv'), '--plot', str(tmp_path / 'out.png')], capsys)
    assert status == 0 and err == ''
    processed = len(read_messages(tmp_path / 'out')['/scrpe_node/corrected_pose'])
    assert out.startswith(f'processed {processed}; skipped {30 - processed} ')
    assert out.rstrip().endswith(f'{tmp_path / "out"} (mcap, frame base_link)')
    assert len((tmp_path / 'out.csv').read_text().splitlines()) == processed + 1
    assert image.imread(str(tmp_path / 'out.png')).shape == (500, 800, 4)
    # The plot's curves are the CSV's magnitudes (mm, mrad) over the stamps (s).
    table = np.loadtxt(tmp_path / 'out.csv', delimiter=',', skiprows=1, ndmin=2)
    top, bottom = figures[-1].axes
    np.testing.assert_allclose(top.lines[0].get_xdata(), table[:, 0] - table[0, 0],
                               atol=1e-6)
    np.testing.assert_allclose(top.lines[0].get_ydata(), table[:, -2] * 1e3, rtol=1e-12)
    np.testing.assert_allclose(bottom.lines[0].get_ydata(), table[:, -1] * 1e3, rtol=1e-12)


def test_progress_bar_only_on_terminals():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal, pipe = Terminal(), io.StringIO()
    for stream in (terminal, pipe):
        progress = ProgressBar(200, stream, width=10)
        for done in (50, 120, 200):
            progress.update(done)
        progress.close()
    assert pipe.getvalue() == ''
    frames = terminal.getvalue().split('\r')[1:]
    assert frames[0] == '[##........]  25% 50/200'
    assert frames[-1] == '[##########] 100% 200/200\n'


def test_example_bag_is_what_its_note_says(tmp_path, planar, corrector):
    """test/data/planar3_joint_states is the recipe of test/data/README.md, exactly."""
    robot = planar[0]
    samples = synthetic_joint_states(robot.joint_names, **EXAMPLE_RECIPE)
    stored = read_messages(EXAMPLE_BAG)['/joint_states']
    assert len(stored) == len(samples)
    for (time, message), sample in zip(stored, samples):
        assert time == sample.bag_time_ns and stamp_ns(message) == sample.stamp_ns
        assert list(message.name) == list(sample.names)
        np.testing.assert_array_equal(message.position, sample.positions)
    summary = process_bag(EXAMPLE_BAG, tmp_path / 'out', corrector)
    # 60 messages, 6 bad of which 2 lack a joint: merged with the latest value, used.
    assert summary.processed == len(good_samples(samples, robot)) == 56


def test_cli_bag_with_base_tool_and_their_errors(tmp_path, capsys):
    """The bag command on a robot with base, tool and their errors: the exact pose."""
    text = (open(robot_path('planar3')).read()
            + 'base: {xyz: [10, -5, 2], rpy: [0, 0, 30]}\n'
            + 'tool: {xyz: [1, 0, 3], rpy: [0, 20, 0]}\n')
    robot_file = tmp_path / 'cell.yaml'
    robot_file.write_text(text)
    robot = load_robot(str(robot_file))
    errors_file = tmp_path / 'errors.yaml'
    errors_file.write_text(open(errors_path('planar3')).read()
                           + 'base_error: {y: 0.05, rz: 0.1}\ntool_error: {x: -0.04}\n')
    errors = load_errors(str(errors_file), robot)
    assert errors.shape == (robot.error_count,)
    samples = make_input(tmp_path / 'in', robot, 'sqlite3', count=20, bad_every=0)
    status, _, err = run_cli(['bag', str(tmp_path / 'in'), '--robot', str(robot_file),
                              '--errors', str(errors_file), '--output',
                              str(tmp_path / 'out'), '--no-cache'], capsys)
    assert status == 0, err
    out = read_messages(tmp_path / 'out')
    corrected = out['/scrpe_node/corrected_pose']
    nominal = out['/scrpe_node/nominal_pose']
    good = good_samples(samples, robot)
    assert len(good) == len(corrected) == len(nominal) >= 15
    for (sample, q), (_, c), (_, n) in zip(good, corrected, nominal):
        exact, reference = exact_pose(robot, q, errors), exact_pose(robot, q)
        np.testing.assert_allclose([n.pose.position.x, n.pose.position.y,
                                    n.pose.position.z], reference[:3, 3], atol=1e-12)
        np.testing.assert_allclose([c.pose.position.x, c.pose.position.y,
                                    c.pose.position.z], exact[:3, 3], atol=1e-7)


def test_outputs_are_in_the_robot_files_base_frame(tmp_path, planar, write_yaml, capsys):
    """frames.base labels the outputs; --base-frame still wins; base_link otherwise."""
    text = open(robot_path('planar3')).read().replace('joints:', 'frames: {base: cell}\n'
                                                      'joints:', 1)
    robot_file = write_yaml(text, 'planar3_cell.yaml')
    make_input(tmp_path / 'in', planar[0], 'sqlite3', count=5, bad_every=0)
    for option, expected in (([], 'cell'), (['--base-frame', 'world'], 'world')):
        out = tmp_path / f'out_{expected}'
        status, stdout, _ = run_cli(['bag', str(tmp_path / 'in'), '--robot', robot_file,
                                     '--output', str(out), '--cache-dir', str(tmp_path)]
                                    + option, capsys)
        assert status == 0 and stdout.rstrip().endswith(f'(sqlite3, frame {expected})')
        messages = read_messages(out)['/scrpe_node/corrected_pose']
        assert {m.header.frame_id for _, m in messages} == {expected}

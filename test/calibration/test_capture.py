# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe capture``: still segments of a simulated calibration cell, from a bag and live.

The cell (:func:`cell_simulation.simulate_cell_recording`) is the PUMA
moving between
plateaus, its joint states at 100 Hz in two messages per tick (one with a gripper
joint), and a tracker reading the tool point of the exact perturbed kinematics in its
own frame at 50 Hz, 0.1 mm noise, stamped 0.05 s late. Captured rows must be the
plateaus (to 1e-9) and the mean of the readings of each hold: the true point to the
noise over the square root of the readings averaged.
"""

import os
import signal
import subprocess
import sys
import time

from cell_simulation import simulate_cell_recording, write_calibration_cell_bag
from conftest import errors_path, free_domain, robot_path
import numpy as np
import pytest
from scrpe_ros.calibration.capture_session import StillDetector
from scrpe_ros.calibration.measurements import read_measurements
from scrpe_ros.cli import main as cli_main
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import frame_transforms, quaternion_to_rotation, rotation_log, \
    rotation_to_quaternion
from test_layout import loaded_after

BIN = os.path.dirname(sys.executable)
#: The tracker frame: 2.1 m, -0.8 m, 0.3 m away and turned 35 deg (plus a tilt).
TRACKER = frame_transforms(np.array([2.1, -0.8, 0.3, 0.02, -0.03, 0.61]))
NOISE = 1e-4
LAG = 0.05


@pytest.fixture(scope='module')
def puma():
    robot = load_robot(robot_path('puma600'))
    return robot, load_errors(errors_path('puma600'), robot)


def record(robot, errors, **kwargs):
    options = {'plateaus': 4, 'hold': 1.5, 'errors': errors, 'measurement_frame': TRACKER,
               'noise': NOISE, 'lag': LAG, 'seed': 3}
    options.update(kwargs)
    return simulate_cell_recording(robot, **options)


def run_cli(argv, capsys):
    status = cli_main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def capture_args(source, output, *extra, measured='/tracker/point'):
    return ['capture', robot_path('puma600'), '--bag', str(source), '--measured', measured,
            '--output', str(output)] + list(extra)


def hold_means(recording, plateaus):
    """Average the readings in each hold shifted by the lag, by hand: [(mean, count)]."""
    means = []
    for k in plateaus:
        first, last = recording.holds_ns[k]
        lag = int(LAG * 1e9)
        inside = [(p, q) for t, p, q in recording.measurements
                  if first + lag <= t <= last + lag]
        means.append((np.mean([p for p, _ in inside], axis=0), len(inside)))
    return means


def check_rows(data, recording, plateaus, exact=True):
    """
    Joints are the plateaus; points the mean of each hold's readings, near the truth.

    ``exact``: every reading arrived (a bag), so the points are the hand-computed means.
    """
    truth = recording.truth
    assert data.count == len(plateaus)
    np.testing.assert_allclose(data.q, truth.q[plateaus], rtol=0, atol=1e-9)
    means = hold_means(recording, plateaus)
    if exact:
        np.testing.assert_allclose(data.position, [mean for mean, _ in means], rtol=0,
                                   atol=1e-12)
    counts = np.array([count for _, count in means])
    scaled = (data.position - truth.position[plateaus]) * np.sqrt(counts)[:, None] / NOISE
    assert np.abs(scaled).max() < 5
    assert np.abs(scaled).max() > 0.05


# --------------------------------------------------------------------------- the core

def test_merger_keeps_the_latest_value_of_each_joint_by_name():
    # Capture merges with the node's JointMerger (no age limit).
    from scrpe_ros.correction.pose_corrector import JointMerger, SkippedJointState
    merger = JointMerger(['a', 'b', 'c'], max_joint_age=None)
    with pytest.raises(SkippedJointState):
        merger.merge(['gripper', 'b'], [0.5, 2.0])
    assert merger.missing == ['a', 'c']
    assert merger.merge(['c', 'a'], [3.0, 1.0]) == [1.0, 2.0, 3.0]
    assert merger.merge(['b'], [-2.0]) == [1.0, -2.0, 3.0]
    for names, positions, reason in ((['a', 'b'], [1.0], '2 names but 1 positions'),
                                     (['a', 'c'], [9.0, np.nan], 'non-finite position for c'),
                                     (['b', 'a', 'b'], [7.0, 8.0, 9.0], 'joint named twice: b')):
        with pytest.raises(ValueError, match=reason):
            merger.merge(names, positions)
    assert merger.merge(['a'], [1.0]) == [1.0, -2.0, 3.0]


def test_still_detector_segments_and_short_holds():
    """100 Hz: 1.5 s still, a ramp, 0.7 s still (too short), a ramp, 0.2 s (not counted)."""
    detector = StillDetector(1e-4, 1.0)
    values = np.concatenate([np.full(150, 1.0), np.linspace(1.0, 2.0, 50)[1:],
                             np.full(70, 2.0) + 1e-5 * np.sin(np.arange(70)),
                             np.linspace(2.0, 3.0, 50)[1:], np.full(20, 3.0),
                             np.linspace(3.0, 4.0, 50)[1:]])
    segments = [s for k, v in enumerate(values)
                if (s := detector.add(k * 10**7, [v, -v])) is not None]
    assert detector.finish() is None
    assert len(segments) == 1 and detector.short_runs == [198 * 10**7]
    assert (segments[0].start_ns, segments[0].end_ns, segments[0].samples) == \
        (0, 149 * 10**7, 150)
    np.testing.assert_array_equal(segments[0].q, [1.0, -1.0])


def test_a_slow_arrival_joins_the_hold_it_ends_in():
    """Samples that creep into the hold within --still belong to it; the ramp does not."""
    detector = StillDetector(1e-4, 1.0)
    approach = 1.0 - np.array([3e-4, 1.5e-4, 8e-5, 4e-5, 2e-5])
    values = np.concatenate([approach, np.full(100, 1.0), [1.5]])
    segments = [s for k, v in enumerate(values)
                if (s := detector.add(k * 10**7, [v])) is not None]
    assert len(segments) == 1
    assert segments[0].start_ns == 2 * 10**7 and segments[0].samples == 103


# --------------------------------------------------------------------------- from a bag

@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_capture_from_a_cell_bag(tmp_path, capsys, puma, storage):
    robot, errors = puma
    recording = record(robot, errors)
    count = write_calibration_cell_bag(tmp_path / 'cell', recording, storage=storage)
    assert count == len(recording.joint_states) + len(recording.measurements)
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag',
                                            str(LAG)), capsys)
    assert (status, out, err) == (0, '4 rows from 4 still segments (0 skipped)\n', '')
    # The CSV is what identify reads: robot file units (the PUMA's are degrees).
    assert open(tmp_path / 'm.csv').readline().strip() == \
        ','.join(robot.joint_names) + ',x,y,z'
    data = read_measurements(str(tmp_path / 'm.csv'), robot)
    assert data.rotation is None
    check_rows(data, recording, [0, 1, 2, 3])


def test_pose_stamped_gives_orientations(tmp_path, capsys, puma):
    robot, errors = puma
    angle_noise = 2e-4
    recording = record(robot, errors, orientation=True, angle_noise=angle_noise, seed=5)
    write_calibration_cell_bag(tmp_path / 'cell', recording, measured_topic='/mocap/pose')
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag',
                                            str(LAG), measured='/mocap/pose'), capsys)
    assert (status, out) == (0, '4 rows from 4 still segments (0 skipped)\n')
    assert open(tmp_path / 'm.csv').readline().strip().endswith(',x,y,z,qx,qy,qz,qw')
    data = read_measurements(str(tmp_path / 'm.csv'), robot)
    check_rows(data, recording, [0, 1, 2, 3])
    angles = np.linalg.norm(rotation_log(data.rotation @ np.swapaxes(
        recording.truth.rotation, 1, 2)), axis=1)
    assert angles.max() < 5 * angle_noise / np.sqrt(70)
    assert angles.min() > 0


def test_short_and_unseen_plateaus_are_skipped_and_counted(tmp_path, capsys, puma):
    robot, errors = puma
    recording = record(robot, errors, plateaus=5, hold=[1.5, 0.7, 1.5, 1.6, 1.5],
                       blind=[2])
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag',
                                            str(LAG)), capsys)
    assert (status, err) == (0, '')
    assert out == '3 rows from 5 still segments (2 skipped: 1 no measurement in the ' \
                  'interval, 1 too short)\n'
    check_rows(read_measurements(str(tmp_path / 'm.csv'), robot), recording, [0, 3, 4])


def test_bad_joint_states_and_readings_are_skipped_and_counted(tmp_path, capsys, puma):
    robot, errors = puma
    recording = record(robot, errors)
    stamp = recording.holds_ns[1][0] + 10**8
    bad = [(stamp, ['joint1', 'joint2'], [0.1, float('nan')]),
           (stamp, ['joint1', 'joint2'], [0.1]),
           (stamp, ['joint4', 'joint4'], [0.1, 0.2])]
    recording.joint_states += bad
    recording.measurements.append((stamp, np.array([np.nan, 0.0, 0.0]), None))
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag',
                                            str(LAG)), capsys)
    assert (status, out) == (0, '4 rows from 4 still segments (0 skipped)\n')
    assert err == 'scrpe capture: warning: 3 joint states and 1 readings skipped (unequal ' \
                  'lengths, a joint named twice, non-finite values)\n'
    recording.measurements.pop()
    check_rows(read_measurements(str(tmp_path / 'm.csv'), robot), recording, [0, 1, 2, 3])


def test_count_keeps_the_first_rows(tmp_path, capsys, puma):
    """The short hold after the second row is not looked at."""
    robot, errors = puma
    recording = record(robot, errors, hold=[1.5, 1.5, 0.7, 1.5])
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, out, _ = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag',
                                          str(LAG), '--count', '2'), capsys)
    assert (status, out) == (0, '2 rows from 2 still segments (0 skipped)\n')
    check_rows(read_measurements(str(tmp_path / 'm.csv'), robot), recording, [0, 1])


def test_a_wrong_lag_is_readings_not_still_and_writes_nothing(tmp_path, capsys, puma):
    """Without --lag every hold's first readings are of the arm still moving."""
    robot, errors = puma
    write_calibration_cell_bag(tmp_path / 'cell', record(robot, errors))
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv'), capsys)
    assert (status, out) == (2, '')
    assert err == 'scrpe capture: error: 0 rows from 4 still segments (4 skipped: 4 ' \
                  'measurements not still); nothing written\n'
    assert not (tmp_path / 'm.csv').exists()


def damage(path, size=3000):
    """Zero ``size`` bytes in the middle of the bag's storage file."""
    storage = [os.path.join(path, n) for n in os.listdir(path) if not n.endswith('.yaml')][0]
    data = bytearray(open(storage, 'rb').read())
    start = len(data) // 2
    data[start:start + size] = bytes(size)
    with open(storage, 'wb') as stream:
        stream.write(data)


def test_a_damaged_bag_follows_the_rules_of_scrpe_bag(tmp_path, capsys, puma):
    robot, errors = puma
    recording = record(robot, errors, plateaus=6)
    write_calibration_cell_bag(tmp_path / 'cell', recording, storage='mcap')
    total = len(recording.joint_states) + len(recording.measurements)
    damage(tmp_path / 'cell')
    argv = capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag', str(LAG))
    status, out, refused = run_cli(argv, capsys)
    assert (status, out) == (2, '')
    assert len(refused.splitlines()) == 1
    assert refused.startswith(f'scrpe capture: error: {tmp_path / "cell"}: damaged bag: ')
    assert refused.endswith('; nothing written (--allow-damaged writes what was read)\n')
    lost = refused.split('damaged bag: ')[1].split(';')[0]
    assert f' of {total} messages lost between bag times ' in lost
    assert not (tmp_path / 'm.csv').exists()
    status, out, err = run_cli(argv + ['--allow-damaged'], capsys)
    assert status == 1
    # Reading stops at the damage: the holds before it are rows, the one it cuts is short.
    assert out == '3 rows from 4 still segments (1 skipped: 1 too short)\n'
    assert err.splitlines()[-1] == f'scrpe capture: warning: {tmp_path / "cell"}: damaged ' \
        f'bag: {lost}; the rows are from what could be read (exit status 1)'
    check_rows(read_measurements(str(tmp_path / 'm.csv'), robot), recording, [0, 1, 2])
    # The damage cut hold 3 and lost holds 4 and 5: they are in the range named.
    first, last = (int(word.replace('.', '')) for word in
                   lost.split(' between bag times ')[1].split()[0:3:2])
    holds = recording.holds_ns
    assert holds[3][0] < first < holds[4][0] and holds[5][1] < last


@pytest.fixture(scope='module')
def cell_bag(tmp_path_factory, puma):
    robot, errors = puma
    path = tmp_path_factory.mktemp('cell') / 'cell'
    write_calibration_cell_bag(path, record(robot, errors, plateaus=2))
    return path


@pytest.mark.parametrize('case', ['no measured topic', 'measured type', 'no joint topic',
                                  'joint never seen', 'no stamps', 'output exists',
                                  'timeout offline', 'bad still'])
def test_bad_inputs_are_one_line(tmp_path, capsys, puma, cell_bag, case):
    robot, errors = puma
    source, extra, measured = cell_bag, [], '/tracker/point'
    output = tmp_path / 'm.csv'
    if case == 'no measured topic':
        measured = '/tracker/pose'
        expected = f'{cell_bag}: no topic /tracker/pose (topics: /joint_states, ' \
                   '/tracker/point)'
    elif case == 'measured type':
        measured = '/joint_states'
        expected = f'{cell_bag}: topic /joint_states has type sensor_msgs/msg/JointState, ' \
                   'expected geometry_msgs/msg/PointStamped or geometry_msgs/msg/PoseStamped'
    elif case == 'no joint topic':
        extra = ['--joint-states', '/arm/joint_states']
        expected = f'{cell_bag}: no topic /arm/joint_states (topics: /joint_states, ' \
                   '/tracker/point)'
    elif case == 'joint never seen':
        recording = record(robot, errors, plateaus=2)
        for _, names, positions in recording.joint_states:
            if 'joint5' in names:
                del positions[names.index('joint5')]
                names.remove('joint5')
        source = tmp_path / 'cell'
        write_calibration_cell_bag(source, recording)
        expected = 'robot joint joint5 never seen on /joint_states'
    elif case == 'no stamps':
        recording = record(robot, errors, plateaus=2)
        recording.joint_states = [(0, names, positions)
                                  for _, names, positions in recording.joint_states]
        source = tmp_path / 'cell'
        write_calibration_cell_bag(source, recording)
        expected = 'the joint states carry no header stamps (all zero); the segments and ' \
                   'their readings are matched by stamp'
    elif case == 'output exists':
        output.write_text('keep\n')
        expected = f'{output}: already exists; not overwriting (--force replaces it)'
    elif case == 'timeout offline':
        extra = ['--timeout', '3']
        expected = '--timeout applies to a live capture (without --bag)'
    else:
        extra = ['--still', '0']
        expected = 'still threshold must be positive (rad or m), got 0.0'
    before = sorted(os.listdir(tmp_path))
    status, out, err = run_cli(capture_args(source, output, *extra, measured=measured),
                               capsys)
    assert (status, out) == (2, '')
    assert err == f'scrpe capture: error: {expected}\n'
    assert sorted(os.listdir(tmp_path)) == before


def test_force_replaces_an_existing_output(tmp_path, capsys, puma, cell_bag):
    (tmp_path / 'm.csv').write_text('old\n')
    status, out, _ = run_cli(capture_args(cell_bag, tmp_path / 'm.csv', '--lag', str(LAG),
                                          '--force'), capsys)
    assert (status, out) == (0, '2 rows from 2 still segments (0 skipped)\n')
    assert read_measurements(str(tmp_path / 'm.csv'), puma[0]).count == 2


def test_the_capture_core_and_bag_reader_need_no_ros():
    modules = loaded_after(['scrpe_ros.calibration.capture_session',
                            'scrpe_ros.bag.capture_reader',
                            'scrpe_ros.commands.capture'])
    assert 'scrpe_ros' in modules
    for heavy in ('rclpy', 'sensor_msgs', 'geometry_msgs', 'sympy'):
        assert heavy not in modules, heavy
    assert 'rosbags' not in loaded_after(['scrpe_ros.calibration.capture_session'])


# --------------------------------------------------------------------------- live

def dds_env(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


class Cell:
    """The test's rclpy node: publishes a recording at real time, stamps from now."""

    def __init__(self, domain: int, topics=('/tracker/point',), frame_id: str = ''):
        """``frame_id``: the readings are PoseStamped in that frame (a camera), else points."""
        import rclpy
        from rclpy.qos import QoSProfile, QoSReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from geometry_msgs.msg import PointStamped, PoseStamped
        from sensor_msgs.msg import JointState
        self.frame_id = frame_id
        reading = PoseStamped if frame_id else PointStamped
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('scrpe_capture_test', context=self.context)
        reliable = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE)
        self.joints = self.node.create_publisher(JointState, 'joint_states', reliable)
        self.trackers = [self.node.create_publisher(reading, topic, reliable)
                         for topic in topics]
        self.types = JointState, reading

    def wait_for_subscriber(self, process, timeout=60.0):
        deadline = time.monotonic() + timeout
        while self.joints.get_subscription_count() < 1 or \
                min(t.get_subscription_count() for t in self.trackers) < 1:
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, 'scrpe capture did not subscribe'
            time.sleep(0.05)
        # Discovery on our side does not mean it is complete on the other side.
        time.sleep(0.5)

    def publish(self, recording, start_ns, more=()):
        """
        Publish every message at its stamp (the recording's stamps moved to now).

        ``more``: recordings whose readings go to the further topics, in order.
        """
        JointState, Reading = self.types
        events = [(t, 0, (names, positions)) for t, names, positions in recording.joint_states]
        for kind, readings in enumerate([recording] + list(more), 1):
            events += [(t, kind, (point, quaternion))
                       for t, point, quaternion in readings.measurements]
        events.sort(key=lambda event: event[0])
        shift = start_ns - events[0][0]
        for stamp, kind, payload in events:
            stamp += shift
            pause = (stamp - time.time_ns()) * 1e-9
            if pause > 0:
                time.sleep(pause)
            if kind == 0:
                message = JointState(name=list(payload[0]), position=list(payload[1]))
            elif self.frame_id:
                message = Reading()
                message.header.frame_id = self.frame_id
                position, orientation = message.pose.position, message.pose.orientation
                position.x, position.y, position.z = map(float, payload[0])
                orientation.x, orientation.y, orientation.z, orientation.w = \
                    map(float, payload[1])
            else:
                message = Reading()
                message.point.x, message.point.y, message.point.z = map(float, payload[0])
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 10**9)
            (self.joints if kind == 0 else self.trackers[kind - 1]).publish(message)
        return shift

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Lines:
    """The lines a process writes to a pipe, read by a thread, waited for with a timeout."""

    def __init__(self, stream):
        import queue
        import threading
        self.lines, self._queue = [], queue.SimpleQueue()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream):
        for line in stream:
            self._queue.put(line)
        self._queue.put(None)

    def wait_for(self, line, timeout=60.0):
        """Read until ``line`` (without its newline) comes; False at the end or timeout."""
        import queue
        deadline = time.monotonic() + timeout
        while line + '\n' not in self.lines:
            try:
                got = self._queue.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                return False
            if got is None:
                return False
            self.lines.append(got)
        return True

    def text(self):
        """Return every line, once the pipe is closed."""
        self._thread.join(timeout=60)
        while not self._queue.empty():
            got = self._queue.get()
            if got is not None:
                self.lines.append(got)
        return ''.join(self.lines)


ROWS = ''.join(f'scrpe capture: row {n} recorded\n' for n in (1, 2, 3))


@pytest.mark.parametrize('stop', ['count', 'interrupt', 'terminate', 'hangup', 'short'])
def test_live_capture_over_dds(tmp_path, monkeypatch, puma, stop):
    """
    Three 1.2 s holds published at real time; scrpe capture stops at 3 rows or a signal.

    ``interrupt``, ``terminate``, ``hangup``: SIGINT (Ctrl-C), SIGTERM or SIGHUP once the
    third row is said to be recorded: the rows are written, status 0. ``short``:
    --count 5 and a --timeout that ends it at 3: the rows are written, the shortfall is
    said and the status is 1.
    """
    robot, errors = puma
    domain = free_domain()
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    recording = record(robot, errors, plateaus=3, hold=1.2, seed=7)
    argv = [os.path.join(BIN, 'scrpe'), 'capture', robot_path('puma600'), '--measured',
            '/tracker/point', '--lag', str(LAG), '--output', str(tmp_path / 'm.csv'),
            '--timeout', '120' if stop != 'short' else '15']
    if stop in ('count', 'short'):
        argv += ['--count', '3' if stop == 'count' else '5']
    signals = {'interrupt': signal.SIGINT, 'terminate': signal.SIGTERM,
               'hangup': signal.SIGHUP}

    def stop_it(process, errors_out):
        if stop in signals:
            assert errors_out.wait_for('scrpe capture: row 3 recorded'), errors_out.lines
            process.send_signal(signals[stop])
    status, out, err = live_capture(argv, domain, recording, during=stop_it)
    if stop == 'short':
        assert status == 1, err
        assert err == ROWS + ('scrpe capture: warning: stopped (timeout) with 3 of the 5 '
                              'rows --count asked for (exit status 1)\n')
    else:
        assert status == 0, err
        assert err == ROWS
    assert out == '3 rows from 3 still segments (0 skipped)\n'
    # Best effort: a reading lost on a loaded machine would change a mean a little.
    check_rows(read_measurements(str(tmp_path / 'm.csv'), robot), recording, [0, 1, 2],
               exact=False)


def live_capture(argv, domain, recording, more=(), during=None, **cell_options):
    """
    Run ``scrpe capture`` (``argv``) against a :class:`Cell` publishing at real time.

    ``more``: recordings for the further topics; ``during(process, stderr lines)`` runs
    once everything is published. Returns (status, stdout, stderr); nothing is left
    running.
    """
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=dds_env(domain))
    errors_out = Lines(process.stderr)
    cell = Cell(domain, **cell_options)
    try:
        cell.wait_for_subscriber(process)
        cell.publish(recording, time.time_ns() + 10**8, more=more)
        if during is not None:
            during(process, errors_out)
        out = process.stdout.read()
        process.wait(timeout=60)
        return process.returncode, out, errors_out.text()
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
        cell.close()


def test_live_capture_without_a_tracker_says_so(tmp_path):
    result = subprocess.run(
        [os.path.join(BIN, 'scrpe'), 'capture', robot_path('puma600'), '--measured',
         '/tracker/point', '--timeout', '1', '--output', str(tmp_path / 'm.csv')],
        capture_output=True, text=True, env=dds_env(free_domain()), timeout=60)
    assert (result.returncode, result.stdout) == (2, '')
    assert result.stderr == 'scrpe capture: error: no publisher of /tracker/point appeared ' \
                            'within 1 s\n'
    assert os.listdir(tmp_path) == []


def test_a_truncated_mcap_is_read_as_scrpe_bag_reads_it(tmp_path, capsys, puma):
    """A recording killed mid-way (no mcap footer): its damage named, as scrpe bag's."""
    robot, errors = puma
    recording = record(robot, errors, plateaus=6)
    write_calibration_cell_bag(tmp_path / 'cell', recording, storage='mcap')
    storage = [tmp_path / 'cell' / n for n in os.listdir(tmp_path / 'cell')
               if n.endswith('.mcap')][0]
    data = storage.read_bytes()
    storage.write_bytes(data[:len(data) * 6 // 10])
    argv = capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag', str(LAG))
    status, _, refused = run_cli(argv, capsys)
    assert status == 2 and not (tmp_path / 'm.csv').exists()
    # Not "not a readable bag": the mcap is read up to the cut (here its one chunk is
    # cut, so nothing is left) and the loss is counted from the metadata.
    total = len(recording.joint_states) + len(recording.measurements)
    assert f'damaged bag: {total} of {total} messages lost' in refused
    assert 'truncated: no mcap footer' in refused


# --------------------------------------------------------------------------- issue 32

def test_a_hold_whose_orientations_flip_is_skipped(tmp_path, capsys, puma):
    """Every other reading of hold 1 turned 163 deg: the mean would be ~80 deg off both."""
    robot, errors = puma
    recording = record(robot, errors, orientation=True, angle_noise=2e-4, seed=5)
    first, last = recording.holds_ns[1]
    flip = frame_transforms(np.array([0.0, 0.0, 0.0, np.radians(163.0), 0.0, 0.0]))[:3, :3]
    inside = [k for k, (t, _, _) in enumerate(recording.measurements)
              if first + LAG * 1e9 <= t <= last + LAG * 1e9]
    for k in inside[::2]:
        t, point, quaternion = recording.measurements[k]
        turned = quaternion_to_rotation(quaternion) @ flip
        recording.measurements[k] = (t, point, rotation_to_quaternion(turned))
    write_calibration_cell_bag(tmp_path / 'cell', recording, measured_topic='/mocap/pose')
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag',
                                            str(LAG), measured='/mocap/pose'), capsys)
    assert (status, err) == (0, '')
    assert out == '3 rows from 4 still segments (1 skipped: 1 orientations not still)\n'
    data = read_measurements(str(tmp_path / 'm.csv'), robot)
    check_rows(data, recording, [0, 2, 3])
    angles = np.linalg.norm(rotation_log(data.rotation @ np.swapaxes(
        recording.truth.rotation[[0, 2, 3]], 1, 2)), axis=1)
    assert angles.max() < 1e-3
    # A wider --max-angle-spread takes the hold, with its mean between the two.
    status, out, _ = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm2.csv', '--lag',
                                          str(LAG), '--max-angle-spread', '3',
                                          measured='/mocap/pose'), capsys)
    assert (status, out) == (0, '4 rows from 4 still segments (0 skipped)\n')


@pytest.mark.parametrize('option,value,expected', [
    ('--lag', '1e300', 'lag must be finite and within +-9.22e+09 s (int64 ns stamps), '
                       'got 1e+300'),
    ('--lag', '-1e300', 'lag must be finite and within +-9.22e+09 s (int64 ns stamps), '
                        'got -1e+300'),
    ('--min-still', '1e300', 'minimum still time must be positive and at most 9.22e+09 s '
                             '(int64 ns stamps), got 1e+300'),
    ('--max-angle-spread', '0', 'maximum angle spread must be positive (rad), got 0.0'),
])
def test_extreme_numbers_are_one_line(tmp_path, capsys, cell_bag, option, value, expected):
    status, out, err = run_cli(capture_args(cell_bag, tmp_path / 'm.csv', option, value),
                               capsys)
    assert (status, out, err) == (2, '', f'scrpe capture: error: {expected}\n')
    assert os.listdir(tmp_path) == []


def test_every_joint_state_skipped_is_named_as_the_cause(tmp_path, capsys, puma):
    robot, errors = puma
    recording = record(robot, errors, plateaus=2)
    for _, names, positions in recording.joint_states:
        positions[0] = float('nan')
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv'), capsys)
    n = len(recording.joint_states)
    assert (status, out) == (2, '')
    assert err.splitlines() == [
        f'scrpe capture: warning: {n} joint states and 0 readings skipped (unequal lengths, '
        'a joint named twice, non-finite values)',
        'scrpe capture: error: robot joint joint1, joint2, joint3, joint4, joint5, joint6 '
        f'never seen on /joint_states in a usable joint state ({n} skipped, the last: '
        'non-finite position for joint4)']
    assert os.listdir(tmp_path) == ['cell']


def test_every_reading_skipped_is_named_as_the_cause(tmp_path, capsys, puma):
    robot, errors = puma
    recording = record(robot, errors, plateaus=2)
    recording.measurements = [(t, np.array([np.nan, 0.0, 0.0]), q)
                              for t, _, q in recording.measurements]
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv'), capsys)
    n = len(recording.measurements)
    assert (status, out) == (2, '')
    assert err.splitlines() == [
        f'scrpe capture: warning: 0 joint states and {n} readings skipped (unequal lengths, '
        'a joint named twice, non-finite values)',
        f'scrpe capture: error: no usable reading on /tracker/point ({n} skipped, the '
        'last: non-finite position)']


def test_the_skipped_counts_are_said_when_there_are_no_rows(tmp_path, capsys, puma):
    """A wrong lag (no rows) with a bad reading: the count is still said."""
    robot, errors = puma
    recording = record(robot, errors, plateaus=2)
    recording.measurements.append((recording.holds_ns[0][0], np.array([np.inf, 0, 0]), None))
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, _, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv'), capsys)
    assert status == 2
    assert err.splitlines() == [
        'scrpe capture: warning: 0 joint states and 1 readings skipped (unequal lengths, '
        'a joint named twice, non-finite values)',
        'scrpe capture: error: 0 rows from 2 still segments (2 skipped: 2 measurements not '
        'still); nothing written']


def test_joint_states_all_of_one_stamp_say_why_there_is_no_segment(tmp_path, capsys, puma):
    robot, errors = puma
    recording = record(robot, errors, plateaus=2)
    stamp = recording.joint_states[0][0]
    recording.joint_states = [(stamp, names, positions)
                              for _, names, positions in recording.joint_states]
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv'), capsys)
    # Two messages a tick: every tick but the first gives one merged state per message.
    merged = len(recording.joint_states) - 1
    assert (status, out) == (2, '')
    assert err == f'scrpe capture: error: the {merged} joint states all carry one header ' \
                  f'stamp ({stamp / 1e9:.3f} s): still segments are timed by stamp\n'


def test_disjoint_stamp_ranges_are_named(tmp_path, capsys, puma):
    """The joint states in sim time (from 5 s), the tracker on the wall clock."""
    robot, errors = puma
    recording = record(robot, errors, plateaus=2)
    shift = recording.joint_states[0][0] - 5 * 10**9
    recording.joint_states = [(t - shift, names, positions)
                              for t, names, positions in recording.joint_states]
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    status, out, err = run_cli(capture_args(tmp_path / 'cell', tmp_path / 'm.csv', '--lag',
                                            str(LAG)), capsys)
    joints = [t for t, _, _ in recording.joint_states]
    readings = [t - int(LAG * 1e9) for t, _, _ in recording.measurements]
    assert (status, out) == (2, '')
    assert err == (
        'scrpe capture: error: 0 rows from 2 still segments (2 skipped: 2 no measurement '
        'in the interval); nothing written: the joint states are stamped '
        f'{min(joints) / 1e9:.3f} to {max(joints) / 1e9:.3f} s and the readings minus '
        f'--lag {min(readings) / 1e9:.3f} to {max(readings) / 1e9:.3f} s, which do not '
        'overlap (another clock, or sim time?)\n')
    assert min(joints) == 5 * 10**9


def test_the_detector_keeps_only_the_samples_of_a_run_shorter_than_min_still():
    """
    Memory: a 200 s hold and 100 s of creep (breaks every few samples) at 100 Hz.

    The detector keeps at most the samples of one min_still window (101 at 100 Hz),
    not the run's; its segments are those of the stream all the same.
    """
    detector = StillDetector(1e-4, 1.0)
    hold = np.full(20000, 0.5)
    creep = 0.5 + 3e-5 * np.arange(1, 10001) + 4e-5 * (np.arange(10000) % 4 == 0)
    values = np.concatenate([hold, creep, np.full(300, creep[-1] + 1.0)])
    most, segments = 0, []
    for k, v in enumerate(values):
        segment = detector.add(k * 10**7, [v, 2 * v, -v])
        if segment is not None:
            segments.append(segment)
        most = max(most, detector.retained)
    segments.append(detector.finish())
    assert most <= 101
    assert [(s.start_ns, s.samples) for s in segments] == [(0, 20000), (30000 * 10**7, 300)]
    np.testing.assert_array_equal(segments[0].q, [0.5, 1.0, -0.5])


def test_the_bag_reader_keeps_the_readings_of_one_hold(tmp_path, puma, monkeypatch):
    """Memory: twelve holds read, the session holds no more readings than one hold's."""
    from scrpe_ros.bag import capture_reader as bag_capture
    from scrpe_ros.calibration.capture_session import CaptureSession
    robot, errors = puma
    recording = record(robot, errors, plateaus=12, hold=1.5)
    write_calibration_cell_bag(tmp_path / 'cell', recording)
    most = []
    monkeypatch.setattr(bag_capture, 'CHUNK', 64)
    monkeypatch.setattr(bag_capture, 'REORDER', 40)
    original = CaptureSession.evaluate_ready

    def watched(session):
        most.append(session.retained_readings)
        return original(session)

    monkeypatch.setattr(CaptureSession, 'evaluate_ready', watched)
    session = CaptureSession(robot.joint_names, lag=LAG)
    bag_capture.capture_from_bag(tmp_path / 'cell', session, '/tracker/point')
    result = session.finish()
    check_rows(result.measurements, recording, list(range(12)))
    # 50 Hz readings: 75 in a 1.5 s hold and a chunk's worth around it; 12 holds are 900.
    assert len(most) > 50 and 0 < max(most) <= 75 + 64


def test_the_bag_reader_puts_samples_in_stamp_order_within_its_window():
    """Displaced by up to the window: given in stamp order (ties in bag order)."""
    from scrpe_ros.bag.capture_reader import _StampOrder

    class Session:
        def __init__(self):
            self.given = []

        def add_joint_state(self, stamp, name, value):
            self.given.append((stamp, name))

        def add_reading(self, channel, stamp, value):
            self.given.append((stamp, 'reading'))

    rng = np.random.default_rng(1)
    stamps = np.repeat(np.arange(500), 2) * 10**7
    displaced = np.argsort(np.arange(1000) + rng.uniform(0, 30, 1000), kind='stable')
    session = Session()
    order = _StampOrder(session, 32)
    for k in displaced:
        if k % 2:
            order.put(int(stamps[k]), 1, (int(stamps[k]), k))
        else:
            order.put(int(stamps[k]), 0, (int(stamps[k]), k, None))
        assert len(order._heap) <= 32
    order.flush()
    assert [s for s, _ in session.given] == sorted(stamps.tolist())
    assert len(session.given) == 1000

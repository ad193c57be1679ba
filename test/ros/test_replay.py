# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Bag-based testing of the live node: ``scrpe replay`` against ``scrpe bag``.

A recorded-style bag (extra joints, shuffled names, bad messages) goes through the
running ``scrpe_node`` (a subprocess, real DDS on a domain of its own) by ``scrpe
replay``, and through ``scrpe bag``; the two output bags must agree message by
message: the same count, the same stamps, the same values to 1e-12.
"""

import os
import signal
import subprocess
import sys

from conftest import errors_path, free_domain, robot_path
import numpy as np
import pytest
from scrpe_ros.bag.processing import read_messages
from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
from scrpe_ros.cli import main as cli_main
from scrpe_ros.correction.outputs import output_topics
from scrpe_ros.model.robot_file import load_robot
from test_bag import good_samples

BIN = os.path.dirname(sys.executable)
NODE_DOMAIN = str(free_domain())
EMPTY_DOMAIN = str(free_domain())


def dds_env(domain: str) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    """Start scrpe_node for planar3, second order, with the shipped errors."""
    log = tmp_path_factory.mktemp('node') / 'node.log'
    cache = tmp_path_factory.mktemp('cache')
    with open(log, 'w') as stream:
        process = subprocess.Popen(
            [os.path.join(BIN, 'scrpe_node'), '--ros-args',
             '-p', f'robot:={robot_path("planar3")}',
             '-p', f'errors_file:={errors_path("planar3")}',
             '-p', 'order:=2', '-p', f'cache_dir:={cache}'],
            stdout=stream, stderr=subprocess.STDOUT, env=dds_env(NODE_DOMAIN))
    yield process
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def replay(argv, domain=NODE_DOMAIN, timeout=60):
    return subprocess.run([os.path.join(BIN, 'scrpe'), 'replay'] + argv,
                          capture_output=True, text=True, env=dds_env(domain),
                          timeout=timeout)


def values_of(message) -> list:
    if hasattr(message, 'pose'):
        p, q = message.pose.position, message.pose.orientation
        return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    if hasattr(message, 'twist'):
        v, w = message.twist.linear, message.twist.angular
        return [v.x, v.y, v.z, w.x, w.y, w.z]
    return list(message.data)


def stamp_of(message, fallback):
    header = getattr(message, 'header', None)
    return fallback if header is None else \
        header.stamp.sec * 10**9 + header.stamp.nanosec


def by_stamp(path) -> dict:
    """Map topic -> [(stamp ns, frame, values)] in stamp order (magnitudes by order)."""
    out = {}
    messages = read_messages(path)
    for topic, _ in output_topics():
        rows = messages.get(topic, [])
        out[topic] = [(stamp_of(m, k), getattr(getattr(m, 'header', None), 'frame_id', ''),
                       values_of(m)) for k, (_, m) in enumerate(rows)]
        if topic.endswith('error_magnitude'):
            continue
        out[topic].sort(key=lambda row: row[0])
    return out


@pytest.mark.parametrize('storage, timing', [('sqlite3', ['--fast']),
                                             ('mcap', ['--rate', '4'])])
def test_live_node_agrees_with_bag(tmp_path, capsys, node, storage, timing):
    samples = synthetic_joint_states(['joint1', 'joint2', 'joint3'], 48, rate_hz=50.0,
                                     amplitude=1.5, bad_every=8, seed=11)
    write_joint_state_bag(tmp_path / 'in', samples, storage=storage)
    # 6 bad of 48; the 2 that lack a joint are merged by name (test_bag's reference).
    good = {s.stamp_ns for s, _ in good_samples(samples, load_robot(robot_path('planar3')))}
    assert len(good) == 44

    result = replay([str(tmp_path / 'in'), '--record', str(tmp_path / 'live'),
                     '--timeout', '40'] + timing)
    assert result.returncode == 0, result.stderr
    assert cli_main(['bag', str(tmp_path / 'in'), '--robot', robot_path('planar3'),
                     '--errors', errors_path('planar3'), '--order', '2',
                     '--output', str(tmp_path / 'offline')]) == 0
    capsys.readouterr()

    live, offline = by_stamp(tmp_path / 'live'), by_stamp(tmp_path / 'offline')
    with open(tmp_path / 'live' / 'metadata.yaml') as stream:
        assert f'storage_identifier: {storage}' in stream.read()
    for topic, _ in output_topics():
        assert len(live[topic]) == len(offline[topic]) == len(good), topic
        if not topic.endswith('error_magnitude'):
            assert {row[0] for row in live[topic]} == good
        for (stamp_a, frame_a, a), (stamp_b, frame_b, b) in zip(live[topic],
                                                                offline[topic]):
            assert stamp_a == stamp_b and frame_a == frame_b
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    # The magnitudes carry no stamp: in publication order they follow the poses.
    magnitudes = np.array([row[2] for row in live['/scrpe_node/error_magnitude']])
    twists = np.array([row[2] for row in
                       sorted(live['/scrpe_node/pose_error'], key=lambda r: r[0])])
    np.testing.assert_allclose(magnitudes[:, 0], np.linalg.norm(twists[:, :3], axis=1),
                               atol=1e-15)


def test_replay_without_node_fails_cleanly(tmp_path):
    write_joint_state_bag(tmp_path / 'in', synthetic_joint_states(
        ['joint1', 'joint2', 'joint3'], 5))
    result = replay([str(tmp_path / 'in'), '--fast', '--record', str(tmp_path / 'rec'),
                     '--timeout', '1'], domain=EMPTY_DOMAIN)
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1
    assert lines[0] == ('scrpe replay: error: no scrpe_node subscribed to /joint_states '
                        'and publishing within 1 s')
    assert sorted(os.listdir(tmp_path)) == ['in']


@pytest.mark.parametrize('case', ['no topic', 'record exists', 'bad rate'])
def test_replay_bad_input(tmp_path, capsys, case):
    write_joint_state_bag(tmp_path / 'in', synthetic_joint_states(['joint1'], 3))
    argv = ['replay', str(tmp_path / 'in'), '--record', str(tmp_path / 'rec')]
    expected = {'no topic': 'no topic /arm/joint_states (topics: /joint_states)',
                'record exists': 'already exists; not overwriting',
                'bad rate': '--rate must be positive, got -1.0'}[case]
    if case == 'no topic':
        argv += ['--topic', '/arm/joint_states']
    elif case == 'record exists':
        (tmp_path / 'rec').mkdir()
    else:
        argv += ['--rate', '-1']
    before = sorted(os.listdir(tmp_path))
    assert cli_main(argv) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('scrpe replay: error: ')
    assert expected in lines[0]
    assert sorted(os.listdir(tmp_path)) == before


def publisher_qos_while_replaying(argv):
    """
    Run ``scrpe replay argv`` and read its joint-state publisher's QoS over DDS.

    The observer is up first with a subscription of its own on /joint_states, and the
    replay waits for it (``--wait-for-subscribers 2``: the node's and the observer's)
    before it publishes: the replay cannot be over before the two have met.
    """
    import time
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(NODE_DOMAIN))
    observer = rclpy.create_node('qos_observer', context=context)
    observer.create_subscription(JointState, '/joint_states', lambda _: None,
                                 qos_profile_sensor_data)
    process = subprocess.Popen([os.path.join(BIN, 'scrpe'), 'replay'] + argv
                               + ['--wait-for-subscribers', '2'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=dds_env(NODE_DOMAIN))
    try:
        seen = []
        deadline = time.monotonic() + 60
        while not seen and process.poll() is None and time.monotonic() < deadline:
            seen = [info.qos_profile for info in
                    observer.get_publishers_info_by_topic('/joint_states')
                    if info.node_name == 'scrpe_replay']
            time.sleep(0.02)
        out, err = process.communicate(timeout=60)
    finally:
        observer.destroy_node()
        rclpy.try_shutdown(context=context)
    return process.returncode, out, err, seen


@pytest.mark.parametrize('profile, reliability', [('sensor_data', 'BEST_EFFORT'),
                                                  (None, 'RELIABLE')])
def test_replay_publishes_with_the_qos_asked_for(tmp_path, monkeypatch, node, profile,
                                                 reliability):
    # The node's joint_states subscription is sensor-data QoS (best effort): it must
    # receive every message from a best-effort publisher too (no message lost at 50 Hz
    # on the local host), and the publisher's endpoint says which profile it has.
    samples = synthetic_joint_states(['joint1', 'joint2', 'joint3'], 40, rate_hz=50.0,
                                     shuffle=False, seed=3)
    write_joint_state_bag(tmp_path / 'in', samples, storage='mcap')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    argv = [str(tmp_path / 'in'), '--record', str(tmp_path / 'live'), '--timeout', '40',
            '--rate', '2'] + (['--qos-profile', profile] if profile else [])
    status, out, err, seen = publisher_qos_while_replaying(argv)
    assert status == 0, err
    assert seen and {q.reliability.name for q in seen} == {reliability}
    assert {q.durability.name for q in seen} == {'VOLATILE'}
    recorded = read_messages(tmp_path / 'live', ['/scrpe_node/corrected_pose'])
    stamps = sorted(stamp_of(m, 0) for _, m in recorded['/scrpe_node/corrected_pose'])
    assert stamps == [s.stamp_ns for s in samples]


@pytest.mark.parametrize('depth', ['0', '100000000000'])
def test_replay_qos_depth_must_be_in_range(tmp_path, capsys, depth):
    """0, or beyond what rmw takes (a TypeError traceback): one line, status 2."""
    write_joint_state_bag(tmp_path / 'in', synthetic_joint_states(['joint1'], 3))
    assert cli_main(['replay', str(tmp_path / 'in'), '--record', str(tmp_path / 'rec'),
                     '--qos-profile', 'sensor_data', '--qos-depth', depth]) == 2
    assert capsys.readouterr().err == \
        f'scrpe replay: error: --qos-depth must be from 1 to 1000000, got {depth}\n'
    assert sorted(os.listdir(tmp_path)) == ['in']


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_replay_keeps_what_was_recorded(tmp_path, node, sig):
    """Ctrl-C or SIGTERM mid-replay: the record bag holds every answer so far, whole."""
    import re
    import time
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    samples = synthetic_joint_states(['joint1', 'joint2', 'joint3'], 40, rate_hz=50.0,
                                     shuffle=False, seed=3)
    write_joint_state_bag(tmp_path / 'in', samples)
    stamps = [s.stamp_ns for s in samples]
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(NODE_DOMAIN))
    observer = rclpy.create_node('answer_observer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(observer)
    answers = []
    observer.create_subscription(
        PoseStamped, '/scrpe_node/corrected_pose',
        lambda m: answers.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), 100)
    # 0.4 s between messages: the 40 would take 16 s; the signal comes after 3 answers.
    process = subprocess.Popen([os.path.join(BIN, 'scrpe'), 'replay', str(tmp_path / 'in'),
                                '--record', str(tmp_path / 'live'), '--timeout', '40',
                                '--rate', '0.05'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=dds_env(NODE_DOMAIN))
    try:
        deadline = time.monotonic() + 60
        while len(set(answers) & set(stamps)) < 3 and process.poll() is None \
                and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert len(set(answers) & set(stamps)) >= 3, process.communicate()
        process.send_signal(sig)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        executor.shutdown()
        observer.destroy_node()
        rclpy.try_shutdown(context=context)
    assert process.returncode == 128 + sig, err
    recorded = read_messages(tmp_path / 'live', ['/scrpe_node/corrected_pose'])
    got = sorted(stamp_of(m, 0) for _, m in recorded['/scrpe_node/corrected_pose'])
    # The third answer may still be on its way to the replay when the signal comes; the
    # two before it came 0.4 s and 0.8 s earlier (without the fix: none, no bag at all).
    assert 2 <= len(got) < len(stamps)
    assert got == stamps[:len(got)]  # the answers so far, in order, none lost
    published = int(re.match(r'published (\d+) of 40 ', out).group(1))
    assert len(got) <= published <= len(got) + 1, out
    assert err.splitlines() == [f'scrpe replay: interrupted ({signal.Signals(sig).name}) '
                                f'after {published} of 40 joint states; '
                                f'{tmp_path / "live"} holds what was recorded']
    assert sorted(os.listdir(tmp_path)) == ['in', 'live']

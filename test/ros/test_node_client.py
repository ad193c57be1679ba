# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""``scrpe update-errors`` and ``scrpe show-errors`` against scrpe_node over real DDS."""

from dataclasses import replace
import os
import resource
import subprocess
import time

from conftest import errors_path, free_domain, robot_path, ROOT
import numpy as np
import pytest
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                       ReliabilityPolicy)
from scrpe_ros.calibration.measurements import Measurements, write_measurements
from scrpe_ros.cli import main
from scrpe_ros.model.description import robot_fingerprint
from scrpe_ros.model.errors_file import errors_file_data, errors_to_yaml_dict, load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.yaml_files import write_yaml_atomic
from std_msgs.msg import String
from test_node import (BASE_FRAME, check_outputs, Client, executable, module_command,
                       NodeProcess, write_errors)
from test_node_monitoring import node_and_monitor
from test_node_urdf import connect, imported, start, ur5e_text
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = free_domain()
MAX_LENGTH = 0.01
MAX_ANGLE = 0.02
Q = np.array([0.4, -0.9, 0.3, 1.2, -0.6, 0.8])


def scrpe(*argv, timeout: float = 60.0, domain: int = DOMAIN, cwd=None):
    """Run the ``scrpe`` command line in ``domain`` (in ``cwd``); return (status, out, err)."""
    command = executable('scrpe', '-m', 'scrpe_ros.cli')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    done = subprocess.run(command + list(argv), capture_output=True, text=True, env=env,
                          timeout=timeout, cwd=cwd)
    return done.returncode, done.stdout, done.stderr


class Running:
    robot = load_robot(robot_path('puma600'))
    names = list(robot.joint_names)


@pytest.fixture(scope='module')
def running(tmp_path_factory):
    directory = tmp_path_factory.mktemp('client')
    setup = Running()
    setup.directory = directory
    setup.errors = write_errors(directory / 'start.yaml', setup.robot,
                                np.full((6, 5), 2e-4))
    parameters = {
        'robot': 'puma600', 'errors_file': str(directory / 'start.yaml'),
        'cache_dir': str(directory / 'cache'), 'marker_rate': 0.0, 'status_period': 0.3,
        'base_frame': BASE_FRAME, 'max_error_length': MAX_LENGTH,
        'max_error_angle': MAX_ANGLE}
    with node_and_monitor(parameters, DOMAIN, setup.names) as (setup.process, setup.client):
        yield setup


def node_errors(running) -> np.ndarray:
    """``scrpe show-errors`` read back as an errors file."""
    status, out, err = scrpe('show-errors')
    assert status == 0, err
    path = running.directory / 'shown.yaml'
    path.write_text(out)
    return load_errors(str(path), running.robot)


def corrects_with(running, errors):
    check_outputs(running.client.correct(running.names, Q), running.robot, Q, errors)


def test_show_errors_prints_the_node_errors_as_an_errors_file(running):
    status, out, err = scrpe('show-errors', '--node', 'scrpe_node')
    assert status == 0, err
    data = yaml.safe_load(out)
    assert data['robot'] == 'puma600'
    assert data['units'] == {'length': 'm', 'angle': 'deg'}
    # Robot file units: degrees for puma600's angles, metres for its lengths.
    assert data['errors'][0]['theta'] == pytest.approx(np.degrees(2e-4), rel=1e-10)
    assert data['errors'][0]['d'] == pytest.approx(2e-4, rel=1e-10)
    assert np.allclose(node_errors(running), running.errors, rtol=1e-10, atol=0)


def test_calibrate_then_push_to_the_running_node(running, tmp_path, capsys):
    """The README's example: scrpe identify writes the file, update-errors pushes it."""
    robot = running.robot
    truth = 8e-4 * np.random.default_rng(4).choice([-1.0, 1.0], (6, 5))
    q = np.random.default_rng(6).uniform(-np.pi, np.pi, (40, 6))
    pose = exact_pose(robot, q, truth)
    csv_path = str(tmp_path / 'measured.csv')
    write_measurements(csv_path, robot, Measurements(q=q, position=pose[:, :3, 3],
                                                     rotation=pose[:, :3, :3]))
    identified_path = str(tmp_path / 'identified.yaml')
    assert main(['identify', 'puma600', csv_path, '--output', identified_path,
                 '--cache-dir', str(tmp_path)]) == 0
    capsys.readouterr()
    identified = load_errors(identified_path, robot)

    status, out, err = scrpe('update-errors', identified_path)
    assert status == 0, err
    assert out.startswith(f'/scrpe_node accepted the errors of {identified_path} '
                          '(puma600, 6 joints)')
    theta = [line for line in out.splitlines() if 'errors.theta [rad]:' in line][0]
    assert np.allclose([float(v) for v in theta.split(':')[1].split()],
                       identified[:, 0], rtol=1e-8, atol=0)
    # The next corrected pose is the one of the identified errors, and so (the
    # identification being exact here) the measured one.
    out = running.client.correct(running.names, Q)
    check_outputs(out, robot, Q, identified)
    corrected = out['corrected_pose'].pose.position
    assert np.allclose([corrected.x, corrected.y, corrected.z],
                       exact_pose(robot, Q, truth)[:3, 3], atol=1e-5)
    assert np.allclose(node_errors(running), identified, rtol=1e-9, atol=1e-15)
    running.errors = identified


def test_update_errors_into_a_closed_pipe_is_applied_and_silent(running, tmp_path):
    """`scrpe update-errors FILE | head -c5`: the update is made, then a quiet stop."""
    errors = running.errors.copy()
    errors[2, 1] += 1e-4
    path = tmp_path / 'errors.yaml'
    write_errors(path, running.robot, errors)
    read_end, write_end = os.pipe()
    os.close(read_end)
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    try:
        done = subprocess.run(executable('scrpe', '-m', 'scrpe_ros.cli') + [
            'update-errors', str(path)], stdout=write_end, stderr=subprocess.PIPE,
            text=True, env=env, timeout=60)
    finally:
        os.close(write_end)
    assert (done.returncode, done.stderr) == (141, '')
    assert np.allclose(node_errors(running), errors, rtol=1e-10, atol=1e-15)
    running.errors = errors


def bad_files():
    rows = [{'theta': 0.01}] * 6
    return [
        ('errors: [{theta: 0.01}, {}, {}]\n', 'has 3 rows'),
        (yaml.safe_dump({'errors': [{'gamma': 0.01}] + [{}] * 5}), "unknown key 'gamma'"),
        (yaml.safe_dump({'units': {'length': 'mm', 'angle': 'deg'}, 'errors': rows}),
         "differ from the robot file's"),
        (yaml.safe_dump({'errors': [{'theta': 'big'}] + [{}] * 5}), 'theta'),
        ('errors: [{theta: 0.01\n', 'YAML'),
    ]


@pytest.mark.parametrize('text, words', bad_files())
def test_a_bad_file_exits_2_and_the_errors_stay(running, tmp_path, text, words):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    status, out, err = scrpe('update-errors', str(path), '--node', '/scrpe_node')
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('scrpe update-errors: error: ')
    assert words in lines[0]
    assert out == ''
    corrects_with(running, running.errors)


def test_an_update_applied_but_not_persisted_exits_1_with_the_node_reason(
        running, tmp_path):
    """
    persist_errors and a write that fails (a full disk): not "accepted", status 1.

    The disk fills up after the start (the start checks that the file can be written):
    here the node's file-size limit is lowered under the file's size, so that its
    write fails half-way as on a full disk (EFBIG, where a full disk says ENOSPC).
    """
    domain = free_domain()
    kept = tmp_path / 'persisted.yaml'
    write_errors(kept, running.robot, running.errors)
    parameters = {
        'robot': 'puma600', 'errors_file': str(kept), 'persist_errors': 'true',
        'cache_dir': str(running.directory / 'cache'), 'marker_rate': 0.0,
        'base_frame': BASE_FRAME, 'max_error_length': MAX_LENGTH,
        'max_error_angle': MAX_ANGLE}
    with node_and_monitor(parameters, domain, running.names) as (process, client):
        before = kept.read_text()
        pid = process.process.pid
        resource.prlimit(pid, resource.RLIMIT_FSIZE,
                         (64, resource.prlimit(pid, resource.RLIMIT_FSIZE)[1]))
        errors = running.errors.copy()
        errors[1, 1] += 1e-4
        path = tmp_path / 'update.yaml'
        write_errors(path, running.robot, errors)
        status, out, err = scrpe('update-errors', str(path), domain=domain)
        assert (status, err.splitlines()) == (1, [
            f'scrpe update-errors: not persisted: /scrpe_node applied, but not persisted: '
            f'{kept}: cannot write error parameters: File too large (the node corrects '
            'with them until it restarts, then with what its errors file holds: send them '
            'again once it can be written)'])
        assert 'accepted' not in out
        assert out.startswith(f'/scrpe_node applied the errors of {path} (puma600, 6 '
                              'joints), not persisted, in SI:')
        assert kept.read_text() == before
        check_outputs(client.correct(running.names, Q), running.robot, Q, errors)


def test_a_refused_update_exits_2_with_the_node_reason(running, tmp_path):
    refused = running.errors.copy()
    refused[3, 1] = 2 * MAX_LENGTH
    path = str(tmp_path / 'refused.yaml')
    write_yaml_atomic(path, errors_to_yaml_dict(running.robot, refused))
    status, out, err = scrpe('update-errors', path)
    assert status == 2
    assert err.strip() == ('scrpe update-errors: error: /scrpe_node refused the update: '
                           'errors.d[3] = 0.02 m is beyond the small-error bound 0.01 m '
                           '(max_error_length)')
    corrects_with(running, running.errors)
    assert np.allclose(node_errors(running), running.errors, rtol=1e-9, atol=1e-15)


def test_the_robot_can_be_given_and_a_bad_file_is_caught_before_the_node(tmp_path):
    path = tmp_path / 'short.yaml'
    path.write_text('errors: [{}, {}]\n')
    status, _, err = scrpe('update-errors', str(path), '--robot', 'puma600',
                           '--node', '/nobody', '--timeout', '30')
    assert status == 2
    assert 'has 2 rows' in err and 'nobody' not in err


def test_a_missing_node_is_one_line_after_the_timeout():
    for command in (['update-errors', 'puma600'], ['show-errors']):
        status, out, err = scrpe(*command, '--node', '/nobody', '--timeout', '0.5')
        assert status == 2
        assert err.splitlines() == [
            f'scrpe {command[0]}: error: no node /nobody: its list_parameters service '
            'did not appear within 0.5 s']
        assert out == ''


def test_a_file_for_another_robot_is_refused_unless_forced(running, tmp_path):
    puma, ur5e = running.robot, load_robot(robot_path('ur5e'))
    forced = np.full((6, 5), 3e-4)
    path = str(tmp_path / 'ur5e_errors.yaml')
    write_yaml_atomic(path, errors_file_data(ur5e, forced))
    status, out, err = scrpe('update-errors', path)
    assert status == 2 and out == ''
    assert err.splitlines() == [
        f"scrpe update-errors: error: {path}: made for robot 'ur5e' (fingerprint "
        f"{robot_fingerprint(ur5e)}), not for 'puma600' of /scrpe_node "
        f'({robot_fingerprint(puma)}): their joints, nominal parameters or units differ '
        '(--force uses it anyway)']
    corrects_with(running, running.errors)
    # --robot must be the node's robot, not one with as many joints.
    status, out, err = scrpe('update-errors', path, '--robot', 'ur5e')
    assert status == 2 and out == ''
    assert err.strip().endswith("ur5e.yaml: robot 'ur5e' is not the robot 'puma600' of "
                                '/scrpe_node: their joints, nominal parameters or units '
                                'differ')
    corrects_with(running, running.errors)
    status, out, err = scrpe('update-errors', path, '--force')
    assert status == 0, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('scrpe update-errors: warning: ')
    assert lines[0].endswith('used anyway (--force)')
    # Both robots' files are in m / deg: the same numbers, the same SI values.
    corrects_with(running, forced)
    running.errors = forced


def test_the_file_is_read_in_the_node_robot_units_from_any_directory(running, tmp_path):
    """A robot file of the node's robot name where the client runs changes nothing."""
    # Here 'puma600' is this file (mm, rad), not the shipped one the node runs (m, deg).
    local = replace(running.robot, length_unit='mm', angle_unit='rad').to_yaml_dict()
    (tmp_path / 'puma600').write_text(yaml.safe_dump(local))
    (tmp_path / 'hand.yaml').write_text('errors: [{theta: 0.01}, {}, {}, {}, {}, '
                                        '{d: 0.0002}]\n')
    status, out, err = scrpe('update-errors', 'hand.yaml', cwd=str(tmp_path))
    assert status == 0, err
    expected = np.zeros((6, 5))
    expected[0, 0], expected[5, 1] = np.radians(0.01), 0.0002
    theta = [line for line in out.splitlines() if 'errors.theta [rad]:' in line][0]
    sent = float(theta.split(':')[1].split()[0])
    assert sent == pytest.approx(np.radians(0.01), rel=1e-9)
    corrects_with(running, expected)
    running.errors = expected
    # show-errors, from there too, writes the node's robot and units.
    status, out, err = scrpe('show-errors', cwd=str(tmp_path))
    assert status == 0, err
    data = yaml.safe_load(out)
    assert (data['robot'], data['fingerprint'], data['units']) == (
        'puma600', robot_fingerprint(running.robot), {'length': 'm', 'angle': 'deg'})
    assert data['errors'][0]['theta'] == pytest.approx(0.01, rel=1e-9)


def test_diagnostics_say_derived_and_markers_are_off(running):
    client = running.client
    assert client.spin_until(lambda: len(client.statuses) >= 2, 10)
    status = client.statuses[-1][1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert values['model_source'] == 'derived'
    assert client.node.count_publishers('/scrpe_node/markers') == 0
    assert client.node.count_publishers('/scrpe_node/corrected_pose') == 1


def test_a_robot_that_does_not_fit_the_node_is_refused_here(running):
    status, out, err = scrpe('show-errors', '--robot', 'planar3')
    assert status == 2 and out == ''
    assert err.strip().endswith('planar3.yaml: 3 joints, but /scrpe_node has 6 '
                                'errors.theta values; give its robot file with --robot')
    status, _, err = scrpe('update-errors', 'planar3', '--robot', 'planar3')
    assert status == 2 and '3 joints, but /scrpe_node has 6' in err
    corrects_with(running, running.errors)


def test_base_and_tool_errors_reach_the_node(running, tmp_path):
    """A file's base_error and tool_error go to errors.base and errors.tool."""
    robot = running.robot
    path = tmp_path / 'frames.yaml'
    errors = robot.error_vector(running.errors)
    rows = yaml.safe_load(yaml.safe_dump(errors_to_yaml_dict(robot, running.errors)))
    path.write_text(yaml.safe_dump(dict(rows, base_error={'x': 0.001, 'rz': 0.02},
                                        tool_error={'z': -0.002})))
    status, out, err = scrpe('update-errors', str(path))
    assert status == 0, err
    errors[30], errors[35], errors[38] = 0.001, np.radians(0.02), -0.002
    corrects_with(running, errors)
    assert np.allclose(node_errors(running), errors, rtol=1e-9, atol=1e-15)
    # A file without them sets them back to zero.
    back = tmp_path / 'links.yaml'
    back.write_text(yaml.safe_dump(rows))
    status, _, err = scrpe('update-errors', str(back))
    assert status == 0, err
    corrects_with(running, running.errors)


URDF_DOMAIN = free_domain()


@pytest.mark.parametrize('how', ['parameter', 'topic'])
def test_a_node_from_a_urdf_is_read_from_its_robot_description(tmp_path, how):
    """The robot of a URDF node: its robot_description parameter, or the topic."""
    robot = imported(ur5e_text())
    errors = robot.error_vector()
    errors[1:30:5] = [0.001, -0.0005, 0.0002, 0.0, 0.0007, -0.001]
    values = {name: v.tolist() for name, v in
              zip(['errors.theta', 'errors.d', 'errors.a', 'errors.alpha', 'errors.beta'],
                  robot.split_errors(errors)[0].T)}
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        client = Client(URDF_DOMAIN)
        transient = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
        description = client.node.create_publisher(String, '/robot_description', transient)
        if how == 'parameter':
            values['robot_description'] = ur5e_text()
        else:
            description.publish(String(data=ur5e_text()))
        process = start(tmp_path, URDF_DOMAIN, values)
        try:
            connect(process, client)
            status, out, err = scrpe('show-errors', domain=URDF_DOMAIN)
            assert status == 0, err
            data = yaml.safe_load(out)
            # A URDF is in metres and radians.
            assert data['units'] == {'length': 'm', 'angle': 'rad'}
            assert [row.get('d', 0.0) for row in data['errors']] == \
                pytest.approx(errors[1:30:5], rel=1e-12)
            # A pushed file takes effect with the URDF chain's base and tool errors.
            path = tmp_path / 'new.yaml'
            path.write_text('errors: [{a: 0.0004}, {}, {}, {}, {}, {alpha: -0.001}]\n'
                            'tool_error: {z: 0.002, rx: 0.003}\n')
            status, out, err = scrpe('update-errors', str(path), domain=URDF_DOMAIN)
            assert status == 0, err
            new = robot.error_vector()
            new[2], new[28], new[38], new[39] = 0.0004, -0.001, 0.002, 0.003
            q = np.array([0.3, -1.2, 0.8, -0.4, 1.1, 0.2])
            check_outputs(client.correct(robot.joint_names, q), robot, q, new)
        finally:
            client.close()
            assert process.stop() == 0


@pytest.mark.parametrize('argv', [
    ['scrpe', 'show-errors', '--timeout', '1'],
    ['scrpe', 'update-errors', '--timeout', '1', errors_path('puma600')],
    ['scrpe', 'replay', os.path.join(ROOT, 'test', 'data', 'planar3_joint_states'),
     '--record', 'out', '--timeout', '1'],
    ['scrpe_node', '--ros-args', '-p', 'robot:=planar3'],
    ['scrpe_demo', '--ros-args', '-p', 'robot:=planar3'],
])
def test_no_log_directory_is_one_line_naming_home(tmp_path, argv):
    """Without HOME (nor ROS_LOG_DIR, ROS_HOME) rcl has nowhere to log: one line, 2."""
    env = {key: value for key, value in os.environ.items()
           if key not in ('HOME', 'ROS_LOG_DIR', 'ROS_HOME')}
    env.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    command = executable('scrpe', '-m', 'scrpe_ros.cli') if argv[0] == 'scrpe' \
        else module_command(argv[0])
    done = subprocess.run(command + argv[1:], capture_output=True, text=True, env=env,
                          timeout=60, cwd=tmp_path)
    command = ' '.join(argv[:2]) if argv[0] == 'scrpe' else argv[0]
    assert (done.returncode, done.stdout, done.stderr) == (
        2, '', f'{command}: error: HOME is not set, so ROS 2 has no log directory: set '
               'HOME, or ROS_LOG_DIR to a writable directory\n')
    assert os.listdir(tmp_path) == []


def test_two_nodes_of_one_name_are_a_warning(tmp_path, monkeypatch):
    """
    The client warns once when two nodes answer to the name.

    Discovery finds the second node up to seconds after the first (measured: 0 to
    2.7 s); the test waits until the client's graph holds both, then reads the errors.
    """
    from scrpe_ros.ros import client as client_module
    domain = free_domain()
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    parameters = {'robot': 'planar3', 'cache_dir': str(tmp_path / 'cache'),
                  'marker_rate': 0.0}
    first = NodeProcess(parameters, domain)
    second = NodeProcess(parameters, domain)
    warnings = []
    try:
        assert first.wait_for('ready:', 90), first.output()
        assert second.wait_for('ready:', 90), second.output()
        with client_module.NodeClient('/scrpe_node', 30, warnings.append) as node:
            deadline = time.monotonic() + 30
            while node._ros.count_services('/scrpe_node/list_parameters') < 2:
                assert time.monotonic() < deadline, 'the client did not find both nodes'
                time.sleep(0.05)
            robot = client_module.node_robot(node)
            errors = client_module.node_errors(node, robot)
    finally:
        first.stop()
        second.stop()
    assert robot.name == 'planar3' and not errors.any()
    assert warnings == ['2 nodes are named /scrpe_node; this command talks to one of them, '
                        'and which is not defined: give each its own name (--ros-args -r '
                        '__node:=NAME) or ROS_DOMAIN_ID']


def test_an_update_without_answer_is_unknown_never_a_failure(tmp_path):
    """
    A node that takes the update and never answers: exit 1 'unknown', not 'failed'.

    The stand-in takes the request and never answers it (its callback awaits a future
    nobody completes), so that no --timeout is too short for what this proves; the
    timeout is long enough for discovery on a loaded machine (it also bounds finding
    the node and its robot).
    """
    import threading
    import rclpy
    from rcl_interfaces.msg import SetParametersResult
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.task import Future
    domain = free_domain()
    robot = load_robot(robot_path('puma600'))
    errors_file = tmp_path / 'e.yaml'
    write_errors(errors_file, robot, np.full((6, 5), 1e-4))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('slow', context=context)
    taken = []
    never = Future()

    async def update(request, response):
        taken.append([p.name for p in request.parameters])
        await never                         # taken, applied perhaps, never answered
        response.result = SetParametersResult(successful=True)
        return response

    transient = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
    robot_topic = node.create_publisher(String, '~/robot', transient)
    robot_topic.publish(String(data=yaml.safe_dump(robot.to_yaml_dict())))
    node.create_service(SetParametersAtomically, '~/update_error_parameters', update,
                        callback_group=ReentrantCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        status, out, err = scrpe('update-errors', str(errors_file), '--node', '/slow',
                                 '--timeout', '8', domain=domain)
        assert status == 1, err
        assert err.startswith('scrpe update-errors: unknown: /slow did not answer '
                              'update_error_parameters within 8 s of the request: it may '
                              'have applied it') and err.count('\n') == 1
        assert 'refused' not in err and 'accepted' not in out
        # The node had the request (it may have applied it): what 'unknown' says.
        assert taken and 'errors.theta' in taken[0]
    finally:
        executor.shutdown(timeout_sec=2.0)
        spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The load term of errors files (``gravity_load:``) in every reader of errors.

The expected poses come from the test's own gravity torques (each body's weight about
each axis, body by body) and its own forward kinematics (the link transforms written
out), not from the package's.
"""

import math

import numpy as np
import pytest
from scrpe_ros.bag.processing import read_messages
from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
from scrpe_ros.cli import main as cli_main
from scrpe_ros.model.errors_file import errors_file_data, read_errors_file
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.yaml_files import RobotFileError
from scrpe_ros.model_loading import load_compiled_model
import yaml

G = np.array([0.0, 0.0, -9.81])
#: theta d a alpha (m, rad), type, mass (kg), centre of mass in the joint's DH frame (m).
LINKS = [(0.0, 0.30, 0.05, math.pi / 2, 'revolute', 6.0, (-0.02, -0.1, 0.01)),
         (0.2, 0.0, 0.60, math.pi / 2, 'revolute', 9.0, (-0.3, 0.0, 0.05)),
         (0.0, 0.10, 0.0, -math.pi / 2, 'prismatic', 2.0, (0.0, 0.05, -0.05)),
         (-0.1, 0.0, 0.45, 0.0, 'revolute', 3.0, (-0.2, 0.01, 0.0))]
PAYLOAD = (1.5, (0.0, 0.0, 0.08))
TOOL = np.eye(4)
TOOL[:3, 3] = (0.0, 0.0, 0.1)
#: k per joint, SI (rad/N m, m/N): k tau of a few 1e-4 rad, so that the order-2 model
#: is the exact pose to far below 1e-9 m (its error ~ eps^3 x reach).
LOAD = {'j2': 1.2e-5, 'j3': 2e-6, 'j4': -3e-5}
RNG = np.random.default_rng(11)
#: Constant errors theta d a alpha beta per joint (SI), of a few 1e-4.
ERRORS = RNG.normal(0.0, 2e-4, size=(4, 5))


def robot_text() -> str:
    joints = []
    for k, (theta, d, a, alpha, kind, mass, com) in enumerate(LINKS):
        joints.append({'name': f'j{k + 1}', 'type': kind, 'theta': theta, 'd': d, 'a': a,
                       'alpha': alpha, 'limits': [-2.5, 2.5] if kind == 'revolute'
                       else [-0.1, 0.3], 'inertial': {'mass': mass, 'com': list(com)}})
    return yaml.safe_dump({'name': 'loaded4', 'units': {'length': 'm', 'angle': 'rad'},
                           'joints': joints, 'tool': {'xyz': [0, 0, 0.1], 'rpy': [0, 0, 0]},
                           'payload': {'mass': PAYLOAD[0], 'com': list(PAYLOAD[1])}})


def link(theta, d, a, alpha, beta=0.0) -> np.ndarray:
    """Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta), written out."""
    def rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def ry(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])

    def shift(x, z):
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T
    return rz(theta) @ shift(0.0, d) @ shift(a, 0.0) @ rx(alpha) @ ry(beta)


def frames(q, errors=None) -> list:
    """Return the frames 0..N (base = identity) of the chain at q with link errors (N, 5)."""
    errors = np.zeros((4, 5)) if errors is None else errors
    out = [np.eye(4)]
    for (theta, d, a, alpha, kind, _, _), value, e in zip(LINKS, q, errors):
        theta, d = (theta + value, d) if kind == 'revolute' else (theta, d + value)
        out.append(out[-1] @ link(theta + e[0], d + e[1], a + e[2], alpha + e[3], e[4]))
    return out


def own_torques(q) -> np.ndarray:
    """Gravity's torque about each joint (force along a prismatic axis), body by body."""
    F = frames(q)
    bodies = [(mass, F[k + 1][:3, :3] @ np.array(com) + F[k + 1][:3, 3], k)
              for k, (*_, mass, com) in enumerate(LINKS)]
    tip = F[-1] @ TOOL
    bodies.append((PAYLOAD[0], tip[:3, :3] @ np.array(PAYLOAD[1]) + tip[:3, 3], 3))
    out = np.zeros(4)
    for mass, centre, carrier in bodies:
        for i in range(carrier + 1):
            axis, point = F[i][:3, 2], F[i][:3, 3]
            out[i] += axis @ (mass * G) if LINKS[i][4] == 'prismatic' \
                else axis @ np.cross(centre - point, mass * G)
    return out


def own_errors(q, load=LOAD, constant=ERRORS) -> np.ndarray:
    """Return the link errors at q: constant ones plus k_i tau_i(q) on theta_i (d_i prismatic)."""
    errors = np.array(constant, dtype=float)
    tau = own_torques(q)
    for i in range(4):
        errors[i, 0 if LINKS[i][4] == 'revolute' else 1] += \
            load.get(f'j{i + 1}', 0.0) * tau[i]
    return errors


def own_pose(q, load=LOAD, constant=ERRORS) -> np.ndarray:
    """Return the actual pose at q, the load term included."""
    return frames(q, own_errors(q, load, constant))[-1] @ TOOL


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """(robot, robot file, errors file with the term, errors file without it)."""
    where = tmp_path_factory.mktemp('loaded')
    robot_file = where / 'loaded4.yaml'
    robot_file.write_text(robot_text())
    robot = load_robot(str(robot_file))
    paths = []
    for name, load in (('with.yaml', LOAD), ('without.yaml', {})):
        path = where / name
        path.write_text(yaml.safe_dump(errors_file_data(robot, ERRORS, load)))
        paths.append(str(path))
    return robot, str(robot_file), *paths


def configurations(count: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.0, 2.0, size=(count, 4))
    q[:, 2] = rng.uniform(-0.1, 0.3, size=count)
    return q


def test_the_load_term_is_large_enough_to_see():
    q = configurations(50)
    moved = [np.linalg.norm(own_pose(r)[:3, 3] - own_pose(r, {})[:3, 3]) for r in q]
    assert 2e-4 < max(moved) < 5e-3


def test_errors_files_with_and_without_the_term(files, tmp_path):
    robot, _, with_load, without = files
    errors, load = read_errors_file(with_load, robot)
    np.testing.assert_allclose(errors, ERRORS, rtol=1e-11, atol=1e-17)
    assert load.keys() == LOAD.keys()
    np.testing.assert_allclose([load[k] for k in LOAD], list(LOAD.values()), rtol=1e-11)
    errors, load = read_errors_file(without, robot)
    assert load == {} and 'gravity_load' not in open(without).read()
    data = yaml.safe_load(open(with_load))
    assert len(data['mass_fingerprint']) == 16
    # Other mass properties: refused as for another robot.
    heavier = tmp_path / 'heavier.yaml'
    heavier.write_text(robot_text().replace('mass: 9.0', 'mass: 9.5'))
    with pytest.raises(RobotFileError, match='other mass properties'):
        read_errors_file(with_load, load_robot(str(heavier)))
    warned = []
    read_errors_file(with_load, load_robot(str(heavier)), warned.append)
    assert len(warned) == 1
    # Geometric errors alone do not care about masses.
    read_errors_file(without, load_robot(str(heavier)))


@pytest.mark.parametrize('change, message', [
    ({'gravity_load': {'j9': 1e-5}}, "unknown joint 'j9'"),
    ({'gravity_load': [1e-5]}, 'must be a mapping'),
    ({'gravity_load': {'j2': 'stiff'}}, 'gravity_load'),
])
def test_bad_gravity_load_is_one_line(files, tmp_path, change, message):
    robot, _, with_load, _ = files
    data = yaml.safe_load(open(with_load))
    data.update(change)
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotFileError, match=message) as info:
        read_errors_file(str(path), robot)
    assert '\n' not in str(info.value)


def test_no_masses_no_term(files, tmp_path):
    _, _, with_load, _ = files
    bare = tmp_path / 'bare.yaml'
    data = yaml.safe_load(robot_text())
    data.pop('payload')
    for joint in data['joints']:
        joint.pop('inertial')
    bare.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotFileError, match='has no masses'):
        read_errors_file(with_load, load_robot(str(bare)))


def run(capsys, *argv):
    status = cli_main([str(a) for a in argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def read_table(text: str) -> dict:
    lines = text.splitlines()
    header = lines[0].split(',')
    values = np.array([[float(x) for x in row.split(',')] for row in lines[1:]])
    return {name: values[:, k] for k, name in enumerate(header)}


@pytest.mark.parametrize('order', ['exact', '2', '1'])
def test_evaluate_applies_the_term(files, tmp_path, capsys, order):
    _, robot_file, with_load, without = files
    q = configurations(40)
    table = tmp_path / 'q.csv'
    table.write_text('j1,j2,j3,j4\n' + ''.join(','.join(f'{v:.17g}' for v in row) + '\n'
                                               for row in q))
    results = {}
    for name, errors in (('with', with_load), ('without', without)):
        status, out, err = run(capsys, 'evaluate', robot_file, '--csv', table, '--errors',
                               errors, '--order', order, '--no-cache')
        assert status == 0, err
        results[name] = read_table(out)
    for name, load in (('with', LOAD), ('without', {})):
        got = np.column_stack([results[name][f'corrected_{c}'] for c in 'xyz'])
        expected = np.array([own_pose(row, load)[:3, 3] for row in q])
        # Order 1 leaves eps^2 x reach (eps a few 1e-4): ~1e-7 m.
        np.testing.assert_allclose(got, expected, rtol=0,
                                   atol=1e-9 if order != '1' else 1e-6)
        if order == '1':
            # The order-1 model itself at the test's own errors of each configuration.
            model = load_compiled_model(files[0], 1, use_cache=False)
            own = np.array([model.evaluate(row, own_errors(row, load)).corrected[:3, 3]
                            for row in q])
            np.testing.assert_allclose(got, own, rtol=0, atol=1e-12)
    one = q[5]
    status, out, err = run(capsys, 'evaluate', robot_file, '--joints',
                           *[f'{v:.17g}' for v in one], '--errors', with_load, '--order',
                           order, '--json', '--no-cache')
    assert status == 0, err
    import json
    corrected = np.array(json.loads(out)['corrected'])
    np.testing.assert_allclose(corrected[:3, 3], results['with']['corrected_x'][5:6].tolist()
                               + [results['with']['corrected_y'][5],
                                  results['with']['corrected_z'][5]], rtol=0, atol=1e-12)


def test_bag_applies_the_term(files, tmp_path, capsys):
    robot, robot_file, with_load, _ = files
    samples = synthetic_joint_states(robot.joint_names, 30, rate_hz=100.0, amplitude=1.5,
                                     bad_every=0, seed=4)
    write_joint_state_bag(tmp_path / 'in', samples, storage='mcap')
    status, _, err = run(capsys, 'bag', tmp_path / 'in', '--robot', robot_file, '--errors',
                         with_load, '--output', tmp_path / 'out', '--order', '2',
                         '--no-cache')
    assert status == 0, err
    corrected = read_messages(tmp_path / 'out')['/scrpe_node/corrected_pose']
    assert len(corrected) == len(samples)
    for sample, (_, message) in zip(samples, corrected):
        q = [sample.positions[sample.names.index(n)] for n in robot.joint_names]
        p = message.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], own_pose(q)[:3, 3], rtol=0, atol=1e-9)


def test_compensate_reaches_the_pose_with_the_term(files, capsys):
    robot, robot_file, with_load, _ = files
    import json
    # Four joints: the position is reached (orientation is not fully controllable).
    command = [0.4, -0.7, 0.1, 0.9]
    status, out, err = run(capsys, 'compensate', robot_file, '--joints', *command,
                           '--errors', with_load, '--order', '2',
                           '--json', '--no-cache')
    assert status in (0, 1), err
    joints = json.loads(out)['joints']
    target = frames(command)[-1] @ TOOL
    # The actual pose at the compensated joints, load term included, is the target's.
    reached = own_pose(joints)
    moved = np.linalg.norm(own_pose(command)[:3, 3] - target[:3, 3])
    assert moved > 1e-4
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-3 * moved


def test_export_urdf_writes_the_geometry_and_says_the_term_is_left_out(tmp_path, capsys):
    urdf = tmp_path / 'arm.urdf'
    urdf.write_text("""<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0 0.05"/><mass value="4"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="2"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="tip"/>
  <joint name="a1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="a2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="f" type="fixed"><parent link="l2"/><child link="tip"/>
    <origin xyz="0.4 0 0"/></joint>
</robot>
""")
    status, _, err = run(capsys, 'import-urdf', urdf, '--base', 'base', '--tip', 'tip',
                         '--output', tmp_path / 'arm.yaml')
    assert status == 0, err
    robot = load_robot(str(tmp_path / 'arm.yaml'))
    assert robot.has_masses
    errors = robot.layout.zero_links()
    errors[0, 0] = 1e-3
    for name, load, expected in (('geometric', {}, 0), ('loaded', {'a2': 1e-4}, 1)):
        path = tmp_path / f'{name}.yaml'
        path.write_text(yaml.safe_dump(errors_file_data(robot, errors, load)))
        status, _, err = run(capsys, 'export-urdf', urdf, '--base', 'base', '--tip', 'tip',
                             '--errors', path, '--output', tmp_path / f'{name}.urdf')
        assert status == expected, err
    assert (tmp_path / 'loaded.urdf').read_text() == (tmp_path / 'geometric.urdf').read_text()
    assert len(err.splitlines()) == 1 and 'has no URDF form' in err and 'mm RMS' in err
    # The RMS it names: a2's k tau at the end of a 0.4 m link, tau up to 2 kg x g x 0.2 m.
    rms = float(err.split('leaves out ')[1].split(' mm')[0])
    assert 0.05 < rms < 1e-4 * 2 * 9.81 * 0.2 * 0.4 * 1e3


def test_many_bags_apply_the_term(files, tmp_path, capsys):
    """``--output-dir`` with two jobs: each bag's poses the test's own, as a single run."""
    robot, robot_file, with_load, _ = files
    inputs = []
    for k in range(2):
        samples = synthetic_joint_states(robot.joint_names, 20, rate_hz=100.0,
                                         amplitude=1.5, bad_every=0, seed=10 + k)
        write_joint_state_bag(tmp_path / f'day{k}', samples, storage='mcap')
        inputs.append(samples)
    status, out, err = run(capsys, 'bag', robot_file, tmp_path / 'day0', tmp_path / 'day1',
                           '--errors', with_load, '--output-dir', tmp_path / 'out',
                           '--jobs', '2', '--order', '2', '--no-cache')
    assert status == 0, err + out
    for k, samples in enumerate(inputs):
        corrected = read_messages(tmp_path / 'out' / f'day{k}')['/scrpe_node/corrected_pose']
        assert len(corrected) == len(samples)
        for sample, (_, message) in zip(samples, corrected):
            q = [sample.positions[sample.names.index(n)] for n in robot.joint_names]
            p = message.pose.position
            np.testing.assert_allclose([p.x, p.y, p.z], own_pose(q)[:3, 3], rtol=0,
                                       atol=1e-9)

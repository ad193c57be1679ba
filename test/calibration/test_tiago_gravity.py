# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The load term on TIAGo: its mass properties from example-robot-data, read at test time.

PAL's licence on the TIAGo URDF forbids derivatives, so it is read from the installed
example-robot-data package (a test dependency), never copied. Its chain imports with
the inertials of every link below each joint (the head branch, the hand) lumped in,
checked against Pinocchio on the whole URDF; on FIGAROH's sessions
(:mod:`test_tiago`, the shipped chain's geometry with example-robot-data's masses by
joint name) the rule of ``--gravity-load`` gives a k to arm_2 .. arm_6 and predicts
every held-out session better than the geometric fit: the RMS computed here from the
errors and robot files written, with the test's own exact kinematics and torques.
"""

import csv
import importlib.metadata
import os

import numpy as np
import pinocchio
import pytest
from scrpe_ros.model.gravity import gravity_torques
from scrpe_ros.urdf.urdf_import import parse_urdf, robot_from_urdf, yaml_dict
from test_tiago import identify, OTHERS, URDF
import yaml

pytestmark = pytest.mark.slow

CHAIN = ('base_footprint', 'wrist_ft_tool_link')


def example_urdf(name: str) -> str:
    """Return the path of example-robot-data's TIAGo URDF ``name`` (tiago, tiago_no_hand)."""
    distribution = importlib.metadata.distribution('example-robot-data')
    path = distribution.locate_file(os.path.join(
        'cmeel.prefix', 'share', 'example-robot-data', 'robots', 'tiago_description',
        'robots', f'{name}.urdf'))
    assert os.path.exists(path), path
    return str(path)


@pytest.mark.parametrize('name', ['tiago', 'tiago_no_hand'])
def test_imported_tiago_inertials_give_pinocchio_gravity(name):
    text = open(example_urdf(name)).read()
    robot = robot_from_urdf(parse_urdf(text, name), *CHAIN)
    assert robot.has_masses
    model = pinocchio.buildModelFromXML(text)
    data = model.createData()
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = np.array([rng.uniform(*j.limits) for j in robot.joints])
        full = pinocchio.neutral(model)
        for joint, value in zip(robot.joints, q):
            full[model.joints[model.getJointId(joint.name)].idx_q] = value
        g = pinocchio.computeGeneralizedGravity(model, data, full)
        theirs = [g[model.joints[model.getJointId(j.name)].idx_v] for j in robot.joints]
        np.testing.assert_allclose(gravity_torques(robot, q), -np.array(theirs), rtol=0,
                                   atol=1e-9)


@pytest.fixture(scope='module')
def massive_tiago(tmp_path_factory):
    """Return the shipped chain's robot file with example-robot-data's inertials by joint."""
    directory = tmp_path_factory.mktemp('tiago_masses')
    shipped = yaml_dict(robot_from_urdf(parse_urdf(open(URDF).read(), URDF), *CHAIN))
    masses = {j.name: j for j in robot_from_urdf(parse_urdf(
        open(example_urdf('tiago')).read(), 'tiago'), *CHAIN).joints}
    for joint in shipped['joints']:
        body = masses[joint['name']].inertial
        joint['inertial'] = {'mass': body.mass, 'com': list(body.com)}
    path = directory / 'tiago.yaml'
    path.write_text(yaml.safe_dump(shipped))
    return str(path), directory


def held_out_mm(doc):
    return [round(1e3 * entry['after']['rms'], 2) for entry in doc['validation']]


def rotation(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = {'x': (1, 2), 'y': (2, 0), 'z': (0, 1)}[axis]
    R = np.eye(4)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def shift(x=0.0, z=0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def frame(entry) -> np.ndarray:
    """Return a robot file's base or tool: xyz, then rpy as Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = entry.get('rpy', (0.0, 0.0, 0.0))
    T = rotation('z', y) @ rotation('y', p) @ rotation('x', r)
    T[:3, 3] = entry.get('xyz', (0.0, 0.0, 0.0))
    return T


def own_frames(robot: dict, q, errors=None) -> list:
    """Frames 0..N, link by link Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta), written out."""
    out = [frame(robot.get('base', {}))]
    for n, (joint, value) in enumerate(zip(robot['joints'], q)):
        e = (errors or [{}] * len(q))[n]
        theta = joint['theta'] + e.get('theta', 0.0)
        d = joint['d'] + e.get('d', 0.0)
        if joint['type'] == 'revolute':
            theta += value
        else:
            d += value
        out.append(out[-1] @ rotation('z', theta) @ shift(z=d)
                   @ shift(x=joint['a'] + e.get('a', 0.0))
                   @ rotation('x', joint['alpha'] + e.get('alpha', 0.0))
                   @ rotation('y', joint.get('beta', 0.0) + e.get('beta', 0.0)))
    return out


def own_torques(robot: dict, q) -> np.ndarray:
    """Gravity's torque (force) about (along) each joint: each body's weight, one by one."""
    F = own_frames(robot, q)
    g = np.array([0.0, 0.0, -9.81])
    out = np.zeros(len(q))
    for k, joint in enumerate(robot['joints']):
        mass = joint['inertial']['mass']
        centre = F[k + 1][:3, :3] @ np.array(joint['inertial']['com']) + F[k + 1][:3, 3]
        for i in range(k + 1):
            axis, point = F[i][:3, 2], F[i][:3, 3]
            out[i] += axis @ (mass * g) if robot['joints'][i]['type'] == 'prismatic' \
                else axis @ np.cross(centre - point, mass * g)
    return out


def held_out_rms_mm(masses: dict, fitted: dict, errors: dict, path: str) -> float:
    """
    Return the position RMS of a held-out session: exact FK, the test's own torques (mm).

    ``masses``: the robot file fitted (its base frame is gravity's, -z up to the
    chain's base); ``fitted``: the robot written by --output-robot (the estimated base
    and tool); ``errors``: the errors file (its gravity_load applied row by row).
    """
    rows = list(csv.DictReader(open(path)))
    names = [j['name'] for j in masses['joints']]
    load = errors.get('gravity_load', {})
    squares = []
    for row in rows:
        q = [float(row[name]) for name in names]
        tau = own_torques(masses, q)
        loaded = [dict(e) for e in errors['errors']]
        for i, (joint, e) in enumerate(zip(masses['joints'], loaded)):
            key = 'theta' if joint['type'] == 'revolute' else 'd'
            e[key] = e.get(key, 0.0) + load.get(joint['name'], 0.0) * tau[i]
        pose = own_frames(fitted, q, loaded)[-1] @ frame(fitted['tool'])
        measured = np.array([float(row[c]) for c in ('x1', 'y1', 'z1')])
        squares.append(np.sum((pose[:3, 3] - measured) ** 2))
    return 1e3 * float(np.sqrt(np.mean(squares)))


def identified_files(massive_tiago, capsys, *options):
    doc, out = identify(massive_tiago, capsys, *options)
    directory = massive_tiago[1]
    return doc, out, yaml.safe_load((directory / 'r.yaml').read_text()), \
        yaml.safe_load((directory / 'e.yaml').read_text())


def test_the_rule_predicts_every_held_out_session_better(massive_tiago, capsys):
    masses = yaml.safe_load(open(massive_tiago[0]).read())
    geometric, _, geometric_robot, geometric_errors = identified_files(massive_tiago, capsys)
    ruled, out, robot, errors = identified_files(massive_tiago, capsys, '--gravity-load')
    # The rule: the shoulder, elbow and wrist joints whose torque varies; not arm_1
    # (vertical axis), the torso (a constant weight), nor arm_7 (0.03 N m from the
    # hand's centre 2 mm off its axis: 2900x a drive would be needed).
    chosen = [f'arm_{i}_joint' for i in range(2, 7)]
    assert ruled['gravity_load']['joints'] == chosen, out
    assert '100x the most compliant real drive' in ruled['gravity_load']['rule']
    assert sorted(errors['gravity_load']) == chosen
    # Wrist terms read as empirical (the study's 10-45x a drive's compliance).
    far = ruled['gravity_load']['far_outside_real_drives']
    assert any(line.startswith('arm_6_joint') for line in far)
    ours, theirs = [], []
    for n, path in enumerate(OTHERS):
        ours.append(held_out_rms_mm(masses, robot, errors, path))
        theirs.append(held_out_rms_mm(masses, geometric_robot, geometric_errors, path))
        # The command's own figure (its order-2 model) agrees with the exact pose.
        assert ours[-1] == pytest.approx(
            1e3 * ruled['validation'][n]['after']['rms'], abs=0.02)
    assert theirs == pytest.approx([3.08, 2.84, 2.44], abs=0.02)
    print('held out, exact FK (mm): geometric', theirs, 'with the term', ours)
    assert all(a < b for a, b in zip(ours, theirs)), (ours, theirs)
    # The figures of docs/calibration.md.
    assert held_out_mm(ruled) == pytest.approx([2.90, 2.73, 2.18], abs=0.011)


def test_a_named_tiago_joint_is_reported_with_its_statistics(massive_tiago, capsys):
    doc, out = identify(massive_tiago, capsys, '--gravity-load', 'arm_2_joint')
    entry = doc['gravity_load']
    k, std = entry['k']['arm_2_joint'], entry['std']['arm_2_joint']
    # A shoulder's k of the size of a harmonic drive's compliance, poorly determined by
    # 37 postures (the figures of docs/calibration.md).
    assert 0 < k < 1e-3 and 0.3 * k < std < 3 * k
    assert entry['correlation']['arm_2_joint']['with'] == 'theta3'
    assert entry['far_outside_real_drives'] == []
    assert f'gravity_load arm_2_joint: k = {k:.4g}' in out
    # Better on two held-out sessions, worse on one, than the geometric 3.08 2.84 2.44.
    assert held_out_mm(doc) == pytest.approx([3.11, 2.82, 2.34], abs=0.011)


def test_the_written_robot_and_errors_give_the_fitted_torques_and_poses(
        massive_tiago, capsys):
    # --estimate-base moves the poses' frame to the tracker's: the robot file written
    # turns gravity with it, so that r.yaml + e.yaml reproduce the fitted term exactly.
    from scrpe_ros.evaluation.loaded import exact_with_load
    from scrpe_ros.model.errors_file import read_errors_file
    from scrpe_ros.model.robot_file import load_robot
    masses = yaml.safe_load(open(massive_tiago[0]).read())
    _, _, robot_doc, errors_doc = identified_files(massive_tiago, capsys, '--gravity-load')
    assert robot_doc['gravity'] != [0.0, 0.0, -9.81]
    assert np.linalg.norm(robot_doc['gravity']) == pytest.approx(9.81, abs=1e-9)
    directory = massive_tiago[1]
    robot = load_robot(str(directory / 'r.yaml'))
    # The load term's mass_fingerprint is the written robot's (its gravity turned).
    errors, gravity_load = read_errors_file(str(directory / 'e.yaml'), robot)
    corrected = exact_with_load(robot, gravity_load)
    rows = list(csv.DictReader(open(OTHERS[0])))[:20]
    names = [j['name'] for j in masses['joints']]
    for row in rows:
        q = np.array([float(row[name]) for name in names])
        # The fit's torques (the robot read, gravity -z there) are the written robot's,
        # to the rounding of the file's numbers (12 digits).
        tau = own_torques(masses, q)
        assert np.abs(gravity_torques(robot, q) - tau).max() < 1e-10 * np.abs(tau).max()
        loaded = [dict(e) for e in errors_doc['errors']]
        for i, joint in enumerate(masses['joints']):
            loaded[i]['theta'] = loaded[i].get('theta', 0.0) + \
                errors_doc['gravity_load'].get(joint['name'], 0.0) * tau[i]
        ours = corrected(q, errors).corrected
        theirs = own_frames(robot_doc, q, loaded)[-1] @ frame(robot_doc['tool'])
        assert np.abs(ours - theirs).max() < 1e-9

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe identify --gravity-load``: a simulated compliant arm recovered to the noise.

The arm of :mod:`test_gravity_load` (masses, a payload, a prismatic joint) with joint
compliance k (each joint deflects by k tau(q)) and geometric errors, measured (position
and orientation, Gaussian noise) through the test's own gravity torques and forward
kinematics. Without the term the fit is left far above the noise; with it the residual
is the noise's and k comes back within its reported standard deviation.
"""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scrpe_ros.cli import main as cli_main
from scrpe_ros.model.errors_file import read_errors_file
from scrpe_ros.model.robot_file import load_robot
from test_gravity_load import own_pose, robot_text
import yaml

pytestmark = pytest.mark.slow

#: The compliance of the simulated drives (rad/N m, m/N for the prismatic j3).
TRUE_LOAD = {'j2': 6e-5, 'j3': 8e-6, 'j4': 2.5e-4}
NOISE = 2e-5  # m per axis; rad per axis for orientations is NOISE / 1 m
ROWS = 300


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    where = tmp_path_factory.mktemp('compliant')
    robot_file = where / 'loaded4.yaml'
    robot_file.write_text(robot_text())
    rng = np.random.default_rng(42)
    errors = rng.normal(0, 1e-3, size=(4, 5))
    q = rng.uniform(-2.2, 2.2, size=(ROWS, 4))
    q[:, 2] = rng.uniform(-0.1, 0.3, size=ROWS)
    lines = ['j1,j2,j3,j4,x,y,z,qx,qy,qz,qw']
    for row in q:
        T = own_pose(row, TRUE_LOAD, errors)
        p = T[:3, 3] + rng.normal(0, NOISE, 3)
        turn = Rotation.from_rotvec(rng.normal(0, NOISE, 3)).as_matrix()
        x, y, z, w = Rotation.from_matrix(turn @ T[:3, :3]).as_quat()
        lines.append(','.join(f'{v:.17g}' for v in [*row, *p, x, y, z, w]))
    data = where / 'data.csv'
    data.write_text('\n'.join(lines) + '\n')
    return where, str(robot_file), str(data), errors


def identify(session, capsys, name, *extra):
    where, robot_file, data, _ = session
    out = where / f'{name}.yaml'
    report = where / f'{name}.json'
    status = cli_main(['identify', robot_file, data, '--output', str(out), '--report',
                       str(report), '--holdout', '0.2', '--no-cache', *extra])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    return str(out), json.loads(report.read_text()), captured.out


def test_recovered_with_the_term_and_not_without(session, capsys):
    where, robot_file, _, _ = session
    robot = load_robot(robot_file)
    noise_rms = NOISE * np.sqrt(3)
    _, plain, _ = identify(session, capsys, 'plain')
    assert 'gravity_load' not in plain
    assert plain['residual_rms']['after']['position'] > 10 * noise_rms
    path, loaded, text = identify(session, capsys, 'loaded', '--gravity-load', 'j2', 'j3',
                                  'j4')
    after = loaded['residual_rms']['after']['position']
    assert after < 1.3 * noise_rms, text
    held = loaded['holdout']['rms']['after']['position']
    assert held < 1.5 * noise_rms, text
    entry = loaded['gravity_load']
    assert entry['rule'] == 'named' and entry['joints'] == ['j2', 'j3', 'j4']
    assert entry['geometric_only']['fitted_rms'] == pytest.approx(
        plain['residual_rms']['after']['position'], rel=1e-6)
    for name, k in TRUE_LOAD.items():
        assert abs(entry['k'][name] - k) < 4 * entry['std'][name], (name, entry)
        assert entry['std'][name] < 0.25 * k, (name, entry)
        assert 0 <= entry['correlation'][name]['largest'] <= 1
    # Real-drive range: these k are plausible, no line.
    assert entry['far_outside_real_drives'] == []
    assert 'gravity_load j2: k = ' in text
    # The errors file carries the term (its k in the file's units: rad per N m here).
    _, load = read_errors_file(path, robot)
    assert load == pytest.approx(entry['k'], rel=1e-10)


def test_the_rule_chooses_the_joints_whose_torque_varies(session, capsys):
    # j1's axis is vertical: no gravity torque, no k.
    _, loaded, text = identify(session, capsys, 'rule', '--gravity-load')
    entry = loaded['gravity_load']
    assert entry['joints'] == ['j2', 'j3', 'j4'], text
    assert 'torque std' in entry['rule']
    assert loaded['residual_rms']['after']['position'] < 1.3 * NOISE * np.sqrt(3)


def test_a_k_far_outside_real_drives_is_said(session, capsys, tmp_path):
    where, robot_file, data, errors = session
    # A wrist 20x more compliant than any drive: fitted, and said to be empirical.
    rng = np.random.default_rng(5)
    q = rng.uniform(-2.2, 2.2, size=(80, 4))
    q[:, 2] = rng.uniform(-0.1, 0.3, size=80)
    soft = dict(TRUE_LOAD, j4=2e-2)
    lines = ['j1,j2,j3,j4,x,y,z']
    for row in q:
        p = own_pose(row, soft, errors)[:3, 3] + rng.normal(0, NOISE, 3)
        lines.append(','.join(f'{v:.17g}' for v in [*row, *p]))
    path = tmp_path / 'soft.csv'
    path.write_text('\n'.join(lines) + '\n')
    status = cli_main(['identify', robot_file, str(path), '--output',
                       str(tmp_path / 'soft.yaml'), '--no-cache', '--gravity-load', 'j4'])
    text = capsys.readouterr().out
    assert status in (0, 1)
    assert 'j4: k = ' in text and 'far outside real drives' in text


@pytest.mark.parametrize('argv, message', [
    (['--gravity-load', 'j7'], "unknown joint 'j7'"),
    # j1's axis is vertical: gravity has no torque about it.
    (['--gravity-load', 'j1', 'j2'], 'j1 has no gravity torque'),
])
def test_bad_gravity_load_arguments(session, capsys, tmp_path, argv, message):
    _, robot_file, data, _ = session
    status = cli_main(['identify', robot_file, data, '--output', str(tmp_path / 'e.yaml'),
                       '--no-cache', *argv])
    err = capsys.readouterr().err
    assert status == 2 and message in err and len(err.strip().splitlines()) == 1


def test_the_rule_chooses_no_joint_whose_torque_is_too_small(session, capsys, tmp_path):
    # The same arm with masses a millionth of its own: 100x the most compliant drive
    # would move the rows by microns at most, far below the residual: no joint chosen.
    _, robot_file, data, _ = session
    doc = yaml.safe_load(open(robot_file).read())
    for joint in doc['joints']:
        joint['inertial']['mass'] *= 1e-6
    doc['payload']['mass'] *= 1e-6
    feather = tmp_path / 'feather.yaml'
    feather.write_text(yaml.safe_dump(doc))
    out = tmp_path / 'e.yaml'
    status = cli_main(['identify', str(feather), data, '--output', str(out), '--no-cache',
                       '--gravity-load'])
    text = capsys.readouterr().out
    assert status == 0
    assert 'gravity_load: no joint chosen (torque std' in text and 'no load term' in text
    assert 'gravity_load' not in yaml.safe_load(out.read_text())

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
scrpe export-urdf --format ur: ur_description's kinematics file of a calibrated UR.

The written file is read back and the arm built from it as ur_description's
``ur_macro.xacro`` builds it (written out here in NumPy, apart from the package's
export code): base_link -> base_link_inertia ``rpy 0 0 pi``, each entry the
``<origin xyz="x y z" rpy="roll pitch yaw"/>`` of its joint, axis z, wrist_3_link ->
flange ``rpy 0 -pi/2 -pi/2``, flange -> tool0 ``rpy pi/2 0 pi/2``, and the ``tcp``
entry after tool0. That chain must equal the exact corrected kinematics of the robot
``scrpe import-urdf`` makes of the URDF (1e-9). The URDF is of ur_description's shape,
from ur_description's own ur10e ``default_kinematics.yaml`` (test/data/README.md).
"""

import math
import os
import re

from conftest import ROOT
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.errors_file import errors_file_data, load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from ur_description_urdf import ur_description_urdf
import yaml

UR10E = os.path.join(ROOT, 'test', 'data', 'ur10e_default_kinematics.yaml')
UR5E = os.path.join(ROOT, 'config', 'urdf', 'ur5e.urdf')
ENTRIES = ['shoulder', 'upper_arm', 'forearm', 'wrist_1', 'wrist_2', 'wrist_3']
KEYS = ['x', 'y', 'z', 'roll', 'pitch', 'yaw']


def rotation(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(4)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def urdf_origin(xyz, rpy):
    """Return a URDF origin: Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll)."""
    T = rotation(2, rpy[2]) @ rotation(1, rpy[1]) @ rotation(0, rpy[0])
    T[:3, 3] = xyz
    return T


def entry_origin(entry):
    return urdf_origin([entry[k] for k in KEYS[:3]], [entry[k] for k in KEYS[3:]])


def xacro_chain(data, q, tcp=True):
    """base_link -> tool0 (-> TCP) as ur_macro.xacro builds it from the file ``data``."""
    T = urdf_origin([0, 0, 0], [0, 0, math.pi])
    for name, value in zip(ENTRIES, q):
        T = T @ entry_origin(data['kinematics'][name]) @ rotation(2, value)
    T = T @ urdf_origin([0, 0, 0], [0, -math.pi / 2, -math.pi / 2])
    T = T @ urdf_origin([0, 0, 0], [math.pi / 2, 0, math.pi / 2])
    if tcp and 'tcp' in data:
        T = T @ entry_origin(data['tcp'])
    return T


def run_cli(argv, capsys):
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture
def ur10e(tmp_path, capsys):
    """(URDF path, robot imported from it by scrpe import-urdf)."""
    with open(UR10E, encoding='utf-8') as stream:
        kinematics = yaml.safe_load(stream)['kinematics']
    urdf = tmp_path / 'ur10e.urdf'
    urdf.write_text(ur_description_urdf(kinematics, name='ur10e'))
    status, _, err = run_cli(['import-urdf', str(urdf), '--base', 'base_link', '--tip',
                              'tool0', '--output', str(tmp_path / 'ur10e.yaml')], capsys)
    assert (status, err) == (0, '')
    return str(urdf), load_robot(str(tmp_path / 'ur10e.yaml'))


def export_ur(tmp_path, capsys, urdf, robot, errors, output='kinematics.yaml'):
    """Write the errors, run export-urdf --format ur; return (SI errors, data, out)."""
    path = tmp_path / 'errors.yaml'
    path.write_text(yaml.safe_dump(errors_file_data(robot, errors), sort_keys=False))
    status, out, err = run_cli(['export-urdf', urdf, '--base', 'base_link', '--tip', 'tool0',
                                '--errors', str(path), '--format', 'ur', '--output',
                                str(tmp_path / output)], capsys)
    assert (status, err) == (0, ''), err
    with open(tmp_path / output, encoding='utf-8') as stream:
        return load_errors(str(path), robot), yaml.safe_load(stream), out


def split(robot, errors):
    """(links (6, 5): theta d a alpha beta, base (6,), tool (6,)) views of ``errors``."""
    links = errors[robot.layout.links].reshape(robot.dof, 5)
    return links, errors[robot.layout.base], errors[robot.layout.tool]


def random_errors(robot, seed, base=True, wrist_3=True, tool=True):
    errors = np.random.default_rng(seed).normal(0.0, 1e-3, robot.error_count)
    links, base_error, tool_error = split(robot, errors)
    if not base:
        base_error[:] = 0.0
    if not wrist_3:
        links[-1, 2:] = 0.0  # a, alpha, beta of wrist_3; its theta and d stay
    if not tool:
        tool_error[:] = 0.0
    return errors


def assert_exact(robot, errors, data, tcp=True, seed=3):
    effect = 0.0
    for q in robot.sample_configurations(60, seed=seed):
        expected = exact_pose(robot, q, errors)
        assert np.abs(xacro_chain(data, q, tcp) - expected).max() < 1e-9
        effect = max(effect, np.abs(exact_pose(robot, q) - expected).max())
    assert effect > 1e-3  # the errors matter: the nominal arm is millimetres off


def test_ur_description_urdf_imports_as_the_ur10e(ur10e):
    _, robot = ur10e
    assert robot.joint_names == ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint',
                                 'wrist_1_joint', 'wrist_2_joint', 'wrist_3_joint')
    with open(UR10E, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    for q in robot.sample_configurations(10, seed=1):
        assert np.abs(xacro_chain(data, q) - exact_pose(robot, q)).max() < 1e-9


def test_base_and_link_errors_go_into_the_six_entries(tmp_path, capsys, ur10e):
    """Base error in shoulder; wrist_3's theta and d in wrist_3; no tcp needed."""
    urdf, robot = ur10e
    errors, data, out = export_ur(tmp_path, capsys, urdf, robot,
                                  random_errors(robot, 5, wrist_3=False, tool=False))
    assert np.any(split(robot, errors)[1] != 0) and np.any(split(robot, errors)[0][-1] != 0)
    assert list(data) == ['kinematics']
    assert list(data['kinematics']) == ENTRIES + ['hash']
    assert all(list(data['kinematics'][name]) == KEYS for name in ENTRIES)
    assert out == (f'{tmp_path / "kinematics.yaml"}: ur_description kinematics of base_link '
                   f'-> tool0, hash {data["kinematics"]["hash"]}\n')
    assert_exact(robot, errors, data)


@pytest.mark.parametrize('wrist_3,tool', [(True, False), (False, True), (True, True)])
def test_errors_after_wrist_3_go_into_tcp(tmp_path, capsys, ur10e, wrist_3, tool):
    urdf, robot = ur10e
    errors, data, out = export_ur(tmp_path, capsys, urdf, robot,
                                  random_errors(robot, 6, wrist_3=wrist_3, tool=tool))
    assert list(data) == ['kinematics', 'tcp'] and list(data['tcp']) == KEYS
    assert_exact(robot, errors, data, seed=4)
    # Without the tcp, tool0 is off by what it holds.
    q = robot.sample_configurations(1, seed=5)[0]
    assert np.abs(xacro_chain(data, q, tcp=False) - exact_pose(robot, q, errors)).max() > 1e-4
    lines = out.splitlines()
    assert len(lines) == 2
    assert lines[1].startswith(f"{tmp_path / 'kinematics.yaml'}: tcp: wrist_3's a, alpha, "
                               'beta and the tool error act after')
    # The line gives the TCP as the controller takes it: p[x, y, z, rx, ry, rz].
    pose = [float(v) for v in re.search(r'p\[([^\]]*)\]', lines[1]).group(1).split(',')]
    T = entry_origin(data['tcp'])
    assert np.allclose(pose[:3], T[:3, 3], rtol=1e-5, atol=1e-9)
    vector = np.array(pose[3:])
    angle = np.linalg.norm(vector)
    K = np.cross(np.eye(3), vector / angle)
    R = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    assert np.abs(R - T[:3, :3]).max() < 1e-5
    assert (tmp_path / 'kinematics.yaml').read_text().splitlines()[2].startswith('# tcp: ')


def test_zero_errors_give_the_file_it_came_from(tmp_path, capsys, ur10e):
    urdf, robot = ur10e
    _, data, _ = export_ur(tmp_path, capsys, urdf, robot, np.zeros(robot.error_count))
    with open(UR10E, encoding='utf-8') as stream:
        original = yaml.safe_load(stream)
    assert list(data['kinematics']) == list(original['kinematics'])
    for name in ENTRIES:
        difference = entry_origin(data['kinematics'][name]) - entry_origin(
            original['kinematics'][name])
        assert np.abs(difference).max() < 1e-12
    assert re.fullmatch(r'calib_\d+', data['kinematics']['hash'])


def test_the_hash_names_the_values(tmp_path, capsys, ur10e):
    urdf, robot = ur10e
    one = random_errors(robot, 7)
    other = one.copy()
    other[0] += 1e-6
    hashes = [export_ur(tmp_path, capsys, urdf, robot, errors, output=f'{i}.yaml')[1][
        'kinematics']['hash'] for i, errors in enumerate([one, one, other])]
    assert hashes[0] == hashes[1] != hashes[2]
    assert (tmp_path / '0.yaml').read_text() == (tmp_path / '1.yaml').read_text()


def test_a_tf_prefix_is_taken(tmp_path, capsys):
    with open(UR10E, encoding='utf-8') as stream:
        kinematics = yaml.safe_load(stream)['kinematics']
    urdf = tmp_path / 'ur.urdf'
    urdf.write_text(ur_description_urdf(kinematics, prefix='left_'))
    chain = ['--base', 'left_base_link', '--tip', 'left_tool0']
    assert main(['import-urdf', str(urdf), *chain, '--output', str(tmp_path / 'r.yaml')]) == 0
    robot = load_robot(str(tmp_path / 'r.yaml'))
    path = tmp_path / 'e.yaml'
    path.write_text(yaml.safe_dump(errors_file_data(robot, random_errors(robot, 8))))
    assert main(['export-urdf', str(urdf), *chain, '--errors', str(path), '--format', 'ur',
                 '--output', str(tmp_path / 'k.yaml')]) == 0
    capsys.readouterr()
    data = yaml.safe_load((tmp_path / 'k.yaml').read_text())
    assert_exact(robot, load_errors(str(path), robot), data)


def not_ur_description(tmp_path):
    with open(UR10E, encoding='utf-8') as stream:
        text = ur_description_urdf(yaml.safe_load(stream)['kinematics'])
    moved = text.replace('<origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>',
                         '<origin xyz="0 0 0" rpy="0 0 0"/>', 1)
    turned = text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 -1"/>', 1)
    for name, content in (('moved.urdf', moved), ('turned.urdf', turned),
                          ('ur10e.urdf', text)):
        (tmp_path / name).write_text(content)


@pytest.mark.parametrize('urdf,chain,message', [
    (UR5E, ['base_link', 'tool0'], "--format ur needs ur_description's chain base_link -> "
     'base_link_inertia -> shoulder_link -> upper_arm_link -> forearm_link -> wrist_1_link '
     '-> wrist_2_link -> wrist_3_link -> flange -> tool0; base_link -> tool0 has no link '
     'base_link_inertia, flange'),
    ('ur10e.urdf', ['base_link', 'flange'], '--format ur takes the chain from base_link to '
     "tool0 of ur_description (a tf_prefix allowed), not 'base_link' -> 'flange'"),
    ('moved.urdf', ['base_link', 'tool0'], "--format ur: the joint to 'base_link_inertia' has "
     "not ur_description's origin (xyz 0 0 0, rpy 0 0 3.14159)"),
    ('turned.urdf', ['base_link', 'tool0'], "--format ur: the joint to 'shoulder_link' has "
     "axis 0 0 -1, ur_description's is 0 0 1"),
])
def test_a_chain_not_of_ur_description_is_refused(tmp_path, capsys, urdf, chain, message):
    not_ur_description(tmp_path)
    urdf = urdf if os.path.isabs(urdf) else str(tmp_path / urdf)
    errors = tmp_path / 'e.yaml'
    errors.write_text('errors: []\n')
    status, out, err = run_cli(['export-urdf', urdf, '--base', chain[0], '--tip', chain[1],
                                '--errors', str(errors), '--format', 'ur', '--output',
                                str(tmp_path / 'k.yaml')], capsys)
    assert (status, out) == (2, '')
    assert err == f'scrpe export-urdf: error: {urdf}: {message}\n'
    assert not (tmp_path / 'k.yaml').exists()

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Errors files name their robot: robot_fingerprint, and every reader refuses another's."""

from dataclasses import replace
import json
import os

from conftest import errors_path, robot_path, ROOT
import numpy as np
import pytest
from scrpe_ros.calibration.measurements import Measurements, write_measurements
from scrpe_ros.cli import main
from scrpe_ros.model.description import ErrorsForAnotherRobot, Frame, robot_fingerprint, \
    RobotFileError
from scrpe_ros.model.errors_file import errors_file_data, load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot, parse_robot
from scrpe_ros.model.rotations import frame_transforms
from scrpe_ros.model.yaml_files import write_yaml_atomic
from scrpe_ros.urdf.urdf_import import chain_robot, read_urdf, robot_from_urdf, yaml_dict
import yaml

SHIPPED = ('planar3', 'minimover5', 'stanford', 'elbow', 'puma600', 'ur5e', 'ur10e')
UR5E_URDF = os.path.join(ROOT, 'config', 'urdf', 'ur5e.urdf')
MDH = """
name: craig
units: {length: mm, angle: deg}
convention: mdh
joints:
  - {type: revolute, theta: 0, d: 0, a: 0, alpha: 0}
  - {type: revolute, theta: 0, d: 0, a: 0, alpha: -90}
  - {type: revolute, theta: 0, d: 149.09, a: 431.8, alpha: 0}
  - {type: prismatic, theta: 12.5, d: 433.07, a: -20.32, alpha: -90}
"""


def reread(robot):
    """``robot`` written as a robot file and read back."""
    return parse_robot('reread.yaml', yaml.safe_load(yaml.safe_dump(robot.to_yaml_dict())))


def run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize('name', SHIPPED)
def test_the_fingerprint_survives_a_yaml_round_trip(name):
    robot = load_robot(robot_path(name))
    fingerprint = robot_fingerprint(robot)
    assert len(fingerprint) == 16 and int(fingerprint, 16) >= 0
    assert robot_fingerprint(reread(robot)) == fingerprint
    assert robot_fingerprint(reread(reread(robot))) == fingerprint


def test_a_modified_dh_robot_keeps_its_fingerprint_as_the_dh_file_written(write_yaml):
    robot = load_robot(write_yaml(MDH))
    written = reread(robot)
    assert written.to_yaml_dict().get('convention', 'dh') == 'dh'
    assert robot_fingerprint(written) == robot_fingerprint(robot)


@pytest.mark.parametrize('units', ['m', 'mm'])
def test_a_urdf_imported_again_or_through_its_robot_file_has_the_same_fingerprint(
        tmp_path, units):
    first = robot_from_urdf(read_urdf(UR5E_URDF), 'base_link', 'tool0', units)
    again = robot_from_urdf(read_urdf(UR5E_URDF), 'base_link', 'tool0', units)
    path = str(tmp_path / 'imported.yaml')
    write_yaml_atomic(path, yaml_dict(first))
    assert robot_fingerprint(again) == robot_fingerprint(first)
    assert robot_fingerprint(load_robot(path)) == robot_fingerprint(first)
    if units == 'm':
        # The node's chain of the same URDF text (its robot_description).
        with open(UR5E_URDF) as stream:
            node = chain_robot(stream.read(), 'robot_description', 'base_link', 'tool0')
        assert robot_fingerprint(node) == robot_fingerprint(first)
        # As the node publishes it on ~/robot, and the client reads it back.
        assert robot_fingerprint(reread(node)) == robot_fingerprint(first)
        errors_file = str(tmp_path / 'errors.yaml')
        errors = np.full((6, 5), 1e-4)
        write_yaml_atomic(errors_file, errors_file_data(load_robot(path), errors))
        assert np.allclose(load_errors(errors_file, node), errors, rtol=1e-12, atol=0)


def test_the_fingerprint_changes_with_what_errors_refer_to():
    robot = load_robot(robot_path('puma600'))
    fingerprint = robot_fingerprint(robot)
    joints = list(robot.joints)

    def with_joint(**changes):
        edited = list(joints)
        edited[2] = replace(joints[2], **changes)
        return robot_fingerprint(replace(robot, joints=tuple(edited)))

    # One micrometre or one microradian of one nominal parameter is another robot.
    assert with_joint(a=joints[2].a + 1e-6) != fingerprint
    assert with_joint(d=joints[2].d - 1e-6) != fingerprint
    assert with_joint(alpha=joints[2].alpha + 1e-6) != fingerprint
    assert with_joint(theta=joints[2].theta + 1e-6) != fingerprint
    assert with_joint(beta=1e-6) != fingerprint
    assert with_joint(name='elbow') != fingerprint
    assert with_joint(type='prismatic') != fingerprint
    # The same SI numbers in other units: the files' numbers mean something else.
    assert robot_fingerprint(replace(robot, angle_unit='rad')) != fingerprint
    assert robot_fingerprint(replace(robot, length_unit='mm')) != fingerprint
    # Not the name, base, tool or limits: the errors still fit.
    moved = replace(robot, name='cell', base=Frame((2.1, -0.8, 0.3), (0.0, 0.0, 0.6)),
                    tool=Frame((0.0, 0.0, 0.1)),
                    joints=tuple(replace(j, limits=(-1.0, 1.0)) for j in joints))
    assert robot_fingerprint(moved) == fingerprint
    assert robot_fingerprint(replace(robot, joints=tuple(
        replace(j, theta=-0.0 if j.theta == 0 else j.theta) for j in joints))) == fingerprint


@pytest.mark.parametrize('name', ['planar3', 'puma600'])
def test_the_shipped_errors_carry_their_robot_and_keep_their_comments(name):
    with open(errors_path(name)) as stream:
        text = stream.read()
    data = yaml.safe_load(text)
    robot = load_robot(robot_path(name))
    assert data['robot'] == name
    assert data['fingerprint'] == robot_fingerprint(robot)
    assert text.startswith('# ')
    assert ('Vira, Gill & Tunstel' if name == 'planar3' else 'Made-up') in text


def test_files_without_a_fingerprint_are_read_as_before(write_yaml):
    robot = load_robot(robot_path('ur5e'))
    rows = [{'theta': 0.01 * (k + 1)} for k in range(6)]
    expected = np.zeros((6, 5))
    expected[:, 0] = np.radians([0.01 * (k + 1) for k in range(6)])
    for data in ({'errors': rows}, {'robot': 'puma600', 'errors': rows}):
        path = write_yaml(yaml.safe_dump(data), 'old.yaml')
        assert np.allclose(load_errors(path, robot), expected, rtol=1e-12, atol=0)


def test_a_file_for_another_robot_is_refused_or_used_with_one_warning(tmp_path):
    puma, ur5e = load_robot(robot_path('puma600')), load_robot(robot_path('ur5e'))
    path = str(tmp_path / 'puma.yaml')
    errors = np.full((6, 5), 2e-4)
    write_yaml_atomic(path, errors_file_data(puma, errors))
    assert np.allclose(load_errors(path, puma), errors, rtol=1e-10, atol=0)
    with pytest.raises(ErrorsForAnotherRobot) as refused:
        load_errors(path, ur5e)
    assert str(refused.value) == (
        f"{path}: made for robot 'puma600' (fingerprint {robot_fingerprint(puma)}), not "
        f"for 'ur5e' of {ur5e.source} ({robot_fingerprint(ur5e)}): their joints, nominal "
        'parameters or units differ')
    warnings = []
    # Both in m / deg: forced, the file's numbers are the same SI values on the ur5e.
    assert np.allclose(load_errors(path, ur5e, warnings.append), errors, rtol=1e-10, atol=0)
    assert warnings == [str(refused.value)]
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(dict(errors_file_data(puma, errors), fingerprint=12)))
    with pytest.raises(RobotFileError, match='fingerprint: must be a string, got 12'):
        load_errors(str(bad), puma)


def test_evaluate_refuses_the_puma_errors_for_the_ur5e_unless_forced(capsys, tmp_path):
    joints = ['--joints', '10', '-40', '30', '20', '50', '60']
    status, out, err = run_cli(capsys, 'evaluate', 'ur5e', '--errors', 'puma600', *joints,
                               '--json', '--cache-dir', str(tmp_path))
    assert status == 2 and out == ''
    ur5e, puma = load_robot(robot_path('ur5e')), load_robot(robot_path('puma600'))
    assert err.splitlines() == [
        f"scrpe evaluate: error: {errors_path('puma600')}: made for robot 'puma600' "
        f"(fingerprint {robot_fingerprint(puma)}), not for 'ur5e' of {robot_path('ur5e')} "
        f'({robot_fingerprint(ur5e)}): their joints, nominal parameters or units differ '
        '(--force uses it anyway)']
    status, out, err = run_cli(capsys, 'evaluate', 'ur5e', '--errors', 'puma600', *joints,
                               '--json', '--order', 'exact', '--force')
    assert status == 0
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('scrpe evaluate: warning: ')
    assert "made for robot 'puma600'" in lines[0] and lines[0].endswith(
        'used anyway (--force)')
    # The PUMA's numbers, in the ur5e's units (both m / deg), on the ur5e.
    with open(errors_path('puma600')) as stream:
        rows = yaml.safe_load(stream)['errors']
    errors = np.array([[row[k] for k in ('theta', 'd', 'a', 'alpha', 'beta')] for row in rows])
    errors[:, [0, 3, 4]] = np.radians(errors[:, [0, 3, 4]])
    q = ur5e.joints_to_si([10, -40, 30, 20, 50, 60])
    corrected = np.array(json.loads(out)['corrected'])
    assert np.allclose(corrected, exact_pose(ur5e, q, errors), atol=1e-12)
    assert not np.allclose(corrected, exact_pose(ur5e, q), atol=1e-4)


@pytest.mark.parametrize('argv', [
    ['bag', 'no_such_bag', '--robot', 'ur5e', '--errors', 'puma600', '--output', '{tmp}/out'],
    ['compensate', 'ur5e', '--errors', 'puma600', '--joints', '0', '-90', '90', '0', '90',
     '0'],
    ['sensitivity', 'ur5e', '--errors', 'puma600', '--workspace', '--samples', '5'],
    ['evaluate', 'planar3', '--errors', '{tmp}/renamed.yaml', '--joints', '0', '0', '0'],
])
def test_every_reader_refuses_another_robots_errors(capsys, tmp_path, argv):
    planar = load_robot(robot_path('planar3'))
    # planar3 with its first joint named otherwise: another robot's file.
    renamed = replace(planar, joints=(replace(planar.joints[0], name='shoulder'),)
                      + planar.joints[1:])
    write_yaml_atomic(str(tmp_path / 'renamed.yaml'),
                      errors_file_data(renamed, np.full((3, 5), 1e-4)))
    argv = [a.format(tmp=tmp_path) for a in argv]
    status, out, err = run_cli(capsys, *argv, '--cache-dir', str(tmp_path))
    assert status == 2 and out == ''
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'scrpe {argv[0]}: error: ')
    assert 'made for robot' in lines[0] and 'differ (--force uses it anyway)' in lines[0]
    assert not os.path.exists(tmp_path / 'out')


def test_identify_output_fits_the_robot_it_read_and_its_output_robot(capsys, tmp_path):
    robot = load_robot(robot_path('puma600'))
    truth = 5e-4 * np.random.default_rng(21).choice([-1.0, 1.0], (6, 5))
    base = frame_transforms(np.array([1.2, -0.4, 0.1, 0.0, 0.0, 0.3]))
    q = np.random.default_rng(22).uniform(-np.pi, np.pi, (40, 6))
    measured = str(tmp_path / 'measured.csv')
    write_measurements(measured, robot, Measurements(
        q=q, position=(base @ exact_pose(robot, q, truth))[:, :3, 3]))
    out, robot_out = str(tmp_path / 'errors.yaml'), str(tmp_path / 'R2.yaml')
    status, _, err = run_cli(capsys, 'identify', 'puma600', measured, '--order', '1',
                             '--estimate-base', '--output', out, '--output-robot', robot_out,
                             '--cache-dir', str(tmp_path))
    assert status == 0, err
    with open(out) as stream:
        data = yaml.safe_load(stream)
    moved = load_robot(robot_out)
    assert data['robot'] == 'puma600'
    assert data['fingerprint'] == robot_fingerprint(robot) == robot_fingerprint(moved)
    assert np.allclose(moved.base_matrix()[:3, 3], base[:3, 3], atol=1e-3)
    identified = load_errors(out, robot)
    assert np.allclose(load_errors(out, moved), identified, rtol=0, atol=0)
    joints = [f'{v:.12f}' for v in np.degrees(q[0])]
    for robot_file in ('puma600', robot_out):
        status, _, err = run_cli(capsys, 'evaluate', robot_file, '--errors', out,
                                 '--order', 'exact', '--joints', *joints)
        assert status == 0 and err == ''
    # A robot file with one nominal parameter edited is another robot.
    edited = moved.to_yaml_dict()
    edited['joints'][1]['a'] += 0.001
    other = str(tmp_path / 'edited.yaml')
    write_yaml_atomic(other, edited)
    status, _, err = run_cli(capsys, 'evaluate', other, '--errors', out, '--joints', *joints,
                             '--order', 'exact')
    assert status == 2 and "made for robot 'puma600'" in err

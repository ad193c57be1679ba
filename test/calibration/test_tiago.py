# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Calibration on real data: FIGAROH's TIAGo motion-capture sessions (test/data/tiago).

Read as FIGAROH ships them (four markers and bookkeeping columns), fitted on the
training session with the defaults, scored on the three others in the fitted frame;
the references are FIGAROH's published RMS figures of point 1 (mm), not our own.
"""

import json
import os

from conftest import ROOT
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.robot_file import load_robot

DATA = os.path.join(ROOT, 'test', 'data', 'tiago')
URDF = os.path.join(DATA, 'tiago_arm_chain.urdf')
TRAIN = os.path.join(DATA, 'qualisys_2021-11-30_static_postures.csv')
OTHERS = [os.path.join(DATA, f'qualisys_{day}_static_postures.csv')
          for day in ('2021-11-26', '2021-11-30-1403', '2021-11-30-1504')]
#: FIGAROH's published RMS (mm): train, validation, confirmation 14:03, 15:04.
BASE_AND_TOOL = (3.37, 4.87, 4.58, 4.22)
JOINT_OFFSETS = (2.88, 4.23, 4.09, 3.83)
FULL_MODEL = (1.68, 3.22, 3.00, 2.56)


@pytest.fixture(scope='module')
def tiago(tmp_path_factory):
    directory = tmp_path_factory.mktemp('tiago')
    robot = str(directory / 'tiago.yaml')
    assert main(['import-urdf', URDF, '--base', 'base_footprint', '--tip',
                 'wrist_ft_tool_link', '--output', robot]) == 0
    return robot, directory


def identify(tiago, capsys, *options):
    robot, directory = tiago
    report = directory / f'report{len(list(directory.iterdir()))}.json'
    status = main(['identify', robot, TRAIN, '--point-columns', 'x1', 'y1', 'z1',
                   '--estimate-base', '--estimate-tool', '--validate', *OTHERS,
                   '--output', str(directory / 'e.yaml'), '--output-robot',
                   str(directory / 'r.yaml'), '--report', str(report), '--force',
                   '--cache-dir', str(directory), *options])
    out = capsys.readouterr().out
    assert status == 0
    return json.loads(report.read_text()), out


def rms_mm(doc, when):
    return [1e3 * doc['residual_rms'][when]['position']] + [
        1e3 * entry[when]['rms'] for entry in doc['validation']]


def test_defaults_predict_the_held_out_sessions_better_than_figaroh(tiago, capsys):
    doc, out = identify(tiago, capsys)
    # The raw files are read as shipped: point 1 used, the rest named as ignored.
    assert 'ignored columns x2 y2 z2 x3 y3 z3 x4 y4 z4 shipped_row' in out
    assert [entry['rows'] for entry in doc['validation']] == [62, 63, 59]
    assert doc['fitted'] == 37 and doc['loss'] == 'linear' and doc['loss_rule'] == 'auto'
    # "Before" is the nominal robot registered to the data: FIGAROH's base + tool fit.
    assert rms_mm(doc, 'before') == pytest.approx(BASE_AND_TOOL, abs=0.006)
    assert doc['robot_file_as_given']['rms']['position'] > 0.06   # CAD tool point: 65 mm
    after = rms_mm(doc, 'after')
    assert all(ours <= theirs for ours, theirs in zip(after, FULL_MODEL)), after
    # alpha7 (arm_6_joint's alpha): 37 postures do not determine it; kept at zero,
    # said, and not refused.
    assert [item['parameter'] for item in doc['unsupported']] == ['alpha7']
    assert 'small-error' in doc['unsupported'][0]['reason']
    assert 'alpha7 (arm_6_joint.alpha) kept at zero' in out
    values = {p['name']: p for p in doc['parameters']}
    assert values['alpha7']['value'] == 0 and not values['alpha7']['identified']


def test_default_loss_costs_nothing_against_least_squares(tiago, capsys):
    default, _ = identify(tiago, capsys)
    linear, _ = identify(tiago, capsys, '--loss', 'linear')
    huber, _ = identify(tiago, capsys, '--loss', 'huber')
    for ours, plain, robust, offsets in zip(rms_mm(default, 'after')[1:],
                                            rms_mm(linear, 'after')[1:],
                                            rms_mm(huber, 'after')[1:], JOINT_OFFSETS[1:]):
        assert ours <= 1.01 * plain
        # Robustness is cheap on clean data: huber (k = 1.345, 95 % efficient under
        # Gaussian noise) predicts the held-out sessions within 10 % of least squares,
        # and better than FIGAROH's joint-offset model.
        assert robust <= 1.10 * plain
        assert robust < offsets


def test_joint_offsets_by_name_reproduce_figaroh(tiago, capsys):
    doc, out = identify(tiago, capsys, '--model', 'offsets')
    assert rms_mm(doc, 'after') == pytest.approx(JOINT_OFFSETS, abs=0.006)
    fitted = {p['name'] for p in doc['parameters'] if p['identified']}
    # Joint offsets only: d of the prismatic torso, theta of the revolute arm joints
    # (theta1 of the torso cannot be told from the base's rz, nor theta2/d1 ...).
    assert fitted <= {'d1'} | {f'theta{i}' for i in range(2, 9)}
    assert 'comparison' not in doc
    # --free with a joint name adds that parameter; --fix by name equals --fix by index.
    freed, _ = identify(tiago, capsys, '--model', 'offsets', '--free', 'arm_5_joint.alpha')
    assert {p['name'] for p in freed['parameters'] if p['identified']} == fitted | {'alpha6'}
    by_name, _ = identify(tiago, capsys, '--fix', 'arm_6_joint.alpha')
    by_index, _ = identify(tiago, capsys, '--fix', 'alpha7')
    assert rms_mm(by_name, 'after') == pytest.approx(rms_mm(by_index, 'after'), abs=1e-9)
    assert by_name['unsupported'] == []


def urdf_chain_poses(urdf: str, base: str, tip: str, joints: dict) -> np.ndarray:
    """
    Compose the tip's pose in the base frame straight from the URDF, (M, 4, 4).

    An independent reference: each joint's origin (xyz, then rpy as Rz Ry Rx) and its
    motion about or along its axis, multiplied along the chain; ``joints``: {name:
    values (M,)} in rad and m.
    """
    import xml.etree.ElementTree as ET

    def rotation(axis, angle):
        axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                      [-axis[1], axis[0], 0]])
        return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K

    by_child = {j.find('child').get('link'): j for j in ET.parse(urdf).getroot()
                .iter('joint')}
    chain = []
    link = tip
    while link != base:
        joint = by_child[link]
        chain.insert(0, joint)
        link = joint.find('parent').get('link')
    count = len(next(iter(joints.values())))
    T = np.tile(np.eye(4), (count, 1, 1))
    for joint in chain:
        origin = joint.find('origin')
        xyz = [float(v) for v in origin.get('xyz', '0 0 0').split()]
        r, p, y = (float(v) for v in origin.get('rpy', '0 0 0').split())
        fixed = np.eye(4)
        fixed[:3, :3] = rotation([0, 0, 1], y) @ rotation([0, 1, 0], p) \
            @ rotation([1, 0, 0], r)
        fixed[:3, 3] = xyz
        T = T @ fixed
        kind = joint.get('type')
        if kind == 'fixed':
            continue
        axis = [float(v) for v in joint.find('axis').get('xyz').split()]
        motion = np.tile(np.eye(4), (count, 1, 1))
        for m, value in enumerate(joints[joint.get('name')]):
            if kind == 'prismatic':
                motion[m, :3, 3] = value * np.asarray(axis) / np.linalg.norm(axis)
            else:
                motion[m, :3, :3] = rotation(axis, value)
        T = T @ motion
    return T


def test_evaluate_csv_matches_the_urdf_chain_composed_independently(
        tiago, tmp_path, capsys):
    """Every row of evaluate --csv against the URDF's own transforms (not our model)."""
    from scrpe_ros.model.rotations import quaternion_to_rotation
    robot_file, _ = tiago
    out = tmp_path / 'poses.csv'
    assert main(['evaluate', robot_file, '--csv', OTHERS[0], '--order', 'exact',
                 '--output', str(out)]) == 0
    assert 'ignored columns x1 y1 z1' in capsys.readouterr().out
    lines = out.read_text().splitlines()
    robot = load_robot(robot_file)
    header = lines[0].split(',')
    assert header[:9] == list(robot.joint_names) + ['nominal_x']
    assert len(lines) == 63
    table = np.array([[float(v) for v in line.split(',')] for line in lines[1:]])
    column = {name: k for k, name in enumerate(header)}
    reference = urdf_chain_poses(URDF, 'base_footprint', 'wrist_ft_tool_link',
                                 {name: table[:, column[name]] for name in robot.joint_names})
    for kind in ('nominal', 'corrected'):   # no errors given: the two are the same pose
        xyz = table[:, [column[f'{kind}_{a}'] for a in 'xyz']]
        quaternion = table[:, [column[f'{kind}_q{a}'] for a in 'xyzw']]
        assert np.abs(xyz - reference[:, :3, 3]).max() < 1e-9
        assert np.abs(quaternion_to_rotation(quaternion) - reference[:, :3, :3]).max() < 1e-9

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The load term on TIAGo: its mass properties from example-robot-data, read at test time.

PAL's licence on the TIAGo URDF forbids derivatives, so it is read from the installed
example-robot-data package (a test dependency), never copied. Its chain imports with
the inertials of every link below each joint (the head branch, the hand) lumped in,
checked against Pinocchio on the whole URDF; on FIGAROH's sessions
(:mod:`test_tiago`, the shipped chain's geometry with example-robot-data's masses by
joint name) the rule of ``--gravity-load`` gives no joint a k on 37 postures, so the
held-out sessions are predicted exactly as by the geometric fit.
"""

import importlib.metadata
import os

import numpy as np
import pinocchio
import pytest
from scrpe_ros.model.gravity import gravity_torques
from scrpe_ros.urdf.urdf_import import parse_urdf, robot_from_urdf, yaml_dict
from test_tiago import identify, URDF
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


def test_the_rule_gives_no_tiago_joint_a_k_on_37_postures(massive_tiago, capsys):
    geometric, _ = identify(massive_tiago, capsys)
    ruled, out = identify(massive_tiago, capsys, '--gravity-load')
    assert 'gravity_load: no joint chosen' in out and 'gravity_load' not in ruled
    assert held_out_mm(ruled) == held_out_mm(geometric) == [3.08, 2.84, 2.44]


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

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Gravity torques: imported inertials against Pinocchio, robot files, the fingerprint."""

import numpy as np
import pinocchio
import pytest
from scrpe_ros.model.description import Inertial, mass_fingerprint, robot_fingerprint
from scrpe_ros.model.gravity import gravity_torques, loaded_errors
from scrpe_ros.model.robot_file import parse_robot
from scrpe_ros.model.yaml_files import RobotFileError
from scrpe_ros.urdf.urdf_import import parse_urdf, robot_from_urdf, yaml_dict
import yaml

#: Six joints with skewed axes, a prismatic joint, fixed links with masses between
#: and after the movable ones, and a branch with a movable joint of its own.
ARM_URDF = """<robot name="massy">
  <link name="world"/>
  <link name="base"><inertial><origin xyz="0 0 0.05"/><mass value="4"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.01 0.02 0.1"/><mass value="3.7"/></inertial></link>
  <link name="l1f"><inertial><origin xyz="0.1 0 0"/><mass value="0.6"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0.01 0.13"/><mass value="8.4"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.19 -0.02 0.02"/><mass value="2.3"/></inertial></link>
  <link name="l4"><inertial><origin xyz="0 0.05 0.1"/><mass value="1.2"/></inertial></link>
  <link name="l5"><inertial><origin xyz="0.03 0 0.04"/><mass value="1.2"/></inertial></link>
  <link name="side"><inertial><origin xyz="0 0.1 0"/><mass value="0.5"/></inertial></link>
  <link name="l6"><inertial><origin xyz="0 0 -0.02"/><mass value="0.25"/></inertial></link>
  <link name="tool"><inertial><origin xyz="0 0.01 0.07"/><mass value="0.9"/></inertial></link>
  <joint name="fix0" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0.3 -0.2 0.5" rpy="0.1 -0.05 0.4"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.16"/><axis xyz="0 0 1"/></joint>
  <joint name="fix1" type="fixed"><parent link="l1"/><child link="l1f"/>
    <origin xyz="0 0.05 0.1" rpy="0 0.3 0"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.13 0" rpy="0 1.5707963 0"/><axis xyz="0 1 0"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 -0.12 0.42"/><axis xyz="0 1 0.02"/></joint>
  <joint name="j4" type="prismatic"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.39 0 0" rpy="0.2 0 0"/><axis xyz="1 0 0"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0.1 0.05" rpy="-1.5707963 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="branch" type="revolute"><parent link="l5"/><child link="side"/>
    <origin xyz="0.05 0 0"/><axis xyz="1 0 0"/></joint>
  <joint name="j6" type="revolute"><parent link="l5"/><child link="l6"/>
    <origin xyz="0 0 0.1" rpy="1.5707963 0 0"/><axis xyz="0 0 -1"/></joint>
  <joint name="fix6" type="fixed"><parent link="l6"/><child link="tool"/>
    <origin xyz="0 0 0.08" rpy="0 0.1 0.2"/></joint>
</robot>
""".replace('</inertial>', '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/>'
            '</inertial>').replace(
    '<axis', '<limit lower="-3" upper="3" effort="100" velocity="1"/><axis')


def _pinocchio_holding_torques(q):
    """Pinocchio's generalised gravity (the holding torque) of the chain joints."""
    model = pinocchio.buildModelFromXML(ARM_URDF)
    data = model.createData()
    names = ['j1', 'j2', 'j3', 'j4', 'j5', 'j6']
    out = []
    for row in q:
        full = pinocchio.neutral(model)
        for name, value in zip(names, row):
            full[model.joints[model.getJointId(name)].idx_q] = value
        g = pinocchio.computeGeneralizedGravity(model, data, full)
        out.append([g[model.joints[model.getJointId(name)].idx_v] for name in names])
    return np.array(out)


@pytest.fixture(scope='module')
def arm():
    return robot_from_urdf(parse_urdf(ARM_URDF, 'massy.urdf'), 'world', 'tool')


def test_imported_inertials_give_pinocchio_gravity(arm):
    q = np.random.default_rng(3).uniform(-2.5, 2.5, size=(25, 6))
    q[:, 3] = np.random.default_rng(4).uniform(-0.1, 0.2, size=25)
    ours = gravity_torques(arm, q)
    # tau is the torque gravity exerts: minus the torque that holds the arm.
    np.testing.assert_allclose(ours, -_pinocchio_holding_torques(q), rtol=0, atol=1e-9)
    assert np.abs(ours).max() > 5  # torques of real size, not zeros that agree
    # One configuration alone has the batch's value.
    np.testing.assert_allclose(gravity_torques(arm, q[7]), ours[7], rtol=0, atol=1e-12)


def test_fixed_children_and_branches_are_lumped(arm):
    masses = [j.inertial.mass for j in arm.joints]
    np.testing.assert_allclose(masses, [3.7 + 0.6, 8.4, 2.3, 1.2, 1.2 + 0.5, 0.25 + 0.9])


def test_robot_file_round_trip_keeps_the_torques(arm, tmp_path):
    data = yaml_dict(arm)
    data['payload'] = {'mass': 1.5, 'com': [0.0, 0.02, 0.05]}
    data['gravity'] = [0.0, float(9.81 * np.sin(0.3)), float(-9.81 * np.cos(0.3))]
    robot = parse_robot('massy.yaml', yaml.safe_load(yaml.safe_dump(data)))
    again = parse_robot('again.yaml', yaml.safe_load(yaml.safe_dump(robot.to_yaml_dict())))
    q = np.random.default_rng(5).uniform(-1, 1, size=(10, 6))
    from dataclasses import replace
    expected = replace(arm, payload=Inertial(1.5, (0.0, 0.02, 0.05)), gravity=robot.gravity)
    np.testing.assert_allclose(gravity_torques(robot, q), gravity_torques(expected, q),
                               rtol=0, atol=1e-9)
    # Written again in the robot's own form (10 decimals for the geometry), the mass
    # properties come back to 12 digits.
    for ours, theirs in zip(again.joints, robot.joints):
        np.testing.assert_allclose([ours.inertial.mass, *ours.inertial.com],
                                   [theirs.inertial.mass, *theirs.inertial.com],
                                   rtol=1e-11, atol=1e-14)
    assert again.payload == robot.payload
    np.testing.assert_allclose(again.gravity, robot.gravity, rtol=1e-11, atol=0)
    assert mass_fingerprint(again) == mass_fingerprint(robot) != mass_fingerprint(arm)
    # The geometric fingerprint does not see masses: geometric errors stay valid.
    assert robot_fingerprint(robot) == robot_fingerprint(arm)


def _independent_torques(robot, q, payload):
    """Torque of each body's weight about each joint, body by body (no recursion)."""
    from scrpe_ros.model.kinematics import dh_parameters, link_transforms
    params = dh_parameters(robot, q)
    frames = [robot.base_matrix()]
    for i in range(robot.dof):
        frames.append(frames[-1] @ link_transforms(*params[i]))
    bodies = [(j.inertial.mass, frames[i + 1][:3, :3] @ j.inertial.com + frames[i + 1][:3, 3],
               i) for i, j in enumerate(robot.joints)]
    tip = frames[-1] @ robot.tool_matrix()
    bodies.append((payload.mass, tip[:3, :3] @ payload.com + tip[:3, 3], robot.dof - 1))
    g = np.array(robot.gravity)
    out = np.zeros(robot.dof)
    for mass, centre, carrier in bodies:
        for i in range(carrier + 1):
            z, p = frames[i][:3, 2], frames[i][:3, 3]
            force = mass * g
            out[i] += z @ np.cross(centre - p, force) if robot.joints[i].revolute \
                else z @ force
    return out


def test_payload_and_tilted_gravity_against_a_body_by_body_sum(arm):
    from dataclasses import replace
    payload = Inertial(2.0, (0.01, -0.03, 0.12))
    robot = replace(arm, payload=payload, gravity=(1.0, -2.0, -9.5))
    for q in np.random.default_rng(6).uniform(-2, 2, size=(5, 6)):
        np.testing.assert_allclose(gravity_torques(robot, q),
                                   _independent_torques(robot, q, payload),
                                   rtol=0, atol=1e-9)


def test_mdh_inertials_are_moved_to_the_classic_frames():
    def robot(convention, joints):
        return parse_robot('r.yaml', {'convention': convention, 'joints': joints})

    # A three-joint arm written in modified DH, the same arm in classic DH by hand.
    mdh = robot('mdh', [
        {'type': 'revolute', 'theta': 0, 'd': 0.2, 'a': 0, 'alpha': 0,
         'inertial': {'mass': 2, 'com': [0.1, 0.0, 0.05]}},
        {'type': 'revolute', 'theta': 0.3, 'd': 0, 'a': 0.05, 'alpha': 1.5707963267948966,
         'inertial': {'mass': 3, 'com': [0.2, 0.02, 0]}},
        {'type': 'revolute', 'theta': 0, 'd': 0.01, 'a': 0.4, 'alpha': 0,
         'inertial': {'mass': 1, 'com': [0.15, 0, 0.01]}}])
    q = np.random.default_rng(7).uniform(-2, 2, size=(6, 3))
    # Independent: the Craig chain itself, bodies in Craig frames.
    from scrpe_ros.model.rotations import frame_transforms
    rows = [(0, 0, 0, 0.2), (0.05, 1.5707963267948966, 0.3, 0), (0.4, 0, 0, 0.01)]
    coms = [(0.1, 0.0, 0.05), (0.2, 0.02, 0), (0.15, 0, 0.01)]
    masses = [2, 3, 1]
    for row in q:
        frames, T = [], np.eye(4)
        for (a, alpha, theta, d), value in zip(rows, row):
            T = T @ frame_transforms([a, 0, 0, alpha, 0, 0]) @ \
                frame_transforms([0, 0, d, 0, 0, theta + value])
            frames.append(T)
        expected = np.zeros(3)
        for k in range(3):
            centre = frames[k][:3, :3] @ coms[k] + frames[k][:3, 3]
            for i in range(k + 1):
                expected[i] += frames[i][:3, 2] @ np.cross(
                    centre - frames[i][:3, 3], masses[k] * np.array([0, 0, -9.81]))
        np.testing.assert_allclose(gravity_torques(mdh, row), expected, rtol=0, atol=1e-9)
    assert mdh.has_masses


def test_loaded_errors_add_k_tau_to_theta_and_d(arm):
    q = np.random.default_rng(8).uniform(-1, 1, size=(4, 6))
    errors = np.random.default_rng(9).normal(0, 1e-3, size=(6, 5))
    load = {'j2': 2e-4, 'j4': 1e-5}
    out = loaded_errors(arm, errors, load, q)
    tau = gravity_torques(arm, q)
    expected = np.broadcast_to(arm.error_vector(errors), out.shape).copy()
    expected[:, 5 * 1 + 0] += 2e-4 * tau[:, 1]
    expected[:, 5 * 3 + 1] += 1e-5 * tau[:, 3]
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize('entry, message', [
    ({'mass': -1}, 'mass must not be negative'),
    ({'com': [0, 0, 0]}, 'must be a mapping {mass'),
    ({'mass': 1, 'com': [0, 0]}, 'com must be a list of three numbers'),
    ({'mass': 1, 'inertia': 2}, "unknown key 'inertia'"),
])
def test_bad_inertials_are_one_line(entry, message):
    with pytest.raises(RobotFileError, match=message) as info:
        parse_robot('bad.yaml', {'joints': [{'type': 'revolute', 'theta': 0, 'd': 0, 'a': 0,
                                             'alpha': 0, 'inertial': entry}]})
    assert 'joint 1' in str(info.value) and '\n' not in str(info.value)


def test_bad_urdf_mass_is_one_line():
    text = ARM_URDF.replace('<mass value="8.4"/>', '<mass value="heavy"/>')
    with pytest.raises(ValueError, match="link 'l2'.*non-negative number"):
        parse_urdf(text, 'bad.urdf')


def test_one_configuration_in_floats_is_the_batch(arm):
    from dataclasses import replace
    from scrpe_ros.model.gravity import OneConfiguration
    robot = replace(arm, payload=Inertial(2.0, (0.01, -0.03, 0.12)), gravity=(1.0, -2.0, -9.5))
    torques = OneConfiguration(robot)
    q = np.random.default_rng(12).uniform(-2, 2, size=(20, 6))
    np.testing.assert_allclose([torques(row.tolist()) for row in q],
                               gravity_torques(robot, q), rtol=0, atol=1e-12)

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The gravity torques of one configuration on the native register machine.

Checked against Pinocchio's ``computeGeneralizedGravity`` (:mod:`test_gravity`'s arm,
a prismatic joint among revolute ones) and the test's own torques, body by body, of
:mod:`test_gravity_load` (a payload at the tool too).
"""

from dataclasses import replace

import numpy as np
from scrpe_ros.evaluation.torque_program import one_configuration_torques
from scrpe_ros.model.description import Inertial
from scrpe_ros.model.gravity import gravity_torques, OneConfiguration
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.urdf.urdf_import import parse_urdf, robot_from_urdf
from test_gravity import _pinocchio_holding_torques, ARM_URDF
from test_gravity_load import configurations, own_torques, robot_text
from test_native import needs_native


@needs_native
def test_the_native_torques_are_pinocchio_s():
    arm = robot_from_urdf(parse_urdf(ARM_URDF, 'massy.urdf'), 'world', 'tool')
    torques = one_configuration_torques(arm)
    assert not isinstance(torques, OneConfiguration)
    rng = np.random.default_rng(8)
    q = rng.uniform(-2.5, 2.5, size=(25, 6))
    q[:, 3] = rng.uniform(-0.1, 0.2, size=25)
    ours = np.array([torques(row.tolist()) for row in q])
    np.testing.assert_allclose(ours, -_pinocchio_holding_torques(q), rtol=0, atol=1e-9)
    assert np.abs(ours).max() > 5
    # The float path's numbers, to rounding; another payload and gravity too.
    np.testing.assert_allclose(ours, gravity_torques(arm, q), rtol=0, atol=1e-12)
    other = replace(arm, payload=Inertial(2.0, (0.01, -0.03, 0.12)), gravity=(1.0, -2.0, -9.5))
    np.testing.assert_allclose([one_configuration_torques(other)(row.tolist()) for row in q],
                               gravity_torques(other, q), rtol=0, atol=1e-12)


@needs_native
def test_the_native_torques_with_a_payload_are_the_test_s_own(tmp_path):
    path = tmp_path / 'loaded4.yaml'
    path.write_text(robot_text())
    torques = one_configuration_torques(load_robot(str(path)))
    q = configurations(30)
    np.testing.assert_allclose([torques(row.tolist()) for row in q],
                               [own_torques(row) for row in q], rtol=0, atol=1e-9)


def test_without_the_extension_the_float_path_runs(monkeypatch, tmp_path):
    monkeypatch.setenv('SCRPE_NATIVE', '0')
    path = tmp_path / 'loaded4.yaml'
    path.write_text(robot_text())
    torques = one_configuration_torques(load_robot(str(path)))
    assert isinstance(torques, OneConfiguration)
    q = configurations(5)
    np.testing.assert_allclose([torques(row.tolist()) for row in q],
                               [own_torques(row) for row in q], rtol=0, atol=1e-9)

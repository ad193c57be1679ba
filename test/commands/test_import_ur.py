# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
UR calibration import: a calibration of our own making, from a known geometry.

The test robot is the nominal UR10e with small five-parameter (Hayati) errors, tilts
on the parallel joints 2-4 included. Converted to classic DH, as a UR controller
stores it, the tilts move the common normals of the almost parallel axes by hundreds
of metres: exactly the calibration.conf the import must handle.
"""

import json

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.evaluation.compiled import rotation_log
from scrpe_ros.model.description import robot_fingerprint
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import dh_parameters, exact_pose, link_transforms
from scrpe_ros.model.robot_file import load_robot
import yaml


def hayati_frames(robot, errors):
    """Frames 0..N of the perturbed robot at q = 0."""
    params = dh_parameters(robot, np.zeros(robot.dof)) + errors
    frames = [np.eye(4)]
    for A in link_transforms(*params.T):
        frames.append(frames[-1] @ A)
    return frames


def classic_dh(robot, errors) -> np.ndarray:
    """
    Classic DH (theta, d, a, alpha) per link of the same joint axes and flange.

    Frame i: z along joint i+1's axis, x along the common normal from the previous
    axis (sign as the Hayati x), origin where that normal meets the axis. The last
    frame is the Hayati flange itself (beta_N = 0 keeps it a DH frame).
    """
    frames = hayati_frames(robot, errors)
    G = np.eye(4)
    rows = []
    for F in frames[1:]:
        xp, zp, op = G[:3, 0], G[:3, 2], G[:3, 3]
        z, o = F[:3, 2], F[:3, 3]
        n = np.cross(zp, z)
        n /= np.linalg.norm(n)
        if n @ F[:3, 0] < 0:
            n = -n
        d, a, t = np.linalg.solve(np.column_stack([zp, n, -z]), o - op)
        theta = np.arctan2(np.cross(xp, n) @ zp, xp @ n)
        alpha = np.arctan2(np.cross(zp, z) @ n, zp @ z)
        G = np.eye(4)
        G[:3, 0], G[:3, 1], G[:3, 2], G[:3, 3] = n, np.cross(z, n), z, o + t * z
        rows.append((theta, d, a, alpha))
    assert np.abs(G - frames[-1]).max() < 1e-9
    return np.array(rows)


@pytest.fixture(scope='module')
def calibration():
    """(nominal robot, Hayati errors, calibration.conf text)."""
    robot = load_robot(robot_path('ur10e'))
    rng = np.random.default_rng(3)
    errors = rng.normal(0, 1e-4, (6, 5))
    errors[:, 4] = 0
    # Tilts between the parallel axes 2-3 and 3-4, in and out of their plane.
    errors[1, 3], errors[1, 4], errors[2, 3], errors[2, 4] = 1e-3, 3e-4, -8e-4, -2e-4
    nominal = np.array([j.parameters()[:4] for j in robot.joints])
    delta = classic_dh(robot, errors) - nominal
    delta[:, 0] = (delta[:, 0] + np.pi) % (2 * np.pi) - np.pi
    lines = ['# written by test_import_ur', '[other]', 'delta_d = [1, 2]', '[mounting]']
    for key, column in (('delta_theta', 0), ('delta_a', 2), ('delta_d', 1),
                        ('delta_alpha', 3)):
        lines.append(f'{key} = [' + ', '.join(repr(float(v)) for v in delta[:, column])
                     + ']')
    lines += ['joint_checksum = [-1, 2, 3, 4, 5, 6]', 'calibration_status = 2', '',
              '[extra]', 'key = value']
    return robot, errors, '\n'.join(lines) + '\n', delta


def test_calibration_has_the_large_parallel_axis_offsets(calibration):
    _, _, _, delta = calibration
    assert np.abs(delta[1:4, 1]).min() > 100
    assert np.abs(delta[[0, 4, 5], 1]).max() < 1e-3


def test_import_is_exact_and_the_small_error_fit_reproduces_it(
        calibration, tmp_path, capsys):
    robot, errors, text, _ = calibration
    conf = tmp_path / 'calibration.conf'
    conf.write_text(text)
    out, fit, report = (str(tmp_path / n) for n in ('ur.yaml', 'fit.yaml', 'r.json'))
    status = main(['import-ur', str(conf), '--model', 'ur10e', '--output', out,
                   '--fit-errors', fit, '--order', '1', '--report', report,
                   '--cache-dir', str(tmp_path)])
    assert status == 0
    assert 'residual on 200 new configurations' in capsys.readouterr().out
    calibrated = load_robot(out)
    assert calibrated.length_unit == 'm' and calibrated.angle_unit == 'rad'
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (300, 6))
    written = exact_pose(calibrated, q)
    physical = exact_pose(robot, q, errors)
    assert np.abs(written[:, :3, 3] - physical[:, :3, 3]).max() < 1e-9
    assert np.abs(written[:, :3, :3] - physical[:, :3, :3]).max() < 1e-9
    # Nominal UR10e + fitted small errors (exact kinematics) against the calibration.
    fitted = load_errors(fit, robot)
    with open(fit) as stream:
        written_for = yaml.safe_load(stream)
    assert (written_for['robot'], written_for['fingerprint']) == \
        ('ur10e', robot_fingerprint(robot))
    assert np.abs(fitted[:, [1, 2]]).max() < 1e-2
    assert np.abs(fitted[:, [0, 3, 4]]).max() < 1e-2
    approx = exact_pose(robot, q, fitted)
    miss = np.linalg.norm(approx[:, :3, 3] - written[:, :3, 3], axis=1)
    turn = np.linalg.norm(rotation_log(approx[:, :3, :3]
                                       @ np.swapaxes(written[:, :3, :3], 1, 2)), axis=1)
    assert miss.max() < 1e-5 and turn.max() < 1e-5
    doc = json.loads(open(report).read())
    # First-order model: residual O(eps^2) of the 1e-3 tilts over a 1.4 m arm.
    assert doc['validation_m_rad']['position_rms'] < 2e-6
    assert doc['validation_m_rad']['orientation_rms'] < 2e-6
    # Without the fit the nominal model misses the calibrated robot by millimetres.
    nominal_miss = np.linalg.norm(exact_pose(robot, q)[:, :3, 3] - written[:, :3, 3],
                                  axis=1)
    assert nominal_miss.mean() > 100 * doc['validation_m_rad']['position_rms']


@pytest.mark.parametrize('text, message', [
    ('delta_d = [0, 0, 0, 0, 0, 0]\n', 'no [mounting] section'),
    ('[mounting]\njoint_checksum = [1]\n', 'has none of'),
    ('[mounting]\ndelta_d = [0, 0, 0, 0, 0]\n', 'delta_d has 5 values, the ur10e has 6 '
     'joints'),
    ('[mounting]\ndelta_a = [0, 0, x, 0, 0, 0]\n', "'x' is not a number"),
    ('[mounting]\ndelta_a = 0.1\n', 'must be a list'),
])
def test_bad_calibration_exits_2_with_one_line(text, message, tmp_path, capsys):
    conf = tmp_path / 'calibration.conf'
    conf.write_text(text)
    status = main(['import-ur', str(conf), '--model', 'ur10e', '--output',
                   str(tmp_path / 'ur.yaml')])
    err = capsys.readouterr().err
    assert status == 2 and err.count('\n') == 1
    assert err.startswith(f'scrpe import-ur: error: {conf}: ') and message in err
    assert not (tmp_path / 'ur.yaml').exists()

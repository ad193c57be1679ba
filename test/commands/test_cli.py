# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The scrpe command line: derive and evaluate, their contracts and their errors."""

import json
import os
import subprocess
import sys

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
import sympy


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_evaluate_json_in_file_units(capsys, tmp_path):
    code, out, _ = run_cli(capsys, 'evaluate', robot_path('planar3'), '--joints', '40', '20',
                           '-70', '--errors', errors_path('planar3'), '--json',
                           '--cache-dir', str(tmp_path))
    assert code == 0
    doc = json.loads(out)
    assert set(doc) >= {'nominal', 'dT', 'corrected', 'position_error',
                        'orientation_error'}
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    q = robot.joints_to_si([40, 20, -70])
    exact = exact_pose(robot, q, errors)
    nominal = exact_pose(robot, q)
    # Inches: 20 in links, x = 20 (cos 40 + cos 60 + cos -10).
    assert doc['nominal'][0][3] == pytest.approx(
        20 * sum(np.cos(np.radians([40, 60, -10]))), abs=1e-9)
    assert np.allclose(np.array(doc['corrected'])[:3, 3] * 0.0254, exact[:3, 3], atol=1e-8)
    dp = (exact[:3, 3] - nominal[:3, 3]) / 0.0254
    assert doc['position_error'] == pytest.approx(np.linalg.norm(dp), rel=1e-5)


def test_evaluate_exact_order(capsys):
    code, out, _ = run_cli(capsys, 'evaluate', 'puma600', '--joints', '10', '20', '30', '40',
                           '50', '60', '--errors', 'puma600', '--order', 'exact', '--json')
    assert code == 0
    robot = load_robot(robot_path('puma600'))
    errors = load_errors(errors_path('puma600'), robot)
    exact = exact_pose(robot, robot.joints_to_si([10, 20, 30, 40, 50, 60]), errors)
    assert np.allclose(json.loads(out)['corrected'], exact, atol=1e-12)


@pytest.mark.parametrize('argv,message', [
    (['evaluate', robot_path('planar3'), '--joints', '1', '2'], 'has 3 joints, got 2'),
    (['evaluate', robot_path('planar3'), '--joints', '1', 'x', '3'], "'x' is not a number"),
    (['evaluate', 'no/such.yaml', '--joints', '1'], 'no/such.yaml: no such robot file'),
    (['evaluate', robot_path('planar3'), '--joints', '1', '2', '3', '--errors',
      errors_path('puma600')], 'has 6 rows, the robot'),
    (['derive', robot_path('planar3'), '--order', '1', '--no-cache', '--subs', 'a1=1/0'],
     "'1/0' is not a number"),
    (['derive', robot_path('planar3'), '--order', '1', '--no-cache', '--subs', 'a1=1e999'],
     "'1e999' is not finite"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, message):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert out == ''
    assert message in err
    assert err.count('\n') == 1


def test_derive_prints_the_papers_names(capsys):
    code, out, _ = run_cli(capsys, 'derive', robot_path('planar3'), '--order', '1',
                           '--no-cache')
    assert code == 0
    line = next(ln for ln in out.splitlines() if ln.strip().startswith('dn_z'))
    printed = sympy.sympify(line.split('=', 1)[1])
    paper = sympy.sympify('-Dbeta1*cos(theta2 + theta3) - Dbeta2*cos(theta3) - Dbeta3'
                          ' + Dalpha1*sin(theta2 + theta3) + Dalpha2*sin(theta3)')
    assert sympy.expand(printed - paper) == 0
    for name in ('dn_x', 'do_y', 'da_z', 'dp_x', 'dp_y', 'dp_z'):
        assert f'  {name} = ' in out


def test_console_script_bad_file_no_traceback(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('joints:\n  - {type: screw, theta: 0, d: 0, a: 1, alpha: 0}\n')
    scrpe = os.path.join(os.path.dirname(sys.executable), 'scrpe')
    proc = subprocess.run([scrpe, 'derive', str(bad)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr
    assert proc.stderr.strip() == (f'scrpe derive: error: {bad}: joint 1 (joint1): type: '
                                   "unknown joint type 'screw' (expected revolute or "
                                   'prismatic)')


@pytest.mark.parametrize('command', ['evaluate', 'compensate'])
def test_negative_numbers_in_exponent_form_are_numbers(capsys, tmp_path, command):
    joints = ['-1e-05', '-2.5E+1', '-3.', '-.5e1', '0', '0']
    code, out, err = run_cli(capsys, command, 'puma600', '--joints', *joints, '--json',
                             '--cache-dir', str(tmp_path))
    assert (code, err) == (0, '')
    values = [float(v) for v in joints]
    if command == 'evaluate':
        robot = load_robot(robot_path('puma600'))
        nominal = exact_pose(robot, robot.joints_to_si(values))
        nominal[:3, 3] /= robot.length_scale  # file units
        assert np.allclose(json.loads(out)['nominal'], nominal, atol=1e-9)
    else:
        # No errors: the compensated command is the command itself.
        assert np.allclose(json.loads(out)['joints'], [-1e-05, -25, -3, -5, 0, 0],
                           atol=1e-9)


@pytest.mark.parametrize('argv', [
    ['derive', 'planar3', '--order', '1'],
    ['evaluate', 'planar3', '--joints', '10', '20', '30'],
    ['compensate', 'puma600', '--joints', '10', '30', '-40', '20', '50', '-30'],
])
def test_a_reader_that_left_is_a_silent_stop(tmp_path, argv):
    """`scrpe ... | head -c5`: no message, the status SIGPIPE gives (128 + 13)."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader has left before the first write
    scrpe = os.path.join(os.path.dirname(sys.executable), 'scrpe')
    try:
        proc = subprocess.run([scrpe, *argv, '--cache-dir', str(tmp_path)],
                              stdout=write_end, stderr=subprocess.PIPE, text=True,
                              timeout=120)
    finally:
        os.close(write_end)
    assert (proc.returncode, proc.stderr) == (141, '')

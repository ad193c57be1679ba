# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""``scrpe interactive``, fed from strings: what it builds, prints and saves."""

import io
import re
import subprocess
import sys

from conftest import robot_path, ROOT
import numpy as np
from scrpe_ros.commands.interactive import session_main
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.symbolic.model import derive_error_model
from scrpe_ros.symbolic.printers import PRINTERS, Selection


#: Table 1 of the paper typed in, with a few wrong answers on the way.
PLANAR_TYPED = [
    '1',                  # type the links
    'planar3', 'inch', 'deg',
    'three',              # not a number -> asked again
    '3',
    'R', '', '0', '20', '0', '',
    'X',                  # not R or P -> asked again
    'r', '0', '0', '20', '0', '',
    'R', '', '0', 'twenty', '20', '0', '',
    '1',                  # the five-parameter model
    '1', 'fast',          # first order, fast
    '1', 'n', 'dT',       # algebra text, no short forms, show dT
    'n',                  # keep symbols
    '',                   # print here
    'n',                  # no other output
]


def run_session(answers, tmp_path=None):
    stdin = io.StringIO(''.join(a + '\n' for a in answers))
    stdout, stderr = io.StringIO(), io.StringIO()
    code = session_main(stdin, stdout, stderr)
    return code, stdout.getvalue(), stderr.getvalue()


def dT_block(text: str) -> list:
    lines = text.splitlines()
    start = lines.index('dT =')
    return lines[start + 1:start + 13]


def test_typed_planar_robot_gives_the_shipped_model(tmp_path):
    saved = tmp_path / 'typed.yaml'
    code, out, err = run_session(PLANAR_TYPED + [str(saved)])
    assert code == 0, err
    expected = PRINTERS['text'](
        derive_error_model(load_robot(robot_path('planar3')), order=1, simplify='fast'),
        Selection(show=('dT',)))
    assert dT_block(out) == dT_block(expected)
    assert 'dn_x = -Dtheta1*sin(theta1 + theta2 + theta3)' in out
    # The saved file loads and is the robot typed in.
    typed = load_robot(str(saved))
    shipped = load_robot(robot_path('planar3'))
    assert typed.joints == shipped.joints
    assert (typed.length_unit, typed.angle_unit) == ('inch', 'deg')
    assert typed.structure() == shipped.structure()


def test_bad_answers_are_asked_again_with_the_reason():
    code, out, _ = run_session(PLANAR_TYPED + [''])
    assert code == 0
    assert re.search(r"'three' is not a whole number; please answer again\n"
                     r'Number of links: ', out)
    assert re.search(r'type must be R or P; please answer again\n'
                     r'  joint 2 type \(R revolute, P prismatic\): ', out)
    assert re.search(r"'twenty' is not a number; please answer again\n  a3 \(inch\): ", out)
    # Nothing was saved: the last answer was Enter.
    assert 'saved' not in out


def test_link_table_shows_what_was_typed():
    code, out, _ = run_session(PLANAR_TYPED + [''])
    rows = re.findall(r'^\s+(\d)\s+(revolute|prismatic)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)'
                      r'\s+(\S+)$', out, re.M)
    assert [(int(r[0]), r[1], float(r[4])) for r in rows] == \
        [(1, 'revolute', 20.0), (2, 'revolute', 20.0), (3, 'revolute', 20.0)]


def test_prismatic_joint_and_offsets_round_trip(tmp_path):
    saved = tmp_path / 'rp.yaml'
    answers = ['1', 'rp', 'mm', 'deg', '2',
               'R', '30', '100', '250', '90', '',
               'P', '-90', '', '40', '0', '2',
               '1', '1', 'none', '6', 'T0N dT', 'n', '', 'n', str(saved)]
    code, out, err = run_session(answers)
    assert code == 0, err
    robot = load_robot(str(saved))
    assert [j.type for j in robot.joints] == ['revolute', 'prismatic']
    values = np.array([[j.theta, j.d, j.a, j.alpha, j.beta] for j in robot.joints])
    expected = np.array([[30, 100, 250, 90, 0], [-90, 0, 40, 0, 2]]) * \
        np.array([np.pi / 180, 1e-3, 1e-3, np.pi / 180, np.pi / 180])
    np.testing.assert_allclose(values, expected, atol=1e-15)
    # JSON output of this robot names the prismatic variable d2.
    assert '"joint_symbols": [\n  "theta1",\n  "d2"\n ]' in out


def test_loaded_file_and_c_output_written_to_a_file(tmp_path):
    target = tmp_path / 'planar.c'
    answers = ['2', 'no-such-robot.yaml', robot_path('planar3'),
               '1', '2', 'fast', '3', 'dT2', str(target), 'n']
    code, out, err = run_session(answers)
    assert code == 0, err
    assert 'no such robot file' in out
    source = target.read_text()
    expected = PRINTERS['c'](
        derive_error_model(load_robot(robot_path('planar3')), order=2, simplify='fast'),
        Selection(show=('dT2',)))
    assert source == expected
    assert 'Save the robot file' not in out


def test_show_choice_is_checked_against_the_order():
    answers = ['2', 'planar3', '1', '1', 'fast', '1', 'y', 'dT2', 'A', 'n', '', 'n']
    code, out, _ = run_session(answers)
    assert code == 0
    assert 'dT2 needs the second-order model; please answer again' in out
    assert 'A1 =' in out and 'dT =' not in out


def test_end_of_input_ends_with_status_1_and_a_message():
    result = subprocess.run([sys.executable, '-m', 'scrpe_ros.cli', 'interactive'],
                            input='1\nplanar3\n', capture_output=True, text=True,
                            cwd=ROOT, timeout=60)
    assert result.returncode == 1
    assert result.stderr == 'scrpe interactive: input ended before the session was ' \
        'complete\n'
    assert 'Length unit' in result.stdout


def test_nested_text_is_what_derive_prints():
    """The nested entries come last in the output menu; the text is derive's."""
    answers = ['2', 'planar3', '1', '2', 'fast', '7', 'n', 'dT', 'n', '', 'n']
    code, out, err = run_session(answers)
    assert code == 0, err
    result = subprocess.run([sys.executable, '-m', 'scrpe_ros.cli', 'derive', 'planar3',
                             '--order', '2', '--form', 'nested', '--show', 'dT',
                             '--no-cache'], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert 'dT(2) =\n  0T1 deltaA1(2) 1T3\n' in result.stdout
    assert result.stdout in out


def test_an_output_too_large_to_expand_is_refused_and_the_session_goes_on(tmp_path):
    """The expanded text of a 12-joint hyper arm: the estimate in one line, then nested."""
    from test_expanded_size import hyper
    path = tmp_path / 'hyper12.yaml'
    path.write_text(hyper(12))
    answers = ['2', str(path), '1', '2', 'fast', '1', 'n', 'dT', 'n', 'y',
               '1', '2', 'fast', '7', 'n', 'dT', 'n', '', 'n']
    code, out, err = run_session(answers)
    assert code == 0, err
    assert re.search(r'  the expanded text of hyper12 \(12 joints, order 2\) would have '
                     r'about [\d,]+ terms \(~\d+ MB\), over the limit of 200,000: use '
                     r'--form nested\n', out), out
    assert 'dn_x = ' not in out
    assert 'dT(2) =\n  0T1 deltaA1(2) 1T12\n' in out

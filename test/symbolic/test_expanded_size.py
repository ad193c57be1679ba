# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The size of the expanded forms, estimated before anything is expanded, and its limit.

The estimate (scrpe_ros.symbolic.expanded.expanded_size) is checked against the terms
really printed on small chains of every kind (alternating, generic and parallel twists,
prismatic joints and beta, base and tool); over the limit, ``scrpe derive`` refuses in
one line without forming any dT.
"""

import contextlib
import io
import os

from conftest import robot_path
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.robot_file import load_robot, parse_robot
import scrpe_ros.symbolic.expanded as expanded
from scrpe_ros.symbolic.expanded import expanded_size, expanded_text, TermModel
from scrpe_ros.symbolic.options import Selection
import scrpe_ros.symbolic.render as render
from test_frames import CELL
from test_printers import ODD_ROBOT
import yaml

#: How far above the real size the estimate may be: chains whose compound angles
#: combine (parallel axes) print fewer terms than their products have (5.4x measured).
FACTOR = 6


def chain_text(name: str, count: int, alpha) -> str:
    """Return the robot file of ``count`` revolute joints, a = 1/count m, twists alpha(i)."""
    lines = [f'name: {name}', 'units: {length: m, angle: deg}', 'joints:']
    lines += [f'  - {{type: revolute, theta: 0, d: 0, a: {1 / count!r}, alpha: {alpha(i)}}}'
              for i in range(count)]
    return '\n'.join(lines) + '\n'


def hyper(count: int) -> str:
    """Robotics Toolbox's Hyper pattern: twists alternating +90/-90 deg."""
    return chain_text(f'hyper{count}', count, lambda i: 90 if i % 2 == 0 else -90)


def robot_of(name: str):
    texts = {'cell': CELL, 'odd': ODD_ROBOT, 'hyper6': hyper(6),
             'coil4': chain_text('coil4', 4, lambda i: 225),
             'coil5': chain_text('coil5', 5, lambda i: 180),
             'planar6': chain_text('planar6', 6, lambda i: 0)}
    if name in texts:
        return parse_robot(name + '.yaml', yaml.safe_load(texts[name]))
    return load_robot(robot_path(name))


def printed_terms(model: TermModel, show) -> int:
    """Count the terms the expanded text prints (top three rows of each matrix)."""
    names = {'A': [f'A{i}' for i in range(1, model.dof + 1)], 'T0N': ['T'], 'dT': ['dT']}
    return sum(len(model.matrix(name)[k]) for item in show for name in names[item]
               for k in range(12))


@pytest.mark.parametrize('name,order', [
    ('puma600', 2), ('stanford', 2), ('cell', 2), ('odd', 2), ('hyper6', 2),
    ('coil4', 1), ('coil5', 2), ('planar6', 1)])
def test_estimate_bounds_the_printed_size_within_a_factor(name, order):
    robot = robot_of(name)
    for show in (('dT',), ('A', 'T0N', 'dT')):
        model = TermModel(robot, order)
        terms, characters, complete = expanded_size(model, show, float('inf'))
        real = printed_terms(model, show)
        assert complete and real <= terms <= FACTOR * real, (terms, real)
        length = len(expanded_text(model, Selection(show=show)))
        assert length / 2 <= characters <= FACTOR * length, (characters, length)


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def nothing_expands(monkeypatch):
    """Fail the test if any expanded matrix or SymPy model is formed."""
    def refuse(*args, **kwargs):
        raise AssertionError('expanded although refused')
    monkeypatch.setattr(expanded.TermModel, 'matrix', refuse)
    monkeypatch.setattr(render, 'load_symbolic_model', refuse)


def test_a_12_joint_hyper_arm_at_second_order_is_refused_in_one_line(
        tmp_path, nothing_expands):
    """The 460 s, 12 GB case: refused from the estimate alone, nothing written."""
    path = tmp_path / 'hyper12.yaml'
    path.write_text(hyper(12))
    output = tmp_path / 'hyper12.txt'
    code, out, err = run_cli(['derive', str(path), '--order', '2', '--cache-dir',
                              str(tmp_path / 'cache'), '--output', str(output)])
    assert code == 2 and out == '' and err.count('\n') == 1, err
    # The message names the estimate, which is over the limit, and what to use instead.
    terms, characters, complete = expanded_size(
        TermModel(load_robot(str(path)), 2), ('A', 'T0N', 'dT'), render.EXPANDED_TERMS_LIMIT)
    assert complete and terms > render.EXPANDED_TERMS_LIMIT
    assert err == (f'scrpe derive: error: the expanded text of hyper12 (12 joints, order 2) '
                   f'would have about {terms:,.0f} terms (~{characters / 1e6:,.0f} MB), over '
                   f'the limit of {render.EXPANDED_TERMS_LIMIT:,}: use --form nested\n')
    assert not output.exists()
    assert not os.path.exists(tmp_path / 'cache') or not os.listdir(tmp_path / 'cache')


def test_a_40_joint_chain_is_refused_as_more_than_the_limit(tmp_path, nothing_expands):
    path = tmp_path / 'hyper40.yaml'
    path.write_text(hyper(40))
    code, _, err = run_cli(['derive', str(path), '--order', '1', '--no-cache'])
    assert code == 2 and 'would have more than ' in err and 'use --form nested' in err


def test_sympy_forms_have_the_smaller_limit(tmp_path, nothing_expands):
    """LaTeX, JSON, plain FORTRAN go through SymPy: a 7-joint hyper arm is refused there."""
    path = tmp_path / 'hyper7.yaml'
    path.write_text(hyper(7))
    for fmt, instead in (('latex', '--form nested'), ('json', '--format c or python'),
                         ('fortran', '--subroutine')):
        code, _, err = run_cli(['derive', str(path), '--format', fmt, '--no-cache'])
        assert code == 2, err
        assert f'the expanded {fmt} of hyper7 (7 joints, order 2) would have about ' in err
        assert f'over the limit of {render.SYMPY_TERMS_LIMIT:,}: use {instead}' in err


def test_nested_form_and_code_of_the_refused_robot_are_printed(tmp_path):
    path = tmp_path / 'hyper12.yaml'
    path.write_text(hyper(12))
    for extra in (['--form', 'nested'], ['--format', 'c']):
        code, out, err = run_cli(['derive', str(path), '--no-cache'] + extra)
        assert code == 0 and err == '' and 'hyper12' in out


def test_the_symbolic_entry_is_kept_only_where_its_formats_take_it(tmp_path, monkeypatch):
    """The text's side effect, the SymPy model for LaTeX and JSON, follows their limit."""
    path = robot_path('planar3')
    _, plain, _ = run_cli(['derive', path, '--no-cache'])
    kept = tmp_path / 'kept'
    assert run_cli(['derive', path, '--cache-dir', str(kept)])[1] == plain
    assert [p for p in os.listdir(kept) if p.startswith('symbolic-')]
    monkeypatch.setattr(render, 'SYMPY_TERMS_LIMIT', 100)
    skipped = tmp_path / 'skipped'
    assert run_cli(['derive', path, '--cache-dir', str(skipped)])[1] == plain
    assert not os.path.exists(skipped) or not [
        p for p in os.listdir(skipped) if p.startswith('symbolic-')]

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The text forms of ``scrpe derive``: expanded (without SymPy) and nested.

The expanded text made from the SymEngine terms is the text of the SymPy model, to the
character; the nested form, read back by an independent reader (its named matrices
parsed with SymPy and multiplied as printed), gives the compiled model's dT.
"""

import contextlib
import io
import math
import re
import subprocess
import sys

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model
from scrpe_ros.symbolic.expanded import expanded_text, NESTED_LIMIT, TermModel
from scrpe_ros.symbolic.model import derive_error_model
from scrpe_ros.symbolic.options import Selection
from scrpe_ros.symbolic.printers import PRINTERS
import sympy as sp
from test_frames import CELL
from test_printers import ODD_ROBOT, SEVEN_JOINTS


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope='module')
def robots(tmp_path_factory):
    folder = tmp_path_factory.mktemp('robots')
    paths = {'puma600': robot_path('puma600'), 'planar3': robot_path('planar3')}
    for name, text in (('odd', ODD_ROBOT), ('seven', SEVEN_JOINTS), ('cell', CELL)):
        path = folder / f'{name}.yaml'
        path.write_text(text)
        paths[name] = str(path)
    return paths


@pytest.mark.parametrize('name, order, short', [('planar3', 1, True), ('planar3', 2, False),
                                                ('puma600', 2, True), ('odd', 2, False),
                                                ('cell', 1, True)])
def test_expanded_text_without_sympy_is_the_sympy_models_text(robots, name, order, short):
    robot = load_robot(robots[name])
    show = ('A', 'iTN', 'T0N', 'dT1') + (('dT2',) if order == 2 else ()) + ('dT',)
    selection = Selection(show=show, short_trig=short)
    ours = expanded_text(TermModel(robot, order), selection)
    theirs = PRINTERS['text'](derive_error_model(robot, order, 'fast'), selection)
    assert ours == theirs


def test_cached_and_uncached_derive_print_the_same(robots, tmp_path):
    argv = ['derive', robots['odd'], '--order', '2', '--short-trig']
    code, cached, _ = run_cli(argv + ['--cache-dir', str(tmp_path)])
    assert code == 0
    code, uncached, _ = run_cli(argv + ['--no-cache'])
    assert code == 0
    assert cached == uncached
    assert 'dp_z = ' in cached


def test_expanded_derive_does_not_import_sympy(tmp_path):
    """The paper's case, cold: scrpe derive puma600 --order 2 --no-cache, no SymPy."""
    script = ('import sys\nfrom scrpe_ros.cli import main\n'
              "code = main(['derive', 'puma600', '--order', '2', '--no-cache', "
              "'--output', sys.argv[1]])\n"
              "assert code == 0 and 'sympy' not in sys.modules, sorted(sys.modules)\n")
    target = tmp_path / 'puma600.txt'
    result = subprocess.run([sys.executable, '-c', script, str(target)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'dp_z = ' in target.read_text()


# --- The nested form, read back ------------------------------------------------------

def parse_nested(text: str, locals_: dict):
    """Named matrices (4x4 SymPy) and products (lists of factors) of the nested text."""
    blocks = {}
    name = None
    for line in text.splitlines():
        match = re.match(r'^(\S+) =$', line)
        if match:
            name = match.group(1)
            blocks[name] = []
        elif line.startswith('  ') and name is not None:
            blocks[name].append(line[2:])
    matrices, products = {}, {}
    for name, lines in blocks.items():
        if lines[0].startswith('['):
            rows = [re.split(r' {3,}', line.strip()[2:-2].strip()) for line in lines]
            matrices[name] = sp.Matrix([[sp.sympify(c, locals=locals_) for c in row]
                                        for row in rows])
        elif lines[0].startswith(f'{name}['):
            M = sp.zeros(4, 4)
            M[3, 3] = 0 if name.startswith('delta') else 1
            for line in lines:
                label, expr = line.split(' = ', 1)
                r, c = (int(x) for x in re.search(r'\[(\d),(\d)\]$', label).groups())
                M[r - 1, c - 1] = sp.sympify(expr, locals=locals_)
            matrices[name] = M
        else:
            products[name] = [line.lstrip('+ ').split(' ') for line in lines]
    return matrices, products


def evaluate_nested(matrices, products, values):
    """Multiply the printed products out with numbers (inv() of a rigid transform)."""
    numbers = {}

    def matrix(factor):
        match = re.match(r'^inv\((.+)\)$', factor)
        if match:
            return np.linalg.inv(matrix(match.group(1)))
        if factor not in numbers:
            if factor in matrices:
                numbers[factor] = np.array(matrices[factor].subs(values).evalf(),
                                           dtype=float)
            else:
                numbers[factor] = sum(np.linalg.multi_dot([matrix(f) for f in term])
                                      if len(term) > 1 else matrix(term[0])
                                      for term in products[factor])
        return numbers[factor]

    return matrix


@pytest.mark.parametrize('name, order', [('puma600', 2), ('odd', 2), ('seven', 2),
                                         ('planar3', 1), ('cell', 2)])
def test_nested_form_evaluates_to_the_compiled_model(robots, name, order):
    robot = load_robot(robots[name])
    code, out, err = run_cli(['derive', robots[name], '--order', str(order), '--form',
                              'nested', '--show', 'dT1', 'dT'] + (['--short-trig']
                                                                  if name == 'puma600' else []))
    assert code == 0, err
    model = TermModel(robot, order)
    symbols = {s: sp.Symbol(s, real=True) for s in model.joint_names + model.error_names
               + list(model.length_values)}
    locals_ = dict(symbols)
    legend = ' '.join(line for line in out.splitlines() if line.startswith('#'))
    for short, definition in re.findall(r'([sc][\d_]+) = ((?:sin|cos)\([^)]*\))', legend):
        locals_[short] = sp.sympify(definition, locals=symbols)
    if name == 'puma600':
        assert {'s1', 'c23'} <= set(locals_)
    matrices, products = parse_nested(out, locals_)
    assert 'dT' in products and ('dT(2)' in products) == (order == 2)
    assert ('deltaB(1)' in matrices) == (name == 'cell')
    compiled = load_compiled_model(robot, order, use_cache=False)
    first = load_compiled_model(robot, 1, use_cache=False)
    rng = np.random.default_rng(11)
    for _ in range(2):
        q = rng.uniform(-math.pi, math.pi, robot.dof)
        errors = rng.uniform(-0.01, 0.01, len(model.error_names))
        if not model.frames:
            errors = errors.reshape(robot.dof, 5)
        values = {symbols[n]: v for n, v in model.length_values.items()}
        for i, (joint, value) in enumerate(zip(robot.joints, q)):
            values[symbols[model.joint_names[i]]] = value + (joint.theta if joint.revolute
                                                             else joint.d)
        values.update({symbols[n]: v for n, v in zip(model.error_names, errors.ravel())})
        matrix = evaluate_nested(matrices, products, values)
        _, D = compiled.pose_and_delta(q, errors)
        np.testing.assert_allclose(matrix('dT'), D, rtol=0, atol=1e-12)
        np.testing.assert_allclose(matrix('dT(1)'), first.pose_and_delta(q, errors)[1],
                                   rtol=0, atol=1e-12)


def test_nested_form_of_the_puma_is_written_out(robots):
    """Every partial product of the PUMA is printed entry by entry (readable)."""
    code, out, _ = run_cli(['derive', robots['puma600'], '--form', 'nested'])
    assert code == 0
    for name in ['0T1', '0T6', '1T6', '5T6', 'deltaA1(1)', 'deltaA6(2)']:
        assert re.search(rf'^{re.escape(name)} =\n  [\[0-9d]', out, re.M), name
    assert '0T6[1,1] = ' in out or re.search(r'^0T6 =\n  \[', out, re.M)


def chain(n: int) -> str:
    lines = [f'name: chain{n}', 'units: {length: m, angle: deg}', 'joints:']
    for i in range(n):
        alpha = (90, -90, 0)[i % 3]
        lines.append(f'  - {{type: revolute, theta: 0, d: {0.1 + 0.01 * i:.2f}, '
                     f'a: {0.2 + 0.01 * i:.2f}, alpha: {alpha}}}')
    return '\n'.join(lines) + '\n'


def test_nested_form_grows_as_n_squared(tmp_path):
    """From 6 to 12 joints the nested text grows by less than (12/6)^2."""
    sizes = {}
    for n in (6, 12):
        path = tmp_path / f'chain{n}.yaml'
        path.write_text(chain(n))
        code, out, _ = run_cli(['derive', str(path), '--form', 'nested'])
        assert code == 0
        sizes[n] = len(out)
        # Long partial products are written as products of the previous ones.
        assert max(len(line) for line in out.splitlines()) < NESTED_LIMIT
    assert sizes[12] < 4 * sizes[6]
    code, expanded, _ = run_cli(['derive', str(tmp_path / 'chain6.yaml'), '--no-cache'])
    assert len(expanded) > 5 * sizes[6]


def test_nested_latex_names_every_matrix_and_balances(robots):
    from test_printers import check_latex_balanced
    code, tex, err = run_cli(['derive', robots['cell'], '--format', 'latex', '--form',
                              'nested', '--short-trig'])
    assert code == 0, err
    check_latex_balanced(tex)
    for label in (r'\delta A_{1}^{(1)} = ', r'\delta B^{(2)} = ', r'{}^{0}T_{4} = ',
                  r'{}^{1}T_{4} = ', r'dT^{(2)} &= ', r'\left({}^{2}T_{4}\right)^{-1}',
                  r'\Delta x_{\mathrm{base}}'):
        assert label in tex, label


def test_form_is_ignored_with_a_warning_for_code(robots, tmp_path):
    code, out, err = run_cli(['derive', robots['planar3'], '--format', 'c', '--form',
                              'nested', '--no-cache'])
    assert code == 0
    assert '--form applies to --format text and latex; ignored for --format c' in err
    assert 'void scrpe_planar3_dT(' in out

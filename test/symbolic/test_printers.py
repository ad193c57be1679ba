# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The output formats of ``scrpe derive``: read back, compiled and run where possible.

Every printed expression is checked against the model it came from (parsed back with
SymPy, or compiled and evaluated against the compiled model at random joint values
and errors), and the fixed-form and LaTeX rules are checked line by line.
"""

import ctypes
import importlib.util
import math
import re
import shutil
import subprocess

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.cli import main
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model
from scrpe_ros.symbolic.model import derive_error_model, ENTRY_NAMES
from scrpe_ros.symbolic.printers import fixed_form, PRINTERS, routines, Selection
import sympy as sp

#: A robot with what the shipped planar arm lacks: offsets, a prismatic joint, a
#: nominal beta, an angle (45 deg) that brings sqrt(2) in, and millimetres.
ODD_ROBOT = """\
name: odd-3
units: {length: mm, angle: deg}
joints:
  - {name: j1, type: revolute, theta: 30, d: 120, a: 250, alpha: 45}
  - {name: j2, type: prismatic, theta: 90, d: 200, a: 40, alpha: -90, beta: 2}
  - {name: j3, type: revolute, theta: -15, d: 0, a: 80, alpha: 0}
"""

GFORTRAN = shutil.which('gfortran')
CC = shutil.which('cc') or shutil.which('gcc')
LATEX = shutil.which('pdflatex') or shutil.which('latex')


@pytest.fixture(scope='module')
def planar():
    return derive_error_model(load_robot(robot_path('planar3')), order=1)


@pytest.fixture(scope='module')
def planar2():
    return derive_error_model(load_robot(robot_path('planar3')), order=2)


@pytest.fixture(scope='module')
def odd(tmp_path_factory):
    path = tmp_path_factory.mktemp('odd') / 'odd.yaml'
    path.write_text(ODD_ROBOT)
    robot = load_robot(str(path))
    return derive_error_model(robot, order=2), load_compiled_model(robot, 2, use_cache=False)


@pytest.fixture(scope='module')
def planar_pair(planar2):
    return planar2, load_compiled_model(planar2.robot, 2, use_cache=False)


@pytest.fixture(scope='module')
def puma2():
    robot = load_robot(robot_path('puma600'))
    return derive_error_model(robot, order=2), load_compiled_model(robot, 2, use_cache=False)


def random_inputs(robot, count, seed, scale=0.02):
    """Joint values (SI, without offsets) and SI errors (N, 5) of a few mm / mrad."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(-math.pi, math.pi, robot.dof)
        errors = rng.uniform(-scale, scale, (robot.dof, 5))
        yield q, errors


def short_trig_locals(model):
    """Names of the paper's short forms, as an independent reader would define them."""
    theta = {s.name[5:]: s for s in model.joint_symbols}
    names = {s.name: s for s in model.joint_symbols + model.flat_errors}
    names.update({s.name: s for s in model.length_values})
    for digits in ('1', '2', '3', '12', '23', '13', '123'):
        angle = sum(theta[d] for d in digits)
        names['s' + digits] = sp.sin(angle)
        names['c' + digits] = sp.cos(angle)
    return names


def same(a, b) -> bool:
    return sp.expand(sp.expand_trig(sp.sympify(a) - sp.sympify(b))) == 0


# --- text ----------------------------------------------------------------------

def test_text_short_trig_reads_back_to_the_model(planar):
    out = PRINTERS['text'](planar, Selection(show=('A', 'T0N', 'dT'), short_trig=True))
    names = short_trig_locals(planar)
    legend = ' '.join(line[1:] for line in out.splitlines() if line.startswith('#  ')
                      or line.startswith('# where'))
    for name, definition in re.findall(r'([sc]\d+) = ((?:sin|cos)\([^)]*\))', legend):
        assert same(sp.sympify(definition, locals=names), names[name])
    assert 's123 = sin(theta1 + theta2 + theta3)' in legend
    found = dict(re.findall(r'^  (d[noap]_[xyz]) = (.*)$', out, re.M))
    assert sorted(found) == sorted(ENTRY_NAMES)
    for k, label in enumerate(ENTRY_NAMES):
        r, c = k % 3, k // 3
        assert same(sp.sympify(found[label], locals=names), planar.dT[r, c]), label
    # The paper's Figure 8 form, literally: dn_x in terms of s123 only.
    assert set(re.findall(r'\b[sc]\d+\b', found['dn_x'])) == {'s123'}


def test_text_matrices_are_grids_of_the_entries(planar):
    out = PRINTERS['text'](planar, Selection(show=('T0N',), short_trig=True))
    names = short_trig_locals(planar)
    rows = [line.strip()[2:-2].split('   ') for line in out.splitlines()
            if line.startswith('  [')]
    assert len(rows) == 4
    for r, row in enumerate(rows):
        cells = [cell.strip() for cell in row if cell.strip()]
        assert len(cells) == 4
        for c, cell in enumerate(cells):
            assert same(sp.sympify(cell, locals=names), planar.T0N[r, c])


def test_text_numeric_and_subs_in_file_units():
    """--numeric puts the lengths in inch; --subs theta1=90 (deg) becomes pi/2."""
    code, out = run_cli(['derive', robot_path('planar3'), '--order', '1', '--numeric',
                         '--subs', 'theta1=90', '--show', 'T0N'])
    assert code == 0
    cell = re.search(r'^  0T3\[1,4\] = (.*)$', out, re.M).group(1)
    t2, t3 = sp.symbols('theta2 theta3', real=True)
    value = sp.sympify(cell, locals={'theta2': t2, 'theta3': t3})
    assert value.free_symbols == {t2, t3}
    point = {t2: 0.3, t3: -0.7}
    assert float(value.subs(point)) == pytest.approx(
        20 * (math.cos(math.pi / 2 + 0.3) + math.cos(math.pi / 2 - 0.4)), abs=1e-12)


# --- LaTeX ---------------------------------------------------------------------

def check_latex_balanced(tex: str) -> None:
    stack = []
    for kind, name in re.findall(r'\\(begin|end)\{([a-z*]+)\}', tex):
        if kind == 'begin':
            stack.append(name)
        else:
            assert stack and stack.pop() == name
    assert not stack
    depth = 0
    for ch in re.sub(r'\\[{}]', '', tex):
        depth += {'{': 1, '}': -1}.get(ch, 0)
        assert depth >= 0
    assert depth == 0


def full_latex(model) -> str:
    return PRINTERS['latex'](model, Selection(show=('A', 'T0N', 'dT1', 'dT2', 'dT'),
                                              short_trig=True))


def test_latex_is_balanced_and_has_every_entry(planar2):
    tex = full_latex(planar2)
    check_latex_balanced(tex)
    body = [line for line in tex.splitlines() if not line.startswith('%')]
    assert sum(line == r'\begin{aligned}' for line in body) == 3 + 1 + 3
    for label in ('dn_{x}', 'dp_{z}', 'dn_{x}^{(1)}', 'dp_{z}^{(2)}'):
        assert any(line.startswith(label + ' &= ') for line in body), label
    assert r'\Delta\theta_{1}' in tex and 's_{123}' in tex


@pytest.mark.skipif(LATEX is None, reason='pdflatex (or latex) is not on PATH')
def test_latex_compiles(planar2, tmp_path):
    tex = full_latex(planar2)
    doc = tmp_path / 'model.tex'
    doc.write_text('\\documentclass{article}\n\\usepackage{amsmath}\n\\begin{document}\n'
                   + tex + '\\end{document}\n')
    result = subprocess.run([LATEX, '-interaction=nonstopmode', '-halt-on-error',
                             doc.name], cwd=tmp_path, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stdout[-2000:]


# --- FORTRAN -------------------------------------------------------------------

def check_fixed_form(source: str) -> None:
    """FORTRAN 77 fixed form: comment, or columns 1-5 blank, 6 continuation, <= 72."""
    continuations = 0
    for number, line in enumerate(source.splitlines(), start=1):
        assert len(line) <= 72, f'line {number} is {len(line)} long'
        if not line or line[0] in 'C*':
            continue
        assert line[:5].strip() == '', f'line {number}: columns 1-5 not blank'
        assert len(line) > 6, f'line {number}: empty statement'
        if line[5] == ' ':
            continuations = 0
            assert line[6] != ' ', f'line {number}: statement not in column 7'
        else:
            assert line[5] not in '0 ', f'line {number}: bad continuation mark'
            continuations += 1
            assert continuations <= 19, f'line {number}: 20th continuation line'


def test_fixed_form_wrapping():
    statement = 'X = ' + ' + '.join(f'A{i}*B{i}' for i in range(40))
    lines = fixed_form(statement)
    check_fixed_form('\n'.join(lines))
    joined = lines[0][6:] + ''.join(' ' + line[6:] for line in lines[1:])
    assert joined == statement


def test_fortran_statements_are_the_model(planar2):
    """The paper's form: DNX = ..., in the model's symbols, read back with SymPy."""
    out = PRINTERS['fortran'](planar2, Selection(show=('dT',)))
    check_fixed_form(out)
    statements = {}
    for line in out.splitlines():
        if line.startswith('C'):
            continue
        if line[5] == ' ':
            name, _, rhs = line[6:].partition(' = ')
            # Long sums are split: NAME = first part, then NAME = NAME + (more).
            statements[name] = statements[name] + ' + ' + rhs[len(name) + 3:] \
                if rhs.startswith(f'{name} + (') else rhs
        else:
            statements[name] += ' ' + line[6:]
    assert any(rhs.count('(') > 20 for rhs in statements.values())
    assert sorted(statements) == sorted(re.sub('_', '', n).upper() for n in ENTRY_NAMES)
    names = {s.name.upper(): s for s in planar2.joint_symbols + planar2.flat_errors}
    names.update({s.name.upper(): s for s in planar2.length_values})
    for k, label in enumerate(ENTRY_NAMES):
        rhs = statements[label.replace('_', '').upper()]
        rhs = re.sub(r'(\d)\.0D0', r'\1', rhs).replace('SIN', 'sin').replace('COS', 'cos')
        assert same(sp.sympify(rhs, locals=names), planar2.dT[k % 3, k // 3]), label


def test_fortran_puma_second_order_stays_fixed_form(puma2):
    model, _ = puma2
    out = PRINTERS['fortran'](model, Selection(show=('dT',), subs=model.numeric_subs()))
    check_fixed_form(out)
    assert sum(line[5] == ' ' and line[6:10] == 'DPZ ' for line in out.splitlines()
               if not line.startswith('C')) >= 1


def fortran_library(tmp_path, source: str, name: str):
    src = tmp_path / f'{name}.f'
    src.write_text(source)
    lib = tmp_path / f'lib{name}.so'
    result = subprocess.run([GFORTRAN, '-std=f95', '-Wall', '-Werror', '-shared', '-fPIC',
                             '-o', str(lib), str(src)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    return ctypes.CDLL(str(lib))


@pytest.mark.skipif(GFORTRAN is None, reason='gfortran is not on PATH')
def test_fortran_subroutine_compiles_and_matches(odd, tmp_path):
    model, compiled = odd
    out = PRINTERS['fortran'](model, Selection(show=('T0N', 'dT'), subroutine=True))
    check_fixed_form(out)
    assert 'SUBROUTINE SCRPE_ODD_3_DT(Q, E, DNX, DNY, DNZ, DOX,' in out
    lib = fortran_library(tmp_path, out, 'odd')
    n = model.robot.dof
    for q, errors in random_inputs(model.robot, 5, seed=1):
        T, D = compiled.pose_and_delta(q, errors)
        Q = (ctypes.c_double * n)(*q)
        # E(5, N) column-major is the C layout of the (N, 5) array.
        E = (ctypes.c_double * (5 * n))(*errors.ravel())
        outs = [ctypes.c_double() for _ in range(12)]
        lib.scrpe_odd_3_dt_(Q, E, *[ctypes.byref(o) for o in outs])
        got = np.array([o.value for o in outs]).reshape(4, 3).T
        np.testing.assert_allclose(got, D[:3, :], rtol=0, atol=1e-12)
        outs = [ctypes.c_double() for _ in range(12)]
        lib.scrpe_odd_3_t0n_(Q, *[ctypes.byref(o) for o in outs])
        got = np.array([o.value for o in outs]).reshape(4, 3).T
        np.testing.assert_allclose(got, T[:3, :], rtol=0, atol=1e-12)


@pytest.mark.skipif(GFORTRAN is None, reason='gfortran is not on PATH')
def test_fortran_statements_compile_in_file_units(planar2, tmp_path):
    """Bare statements with --numeric: inch and radians in, inch out."""
    out = PRINTERS['fortran'](planar2, Selection(show=('dT',),
                                                 subs=planar2.numeric_subs(0.0254)))
    inputs = [s.name.upper() for s in planar2.joint_symbols + planar2.flat_errors]
    outputs = [n.replace('_', '').upper() for n in ENTRY_NAMES]
    head = fixed_form(f'SUBROUTINE PLAIN({", ".join(inputs + outputs)})')
    head += fixed_form('IMPLICIT DOUBLE PRECISION (A-Z)')
    lib = fortran_library(tmp_path, '\n'.join(head) + '\n' + out + '      END\n', 'plain')
    compiled = load_compiled_model(planar2.robot, 2, use_cache=False)
    scale = np.ones((3, 5))
    scale[:, 1:3] = 0.0254
    for q, errors in random_inputs(planar2.robot, 3, seed=2):
        _, D = compiled.pose_and_delta(q, errors)
        args = [ctypes.c_double(v) for v in list(q) + list((errors / scale).ravel())]
        outs = [ctypes.c_double() for _ in range(12)]
        lib.plain_(*[ctypes.byref(a) for a in args + outs])
        got = np.array([o.value for o in outs]).reshape(4, 3).T
        expected = D[:3, :].copy()
        expected[:, 3] /= 0.0254
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-11)


# --- C -------------------------------------------------------------------------

def c_library(tmp_path, source: str, name: str):
    src = tmp_path / f'{name}.c'
    src.write_text(source)
    lib = tmp_path / f'lib{name}.so'
    # Stricter than cc -c -Wall: no warning at all, in strict C99.
    result = subprocess.run([CC, '-std=c99', '-pedantic', '-Wall', '-Wextra', '-O0',
                             '-shared', '-fPIC', '-o', str(lib), str(src), '-lm'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stderr == '', result.stderr
    return ctypes.CDLL(str(lib))


def call_c(function, q, errors=None):
    n = len(q)
    out = (ctypes.c_double * 12)()
    args = [(ctypes.c_double * n)(*q)]
    if errors is not None:
        args.append((ctypes.c_double * (5 * n))(*np.ravel(errors)))
    function(*args, out)
    return np.array(out[:]).reshape(3, 4)


@pytest.mark.skipif(CC is None, reason='no C compiler on PATH')
@pytest.mark.parametrize('which', ['planar_pair', 'odd', 'puma2'])
def test_c_function_compiles_and_matches(which, request, tmp_path):
    model, compiled = request.getfixturevalue(which)
    source = PRINTERS['c'](model, Selection(show=('T0N', 'dT1', 'dT')))
    assert 'malloc' not in source
    ident = re.sub(r'\W', '_', model.robot.name)
    n = model.robot.dof
    assert (f'void scrpe_{ident}_dT(const double q[{n}], const double e[{5 * n}], '
            'double dT[12])') in source
    lib = c_library(tmp_path, source, ident)
    first = load_compiled_model(model.robot, 1, use_cache=False)
    for q, errors in random_inputs(model.robot, 5, seed=3):
        T, D = compiled.pose_and_delta(q, errors)
        np.testing.assert_allclose(call_c(getattr(lib, f'scrpe_{ident}_dT'), q, errors),
                                   D[:3, :], rtol=0, atol=1e-12)
        np.testing.assert_allclose(call_c(getattr(lib, f'scrpe_{ident}_T0N'), q),
                                   T[:3, :], rtol=0, atol=1e-12)
        np.testing.assert_allclose(call_c(getattr(lib, f'scrpe_{ident}_dT1'), q, errors),
                                   first.pose_and_delta(q, errors)[1][:3, :],
                                   rtol=0, atol=1e-12)


# --- Python --------------------------------------------------------------------

def import_generated(path, name):
    spec = importlib.util.spec_from_file_location(name, str(path))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_python_module_matches(odd, tmp_path):
    model, compiled = odd
    source = PRINTERS['python'](model, Selection(show=('T0N', 'dT2', 'dT')))
    assert not re.search(r'^\s*(import|from) (?!math\b)', source, re.M)
    path = tmp_path / 'odd_model.py'
    path.write_text(source)
    module = import_generated(path, 'odd_model')
    first = load_compiled_model(model.robot, 1, use_cache=False)
    for q, errors in random_inputs(model.robot, 5, seed=4):
        T, D = compiled.pose_and_delta(q, errors)
        D1 = first.pose_and_delta(q, errors)[1]
        got = np.array(module.dT(list(q), list(errors.ravel()))).reshape(3, 4)
        np.testing.assert_allclose(got, D[:3, :], rtol=0, atol=1e-12)
        got = np.array(module.dT2(list(q), list(errors.ravel()))).reshape(3, 4)
        np.testing.assert_allclose(got, (D - D1)[:3, :], rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(module.T0N(q)).reshape(3, 4), T[:3, :],
                                   rtol=0, atol=1e-12)


def test_python_from_cli_with_subs_in_file_units(tmp_path, write_yaml):
    """--subs a2=10 (inch) in SI code equals the model of a robot with a2 = 10 inch."""
    path = tmp_path / 'planar_model.py'
    code, _ = run_cli(['derive', robot_path('planar3'), '--order', '1', '--format',
                       'python', '--subs', 'a2=10', '--output', str(path)])
    assert code == 0
    module = import_generated(path, 'planar_model')
    text = open(robot_path('planar3')).read()
    changed = text.replace('a: 20', 'a: 10', 2).replace('a: 10', 'a: 20', 1)
    robot = load_robot(write_yaml(changed))
    assert [j.a for j in robot.joints] == pytest.approx([0.508, 0.254, 0.508])
    compiled = load_compiled_model(robot, 1, use_cache=False)
    for q, errors in random_inputs(robot, 3, seed=5):
        _, D = compiled.pose_and_delta(q, errors)
        got = np.array(module.dT(list(q), list(errors.ravel()))).reshape(3, 4)
        np.testing.assert_allclose(got, D[:3, :], rtol=0, atol=1e-12)


# --- JSON ----------------------------------------------------------------------

def eval_tree(tree, values):
    """Evaluate a tree of the documented form (an independent reader)."""
    kind, args = tree[0], tree[1:]
    if kind == 's':
        return values[args[0]]
    if kind == 'n':
        return args[0]
    if kind == '+':
        return sum(eval_tree(a, values) for a in args)
    if kind == '*':
        return math.prod(eval_tree(a, values) for a in args)
    if kind == '^':
        return eval_tree(args[0], values) ** args[1]
    return getattr(math, kind)(eval_tree(args[0], values))


def test_json_trees_and_strings_agree_with_the_model(planar):
    import json
    doc = json.loads(PRINTERS['json'](planar, Selection(show=('T0N', 'dT'))))
    assert set(doc['matrices']) == set(doc['trees']) == {'0T3', 'dT'}
    symbols = planar.joint_symbols + planar.flat_errors + tuple(planar.length_values)
    rng = np.random.default_rng(6)
    values = {s.name: float(v) for s, v in zip(symbols, rng.uniform(-1, 1, len(symbols)))}
    point = {s: values[s.name] for s in symbols}
    names = {s.name: s for s in symbols}
    for key, M in (('0T3', planar.T0N), ('dT', planar.dT)):
        for r in range(4):
            for c in range(4):
                expected = float(M[r, c].subs(point))
                assert eval_tree(doc['trees'][key][r][c], values) == pytest.approx(
                    expected, abs=1e-12)
                parsed = sp.sympify(doc['matrices'][key][r][c], locals=names)
                assert float(parsed.subs(point)) == pytest.approx(expected, abs=1e-12)


# --- What the backends refuse -----------------------------------------------------

def run_cli(argv):
    import contextlib
    import io
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue() + err.getvalue()


def test_code_formats_refuse_what_they_cannot_print(planar):
    refusal = "code output prints T0N, dT1, dT2, dT; it cannot print 'A'"
    with pytest.raises(ValueError) as info:
        routines(planar, Selection(show=('A',)), numeric_si=True)
    assert str(info.value) == refusal
    code, out = run_cli(['derive', robot_path('planar3'), '--order', '1', '--format', 'c',
                         '--show', 'A'])
    assert (code, out) == (2, f'scrpe derive: error: {refusal}\n')
    code, out = run_cli(['derive', robot_path('planar3'), '--order', '1', '--show', 'dT2'])
    assert (code, out) == (2, 'scrpe derive: error: dT2 needs a second-order model '
                              '(--order 2)\n')


# --- The program form: code printed from the compiled model's own program ----------

SEVEN_JOINTS = """\
name: seven-arm
units: {length: mm, angle: deg}
joints:
  - {type: revolute, theta: 10, d: 340, a: 20, alpha: -90}
  - {type: revolute, theta: 0, d: 0, a: 0, alpha: 90}
  - {type: revolute, theta: -5, d: 400, a: 0, alpha: 90}
  - {type: prismatic, theta: 0, d: 50, a: 10, alpha: -90}
  - {type: revolute, theta: 0, d: 400, a: 0, alpha: -90, beta: 1}
  - {type: revolute, theta: 0, d: 0, a: 30, alpha: 90}
  - {type: revolute, theta: 0, d: 126, a: 0, alpha: 0}
"""


@pytest.fixture(scope='module')
def seven(tmp_path_factory):
    path = tmp_path_factory.mktemp('seven') / 'seven.yaml'
    path.write_text(SEVEN_JOINTS)
    robot = load_robot(str(path))
    return str(path), robot, load_compiled_model(robot, 2, use_cache=False)


def test_code_is_the_compiled_models_program(seven):
    """T0N and dT print the compiled model's own tape: every temporary is on it."""
    _, robot, compiled = seven
    source = PRINTERS['python'](compiled, Selection(show=('T0N', 'dT')))
    assigned = re.findall(r'^    x\d+ = ', source, re.M)
    tape_temps = len(compiled.tape['temps'])
    # Each function keeps the temporaries its outputs need; together all of the tape.
    assert tape_temps <= len(assigned) <= 2 * tape_temps


@pytest.mark.skipif(CC is None, reason='no C compiler on PATH')
def test_c_from_the_cli_gives_the_nodes_numbers(seven, tmp_path):
    """The C code of a 7-joint arm from scrpe derive: dT, dT1, dT2 are the compiled model."""
    path, robot, compiled = seven
    target = tmp_path / 'seven.c'
    code, out = run_cli(['derive', path, '--order', '2', '--format', 'c', '--no-cache',
                         '--show', 'T0N', 'dT1', 'dT2', 'dT', '--output', str(target)])
    assert code == 0, out
    lib = c_library(tmp_path, target.read_text(), 'seven')
    first = load_compiled_model(robot, 1, use_cache=False)
    for q, errors in random_inputs(robot, 5, seed=7, scale=0.01):
        result = compiled.evaluate(q, errors)
        D1 = first.pose_and_delta(q, errors)[1]
        np.testing.assert_allclose(call_c(lib.scrpe_seven_arm_dT, q, errors),
                                   result.dT[:3, :], rtol=0, atol=1e-12)
        np.testing.assert_allclose(call_c(lib.scrpe_seven_arm_T0N, q),
                                   result.nominal[:3, :], rtol=0, atol=1e-12)
        np.testing.assert_allclose(call_c(lib.scrpe_seven_arm_dT1, q, errors),
                                   D1[:3, :], rtol=0, atol=1e-12)
        np.testing.assert_allclose(call_c(lib.scrpe_seven_arm_dT2, q, errors),
                                   (result.dT - D1)[:3, :], rtol=0, atol=1e-12)


@pytest.mark.skipif(GFORTRAN is None, reason='gfortran is not on PATH')
def test_fortran_subroutine_of_seven_joints_compiles_and_matches(seven, tmp_path):
    _, robot, compiled = seven
    out = PRINTERS['fortran'](compiled, Selection(show=('dT',), subroutine=True))
    check_fixed_form(out)
    lib = fortran_library(tmp_path, out, 'seven')
    for q, errors in random_inputs(robot, 5, seed=8, scale=0.01):
        _, D = compiled.pose_and_delta(q, errors)
        outs = [ctypes.c_double() for _ in range(12)]
        lib.scrpe_seven_arm_dt_((ctypes.c_double * 7)(*q),
                                (ctypes.c_double * 35)(*errors.ravel()),
                                *[ctypes.byref(o) for o in outs])
        got = np.array([o.value for o in outs]).reshape(4, 3).T
        np.testing.assert_allclose(got, D[:3, :], rtol=0, atol=1e-12)


def test_subs_fix_joints_and_errors_in_the_program(seven, tmp_path):
    """--subs theta1=40 Dd2=0.5 (deg, mm) a1=25 (mm): the code ignores q[0] and e[6]."""
    path, robot, _ = seven
    target = tmp_path / 'seven_subs.py'
    code, out = run_cli(['derive', path, '--format', 'python', '--no-cache', '--subs',
                         'theta1=40', 'Dd2=0.5', 'a1=25', '--output', str(target)])
    assert code == 0, out
    module = import_generated(target, 'seven_subs')
    text = SEVEN_JOINTS.replace('a: 20, alpha: -90', 'a: 25, alpha: -90')
    changed = tmp_path / 'changed.yaml'
    changed.write_text(text)
    compiled = load_compiled_model(load_robot(str(changed)), 2, use_cache=False)
    for q, errors in random_inputs(robot, 3, seed=9, scale=0.01):
        fixed_q, fixed_e = q.copy(), errors.copy()
        fixed_q[0] = math.radians(40) - math.radians(10)
        fixed_e[1, 1] = 0.5e-3
        _, D = compiled.pose_and_delta(fixed_q, fixed_e)
        got = np.array(module.dT(list(q), list(errors.ravel()))).reshape(3, 4)
        np.testing.assert_allclose(got, D[:3, :], rtol=0, atol=1e-12)


def test_json_program_evaluates_to_the_compiled_model(odd):
    import json
    model, compiled = odd
    doc = json.loads(PRINTERS['json'](model, Selection(show=('T0N', 'dT'))))
    program = doc['program']
    assert sorted(program) == ['T0N', 'dT']
    for q, errors in random_inputs(model.robot, 3, seed=10):
        T, D = compiled.pose_and_delta(q, errors)
        for item, expected in (('T0N', T), ('dT', D)):
            values = {name: q[i] + offset for name, i, offset in program[item]['joints']}
            values.update({name: errors.ravel()[k] for name, k in program[item]['errors']})
            for name, tree in program[item]['temps']:
                values[name] = eval_tree(tree, values)
            labels = list(program[item]['outputs'])
            got = [eval_tree(program[item]['outputs'][label], values) for label in labels]
            np.testing.assert_allclose(np.array(got).reshape(3, 4), expected[:3, :],
                                       rtol=0, atol=1e-12)

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The symbolic engine against the paper's example and the exact perturbed kinematics."""

from conftest import build_model_from_expressions, errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.evaluation.compiled import evaluate_exact
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot, parse_robot
from scrpe_ros.symbolic.model import derive_error_model, differential_transforms, exact_angle
import sympy as sp

S = sp.Symbol


def planar_symbols():
    th = [S(f'theta{i}', real=True) for i in (1, 2, 3)]
    a = [S(f'a{i}', real=True) for i in (1, 2, 3)]
    return th, a


@pytest.fixture(scope='module')
def planar_model():
    return derive_error_model(load_robot(robot_path('planar3')), order=2)


def test_figure_7_nominal_pose(planar_model):
    (t1, t2, t3), (a1, a2, a3) = planar_symbols()
    t123 = t1 + t2 + t3
    expected = sp.Matrix([
        [sp.cos(t123), -sp.sin(t123), 0,
         a1 * sp.cos(t1) + a2 * sp.cos(t1 + t2) + a3 * sp.cos(t123)],
        [sp.sin(t123), sp.cos(t123), 0,
         a1 * sp.sin(t1) + a2 * sp.sin(t1 + t2) + a3 * sp.sin(t123)],
        [0, 0, 1, 0], [0, 0, 0, 1]])
    assert (planar_model.T0N - expected).applyfunc(sp.expand) == sp.zeros(4)


def test_figures_8_and_9_first_order_terms(planar_model):
    """Linear terms of dT with Dalpha = Dd = 0 equal the paper's Figures 8 and 9."""
    (t1, t2, t3), (a1, a2, a3) = planar_symbols()
    errs = planar_model.error_symbols
    dth = [row[0] for row in errs]
    da = [row[2] for row in errs]
    db = [row[4] for row in errs]
    zero = {row[k]: 0 for row in errs for k in (1, 3)}
    s, c = sp.sin, sp.cos
    s123, c123 = s(t1 + t2 + t3), c(t1 + t2 + t3)
    sum_th = dth[0] + dth[1] + dth[2]
    paper = {
        'dn_x': -sum_th * s123, 'dn_y': sum_th * c123,
        'dn_z': -db[0] * c(t2 + t3) - db[1] * c(t3) - db[2],
        'do_x': -sum_th * c123, 'do_y': -sum_th * s123,
        'do_z': db[0] * s(t2 + t3) + db[1] * s(t3),
        'da_x': db[0] * c(t1) + db[1] * c(t1 + t2) + db[2] * c123,
        'da_y': db[0] * s(t1) + db[1] * s(t1 + t2) + db[2] * s123,
        'da_z': sp.Integer(0),
        'dp_x': (-a3 * sum_th * s123 + da[2] * c123 - a2 * (dth[1] + dth[0]) * s(t1 + t2)
                 + da[1] * c(t1 + t2) - a1 * dth[0] * s(t1) + c(t1) * da[0]),
        'dp_y': (da[2] * s123 + a3 * sum_th * c123 + da[1] * s(t1 + t2)
                 + a2 * (dth[1] + dth[0]) * c(t1 + t2) + da[0] * s(t1) + a1 * c(t1) * dth[0]),
        'dp_z': -a3 * (db[0] * c(t2 + t3) + db[1] * c(t3)) - db[0] * a2 * c(t2),
    }
    names = [f'{col}_{row}' for col in ('dn', 'do', 'da', 'dp') for row in 'xyz']
    for k, name in enumerate(names):
        ours = planar_model.dT1[k % 3, k // 3].subs(zero)
        assert sp.simplify(ours - paper[name]) == 0, name
    # The second-order model adds only quadratic terms to these.
    eps = S('eps')
    scaled = {sym: eps * sym for row in errs for sym in row}
    quad = planar_model.dT2.subs(scaled).applyfunc(lambda e: sp.expand(e / eps**2))
    assert not any(q.has(eps) for q in quad)


def test_concise_form_is_the_papers(planar_model):
    """The default simplification leaves the compound angles as the paper prints them."""
    (t1, t2, t3), _ = planar_symbols()
    dn_x = planar_model.dT1[0, 0]
    assert dn_x.atoms(sp.sin) == {sp.sin(t1 + t2 + t3)}
    assert planar_model.A[0][0, 0] == sp.cos(t1)


def test_figures_numerically():
    """Figures 7-9 at theta = (40, 20, -70) deg, a = 20 in, against exact kinematics."""
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    q = robot.joints_to_si([40, 20, -70])
    model = build_model_from_expressions(derive_error_model(robot, order=1))
    result = model.evaluate(q, errors)
    t = np.radians([40, 60, -10])
    a = 20 * 0.0254
    assert result.nominal[:2, 3] == pytest.approx(
        [a * np.cos(t).sum(), a * np.sin(t).sum()], abs=1e-12)
    # Figure 9 dp_x by hand, section-4 errors.
    dth, da = np.radians(0.1), 0.0625 * 0.0254
    dp_x = (-a * (3 * dth) * np.sin(t[2]) + da * np.cos(t[2]) - a * 2 * dth * np.sin(t[1])
            + da * np.cos(t[1]) - a * dth * np.sin(t[0]) + da * np.cos(t[0]))
    assert result.dT[0, 3] == pytest.approx(dp_x, rel=1e-12)
    exact = evaluate_exact(robot, q, errors)
    # First order misses the quadratic terms (~a * Dtheta^2, about 1e-5 m here);
    # the second-order model leaves only the cubic ones.
    assert 1e-6 < np.abs(result.dT - exact.dT).max() < 1e-4
    second = build_model_from_expressions(derive_error_model(robot, order=2)).evaluate(q, errors)
    assert np.abs(second.dT - exact.dT).max() < 1e-7


def _ring_robot(text):
    import yaml
    return parse_robot('test', yaml.safe_load(text))


SEVEN = """
name: seven
units: {length: mm, angle: deg}
joints:
  - {type: revolute, theta: 0, d: 340, a: 0, alpha: -90}
  - {type: revolute, theta: 0, d: 0, a: 0, alpha: 90}
  - {type: revolute, theta: 0, d: 400, a: 0, alpha: 90}
  - {type: revolute, theta: 0, d: 0, a: 0, alpha: -90}
  - {type: revolute, theta: 0, d: 400, a: 0, alpha: -90}
  - {type: revolute, theta: 0, d: 0, a: 0, alpha: 90}
  - {type: revolute, theta: 0, d: 126, a: 0, alpha: 0}
"""
BETA = """
name: beta
joints:
  - {type: revolute, theta: 0.3, d: 0.2, a: 0.1, alpha: 0.0}
  - {type: revolute, theta: 0, d: 0, a: 0.5, alpha: 0, beta: 0.02}
  - {type: prismatic, theta: 0.5236, d: 0.1, a: 0.05, alpha: 1.5708, beta: 0.1}
  - {type: revolute, theta: 0, d: 0.05, a: 0.1, alpha: -0.7, beta: -0.3}
"""


@pytest.mark.parametrize('name', ['planar3', 'stanford', 'puma600', 'seven', 'beta'])
def test_residual_scaling_against_exact_kinematics(name):
    """First-order residual falls 100x per decade of eps, second-order 1000x."""
    robot = (_ring_robot(SEVEN) if name == 'seven' else
             _ring_robot(BETA) if name == 'beta' else load_robot(robot_path(name)))
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.5, 1.5, size=(5, robot.dof))
    errors = rng.uniform(-1, 1, size=(robot.dof, 5)) * np.array([1, .1, .1, 1, 1])
    for order, ratio in ((1, 100), (2, 1000)):
        model = build_model_from_expressions(derive_error_model(robot, order))
        residuals = []
        for eps in (1e-2, 1e-3, 1e-4):
            nominal, delta = model.pose_and_delta(q, eps * errors)
            actual = exact_pose(robot, q, eps * errors)
            assert np.abs(nominal - exact_pose(robot, q)).max() < 1e-12
            residuals.append(np.abs(nominal + delta - actual).max())
        for big, small in zip(residuals, residuals[1:]):
            assert big / small == pytest.approx(ratio, rel=0.2), (order, residuals)


def test_prismatic_and_beta_robots_have_symbolic_variables():
    robot = _ring_robot(BETA)
    model = derive_error_model(robot, 2)
    names = [s.name for s in model.joint_symbols]
    assert names == ['theta1', 'theta2', 'd3', 'theta4']
    assert {s.name for s in model.length_values} == {'a1', 'd1', 'a2', 'a3', 'a4', 'd4'}


def test_exact_angles_for_multiples_of_15_degrees():
    assert exact_angle(np.pi / 2) == sp.pi / 2
    assert exact_angle(np.radians(-15)) == -sp.pi / 12
    assert sp.sin(exact_angle(np.pi / 2)) == 1
    assert isinstance(exact_angle(0.3), sp.Float)


def test_differential_transform_matches_eq_11_and_12():
    """deltaA(1), deltaA(2) at nominal beta = 0 are the paper's Eqs. 11 and 12."""
    a, al = S('a'), S('alpha')
    th, d, da, dal, db = S('Dth'), S('Dd'), S('Da'), S('Dal'), S('Db')
    first, second = differential_transforms(a, al, 0, (th, d, da, dal, db))
    ca, sa = sp.cos(al), sp.sin(al)
    eq11 = sp.Matrix([
        [0, -th * ca, th * sa + db, da],
        [th * ca, 0, -dal, th * a * ca + d * sa],
        [-th * sa - db, dal, 0, -th * a * sa + d * ca],
        [0, 0, 0, 0]])
    eq12 = sp.Matrix([
        [-(th**2 + db**2) / 2 - th * db * sa, th * dal * sa, th * dal * ca, -a * th**2 / 2],
        [dal * db, -(dal**2 + th**2 * ca**2) / 2, th * db * ca + th**2 * sa * ca / 2,
         da * th * ca],
        [0, th**2 * sa * ca / 2, -(dal**2 + db**2) / 2 - th * db * sa - th**2 * sa**2 / 2,
         -da * th * sa],
        [0, 0, 0, 0]])
    assert (first - eq11).applyfunc(sp.simplify) == sp.zeros(4)
    assert (second - eq12).applyfunc(sp.simplify) == sp.zeros(4)


def test_second_order_link_term_is_a_twist_plus_half_the_square():
    """deltaA(2) - deltaA(1)^2 / 2 is a differential motion (what derive_motion_outputs uses)."""
    import symengine as se
    from scrpe_ros.symbolic.motion import link_twists
    errs = sp.symbols('e0:5')
    first, second = differential_transforms(sp.Float(0.3), sp.Float(0.7), sp.Float(-0.2),
                                            errs)
    rest = (second - first * first / 2).applyfunc(sp.expand)
    X1, X2 = link_twists(sp.Float(0.3), sp.Float(0.7), sp.Float(-0.2), errs)
    values = dict(zip(errs, np.random.default_rng(1).uniform(-1, 1, 5)))
    numeric = np.array(rest.subs(values), dtype=float)
    assert np.abs(numeric[:3, :3] + numeric[:3, :3].T).max() < 1e-15
    assert np.abs(numeric[3]).max() == 0
    assert np.abs(numeric[:3, :3]).max() > 1e-3
    number = {se.Symbol(k.name): v for k, v in values.items()}
    assert float(se.sympify(X2[0]).xreplace(number)) == pytest.approx(
        float(rest[2, 1].subs(values)), abs=1e-14)
    assert float(se.sympify(X1[3]).xreplace(number)) == pytest.approx(
        float(first[0, 3].subs(values)), abs=1e-14)

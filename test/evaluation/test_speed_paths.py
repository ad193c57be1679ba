# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The fast paths compute the same model as the plain ones.

The compiled model the pipeline uses (:func:`scrpe_ros.evaluation.compiled.build_compiled_model`,
SymEngine products of the same per-link terms) against the model compiled from the
SymPy derivation and the exact kinematics; the float and array finishing against
each other and against
:func:`scrpe_ros.evaluation.compiled.finish`; the SymEngine 'fast' simplification against the
unsimplified model; the tape printer's renaming and the error-stage reuse.
"""

from conftest import build_model_from_expressions, robot_path
import numpy as np
import pytest
from scrpe_ros.evaluation.compiled import finish
from scrpe_ros.evaluation.pose_record import finish_components
from scrpe_ros.evaluation.tape import compile_functions, python_source
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot, parse_robot
from scrpe_ros.model.rotations import ARRAYS
from scrpe_ros.symbolic.build import build_compiled_model
from scrpe_ros.symbolic.model import derive_error_model
from scrpe_ros.symbolic.trig import concise_entries
import sympy as sp
from test_model import BETA
import yaml

#: Prismatic joint, non-zero nominal beta, angles that are no multiple of 15 deg.
ODD = yaml.safe_load(BETA)


def robot(name):
    return parse_robot('odd', ODD) if name == 'odd' else load_robot(robot_path(name))


def sample(r, count, seed=3, scale=1e-3):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, size=(count, r.dof))
    errors = rng.uniform(-1, 1, size=(r.dof, 5)) * scale
    return q, errors


@pytest.mark.parametrize('name, order', [('planar3', 2), ('stanford', 1), ('odd', 2),
                                         ('odd', 1)])
def test_derived_model_equals_the_sympy_compiled_model(name, order):
    r = robot(name)
    q, errors = sample(r, 20)
    fast = build_compiled_model(r, order).pose_and_delta(q, errors)
    plain = build_model_from_expressions(derive_error_model(
        r, order, 'none')).pose_and_delta(q, errors)
    assert np.abs(fast[0] - plain[0]).max() < 1e-14
    # dT ~ 1e-3: agreement to rounding, far below the size of any one term.
    assert np.abs(fast[1] - plain[1]).max() < 1e-16 + 1e-12 * np.abs(plain[1]).max()


@pytest.mark.parametrize('name', ['puma600', 'minimover5', 'elbow', 'odd'])
def test_derived_model_residual_scaling(name):
    """Against exact kinematics: residual falls 100x (order 1), 1000x (order 2)."""
    r = robot(name)
    q, errors = sample(r, 5, scale=1.0)
    for order, ratio in ((1, 100), (2, 1000)):
        model = build_compiled_model(r, order)
        residuals = []
        for eps in (1e-2, 1e-3, 1e-4):
            T, dT = model.pose_and_delta(q, eps * errors)
            assert np.abs(T - exact_pose(r, q)).max() < 1e-12
            residuals.append(np.abs(T + dT - exact_pose(r, q, eps * errors)).max())
        for big, small in zip(residuals, residuals[1:]):
            assert big / small == pytest.approx(ratio, rel=0.2), (order, residuals)


def test_single_and_batch_evaluation_agree():
    r = robot('puma600')
    q, errors = sample(r, 50)
    model = build_compiled_model(r, 2)
    batch = model.evaluate(q, errors)
    for k in (0, 17, 49):
        one = model.evaluate(q[k], errors)
        for field in ('nominal', 'dT', 'corrected', 'rotation_vector'):
            assert np.abs(getattr(one, field) - getattr(batch, field)[k]).max() < 1e-12
        assert one.position_error == pytest.approx(batch.position_error[k], abs=1e-15)
        assert one.orientation_error == pytest.approx(batch.orientation_error[k],
                                                      abs=1e-15)


def test_component_finish_equals_the_matrix_finish():
    """finish_components (floats and arrays) == finish (NumPy 3x3 matrices)."""
    r = robot('stanford')
    q, errors = sample(r, 30, scale=1e-2)
    model = build_compiled_model(r, 2)
    T, dT = model.pose_and_delta(q, errors)
    reference = finish(T, T + dT)
    ours = model.evaluate(q, errors)
    assert np.abs(ours.corrected - reference.corrected).max() < 1e-12
    assert np.abs(ours.rotation_vector - reference.rotation_vector).max() < 1e-12
    assert np.abs(ours.position_error - reference.position_error).max() < 1e-15
    flat_T = [T[:, i // 4, i % 4] for i in range(12)]
    flat_D = [dT[:, i // 4, i % 4] for i in range(12)]
    corrected, rotvec, _, angle = finish_components(flat_T, flat_D, ARRAYS)
    assert np.abs(np.array(rotvec).T - reference.rotation_vector).max() < 1e-12
    assert np.abs(angle - reference.orientation_error).max() < 1e-12
    # The corrected rotation is orthonormal.
    R = ours.corrected[:, :3, :3]
    assert np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max() < 1e-14


def test_error_stage_follows_changing_errors():
    r = robot('planar3')
    q, errors = sample(r, 1)
    model = build_compiled_model(r, 2)
    results = [model.evaluate(q[0], e).dT for e in (errors, 2 * errors, errors, None)]
    fresh = [build_compiled_model(r, 2).evaluate(q[0], e).dT
             for e in (errors, 2 * errors, errors, None)]
    for ours, theirs in zip(results, fresh):
        assert np.abs(ours - theirs).max() == 0.0
    assert np.abs(results[1] - results[0]).max() > 1e-5
    assert np.abs(results[3]).max() == 0.0


def test_renamed_tape_computes_the_same_outputs():
    """The model prints with reused names; the plain printer gives the same."""
    r = robot('puma600')
    model = build_compiled_model(r, 2)
    tape = model.tape
    q, errors = sample(r, 1)
    names = [f'theta{i}' for i in range(1, 7)]
    prologue = [f'{n} = q[{i}] + {j.theta!r}' for i, (n, j) in enumerate(zip(names,
                                                                             r.joints))]
    plain = compile_functions({'f': python_source(tape, 'f', prologue + [
        f'{name} = e[{k}]' for k, name in enumerate(model.error_names)])})['f']
    T, dT = model.pose_and_delta(q[0], errors)
    theirs = plain(q[0].tolist(), r.error_vector(errors).tolist())
    ours = np.concatenate([T[:3].ravel(), dT[:3].ravel()])
    assert np.abs(ours - np.array(theirs)).max() < 1e-15


@pytest.mark.parametrize('name, order', [('planar3', 2), ('odd', 2), ('stanford', 1)])
def test_fast_simplification_is_the_same_model(name, order):
    r = robot(name)
    fast = derive_error_model(r, order, 'fast')
    plain = derive_error_model(r, order, 'none')
    # Same symbols (with their assumptions) as the model declares.
    declared = set(fast.joint_symbols) | set(fast.flat_errors) | set(fast.length_values)
    for model in (fast, plain):
        assert (model.dT.free_symbols | model.T0N.free_symbols) <= declared
    symbols = sorted(declared, key=str)
    values = np.random.default_rng(2).uniform(-1, 1, len(symbols))
    for a, b in ((fast.dT, plain.dT), (fast.T0N, plain.T0N)):
        fa = sp.lambdify(symbols, a, 'numpy')(*values)
        fb = sp.lambdify(symbols, b, 'numpy')(*values)
        assert np.abs(np.array(fa, dtype=float) - np.array(fb, dtype=float)).max() < 1e-12


def test_compound_angle_combination():
    """c1 c2 - s1 s2 -> cos(t1 + t2); s1 c2 - c1 s2 -> sin(t1 - t2); c^2 + s^2 -> 1."""
    import symengine as se
    t1, t2 = sp.symbols('theta1 theta2', real=True)
    c1, s1, c2, s2 = (se.Symbol(n) for n in ('_c0', '_s0', '_c1', '_s1'))
    x = sp.Symbol('x')
    out = concise_entries([c1 * c2 - s1 * s2, s1 * c2 - c1 * s2,
                           3 * c1 ** 2 + 3 * s1 ** 2, se.Symbol('x') * (c1 * s2 + s1 * c2)],
                          (t1, t2), (), (t1, t2))
    assert out == [sp.cos(t1 + t2), sp.sin(t1 - t2), 3, x * sp.sin(t1 + t2)]

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
20- and 30-joint chains (test/data/hyper20.yaml, coil30.yaml) against exact kinematics.

The compiled model, its Jacobians, the code formats and the nested form at sizes the
expanded text cannot reach; every number is checked against the exact perturbed
forward kinematics (scrpe_ros.model.kinematics.exact_pose) or central differences of it.
"""

import ctypes
import os
import re
import shutil
import subprocess

from conftest import ROOT
import numpy as np
import pytest
import scrpe_ros
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model_loading import load_error_jacobian, load_joint_jacobian
from scrpe_ros.symbolic.expanded import nested_text, TermModel
from scrpe_ros.symbolic.options import Selection
from scrpe_ros.symbolic.printers import PRINTERS

DATA = os.path.join(ROOT, 'test', 'data')
CHAINS = ['hyper20', 'coil30']
CC = shutil.which('cc') or shutil.which('gcc')


def chain(name):
    return scrpe_ros.load_robot(os.path.join(DATA, name + '.yaml'))


@pytest.fixture(scope='module')
def models(tmp_path_factory):
    """Both orders of both chains through the public API and one cache."""
    cache_dir = str(tmp_path_factory.mktemp('cache'))
    return {(name, order): scrpe_ros.load_model(chain(name), order, cache_dir=cache_dir)
            for name in CHAINS for order in (1, 2)}


def inputs(robot, count, seed):
    """Joint values (rad) and an error direction (rad, m: up to 1 rad, 0.1 m)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, robot.dof))
    errors = rng.uniform(-1, 1, (robot.dof, 5)) * np.array([1, .1, .1, 1, 1])
    return q, errors


@pytest.mark.parametrize('name', CHAINS)
def test_files_are_the_chains_they_say(name):
    robot = chain(name)
    assert robot.dof == int(name[-2:]) and all(j.revolute for j in robot.joints)
    twists = np.degrees([j.alpha for j in robot.joints])
    if name.startswith('hyper'):
        assert list(twists) == [90, -90] * (robot.dof // 2)
    else:
        assert np.allclose(twists, 900 / robot.dof)
    assert np.allclose([j.a for j in robot.joints], 1 / robot.dof)


@pytest.mark.parametrize('name', CHAINS)
def test_zero_errors_give_the_exact_pose_and_no_change(models, name):
    robot = chain(name)
    q, _ = inputs(robot, 20, seed=1)
    for order in (1, 2):
        T, dT = models[name, order].pose_and_delta(q, np.zeros((robot.dof, 5)))
        assert T.shape == dT.shape == (20, 4, 4)
        assert np.abs(T - exact_pose(robot, q)).max() < 1e-12
        assert np.abs(dT).max() == 0


@pytest.mark.parametrize('name', CHAINS)
def test_residual_falls_as_eps_squared_and_cubed(models, name):
    """First order: the residual against the exact pose falls 100x per decade; second 1000x."""
    robot = chain(name)
    q, errors = inputs(robot, 10, seed=2)
    for order, ratio in ((1, 100), (2, 1000)):
        residuals = []
        for eps in (1e-3, 1e-4, 1e-5):
            T, dT = models[name, order].pose_and_delta(q, eps * errors)
            residuals.append(np.abs(T + dT - exact_pose(robot, q, eps * errors)).max())
        for big, small in zip(residuals, residuals[1:]):
            assert big / small == pytest.approx(ratio, rel=0.2), (order, residuals)
    # One configuration gives the 4 x 4 pose and change of that row of the batch.
    T, dT = models[name, 2].pose_and_delta(q[3], 1e-3 * errors)
    batch = models[name, 2].pose_and_delta(q, 1e-3 * errors)
    assert T.shape == dT.shape == (4, 4)
    assert np.abs(T - batch[0][3]).max() < 1e-15 and np.abs(dT - batch[1][3]).max() < 1e-15
    result = models[name, 2].evaluate(q[3], 1e-3 * errors)
    assert np.abs(result.dT - dT).max() < 1e-15


def test_jacobians_of_a_20_joint_chain_are_the_exact_derivatives():
    """d(T + dT)/d(errors) and d/dq against central differences of the exact kinematics."""
    robot = chain('hyper20')
    q, direction = inputs(robot, 3, seed=3)
    errors = robot.error_vector(1e-5 * direction)
    by_errors = {order: load_error_jacobian(robot, order, use_cache=False)
                 for order in (1, 2)}
    by_joints = load_joint_jacobian(robot, 2, use_cache=False).derivatives(q, errors)
    assert by_joints.shape == (3, 3, 4, robot.dof)
    h = 1e-6

    def central(at, k=None, i=None):
        e_step = np.zeros_like(errors)
        q_step = np.zeros(robot.dof)
        if k is not None:
            e_step[k] = h
        else:
            q_step[i] = h
        plus = exact_pose(robot, q + q_step, at + e_step)
        return ((plus - exact_pose(robot, q - q_step, at - e_step)) / (2 * h))[:, :3, :]

    first = by_errors[1].derivatives(q, errors)
    second = by_errors[2].derivatives(q, errors)
    assert first.shape == second.shape == (3, 3, 4, robot.error_count)
    worst = [0.0, 0.0]
    for k in range(5 * robot.dof):
        # First order: the exact derivative at zero errors. Second: at the errors, to
        # O(|errors|^2) (about 2e-9 here).
        worst[0] = max(worst[0], np.abs(first[..., k] - central(0 * errors, k=k)).max())
        worst[1] = max(worst[1], np.abs(second[..., k] - central(errors, k=k)).max())
    assert worst[0] < 1e-8 and worst[1] < 2e-8, worst
    for i in range(robot.dof):
        # The second-order pose is exact to O(|errors|^3): its joint derivative too.
        assert np.abs(by_joints[..., i] - central(errors, i=i)).max() < 1e-8, i


def test_python_code_of_30_joints_runs_and_is_the_model(models, tmp_path):
    robot = chain('coil30')
    source = PRINTERS['python'](models['coil30', 2], Selection(show=('T0N', 'dT')))
    namespace = {}
    exec(compile(source, 'coil30.py', 'exec'), namespace)
    q, direction = inputs(robot, 5, seed=4)
    for row in q:
        errors = 1e-4 * direction
        exact = exact_pose(robot, row, errors)
        T = np.array(namespace['T0N'](list(row))).reshape(3, 4)
        dT = np.array(namespace['dT'](list(row), list(errors.ravel()))).reshape(3, 4)
        assert np.abs(T - exact_pose(robot, row)[:3]).max() < 1e-12
        assert np.abs(T + dT - exact[:3]).max() < 1e-9


@pytest.mark.skipif(CC is None, reason='no C compiler on PATH')
def test_c_of_30_joints_compiles_and_is_the_model(models, tmp_path):
    robot = chain('coil30')
    source = PRINTERS['c'](models['coil30', 2], Selection(show=('dT',)))
    (tmp_path / 'coil30.c').write_text(source)
    lib = tmp_path / 'libcoil30.so'
    done = subprocess.run([CC, '-std=c99', '-O0', '-shared', '-fPIC', '-o', str(lib),
                           str(tmp_path / 'coil30.c'), '-lm'], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    function = ctypes.CDLL(str(lib)).scrpe_coil30_dT
    q, direction = inputs(robot, 3, seed=5)
    errors = 1e-4 * direction
    for row in q:
        out = (ctypes.c_double * 12)()
        function((ctypes.c_double * 30)(*row), (ctypes.c_double * 150)(*errors.ravel()), out)
        exact = exact_pose(robot, row, errors) - exact_pose(robot, row)
        assert np.abs(np.array(out[:]).reshape(3, 4) - exact[:3]).max() < 1e-9


def test_nested_form_of_30_joints_names_every_member_and_pair():
    """Eqs. 15-16 as sums: N terms in dT(1), N + N(N-1)/2 in dT(2); A_i explicit."""
    robot = chain('coil30')
    text = nested_text(TermModel(robot, 2), Selection(show=('dT',)))
    n = robot.dof
    sums = re.findall(r'^dT\((\d)\) =\n((?:  .*\n)+)', text, re.M)
    counts = {order: len(block.splitlines()) for order, block in sums}
    assert counts == {'1': n, '2': n + n * (n - 1) // 2}
    assert all(f'\nA{i} =' in text for i in range(1, n + 1))
    assert f'\n0T{n} =\n  0T{n - 1} A{n}\n' in text

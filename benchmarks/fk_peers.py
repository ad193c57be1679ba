# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
One evaluation and batches of the compiled model beside exact forward kinematics.

    .venv/bin/python benchmarks/fk_peers.py [--quick]

PUMA 600, second order, with the shipped errors (``config/errors/puma600.yaml``):

- one evaluation: the model's ``pose_and_delta(q, errors)`` (T and dT) and
  ``evaluate(q, errors)`` (nominal, dT, corrected pose, magnitudes) beside a NumPy loop
  over the six links (:func:`numpy_loop`: per link a 4x4 joint motion built from q and
  two 4x4 products with the constant placements, the errors in them) and Pinocchio's
  ``forwardKinematics`` on a model with the same placements (:func:`pinocchio_model`):
  exact kinematics, no error model;
- batches: both calls over M configurations beside ``exact_pose`` vectorised over them.

Each figure is the median of ``REPEATS`` runs, each run the best of a few loops (the
host may be shared). Both sides compute the same corrected pose, checked before timing.
Measurements, not tests: ``scrpe bench`` prints them beside each other.
"""

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: Runs per figure; the figure is their median.
REPEATS = 3
ROBOT = 'puma600'


def puma_case(order: int = 2):
    """Return (robot, compiled model, SI errors (5N + 12,), q (N,)) of the benchmark."""
    from scrpe_ros.model.errors_file import load_errors
    from scrpe_ros.model.robot_file import load_robot
    from scrpe_ros.model_loading import load_compiled_model
    from scrpe_ros.resources import resolve
    robot = load_robot(resolve(ROBOT))
    errors = robot.error_vector(load_errors(resolve(ROBOT, 'errors'), robot))
    model = load_compiled_model(robot, order)
    q = robot.joints_to_si([10, 20, 30, 40, 50, 60])
    return robot, model, errors, q


def placements(robot, errors):
    """
    Return the constant part of the perturbed chain: ([placement_i], tool), SI.

    Link i is Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i) with the joint's motion
    in Rz (revolute) or Tz (prismatic): joint i's placement is the previous link's
    constant part (the base for the first) times Rz(theta_i) (revolute: its offset),
    and the last link's constant part times the tool is the tool placement.
    """
    from scrpe_ros.model.kinematics import link_transforms
    from scrpe_ros.model.rotations import frame_transforms
    links, base_error, tool_error = robot.split_errors(errors)
    params = np.array([j.parameters() for j in robot.joints]) + links
    previous, out = robot.base_matrix() @ frame_transforms(base_error), []
    for theta, d, a, alpha, beta in params:
        out.append(previous @ link_transforms(theta, 0.0, 0.0, 0.0, 0.0))
        previous = link_transforms(0.0, d, a, alpha, beta)
    return out, previous @ robot.tool_matrix() @ frame_transforms(tool_error)


def numpy_loop(robot, errors):
    """Return f(q) -> 4x4 corrected pose: a plain NumPy loop over the links."""
    fixed, tool = placements(robot, errors)
    revolute = [j.revolute for j in robot.joints]

    def pose(q):
        T = np.eye(4)
        for placement, rotates, value in zip(fixed, revolute, q):
            motion = np.eye(4)
            if rotates:
                c, s = np.cos(value), np.sin(value)
                motion[0, 0], motion[0, 1], motion[1, 0], motion[1, 1] = c, -s, s, c
            else:
                motion[2, 3] = value
            T = T @ placement @ motion
        return T @ tool
    return pose


def pinocchio_model(robot, errors):
    """
    Return a Pinocchio (model, data, tool placement) of ``robot`` with ``errors`` (SI).

    The joints have :func:`placements`; None when Pinocchio is not installed.
    """
    try:
        import pinocchio as pin
    except ImportError:
        return None
    fixed, tool = placements(robot, errors)
    model, parent = pin.Model(), 0
    for joint, placement in zip(robot.joints, fixed):
        motion = pin.JointModelRZ() if joint.revolute else pin.JointModelPZ()
        parent = model.addJoint(parent, motion, pin.SE3(placement[:3, :3], placement[:3, 3]),
                                joint.name)
    return model, model.createData(), tool


def _median_of_best(call, loops: int, inner: int) -> float:
    """Median over REPEATS of the best of ``loops`` x ``inner`` calls, s per call."""
    call()
    runs = []
    for _ in range(REPEATS):
        best = float('inf')
        for _ in range(loops):
            start = time.perf_counter()
            for _ in range(inner):
                call()
            best = min(best, (time.perf_counter() - start) / inner)
        runs.append(best)
    return float(np.median(runs))


def measure_single(quick: bool = False) -> list:
    """One evaluation: ours (two calls) beside the NumPy loop and Pinocchio, in us."""
    from scrpe_ros.model.kinematics import exact_pose
    robot, model, errors, q = puma_case()
    exact = exact_pose(robot, q, errors)
    loop = numpy_loop(robot, errors)
    if not (np.allclose(model.evaluate(q, errors).corrected, exact, atol=1e-8)
            and np.allclose(loop(q), exact, atol=1e-12)):
        raise RuntimeError('the model, the NumPy loop and the exact kinematics disagree')
    loops, inner = (3, 300) if quick else (5, 2000)
    times = {
        'pose_and_delta': _median_of_best(lambda: model.pose_and_delta(q, errors), loops,
                                          inner),
        'evaluate': _median_of_best(lambda: model.evaluate(q, errors), loops, inner),
        'numpy': _median_of_best(lambda: loop(q), loops, inner),
    }
    figures = []
    pin_model = pinocchio_model(robot, errors)
    if pin_model is not None:
        import pinocchio as pin
        pmodel, pdata, tool = pin_model
        pin.forwardKinematics(pmodel, pdata, q)
        if not np.allclose(pdata.oMi[robot.dof].homogeneous @ tool, exact, atol=1e-12):
            raise RuntimeError('the Pinocchio peer and the exact kinematics disagree')
        times['pinocchio'] = _median_of_best(lambda: pin.forwardKinematics(pmodel, pdata, q),
                                             loops, inner)
    for ours in ('pose_and_delta', 'evaluate'):
        figures.append({'name': f'one {ours}() vs a NumPy loop over the links',
                        'ours': times[ours] * 1e6, 'peer': times['numpy'] * 1e6,
                        'unit': 'us'})
        if 'pinocchio' in times:
            figures.append({'name': f'one {ours}() vs Pinocchio forwardKinematics '
                                    '(exact FK, no error model)',
                            'ours': times[ours] * 1e6, 'peer': times['pinocchio'] * 1e6,
                            'unit': 'us'})
    return figures


def input_forms(robot, q: np.ndarray, errors: np.ndarray) -> dict:
    """(q, errors) of one configuration in the forms callers pass, by name."""
    batch = np.stack([q, q * 0.5, q * 0.25])
    wide = np.zeros((2, 2 * robot.dof))
    wide[0, ::2] = q
    links = robot.split_errors(errors)[0]
    return {'contiguous float64 q': (q, errors), 'q as a list': (q.tolist(), errors),
            'q as a tuple': (tuple(q.tolist()), errors), 'q a row of a 2D array': (
                batch[0], errors),
            'q a row of a Fortran-ordered array': (np.asfortranarray(batch)[0], errors),
            'q float32': (q.astype(np.float32), errors),
            'q a strided view': (wide[0, ::2], errors),
            'errors as a list': (q, errors.tolist()), 'errors as (N, 5)': (q, links)}


def measure_forms(quick: bool = False) -> list:
    """
    One pose_and_delta per input form beside the NumPy loop and Pinocchio, in us.

    Every form of :func:`input_forms` with the errors passed each call, then a model
    bound to its errors once (``model.bind(errors)``) called with a row of a 2D array
    and with a list; each row twice, against the NumPy loop and against Pinocchio's
    forwardKinematics, all measured in this one run.
    """
    robot, model, errors, q = puma_case()
    loop = numpy_loop(robot, errors)
    loops, inner = (3, 300) if quick else (5, 2000)
    numpy_time = _median_of_best(lambda: loop(q), loops, inner)
    pin_model = pinocchio_model(robot, errors)
    pin_time = None
    if pin_model is not None:
        import pinocchio as pin
        pmodel, pdata, _ = pin_model
        pin_time = _median_of_best(lambda: pin.forwardKinematics(pmodel, pdata, q), loops,
                                   inner)
    bound = model.bind(errors)
    forms = input_forms(robot, q, errors)
    calls = {name: (lambda a=a, e=e: model.pose_and_delta(a, e), a, e)
             for name, (a, e) in forms.items()}
    for name in ('q a row of a 2D array', 'q as a list'):
        calls[f'bound model, {name}'] = (lambda a=forms[name][0]: bound.pose_and_delta(a),
                                         forms[name][0], errors)
    figures = []
    for name, (call, a, e) in calls.items():
        # The same bits as the contiguous float64 form of the same numbers.
        reference = model.pose_and_delta(np.array(a, dtype=float),
                                         robot.error_vector(e))
        if not all(np.array_equal(x, y) for x, y in zip(call(), reference)):
            raise RuntimeError(f'one pose_and_delta, {name}: not the contiguous result')
        ours = _median_of_best(call, loops, inner) * 1e6
        figures.append({'name': f'one pose_and_delta(), {name} vs a NumPy loop over the '
                                'links', 'ours': ours, 'peer': numpy_time * 1e6, 'unit': 'us'})
        if pin_time is not None:
            figures.append({'name': f'one pose_and_delta(), {name} vs Pinocchio '
                                    'forwardKinematics', 'ours': ours, 'peer': pin_time * 1e6,
                            'unit': 'us'})
    return figures


def measure_batch(quick: bool = False, size=None) -> list:
    """Batches: ours (two calls) beside exact_pose vectorised, million configurations/s."""
    from scrpe_ros.model.kinematics import exact_pose
    robot, model, errors, _ = puma_case()
    size = size or (20_000 if quick else 100_000)
    Q = robot.sample_configurations(size, seed=1)
    if not np.allclose(model.evaluate(Q[:100], errors).corrected,
                       exact_pose(robot, Q[:100], errors), atol=1e-8):
        raise RuntimeError('the model and the exact kinematics disagree')
    loops = 2 if quick else 3
    rates = {name: size / _median_of_best(call, loops, 1) / 1e6 for name, call in (
        ('pose_and_delta', lambda: model.pose_and_delta(Q, errors)),
        ('evaluate', lambda: model.evaluate(Q, errors)),
        ('numpy', lambda: exact_pose(robot, Q, errors)))}
    return [{'name': f'{ours}() over {size} configurations vs NumPy vectorised exact FK',
             'ours': rates[ours], 'peer': rates['numpy'], 'unit': 'M/s'}
            for ours in ('pose_and_delta', 'evaluate')]


def measure(quick: bool = False) -> list:
    """Return the tables: one evaluation, one per input form and batches."""
    return measure_single(quick) + measure_forms(quick) + measure_batch(quick)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer loops, smaller batch')
    args = parser.parse_args(argv)
    sys.path.insert(0, ROOT)
    print(f'{"figure":<78} {"scrpe":>9} {"peer":>9} unit')
    for row in measure(args.quick):
        print(f'{row["name"]:<78} {row["ours"]:>9.3g} {row["peer"]:>9.3g} {row["unit"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The native path beside its peers: one evaluation and batches (not a test: prints figures).

    .venv/bin/python benchmarks/native_eval.py [--robot puma600] [--quick]

PUMA 600 (or ``--robot``), second-order model with errors, in one process:

- one evaluation, ``pose_and_delta(q, errors)`` with q of shape (N,), on the native
  path and on the Python path (``SCRPE_NATIVE=0``'s path), beside Pinocchio's
  ``forwardKinematics`` of the same DH chain (exact kinematics, no error model) and a
  plain NumPy loop of N 4x4 products (link transforms from ``math`` sin and cos);
- the node's hot path, ``recorder(errors)(q)`` (PoseRecord, finish and quaternions);
- 10^5 configurations, ``pose_and_delta`` and ``evaluate`` on (M, N), native and
  Python, beside NumPy's vectorised exact kinematics
  (:func:`scrpe_ros.model.kinematics.exact_pose` on (M, N)).

Each figure is the median of three runs (a run: the best of a few timing loops).
Targets (issue #20): one evaluation <= 2 us and >= 10x the NumPy loop; batches >= 3x
the vectorised exact kinematics. :func:`measure` returns the rows for ``scrpe bench``.
"""

import argparse
import math
import os
import platform
import statistics
import timeit

import numpy as np
from scrpe_ros.evaluation.compiled import CompiledModel
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model
from scrpe_ros.resources import resolve

RUNS = 3


def machine() -> str:
    """Name the CPU (lscpu's model name) and the cores this process may use."""
    model = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo') as stream:
            for line in stream:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return f'{model}, {len(os.sched_getaffinity(0))} cores'


def per_call(function, calls: int) -> float:
    """Median over RUNS runs of the best of three loops of ``calls`` calls, s per call."""
    runs = []
    for _ in range(RUNS):
        runs.append(min(timeit.repeat(function, number=calls, repeat=3)) / calls)
    return statistics.median(runs)


def pinocchio_chain(robot):
    """
    Return the forward kinematics of the robot's DH chain as a Pinocchio model.

    Joint i turns (or slides) about z after the fixed part of link i - 1,
    Tz(d) Tx(a) Rx(alpha) Ry(beta), and the offset Rz(theta) (or Tz(d)); returns
    (fk(q) -> 4x4 base . 0T_N . tool, or None where Pinocchio is not installed).
    """
    try:
        import pinocchio as pin
    except ImportError:
        return None
    model = pin.Model()
    parent, placement = 0, pin.SE3(robot.base_matrix())
    for i, joint in enumerate(robot.joints):
        theta, d, a, alpha, beta = joint.parameters()
        offset = pin.SE3(pin.utils.rotate('z', theta if joint.revolute else 0.0),
                         np.array([0.0, 0.0, 0.0 if joint.revolute else d]))
        kind = pin.JointModelRZ() if joint.revolute else pin.JointModelPZ()
        parent = model.addJoint(parent, kind, placement * offset, f'joint{i + 1}')
        fixed = (pin.SE3(np.eye(3), np.array([0.0, 0.0, d if joint.revolute else 0.0]))
                 * pin.SE3(np.eye(3), np.array([a, 0.0, 0.0]))
                 * pin.SE3(pin.utils.rotate('x', alpha), np.zeros(3))
                 * pin.SE3(pin.utils.rotate('y', beta), np.zeros(3)))
        placement = fixed
    end = placement * pin.SE3(robot.tool_matrix())
    data = model.createData()
    last = model.njoints - 1
    forward = pin.forwardKinematics

    def fk(q):
        forward(model, data, q)
        return data.oMi[last] * end
    return fk


def numpy_loop(robot):
    """Exact kinematics as a plain NumPy loop: one 4x4 product per joint."""
    parameters = [joint.parameters() for joint in robot.joints]
    revolute = [joint.revolute for joint in robot.joints]
    base, tool = robot.base_matrix(), robot.tool_matrix()

    def fk(q):
        pose = base
        for (theta, d, a, alpha, beta), turns, value in zip(parameters, revolute, q):
            if turns:
                theta = theta + value
            else:
                d = d + value
            ct, st = math.cos(theta), math.sin(theta)
            ca, sa = math.cos(alpha), math.sin(alpha)
            cb, sb = math.cos(beta), math.sin(beta)
            pose = pose @ np.array([
                [ct * cb - st * sa * sb, -st * ca, ct * sb + st * sa * cb, a * ct],
                [st * cb + ct * sa * sb, ct * ca, st * sb - ct * sa * cb, a * st],
                [-ca * sb, sa, ca * cb, d], [0.0, 0.0, 0.0, 1.0]])
        return pose @ tool
    return fk


def measure(quick: bool = False, robot_name: str = 'puma600', order: int = 2) -> list:
    """
    Time the native path beside its peers; return rows {name, ours, peer, unit}.

    ``ours`` and ``peer`` are medians of three runs; for 'us' smaller is better, for
    'M/s' larger. ``quick``: shorter loops and batches of 10^4.
    """
    robot = load_robot(resolve(robot_name))
    native = load_compiled_model(robot, order, warn=lambda message: None)
    python = CompiledModel(robot, order, native.tape, native.joint_names,
                           native.error_names, backend='python')
    rng = np.random.default_rng(0)
    count = 10_000 if quick else 100_000
    calls = 300 if quick else 3000
    q = rng.uniform(-1.5, 1.5, robot.dof)
    batch = rng.uniform(-1.5, 1.5, (count, robot.dof))
    errors = rng.uniform(-1, 1, robot.layout.size) * 1e-3
    loop, pinocchio = numpy_loop(robot), pinocchio_chain(robot)
    reference = exact_pose(robot, q)
    assert np.abs(loop(q) - reference).max() < 1e-12
    if pinocchio is not None:
        assert np.abs(pinocchio(q).homogeneous - reference).max() < 1e-12

    one = per_call(lambda: native.pose_and_delta(q, errors), calls) * 1e6
    rows = [
        {'name': f'one evaluation, {native.backend} vs Python path',
         'ours': one, 'peer': per_call(lambda: python.pose_and_delta(q, errors),
                                       calls // 10) * 1e6, 'unit': 'us'},
        {'name': f'one evaluation vs NumPy loop of {robot.dof} 4x4 products', 'ours': one,
         'peer': per_call(lambda: loop(q), calls // 10) * 1e6, 'unit': 'us'}]
    if pinocchio is not None:
        rows.append({'name': 'one evaluation vs Pinocchio forwardKinematics (exact FK)',
                     'ours': one, 'peer': per_call(lambda: pinocchio(q), calls) * 1e6,
                     'unit': 'us'})
    joints = q.tolist()
    record, python_record = native.recorder(errors), python.recorder(errors)
    rows.append({'name': 'node hot path recorder(errors)(q), native vs Python path',
                 'ours': per_call(lambda: record(joints), calls) * 1e6,
                 'peer': per_call(lambda: python_record(joints), calls // 10) * 1e6,
                 'unit': 'us'})
    exact = count / per_call(lambda: exact_pose(robot, batch), 1) / 1e6
    for method in ('pose_and_delta', 'evaluate'):
        ours = count / per_call(lambda: getattr(native, method)(batch, errors), 1) / 1e6
        theirs = count / per_call(lambda: getattr(python, method)(batch, errors), 1) / 1e6
        rows.append({'name': f'{count:.0e} {method}, native vs NumPy exact FK (M, N)',
                     'ours': ours, 'peer': exact, 'unit': 'M/s'})
        rows.append({'name': f'{count:.0e} {method}, native vs Python path',
                     'ours': ours, 'peer': theirs, 'unit': 'M/s'})
    return rows


def table(rows) -> str:
    """Rows of :func:`measure` as a text table with the ratio (how many times better)."""
    lines = [f'{"work":<64} {"ours":>10} {"peer":>10} {"unit":>5} {"x better":>9}']
    for row in rows:
        ratio = (row['peer'] / row['ours'] if row['unit'] == 'us'
                 else row['ours'] / row['peer'])
        lines.append(f'{row["name"]:<64} {row["ours"]:>10.3f} {row["peer"]:>10.3f} '
                     f'{row["unit"]:>5} {ratio:>9.1f}')
    return '\n'.join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--robot', default='puma600')
    parser.add_argument('--order', type=int, default=2, choices=(1, 2))
    parser.add_argument('--quick', action='store_true', help='short loops, 10^4 rows')
    args = parser.parse_args(argv)
    print(f'machine: {machine()}; {args.robot}, order {args.order}, with errors; '
          f'medians of {RUNS} runs')
    print(table(measure(args.quick, args.robot, args.order)))


if __name__ == '__main__':
    main()

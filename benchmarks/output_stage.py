# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's per-state work and ``scrpe bag``'s batch, in process (no DDS): microseconds.

For one robot (default puma600, order 2, its errors file): the pose record of one
state, the record and the four outputs' CDR bytes, the node's whole callback work
(decode the JointState bytes, merge by name, record, encode), and the records of a
batch of 20,000 states per state. Median of ``--repeat`` timings (process CPU time,
steadier than wall-clock time on a shared host) of ``--number`` calls each.
``--checkout`` measures another checkout's package (it uses only names every version
has), for before/after comparisons in one session:

    .venv/bin/python benchmarks/output_stage.py [--robot puma600] [--checkout ../main]
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
import timeit

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--robot', default='puma600')
    parser.add_argument('--order', type=int, default=2)
    parser.add_argument('--repeat', type=int, default=7)
    parser.add_argument('--number', type=int, default=2000)
    parser.add_argument('--checkout', default=ROOT, help='the checkout to measure')
    args = parser.parse_args(argv)
    sys.path.insert(0, os.path.abspath(args.checkout))
    from scrpe_ros.bag.storage import joint_state_cdr, synthetic_joint_states
    from scrpe_ros.correction.cdr import FixedLayoutEncoder, JointStateDecoder
    from scrpe_ros.correction.pose_corrector import PoseCorrector
    from scrpe_ros.correction.topics import FLOAT64_MULTI_ARRAY, POSE_STAMPED, TWIST_STAMPED
    from scrpe_ros.model.errors_file import load_errors
    from scrpe_ros.model.robot_file import load_robot
    from scrpe_ros.model_loading import load_compiled_model
    from scrpe_ros.resources import resolve
    robot = load_robot(resolve(args.robot, 'robots'))
    errors = load_errors(resolve(args.robot, 'errors'), robot)
    with tempfile.TemporaryDirectory() as cache:
        model = load_compiled_model(robot, args.order, cache_dir=cache)
    corrector = PoseCorrector(robot, model, errors)
    encoders = [FixedLayoutEncoder(t, 'base_link')
                for t in (POSE_STAMPED, POSE_STAMPED, TWIST_STAMPED, FLOAT64_MULTI_ARRAY)]
    steps = [(e.encode_one, start, stop) for e, (start, stop) in
             zip(encoders, ((0, 7), (7, 14), (14, 20), (20, 22)))]
    samples = synthetic_joint_states(robot.joint_names, 64, shuffle=False)
    raws = [joint_state_cdr(s) for s in samples]
    decode = JointStateDecoder()
    q = corrector.merge(*decode(raws[0])[2:])
    Q = np.random.default_rng(1).uniform(-2, 2, (20000, robot.dof))

    def record():
        corrector.record(q)

    def record_and_encode():
        r = corrector.record(q)
        for encode, start, stop in steps:
            encode(1, 2, r[start:stop])

    def callback():
        for raw in raws:
            sec, nanosec, names, positions = decode(raw)
            r = corrector.record(corrector.merge(names, positions,
                                                 sec * 1_000_000_000 + nanosec))
            for encode, start, stop in steps:
                encode(sec, nanosec, r[start:stop])

    def batch():
        corrector.correct_batch(Q)

    print(f'{os.path.abspath(args.checkout)}: {robot.name} order {args.order}, median of '
          f'{args.repeat} (host may be shared)')
    print(f'{"what (CPU time)":52s} {"us/state":>9s}')
    for label, function, per in (
            ('pose record of one state', record, 1),
            ('record + the four outputs encoded', record_and_encode, 1),
            ('node callback work (decode, merge, record, encode)', callback, len(raws)),
            ('batch records (20,000 states), per state', batch, len(Q))):
        number = max(1, args.number // per)
        times = timeit.repeat(function, number=number, repeat=args.repeat,
                              timer=time.process_time)
        print(f'{label:52s} {statistics.median(times) / (number * per) * 1e6:9.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

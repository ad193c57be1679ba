# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Throughput of ``scrpe bag`` against the straightforward script (benchmarks/bag_naive.py).

Both run as whole processes (start-up included) on the same 20,000-message bag of
puma600 joint states (one driver's fixed name order plus a gripper joint, 20 bad
messages). ``scrpe bag`` writes four topics per message, the naive script one. The
model cache is warmed first (one untimed ``scrpe bag`` run), as on any machine that
has run the node or ``scrpe`` once. Best of ``--repeat`` runs, wall-clock and CPU
(user + system) time: on a shared machine the CPU time is the steadier figure.

    .venv/bin/python benchmarks/bag_throughput.py [--messages 20000] [--repeat 3]
"""

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)


def timed(command):
    """Wall-clock and CPU (user + system) seconds of one run of ``command``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def best(command, output, repeat):
    """Best wall-clock and best CPU time of ``repeat`` runs (the machine is shared)."""
    runs = []
    for _ in range(repeat):
        shutil.rmtree(output, ignore_errors=True)
        runs.append(timed(command))
    return min(r[0] for r in runs), min(r[1] for r in runs)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--messages', type=int, default=20000)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--robot', default='puma600')
    parser.add_argument('--order', default='2')
    args = parser.parse_args(argv)
    sys.path.insert(0, ROOT)
    from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
    from scrpe_ros.bag.writing import STORAGES
    from scrpe_ros.model.robot_file import load_robot
    from scrpe_ros.resources import resolve
    robot = load_robot(resolve(args.robot))
    work = tempfile.mkdtemp(prefix='scrpe_bag_bench_')
    cache = os.path.join(work, 'cache')
    try:
        print(f'{args.messages} JointStates, {args.robot}, order {args.order}, '
              f'best of {args.repeat}')
        print(f'{"storage":8s} {"":6s} {"naive s":>8s} {"msg/s":>8s} {"scrpe s":>8s} '
              f'{"msg/s":>8s} {"speed-up":>8s}')
        for storage in STORAGES:
            source = os.path.join(work, f'in_{storage}')
            write_joint_state_bag(source, synthetic_joint_states(
                robot.joint_names, args.messages, rate_hz=500.0, shuffle=False,
                bad_every=1000, seed=7), storage=storage)
            output = os.path.join(work, 'out')
            scrpe = [os.path.join(BIN, 'scrpe'), 'bag', source, '--robot', args.robot,
                     '--errors', args.robot, '--order', args.order, '--output', output,
                     '--cache-dir', cache]
            naive = [sys.executable, os.path.join(ROOT, 'benchmarks', 'bag_naive.py'),
                     source, output, '--robot', args.robot, '--errors', args.robot]
            shutil.rmtree(output, ignore_errors=True)
            timed(scrpe)
            naive_times = best(naive, output, args.repeat)
            scrpe_times = best(scrpe, output, args.repeat)
            n = args.messages
            for label, t_naive, t_scrpe in zip(('wall', 'cpu'), naive_times, scrpe_times):
                print(f'{storage:8s} {label:6s} {t_naive:8.3f} {n / t_naive:8.0f} '
                      f'{t_scrpe:8.3f} {n / t_scrpe:8.0f} {t_naive / t_scrpe:7.2f}x')
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

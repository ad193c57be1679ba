# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The expanded text's size estimate against the terms really printed, 6 to 12 joints.

For four chain patterns (hyper: twists alternating +90/-90 deg; arm: the size sweep's
7-joint-arm pattern, ``scrpe_ros.commands.bench.sweep_robot``; coil: every twist
5 * 180 / N deg; planar: no twist), first and second order: the estimate
(``scrpe_ros.symbolic.expanded.expanded_size``, what ``scrpe derive`` refuses by), the
terms and megabytes of dT the expanded text really prints, their ratio, and the time
and peak memory of that expansion (in a fresh process, given up after ``--timeout``).

    .venv/bin/python benchmarks/expanded_size.py [--sizes 6 7 8] [--timeout 60]
"""

import argparse
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ONE = """
import resource, sys, time
import yaml
from scrpe_ros.commands.bench import sweep_robot
from scrpe_ros.model.robot_file import parse_robot
from scrpe_ros.symbolic.expanded import expanded_size, expanded_text, TermModel
from scrpe_ros.symbolic.options import Selection
kind, n, order = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
if kind == 'arm':
    data = yaml.safe_load(sweep_robot(n))
else:
    alpha = {'hyper': lambda i: 90 if i % 2 == 0 else -90, 'coil': lambda i: 900 / n,
             'planar': lambda i: 0}[kind]
    data = {'name': f'{kind}{n}', 'units': {'length': 'm', 'angle': 'deg'},
            'joints': [{'type': 'revolute', 'theta': 0, 'd': 0, 'a': 1 / n, 'alpha': alpha(i)}
                       for i in range(n)]}
robot = parse_robot(kind, data)
estimate, characters, _ = expanded_size(TermModel(robot, order), ('dT',), float('inf'))
print(estimate, characters, flush=True)
model = TermModel(robot, order)
start = time.perf_counter()
text = expanded_text(model, Selection(show=('dT',)))
terms = sum(len(model.matrix('dT')[k]) for k in range(12))
print(terms, len(text), time.perf_counter() - start,
      resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--sizes', type=int, nargs='+', default=list(range(6, 13)))
    parser.add_argument('--kinds', nargs='+', default=['hyper', 'arm', 'coil', 'planar'])
    parser.add_argument('--timeout', type=float, default=60.0)
    args = parser.parse_args()
    header = (f'{"chain":<9} {"order":>5} {"estimate":>10} {"printed":>10} {"ratio":>6} '
              f'{"est MB":>7} {"MB":>7} {"s":>7} {"peak MB":>8}')
    print(f'# benchmarks/expanded_size.py: {os.cpu_count()} CPUs, other load not controlled')
    print(header)
    print('-' * len(header))
    for kind in args.kinds:
        for order in (1, 2):
            for n in args.sizes:
                try:
                    done = subprocess.run([sys.executable, '-c', ONE, kind, str(n), str(order)],
                                          capture_output=True, text=True, cwd=ROOT,
                                          timeout=args.timeout)
                    lines = done.stdout.splitlines()
                except subprocess.TimeoutExpired as exc:
                    lines = (exc.stdout or b'').decode().splitlines()
                if not lines:
                    print(f'{kind + str(n):<9} {order:>5} failed')
                    continue
                estimate, characters = (float(x) for x in lines[0].split())
                cells = f'{kind + str(n):<9} {order:>5} {estimate:>10.0f}'
                if len(lines) < 2:
                    print(f'{cells} {">" + str(int(args.timeout)) + " s":>10} {"-":>6} '
                          f'{characters / 1e6:>7.2f}', flush=True)
                    break
                terms, length, seconds, peak = (float(x) for x in lines[1].split())
                print(f'{cells} {terms:>10.0f} {estimate / terms:>6.2f} '
                      f'{characters / 1e6:>7.2f} {length / 1e6:>7.2f} {seconds:>7.2f} '
                      f'{peak:>8.0f}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

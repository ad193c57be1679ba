# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Bag throughput and node CPU per state of two checkouts, measured in alternation.

Runs ``benchmarks/bag_throughput.py --repeat 1`` and ``benchmarks/node_latency.py
--runs 3 --duration 8`` of each checkout (with that checkout's ``.venv``), one after
the other, ``--rounds`` times, so that both see the same load; prints the median of
each figure per checkout (a shared host's noise is then shared too). The node runs on
a ROS_DOMAIN_ID claimed free as the tests claim theirs.

    .venv/bin/python benchmarks/compare_checkouts.py /path/to/main . [--rounds 3]
"""

import argparse
import os
import re
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BAG = re.compile(r'^(sqlite3|mcap)\s+cpu\s+\S+\s+\S+\s+(\S+)', re.M)
NODE = re.compile(r'CPU per state \d+-\d+ us \(median (\d+)\)')


def run(checkout: str, script: str, arguments) -> str:
    python = os.path.join(checkout, '.venv', 'bin', 'python')
    done = subprocess.run([python, os.path.join(checkout, 'benchmarks', script), *arguments],
                          cwd=checkout, capture_output=True, text=True, check=True)
    return done.stdout


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('checkouts', nargs='+', metavar='CHECKOUT')
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--messages', type=int, default=20000)
    args = parser.parse_args(argv)
    sys.path.insert(0, os.path.join(ROOT, 'test'))
    from conftest import free_domain
    domain = str(free_domain())
    figures = {c: {'sqlite3': [], 'mcap': [], 'node': [], 'node4': []}
               for c in args.checkouts}
    for round_ in range(args.rounds):
        for checkout in args.checkouts:
            out = run(checkout, 'bag_throughput.py', ['--repeat', '1', '--messages',
                                                      str(args.messages)])
            for storage, seconds in BAG.findall(out):
                figures[checkout][storage].append(float(seconds))
            for key, extra in (('node', []), ('node4', ['--all-outputs'])):
                out = run(checkout, 'node_latency.py', ['--runs', '3', '--duration', '8',
                                                        '--domain', domain, '--quiet',
                                                        *extra])
                figures[checkout][key].append(float(NODE.search(out).group(1)))
            print(f'round {round_ + 1} {checkout}: '
                  + ', '.join(f'{k} {v[-1]:g}' for k, v in figures[checkout].items()),
                  flush=True)
    print(f'\nmedians of {args.rounds} rounds (host load shared by both)')
    print(f'{"checkout":40s} {"bag sqlite3 cpu s":>17s} {"bag mcap cpu s":>15s} '
          f'{"node us/state":>13s} {"node 4 outputs":>14s}')
    for checkout, values in figures.items():
        medians = [statistics.median(values[k]) for k in ('sqlite3', 'mcap', 'node', 'node4')]
        print(f'{checkout[-40:]:40s} {medians[0]:17.3f} {medians[1]:15.3f} '
              f'{medians[2]:13.0f} {medians[3]:14.0f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

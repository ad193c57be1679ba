# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_node`` beside the bare rclpy relay, in one session (not a test: prints a table).

    .venv/bin/python benchmarks/node_vs_relay.py [--runs 3] [--duration 8] [--rate 1000]
                                                 [--baseline DIR] [--other-errors FILE]

Each round drives the relay (benchmarks/rclpy_relay.py) and then the node with the same
joint states (:mod:`node_latency`'s driver: best effort, ``--rate`` Hz for
``--duration`` s, only ``~/corrected_pose`` subscribed), each on a fresh warm start, so
that both see the same load on the machine. It prints the CPU per state and the latency
to delivery of each run and the medians, and the node's CPU as a multiple of the
relay's (issue #20's target: at most 1.25, p99 at most 1 ms). ``--baseline DIR`` runs,
in each round, the node of another checkout too (``DIR/scrpe_ros`` first on
PYTHONPATH): before and after in one session. ``--other-errors FILE`` runs, in each
round, this node with that errors file too (the load term's cost: the same robot's
errors with ``gravity_load:`` beside ``--errors`` without), before or after the other
node run in alternate rounds. The rounds are ``scrpe bench``'s
(:func:`node_peer.rounds`), with the settings given here.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import node_latency  # noqa: E402, I100 (the benchmarks beside this one)
import node_peer  # noqa: E402, I100
import numpy as np  # noqa: E402, I100


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--robot', default='puma600')
    parser.add_argument('--errors', default=node_peer.PUMA_ERRORS)
    parser.add_argument('--order', type=int, default=2)
    parser.add_argument('--rate', type=float, default=1000.0, help='Hz')
    parser.add_argument('--duration', type=float, default=8.0, help='s')
    parser.add_argument('--runs', type=int, default=3, help='rounds (default 3)')
    parser.add_argument('--domain', type=int, default=51)
    parser.add_argument('--baseline', metavar='DIR', default='',
                        help="also run the node of another checkout's scrpe_ros (e.g. "
                             'git worktree of main), in the same rounds')
    parser.add_argument('--other-errors', metavar='FILE', default='',
                        help='also run this node with another errors file (e.g. with '
                             'gravity_load:), in the same rounds')
    args = parser.parse_args(argv)
    robot = node_latency.load_robot(node_latency.resolve(args.robot, 'robots'))
    rows = node_peer.rounds(args, args.runs, args.baseline, args.other_errors)
    print(f'{robot.name} order {args.order}, {args.rate:g} Hz for {args.duration:g} s, '
          f'{args.runs} rounds, corrected_pose subscribed')
    print(f'{"":6} {"CPU us/state (runs)":<26} {"median":>7} {"p50 ms":>7} {"p99 ms":>7} '
          f'{"dropped":>8}')
    for name, runs in rows.items():
        cpu = [run['cpu_us'] for run in runs]
        print(f'{name:6} {" ".join(f"{c:.0f}" for c in cpu):<26} {np.median(cpu):7.0f} '
              f'{np.median([r["p50_ms"] for r in runs]):7.3f} '
              f'{np.median([r["p99_ms"] for r in runs]):7.3f} '
              f'{sum(r["sent"] - r["received"] for r in runs):8d}')
    relay = np.median([r['cpu_us'] for r in rows['relay']])
    ratio = np.median([r['cpu_us'] for r in rows['node']]) / relay
    print(f'node / relay CPU per state: {ratio:.2f} (target <= 1.25)')
    if args.baseline:
        ratio = np.median([r['cpu_us'] for r in rows['base']]) / relay
        print(f'base / relay CPU per state: {ratio:.2f}')
    if args.other_errors:
        node = np.median([r['cpu_us'] for r in rows['node']])
        other = np.median([r['cpu_us'] for r in rows['other']])
        print(f'other / relay CPU per state: {other / relay:.2f}; other / node: '
              f'{other / node:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

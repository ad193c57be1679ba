# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_node`` beside a bare rclpy relay, in one run, for ``scrpe bench``.

    .venv/bin/python benchmarks/node_peer.py [--quick]

Each round starts the bare relay (benchmarks/rclpy_relay.py: the same subscription and
outputs, no model) and then the node, each on a fresh warm start, and drives both
with the same joint states (benchmarks/node_latency.py's driver: PUMA 600, second
order, shipped errors, 1 kHz, only ``~/corrected_pose`` subscribed), so that both see
the same machine. Figures: CPU per state and p99 latency to delivery, medians of the
rounds, and the longest gap from a joint state to its corrected pose in any round (1e4
states a round at 1 kHz; 2e3 with --quick): the stalls a controller downstream sees.
Over real DDS on this machine (localhost only, a domain ID from the PID).

The rounds (:func:`rounds`) are benchmarks/node_vs_relay.py's too, which prints every
run, takes other settings and runs another checkout's node beside this one's.
"""

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import node_latency  # noqa: E402, I100 (the benchmark beside this one)

ROUNDS = 3
#: The shipped errors of the PUMA 600, the node's (and scrpe bench's) robot.
PUMA_ERRORS = os.path.join(node_latency.ROOT, 'config', 'errors', 'puma600.yaml')


def node_options(settings, relay: bool) -> argparse.Namespace:
    """
    Return the options node_latency's functions take, for the node or the relay.

    ``settings``: robot, errors, order, rate (Hz), duration (s) and domain (the ROS
    domain ID), as :func:`rounds` takes them.
    """
    return argparse.Namespace(
        relay=relay, robot=settings.robot, order=settings.order, errors=settings.errors,
        param=[], qos_depth=10, quiet=True, rate=settings.rate,
        duration=settings.duration, domain=settings.domain)


def one_run(settings, driver, cache_dir: str, relay: bool, pythonpath: str = '') -> dict:
    """
    Start the node (or the relay) warm, drive it once, stop it; return what it cost.

    ``pythonpath``: the node's code comes from there (another checkout) instead.
    Returns CPU us per state, p50, p99 and the longest time to delivery in ms (NaN
    when nothing came back), and the states sent and received.
    """
    options = node_options(settings, relay)
    saved = os.environ.get('PYTHONPATH')
    if pythonpath:
        os.environ['PYTHONPATH'] = pythonpath
    try:
        process, _ = node_latency.start_and_wait(options, driver, cache_dir)
    finally:
        if saved is None:
            os.environ.pop('PYTHONPATH', None)
        else:
            os.environ['PYTHONPATH'] = saved
    try:
        run = node_latency.drive_once(options, driver, process)
    finally:
        node_latency.stop_node(process)
    p50, p99, longest = (np.percentile(run['delivery'], [50, 99, 100]) if run['received']
                         else (float('nan'),) * 3)
    return {'cpu_us': run['cpu'] / max(run['received'], 1) * 1e6, 'p50_ms': float(p50),
            'p99_ms': float(p99), 'max_ms': float(longest), 'sent': run['sent'],
            'received': run['received']}


def rounds(settings, count: int, baseline: str = '', other_errors: str = '') -> dict:
    """
    Run ``count`` rounds of the relay, then the node; return {name: [run, ...]}.

    Names 'relay' and 'node', and 'base' with ``baseline``: the node of that checkout
    (its directory first on PYTHONPATH) in each round after this one's; 'other' with
    ``other_errors``: this node with that errors file instead (a load term, say), after
    'node' in one round and before it in the next. One driver for all, one model
    cache, filled by a first start that is not measured.
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    robot = node_latency.load_robot(node_latency.resolve(settings.robot, 'robots'))
    driver = node_latency.Driver(robot.joint_names, settings.domain)
    runs = {'relay': [], 'node': []}
    if baseline:
        runs['base'] = []
    if other_errors:
        runs['other'] = []
    try:
        with tempfile.TemporaryDirectory(prefix='scrpe_cache_') as cache_dir:
            process, _ = node_latency.start_and_wait(node_options(settings, False),
                                                     driver, cache_dir)
            node_latency.stop_node(process)  # the first start fills the cache
            other = argparse.Namespace(**{**vars(settings), 'errors': other_errors})
            for index in range(count):
                names = list(runs)
                if other_errors and index % 2:  # each of the node's two runs first in half
                    names = [{'node': 'other', 'other': 'node'}.get(n, n) for n in names]
                for name in names:
                    runs[name].append(one_run(other if name == 'other' else settings,
                                              driver, cache_dir, name == 'relay',
                                              baseline if name == 'base' else ''))
    finally:
        driver.close()
    return runs


def measure(quick: bool = False) -> list:
    """Run rounds of relay then node; return figures {name, ours, peer, unit}."""
    # Quick: three short rounds, not one: a single 2 s round on a 2-core machine
    # moved the CPU ratio by 0.1 between runs.
    duration, count = (2.0, ROUNDS) if quick else (10.0, ROUNDS)
    settings = argparse.Namespace(robot='puma600', errors=PUMA_ERRORS, order=2,
                                  rate=1000.0, duration=duration,
                                  domain=150 + os.getpid() % 60)
    runs = rounds(settings, count)
    if not all(run['received'] for name in runs for run in runs[name]):
        raise RuntimeError('nothing came back')

    def median(name, key):
        return float(np.median([run[key] for run in runs[name]]))
    return [{'name': 'node, 1 kHz, CPU per state vs a bare rclpy relay',
             'ours': median('node', 'cpu_us'), 'peer': median('relay', 'cpu_us'),
             'unit': 'us'},
            {'name': 'node, 1 kHz, p99 latency to delivery vs a bare rclpy relay',
             'ours': median('node', 'p99_ms'), 'peer': median('relay', 'p99_ms'),
             'unit': 'ms'},
            {'name': f'node, 1 kHz, longest gap state to corrected pose over '
                     f'{int(duration * 1000)} states, worst of {count} rounds, vs the relay',
             'ours': max(run['max_ms'] for run in runs['node']),
             'peer': max(run['max_ms'] for run in runs['relay']), 'unit': 'ms'}]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help=f'{ROUNDS} short rounds (2 s)')
    args = parser.parse_args(argv)
    for row in measure(args.quick):
        print(f'{row["name"]:<62} {row["ours"]:>8.3g} {row["peer"]:>8.3g} {row["unit"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

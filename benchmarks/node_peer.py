"""
``scrpe_node`` beside a bare rclpy relay, in one run, for ``scrpe bench``.

    .venv/bin/python benchmarks/node_peer.py [--quick]

Each round starts the bare relay (benchmarks/rclpy_relay.py: the same subscription and
outputs, no model) and then the node, each on a fresh warm start, and drives both
with the same joint states (benchmarks/node_latency.py's driver: PUMA 600, second
order, shipped errors, 1 kHz, only ``~/corrected_pose`` subscribed), so that both see
the same machine. Figures: CPU per state and p99 latency to delivery, medians of the
rounds. Over real DDS on this machine (localhost only, a domain ID from the PID).
"""

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import node_latency  # noqa: E402, I100 (the benchmark beside this one)

ROUNDS = 3


def options(relay: bool, duration: float, domain: int) -> argparse.Namespace:
    """Return the options node_latency's functions take, for the node or the relay."""
    return argparse.Namespace(
        relay=relay, robot='puma600', order=2, param=[], qos_depth=10, quiet=True,
        errors=os.path.join(node_latency.ROOT, 'config', 'errors', 'puma600.yaml'),
        rate=1000.0, duration=duration, domain=domain)


def one_run(args, driver, cache_dir: str) -> dict:
    """Start, drive once, stop; return CPU us per state and p99 to delivery in ms."""
    process, _ = node_latency.start_and_wait(args, driver, cache_dir)
    try:
        run = node_latency.drive_once(args, driver, process)
    finally:
        node_latency.stop_node(process)
    if not run['received']:
        raise RuntimeError('nothing came back')
    return {'cpu': run['cpu'] / run['received'] * 1e6,
            'p99': float(np.percentile(run['delivery'], 99))}


def measure(quick: bool = False) -> list:
    """Run rounds of relay then node; return figures {name, ours, peer, unit}."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain = 150 + os.getpid() % 60
    duration, rounds = (2.0, 1) if quick else (8.0, ROUNDS)
    robot = node_latency.load_robot(node_latency.resolve('puma600', 'robots'))
    driver = node_latency.Driver(robot.joint_names, domain)
    runs = {True: [], False: []}
    try:
        with tempfile.TemporaryDirectory(prefix='scrpe_cache_') as cache_dir:
            process, _ = node_latency.start_and_wait(options(False, duration, domain),
                                                     driver, cache_dir)
            node_latency.stop_node(process)  # the first start fills the cache
            for _ in range(rounds):
                for relay in (True, False):
                    runs[relay].append(one_run(options(relay, duration, domain), driver,
                                               cache_dir))
    finally:
        driver.close()

    def median(relay, key):
        return float(np.median([run[key] for run in runs[relay]]))
    return [{'name': 'node, 1 kHz, CPU per state vs a bare rclpy relay',
             'ours': median(False, 'cpu'), 'peer': median(True, 'cpu'), 'unit': 'us'},
            {'name': 'node, 1 kHz, p99 latency to delivery vs a bare rclpy relay',
             'ours': median(False, 'p99'), 'peer': median(True, 'p99'), 'unit': 'ms'}]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='one short round')
    args = parser.parse_args(argv)
    for row in measure(args.quick):
        print(f'{row["name"]:<62} {row["ours"]:>8.3g} {row["peer"]:>8.3g} {row["unit"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

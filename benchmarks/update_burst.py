# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Issue #21 item 4 as it was reported (not a test: prints a table).

    .venv/bin/python benchmarks/update_burst.py [--updates 50] [--watch 90]
                                                [--transports ''|UDPv4|SHM]

Starts ``scrpe_node`` (planar3, order 1, ``persist_errors:=true``), publishes joint
states at 100 Hz and counts the corrected poses that come back, then starts
``--updates`` ``scrpe update-errors`` processes at once, alternating two errors files,
and watches for ``--watch`` s: per interval the poses received, whether the node is
in the graph (``get_node_names``) and whether its ``~/update_error_parameters`` service
is there; it prints the rate of the corrected poses during the burst and their longest
gap (which test/ros/test_node_update_burst.py does not time). ``--kill S`` kills the
callers after S s instead. ``--transports`` sets
FASTDDS_BUILTIN_TRANSPORTS for every process (empty: Fast DDS's default, shared memory
and UDPv4).
"""

import argparse
import collections
import os
import subprocess
import sys
import tempfile
import threading
import time

from geometry_msgs.msg import PoseStamped
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from scrpe_ros.model.errors_file import errors_file_data, load_errors
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.yaml_files import write_yaml_atomic
from scrpe_ros.resources import resolve
from sensor_msgs.msg import JointState

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, '.venv', 'bin')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--updates', type=int, default=50)
    parser.add_argument('--watch', type=float, default=90.0, help='s after the burst')
    parser.add_argument('--interval', type=float, default=5.0, help='s per table row')
    parser.add_argument('--timeout', type=float, default=5.0, help='update-errors --timeout')
    parser.add_argument('--transports', default='', help='FASTDDS_BUILTIN_TRANSPORTS')
    parser.add_argument('--kill', type=float, default=0.0, metavar='S',
                        help='SIGKILL the update-errors processes S s after they start '
                             '(0: let them end), as a crashed or killed caller')
    parser.add_argument('--domain', type=int, default=53)
    args = parser.parse_args(argv)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', RCUTILS_COLORIZED_OUTPUT='0')
    if args.transports:
        env['FASTDDS_BUILTIN_TRANSPORTS'] = args.transports
        os.environ['FASTDDS_BUILTIN_TRANSPORTS'] = args.transports
    robot = load_robot(resolve('planar3', 'robots'))
    base = load_errors(resolve('planar3', 'errors'), robot)
    work = tempfile.mkdtemp(prefix='scrpe_burst_')
    files = []
    for k, scale in enumerate((0.5, -0.5)):
        path = os.path.join(work, f'errors_{k}.yaml')
        write_yaml_atomic(path, errors_file_data(robot, base * scale))
        files.append(path)
    persisted = os.path.join(work, 'persisted.yaml')
    write_yaml_atomic(persisted, errors_file_data(robot, base))
    node = subprocess.Popen(
        [os.path.join(BIN, 'scrpe_node'), '--ros-args', '-p', 'robot:=planar3',
         '-p', 'order:=1', '-p', f'cache_dir:={work}/cache', '-p', f'errors_file:={persisted}',
         '-p', 'persist_errors:=true', '-p', 'status_period:=5.0'],
        env=env, stdout=open(os.path.join(work, 'node.log'), 'w'), stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=args.domain,
               signal_handler_options=SignalHandlerOptions.NO)
    watcher = rclpy.create_node('burst_watcher', context=context)
    received = collections.deque()
    watcher.create_subscription(PoseStamped, '/scrpe_node/corrected_pose',
                                lambda msg: received.append(time.monotonic()),
                                QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE))
    states = watcher.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher)
    running = True

    def spin():
        while running:
            executor.spin_once(timeout_sec=0.05)

    def publish():
        k = 0
        while running:
            k += 1
            states.publish(JointState(name=list(robot.joint_names),
                                      position=[0.1 * np.sin(0.01 * k + j) for j in range(3)]))
            time.sleep(0.01)

    threads = [threading.Thread(target=spin, daemon=True),
               threading.Thread(target=publish, daemon=True)]
    for thread in threads:
        thread.start()
    rows = []
    try:
        deadline = time.monotonic() + 120
        while not received:
            if time.monotonic() > deadline or node.poll() is not None:
                raise SystemExit('the node did not come up: see ' + work + '/node.log')
            time.sleep(0.1)
        start = time.monotonic()
        clients = [subprocess.Popen(
            [os.path.join(BIN, 'scrpe'), 'update-errors', files[k % 2], '--node',
             '/scrpe_node', '--timeout', str(args.timeout)], env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            for k in range(args.updates)]
        if args.kill > 0:
            time.sleep(args.kill)
            for client in clients:
                client.kill()
        codes = collections.Counter()
        reasons = collections.Counter()
        for client in clients:
            _, err = client.communicate()
            codes[client.returncode] += 1
            if client.returncode:
                reasons[(err.strip().splitlines() or ['(killed)'])[-1][:100]] += 1
        burst = time.monotonic() - start
        # The corrected poses while the updates came: their rate and longest gap.
        during = [t for t in list(received) if start <= t <= start + burst]
        gaps = np.diff([start] + during + [start + burst])
        end = time.monotonic() + args.watch
        while time.monotonic() < end:
            t0 = time.monotonic()
            time.sleep(args.interval)
            count = sum(1 for t in list(received) if t >= t0)
            names = watcher.get_node_names()
            services = [name for name, _ in watcher.get_service_names_and_types()
                        if name == '/scrpe_node/update_error_parameters']
            rows.append((t0 - start, count, 'scrpe_node' in names, bool(services)))
    finally:
        running = False
        for thread in threads:
            thread.join(2.0)
        node.terminate()
        node.wait(20)
        executor.shutdown()
        watcher.destroy_node()
        rclpy.try_shutdown(context=context)
    log = open(os.path.join(work, 'node.log')).read()
    print(f'{args.updates} updates, FASTDDS_BUILTIN_TRANSPORTS='
          f'{args.transports or "(default)"}; burst {burst:.1f} s; exit statuses '
          f'{dict(sorted(codes.items()))} (0 accepted, 1 unknown, 2 refused/failed); '
          f'{log.count("error parameters updated")} updates logged by the node')
    print(f'during the burst: {len(during)} corrected poses ({len(during) / burst:.0f}/s of '
          f'100/s published), longest gap {gaps.max() * 1e3:.0f} ms')
    for reason, count in reasons.most_common():
        print(f'  {count} x {reason}')
    print(f'{"t s":>6} {"poses":>6} {"in graph":>9} {"service":>8}')
    for t, count, present, service in rows:
        print(f'{t:6.0f} {count:6d} {str(present):>9} {str(service):>8}')
    print('node log:', os.path.join(work, 'node.log'))
    return 0


if __name__ == '__main__':
    sys.exit(main())

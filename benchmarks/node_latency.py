# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Latency, CPU and start-up of ``scrpe_node`` over real DDS (not a test: prints figures).

    .venv/bin/python benchmarks/node_latency.py [--robot puma600] [--rate 1000]
                                                [--duration 10] [--runs 1]
                                                [--domain 50] [--relay]

1. Starts the node four times with the same fresh cache directory and measures the
   time from process start to the first ``~/corrected_pose`` received (joint states
   are published at 100 Hz meanwhile): the first start fills the cache, the others
   are warm start-ups.
2. Drives the warm node with joint states at ``--rate`` Hz for ``--duration`` s
   (best effort, like a driver), ``--runs`` times (a fresh warm start each), and
   reports per run the states that came back on ``~/corrected_pose``, the node's CPU
   time per state (from /proc, split by thread) and two latencies from the joint
   state's header stamp (the system clock just before it is published):

   - *to delivery*: until Fast DDS in the receiving process has the corrected pose
     (its reception timestamp, rmw's ``received_timestamp``): what the node costs a
     subscriber, without the benchmark's own executor;
   - *to callback*: until the benchmark's Python callback runs (the above plus a
     Python subscriber's executor on the same two cores).

The benchmark's side is kept lean so that it disturbs the node little on a small
machine: joint states go out as CDR bytes from a template (stamp and positions patched
in place) and the corrected poses come in as bytes on rclpy's EventsExecutor.

``--all-outputs`` subscribes to the other three outputs as well (the node writes only
the outputs somebody subscribes to).

``--relay`` runs, instead of ``scrpe_node``, a bare rclpy relay with the same
subscription and the same four outputs written from fixed bytes (no model): the cost of
rclpy and Fast DDS alone on this machine, the floor under any Python node.

Targets: nothing dropped at 1 kHz, CPU <= 0.3 ms per state, p99 <= 1.5 ms, warm
start-up <= 1 s.
"""

import argparse
import math
import os
import struct
import subprocess
import sys
import tempfile
import threading
import time

from geometry_msgs.msg import PoseStamped
import numpy as np
import rclpy
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.qos import qos_profile_sensor_data, QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from scrpe_ros.correction.outputs import OUTPUTS
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.resources import resolve
from scrpe_ros.ros.messages import message_class
from sensor_msgs.msg import JointState

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: Warm starts measured before the first driven run.
WARM_STARTS = 3
#: Seconds between a start and driving: DDS discovery of a new node takes a while.
SETTLE_S = 2.0
_STAMP = struct.Struct('<iI')
RELIABLE = QoSReliabilityPolicy.RELIABLE
OTHER_OUTPUTS = tuple((output.name, message_class(output.msgtype)) for output in OUTPUTS
                      if output.name != 'corrected_pose')


class Driver:
    """Publishes joint states as bytes, records when each corrected pose comes back."""

    def __init__(self, names, domain: int, listen_all: bool = False):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('scrpe_latency', context=self.context)
        self.dof = len(names)
        self.publisher = self.node.create_publisher(JointState, 'joint_states',
                                                    qos_profile_sensor_data)
        # One serialised JointState; each state patches its stamp and positions.
        marker = [1234.5 + k for k in range(len(names))]
        template = serialize_message(JointState(name=list(names), position=marker))
        self._template = bytearray(template)
        self._positions = template.index(struct.pack('<d', marker[0]))
        self._pack_positions = struct.Struct(f'<{len(names)}d').pack_into
        self.delivered = {}
        self.called = {}
        subscription = self.node.create_subscription(
            PoseStamped, '/scrpe_node/corrected_pose', self._on_pose,
            QoSProfile(depth=1000, reliability=RELIABLE), raw=True)
        # Message info (the reception timestamp) with a one-argument callback: rclpy
        # 7.1's EventsExecutor hands (message, info) over as one tuple.
        subscription._callback_type = Subscription.CallbackType.WithMessageInfo
        # The node writes only the outputs somebody subscribes to; --all-outputs
        # subscribes to the other three too (as bytes, dropped), the full cost.
        self.others = [
            self.node.create_subscription(kind, f'/scrpe_node/{topic}', lambda raw: None,
                                          QoSProfile(depth=1000, reliability=RELIABLE),
                                          raw=True)
            for topic, kind in OTHER_OUTPUTS] if listen_all else []
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spinning = True
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._spinner.start()

    def _spin(self):
        while self._spinning:
            self.executor.spin_once(timeout_sec=0.05)

    def _on_pose(self, pair, info=None):
        now = time.time_ns()
        raw, info = pair if info is None else (pair, info)
        sec, nanosec = _STAMP.unpack_from(raw, 4)
        stamp = sec * 1_000_000_000 + nanosec
        self.called[stamp] = now
        self.delivered[stamp] = info['received_timestamp']

    def clear(self):
        self.delivered.clear()
        self.called.clear()

    def publish(self, t: float) -> int:
        """Publish the joint state of time ``t``; return its stamp (ns)."""
        buffer = self._template
        self._pack_positions(buffer, self._positions,
                             *[0.6 * math.sin(0.7 * t + 0.5 * i) for i in range(self.dof)])
        now = time.time_ns()
        _STAMP.pack_into(buffer, 4, now // 1_000_000_000, now % 1_000_000_000)
        self.publisher.publish(bytes(buffer))
        return now

    def drive(self, rate: float, duration: float) -> list:
        """Publish at ``rate`` Hz on absolute deadlines; return the stamps sent."""
        sent = []
        period = 1.0 / rate
        start = time.perf_counter()
        for k in range(int(round(rate * duration))):
            delay = start + k * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            sent.append(self.publish(k * period))
        return sent

    def close(self):
        self._spinning = False
        self._spinner.join()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_node(args, cache_dir: str, domain: int) -> subprocess.Popen:
    if args.relay:
        command = [sys.executable, os.path.join(ROOT, 'benchmarks', 'rclpy_relay.py')]
    else:
        command = [os.path.join(ROOT, '.venv', 'bin', 'scrpe_node')]
    command += ['--ros-args', '-p', f'robot:={args.robot}', '-p', f'order:={args.order}',
                '-p', f'cache_dir:={cache_dir}', '-p', 'status_period:=5.0',
                '-p', f'qos_depth:={args.qos_depth}']
    if args.errors:
        command += ['-p', f'errors_file:={args.errors}']
    for setting in args.param:
        command += ['-p', setting]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL if args.quiet else None)


def thread_cpu(pid: int) -> dict:
    """CPU seconds (user + system) so far of each thread of a process, by thread name."""
    out = {}
    tick = os.sysconf('SC_CLK_TCK')
    try:
        tasks = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return out
    for task in tasks:
        try:
            with open(f'/proc/{pid}/task/{task}/comm') as stream:
                name = stream.read().strip()
            with open(f'/proc/{pid}/task/{task}/stat') as stream:
                fields = stream.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        # The main thread carries the process name; Fast DDS names its threads dds.*
        # (dds.shm.PORT, dds.ev.N, ...); Python's own threads carry the process name.
        if task == str(pid):
            name = 'main (Python)'
        elif name.startswith('dds.'):
            name = '.'.join(name.split('.')[:2])
        else:
            name = 'other'
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


def stop_node(process: subprocess.Popen) -> None:
    process.terminate()
    try:
        process.wait(20)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def start_and_wait(args, driver: Driver, cache_dir: str):
    """Start the node; return it and the seconds until its first corrected pose."""
    driver.clear()
    start = time.perf_counter()
    process = start_node(args, cache_dir, args.domain)
    try:
        while not driver.delivered:
            if process.poll() is not None:
                raise SystemExit(f'the node exited with status {process.returncode}')
            if time.perf_counter() - start > 120:
                raise SystemExit('no corrected pose within 120 s')
            driver.publish(0.0)
            time.sleep(0.01)
    except BaseException:
        stop_node(process)
        raise
    return process, time.perf_counter() - start


def drive_once(args, driver: Driver, process: subprocess.Popen) -> dict:
    """Drive a started node once; return what came back and what it cost."""
    time.sleep(SETTLE_S)
    driver.clear()
    before = thread_cpu(process.pid)
    start = time.perf_counter()
    sent = driver.drive(args.rate, args.duration)
    time.sleep(1.0)
    after = thread_cpu(process.pid)
    wall = time.perf_counter() - start
    received = [s for s in sent if s in driver.delivered]
    threads = {name: after[name] - before.get(name, 0.0) for name in after}
    return {
        'sent': len(sent), 'received': len(received), 'threads': threads, 'wall': wall,
        'cpu': sum(threads.values()),
        'delivery': np.array([driver.delivered[s] - s for s in received]) * 1e-6,
        'callback': np.array([driver.called[s] - s for s in received]) * 1e-6}


def percentiles(latencies: np.ndarray) -> str:
    p50, p90, p99 = np.percentile(latencies, [50, 90, 99])
    return (f'p50 {p50:.3f}, p90 {p90:.3f}, p99 {p99:.3f}, max {latencies.max():.3f} '
            f'ms')


def report(run: dict) -> None:
    if not run['received']:
        print(f'sent {run["sent"]}, nothing came back')
        return
    per_state = run['cpu'] / run['received'] * 1e6
    split = ', '.join(f'{name} {seconds / run["received"] * 1e6:.0f}'
                      for name, seconds in sorted(run['threads'].items(),
                                                  key=lambda item: -item[1])
                      if seconds > 0)
    print(f'  sent {run["sent"]}, received {run["received"]}, dropped '
          f'{run["sent"] - run["received"]}; CPU {per_state:.0f} us per state '
          f'({run["cpu"] / run["wall"] * 100:.0f} % of one core; by thread: '
          f'{split} us)')
    print(f'  latency to delivery: {percentiles(run["delivery"])}')
    print(f'  latency to callback: {percentiles(run["callback"])}')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--robot', default='puma600')
    parser.add_argument('--errors', default=os.path.join(ROOT, 'config', 'errors',
                                                         'puma600.yaml'))
    parser.add_argument('--order', type=int, default=2)
    parser.add_argument('--rate', type=float, default=1000.0, help='Hz')
    parser.add_argument('--duration', type=float, default=10.0, help='s')
    parser.add_argument('--runs', type=int, default=1,
                        help='driven runs, each on a fresh warm start (default 1)')
    parser.add_argument('--domain', type=int, default=50)
    parser.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='one more node parameter (repeatable), e.g. marker_rate:=0')
    parser.add_argument('--qos-depth', type=int, default=10,
                        help="the node's joint_states history depth")
    parser.add_argument('--all-outputs', action='store_true',
                        help='subscribe to all four outputs, not only corrected_pose')
    parser.add_argument('--relay', action='store_true',
                        help='measure a bare rclpy relay (benchmarks/rclpy_relay.py) '
                             'instead of scrpe_node')
    parser.add_argument('--quiet', action='store_true', help="hide the node's log")
    args = parser.parse_args(argv)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    robot = load_robot(resolve(args.robot, 'robots'))
    name = 'rclpy relay' if args.relay else f'scrpe_node {robot.name} order {args.order}'
    name += ', all four outputs subscribed' if args.all_outputs else ''
    driver = Driver(robot.joint_names, args.domain, args.all_outputs)
    runs = []
    try:
        with tempfile.TemporaryDirectory(prefix='scrpe_cache_') as cache_dir:
            process, cold = start_and_wait(args, driver, cache_dir)
            warm = []
            for _ in range(WARM_STARTS):
                stop_node(process)
                process, seconds = start_and_wait(args, driver, cache_dir)
                warm.append(seconds)
            print(f'{name}: start-up to first corrected pose {cold:.2f} s cold, warm '
                  f'(cache) {" ".join(f"{w:.2f}" for w in warm)} s')
            print(f'{args.rate:g} Hz for {args.duration:g} s, {args.runs} run(s):')
            try:
                for k in range(args.runs):
                    if k:
                        stop_node(process)
                        process, _ = start_and_wait(args, driver, cache_dir)
                    runs.append(drive_once(args, driver, process))
                    report(runs[-1])
            finally:
                stop_node(process)
    finally:
        driver.close()
    done = [run for run in runs if run['received']]
    if len(done) > 1:
        cpu = [run['cpu'] / run['received'] * 1e6 for run in done]
        p99 = [np.percentile(run['delivery'], 99) for run in done]
        p99_callback = [np.percentile(run['callback'], 99) for run in done]
        p50 = [np.percentile(run['delivery'], 50) for run in done]
        print(f'over {len(done)} runs: CPU per state {min(cpu):.0f}-{max(cpu):.0f} us '
              f'(median {np.median(cpu):.0f}); p99 to delivery {min(p99):.2f}-'
              f'{max(p99):.2f} ms (median {np.median(p99):.2f}); p99 to callback '
              f'{min(p99_callback):.2f}-{max(p99_callback):.2f} ms (median '
              f'{np.median(p99_callback):.2f}); p50 to delivery {min(p50):.2f}-'
              f'{max(p50):.2f} ms; dropped '
              f'{sum(run["sent"] - run["received"] for run in runs)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

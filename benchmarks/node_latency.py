"""
Latency and start-up of ``scrpe_node`` over real DDS (not a test: prints figures).

    .venv/bin/python benchmarks/node_latency.py [--robot puma600] [--rate 1000]
                                                [--duration 10] [--domain 50]

1. Starts the node four times with the same fresh cache directory and measures the
   time from process start to the first ``~/corrected_pose`` received (joint states
   are published at 100 Hz meanwhile): the first start fills the cache, the others
   are warm start-ups.
2. Drives the warm node with joint states at ``--rate`` Hz for ``--duration`` s
   (best effort, like a driver) and reports the states received back on
   ``~/corrected_pose`` and the latency publish -> receipt (the header stamp is the
   publish time on the system clock, read again on receipt), and the node's CPU
   time per state (from /proc).

Targets: nothing dropped at 1 kHz, p99 <= 2 ms, warm start-up <= 1 s.
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile
import threading
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from scrpe_ros.resources import resolve
from scrpe_ros.robot import load_robot
from sensor_msgs.msg import JointState

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: Warm starts measured (the last one is then driven).
WARM_STARTS = 3


def stamp_now() -> Time:
    now = time.time_ns()
    return Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)


class Driver:
    """Publishes joint states, records when each corrected pose comes back."""

    def __init__(self, names, domain: int):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('scrpe_latency', context=self.context)
        self.names = list(names)
        self.publisher = self.node.create_publisher(JointState, 'joint_states',
                                                    qos_profile_sensor_data)
        self.received = {}
        self.node.create_subscription(
            PoseStamped, '/scrpe_node/corrected_pose', self._on_pose,
            QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spinning = True
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._spinner.start()

    def _spin(self):
        while self._spinning:
            self.executor.spin_once(timeout_sec=0.05)

    def _on_pose(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.received[stamp] = time.time_ns()

    def publish(self, t: float) -> int:
        q = [0.6 * math.sin(0.7 * t + 0.5 * i) for i in range(len(self.names))]
        msg = JointState(name=self.names, position=q)
        msg.header.stamp = stamp_now()
        self.publisher.publish(msg)
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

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
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_node(args, cache_dir: str, domain: int) -> subprocess.Popen:
    command = [os.path.join(ROOT, '.venv', 'bin', 'scrpe_node'), '--ros-args',
               '-p', f'robot:={args.robot}', '-p', f'order:={args.order}',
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


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (Linux /proc), NaN elsewhere."""
    try:
        with open(f'/proc/{pid}/stat') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def stop_node(process: subprocess.Popen) -> None:
    process.terminate()
    try:
        process.wait(20)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def start_and_wait(args, driver: Driver, cache_dir: str):
    """Start the node; return it and the seconds until its first corrected pose."""
    driver.received.clear()
    start = time.perf_counter()
    process = start_node(args, cache_dir, args.domain)
    try:
        while not driver.received:
            if process.poll() is not None:
                raise SystemExit(f'scrpe_node exited with status {process.returncode}')
            if time.perf_counter() - start > 120:
                raise SystemExit('no corrected pose within 120 s')
            driver.publish(0.0)
            time.sleep(0.01)
    except BaseException:
        stop_node(process)
        raise
    return process, time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--robot', default='puma600')
    parser.add_argument('--errors', default=os.path.join(ROOT, 'config', 'errors',
                                                         'puma600.yaml'))
    parser.add_argument('--order', type=int, default=2)
    parser.add_argument('--rate', type=float, default=1000.0, help='Hz')
    parser.add_argument('--duration', type=float, default=10.0, help='s')
    parser.add_argument('--domain', type=int, default=50)
    parser.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='one more node parameter (repeatable), e.g. marker_rate:=0')
    parser.add_argument('--qos-depth', type=int, default=10,
                        help="the node's joint_states history depth")
    parser.add_argument('--quiet', action='store_true', help="hide the node's log")
    args = parser.parse_args(argv)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    robot = load_robot(resolve(args.robot, 'robots'))
    driver = Driver(robot.joint_names, args.domain)
    try:
        with tempfile.TemporaryDirectory(prefix='scrpe_cache_') as cache_dir:
            process, cold = start_and_wait(args, driver, cache_dir)
            warm = []
            for _ in range(WARM_STARTS):
                stop_node(process)
                process, seconds = start_and_wait(args, driver, cache_dir)
                warm.append(seconds)
            try:
                time.sleep(0.5)
                driver.received.clear()
                cpu_before = cpu_seconds(process.pid)
                sent = driver.drive(args.rate, args.duration)
                time.sleep(1.0)
                cpu = cpu_seconds(process.pid) - cpu_before
            finally:
                stop_node(process)
    finally:
        driver.close()
    latencies = np.array([driver.received[s] - s for s in sent if s in driver.received])
    latencies = latencies * 1e-6
    print(f'scrpe_node {robot.name} order {args.order}: start-up to first corrected '
          f'pose {cold:.2f} s cold, warm (cache) {" ".join(f"{w:.2f}" for w in warm)} s')
    print(f'{args.rate:g} Hz for {args.duration:g} s: sent {len(sent)}, received '
          f'{len(latencies)}, dropped {len(sent) - len(latencies)}')
    if len(latencies):
        print(f'node CPU {cpu / len(latencies) * 1e6:.0f} us per state '
              f'({cpu / (args.duration + 1.0) * 100:.0f} % of one core)')
        p50, p90, p99 = np.percentile(latencies, [50, 90, 99])
        print(f'latency publish -> receipt: p50 {p50:.3f} ms, p90 {p90:.3f} ms, '
              f'p99 {p99:.3f} ms, max {latencies.max():.3f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Digests of what ``scrpe bag`` writes (bags and CSV), to compare two checkouts.

Run it in each checkout (from its root) into a directory of its own, then compare the
printed tables, or the files with ``cmp`` (they are written deterministically):

    .venv/bin/python benchmarks/output_digests.py /tmp/digests_here
"""

import hashlib
import os
import shutil
import sys

from rosbags.rosbag2 import Reader
from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
from scrpe_ros.cli import main as cli_main
from scrpe_ros.model.robot_file import load_robot

#: Robot, extra arguments: errors from a file, a frame of its own, a robot file's frame.
CASES = (('planar3', ['--errors', 'planar3']), ('puma600', ['--base-frame', 'world']),
         ('ur5e', []))


def main(out: str) -> None:
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    print(f'{"robot":8} {"storage":8} {"messages":16} {"csv":16}')
    for name, extra in CASES:
        robot = load_robot(os.path.join('config', 'robots', name + '.yaml'))
        for storage in ('sqlite3', 'mcap'):
            source = os.path.join(out, f'{name}_{storage}_in')
            write_joint_state_bag(source, synthetic_joint_states(
                robot.joint_names, 9000, rate_hz=200.0, amplitude=2.5, bad_every=7,
                seed=4), storage=storage)
            target = os.path.join(out, f'{name}_{storage}_out')
            status = cli_main(['bag', source, '--robot', name, '--output', target, '--csv',
                               target + '.csv', '--no-cache'] + extra)
            assert status == 0
            digest = hashlib.sha256()
            with Reader(target) as reader:
                digest.update(repr([(c.topic, c.msgtype) for c in reader.connections])
                              .encode())
                for connection, time, raw in reader.messages():
                    digest.update(f'{connection.topic} {time}'.encode() + bytes(raw))
            with open(target + '.csv', 'rb') as stream:
                csv = hashlib.sha256(stream.read()).hexdigest()
            print(f'{name:8} {storage:8} {digest.hexdigest()[:16]} {csv[:16]}')


if __name__ == '__main__':
    main(sys.argv[1])

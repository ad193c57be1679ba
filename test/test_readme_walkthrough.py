"""
The README's ROS calibration walk-through runs as written and prints what it shows.

Its code blocks are taken from README.md (the section "Walk-through: calibrating a ROS
robot"), run in order in a temporary directory that sees the checkout's config/ and
.venv/, and every output line the README shows (all but ``...``) must be printed. The
last step needs a running node; test/test_node_client.py covers update-errors.
"""

import os
import re
import shlex
import subprocess

from conftest import ROOT
import pytest

pytestmark = pytest.mark.slow

SECTION = '#### Walk-through: calibrating a ROS robot'


def walkthrough_blocks():
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as stream:
        text = stream.read()
    start = text.index(SECTION)
    end = text.index('\n#### ', start + len(SECTION))
    return [re.sub(r'^ {3}', '', block, flags=re.M)
            for block in re.findall(r'```\n(.*?)```', text[start:end], flags=re.S)]


def steps(block):
    """(command, shown output lines) pairs of a block: `$ ` lines or plain commands."""
    lines = block.splitlines()
    if not any(line.startswith('$ ') for line in lines):
        return [(block, [])]
    out = []
    for line in lines:
        if line.startswith('$ '):
            out.append((line[2:], []))
        elif line.strip() and line.strip() != '...':
            out[-1][1].append(line)
    return out


def test_the_ros_calibration_walkthrough_runs_as_written(tmp_path):
    for name in ('config', '.venv'):
        os.symlink(os.path.join(ROOT, name), tmp_path / name)
    env = dict(os.environ, PATH=os.path.join(ROOT, '.venv', 'bin') + os.pathsep
               + os.environ['PATH'], XDG_CACHE_HOME=str(tmp_path / 'cache'))
    ran = 0
    for block in walkthrough_blocks():
        for command, shown in steps(block):
            if 'scrpe_node' in command:
                continue        # needs a running node: test_node_client.py
            result = subprocess.run(command, shell=True, cwd=tmp_path, env=env,
                                    capture_output=True, text=True, timeout=300)
            assert result.returncode == 0, f'{command}\n{result.stderr}'
            printed = result.stdout.splitlines()
            for line in shown:
                assert line in printed, f'{shlex.split(command)[:2]}: {line!r} not in\n' \
                    + result.stdout
            ran += 1
    assert ran == 7
    assert (tmp_path / 'ur5e_calibrated.urdf').exists()

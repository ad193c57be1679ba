"""
The README's tour and the ROS calibration walk-through run as written.

They print what they show, and every link of README.md and docs/ leads to a file and
a heading that exist.

The code blocks of a section are run in order in a temporary directory that sees the
checkout's config/, test/ and .venv/, and every output line shown (all but ``...``)
must be printed. Blocks that need a running node are left to test/ros/test_node*.py.
"""

import os
import re
import subprocess

from conftest import ROOT
import pytest

pytestmark = pytest.mark.slow

DOCUMENTS = ['README.md'] + [os.path.join('docs', n) for n in
                             sorted(os.listdir(os.path.join(ROOT, 'docs')))]


def section(path, heading):
    with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
        text = stream.read()
    start = text.index(heading)
    level = heading.split()[0]
    end = min([text.index(f'\n{h} ', start + len(heading))
               for h in ('#' * k for k in range(1, len(level) + 1))
               if f'\n{h} ' in text[start + len(heading):]] or [len(text)])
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


def run_blocks(blocks, directory):
    for name in ('config', 'test', '.venv'):
        os.symlink(os.path.join(ROOT, name), directory / name)
    env = dict(os.environ, PATH=os.path.join(ROOT, '.venv', 'bin') + os.pathsep
               + os.environ['PATH'], XDG_CACHE_HOME=str(directory / 'cache'))
    ran = 0
    for block in blocks:
        for command, shown in steps(block):
            if 'scrpe_node' in command or command.startswith('make '):
                continue        # a running node: test_node*.py; make run: the node
            result = subprocess.run(command, shell=True, cwd=directory, env=env,
                                    capture_output=True, text=True, timeout=300)
            assert result.returncode == 0, f'{command}\n{result.stderr}'
            printed = result.stdout.splitlines()
            for line in shown:
                assert line in printed, f'{command[:60]}: {line!r} not in\n{result.stdout}'
            ran += 1
    return ran


def test_the_readme_tour_runs_as_written(tmp_path):
    ran = run_blocks(section('README.md', '## A five-minute tour'), tmp_path)
    assert ran == 5
    assert (tmp_path / 'tiago_calibrated.urdf').exists()


def test_the_ros_calibration_walkthrough_runs_as_written(tmp_path):
    blocks = section(os.path.join('docs', 'calibration.md'),
                     '#### Walk-through: calibrating a ROS robot')
    assert run_blocks(blocks, tmp_path) == 7
    assert (tmp_path / 'ur5e_calibrated.urdf').exists()


def test_the_readme_python_api_runs_as_written(tmp_path):
    """The example prints what the README shows, and that is the exact perturbed pose."""
    import numpy as np
    from scrpe_ros.kinematics import exact_pose
    from scrpe_ros.robot import load_robot
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as stream:
        text = stream.read()
    text = text[text.index('## Python API'):]
    code, shown = re.search(r'```python\n(.*?)```\n\nprints\n\n```\n(.*?)```', text,
                            re.S).groups()
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / 'cache'))
    done = subprocess.run([os.path.join(ROOT, '.venv', 'bin', 'python'), '-c', code],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout == shown
    # An independent reference: the exact pose with those errors, to the printed digits.
    robot = load_robot(os.path.join(ROOT, 'config', 'robots', 'puma600.yaml'))
    q, errors = np.radians([10, 20, 30, 40, 50, 60]), np.full((6, 5), 1e-3)
    change = exact_pose(robot, q, errors) - exact_pose(robot, q)
    printed = [float(x) for x in shown.splitlines()[0].split('[')[1].rstrip(']').split()]
    assert np.abs(np.array(printed) - change[:3, 3] * 1e3).max() < 2e-4
    assert float(shown.splitlines()[1].split()[0]) == pytest.approx(
        np.linalg.norm(change[:3, 3]) * 1e3, abs=2e-4)


def anchor(heading: str) -> str:
    """Return GitHub's anchor of a heading: lower case, punctuation out, spaces to dashes."""
    return re.sub(r'[^\w\- ]', '', heading.strip('# ').strip().lower()).replace(' ', '-')


def test_every_link_of_the_documents_resolves():
    headings = {}
    for path in DOCUMENTS:
        with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
            headings[path] = {anchor(line) for line in stream.read().splitlines()
                              if line.startswith('#')}
    checked = 0
    for path in DOCUMENTS:
        with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
            text = stream.read()
        for target in re.findall(r'\]\(([^)\s]+)\)', text):
            if '://' in target:
                continue
            file, _, fragment = target.partition('#')
            resolved = os.path.normpath(os.path.join(os.path.dirname(path), file)) \
                if file else path
            assert os.path.exists(os.path.join(ROOT, resolved)), f'{path}: {target}'
            if fragment:
                assert fragment in headings.get(resolved, set()), f'{path}: {target}'
            checked += 1
    assert checked > 30

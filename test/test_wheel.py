# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A pip user's install: a platform wheel of a clean copy, in a fresh venv without ROS.

The tracked files are copied (what a clean clone holds), ``pip wheel`` builds them with
pyproject.toml's build requirements (numpy's headers for the native path), and the wheel
goes into a new venv with its dependencies and nothing of ROS. From a directory outside
the checkout, with an empty model cache, every offline command must then give what the
checkout gives: the paper's figures, the README's bag and calibration lines.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile

from conftest import ROOT
import pytest

pytestmark = pytest.mark.slow

#: Time for pip (a wheel build, then an install that fetches the dependencies).
PIP_TIMEOUT = 900


def tracked_files():
    listed = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True)
    if listed.returncode != 0:
        pytest.skip('not a git checkout: no clean copy to build')
    return [p for p in listed.stdout.decode().split('\0') if p]


@pytest.fixture(scope='module')
def fresh(tmp_path_factory):
    """(venv bin directory, wheel path) of a wheel built from a clean copy, installed."""
    if shutil.which('cc', path=sysconfig.get_config_var('BINDIR') + os.pathsep
                    + os.environ.get('PATH', '')) is None:
        pytest.skip('no C compiler: the wheel would be the pure-Python one')
    top = tmp_path_factory.mktemp('wheel')
    source = top / 'scrpe_ros'
    for relative in tracked_files():
        if os.path.exists(os.path.join(ROOT, relative)):
            (source / relative).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(os.path.join(ROOT, relative), source / relative)
    built = subprocess.run([sys.executable, '-m', 'pip', 'wheel', '--no-deps', '-w',
                            str(top / 'dist'), str(source)],
                           capture_output=True, text=True, timeout=PIP_TIMEOUT)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    (wheel,) = (top / 'dist').iterdir()
    venv = top / 'venv'
    subprocess.run([getattr(sys, '_base_executable', sys.executable), '-m', 'venv',
                    str(venv)], check=True, timeout=120)
    installed = subprocess.run([str(venv / 'bin' / 'python'), '-m', 'pip', 'install',
                                '--quiet', str(wheel)],
                               capture_output=True, text=True, timeout=PIP_TIMEOUT)
    assert installed.returncode == 0, installed.stdout[-3000:] + installed.stderr[-3000:]
    return venv / 'bin', wheel


def test_the_wheel_is_a_platform_wheel_with_the_native_path_and_the_shipped_files(fresh):
    _, wheel = fresh
    assert not wheel.name.endswith('-none-any.whl'), wheel.name
    assert f'-cp{sys.version_info.major}{sys.version_info.minor}-' in wheel.name
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.startswith('scrpe_ros/evaluation/_native') and n.endswith('.so') for n in names)
    data = 'scrpe_ros-{}.data/data/share/scrpe_ros/'.format(wheel.name.split('-')[1])
    for relative in ('config/robots/puma600.yaml', 'config/errors/planar3.yaml',
                     'config/urdf/ur5e.urdf', 'package.xml'):
        assert data + relative in names, relative
    assert not any(n.startswith(('test/', 'benchmarks/')) for n in names)


def run(bin_dir, argv, cwd, cache):
    hidden = ('PYTHON', 'AMENT', 'ROS_')
    env = {k: v for k, v in os.environ.items() if not k.startswith(hidden)}
    env.update(XDG_CACHE_HOME=str(cache), PATH=str(bin_dir) + os.pathsep + env['PATH'])
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)
    return done.returncode, done.stdout, done.stderr


@pytest.fixture
def elsewhere(tmp_path):
    """Return a directory outside the checkout holding only the data the examples read."""
    work = tmp_path / 'work'
    for name in ('planar3_joint_states', 'tiago'):
        shutil.copytree(os.path.join(ROOT, 'test', 'data', name), work / 'data' / name)
    return work


def test_without_ros_the_native_path_runs_and_shipped_robots_are_found(fresh, elsewhere):
    bin_dir, _ = fresh
    code = ('import importlib.util, scrpe_ros, scrpe_ros.evaluation._native\n'
            'assert importlib.util.find_spec("rclpy") is None, "ROS leaked in"\n'
            'model = scrpe_ros.load_model(scrpe_ros.load_robot("puma600"), order=2)\n'
            'print(model.backend, scrpe_ros.__file__)')
    status, out, err = run(bin_dir, [str(bin_dir / 'python'), '-c', code], elsewhere,
                           elsewhere / 'cache')
    assert status == 0, err
    backend, location = out.split()
    assert backend == 'native' and not location.startswith(ROOT), out


def test_every_offline_command_gives_the_checkouts_answer(fresh, elsewhere):
    bin_dir, _ = fresh
    checkout_bin = os.path.dirname(sys.executable)
    tiago = 'data/tiago/'
    commands = [
        ['evaluate', 'planar3', '--joints', '40', '20', '-70', '--errors', 'planar3'],
        ['derive', 'planar3', '--order', '1'],
        ['bag', 'planar3', 'data/planar3_joint_states', '--errors', 'planar3',
         '--output', 'OUT/planar3_corrected'],
        ['import-urdf', tiago + 'tiago_arm_chain.urdf', '--base', 'base_footprint',
         '--tip', 'wrist_ft_tool_link', '--output', 'OUT/tiago.yaml'],
        ['identify', 'OUT/tiago.yaml', tiago + 'qualisys_2021-11-30_static_postures.csv',
         '--point-columns', 'x1', 'y1', 'z1', '--estimate-base', '--estimate-tool',
         '--output', 'OUT/tiago_errors.yaml', '--output-robot', 'OUT/tiago_cell.yaml',
         '--validate',
         tiago + 'qualisys_2021-11-26_static_postures.csv'],
        ['export-urdf', tiago + 'tiago_arm_chain.urdf', '--base', 'base_footprint',
         '--tip', 'wrist_ft_tool_link', '--errors', 'OUT/tiago_errors.yaml',
         '--output', 'OUT/tiago_calibrated.urdf'],
    ]
    answers = {}
    for side, directory in (('wheel', bin_dir), ('checkout', checkout_bin)):
        (elsewhere / side).mkdir()
        for argv in commands:
            argv = [a.replace('OUT/', side + '/') for a in argv]
            status, out, err = run(directory, [os.path.join(directory, 'scrpe')] + argv,
                                   elsewhere, elsewhere / ('cache-' + side))
            assert status == 0, (side, argv, err)
            answers.setdefault(argv[0], []).append(
                (out + err).replace(side + '/', 'OUT/'))
    for command, (wheel, checkout) in answers.items():
        assert wheel == checkout, command
    # The figures the README and the paper give.
    assert 'position error:    0.26201 inch\norientation error: 0.327299 deg' \
        in answers['evaluate'][0]
    assert answers['bag'][0].startswith('processed 56; skipped 4 ')
    assert ('qualisys_2021-11-26_static_postures.csv (62 rows): position RMS 0.00487475 '
            '-> 0.00308209 m') in answers['identify'][0]
    assert (elsewhere / 'wheel' / 'tiago_calibrated.urdf').read_text() == \
        (elsewhere / 'checkout' / 'tiago_calibrated.urdf').read_text()

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The package builds with colcon and installs where ROS 2 tools look for it.

A copy of the checkout goes into a temporary workspace's src/; ``colcon build`` (the
venv's colcon, so the venv's Python) installs it, and the installed ``scrpe_node``
runs against the installed share/ files. ``colcon build --symlink-install`` links the
sources instead, and ``colcon test`` runs the package's tests (a few files: the whole
suite runs in ``make test``), which ``colcon test-result`` then counts.
"""

import os
import shutil
import subprocess
import sys

from conftest import free_domain, ROOT
import pytest

pytestmark = pytest.mark.slow

VENV_BIN = os.path.join(ROOT, '.venv', 'bin')
COLCON = shutil.which('colcon', path=VENV_BIN + os.pathsep + os.environ.get('PATH', ''))
SKIPPED = ('.venv', '.git', 'build', 'install', 'log', '__pycache__', '*.egg-info',
           '.pytest_cache', '*.tmp')


def colcon(workspace, *argv, timeout=300):
    """Run colcon in ``workspace``; return (status, stdout + stderr)."""
    env = dict(os.environ, PATH=VENV_BIN + os.pathsep + os.environ.get('PATH', ''))
    env.pop('PYTHONPATH', None)
    done = subprocess.run([COLCON] + list(argv), cwd=workspace, env=env,
                          capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout + done.stderr


def workspace_with_a_copy(tmp_path_factory, name):
    if COLCON is None:
        pytest.skip('colcon is not installed (pip install colcon-common-extensions)')
    workspace = tmp_path_factory.mktemp(name)
    shutil.copytree(ROOT, workspace / 'src' / 'scrpe_ros',
                    ignore=shutil.ignore_patterns(*SKIPPED))
    return workspace


@pytest.fixture(scope='module')
def installed(tmp_path_factory):
    workspace = workspace_with_a_copy(tmp_path_factory, 'colcon_ws')
    status, output = colcon(workspace, 'build', '--base-paths', str(workspace / 'src'),
                            '--build-base', str(workspace / 'build'),
                            '--install-base', str(workspace / 'install'))
    assert status == 0, output
    return workspace / 'install' / 'scrpe_ros'


def test_symlink_install_links_the_sources_and_colcon_test_runs_the_tests(
        tmp_path_factory):
    workspace = workspace_with_a_copy(tmp_path_factory, 'colcon_symlink_ws')
    status, output = colcon(workspace, 'build', '--symlink-install')
    assert status == 0, output
    install = workspace / 'install' / 'scrpe_ros'
    source = workspace / 'src' / 'scrpe_ros'
    # The package and the share/ files are the sources themselves, not copies.
    link = install / 'share' / 'scrpe_ros' / 'config' / 'robots' / 'puma600.yaml'
    assert link.is_symlink() and link.resolve() == (source / 'config' / 'robots' /
                                                    'puma600.yaml').resolve()
    (egg_link,) = (install / 'lib').glob('python*/site-packages/scrpe*ros.egg-link')
    assert egg_link.read_text().splitlines()[0] == str(workspace / 'build' / 'scrpe_ros')
    assert (workspace / 'build' / 'scrpe_ros' / 'scrpe_ros').resolve() == \
        (source / 'scrpe_ros').resolve()
    for name in ('scrpe', 'scrpe_node', 'scrpe_lifecycle_node', 'scrpe_demo'):
        assert os.access(install / 'lib' / 'scrpe_ros' / name, os.X_OK), name
    status, output = colcon(workspace, 'test', '--packages-select', 'scrpe_ros',
                            '--pytest-args', 'test/test_release.py',
                            'test/model/test_robot.py', timeout=600)
    assert status == 0, output
    status, output = colcon(workspace, 'test-result', '--all', '--verbose')
    assert status == 0, output
    summary = output.strip().splitlines()[-1]
    counts = dict(reversed(part.split()) for part in
                  summary.removeprefix('Summary: ').split(', '))
    assert int(counts['tests']) >= 10 and counts['errors'] == '0' and \
        counts['failures'] == '0', output


def site_packages(prefix) -> str:
    version = f'python{sys.version_info.major}.{sys.version_info.minor}'
    return str(prefix / 'lib' / version / 'site-packages')


def test_the_layout_ros_tools_expect(installed):
    for name in ('scrpe_node', 'scrpe_demo', 'scrpe'):
        script = installed / 'lib' / 'scrpe_ros' / name
        assert script.is_file() and os.access(script, os.X_OK), name
    marker = installed / 'share' / 'ament_index' / 'resource_index' / 'packages'
    assert (marker / 'scrpe_ros').is_file()
    share = installed / 'share' / 'scrpe_ros'
    assert (share / 'package.xml').read_text() == open(
        os.path.join(ROOT, 'package.xml')).read()
    for relative in ('config/robots/puma600.yaml', 'config/errors/puma600.yaml',
                     'config/scrpe_node.yaml', 'launch/scrpe.launch.py'):
        assert (share / relative).read_text() == open(os.path.join(ROOT, relative)).read()
    module = os.path.join(site_packages(installed), 'scrpe_ros', 'ros', 'node.py')
    assert open(module).read() == open(os.path.join(ROOT, 'scrpe_ros', 'ros', 'node.py')).read()


def test_the_installed_node_reads_the_installed_share(installed):
    """A shipped name resolves through the ament index to the installed config/."""
    env = dict(os.environ, AMENT_PREFIX_PATH=str(installed),
               PYTHONPATH=site_packages(installed), ROS_DOMAIN_ID=str(free_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    run = subprocess.run(
        [str(installed / 'lib' / 'scrpe_ros' / 'scrpe_node'), '--ros-args',
         '-p', 'robot:=puma600', '-p', 'errors_file:=planar3'],
        env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    expected = os.path.join(str(installed), 'share', 'scrpe_ros', 'config', 'errors',
                            'planar3.yaml')
    assert run.stderr.strip() == (f'scrpe_node: error: {expected}: errors: has 3 rows, '
                                  "the robot 'puma600' has 6 joints")

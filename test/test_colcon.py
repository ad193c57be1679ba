"""
The package builds with colcon and installs where ROS 2 tools look for it.

A copy of the checkout goes into a temporary workspace's src/; ``colcon build`` (the
venv's colcon, so the venv's Python) installs it, and the installed ``scrpe_node``
runs against the installed share/ files.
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


@pytest.fixture(scope='module')
def installed(tmp_path_factory):
    if COLCON is None:
        pytest.skip('colcon is not installed (pip install colcon-common-extensions)')
    workspace = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(ROOT, workspace / 'src' / 'scrpe_ros',
                    ignore=shutil.ignore_patterns(*SKIPPED))
    env = dict(os.environ, PATH=VENV_BIN + os.pathsep + os.environ.get('PATH', ''))
    build = subprocess.run(
        [COLCON, 'build', '--base-paths', str(workspace / 'src'),
         '--build-base', str(workspace / 'build'),
         '--install-base', str(workspace / 'install')],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    return workspace / 'install' / 'scrpe_ros'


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

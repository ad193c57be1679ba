# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Build script and metadata of the scrpe_ros ament_python package.

colcon (ament_python) and pip (through pyproject.toml's [build-system]) both run it: the
optional C extension, the files ROS tools find under share/scrpe_ros (which a plain pip
install finds the shipped robots by too), and the version written once in the package.
"""

from glob import glob
import os
import re

from setuptools import Extension, find_packages, setup

PACKAGE = 'scrpe_ros'


def package_version() -> str:
    """Return scrpe_ros.__version__, read from scrpe_ros/_version.py (where it is written)."""
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, PACKAGE, '_version.py'), encoding='utf-8') as stream:
        return re.search(r"^__version__ = '([^']+)'", stream.read(), re.M).group(1)


def long_description() -> str:
    """README.md, the wheel's description (absent in colcon's build directory: empty)."""
    path = os.path.join(os.path.dirname(os.path.realpath(__file__)), 'README.md')
    if not os.path.exists(path):
        return ''
    with open(path, encoding='utf-8') as stream:
        return stream.read()


def native_extensions():
    """
    Return the optional C register machine of the compiled model (scrpe_ros/evaluation/_native.c).

    Optional: where it cannot be built (no C compiler, no NumPy headers) the package
    installs without it and the Python path runs (docs/performance.md). No FMA
    contraction and no fast-math: the native path must give the Python path's numbers.
    """
    try:
        import numpy
    except ImportError:
        return []
    return [Extension(PACKAGE + '.evaluation._native',
                      [os.path.join(PACKAGE, 'evaluation', '_native.c')],
                      include_dirs=[numpy.get_include()], optional=True,
                      extra_compile_args=['-ffp-contract=off', '-fno-math-errno'])]


def config_files():
    """Every file under config/, installed under share/scrpe_ros/config/..."""
    entries = []
    for directory, _, files in os.walk('config'):
        if files:
            entries.append((os.path.join('share', PACKAGE, directory),
                            [os.path.join(directory, f) for f in sorted(files)]))
    return entries


setup(
    name=PACKAGE,
    version=package_version(),
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks']),
    ext_modules=native_extensions(),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ] + config_files(),
    # The Python packages the code imports (pins in requirements.txt); the ROS ones
    # (rclpy, the message packages, ament_index_python, xacro) come from package.xml,
    # and every offline command runs without them.
    install_requires=['sympy', 'symengine', 'numpy', 'pyyaml', 'matplotlib', 'rosbags',
                      'mcap', "backports.zstd; python_version < '3.14'"],
    # What the tests need beyond running; colcon test finds pytest here. ``cluster``:
    # dask.distributed, for ``scrpe bag ... --output-dir DIR --scheduler ADDRESS``.
    extras_require={'test': ['pytest', 'scipy', 'pin'],
                    'cluster': ['dask[distributed]', 'distributed']},
    zip_safe=False,
    author='scrpe_ros developers',
    maintainer='scrpe_ros maintainers',
    maintainer_email='scrpe-ros@users.noreply.github.com',
    url='https://github.com/scrpe-ros/scrpe_ros',
    project_urls={'Bug Tracker': 'https://github.com/scrpe-ros/scrpe_ros/issues',
                  'Changelog': 'https://github.com/scrpe-ros/scrpe_ros/blob/main/CHANGELOG.rst'},
    description='Symbolic robot pose-error models, online correction for ROS 2.',
    long_description=long_description(),
    long_description_content_type='text/markdown',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'scrpe = scrpe_ros.cli:main',
            'scrpe_demo = scrpe_ros.ros.demo:main',
            'scrpe_node = scrpe_ros.ros.node:main',
            'scrpe_lifecycle_node = scrpe_ros.ros.lifecycle_node:main',
        ],
    },
)

"""
Build script for the scrpe_ros ament_python package (the metadata is in pyproject.toml).

colcon (ament_python) and pip both run it: it adds the optional C extension, the files
ROS tools find under share/scrpe_ros (also what a plain pip install finds the shipped
robots by), and the version written once in scrpe_ros/__init__.py.
"""

from glob import glob
import os
import re

from setuptools import Extension, setup

PACKAGE = 'scrpe_ros'


def package_version() -> str:
    """Return scrpe_ros.__version__, read from the source (the one place it is written)."""
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, PACKAGE, '__init__.py'), encoding='utf-8') as stream:
        return re.search(r"^__version__ = '([^']+)'", stream.read(), re.M).group(1)


def native_extensions():
    """
    Return the optional C register machine of the compiled model (scrpe_ros/_native.c).

    Optional: where it cannot be built (no C compiler, no NumPy headers) the package
    installs without it and the Python path runs (docs/performance.md). No FMA
    contraction and no fast-math: the native path must give the Python path's numbers.
    """
    try:
        import numpy
    except ImportError:
        return []
    return [Extension(PACKAGE + '._native', [os.path.join(PACKAGE, '_native.c')],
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
    version=package_version(),
    ext_modules=native_extensions(),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ] + config_files(),
    zip_safe=False,
)

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
package.xml and setup.py declare every third-party module the code imports.

The modules are found by parsing every file of scrpe_ros/ (imports anywhere, also
inside functions); the standard library is ``sys.stdlib_module_names``. Each module
maps to its rosdep key (package.xml) and, for Python packages, its distribution name
(setup.py's install_requires); ROS packages come from the ROS distribution, so the
Python metadata cannot name them. Every rosdep key must resolve: they are checked
against the keys of ros/rosdistro (test/data/rosdep_keys.yaml).
"""

import ast
import os
import re
import sys
import tomllib
import xml.etree.ElementTree as ElementTree

from conftest import ROOT
import yaml

#: Module -> (rosdep key, setup.py name or None for ROS packages). A key of None is a
#: package with no rosdep key (README says how it is installed).
DECLARED = {
    'numpy': ('python3-numpy', 'numpy'),
    'sympy': ('python3-sympy', 'sympy'),
    'symengine': (None, 'symengine'),
    'yaml': ('python3-yaml', 'pyyaml'),
    'scipy': ('python3-scipy', 'scipy'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    # backports.zstd (zstd bag compression before Python 3.14) has no rosdep key.
    'backports': (None, 'backports.zstd'),
    'mcap': (None, 'mcap'),
    # dask.distributed (scrpe bag --scheduler): the optional extra ``cluster``, no key.
    'distributed': (None, 'distributed'),
    'xacro': ('xacro', None),
    'rclpy': ('rclpy', None),
    'ament_index_python': ('ament_index_python', None),
    'builtin_interfaces': ('builtin_interfaces', None),
    'std_msgs': ('std_msgs', None),
    'sensor_msgs': ('sensor_msgs', None),
    'geometry_msgs': ('geometry_msgs', None),
    'diagnostic_msgs': ('diagnostic_msgs', None),
    'visualization_msgs': ('visualization_msgs', None),
    'rcl_interfaces': ('rcl_interfaces', None),
    'lifecycle_msgs': ('lifecycle_msgs', None),
    'trajectory_msgs': ('trajectory_msgs', None),
}


#: Standard library modules of later Pythons than this one (tried first, then a backport).
LATER_STDLIB = {'compression'}


def imported_modules():
    found = set()
    for directory, _, files in os.walk(os.path.join(ROOT, 'scrpe_ros')):
        for name in files:
            if not name.endswith('.py'):
                continue
            with open(os.path.join(directory, name)) as stream:
                tree = ast.parse(stream.read())
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    found |= {alias.name.split('.')[0] for alias in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    found.add(node.module.split('.')[0])
    return {m for m in found if m not in sys.stdlib_module_names | LATER_STDLIB
            and m != 'scrpe_ros'}


def package_xml_keys():
    root = ElementTree.parse(os.path.join(ROOT, 'package.xml')).getroot()
    return {e.tag: {x.text for x in root.findall(e.tag)} for e in root}


def setup_keywords():
    """setup()'s literal keyword arguments in setup.py."""
    with open(os.path.join(ROOT, 'setup.py')) as stream:
        tree = ast.parse(stream.read())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', '') == 'setup')
    return {k.arg: ast.literal_eval(k.value) for k in call.keywords
            if isinstance(k.value, (ast.List, ast.Dict, ast.Constant))}


def requirement_name(requirement: str) -> str:
    """``"backports.zstd; python_version < '3.14'"`` -> ``'backports.zstd'``."""
    return re.match(r'[A-Za-z0-9._-]+', requirement).group(0)


def setup_requires():
    return {requirement_name(r) for r in setup_keywords()['install_requires']}


def setup_extras():
    """Distributions of setup.py's optional extras (beyond ``test``), by extra."""
    return {extra: {requirement_name(r) for r in requirements}
            for extra, requirements in setup_keywords()['extras_require'].items()
            if extra != 'test'}


def test_every_imported_module_is_declared_in_package_xml_and_setup_py():
    modules = imported_modules()
    # The scan sees what it should (a module that moved would otherwise pass unseen).
    assert {'numpy', 'sympy', 'symengine', 'rclpy', 'rosbags'} <= modules
    unknown = sorted(modules - set(DECLARED))
    assert not unknown, f'imported but not in this table: {unknown}'
    keys = package_xml_keys().get('exec_depend', set())
    requires = setup_requires() | set().union(*setup_extras().values())
    for module in sorted(modules):
        key, distribution = DECLARED[module]
        assert key is None or key in keys, f'{module}: package.xml lacks {key}'
        assert distribution is None or distribution in requires, \
            f'{module}: setup.py lacks {distribution}'


def test_every_rosdep_key_in_package_xml_resolves_for_jazzy():
    with open(os.path.join(ROOT, 'test', 'data', 'rosdep_keys.yaml')) as stream:
        known = yaml.safe_load(stream)
    resolvable = set(known['python']) | set(known['base']) | set(known['jazzy'])
    # The copy is the real list (a stale or emptied copy would let anything pass).
    assert {'python3-numpy', 'rclpy', 'sensor_msgs', 'pinocchio'} <= resolvable
    assert 'python3-not-a-package' not in resolvable and len(resolvable) > 3000
    keys = {k for tag, values in package_xml_keys().items() if tag.endswith('depend')
            for k in values}
    assert keys and not sorted(keys - resolvable), 'no rosdep key: ' + str(
        sorted(keys - resolvable))


def test_modules_without_a_rosdep_key_are_named_in_a_package_xml_comment():
    with open(os.path.join(ROOT, 'package.xml'), encoding='utf-8') as stream:
        text = stream.read()
    comments = ' '.join(re.findall(r'<!--(.*?)-->', text, re.S))
    modules = imported_modules()
    for module, (key, distribution) in DECLARED.items():
        if key is None and module in modules:
            assert distribution in comments, f'{distribution}: no package.xml comment'


def test_no_version_pins_in_package_xml_or_pyproject():
    """Pins live in requirements.txt: a distribution cannot satisfy version_eq=1.17.1."""
    root = ElementTree.parse(os.path.join(ROOT, 'package.xml')).getroot()
    pinned = [e.text for e in root if any(a.startswith('version_') for a in e.attrib)]
    assert pinned == []
    keywords = setup_keywords()
    requirements = keywords['install_requires'] + keywords['extras_require']['test']
    assert all(not any(c in r.split(';')[0] for c in '=<>') for r in requirements)


def test_the_test_extra_names_pytest_for_colcon_and_the_build_needs_numpy():
    keywords = setup_keywords()
    assert 'pytest' in keywords['extras_require']['test']
    assert 'tests_require' not in keywords
    with open(os.path.join(ROOT, 'pyproject.toml'), 'rb') as stream:
        build = tomllib.load(stream)['build-system']
    names = {requirement_name(r) for r in build['requires']}
    assert names == {'setuptools', 'numpy'} and build['build-backend'] == \
        'setuptools.build_meta'


def test_the_cluster_extra_brings_dask_distributed_and_the_tests_pin_it():
    assert setup_extras()['cluster'] == {'dask', 'distributed'}
    with open(os.path.join(ROOT, 'requirements-test.txt')) as stream:
        pins = dict(line.strip().split('==') for line in stream
                    if '==' in line and not line.startswith('#'))
    assert pins['distributed'] == pins['dask[distributed]']


def test_packages_without_a_rosdep_key_are_explained_in_the_readme():
    readme = ''
    for name in ('README.md', os.path.join('docs', 'development.md')):
        with open(os.path.join(ROOT, name)) as stream:
            readme += stream.read()
    modules = imported_modules()
    for module, (key, distribution) in DECLARED.items():
        if key is None and module in modules:
            assert f'pip install {distribution}' in readme, module


def test_one_version_everywhere():
    """scrpe_ros.__version__ is what is installed, what package.xml says and cache keys use."""
    from importlib.metadata import version
    import scrpe_ros
    from scrpe_ros.evaluation.cache import package_version
    root = ElementTree.parse(os.path.join(ROOT, 'package.xml')).getroot()
    assert root.find('version').text == scrpe_ros.__version__ == package_version()
    assert version('scrpe_ros') == scrpe_ros.__version__

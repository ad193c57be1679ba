# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The files a ROS reviewer asks for (REP-2004): licence, changelog, package metadata.

The launch file cannot run here (no ``launch`` package), so its arguments are read from
its source: the ones every ROS 2 bring-up passes (``namespace``, ``use_sim_time``,
``log_level``) must be declared and reach the nodes.
"""

import ast
import os
import re
import xml.etree.ElementTree as ElementTree

from conftest import ROOT


def read(*parts):
    with open(os.path.join(ROOT, *parts), encoding='utf-8') as stream:
        return stream.read()


def package():
    return ElementTree.fromstring(read('package.xml'))


def test_license_file_is_the_apache_2_text_package_xml_names():
    text = read('LICENSE')
    assert package().findtext('license') == 'Apache-2.0'
    assert text.lstrip().startswith('Apache License\n')
    assert 'Version 2.0, January 2004' in text
    assert 'END OF TERMS AND CONDITIONS' in text
    # The whole licence, not an abbreviation: its nine sections.
    assert all(re.search(rf'^\s*{n}\. [A-Z]', text, re.M) for n in range(1, 10))


def test_changelog_has_catkin_generate_changelogs_form_and_the_current_version():
    lines = read('CHANGELOG.rst').splitlines()
    title = 'Changelog for package scrpe_ros'
    assert lines[:3] == ['^' * len(title), title, '^' * len(title)]
    headings = [(lines[i], lines[i + 1]) for i in range(3, len(lines) - 1)
                if lines[i + 1] and set(lines[i + 1]) == {'-'}]
    assert headings, 'no version sections'
    for heading, rule in headings:
        assert len(rule) == len(heading), heading
        assert heading == 'Forthcoming' or re.fullmatch(
            r'\d+\.\d+\.\d+ \(\d{4}-\d{2}-\d{2}\)', heading), heading
    version = package().findtext('version')
    assert any(h.startswith(version + ' (') for h, _ in headings), version


def test_package_xml_has_urls_an_author_and_a_deliverable_maintainer_address():
    root = package()
    urls = {u.get('type'): u.text for u in root.findall('url')}
    assert set(urls) == {'website', 'repository', 'bugtracker'}
    assert all(u.startswith('https://') for u in urls.values())
    assert root.findtext('author').strip()
    email = root.find('maintainer').get('email')
    assert re.fullmatch(r'[^@\s]+@[^@\s]+\.[a-z]+', email)
    assert not email.endswith(('.invalid', '.example', '.test', '.localhost'))
    assert os.path.isfile(os.path.join(ROOT, 'CONTRIBUTING.md'))
    assert 'make test' in read('CONTRIBUTING.md')


def launch_calls():
    tree = ast.parse(read('launch', 'scrpe.launch.py'))
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)]


def test_launch_file_takes_namespace_use_sim_time_and_log_level_for_both_nodes():
    calls = launch_calls()
    declared = {c.args[0].value for c in calls if c.func.id == 'DeclareLaunchArgument'}
    assert {'namespace', 'use_sim_time', 'log_level', 'params_file', 'robot'} <= declared
    nodes = [c for c in calls if c.func.id == 'Node']
    assert len(nodes) == 2
    for node in nodes:
        keywords = {k.arg: ast.unparse(k.value) for k in node.keywords}
        assert keywords['namespace'] == 'namespace'
        assert keywords['ros_arguments'] == 'log_level'
        assert 'use_sim_time' in keywords['parameters']
    text = read('launch', 'scrpe.launch.py')
    assert "log_level = ['--log-level', LaunchConfiguration('log_level')]" in text
    assert "use_sim_time = LaunchConfiguration('use_sim_time')" in text
    assert "namespace = LaunchConfiguration('namespace')" in text


def test_parameters_files_are_keyed_for_every_node():
    import yaml
    for name in ('scrpe_node.yaml', 'scrpe_node_urdf.yaml'):
        assert list(yaml.safe_load(read('config', name))) == ['/**'], name

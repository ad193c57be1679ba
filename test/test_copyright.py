# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The copyright check a ROS 2 Python package ships (ament_copyright), done here.

ament_copyright is not on PyPI, so this test does its job for this package: every
source file (Python and C, tracked by git) names its copyright holder and its license
in its first lines, the license is the one of LICENSE and package.xml, and a year is
not in the future. A file with an upstream header of its own (the ament test
templates: Open Source Robotics Foundation, Apache 2.0) keeps it.
"""

import datetime
import os
import re
import subprocess
import xml.etree.ElementTree as ElementTree

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: ament_copyright's rule: the notice is in the file's first lines (after a #! line).
HEADER_LINES = 5
COPYRIGHT = re.compile(r'Copyright (\d{4})(?:-(\d{4}))? (\S.*?)\s*(?:\*/)?$')
#: The license of a file: our SPDX identifier, or the Apache 2.0 notice of a template.
LICENSE_LINES = ('SPDX-License-Identifier: Apache-2.0',
                 'Licensed under the Apache License, Version 2.0')


def source_files():
    try:
        listed = subprocess.run(['git', 'ls-files', '*.py', '*.c'], cwd=ROOT, check=True,
                                capture_output=True, text=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip('not a git checkout (an sdist or an installed copy): the files of '
                    'a release are checked in its checkout')
    return listed


def notice(path, root=ROOT):
    """Return (copyright match or None, license line or None) of a file's first lines."""
    with open(os.path.join(root, path), encoding='utf-8') as stream:
        lines = stream.read().splitlines()
    if lines and lines[0].startswith('#!'):
        lines = lines[1:]
    head = [line.lstrip('#/* ').rstrip() for line in lines[:HEADER_LINES]]
    found = next((m for m in map(COPYRIGHT.search, head) if m), None)
    license_line = next((line for line in head for text in LICENSE_LINES if text in line),
                        None)
    return found, license_line


def test_every_source_file_names_its_copyright_and_license():
    files = source_files()
    # The listing sees the package, its tests, the benchmarks and the C source.
    assert {'setup.py', 'scrpe_ros/__init__.py', 'scrpe_ros/evaluation/_native.c',
            'test/test_copyright.py'} <= set(files), files[:5]
    this_year = datetime.date.today().year
    missing, bad_year = [], []
    for path in files:
        found, license_line = notice(path)
        if found is None or license_line is None:
            missing.append(path)
            continue
        years = [int(y) for y in found.groups()[:2] if y]
        if max(years) > this_year or years != sorted(years):
            bad_year.append((path, found.group(0)))
    assert missing == [], f'no copyright and license line in the first {HEADER_LINES} ' \
                          f'lines: {missing}'
    assert bad_year == []


def test_the_notice_check_refuses_a_file_without_one(tmp_path):
    """The check itself: a file without a notice, or with a copyright only, is caught."""
    (tmp_path / 'bare.py').write_text('"""A module."""\n')
    (tmp_path / 'half.py').write_text('# Copyright 2026 Someone\n"""A module."""\n')
    (tmp_path / 'late.py').write_text('#!/usr/bin/env python3\n' + '\n' * 5
                                      + '# Copyright 2026 Someone\n'
                                      '# SPDX-License-Identifier: Apache-2.0\n')
    (tmp_path / 'good.c').write_text('/* Copyright 2026 Someone\n'
                                     ' * SPDX-License-Identifier: Apache-2.0 */\n')
    assert notice('bare.py', tmp_path) == (None, None)
    found, license_line = notice('half.py', tmp_path)
    assert found.group(3) == 'Someone' and license_line is None
    assert notice('late.py', tmp_path) == (None, None)
    found, license_line = notice('good.c', tmp_path)
    assert found.group(1, 3) == ('2026', 'Someone') and 'Apache-2.0' in license_line


def test_the_license_is_one_in_license_package_xml_and_setup_py():
    with open(os.path.join(ROOT, 'LICENSE'), encoding='utf-8') as stream:
        text = stream.read()
    assert 'Apache License' in text and 'Version 2.0, January 2004' in text
    tree = ElementTree.parse(os.path.join(ROOT, 'package.xml'))
    assert [e.text for e in tree.getroot().iter('license')] == ['Apache-2.0']
    with open(os.path.join(ROOT, 'setup.py'), encoding='utf-8') as stream:
        assert "license='Apache-2.0'" in stream.read()

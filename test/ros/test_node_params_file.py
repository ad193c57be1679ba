# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The shipped parameters file (keyed ``/**``) read by a renamed, namespaced node."""

import os

from conftest import free_domain, ROOT
import pytest
from test_node import NodeProcess

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = free_domain()


def test_a_renamed_namespaced_node_takes_the_shipped_parameters_file(tmp_path):
    with open(os.path.join(ROOT, 'config', 'scrpe_node.yaml'), encoding='utf-8') as stream:
        text = stream.read()
    # A value the node would not have without the file (its default order is 2).
    assert '    order: 2\n' in text
    text = text.replace('    order: 2\n', '    order: 1\n')
    path = tmp_path / 'params.yaml'
    path.write_text(text, encoding='utf-8')
    process = NodeProcess({'cache_dir': str(tmp_path / 'cache')}, DOMAIN,
                          ['--params-file', str(path), '-r', '__node:=arm_corrector',
                           '-r', '__ns:=/cell1'])
    try:
        assert process.wait_for('ready:', 120), process.output()
        ready = next(line for line in process.lines if 'ready:' in line)
        assert 'robot puma600 (6 joints), order 1 ' in ready, ready
        assert '[cell1.arm_corrector]' in ready, ready
        errors = os.path.join(ROOT, 'config', 'errors', 'puma600.yaml')
        assert f'errors from {errors},' in ready, ready
        assert 'listening on /cell1/joint_states' in ready, ready
    finally:
        assert process.stop() == 0, process.output()

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's parameter table is written once.

The declarations, ``--help``, the example params file and the docs' table are made from
it, and this module fails when one drifts.
"""

import os
import subprocess

from conftest import free_domain, ROOT
import pytest
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.signals import SignalHandlerOptions
from scrpe_ros.ros import parameter_table
from scrpe_ros.ros.lifecycle_node import ScrpeLifecycleNode
from test_node import node_command
import yaml

#: Python type of each kind's value in a params file.
PYTHON_TYPES = {'string': str, 'int': int, 'double': float, 'bool': bool}
#: What every rclpy node declares.
RCLPY_PARAMETERS = {'use_sim_time', 'start_type_description_service'}
#: rcl_interfaces type of each kind.
PARAMETER_TYPES = {'string': ParameterType.PARAMETER_STRING,
                   'int': ParameterType.PARAMETER_INTEGER,
                   'double': ParameterType.PARAMETER_DOUBLE,
                   'bool': ParameterType.PARAMETER_BOOL}


def read(*path) -> str:
    with open(os.path.join(ROOT, *path), encoding='utf-8') as stream:
        return stream.read()


def test_the_docs_table_is_the_parameter_table():
    text = read('docs', 'node.md')
    assert parameter_table.docs_with_table(text) == text, \
        'docs/node.md drifted: python -m scrpe_ros.ros.parameter_table --write'


def test_the_params_file_is_made_from_the_table():
    text = read('config', 'scrpe_node.yaml')
    assert text == parameter_table.params_file(), \
        'config/scrpe_node.yaml drifted: python -m scrpe_ros.ros.parameter_table --write'
    values = yaml.safe_load(text)['/**']['ros__parameters']
    rows = {s.name: s for s in parameter_table.SETTINGS if s.in_params_file}
    assert set(values) == set(rows)
    for name, value in values.items():
        # Each value is read as the type the node declares (0.5, not 0; false, not 'no').
        assert type(value) is PYTHON_TYPES[rows[name].kind], name
        expected = rows[name].default if rows[name].example is None else rows[name].example
        assert value == expected, name


@pytest.mark.ros
def test_the_node_declares_the_table(monkeypatch):
    """An unconfigured lifecycle node has declared every row: type, default, text, range."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain(),
               signal_handler_options=SignalHandlerOptions.NO)
    node = ScrpeLifecycleNode(context=context)
    try:
        declared = set(node._parameters) - RCLPY_PARAMETERS
        assert declared == set(parameter_table.DECLARED)
        descriptors = node.describe_parameters(sorted(declared))
        for descriptor in descriptors:
            row = parameter_table.DECLARED[descriptor.name]
            assert descriptor.type == PARAMETER_TYPES[row.kind], row.name
            assert node.get_parameter(row.name).value == row.default, row.name
            assert descriptor.description == row.plain_description(), row.name
            assert descriptor.read_only == row.read_only, row.name
            assert descriptor.additional_constraints == row.constraint(), row.name
            ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
            bounds = [(r.from_value, r.to_value) for r in ranges]
            assert bounds == ([row.bounds] if row.bounds else []), row.name
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_help_lists_every_row():
    result = subprocess.run(node_command() + ['--help'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0 and result.stderr == ''
    assert result.stdout == parameter_table.help_text()
    for setting in parameter_table.SETTINGS:
        assert f'\n  {setting.name} ' in result.stdout or \
            f'\n  {setting.name}\n' in result.stdout, setting.name


def test_every_row_is_live_or_says_why_it_is_fixed():
    """The thresholds and rates change at run time; every other row names why not."""
    live = {s.name for s in parameter_table.SETTINGS if s.live}
    assert set(parameter_table.LIVE) == {
        'max_joint_age', 'status_period', 'warn_position_error', 'warn_orientation_error',
        'stale_timeout', 'marker_rate', 'marker_scale'}
    assert set(parameter_table.LIVE) < live
    for row in parameter_table.SETTINGS:
        assert row.live != bool(row.fixed), row.name
        if not row.live:
            assert row.constraint() == f'fixed at start-up: {row.fixed}'
    assert parameter_table.DECLARED['order'].constraint() == \
        'fixed at start-up: the model is derived for it'

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The owner of the error-vector layout (scrpe_ros.model.error_layout), checked entry by entry."""

import math

from conftest import robot_path
import numpy as np
import pytest
from scrpe_ros.model.error_layout import ErrorLayout, MAX_ERROR_ANGLE, MAX_ERROR_LENGTH, \
    small_error_violations
from scrpe_ros.model.robot_file import load_robot
from test_layout import loaded_after

#: Two joints, inch and degrees: small enough to write every entry down.
LAYOUT = ErrorLayout(('shoulder', 'elbow'), 0.0254, math.pi / 180)
NAMES = ('theta1', 'd1', 'a1', 'alpha1', 'beta1', 'theta2', 'd2', 'a2', 'alpha2', 'beta2',
         'base_x', 'base_y', 'base_z', 'base_rx', 'base_ry', 'base_rz',
         'tool_x', 'tool_y', 'tool_z', 'tool_rx', 'tool_ry', 'tool_rz')


def test_names_sizes_and_slices():
    assert LAYOUT.names == NAMES
    assert (LAYOUT.dof, LAYOUT.link_shape, LAYOUT.link_size, LAYOUT.size) == (2, (2, 5), 10,
                                                                              22)
    vector = np.array(NAMES)
    assert vector[LAYOUT.links].tolist() == list(NAMES[:10])
    assert vector[LAYOUT.base].tolist() == ['base_x', 'base_y', 'base_z', 'base_rx',
                                            'base_ry', 'base_rz']
    assert vector[LAYOUT.tool].tolist() == list(NAMES[16:])
    assert vector[LAYOUT.frames].tolist() == list(NAMES[10:])
    assert vector[LAYOUT.column('alpha')].tolist() == ['alpha1', 'alpha2']


def test_the_robot_layout_is_its_joints_and_units():
    robot = load_robot(robot_path('puma600'))
    layout = robot.layout
    assert layout.joint_names == robot.joint_names and layout.size == 42
    assert layout is robot.layout  # made once per robot
    assert layout.names[29:31] == ('beta6', 'base_x')


def test_index_of_every_spelling():
    assert LAYOUT.index('a2') == 7
    assert LAYOUT.index('Da2') == 7
    assert LAYOUT.index('elbow.a') == 7
    assert LAYOUT.index('shoulder.beta') == 4
    assert LAYOUT.index('base_rz') == 15
    assert LAYOUT.index('Dtool_x') == 16
    assert [LAYOUT.index(name) for name in NAMES] == list(range(22))
    assert LAYOUT.label(8) == 'alpha2 (elbow.alpha)'
    assert LAYOUT.label(13) == 'base_rx'
    entry = LAYOUT.entry('tool_ry')
    assert (entry.index, entry.joint, entry.frame, entry.key, entry.angle,
            entry.position) == (20, -1, 'tool', 'ry', True, 4)
    entry = LAYOUT.entry('elbow.d')
    assert (entry.index, entry.joint, entry.frame, entry.key, entry.angle,
            entry.position) == (6, 1, '', 'd', False, 1)


@pytest.mark.parametrize('name', ['a3', 'gamma1', 'wrist.a', 'elbow.x', 'Delbow.a', 'base_q'])
def test_an_unknown_name_is_refused_in_one_line(name):
    with pytest.raises(ValueError) as error:
        LAYOUT.index(name)
    message = str(error.value)
    assert repr(name) in message and '\n' not in message
    assert 'elbow.alpha' in message and '1..2' in message


def test_scales_and_bounds_follow_the_kind_of_each_entry():
    inch, degree = 0.0254, math.pi / 180
    expected = [degree, inch, inch, degree, degree] * 2 + [inch] * 3 + [degree] * 3
    expected += [inch] * 3 + [degree] * 3
    assert np.array_equal(LAYOUT.scales(), expected)
    assert np.array_equal(LAYOUT.link_scales(), np.reshape(expected[:10], (2, 5)))
    assert np.array_equal(LAYOUT.frame_scales(), [inch] * 3 + [degree] * 3)
    A, L = MAX_ERROR_ANGLE, MAX_ERROR_LENGTH
    assert LAYOUT.bounds().tolist() == [A, L, L, A, A] * 2 + [L] * 3 + [A] * 3 + [L] * 3 \
        + [A] * 3
    assert LAYOUT.bounds(1.0, 2.0)[[0, 1, 12, 13]].tolist() == [2.0, 1.0, 1.0, 2.0]
    vector = np.arange(1.0, 23.0)
    assert np.allclose(LAYOUT.to_file_units(vector) * expected, vector)


def test_errors_given_alone_say_their_joint_count():
    assert ErrorLayout.of_errors(np.zeros((4, 5))).dof == 4
    assert ErrorLayout.of_errors(np.zeros(5 * 6 + 12)).dof == 6
    assert ErrorLayout.of_errors(np.zeros(12)).dof == 0
    for shape in [(13,), (5,), (3, 4), (2, 2, 5)]:
        with pytest.raises(ValueError, match=r'errors must have shape \(N, 5\) or '
                                             r'\(5N \+ 12,\)'):
            ErrorLayout.of_errors(np.zeros(shape))
    assert ErrorLayout.of_joints(3).names[5:7] == ('theta2', 'd2')
    assert ErrorLayout.of_joints(3).index('joint3.beta') == 14


def test_the_owner_is_core():
    modules = loaded_after(['scrpe_ros.model.error_layout'])
    assert 'numpy' in modules
    for heavy in ('rclpy', 'sympy', 'symengine', 'yaml', 'matplotlib'):
        assert heavy not in modules, heavy


def test_the_bound_check_reads_the_owner_bounds():
    vector = np.zeros(22)
    vector[LAYOUT.index('elbow.alpha')] = 0.1000001
    vector[LAYOUT.index('d1')] = -0.05  # on the bound: not beyond it
    vector[LAYOUT.index('tool_ry')] = -0.2
    found = small_error_violations(vector, layout=LAYOUT)
    assert [(v.name, v.joint, v.position, v.value, v.bound_name) for v in found] == [
        ('alpha2', 1, 1, 0.1000001, 'max_error_angle'),
        ('tool_ry', -1, 4, -0.2, 'max_error_angle')]
    with pytest.raises(ValueError, match=r'got \(21,\)'):
        small_error_violations(vector[:21], layout=LAYOUT)

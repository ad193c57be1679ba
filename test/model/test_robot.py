# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Robot and error files: the schema, units, and one clear line for every bad file."""

import math

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.model.description import RobotFileError
from scrpe_ros.model.errors_file import errors_to_yaml_dict, load_errors
from scrpe_ros.model.robot_file import load_robot, parse_robot
import yaml

GOOD = """
name: two
units: {length: mm, angle: deg}
joints:
  - {name: base, type: revolute, theta: 90, d: 100, a: 0, alpha: -90}
  - {type: prismatic, theta: 0, d: 50, a: 25, alpha: 0, beta: 1}
"""


def test_units_are_converted_to_si(write_yaml):
    robot = load_robot(write_yaml(GOOD))
    assert robot.joint_names == ('base', 'joint2')
    assert robot.joints[0].theta == pytest.approx(math.pi / 2)
    assert robot.joints[0].d == pytest.approx(0.1)
    assert robot.joints[1].a == pytest.approx(0.025)
    assert robot.joints[1].beta == pytest.approx(math.radians(1))
    assert robot.joints_to_si([90, 10]) == pytest.approx([math.pi / 2, 0.01])


def test_shipped_robots_load_with_their_sources():
    for name in ('planar3', 'minimover5', 'stanford', 'elbow', 'puma600', 'ur5e', 'ur10e'):
        robot = load_robot(robot_path(name))
        assert robot.dof in (3, 5, 6)
        with open(robot_path(name)) as stream:
            assert stream.readline().startswith('#'), f'{name} names no source'
    planar = load_robot(robot_path('planar3'))
    assert [j.a for j in planar.joints] == pytest.approx([20 * 0.0254] * 3)
    assert all(j.alpha == 0 and j.d == 0 for j in planar.joints)


def test_error_files_round_trip(tmp_path):
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    assert errors[0, 0] == pytest.approx(math.radians(0.1))
    assert errors[0, 2] == pytest.approx(0.0625 * 0.0254)
    assert errors[1, 4] == pytest.approx(math.radians(0.05))
    path = tmp_path / 'e.yaml'
    path.write_text(yaml.safe_dump(errors_to_yaml_dict(robot, errors)))
    assert np.allclose(load_errors(str(path), robot), errors, rtol=1e-12, atol=0)


def test_errors_key_in_the_robot_file(write_yaml):
    robot = load_robot(write_yaml(GOOD + 'errors:\n  - {theta: 0.5}\n  - {d: 2}\n'))
    assert robot.errors.links[0, 0] == pytest.approx(math.radians(0.5))
    assert robot.errors.links[1, 1] == pytest.approx(0.002)


BAD_ROBOTS = [
    ('joints:\n  - {type: spherical, theta: 0, d: 0, a: 1, alpha: 0}\n',
     "joint 1 (joint1): type: unknown joint type 'spherical'"),
    ('joints:\n  - {type: revolute, theta: 0, d: 0, alpha: 0}\n',
     'joint 1 (joint1): a: missing'),
    ('joints:\n  - {type: revolute, theta: 0, d: 0, a: 1}\n',
     'joint 1 (joint1): alpha: missing'),
    ('joints:\n  - {type: revolute, theta: 0, d: x, a: 1, alpha: 0}\n',
     "joint 1 (joint1): d must be a number, got 'x'"),
    ('joints:\n  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0, gamma: 1}\n',
     "joint 1 (joint1): unknown key 'gamma'"),
    ('units: {length: furlong}\njoints:\n  - {type: revolute, theta: 0, d: 0, a: 1, '
     'alpha: 0}\n', "units: unknown length unit 'furlong'"),
    ('units: {angle: grad}\njoints:\n  - {type: revolute, theta: 0, d: 0, a: 1, '
     'alpha: 0}\n', "units: unknown angle unit 'grad'"),
    ('units: {length: [m]}\njoints:\n  - {type: revolute, theta: 0, d: 0, a: 1, '
     'alpha: 0}\n', "units: unknown length unit ['m']"),
    ('units: {1: m, angle: rad}\njoints:\n  - {type: revolute, theta: 0, d: 0, a: 1, '
     'alpha: 0}\n', "units: unknown key '1'"),
    ('joints: []\n', 'joints: must be a non-empty list'),
    ('joints:\n  - {type: revolute, theta: .nan, d: 0, a: 1, alpha: 0}\n',
     'joint 1 (joint1): theta must be finite'),
    ('joints: [\n', 'not valid YAML'),
    # YAML keys are unique: PyYAML alone would keep the last one silently.
    ('name: a\njoints:\n  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0}\nname: b\n',
     "not valid YAML: the key 'name' appears twice (line 4)"),
    ('joints:\n  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0,\n     d: 0.5}\n',
     "not valid YAML: the key 'd' appears twice (line 3)"),
    ('joints:\n  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0}\nerrors:\n  - {}\n'
     '  - {}\n', 'errors: has 2 rows, the robot'),
]


@pytest.mark.parametrize('text,message', BAD_ROBOTS)
def test_bad_robot_files_get_one_line(write_yaml, text, message):
    path = write_yaml(text)
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    text = str(info.value)
    assert text.startswith(path + ': ')
    assert message in text
    assert '\n' not in text


BAD_ERRORS = [
    ('errors:\n  - {theta: 1}\n', 'errors: has 1 rows, the robot'),
    ('errors:\n  - {theta: 1}\n  - {gamma: 2}\n', "errors row 2 (joint2): unknown key 'gamma'"),
    ('errors:\n  - {theta: one}\n  - {}\n', 'errors row 1 (base): theta must be a number'),
    ('errors:\n  - {theta: .inf}\n  - {}\n', 'errors row 1 (base): theta must be finite'),
    ('something: else\n', 'must be a mapping with an errors: list'),
    ('units: {length: m, angle: rad}\nerrors:\n  - {}\n  - {}\n', 'units: differ'),
    ('errors:\n  - {theta: 1e-3}\n  - {d: 1e-3}\nerrors:\n  - {}\n  - {}\n',
     "not valid YAML: the key 'errors' appears twice (line 4)"),
    ('errors:\n  - theta: 1e-3\n    d: 2e-3\n    theta: -1e-3\n  - {}\n',
     "not valid YAML: the key 'theta' appears twice (line 4)"),
]


@pytest.mark.parametrize('text,message', BAD_ERRORS)
def test_bad_error_files_get_one_line(write_yaml, text, message):
    robot = load_robot(write_yaml(GOOD))
    path = write_yaml(text, 'errors.yaml')
    with pytest.raises(RobotFileError) as info:
        load_errors(path, robot)
    assert str(info.value).startswith(path + ': ')
    assert message in str(info.value)


def test_a_key_beside_a_merge_overrides_it(write_yaml):
    """Not a duplicate: ``<<`` merges a mapping whose keys the ones beside it override."""
    robot = load_robot(write_yaml(GOOD))
    merged = load_errors(write_yaml('errors:\n  - &row {theta: 1, d: 2}\n  - <<: *row\n'
                                    '    d: 5\n', 'merged.yaml'), robot)
    plain = load_errors(write_yaml('errors:\n  - {theta: 1, d: 2}\n  - {theta: 1, d: 5}\n',
                                   'plain.yaml'), robot)
    assert merged.tolist() == plain.tolist()
    assert merged[1, 1] == pytest.approx(5e-3)  # mm


def test_missing_file_is_named():
    with pytest.raises(RobotFileError, match='nope.yaml: no such robot file'):
        load_robot('nope.yaml')


def test_to_yaml_dict_round_trips():
    robot = load_robot(robot_path('stanford'))
    again = parse_robot('again', robot.to_yaml_dict())
    assert again.joints == robot.joints


def test_frames_are_named_in_the_robot_file_and_round_trip(write_yaml):
    path = write_yaml('name: two\nframes: {base: base, tool: tool0}\njoints:\n'
                      '  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0}\n'
                      '  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0}\n')
    robot = load_robot(path)
    assert (robot.base_frame, robot.tool_frame) == ('base', 'tool0')
    again = parse_robot('again', robot.to_yaml_dict())
    assert (again.base_frame, again.tool_frame) == ('base', 'tool0')
    # Without the key: unnamed, and the file written back has none.
    plain = load_robot(write_yaml('joints:\n  - {type: revolute, theta: 0, d: 0, a: 1, '
                                  'alpha: 0}\n', 'plain.yaml'))
    assert plain.base_frame == '' and 'frames' not in plain.to_yaml_dict()
    # The shipped UR files are in UR's base frame, not base_link.
    assert load_robot(robot_path('ur5e')).base_frame == 'base'
    assert load_robot(robot_path('ur10e')).base_frame == 'base'


@pytest.mark.parametrize('frames, message', [
    ('[base]', 'frames: must be a mapping'),
    ('{world: w}', "frames: unknown key 'world'"),
    ('{base: 3}', 'frames.base: must be a frame name'),
    ("{tool: 'a b'}", "frames.tool: must be a frame name (no spaces), got 'a b'")])
def test_bad_frame_names_are_one_line(write_yaml, frames, message):
    path = write_yaml(f'frames: {frames}\njoints:\n'
                      '  - {type: revolute, theta: 0, d: 0, a: 1, alpha: 0}\n')
    with pytest.raises(ValueError) as info:
        load_robot(path)
    assert message in str(info.value) and '\n' not in str(info.value)

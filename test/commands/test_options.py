# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
One argparse vocabulary: the options several commands share read the same everywhere.

The robot positional, ``--errors``, ``--order``, ``--joints``, ``--output``/``--force``
and the cache options are defined once (scrpe_ros/commands/common.py); here every
command that takes one is parsed with it and the parsed value checked.
"""

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.bag.processing import read_messages
from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
from scrpe_ros.cli import build_parser, COMMANDS, main as cli_main
from scrpe_ros.correction.outputs import OUTPUTS
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot

#: Each command's required arguments other than the shared option under test.
REQUIRED = {
    'derive': ['planar3'],
    'evaluate': ['planar3', '--joints', '1', '2', '3'],
    'bag': ['planar3', 'in', '--output', 'out'],
    'identify': ['planar3', 'm.csv', '--output', 'e.yaml'],
    'compensate': ['planar3', '--joints', '1', '2', '3'],
    'sensitivity': ['planar3'],
    'import-ur': ['c.conf', '--model', 'ur5e', '--output', 'r.yaml'],
}


def parse(argv):
    return build_parser(argv[0]).parse_args(argv)


def shared_option_commands(option):
    """Return the commands whose parser has ``option``."""
    found = []
    for name in COMMANDS:
        sub = build_parser(name)._subparsers._group_actions[0].choices[name]
        if any(option in action.option_strings for action in sub._actions):
            found.append(name)
    return found


def test_every_order_option_is_read_as_the_same_int():
    assert sorted(shared_option_commands('--order')) == sorted(REQUIRED)
    for name, argv in REQUIRED.items():
        for text, value in (('1', 1), ('2', 2)):
            args = parse([name] + argv + ['--order', text])
            assert args.order == value and type(args.order) is int, name
        # The one default that differs is declared with its reason (common.py).
        assert parse([name] + argv).order == (1 if name == 'sensitivity' else 2), name
    assert parse(['evaluate'] + REQUIRED['evaluate'] + ['--order', 'exact']).order == 'exact'


@pytest.mark.parametrize('name', sorted(REQUIRED))
def test_a_bad_order_is_one_line_and_status_2(name, capsys):
    with pytest.raises(SystemExit) as exit_:
        parse([name] + REQUIRED[name] + ['--order', '3'])
    choices = '1, 2, exact' if name == 'evaluate' else '1, 2'
    assert exit_.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == \
        f"scrpe {name}: error: argument --order: invalid choice: '3' (choose from {choices})"


def test_the_robot_positional_and_output_mean_the_same_in_every_command():
    for name in ('derive', 'evaluate', 'identify', 'compensate', 'sensitivity',
                 'plan-poses', 'capture', 'bag'):
        sub = build_parser(name)._subparsers._group_actions[0].choices[name]
        robot = [a for a in sub._actions if a.dest == 'robot']
        assert [a.metavar for a in robot] == ['ROBOT.yaml'], name
    assert 'derive' in shared_option_commands('--output')
    for name in shared_option_commands('--output'):
        assert '--force' in {o for a in build_parser(name)._subparsers._group_actions[0]
                             .choices[name]._actions for o in a.option_strings}, name


def test_bag_takes_the_robot_first_or_as_robot(tmp_path, capsys):
    """`scrpe bag ROBOT IN` and `scrpe bag IN --robot ROBOT` write the same bag."""
    names = ['joint1', 'joint2', 'joint3']
    samples = synthetic_joint_states(names, 30, seed=3)
    write_joint_state_bag(tmp_path / 'in', samples, storage='mcap')
    common = ['--errors', 'planar3', '--order', '2']
    assert cli_main(['bag', 'planar3', str(tmp_path / 'in'), '--output',
                     str(tmp_path / 'first')] + common) == 0
    assert cli_main(['bag', str(tmp_path / 'in'), '--robot', 'planar3', '--output',
                     str(tmp_path / 'second')] + common) == 0
    topic = '/scrpe_node/corrected_pose'
    first = read_messages(tmp_path / 'first', [topic])[topic]
    second = read_messages(tmp_path / 'second', [topic])[topic]
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    assert len(first) == len(second) == 30
    for (time_a, a), (time_b, b), sample in zip(first, second, samples):
        q = np.array([sample.positions[sample.names.index(n)] for n in names])
        expected = exact_pose(robot, q, errors)[:3, 3]
        got = [a.pose.position.x, a.pose.position.y, a.pose.position.z]
        assert time_a == time_b and np.allclose(got, expected, atol=1e-7)
        assert got == [b.pose.position.x, b.pose.position.y, b.pose.position.z]
    capsys.readouterr()
    assert cli_main(['bag', 'planar3', str(tmp_path / 'in'), '--robot', 'planar3',
                     '--output', str(tmp_path / 'third')]) == 2
    assert capsys.readouterr().err == \
        'scrpe bag: error: the robot is given twice (planar3 and --robot planar3)\n'
    assert cli_main(['bag', str(tmp_path / 'in'), '--output', str(tmp_path / 'third')]) == 2
    assert capsys.readouterr().err == 'scrpe bag: error: the robot is missing: ROBOT.yaml ' \
                                      'INPUT_BAG (or INPUT_BAG --robot ROBOT.yaml)\n'
    assert not (tmp_path / 'third').exists()


def raw_messages(path) -> list:
    """Return (topic, bag time, serialised message) of every message of a bag."""
    from rosbags.rosbag2 import Reader
    with Reader(path) as reader:
        return [(connection.topic, time, bytes(raw))
                for connection, time, raw in reader.messages()]


def test_bag_takes_options_between_its_positionals(tmp_path, capsys):
    """`scrpe bag ROBOT --output OUT IN` is `scrpe bag ROBOT IN --output OUT`."""
    names = ['joint1', 'joint2', 'joint3']
    samples = synthetic_joint_states(names, 30, seed=4)
    write_joint_state_bag(tmp_path / 'in', samples, storage='mcap')
    source = str(tmp_path / 'in')
    common = ['--errors', 'planar3', '--order', '2']
    spellings = {
        'after': ['planar3', source, '--output', str(tmp_path / 'after'), '--csv',
                  str(tmp_path / 'after.csv')] + common,
        'between': ['planar3', '--output', str(tmp_path / 'between'), '--csv',
                    str(tmp_path / 'between.csv')] + common + [source],
        'around': ['--order', '2', 'planar3', '--errors', 'planar3', '--output',
                   str(tmp_path / 'around'), source, '--csv', str(tmp_path / 'around.csv')],
    }
    printed = {}
    for name, argv in spellings.items():
        assert cli_main(['bag'] + argv) == 0, name
        out, err = capsys.readouterr()
        printed[name] = (out.replace(str(tmp_path / name), 'OUT'), err)
    assert printed['after'][0].startswith('processed 30; skipped 0; position error mm ')
    assert printed['after'][0].endswith(' -> OUT (mcap, frame base_link)\n')
    assert printed['between'] == printed['around'] == printed['after']
    written = {name: raw_messages(tmp_path / name) for name in spellings}
    assert written['between'] == written['around'] == written['after']
    assert len(written['after']) == 30 * len(OUTPUTS)
    topic = '/scrpe_node/corrected_pose'
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    corrected = read_messages(tmp_path / 'between', [topic])[topic]
    assert len(corrected) == 30
    for (_, message), sample in zip(corrected, samples):
        q = np.array([sample.positions[sample.names.index(n)] for n in names])
        position = message.pose.position
        assert np.allclose([position.x, position.y, position.z],
                           exact_pose(robot, q, errors)[:3, 3], atol=1e-7)
    csv = (tmp_path / 'after.csv').read_text()
    assert len(csv.splitlines()) == 31
    assert (tmp_path / 'between.csv').read_text() == (tmp_path / 'around.csv').read_text() \
        == csv
    # The robot both ways, and a word too many, are refused as in the other order.
    assert cli_main(['bag', 'planar3', '--robot', 'planar3', source, '--output',
                     str(tmp_path / 'twice')]) == 2
    assert capsys.readouterr().err == \
        'scrpe bag: error: the robot is given twice (planar3 and --robot planar3)\n'
    # (A word after INPUT_BAG is a second bag: one --output takes one.)
    assert cli_main(['bag', 'planar3', '--output', str(tmp_path / 'extra'), source,
                     'extra']) == 2
    assert capsys.readouterr().err == 'scrpe bag: error: 2 input bags and one --output: ' \
        'several bags take --output-dir DIR\n'
    assert not (tmp_path / 'twice').exists() and not (tmp_path / 'extra').exists()


def test_a_negative_number_between_the_positionals_is_a_value(tmp_path, capsys):
    """-1e-05 between ROBOT and INPUT_BAG is --max-joint-age's value, refused by bag."""
    args = parse(['bag', 'planar3', '--max-joint-age', '-1e-05', 'in', '--output', 'out'])
    assert (args.robot, args.inputs, args.max_joint_age) == ('planar3', ['in'], -1e-05)
    assert cli_main(['bag', 'planar3', '--max-joint-age', '-1e-05', str(tmp_path / 'in'),
                     '--output', str(tmp_path / 'out')]) == 2
    assert capsys.readouterr().err == \
        'scrpe bag: error: --max-joint-age must be positive and finite, got -1e-05\n'


#: Each command's positionals, and options of it (an option taking several values
#: last but for one after it: it takes every word up to the next option).
POSITIONALS_AND_OPTIONS = {
    'derive': (['planar3'], ['--order', '1', '--output', 'd.txt', '--subs', 'a1=1',
                             '--force']),
    'evaluate': (['planar3'], ['--joints', '1', '-1e-05', '3', '--order', 'exact']),
    'interactive': ([], []),
    'bag': (['planar3', 'in'], ['--output', 'out', '--errors', 'e.yaml', '--order', '1',
                                '--max-joint-age', '0.25']),
    'replay': (['in'], ['--record', 'out', '--fast', '--qos-depth', '3']),
    'capture': (['planar3'], ['--measured', '/m', '--bag', 'b', '--output', 'm.csv']),
    'calibrate': (['planar3'], ['--drive', 'p.csv', '--trajectory-topic', '/t', '--measured',
                                '/m', '--output-dir', 'cal', '--validate-fraction', '0.3']),
    'identify': (['planar3', 'm.csv'], ['--output', 'e.yaml', '--validate', 'v.csv',
                                        '--holdout', '0.25']),
    'plan-poses': (['planar3'], ['--count', '10', '--output', 'p.csv']),
    'compensate': (['planar3'], ['--joints', '10', '-40', '50', '--json']),
    'sensitivity': (['planar3'], ['--sweep', 'Da1:-1:1', '--points', '5']),
    'import-ur': (['c.conf'], ['--model', 'ur5e', '--output', 'r.yaml']),
    'import-urdf': (['r.urdf'], ['--base', 'b', '--output', 'r.yaml', '--units', 'mm']),
    'export-urdf': (['r.urdf'], ['--base', 'b', '--tip', 't', '--errors', 'e.yaml',
                                 '--output', 'o.urdf']),
    'bench': ([], ['--figures', 'node', '--quick']),
    'update-errors': (['e.yaml'], ['--node', '/n', '--timeout', '2']),
    'show-errors': ([], ['--node', '/n', '--output', 'e.yaml']),
}


def test_every_command_takes_its_options_before_between_and_after_positionals():
    assert sorted(POSITIONALS_AND_OPTIONS) == sorted(COMMANDS)
    for name, (positionals, options) in POSITIONALS_AND_OPTIONS.items():
        after = parse([name] + positionals + options)
        dests = [a.dest for a in build_parser(name)._subparsers._group_actions[0]
                 .choices[name]._get_positional_actions()]
        values = [getattr(after, dest) for dest in dests]  # bag's INPUT_BAG...: a list
        flat = [v for value in values for v in (value if isinstance(value, list) else [value])]
        assert flat == positionals, name
        for slot in range(len(positionals)):
            argv = [name] + positionals[:slot] + options + positionals[slot:]
            assert parse(argv) == after, argv
    between = parse(['identify', 'planar3', '--output', 'e.yaml', '--holdout', '0.25',
                     'm.csv'])
    assert (between.robot, between.measurements, between.output, between.holdout) == \
        ('planar3', 'm.csv', 'e.yaml', 0.25)

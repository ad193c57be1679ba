"""
One argparse vocabulary: the options several commands share read the same everywhere.

The robot positional, ``--errors``, ``--order``, ``--joints``, ``--output``/``--force``
and the cache options are defined once (scrpe_ros/commands/common.py); here every
command that takes one is parsed with it and the parsed value checked.
"""

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros import bag
from scrpe_ros.cli import build_parser, COMMANDS, main as cli_main
from scrpe_ros.kinematics import exact_pose
from scrpe_ros.robot import load_errors, load_robot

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
    samples = bag.synthetic_joint_states(names, 30, seed=3)
    bag.write_joint_state_bag(tmp_path / 'in', samples, storage='mcap')
    common = ['--errors', 'planar3', '--order', '2']
    assert cli_main(['bag', 'planar3', str(tmp_path / 'in'), '--output',
                     str(tmp_path / 'first')] + common) == 0
    assert cli_main(['bag', str(tmp_path / 'in'), '--robot', 'planar3', '--output',
                     str(tmp_path / 'second')] + common) == 0
    topic = '/scrpe_node/corrected_pose'
    first = bag.read_messages(tmp_path / 'first', [topic])[topic]
    second = bag.read_messages(tmp_path / 'second', [topic])[topic]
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

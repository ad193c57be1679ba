# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe capture --measured T1 T2``: the points of a marker body, one topic each.

The cell of :mod:`test_capture` (the PUMA between plateaus, a tracker in its own frame,
0.1 mm noise, stamped 0.05 s late), with two tracked points on the tool, each on its
own topic; the tracker loses one of them in some holds. From a bag and live.
"""

import os

from cell_simulation import write_calibration_cell_bag
from conftest import free_domain, robot_path
import numpy as np
import pytest
from scrpe_ros.calibration.measurements import read_measurements
from scrpe_ros.model.rotations import frame_transforms
from test_capture import BIN, check_rows, LAG, live_capture, puma, record, \
    run_cli  # noqa: F401 (fixture)

#: The body's second point, in the tool frame (m).
SECOND = frame_transforms(np.array([0.04, -0.03, 0.05, 0.0, 0.0, 0.0]))
NAMES = ['x1', 'y1', 'z1', 'x2', 'y2', 'z2']


def body_bag(path, robot, errors, blind1=(), blind2=(), plateaus=5, poses=False):
    """Write the cell's bag with points 1 and 2 on /body/p1, /body/p2; their recordings."""
    plateaus = robot.sample_configurations(plateaus, seed=3)
    first = record(robot, errors, plateaus=plateaus, blind=blind1, orientation=poses)
    second = record(robot, errors, plateaus=plateaus, blind=blind2, tool=SECOND, seed=4)
    write_calibration_cell_bag(path, first, measured_topic='/body/p1',
                               more=[('/body/p2', second)])
    return first, second


def capture(tmp_path, capsys, *options, topics=('/body/p1', '/body/p2')):
    return run_cli(['capture', robot_path('puma600'), '--bag', str(tmp_path / 'cell'),
                    '--measured', *topics, '--output', str(tmp_path / 'm.csv'), '--lag',
                    str(LAG), *options], capsys)


def test_two_point_topics_give_a_body_row_per_posture(tmp_path, capsys, puma):  # noqa: F811
    robot, errors = puma
    first, second = body_bag(tmp_path / 'cell', robot, errors, blind2=[1, 3])
    status, out, err = capture(tmp_path, capsys)
    assert (status, err) == (0, '')
    assert out == '5 rows from 5 still segments (0 skipped); /body/p1 in 5; /body/p2 in 3\n'
    lines = open(tmp_path / 'm.csv').read().splitlines()
    assert lines[0] == ','.join(list(robot.joint_names) + NAMES)
    # Point 2 not seen in holds 2 and 4: its three cells are empty.
    assert [line.endswith(',,,') for line in lines[1:]] == [False, True, False, True, False]
    data = read_measurements(str(tmp_path / 'm.csv'), robot, point_columns=NAMES)
    assert data.point_names == ('x1 y1 z1', 'x2 y2 z2')
    assert data.posture.tolist() == [0, 0, 1, 2, 2, 3, 4, 4]
    # Each point is the mean of its own topic's readings in the hold (by hand), near
    # the true point to the noise.
    for j, recording, plateaus in ((0, first, [0, 1, 2, 3, 4]), (1, second, [0, 2, 4])):
        check_rows(data.subset(np.flatnonzero(data.point == j)), recording, plateaus)


def test_a_posture_without_any_point_is_skipped(tmp_path, capsys, puma):  # noqa: F811
    robot, errors = puma
    body_bag(tmp_path / 'cell', robot, errors, blind1=[2, 4], blind2=[2])
    status, out, _ = capture(tmp_path, capsys)
    assert status == 0
    assert out == ('4 rows from 5 still segments (1 skipped: 1 no measurement in the '
                   'interval); /body/p1 in 3; /body/p2 in 4\n')
    data = read_measurements(str(tmp_path / 'm.csv'), robot, point_columns=NAMES)
    assert data.posture.max() == 3 and data.count == 7


def test_count_keeps_the_first_postures(tmp_path, capsys, puma):  # noqa: F811
    robot, errors = puma
    first, _ = body_bag(tmp_path / 'cell', robot, errors, blind1=[0])
    status, out, _ = capture(tmp_path, capsys, '--count', '2')
    assert status == 0 and out.startswith('2 rows from')
    data = read_measurements(str(tmp_path / 'm.csv'), robot, point_columns=NAMES)
    np.testing.assert_allclose(data.q[data.posture == 0][0], first.truth.q[0], atol=1e-9)
    assert data.point.tolist() == [1, 0, 1]


def test_a_pose_topic_gives_its_position(tmp_path, capsys, puma):  # noqa: F811
    robot, errors = puma
    first, _ = body_bag(tmp_path / 'cell', robot, errors, poses=True)
    status, out, _ = capture(tmp_path, capsys)
    assert status == 0
    data = read_measurements(str(tmp_path / 'm.csv'), robot, point_columns=NAMES)
    check_rows(data.subset(np.flatnonzero(data.point == 0)), first, [0, 1, 2, 3, 4])


@pytest.mark.parametrize('topics, options, message', [
    (('/body/p1', '/body/p3'), (), 'no topic /body/p3'),
    (('/body/p1', '/body/p1'), (), '--measured names topic /body/p1 twice'),
    (('/body/p1', '/body/p2'), ('--drive', 'poses.csv', '--trajectory-topic', '/t'),
     '--drive takes one --measured topic'),
])
def test_bad_topics_are_one_line(tmp_path, capsys, puma, topics, options,  # noqa: F811
                                 message):
    robot, errors = puma
    body_bag(tmp_path / 'cell', robot, errors, plateaus=2)
    status, out, err = capture(tmp_path, capsys, *options, topics=topics)
    assert status == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / 'm.csv').exists()


def test_two_point_topics_live_over_dds(tmp_path, monkeypatch, puma):  # noqa: F811
    """Three 1.2 s holds published at real time on two topics, one hidden in hold 2."""
    robot, errors = puma
    domain = free_domain()
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    plateaus = robot.sample_configurations(3, seed=7)
    first = record(robot, errors, plateaus=plateaus, hold=1.2, seed=7)
    second = record(robot, errors, plateaus=plateaus, hold=1.2, seed=8, tool=SECOND,
                    blind=[1])
    topics = ['/body/p1', '/body/p2']
    argv = [os.path.join(BIN, 'scrpe'), 'capture', robot_path('puma600'), '--measured',
            *topics, '--lag', str(LAG), '--output', str(tmp_path / 'm.csv'), '--timeout',
            '120', '--count', '3']
    status, out, err = live_capture(argv, domain, first, more=[second], topics=topics)
    assert status == 0, err
    assert out == '3 rows from 3 still segments (0 skipped); /body/p1 in 3; /body/p2 in 2\n'
    data = read_measurements(str(tmp_path / 'm.csv'), robot, point_columns=NAMES)
    assert data.posture.tolist() == [0, 0, 1, 2, 2]
    # Best effort: a reading lost on a loaded machine would change a mean a little.
    check_rows(data.subset(np.flatnonzero(data.point == 0)), first, [0, 1, 2], exact=False)
    check_rows(data.subset(np.flatnonzero(data.point == 1)), second, [0, 2], exact=False)

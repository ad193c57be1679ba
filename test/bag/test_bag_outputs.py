# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The output table drives ``scrpe bag``: its rows are the bag's topics and the CSV's columns."""

import csv

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.bag.message_types import template_message, typestore
from scrpe_ros.bag.processing import process_bag, read_messages
from scrpe_ros.bag.storage import synthetic_joint_states, write_joint_state_bag
from scrpe_ros.correction.cdr import FixedLayoutEncoder, output_encoder, output_encoders
from scrpe_ros.correction.outputs import Output, OUTPUTS
from scrpe_ros.correction.pose_corrector import PoseCorrector
from scrpe_ros.correction.topics import FLOAT64_MULTI_ARRAY, POINT_STAMPED, POSE_STAMPED, \
    TWIST_STAMPED
from scrpe_ros.evaluation.pose_record import PoseRecord
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model_loading import load_compiled_model


def values_of(message, msgtype):
    """Return the float64 values a message holds, in message order (rosbags' objects)."""
    if msgtype == POSE_STAMPED:
        p, o = message.pose.position, message.pose.orientation
        return [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    if msgtype == POINT_STAMPED:
        return [message.point.x, message.point.y, message.point.z]
    if msgtype == TWIST_STAMPED:
        linear, angular = message.twist.linear, message.twist.angular
        return [linear.x, linear.y, linear.z, angular.x, angular.y, angular.z]
    assert msgtype == FLOAT64_MULTI_ARRAY
    return list(message.data)


@pytest.fixture(scope='module')
def processed(tmp_path_factory):
    """Run a bag through ``process_bag`` with a CSV; return what the tests read back."""
    path = tmp_path_factory.mktemp('outputs')
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    corrector = PoseCorrector(robot, load_compiled_model(robot, 2, use_cache=False), errors)
    samples = synthetic_joint_states(robot.joint_names, 40, bad_every=0, seed=9)
    write_joint_state_bag(path / 'in', samples)
    process_bag(path / 'in', path / 'out', corrector, base_frame='world',
                csv_path=str(path / 'out.csv'))
    from rosbags.rosbag2 import Reader
    with Reader(path / 'out') as reader:
        connections = [(c.topic, c.msgtype) for c in reader.connections]
    with open(path / 'out.csv', newline='') as stream:
        rows = list(csv.reader(stream))
    return robot, errors, samples, connections, read_messages(path / 'out'), rows


def test_every_row_is_a_bag_topic_and_its_csv_columns_in_table_order(processed):
    robot, errors, samples, connections, messages, rows = processed
    assert connections == OUTPUTS.topics()
    header, data = rows[0], rows[1:]
    assert header == ['stamp', *robot.joint_names, *OUTPUTS.csv_columns]
    assert len(data) == len(samples) == 40
    first = 1 + robot.dof
    for name in OUTPUTS.csv_order:  # each row's columns: its messages' values
        output = OUTPUTS[name]
        columns = [header.index(c) for c in output.csv]
        assert columns == list(range(first, first + len(columns)))
        first += len(columns)
        for k, (_, message) in enumerate(messages[output.topic()]):
            values = values_of(message, output.msgtype)
            assert [float(data[k][c]) for c in columns] == values
    assert first == len(header)


def test_every_row_carries_its_record_fields(processed):
    """Each topic's values are its row's fields of the record, checked against exact FK."""
    robot, errors, samples, _, messages, _ = processed
    by_field = {}
    for output in OUTPUTS:
        assert len(messages[output.topic()]) == len(samples)
        for _, message in messages[output.topic()]:
            if output.msgtype != FLOAT64_MULTI_ARRAY:
                assert message.header.frame_id == 'world'
            for name, value in zip(output.fields, values_of(message, output.msgtype)):
                by_field.setdefault(name, []).append(value)
    assert sorted(by_field) == sorted(PoseRecord._fields)
    q = np.array([[dict(zip(s.names, s.positions))[n] for n in robot.joint_names]
                  for s in samples])
    exact = exact_pose(robot, q, errors)
    nominal = exact_pose(robot, q)
    for axis, column in zip('xyz', range(3)):
        assert np.abs(np.array(by_field[f'corrected_{axis}']) - exact[:, column, 3]).max() \
            < 1e-7
        assert np.abs(np.array(by_field[f'nominal_{axis}']) - nominal[:, column, 3]).max() \
            < 1e-12
        assert np.abs(np.array(by_field[f'd{axis}'])
                      - (exact[:, column, 3] - nominal[:, column, 3])).max() < 1e-7
    assert np.abs(np.array(by_field['position_error'])
                  - np.linalg.norm(exact[:, :3, 3] - nominal[:, :3, 3], axis=1)).max() < 1e-7


@pytest.mark.parametrize('frame', ['base_link', '', 'a_much_longer_frame_name'])
def test_our_bytes_are_rosbags_bytes_both_ways(frame):
    """Encode with ours, decode with rosbags, and rosbags' serialiser gives our bytes."""
    ts = typestore()
    rng = np.random.default_rng(len(frame))
    outputs = list(OUTPUTS) + [
        Output('corrected_point', POINT_STAMPED, PoseRecord._fields[0:3]),
        Output('errors', FLOAT64_MULTI_ARRAY, PoseRecord._fields[14:20])]
    for output in outputs:
        encoder = output_encoder(output, frame)
        values = rng.normal(size=(5, len(output.fields)))
        sec, nanosec = rng.integers(0, 2**31 - 1, 5), rng.integers(0, 10**9, 5)
        for k, raw in enumerate(encoder.encode(sec, nanosec, values)):
            assert raw == encoder.encode_one(int(sec[k]), int(nanosec[k]), values[k].tolist())
            message = ts.deserialize_cdr(raw, output.msgtype)
            assert values_of(message, output.msgtype) == values[k].tolist()
            if output.msgtype == FLOAT64_MULTI_ARRAY:
                (dimension,) = message.layout.dim
                assert (dimension.label, dimension.size, dimension.stride) == \
                    (','.join(output.labels), len(output.fields), len(output.fields))
                assert message.layout.data_offset == 0
                continue
            stamp = message.header.stamp
            assert (stamp.sec, stamp.nanosec, message.header.frame_id) == \
                (sec[k], nanosec[k], frame)
            reference = template_message(output.msgtype, frame, int(sec[k]),
                                         int(nanosec[k]), values[k])
            assert bytes(ts.serialize_cdr(reference, output.msgtype)) == raw


def test_a_row_that_does_not_fit_is_refused():
    fields = PoseRecord._fields
    good = list(OUTPUTS)
    with pytest.raises(ValueError, match='consecutive PoseRecord fields'):
        type(OUTPUTS)(good + [Output('odd', TWIST_STAMPED, fields[14:17] + fields[20:23])],
                      OUTPUTS.csv_order)
    with pytest.raises(ValueError, match='one CSV column per field'):
        type(OUTPUTS)(good[:3] + [good[3]._replace(csv=('position_error_m',))],
                      OUTPUTS.csv_order)
    with pytest.raises(ValueError, match='csv_order must name each output'):
        type(OUTPUTS)(good, OUTPUTS.csv_order[:2])
    with pytest.raises(ValueError, match='unique'):
        type(OUTPUTS)(good + [good[0]], OUTPUTS.csv_order)
    with pytest.raises(ValueError, match='carries 7 values, the row names 3 fields'):
        output_encoder(Output('short', POSE_STAMPED, fields[0:3]), 'base_link')
    with pytest.raises(ValueError, match='no fixed layout'):
        FixedLayoutEncoder('sensor_msgs/msg/JointState')
    assert [e.count for e in output_encoders('base_link')] == [len(o.fields) for o in OUTPUTS]

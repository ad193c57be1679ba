# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The output table: today's topic names and CSV columns (contracts), the whole record."""

from scrpe_ros.correction.outputs import OUTPUT_TOPICS, output_topics, OUTPUTS
from scrpe_ros.correction.topics import FLOAT64_MULTI_ARRAY, POSE_STAMPED, TWIST_STAMPED
from scrpe_ros.evaluation.pose_record import PoseRecord


def test_the_table_names_the_topics_and_csv_columns_users_rely_on():
    assert OUTPUT_TOPICS == (('corrected_pose', POSE_STAMPED), ('nominal_pose', POSE_STAMPED),
                             ('pose_error', TWIST_STAMPED),
                             ('error_magnitude', FLOAT64_MULTI_ARRAY))
    assert output_topics('arm')[0] == ('/arm/corrected_pose', POSE_STAMPED)
    pose = ['x', 'y', 'z', 'qx', 'qy', 'qz', 'qw']
    assert list(OUTPUTS.csv_columns) == [f'nominal_{c}' for c in pose] + [
        f'corrected_{c}' for c in pose] + ['position_error_m', 'orientation_error_rad']
    assert OUTPUTS['error_magnitude'].labels == ('position_error_m', 'orientation_error_rad')


def test_the_rows_carry_the_whole_record_in_its_order():
    """The node's record is exactly its messages, one after the other (no field twice)."""
    carried = [f for output in OUTPUTS for f in output.fields]
    assert tuple(carried) == PoseRecord._fields
    assert [(o.start, o.stop) for o in OUTPUTS] == [(0, 7), (7, 14), (14, 20), (20, 22)]
    record = PoseRecord(*map(float, range(22)))
    assert record.nominal_position == record[OUTPUTS['nominal_pose'].start:][:3]
    assert [record[k] for k in OUTPUTS.csv_indices] == [
        getattr(record, f) for name in OUTPUTS.csv_order for f in OUTPUTS[name].fields]


#: The record's groups and the fields each one names, in the order the record holds them.
GROUPS = (
    ('corrected_position', ('corrected_x', 'corrected_y', 'corrected_z')),
    ('corrected_quaternion', ('corrected_qx', 'corrected_qy', 'corrected_qz', 'corrected_qw')),
    ('nominal_position', ('nominal_x', 'nominal_y', 'nominal_z')),
    ('nominal_quaternion', ('nominal_qx', 'nominal_qy', 'nominal_qz', 'nominal_qw')),
    ('position_delta', ('dx', 'dy', 'dz')),
    ('rotation_vector', ('rx', 'ry', 'rz')),
    ('magnitudes', ('position_error', 'orientation_error')),
)


def test_each_group_of_the_record_is_the_fields_it_names():
    """Every group property is a plain tuple of its named fields; the groups tile the rows."""
    record = PoseRecord(*map(float, range(22)))  # a different value in every field
    for name, fields in GROUPS:
        value = getattr(record, name)
        assert type(value) is tuple, name
        assert value == tuple(getattr(record, f) for f in fields), name
    assert sum((fields for _, fields in GROUPS), ()) == PoseRecord._fields
    rows = {'corrected_pose': ('corrected_position', 'corrected_quaternion'),
            'nominal_pose': ('nominal_position', 'nominal_quaternion'),
            'pose_error': ('position_delta', 'rotation_vector'),
            'error_magnitude': ('magnitudes',)}
    for row, names in rows.items():
        output = OUTPUTS[row]
        assert sum((getattr(record, n) for n in names), ()) == record[output.start:output.stop]

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The shared joint-state core: quaternions, joint matching, batch equals single."""

from conftest import errors_path, robot_path
import numpy as np
import pytest
from scrpe_ros.correction.pose_corrector import BadJointState, PoseCorrector
from scrpe_ros.evaluation.compiled import evaluate_exact
from scrpe_ros.model.errors_file import load_errors
from scrpe_ros.model.kinematics import link_transforms
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.model.rotations import rotation_to_quaternion
from scrpe_ros.model_loading import load_compiled_model


def quaternion_matrix(q):
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)],
        -2)


def test_quaternions_single_and_batch_agree_and_invert():
    rng = np.random.default_rng(3)
    n = 500
    R = link_transforms(rng.uniform(-3, 3, n), 0, 0, rng.uniform(-3, 3, n),
                        rng.uniform(-3, 3, n))[:, :3, :3]
    # The four branches of Shepperd's method, including half turns.
    R = np.concatenate([R, [np.eye(3), np.diag([1., -1, -1]), np.diag([-1., 1, -1]),
                            np.diag([-1., -1, 1])]])
    batch = rotation_to_quaternion(R)
    single = np.array([rotation_to_quaternion(r) for r in R])
    assert np.array_equal(batch, single)  # one formula for floats and arrays
    assert np.abs(quaternion_matrix(batch) - R).max() < 1e-14
    assert (batch[:, 3] >= 0).all()
    assert np.allclose(np.linalg.norm(batch, axis=1), 1, atol=1e-15)


@pytest.fixture(scope='module')
def corrector():
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    return PoseCorrector(robot, load_compiled_model(robot, 2, use_cache=False), errors,
                         prefix='arm_')


def test_joint_matching_by_name_with_extras(corrector):
    q = corrector.joint_vector(['gripper', 'arm_joint3', 'arm_joint1', 'arm_joint2'],
                               [9.0, 0.3, 0.1, 0.2])
    assert q.tolist() == [0.1, 0.2, 0.3]


@pytest.mark.parametrize('names,positions,message', [
    (['arm_joint1', 'arm_joint2'], [0.1, 0.2], 'missing joint arm_joint3'),
    (['arm_joint1', 'arm_joint2', 'arm_joint3'], [0.1, float('nan'), 0.3],
     'non-finite position for arm_joint2'),
    (['arm_joint1', 'arm_joint2', 'arm_joint3'], [0.1, 0.2], '3 names but 2 positions'),
    (['arm_joint1', 'arm_joint2', 'arm_joint3'], [],
     r'^no positions \(3 names; only velocities or efforts\?\)$'),
])
def test_bad_joint_states_name_the_problem(corrector, names, positions, message):
    with pytest.raises(BadJointState, match=message):
        corrector.joint_vector(names, positions)


def test_batch_equals_single_and_exact(corrector):
    rng = np.random.default_rng(5)
    Q = rng.uniform(-2, 2, size=(50, 3))
    batch = corrector.correct_batch(Q)
    assert batch.shape == (50, 22)
    for k in (0, 17, 49):
        one = np.array(corrector.record(Q[k].tolist()))
        assert np.abs(one[0:3] - batch[k, 0:3]).max() < 1e-15  # corrected position
        assert np.abs(one[3:7] - batch[k, 3:7]).max() < 1e-12  # corrected quaternion
        assert np.abs(one[20:22] - batch[k, 20:22]).max() < 1e-15  # magnitudes
    exact = evaluate_exact(corrector.robot, Q, corrector.errors)
    assert np.abs(batch[:, 0:3] - exact.corrected[:, :3, 3]).max() < 1e-7
    assert np.abs(quaternion_matrix(batch[:, 3:7]) - exact.corrected[:, :3, :3]).max() < 1e-6
    # The batch records are the batch evaluation's matrices, through rotation_to_quaternion.
    assert np.array_equal(batch, record_fields(corrector.compiled.evaluate(Q, corrector.errors)))


def record_fields(result):
    """Return an EvaluationResult's 22 numbers (..., 22), PoseRecord order, from matrices."""
    parts = [result.corrected[..., :3, 3], rotation_to_quaternion(result.corrected[..., :3, :3]),
             result.nominal[..., :3, 3], rotation_to_quaternion(result.nominal[..., :3, :3]),
             result.dT[..., :3, 3], result.rotation_vector,
             np.stack([result.position_error, result.orientation_error], axis=-1)]
    return np.concatenate(parts, axis=-1)


def test_the_node_record_is_the_evaluation_of_the_model():
    """The flat record equals the matrices of evaluate(), single and batch, and exact."""
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    corrector = PoseCorrector(robot, load_compiled_model(robot, 2, use_cache=False), errors)
    rng = np.random.default_rng(8)
    Q = rng.uniform(-2, 2, size=(20, 3))
    batch = corrector.correct_batch(Q)
    exact = evaluate_exact(robot, Q, corrector.errors)
    for k in range(20):
        record = corrector.record(Q[k].tolist())
        assert len(record) == 22 and all(type(v) is float for v in record)
        assert np.array_equal(np.array(record), record_fields(
            corrector.compiled.evaluate(Q[k], corrector.errors)))
        assert np.abs(np.array(record) - batch[k]).max() < 1e-12
        assert record.corrected_position == tuple(record[:3])
        assert np.abs(np.array(record.corrected_position)
                      - exact.corrected[k, :3, 3]).max() < 1e-7
        assert np.abs(np.array(record.position_delta) - exact.dp[k]).max() < 1e-7
        assert abs(record.position_error - exact.position_error[k]) < 1e-7


def test_new_errors_take_effect_from_the_next_record():
    """set_errors pushes the errors to the model; records before and after differ."""
    robot = load_robot(robot_path('planar3'))
    errors = load_errors(errors_path('planar3'), robot)
    corrector = PoseCorrector(robot, load_compiled_model(robot, 2, use_cache=False))
    q = [0.4, -0.3, 0.8]
    nominal = corrector.record(q)
    assert nominal.magnitudes == (0.0, 0.0)
    assert nominal.corrected_position == nominal.nominal_position
    corrector.set_errors(errors)
    corrected = corrector.record(q)
    exact = evaluate_exact(robot, np.array(q), corrector.errors)
    assert np.abs(np.array(corrected.corrected_position) - exact.corrected[:3, 3]).max() < 1e-7
    assert corrected.position_error > 1e-4
    corrector.set_errors(np.zeros((3, 5)))
    assert corrector.record(q) == nominal


def test_partial_joint_states_merge_by_name(corrector):
    """Two drivers: arm joints 1-2 in one message, 3 with a gripper in another."""
    from scrpe_ros.correction.pose_corrector import INCOMPLETE, NO_ROBOT_JOINT, \
        SkippedJointState, STALE
    ms = 10 ** 6
    with pytest.raises(SkippedJointState) as info:
        corrector.merge(['arm_joint1', 'arm_joint2'], [0.1, 0.2], 0)
    assert info.value.reason == INCOMPLETE
    with pytest.raises(SkippedJointState) as info:
        corrector.merge(['gripper'], [0.04], 5 * ms)
    assert info.value.reason == NO_ROBOT_JOINT
    assert corrector.merge(['gripper', 'arm_joint3'], [0.04, 0.3], 10 * ms) == [0.1, 0.2, 0.3]
    # Each message that updates a robot joint gives the merged state ...
    assert corrector.merge(['arm_joint2', 'arm_joint1'], [0.25, 0.15], 20 * ms) == \
        [0.15, 0.25, 0.3]
    # ... until a joint's latest value is older than max_joint_age (0.5 s).
    assert corrector.merge(['arm_joint1', 'arm_joint2'], [0.1, 0.2], 510 * ms) == \
        [0.1, 0.2, 0.3]
    with pytest.raises(SkippedJointState) as info:
        corrector.merge(['arm_joint1', 'arm_joint2'], [0.1, 0.2], 511 * ms)
    assert info.value.reason == STALE
    assert corrector.merge(['arm_joint3'], [0.35], 512 * ms) == [0.1, 0.2, 0.35]
    # A message with every joint is the joint_values of today, and resets the ages.
    names = ['gripper', 'arm_joint3', 'arm_joint1', 'arm_joint2']
    assert corrector.merge(names, [9.0, 0.3, 0.1, 0.2], 2000 * ms) == \
        corrector.joint_values(names, [9.0, 0.3, 0.1, 0.2])
    # Bad messages are refused as before and merge nothing.
    with pytest.raises(BadJointState, match='non-finite position for arm_joint1'):
        corrector.merge(['arm_joint1'], [float('nan')], 2001 * ms)
    with pytest.raises(BadJointState, match='joint named twice: arm_joint1'):
        corrector.merge(['arm_joint1', 'arm_joint1'], [0.5, 0.6], 2001 * ms)
    with pytest.raises(BadJointState, match='2 names but 1 positions'):
        corrector.merge(['arm_joint1', 'arm_joint2'], [0.5], 2001 * ms)
    assert corrector.merge(['arm_joint3'], [0.3], 2002 * ms) == [0.1, 0.2, 0.3]


def test_merge_ignores_a_gripper_message_whatever_it_holds_and_unstamped_joints(corrector):
    """No robot joint: ignored before any check; a stamp of 0 is unknown, never stale."""
    from scrpe_ros.correction.pose_corrector import JointMerger, NO_ROBOT_JOINT, SkippedJointState
    merger = JointMerger(['a', 'b', 'c'])
    for names, positions in ((['gripper'], []), (['gripper', 'gripper'], [0.1, 0.2]),
                             (['gripper'], [float('nan')])):
        with pytest.raises(SkippedJointState) as info:
            merger.merge(names, positions, 10)
        assert info.value.reason == NO_ROBOT_JOINT
    # One driver leaves its stamps at 0 (unknown), the other stamps: never stale.
    with pytest.raises(SkippedJointState):
        merger.merge(['a', 'b'], [1.0, 2.0], 0)
    assert merger.merge(['c'], [3.0], 10 ** 9) == [1.0, 2.0, 3.0]
    assert merger.merge(['c'], [3.5], 5 * 10 ** 9) == [1.0, 2.0, 3.5]
    with pytest.raises(ValueError, match='max_joint_age must be positive and finite'):
        JointMerger(['a'], float('inf'))

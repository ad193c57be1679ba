# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
A simulated calibration cell: the tests' stand-in for a robot, a tracker and a recorder.

:func:`simulate_cell_recording` makes the joint states and tracker readings a cell
records, from the exact perturbed kinematics; :func:`write_calibration_cell_bag` writes
them as a bag, for ``scrpe capture`` (test/calibration/test_capture.py, the examples of
docs/calibration.md).
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np
from scrpe_ros.bag.message_types import template_message, typestore
from scrpe_ros.bag.storage import joint_state_cdr, JointStateSample
from scrpe_ros.bag.writing import atomic_bag_writer
from scrpe_ros.calibration.measurements import Measurements
from scrpe_ros.correction.topics import JOINT_STATE, POINT_STAMPED, POSE_STAMPED
from scrpe_ros.model.description import RobotDescription
from scrpe_ros.model.kinematics import exact_pose
from scrpe_ros.model.rotations import frame_transforms, rotation_to_quaternion


@dataclass
class CellRecording:
    """
    A simulated calibration-cell recording (:func:`simulate_cell_recording`).

    ``joint_states``: [(stamp ns, names, positions SI)]; ``measurements``: [(stamp ns,
    point m, (qx, qy, qz, qw) or None)]; ``truth``: the plateaus' joints and their
    noiseless measurements; ``holds_ns``: each plateau's first and last joint stamp.
    """

    joint_states: List[Tuple[int, List[str], List[float]]]
    measurements: List[Tuple[int, np.ndarray, Optional[np.ndarray]]]
    truth: Measurements
    holds_ns: List[Tuple[int, int]]


def simulate_cell_recording(robot: RobotDescription, plateaus: Union[int, np.ndarray] = 5,
                            hold: Union[float, Sequence[float]] = 1.5, ramp: float = 0.5,
                            errors=None, measurement_frame: Optional[np.ndarray] = None,
                            noise: float = 1e-4, angle_noise: float = 0.0,
                            lag: float = 0.05, joint_rate: float = 100.0,
                            measurement_rate: float = 50.0, orientation: bool = False,
                            blind: Sequence[int] = (), split: bool = True,
                            start_ns: int = 1_700_000_000 * 10**9,
                            seed: int = 0, tool: Optional[np.ndarray] = None,
                            target: Optional[np.ndarray] = None) -> CellRecording:
    """
    Record a robot holding ``plateaus`` and a tracker measuring its tool point.

    ``plateaus``: joint vectors (K, N), SI, or a count of random ones within the joint
    limits (:meth:`RobotDescription.sample_configurations`). The robot ramps at constant
    speed (``ramp`` s) from an offset start to each plateau in turn, holds it ``hold`` s
    (one value, or one per plateau) and ramps away. Joint states at ``joint_rate`` Hz;
    with ``split`` each tick is two messages (the first half of the joints, reversed,
    with a moving ``gripper_joint``; then the rest), as two drivers would publish. The
    tracker reads at ``measurement_rate`` Hz the pose ``measurement_frame`` (4x4,
    default identity) . exact_pose(robot, q(t - lag), errors): the tool point with
    Gaussian ``noise`` (m per axis) and, with ``orientation``, the frame with a rotation
    of ``angle_noise`` (rad per axis); its stamps are ``lag`` s after the robot's. The
    plateaus listed in ``blind`` get no readings (the tracker lost the target).
    ``tool`` (4x4, default identity) is composed on the right: another point on the tool.
    With ``target`` (4x4, in the robot's world frame) the tracker is a camera at ``tool``
    seeing that fixed target: it reads inverse(exact_pose . tool) . target (eye in hand;
    ``measurement_frame`` unused).
    """
    rng = np.random.default_rng(seed)
    if isinstance(plateaus, (int, np.integer)):
        plateaus = robot.sample_configurations(int(plateaus), seed=seed)
    plateaus = np.asarray(plateaus, dtype=float).reshape(-1, robot.dof)
    holds = np.broadcast_to(np.asarray(hold, dtype=float), (len(plateaus),))
    frame = np.eye(4) if measurement_frame is None else np.asarray(measurement_frame)
    offset = 0.3 * np.ones(robot.dof)
    # Knots of the piecewise-linear trajectory (s from the start): ramp, hold, ..., ramp.
    times, points, holds_s = [0.0], [plateaus[0] - offset], []
    for k, q in enumerate(plateaus):
        times += [times[-1] + ramp, times[-1] + ramp + holds[k]]
        points += [q, q]
        holds_s.append((times[-2], times[-1]))
    times.append(times[-1] + ramp)
    points.append(plateaus[-1] + offset)
    times, points = np.array(times), np.array(points)

    def trajectory(t):
        t = np.atleast_1d(t)
        out = np.empty((len(t), robot.dof))
        for j in range(robot.dof):
            out[:, j] = np.interp(t, times, points[:, j])
        return out

    joint_t = np.arange(0.0, times[-1], 1.0 / joint_rate)
    Q = trajectory(joint_t)
    names = list(robot.joint_names)
    half = (len(names) + 1) // 2 if split else len(names)
    joint_states = []
    for t, q in zip(joint_t, Q):
        stamp = start_ns + int(round(t * 1e9))
        first = names[:half][::-1] + ['gripper_joint']
        joint_states.append((stamp, first, [float(v) for v in q[:half][::-1]]
                             + [0.02 * math.sin(3 * t)]))
        if half < len(names):
            joint_states.append((stamp, names[half:], [float(v) for v in q[half:]]))
    hold_stamps = []
    for first, last in holds_s:
        inside = joint_t[(joint_t >= first) & (joint_t <= last)]
        hold_stamps.append((start_ns + int(round(inside[0] * 1e9)),
                            start_ns + int(round(inside[-1] * 1e9))))

    # The tracker's clock starts 3 ms off the robot's ticks, as an unsynchronised one would.
    measured_t = np.arange(0.003, times[-1] + lag, 1.0 / measurement_rate)
    tool = np.eye(4) if tool is None else np.asarray(tool)

    def seen(q):
        carried = exact_pose(robot, q, errors) @ tool
        return frame @ carried if target is None else np.linalg.inv(carried) @ target

    poses = seen(trajectory(measured_t - lag))
    points_m = poses[:, :3, 3] + rng.normal(0.0, noise, (len(measured_t), 3))
    rotations = poses[:, :3, :3]
    if orientation and angle_noise:
        small = np.hstack([np.zeros((len(measured_t), 3)),
                           rng.normal(0.0, angle_noise, (len(measured_t), 3))])
        rotations = rotations @ frame_transforms(small)[:, :3, :3]
    quaternions = rotation_to_quaternion(rotations)
    measurements = []
    for t, point, quaternion in zip(measured_t, points_m, quaternions):
        robot_t = t - lag
        if any(holds_s[k][0] - 0.1 <= robot_t <= holds_s[k][1] + 0.1 for k in blind):
            continue
        measurements.append((start_ns + int(round(t * 1e9)), point,
                             quaternion if orientation else None))

    true_poses = seen(plateaus)
    truth = Measurements(q=plateaus.copy(), position=true_poses[:, :3, 3],
                         rotation=true_poses[:, :3, :3] if orientation else None)
    return CellRecording(joint_states, measurements, truth, hold_stamps)


def write_calibration_cell_bag(path, recording, joint_topic: str = '/joint_states',
                               measured_topic: str = '/tracker/point',
                               storage: str = 'sqlite3', delay_ns: int = 2_000_000,
                               more: Sequence[Tuple[str, CellRecording]] = ()) -> int:
    """
    Write a calibration-cell recording into a new bag (atomically); returns the count.

    ``recording``: a :class:`CellRecording` (:func:`simulate_cell_recording`).
    JointStates on ``joint_topic``; on ``measured_topic`` a geometry_msgs/msg/PointStamped
    per reading, or a PoseStamped when the recording has orientations (frame ``tracker``).
    Each message is written at its header stamp plus ``delay_ns`` (the recorder receives
    it a little later). ``more``: (topic, recording) of further measured topics, their
    readings only (the points of a marker body).
    """
    ts = typestore()
    events = [(stamp, 0, joint_state_cdr(JointStateSample(stamp, names, positions)))
              for stamp, names, positions in recording.joint_states]
    types = []
    for kind, (_, readings) in enumerate([(measured_topic, recording)] + list(more), 1):
        poses = any(quaternion is not None for _, _, quaternion in readings.measurements)
        msgtype = POSE_STAMPED if poses else POINT_STAMPED
        types.append(msgtype)
        for stamp, point, quaternion in readings.measurements:
            sec, nanosec = divmod(int(stamp), 10**9)
            values = list(point) + (list(quaternion) if poses else [])
            message = template_message(msgtype, 'tracker', sec, nanosec, values)
            events.append((stamp, kind, bytes(ts.serialize_cdr(message, msgtype))))
    events.sort(key=lambda event: event[0])
    with atomic_bag_writer(path, storage) as writer:
        connections = [writer.add_connection(joint_topic, JOINT_STATE, typestore=ts)] + [
            writer.add_connection(topic, msgtype, typestore=ts) for topic, msgtype in
            zip([measured_topic] + [topic for topic, _ in more], types)]
        for stamp, kind, data in events:
            writer.write(connections[kind], int(stamp) + delay_ns, data)
    return len(events)

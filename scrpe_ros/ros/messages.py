"""
A :class:`~scrpe_ros.compiled.PoseRecord` as ROS 2 messages (no rclpy).

What the node publishes for one joint state, all in the base frame, SI units:

- corrected pose (``geometry_msgs/PoseStamped``): nominal 0T_N + dT (Eq. 14), rotation
  re-orthonormalised;
- nominal pose (``geometry_msgs/PoseStamped``): 0T_N (Eq. 2);
- pose error (``geometry_msgs/TwistStamped``): linear = dp in metres, angular = the
  rotation vector from the nominal to the corrected orientation in radians;
- error magnitude (``std_msgs/Float64MultiArray``): [|dp| m, |rotation vector| rad],
  one dimension of size 2 labelled :data:`MAGNITUDE_LAYOUT_LABEL`.

The node makes the four messages once (:func:`empty_messages`) and refills them for
every state (:func:`fill_messages`): publishing serialises them, so reuse is safe and
saves building a dozen message objects per state.
"""

from typing import NamedTuple

from geometry_msgs.msg import PoseStamped, TwistStamped
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout

from ..compiled import PoseRecord
from ..topics import MAGNITUDE_LABELS, MAGNITUDE_LAYOUT_LABEL


def magnitude_layout() -> MultiArrayLayout:
    """Return the layout of every error-magnitude message: one dimension of size 2."""
    return MultiArrayLayout(dim=[MultiArrayDimension(
        label=MAGNITUDE_LAYOUT_LABEL, size=len(MAGNITUDE_LABELS),
        stride=len(MAGNITUDE_LABELS))], data_offset=0)


class CorrectionMessages(NamedTuple):
    """The four messages of one joint state."""

    corrected_pose: PoseStamped
    nominal_pose: PoseStamped
    pose_error: TwistStamped
    error_magnitude: Float64MultiArray


def empty_messages(frame_id: str) -> CorrectionMessages:
    """Four messages in ``frame_id`` to fill with :func:`fill_messages`."""
    return CorrectionMessages(
        corrected_pose=PoseStamped(header=Header(frame_id=frame_id)),
        nominal_pose=PoseStamped(header=Header(frame_id=frame_id)),
        pose_error=TwistStamped(header=Header(frame_id=frame_id)),
        error_magnitude=Float64MultiArray(layout=magnitude_layout()))


def fill_messages(messages: CorrectionMessages, record: PoseRecord,
                  stamp) -> CorrectionMessages:
    """
    Write one :class:`~scrpe_ros.compiled.PoseRecord` into ``messages``; return them.

    ``stamp`` is the joint state's header stamp (``builtin_interfaces/Time``), so that
    each output can be matched to the state it was computed from. The node fills the
    same four messages for every state (publishing copies them out); the record's 22
    floats go straight into the fields.
    """
    (cx, cy, cz, cqx, cqy, cqz, cqw, nx, ny, nz, nqx, nqy, nqz, nqw,
     dx, dy, dz, rx, ry, rz, position_error, orientation_error) = record
    corrected, nominal, error, magnitude = messages
    corrected.header.stamp = stamp
    pose = corrected.pose
    point, orientation = pose.position, pose.orientation
    point.x, point.y, point.z = cx, cy, cz
    orientation.x, orientation.y, orientation.z, orientation.w = cqx, cqy, cqz, cqw
    nominal.header.stamp = stamp
    pose = nominal.pose
    point, orientation = pose.position, pose.orientation
    point.x, point.y, point.z = nx, ny, nz
    orientation.x, orientation.y, orientation.z, orientation.w = nqx, nqy, nqz, nqw
    error.header.stamp = stamp
    twist = error.twist
    linear, angular = twist.linear, twist.angular
    linear.x, linear.y, linear.z = dx, dy, dz
    angular.x, angular.y, angular.z = rx, ry, rz
    magnitude.data = [position_error, orientation_error]
    return messages

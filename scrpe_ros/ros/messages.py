"""
A :class:`~scrpe_ros.correction.Correction` as ROS 2 messages (no rclpy).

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

from ..correction import Correction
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


def _set_pose(msg: PoseStamped, stamp, position, quaternion) -> None:
    msg.header.stamp = stamp
    point, orientation = msg.pose.position, msg.pose.orientation
    point.x, point.y, point.z = position
    orientation.x, orientation.y, orientation.z, orientation.w = quaternion


def fill_messages(messages: CorrectionMessages, correction: Correction,
                  stamp) -> CorrectionMessages:
    """
    Write one single-configuration Correction into ``messages``; return them.

    ``stamp`` is the joint state's header stamp (``builtin_interfaces/Time``), so that
    each output can be matched to the state it was computed from. The node fills the
    same four messages for every state (publishing copies them out).
    """
    _set_pose(messages.corrected_pose, stamp, correction.corrected_position.tolist(),
              correction.corrected_quaternion.tolist())
    _set_pose(messages.nominal_pose, stamp, correction.nominal_position.tolist(),
              correction.nominal_quaternion.tolist())
    error = messages.pose_error
    error.header.stamp = stamp
    twist = error.twist
    twist.linear.x, twist.linear.y, twist.linear.z = correction.position_delta.tolist()
    twist.angular.x, twist.angular.y, twist.angular.z = \
        correction.rotation_vector.tolist()
    messages.error_magnitude.data = correction.magnitudes.tolist()
    return messages

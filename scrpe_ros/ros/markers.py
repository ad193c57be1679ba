# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The correction in RViz: ``~/markers`` (visualization_msgs/MarkerArray).

Three markers in ``base_frame``, each in a namespace of its own (so that RViz lists
them apart) with id 0, always the same, so RViz updates them in place:

- ``<node>/nominal``: a sphere at the nominal tool point (0T_N's position);
- ``<node>/corrected``: a sphere at the corrected tool point (nominal + dp);
- ``<node>/error``: an arrow from the nominal point along dp, ``scale`` times as long
  as dp (100: 1 mm shows as 10 cm).

:class:`MarkerStream` publishes at most ``rate`` times a second from the joint-state
callback: the callback offers every correction, and a comparison of two floats
decides; the message is made once and refilled.
"""

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ..correction.outputs import OUTPUTS

#: Diameter of the two spheres (m).
SPHERE_DIAMETER = 0.02
#: Shaft and head diameters and head length of the arrow (m).
ARROW_SIZE = Vector3(x=0.004, y=0.008, z=0.012)
NOMINAL_COLOR = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.8)
CORRECTED_COLOR = ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.9)
ERROR_COLOR = ColorRGBA(r=0.9, g=0.3, b=0.1, a=1.0)
#: The markers, in the array's order: namespace suffix, shape, colour, and the output
#: (:data:`scrpe_ros.correction.outputs.OUTPUTS`) whose first three values place it: a sphere at
#: that position, the arrow from the nominal point along them (dp), scaled.
MARKERS = (('nominal', Marker.SPHERE, NOMINAL_COLOR, 'nominal_pose'),
           ('corrected', Marker.SPHERE, CORRECTED_COLOR, 'corrected_pose'),
           ('error', Marker.ARROW, ERROR_COLOR, 'pose_error'))
#: Where the arrow starts: the position of this output.
ARROW_ORIGIN = 'nominal_pose'


def empty_markers(frame_id: str, node_name: str) -> MarkerArray:
    """Return the markers of :data:`MARKERS` in ``frame_id``, for :func:`fill_markers`."""
    diameter = Vector3(x=SPHERE_DIAMETER, y=SPHERE_DIAMETER, z=SPHERE_DIAMETER)
    markers = []
    for suffix, kind, color, _ in MARKERS:
        marker = Marker(header=Header(frame_id=frame_id), ns=f'{node_name}/{suffix}', id=0,
                        type=kind, action=Marker.ADD,
                        scale=ARROW_SIZE if kind == Marker.ARROW else diameter,
                        color=color, lifetime=Duration())
        marker.pose.orientation.w = 1.0
        if kind == Marker.ARROW:
            marker.points = [Point(), Point()]
        markers.append(marker)
    return MarkerArray(markers=markers)


#: Record index of the first of the three values that place each marker, and the arrow's.
_STARTS = tuple(OUTPUTS[output].start for _, _, _, output in MARKERS)
_ORIGIN = OUTPUTS[ARROW_ORIGIN].start


def fill_markers(array: MarkerArray, record, stamp, scale: float) -> MarkerArray:
    """
    Write one pose record into ``array`` (m); return it.

    ``record`` is a :class:`~scrpe_ros.evaluation.pose_record.PoseRecord`.
    """
    ox, oy, oz = record[_ORIGIN:_ORIGIN + 3]
    for marker, start in zip(array.markers, _STARTS):
        marker.header.stamp = stamp
        x, y, z = record[start:start + 3]
        if marker.type == Marker.ARROW:
            tail, tip = marker.points
            tail.x, tail.y, tail.z = ox, oy, oz
            tip.x, tip.y, tip.z = ox + scale * x, oy + scale * y, oz + scale * z
        else:
            point = marker.pose.position
            point.x, point.y, point.z = x, y, z
    return array


class MarkerStream:
    """Publishes the markers of the offered corrections, at most ``rate`` per second."""

    def __init__(self, publisher, frame_id: str, node_name: str, rate: float,
                 scale: float):
        self._publisher = publisher
        self._array = empty_markers(frame_id, node_name)
        self._period = 1.0 / rate
        self._scale = scale
        self._next = float('-inf')

    def listened(self) -> bool:
        """Whether anybody subscribes to the markers now."""
        return self._publisher.get_subscription_count() > 0

    def offer(self, record, sec: int, nanosec: int, now: float) -> None:
        """Publish ``record``'s markers unless the last publish was under a period ago."""
        if now < self._next:
            return
        self._next = now + self._period
        stamp = Time(sec=sec, nanosec=nanosec)
        self._publisher.publish(fill_markers(self._array, record, stamp, self._scale))

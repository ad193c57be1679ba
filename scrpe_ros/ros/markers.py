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

#: Diameter of the two spheres (m).
SPHERE_DIAMETER = 0.02
#: Shaft and head diameters and head length of the arrow (m).
ARROW_SIZE = Vector3(x=0.004, y=0.008, z=0.012)
NOMINAL_COLOR = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.8)
CORRECTED_COLOR = ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.9)
ERROR_COLOR = ColorRGBA(r=0.9, g=0.3, b=0.1, a=1.0)
#: Namespace suffixes, in the array's order.
NAMESPACES = ('nominal', 'corrected', 'error')


def empty_markers(frame_id: str, node_name: str) -> MarkerArray:
    """Return the three markers in ``frame_id``, to refill with :func:`fill_markers`."""
    diameter = Vector3(x=SPHERE_DIAMETER, y=SPHERE_DIAMETER, z=SPHERE_DIAMETER)
    shapes = ((Marker.SPHERE, diameter, NOMINAL_COLOR),
              (Marker.SPHERE, diameter, CORRECTED_COLOR),
              (Marker.ARROW, ARROW_SIZE, ERROR_COLOR))
    markers = []
    for suffix, (kind, scale, color) in zip(NAMESPACES, shapes):
        marker = Marker(header=Header(frame_id=frame_id), ns=f'{node_name}/{suffix}', id=0,
                        type=kind, action=Marker.ADD, scale=scale, color=color,
                        lifetime=Duration())
        marker.pose.orientation.w = 1.0
        markers.append(marker)
    markers[2].points = [Point(), Point()]
    return MarkerArray(markers=markers)


def fill_markers(array: MarkerArray, record, stamp, scale: float) -> MarkerArray:
    """Write one :class:`~scrpe_ros.compiled.PoseRecord` into ``array`` (m); return it."""
    nominal_sphere, corrected_sphere, arrow = array.markers
    nx, ny, nz = record.nominal_position
    cx, cy, cz = record.corrected_position
    for marker in array.markers:
        marker.header.stamp = stamp
    point = nominal_sphere.pose.position
    point.x, point.y, point.z = nx, ny, nz
    point = corrected_sphere.pose.position
    point.x, point.y, point.z = cx, cy, cz
    start, end = arrow.points
    start.x, start.y, start.z = nx, ny, nz
    end.x = nx + scale * (cx - nx)
    end.y = ny + scale * (cy - ny)
    end.z = nz + scale * (cz - nz)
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

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's health on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray).

One ``DiagnosticStatus`` per report, named ``<node name>: pose correction``, with
``hardware_id`` the robot's name, the level and message of the
:class:`~scrpe_ros.correction.health.HealthReport` and its figures as key/values (SI units in the
key names: ``rate_hz``, ``rejected``, ``position_error_m``, ``max_position_error_m``,
...), followed by the node's fixed facts (``order``, ``model_source``, ...).
"""

from typing import Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..correction.health import HealthReport

#: Topic of every diagnostic aggregator (rqt_robot_monitor, diagnostic_aggregator):
#: absolute by ROS convention, so that a node in a namespace still reports there.
DIAGNOSTICS_TOPIC = '/diagnostics'
#: What follows the node's name in the status name.
STATUS_SUFFIX = ': pose correction'


def status_name(node_name: str) -> str:
    """``scrpe_node`` -> ``scrpe_node: pose correction``."""
    return node_name + STATUS_SUFFIX


def diagnostic_array(report: HealthReport, node_name: str, hardware_id: str,
                     facts: Sequence[Tuple[str, str]], stamp) -> DiagnosticArray:
    """
    Return the DiagnosticArray of one report.

    ``facts`` are (key, text) pairs that do not change while the node runs (order,
    model source, ...); ``stamp`` is a ``builtin_interfaces/Time``.
    """
    status = DiagnosticStatus(
        level=bytes([report.level]), name=status_name(node_name), message=report.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=key, value=value)
                for key, value in tuple(report.values()) + tuple(facts)])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array

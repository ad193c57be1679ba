# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The rclpy side of ``scrpe update-errors`` and ``scrpe show-errors``.

A short-lived client of one running ``scrpe_node``: it reads the node's robot from the
node itself (the robot file it publishes on ``~/robot``), asks its standard parameter
services for its ``errors.*`` parameters and sends new ones (with ``errors.base``,
``errors.tool`` and the load term ``errors.gravity_load`` where the node has them) to
``<node>/update_error_parameters``
(rcl_interfaces/SetParametersAtomically, all or nothing). Every wait is bounded by one
deadline; a node that is not there is a ``ValueError`` with one line.
"""

import time
from typing import Callable, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from rcl_interfaces.srv import GetParameters, ListParameters, SetParametersAtomically
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python

from rclpy.qos import (HistoryPolicy, QoSDurabilityPolicy, QoSProfile,
                       QoSReliabilityPolicy)
from std_msgs.msg import String
import yaml

from .parameters import (ALL_ERROR_PARAMETERS, error_parameter_key, ERROR_PARAMETERS,
                         error_values_from_parameters, FRAME_ERROR_PARAMETERS,
                         LOAD_PARAMETER, parameter_slice, parameters_from_errors)
from .spin import check_log_directory
from ..files import warn_stderr
from ..model.description import robot_fingerprint, RobotDescription
from ..model.gravity import load_vector
from ..model.robot_file import load_robot, parse_robot
from ..resources import resolve

#: How robot_state_publisher publishes the URDF (and the node reads it): transient local.
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=QoSReliabilityPolicy.RELIABLE,
                             durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


def absolute_node_name(name: str) -> str:
    """``scrpe_node`` -> ``/scrpe_node``; ``/ns/scrpe_node`` stays."""
    name = name.strip()
    if not name.strip('/'):
        raise ValueError('--node must name a node, e.g. /scrpe_node')
    return '/' + name.strip('/')


class NodeClient:
    """
    A client of the node ``node`` (a context manager); waits at most ``timeout`` s.

    ``warn`` gets one line when more than one node answers to the name (which of them
    a call reaches is then not defined).
    """

    def __init__(self, node: str, timeout: float,
                 warn: Callable[[str], None] = warn_stderr):
        if not timeout > 0:
            raise ValueError(f'--timeout must be positive, got {timeout}')
        self.node = absolute_node_name(node)
        self.timeout = timeout
        self._warn = warn
        self._counted = False
        self._deadline = None
        self._context = None

    def __enter__(self) -> 'NodeClient':
        check_log_directory()
        self._deadline = time.monotonic() + self.timeout
        self._context = rclpy.Context()
        rclpy.init(args=[], context=self._context)
        self._ros = rclpy.create_node('scrpe_client', context=self._context,
                                      start_parameter_services=False)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._ros)
        return self

    def __exit__(self, *exc_info) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self._ros.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def _left(self) -> float:
        return max(self._deadline - time.monotonic(), 0.0)

    def _call(self, kind, service: str, request, changes: bool = False):
        """
        Call ``service`` of the node; ValueError when it is not there or does not answer.

        A request that ``changes`` the node gets a whole ``timeout`` of its own once it
        is sent, and when no answer comes even then, :class:`UnknownOutcome`: the node
        may have applied it.
        """
        client = self._ros.create_client(kind, f'{self.node}/{service}')
        try:
            if not client.wait_for_service(timeout_sec=self._left()):
                raise ValueError(f'no node {self.node}: its {service} service did not '
                                 f'appear within {self.timeout:g} s')
            future = client.call_async(request)
            wait = self.timeout if changes else self._left()
            self._executor.spin_until_future_complete(future, timeout_sec=wait)
            if not future.done():
                if changes:
                    raise UnknownOutcome(
                        f'{self.node} did not answer {service} within {self.timeout:g} s '
                        'of the request: it may have applied it or not (check with scrpe '
                        f'show-errors --node {self.node}, or send it again)')
                raise ValueError(f'{self.node} did not answer {service} within '
                                 f'{self.timeout:g} s')
            self._count_servers(f'{self.node}/{service}')
            return future.result()
        finally:
            self._ros.destroy_client(client)

    def _count_servers(self, service: str) -> None:
        """Warn (once) when more than one node serves ``service`` (nodes of one name)."""
        # After every call, not only the first: discovery finds the nodes one by one,
        # up to seconds apart. Waiting for it would delay every command, so a second
        # node found late (or not before the command ends) goes unreported.
        if self._counted:
            return
        count = self._ros.count_services(service)
        if count > 1:
            self._counted = True
            self._warn(f'{count} nodes are named {self.node}; this command talks to one '
                       'of them, and which is not defined: give each its own name '
                       '(--ros-args -r __node:=NAME) or ROS_DOMAIN_ID')

    def parameters(self, names: Sequence[str]) -> Dict[str, object]:
        """Return the node's values of ``names`` (``None`` for one it does not have)."""
        # get_parameters answers nothing at all when one name is not declared: ask
        # which are first.
        listed = self._call(ListParameters, 'list_parameters',
                            ListParameters.Request(prefixes=[], depth=0)).result.names
        present = [name for name in names if name in set(listed)]
        out = dict.fromkeys(names)
        if present:
            response = self._call(GetParameters, 'get_parameters',
                                  GetParameters.Request(names=present))
            out.update((name, parameter_value_to_python(value))
                       for name, value in zip(present, response.values))
        return out

    @property
    def robot_topic(self) -> str:
        """``<node>/robot``: where the node publishes its robot file (transient local)."""
        return self.node + '/robot'

    def robot(self) -> RobotDescription:
        """Return the robot the node runs, as it publishes it on :attr:`robot_topic`."""
        received = []
        subscription = self._ros.create_subscription(
            String, self.robot_topic, received.append, DESCRIPTION_QOS)
        try:
            while not received and self._left() > 0:
                self._executor.spin_once(timeout_sec=min(0.05, self._left()))
        finally:
            self._ros.destroy_subscription(subscription)
        if not received:
            raise ValueError(f'{self.node} published no robot on {self.robot_topic} within '
                             f'{self.timeout:g} s (is it still waiting for its robot '
                             'description?)')
        try:
            return parse_robot(self.node, yaml.safe_load(received[-1].data))
        except (ValueError, yaml.YAMLError) as exc:
            raise ValueError(f'{self.robot_topic}: not a robot file ({exc})') from None

    def update_error_parameters(self, values: Mapping[str, Sequence[float]]
                                ) -> Tuple[bool, str]:
        """Send ``errors.*`` arrays (SI) together; return (accepted, the node's reason)."""
        request = SetParametersAtomically.Request(parameters=[
            Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                      [float(v) for v in array]).to_parameter_msg()
            for name, array in values.items()])
        result = self._call(SetParametersAtomically, 'update_error_parameters',
                            request, changes=True).result
        return result.successful, result.reason


def node_robot(client: NodeClient, robot: Optional[str] = None) -> RobotDescription:
    """
    Return the robot of the node, for the units, joints and fingerprint of its errors.

    The robot the node publishes (:meth:`NodeClient.robot`: never a file resolved
    here, which may be another file of the same name). ``robot`` (a path or shipped
    name), when given, must be that robot: as many joints as the node's
    ``errors.theta`` values and the same fingerprint.
    """
    # The parameter services first: a node that is not there is said so.
    joints = client.parameters([ERROR_PARAMETERS[0]])[ERROR_PARAMETERS[0]]
    if not robot:
        return client.robot()
    description = load_robot(resolve(robot, 'robots'))
    if joints is None or len(joints) != description.dof:
        count = 'no' if joints is None else len(joints)
        raise ValueError(f'{description.source}: {description.dof} joints, but '
                         f'{client.node} has {count} {ERROR_PARAMETERS[0]} values; give '
                         'its robot file with --robot')
    running = client.robot()
    if robot_fingerprint(description) != robot_fingerprint(running):
        raise ValueError(f'{description.source}: robot {description.name!r} is not the '
                         f'robot {running.name!r} of {client.node}: their joints, nominal '
                         'parameters or units differ')
    return description


def node_errors(client: NodeClient, robot: RobotDescription, load: bool = False):
    """
    Return the node's current errors, SI: the full vector (5N + 12,).

    The base and tool errors are those of ``errors.base`` / ``errors.tool``; a node
    without these parameters has none (zero). ``load``: return (errors, the load term
    {JOINT: k SI} of ``errors.gravity_load``, {} when it is all zero or not there).
    """
    values = client.parameters(list(ALL_ERROR_PARAMETERS) + [LOAD_PARAMETER])
    gravity_load = values.pop(LOAD_PARAMETER) or ()
    if len(gravity_load) not in (0, robot.dof):
        raise ValueError(f'{client.node} has {len(gravity_load)} {LOAD_PARAMETER} values, '
                         f'its robot {robot.name} {robot.dof} joints')
    for name in ALL_ERROR_PARAMETERS:
        size = len(robot.layout.names[parameter_slice(name, robot.layout)])
        array = values[name]
        if array is None and name in FRAME_ERROR_PARAMETERS:
            values[name] = [0.0] * size
        elif array is None or len(array) != size:
            raise ValueError(f'{client.node} has no {size}-value {name} parameter; '
                             f'is it a scrpe_node for {robot.name}?')
    errors = error_values_from_parameters(values, robot.layout).vector
    if not load:
        return errors
    return errors, {name: float(k) for name, k in zip(robot.joint_names, gravity_load)
                    if k != 0}


class UnknownOutcome(Exception):
    """A change was sent and no answer came: whether the node applied it is unknown."""


def push_errors(client: NodeClient, robot: RobotDescription, errors: np.ndarray,
                gravity_load: Optional[dict] = None) -> Tuple[bool, str, dict]:
    """
    Send SI errors ((N, 5) or (5N + 12,)) in one call; return (accepted, reason, sent).

    The five ``errors.*`` link arrays always; ``errors.base`` and ``errors.tool`` when
    the node has them, and ``errors.gravity_load`` (the load term ``gravity_load``,
    {JOINT: k SI}) when it has it and the robot has masses (so that it then holds exactly
    the file's errors, zero where the file has none). Base or tool errors, or a load
    term, for a node without them are refused here.
    """
    errors = robot.error_values(errors)
    frames = (errors.base, errors.tool)
    values = parameters_from_errors(errors, robot.layout, frames=False)
    present = client.parameters(list(FRAME_ERROR_PARAMETERS) + [LOAD_PARAMETER])
    wanted = [(name, frame, f"the file's {error_parameter_key(name)}_error")
              for name, frame in zip(FRAME_ERROR_PARAMETERS, frames)]
    if robot.has_masses or gravity_load:
        wanted.append((LOAD_PARAMETER, load_vector(robot, gravity_load),
                       "the file's gravity_load (an older scrpe_node?)"))
    for name, frame, what in wanted:
        if present[name] is not None:
            values[name] = frame.tolist()
        elif np.any(frame != 0):
            raise ValueError(f'{client.node} has no {name} parameter, so it cannot take '
                             f'{what}')
    accepted, reason = client.update_error_parameters(values)
    return accepted, reason, values

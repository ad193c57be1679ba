"""
The rclpy side of ``scrpe update-errors`` and ``scrpe show-errors``.

A short-lived client of one running ``scrpe_node``: it asks the node's standard
parameter services for its robot (``robot``, else ``robot_description``, else the
URDF on its ``robot_description`` topic) and its ``errors.*`` parameters and
sends new ones (with ``errors.base`` and ``errors.tool`` where the node has them) to
``<node>/update_error_parameters`` (rcl_interfaces/
SetParametersAtomically, all or nothing). Every wait is bounded by one deadline; a node
that is not there is a ``ValueError`` with one line.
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

from .parameters import (error_parameter_key, ERROR_PARAMETERS, errors_from_parameters,
                         FRAME_ERROR_PARAMETERS, parameters_from_errors)
from .spin import check_log_directory
from ..files import warn_stderr
from ..resources import resolve
from ..robot import FRAME_ERROR_KEYS, load_robot, RobotDescription
from ..urdf import chain_robot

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

    def _call(self, kind, service: str, request):
        client = self._ros.create_client(kind, f'{self.node}/{service}')
        try:
            if not client.wait_for_service(timeout_sec=self._left()):
                raise ValueError(f'no node {self.node}: its {service} service did not '
                                 f'appear within {self.timeout:g} s')
            future = client.call_async(request)
            self._executor.spin_until_future_complete(future, timeout_sec=self._left())
            if not future.done():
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
    def description_topic(self) -> str:
        """``robot_description`` in the node's namespace (where the node reads it)."""
        return self.node.rsplit('/', 1)[0] + '/robot_description'

    def robot_description(self) -> str:
        """Return the URDF on :attr:`description_topic` (transient local: the latest)."""
        received = []
        subscription = self._ros.create_subscription(
            String, self.description_topic, received.append, DESCRIPTION_QOS)
        try:
            while not received and self._left() > 0:
                self._executor.spin_once(timeout_sec=min(0.05, self._left()))
        finally:
            self._ros.destroy_subscription(subscription)
        if not received:
            raise ValueError(f'{self.node} has neither a robot nor a robot_description '
                             f'parameter, and no URDF came on {self.description_topic} '
                             f'within {self.timeout:g} s')
        return received[-1].data

    def update_error_parameters(self, values: Mapping[str, Sequence[float]]
                                ) -> Tuple[bool, str]:
        """Send ``errors.*`` arrays (SI) together; return (accepted, the node's reason)."""
        request = SetParametersAtomically.Request(parameters=[
            Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                      [float(v) for v in array]).to_parameter_msg()
            for name, array in values.items()])
        result = self._call(SetParametersAtomically, 'update_error_parameters',
                            request).result
        return result.successful, result.reason


def node_robot(client: NodeClient, robot: Optional[str] = None) -> RobotDescription:
    """
    Return the robot of the node, for the units and the joint count of its errors.

    ``robot`` (a path or shipped name) if given; else the file the node's ``robot``
    parameter names, read here (a relative path must mean the same file from here);
    else the chain ``base_link`` -> ``tip_link`` of its ``robot_description``
    parameter or, without one, of the URDF on the node's ``robot_description`` topic
    (SI units). It must have as many joints as the node's ``errors.theta`` values.
    """
    values = client.parameters(['robot', 'robot_description', 'base_link', 'tip_link',
                                ERROR_PARAMETERS[0]])
    hint = 'give its robot file with --robot'
    try:
        if robot:
            description = load_robot(resolve(robot, 'robots'))
        elif values['robot']:
            description = load_robot(resolve(values['robot'], 'robots'))
        elif values['robot_description']:
            description = chain_robot(values['robot_description'],
                                      f'{client.node} robot_description',
                                      values['base_link'] or '', values['tip_link'] or '')
        else:
            description = chain_robot(client.robot_description(),
                                      f'{client.description_topic} topic',
                                      values['base_link'] or '', values['tip_link'] or '')
    except (ValueError, OSError) as exc:
        if robot:
            raise
        raise ValueError(f'cannot read the robot of {client.node} ({exc}); {hint}') \
            from None
    joints = values[ERROR_PARAMETERS[0]]
    if joints is None or len(joints) != description.dof:
        count = 'no' if joints is None else len(joints)
        raise ValueError(f'{description.source}: {description.dof} joints, but '
                         f'{client.node} has {count} {ERROR_PARAMETERS[0]} values; {hint}')
    return description


def node_errors(client: NodeClient, robot: RobotDescription) -> np.ndarray:
    """
    Return the node's current errors, SI: the full vector (5N + 12,).

    The base and tool errors are those of ``errors.base`` / ``errors.tool``; a node
    without these parameters has none (zero).
    """
    values = client.parameters(list(ERROR_PARAMETERS) + list(FRAME_ERROR_PARAMETERS))
    for name, size in [(n, robot.dof) for n in ERROR_PARAMETERS] + \
            [(n, len(FRAME_ERROR_KEYS)) for n in FRAME_ERROR_PARAMETERS]:
        array = values[name]
        if array is None and name in FRAME_ERROR_PARAMETERS:
            values[name] = [0.0] * size
        elif array is None or len(array) != size:
            raise ValueError(f'{client.node} has no {size}-value {name} parameter; '
                             f'is it a scrpe_node for {robot.name}?')
    return robot.error_vector(errors_from_parameters(values))


def push_errors(client: NodeClient, robot: RobotDescription,
                errors: np.ndarray) -> Tuple[bool, str, dict]:
    """
    Send SI errors ((N, 5) or (5N + 12,)) in one call; return (accepted, reason, sent).

    The five ``errors.*`` link arrays always; ``errors.base`` and ``errors.tool`` when
    the node has them (so that it then holds exactly the file's errors, zero where the
    file has none). Base or tool errors for a node without them are refused here.
    """
    links, *frames = robot.split_errors(errors)
    values = parameters_from_errors(links)
    present = client.parameters(list(FRAME_ERROR_PARAMETERS))
    for name, frame in zip(FRAME_ERROR_PARAMETERS, frames):
        if present[name] is not None:
            values[name] = frame.tolist()
        elif np.any(frame != 0):
            raise ValueError(f'{client.node} has no {name} parameter, so it cannot take '
                             f"the file's {error_parameter_key(name)}_error")
    accepted, reason = client.update_error_parameters(values)
    return accepted, reason, values

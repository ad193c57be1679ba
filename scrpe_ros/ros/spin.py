"""The one ``main`` of the package's ROS 2 executables (node and demo)."""

import gc
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


def spin_until_shutdown(factory, name: str, args=None) -> int:
    """
    Construct ``factory()`` and spin it until Ctrl-C or SIGTERM.

    A ``ValueError``, ``OSError`` or ``ParameterException`` while constructing (a bad
    robot file, a bad ``-p`` value) is one line ``NAME: error: ...`` and status 2.
    """
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = factory()
        # What start-up made (the model, rclpy's objects) lives as long as the node:
        # keep it out of the cyclic collector, whose full passes over it would stall
        # the joint-state stream for milliseconds.
        gc.freeze()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # A signal can shut the context down while the executor builds its wait set;
        # that is the same clean stop as ExternalShutdownException.
        if rclpy.ok():
            raise
    except (ValueError, OSError, ParameterException) as exc:
        if node is not None:
            raise
        print(f'{name}: error: {exc}', file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status

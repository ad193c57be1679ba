# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The one ``main`` of the package's ROS 2 executables (node and demo)."""

import ctypes
import gc
import os
import re
import sys
from typing import Iterable, Mapping, Optional, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

#: rcl appends where in its C sources an error was raised: not for users.
_SOURCE_LOCATION = re.compile(r',? at /\S+:\d+')


def _init_error(exc: Exception) -> str:
    """One line for an rcl error while parsing the command line."""
    if isinstance(exc, _rclpy.UnknownROSArgsError):
        return f'unknown --ros-args argument {str(exc).strip("[]")}'
    text = _SOURCE_LOCATION.sub('', str(exc).splitlines()[0] if str(exc) else '')
    for prefix in ('failed to initialize rcl: ', 'Failed to parse ROS arguments: '):
        text = text.replace(prefix, '')
    if 'Sequence should be of same type' in text:
        text += ' (write every element of a double array with a decimal point: ' \
                '[0.1, 0.0, 0.0])'
    return f'bad --ros-args: {text}'


def check_log_directory(environ: Mapping[str, str] = os.environ) -> None:
    """
    Raise a one-line ValueError where rcl could not find its log directory.

    rcl logs to ROS_LOG_DIR, else ROS_HOME/log, else ~/.ros/log, and without one of
    them ``rclpy.init`` fails with an rcutils dump (a ``~`` needs HOME too).
    """
    for name in ('ROS_LOG_DIR', 'ROS_HOME'):
        value = environ.get(name, '')
        if value and not (value.startswith('~') and not environ.get('HOME')):
            return
        if value:
            raise ValueError(f'{name}={value} starts with ~ but HOME is not set: set HOME, '
                             f'or {name} to a full path')
    if not environ.get('HOME'):
        raise ValueError('HOME is not set, so ROS 2 has no log directory: set HOME, or '
                         'ROS_LOG_DIR to a writable directory')


def accept_integers(node, names: Iterable[str]) -> None:
    """
    Let integer overrides (``-p rate:=50``, ``[0, 0, 0]``) set the double parameters ``names``.

    rcl types ``50`` as an integer, and rclpy refuses an integer for a parameter declared
    with a double default; users type numbers that way, so they are converted before the
    parameters are declared.
    """
    overrides = node._parameter_overrides  # rclpy keeps the -p / params-file values here
    for name in names:
        parameter = overrides.get(name)
        if parameter is not None:
            overrides[name] = as_double(parameter)


def as_double(parameter: Parameter) -> Parameter:
    """Return an integer (array) parameter as the double (array) of its values; else itself."""
    if parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if parameter.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                         [float(v) for v in parameter.value])
    return parameter


#: Seconds one wait of the events executor may take before the loop looks at the context.
SPIN_TIMEOUT_S = 1.0


def spin_events(node) -> None:
    """
    Spin ``node`` on rclpy's EventsExecutor until its context shuts down.

    The events executor hands each DDS event straight to its callback, where the
    default executor rebuilds a wait set of every entity (a dozen services, the
    subscriptions, the timer) on every wake: for ``scrpe_node`` at 1 kHz that is about
    a third of its CPU per joint state (docs/performance.md). It is spun in steps with a
    timeout: its ``spin()`` without one holds the GIL in a busy wait (rclpy 7.1.5),
    which starves the node's other threads and timers.
    """
    executor = EventsExecutor(context=node.context)
    # Retired first: a signal may raise out of shutdown() itself, and the frame's end
    # must not be the executor's.
    retire(executor)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    finally:
        executor.shutdown()


#: Events executors spun and shut down: kept for the life of the process (:func:`retire`).
RETIRED_EXECUTORS = []


def retire(executor) -> None:
    """
    Keep a shut-down EventsExecutor alive until the process ends, never destroyed.

    rclpy 7.1's EventsExecutor aborts the process in its destructor when any rcl
    callback is still registered ("Destroying callback manager with callbacks
    remaining"), and a Ctrl-C that shuts the context down while the executor tears
    its entities down can leave one (seen in full test runs on a loaded machine: the
    README tour's node, stopped by Ctrl-C, once in about ten runs). Kept alive, the
    callbacks stay valid until the node's entities are destroyed (they then enqueue
    onto a stopped queue), and the process exits with its status instead of SIGABRT.
    The extra reference outlives interpreter finalization.
    """
    RETIRED_EXECUTORS.append(executor)
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(executor))


def spin_until_shutdown(factory, name: str, args: Optional[Sequence[str]] = None,
                        help_text: str = '') -> int:
    """
    Construct ``factory()`` and spin it until Ctrl-C or SIGTERM.

    ``-h`` / ``--help`` (outside ``--ros-args``) prints ``help_text`` and returns 0; any
    other argument outside ``--ros-args``, a malformed ``--ros-args`` (an unknown flag, a
    ``-p`` rcl cannot parse) and a ``ValueError``, ``OSError`` or ``ParameterException``
    while constructing (a bad robot file, a bad ``-p`` value) are one line
    ``NAME: error: ...`` and status 2.
    """
    argv = list(sys.argv if args is None else args)
    try:
        plain = remove_ros_args(argv)[1:]
        if not ('-h' in plain or '--help' in plain or plain):
            check_log_directory()
            rclpy.init(args=argv)
    except RuntimeError as exc:  # rclpy's RCLError, UnknownROSArgsError, ...
        print(f'{name}: error: {_init_error(exc)}', file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        return 2
    if '-h' in plain or '--help' in plain:
        print(help_text.strip())
        return 0
    if plain:
        print(f'{name}: error: unknown argument {plain[0]!r} (parameters go after '
              f'--ros-args: {name} --ros-args -p NAME:=VALUE; --help lists them)',
              file=sys.stderr)
        return 2
    node = None
    status = 0
    try:
        node = factory()
        # What start-up made (the model, rclpy's objects) lives as long as the node:
        # keep it out of the cyclic collector, whose full passes over it would stall
        # the joint-state stream for milliseconds.
        gc.freeze()
        spin_events(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # A signal can shut the context down while the executor builds its wait set;
        # that is the same clean stop as ExternalShutdownException.
        if rclpy.ok():
            raise
    except (ValueError, OSError, ParameterException, RuntimeError) as exc:
        # While constructing: a bad parameter (rclpy says a bad QoS override with a
        # plain RuntimeError). Once running, a RuntimeError is a fault: raised.
        if node is not None:
            raise
        print(f'{name}: error: {exc}', file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def stop_spinning(executor, spinner, node, context) -> None:
    """
    End a node spun by ``executor`` on the thread ``spinner`` (or None), then ``context``.

    The spinning thread must have left the executor before rclpy goes away, or the
    process aborts at exit.
    """
    executor.shutdown(timeout_sec=2.0)
    if spinner is not None:
        spinner.join(timeout=2.0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The node's settings declared from the parameter table (:mod:`.parameter_table`)."""

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from .parameter_table import DECLARED, DOUBLE_SETTINGS, Setting
from .spin import accept_integers


def descriptor(setting: Setting) -> ParameterDescriptor:
    """
    Return the ParameterDescriptor of one row: its text, range and read_only.

    A read-only row says why in ``additional_constraints`` (``fixed at start-up: ...``).
    """
    ranges = {}
    if setting.bounds is not None and setting.kind == 'double':
        low, high = setting.bounds
        ranges['floating_point_range'] = [FloatingPointRange(from_value=low, to_value=high,
                                                             step=0.0)]
    elif setting.bounds is not None and setting.kind == 'int':
        low, high = setting.bounds
        ranges['integer_range'] = [IntegerRange(from_value=low, to_value=high, step=1)]
    return ParameterDescriptor(description=setting.plain_description(),
                               read_only=setting.read_only,
                               additional_constraints=setting.constraint(), **ranges)


def declare_settings(node, extra_doubles=()) -> None:
    """
    Declare every row of the table the node declares (all but errors.* and QoS).

    Integer overrides of the double settings (and of ``extra_doubles``, the error
    parameters declared later) are taken as doubles (:func:`.spin.accept_integers`).
    """
    accept_integers(node, DOUBLE_SETTINGS + tuple(extra_doubles))
    for name, setting in DECLARED.items():
        node.declare_parameter(name, setting.default, descriptor(setting))

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The gravity torques of one configuration as a native program: the load term's hot path.

:class:`~scrpe_ros.model.gravity.OneConfiguration` computes tau(q) in plain floats,
about 1.4 us a joint; the node runs it on every joint state that has a load term. Here
the same arithmetic is traced once per robot (its code run on :class:`Traced` values,
which record each operation instead of doing it; operations on constants are done at
once, and sums with 0 and products with 0 or 1 dropped) and lowered to a program of
the C register machine (:mod:`scrpe_ros.evaluation.native`), which then gives tau for
each state to rounding of the float path. Without the extension (or with
``SCRPE_NATIVE=0``) :func:`one_configuration_torques` returns the float path itself.
"""

import math
from typing import Callable, List

from .native import lower, native_module
from ..model.description import RobotDescription
from ..model.gravity import OneConfiguration


def _tree(value):
    """Return the tape tree of a traced value or a constant."""
    return value.tree if isinstance(value, Traced) else ['n', float(value)]


def _constant(value) -> bool:
    return not isinstance(value, Traced)


class Trace:
    """The temporaries (``[name, tree]``, in order) that traced operations record."""

    def __init__(self):
        self.temps: List[list] = []

    def record(self, tree) -> 'Traced':
        name = f'_t{len(self.temps)}'
        self.temps.append([name, tree])
        return Traced(self, ['s', name])

    def cos(self, value):
        return math.cos(value) if _constant(value) else self.record(['cos', value.tree])

    def sin(self, value):
        return math.sin(value) if _constant(value) else self.record(['sin', value.tree])


class Traced:
    """A value of the traced arithmetic: ``tree`` names it (a symbol of the program)."""

    __slots__ = ('trace', 'tree')

    def __init__(self, trace: Trace, tree):
        self.trace = trace
        self.tree = tree

    def __add__(self, other):
        if _constant(other) and other == 0:
            return self
        return self.trace.record(['+', self.tree, _tree(other)])

    __radd__ = __add__

    def __neg__(self):
        return self.trace.record(['*', ['n', -1.0], self.tree])

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if _constant(other):
            if other == 0:
                return 0.0
            if other == 1:
                return self
        return self.trace.record(['*', self.tree, _tree(other)])

    __rmul__ = __mul__


def traced_program(native, robot: RobotDescription):
    """Return the ``native.Program`` of tau(q): inputs the N joint values, outputs tau."""
    trace = Trace()
    inputs = [f'_q{i}' for i in range(robot.dof)]
    q = [Traced(trace, ['s', name]) for name in inputs]
    tau = OneConfiguration(robot)(q, trace.cos, trace.sin)
    return native.Program(**lower([], inputs, trace.temps, [_tree(t) for t in tau]))


def one_configuration_torques(robot: RobotDescription) -> Callable[[list], tuple]:
    """Return ``tau(q)`` of one configuration (N floats in, N out): native when built."""
    native = native_module()
    if native is None:
        return OneConfiguration(robot)
    program, run, nothing = traced_program(native, robot), native.run, ()
    return lambda q: run(program, nothing, q)

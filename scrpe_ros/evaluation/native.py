# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The native path of the compiled model: the tape lowered to flat programs for C.

The C extension :mod:`scrpe_ros.evaluation._native` (``scrpe_ros/evaluation/_native.c``, built
with the
package) is a register machine over an array of doubles. Python lowers the validated
tape into its programs here: lists of instructions ``(opcode, destination, operand,
operand)`` over numbered slots, a list of constants and the slots of the outputs. The
cache stays data: programs are made from checked trees, never read from a file, and
the C side checks each program again before it runs it (opcode known, operands in
range for the opcode's arity), so no input can make it read or write outside its
register file.

Slots of a program: constants, then uniforms (the values of a stage that stay fixed
across a call: the error-only part of the tape), then the inputs, then working
registers; registers are reused once their value is dead, so the register file is
sized from the program (no fixed limit on the robot's size).

The operations are those of the Python printer, in the same order (sums and products
left to right, ``x^2`` as ``x*x``, ``x^-1`` as ``1.0/x``), so the native path gives the
Python path's numbers: bit-equal for one configuration (the same libm), to rounding
for batches (the native block path's own vectorised sin and cos, and NumPy's on the
Python path, may each differ from libm in the last bit).

:func:`native_module` says which path runs: the extension, or None where it was not
built or ``SCRPE_NATIVE=0`` is set; then the Python path runs and says so once, in one
warning on the ``scrpe_ros.evaluation.native`` logger. Like any library's log it is shown where
the application configures logging (``logging.basicConfig()``), not on standard error
by itself: the command line's contract is one line on bad input and nothing else. The
node names the path in its start-up line, ``benchmarks/native_eval.py`` in its table.
"""

import logging
import os
import struct
from typing import Dict, List, Optional, Sequence, Tuple

from .trees import tree_names

#: Opcodes of the C register machine (scrpe_ros/evaluation/_native.c lists the same).
OPCODES = {'copy': 0, 'neg': 1, 'add': 2, 'mul': 3, 'div': 4, 'pow': 5, 'sin': 6,
           'cos': 7, 'sincos': 8, 'muladd': 9, 'mul3': 10}
#: Set to 0 to force the Python path.
ENVIRONMENT = 'SCRPE_NATIVE'

_log = logging.getLogger(__name__)
_log.addHandler(logging.NullHandler())
_said = False


def _say_once(message: str) -> None:
    global _said
    if not _said:
        _said = True
        _log.warning(message)


def native_module():
    """
    Return :mod:`scrpe_ros.evaluation._native`, or None where the Python path must run.

    None when the environment sets ``SCRPE_NATIVE=0`` or the extension cannot be
    imported (a machine without a C compiler installs without it); the first time,
    one warning on the ``scrpe_ros.evaluation.native`` logger says so and why.
    """
    if os.environ.get(ENVIRONMENT, '1').strip() == '0':
        _say_once(f'{ENVIRONMENT}=0: the model is evaluated by the Python path')
        return None
    try:
        from . import _native
    except ImportError as exc:
        _say_once(f'no native evaluation ({exc}); the model is evaluated by the Python '
                  'path')
        return None
    return _native


class Lowering:
    """
    Lower tape trees to one flat program (see the module docstring).

    ``uniforms`` and ``inputs`` are the names bound to those slots; temporaries are
    added with :meth:`temps`, outputs with :meth:`outputs`, and :meth:`program`
    returns the arguments of ``_native.Program``.
    """

    def __init__(self, uniforms: Sequence[str], inputs: Sequence[str]):
        # Constants take the first slots: every one is numbered (plan) before any other.
        self._constant_values: List[float] = []
        self._constant_slots: Dict[bytes, int] = {}
        self.uniforms = list(uniforms)
        self.inputs = list(inputs)
        self.code: List[int] = []
        self._slot: Dict[str, int] = {}
        self._free: List[int] = []
        self._last: Dict[str, int] = {}
        self._pending_temps: List = []

    def _constant(self, value: float) -> int:
        key = struct.pack('<d', float(value))
        if key not in self._constant_slots:
            self._constant_slots[key] = len(self._constant_values)
            self._constant_values.append(float(value))
        return self._constant_slots[key]

    def plan(self, temps, outputs) -> None:
        """Fix the program: every constant and the last use of every name."""
        self._temps, self._outputs = _pair_sines(list(temps), list(outputs))
        for tree in [tree for _, tree in self._temps] + self._outputs:
            _constants(tree, self._constant)
        for index, (_, tree) in enumerate(self._temps):
            for name in _names(tree):
                self._last[name] = index
        for tree in self._outputs:
            for name in tree_names(tree, set()):
                self._last[name] = len(self._temps)
        first = len(self._constant_values)
        self._fixed = first + len(self.uniforms)
        for k, name in enumerate(self.uniforms):
            self._slot[name] = first + k
        for k, name in enumerate(self.inputs):
            self._slot[name] = self._fixed + k
        self._slots = self._fixed + len(self.inputs)
        # Inputs that are never used are free from the start.
        self._free = [self._slot[n] for n in reversed(self.inputs) if n not in self._last]

    def _new(self) -> int:
        if self._free:
            return self._free.pop()
        self._slots += 1
        return self._slots - 1

    def _release(self, slot: int) -> None:
        if slot >= self._fixed:
            self._free.append(slot)

    def _emit(self, op: str, a: int, b: int = -1, into: Optional[int] = None,
              c: int = -1) -> int:
        destination = self._new() if into is None else into
        self.code += [OPCODES[op], destination, a, b, c]
        return destination

    def _value(self, tree) -> Tuple[int, bool]:
        """(slot, whether the slot is a scratch register the caller must release)."""
        kind = tree[0]
        if kind == 's':
            return self._slot[tree[1]], False
        if kind == 'n':
            return self._constant(tree[1]), False
        if kind in ('sin', 'cos'):
            slot, scratch = self._value(tree[1])
            return self._unary(kind, slot, scratch), True
        if kind == '^':
            slot, scratch = self._value(tree[1])
            power = tree[2]
            if power == 1:
                return slot, scratch
            if power == 2:
                return self._binary('mul', slot, scratch, slot, False), True
            if power == -1:
                return self._binary('div', self._constant(1.0), False, slot, scratch), True
            return self._binary('pow', slot, scratch, self._constant(float(power)),
                                False), True
        if kind == '*':
            return self._product(tree[1:])
        slot, scratch = self._value(tree[1])
        op = 'add'
        for argument in tree[2:]:
            if op == 'add' and argument[0] == '*':
                slot = self._multiply_add(slot, scratch, argument)
            else:
                other, other_scratch = self._value(argument)
                slot = self._binary(op, slot, scratch, other, other_scratch)
            scratch = True
        return slot, scratch

    def _product(self, factors) -> Tuple[int, bool]:
        """Emit ((f1*f2)*f3)*... in that order, two factors an instruction where it can."""
        slot, scratch = self._value(factors[0])
        rest = list(factors[1:])
        while rest:
            if len(rest) == 1:
                other, other_scratch = self._value(rest.pop())
                return self._binary('mul', slot, scratch, other, other_scratch), True
            pair = [self._value(rest.pop(0)), self._value(rest.pop(0))]
            for other, other_scratch in pair:
                if other_scratch:
                    self._release(other)
            if scratch:
                self._release(slot)
            slot = self._emit('mul3', slot, pair[0][0], c=pair[1][0])
            scratch = True
        return slot, scratch

    def _multiply_add(self, total: int, scratch: bool, product) -> int:
        """Emit total + (f1*...*fk-1)*fk as one instruction: the same two roundings."""
        head = product[:-1] if len(product) > 3 else product[1]
        left, left_scratch = self._value(head)
        right, right_scratch = self._value(product[-1])
        # Each element is read before it is written, so the result may take the
        # register of any scratch operand.
        for slot, is_scratch in ((left, left_scratch), (right, right_scratch)):
            if is_scratch and slot != total:
                self._release(slot)
        return self._emit('muladd', total, left, into=total if scratch else None, c=right)

    def _unary(self, op: str, slot: int, scratch: bool) -> int:
        if scratch:
            return self._emit(op, slot, into=slot)
        return self._emit(op, slot)

    def _binary(self, op: str, a: int, a_scratch: bool, b: int, b_scratch: bool) -> int:
        """Emit ``op a b`` into a scratch operand's register if there is one."""
        if a_scratch:
            if b_scratch and b != a:
                self._release(b)
            return self._emit(op, a, b, into=a)
        if b_scratch:
            return self._emit(op, a, b, into=b)
        return self._emit(op, a, b)

    def _temp(self, index: int, target: str, tree) -> None:
        if tree[0] == SINCOS:
            sine, cosine = self._new(), self._new()
            self._emit('sincos', self._slot[tree[1]], into=sine, c=cosine)
            for name, slot in ((_sine(tree[1]), sine), (_cosine(tree[1]), cosine)):
                self._slot[name] = slot
                if name not in self._last:
                    self._release(slot)
            if self._last.get(tree[1]) == index:
                self._release(self._slot[tree[1]])
            return
        slot, scratch = self._value(tree)
        if not scratch:
            slot = self._emit('copy', slot)
        self._slot[target] = slot
        for name in sorted(_names(tree)):
            if self._last.get(name) == index:
                self._release(self._slot[name])
        if target not in self._last:
            self._release(slot)

    def program(self) -> dict:
        """Return the keyword arguments of ``_native.Program`` for the planned tape."""
        for index, (target, tree) in enumerate(self._temps):
            self._temp(index, target, tree)
        outputs = []
        for tree in self._outputs:
            slot, _ = self._value(tree)
            outputs.append(slot)
        return {'code': self.code, 'constants': list(self._constant_values),
                'uniforms': len(self.uniforms), 'inputs': len(self.inputs),
                'slots': self._slots, 'outputs': outputs}


#: The pseudo-tree ``[SINCOS, name]`` of :func:`_pair_sines` (no tape has it).
SINCOS = '_sincos'


def _sine(name: str) -> str:
    return '_sin_' + name


def _cosine(name: str) -> str:
    return '_cos_' + name


def _trig_of_names(tree, found: set) -> set:
    """Add (kind, name) of each sin(name) or cos(name) in ``tree`` to ``found``."""
    kind = tree[0]
    if kind in ('sin', 'cos') and tree[1][0] == 's':
        found.add((kind, tree[1][1]))
    elif kind in ('+', '*', 'sin', 'cos'):
        for argument in tree[1:]:
            _trig_of_names(argument, found)
    elif kind == '^':
        _trig_of_names(tree[1], found)
    return found


def _replace_trig(tree, paired: set):
    kind = tree[0]
    if kind in ('sin', 'cos') and tree[1][0] == 's' and tree[1][1] in paired:
        return ['s', (_sine if kind == 'sin' else _cosine)(tree[1][1])]
    if kind in ('+', '*', 'sin', 'cos'):
        return [kind] + [_replace_trig(argument, paired) for argument in tree[1:]]
    if kind == '^':
        return ['^', _replace_trig(tree[1], paired), tree[2]]
    return tree


def _pair_sines(temps, outputs):
    """
    Compute sin(x) and cos(x) of one name x together (C's sincos, the same values).

    Each pair becomes a pseudo-temporary ``[SINCOS, x]`` defining ``_sin_x`` and
    ``_cos_x`` (names no tape has) before the first temporary that uses either.
    """
    found: set = set()
    for tree in [tree for _, tree in temps] + outputs:
        _trig_of_names(tree, found)
    paired = {name for kind, name in found if kind == 'sin' and ('cos', name) in found}
    if not paired:
        return temps, outputs
    out, done = [], set()
    for target, tree in temps:
        for kind, name in sorted(_trig_of_names(tree, set())):
            if name in paired and name not in done:
                out.append([None, [SINCOS, name]])
                done.add(name)
        out.append([target, _replace_trig(tree, paired)])
    for name in sorted(paired - done):
        out.append([None, [SINCOS, name]])
    return out, [_replace_trig(tree, paired) for tree in outputs]


def _names(tree) -> set:
    """Return the names a tree (or a ``[SINCOS, name]`` pseudo-tree) reads."""
    return {tree[1]} if tree[0] == SINCOS else tree_names(tree, set())


def _constants(tree, add) -> None:
    """Add every constant a tree's lowering uses (literals, 1.0 of x^-1, powers)."""
    kind = tree[0]
    if kind == 'n':
        add(tree[1])
    elif kind == '^':
        if tree[2] == -1:
            add(1.0)
        elif tree[2] not in (1, 2):
            add(float(tree[2]))
        _constants(tree[1], add)
    elif kind not in ('s', SINCOS):
        for argument in tree[1:]:
            _constants(argument, add)


class Hoisting:
    """
    Move the parts of the late trees that are the same in every row to the early stage.

    A compound subtree of uniforms and constants alone, and the leading factors of a
    product or the leading terms of a sum that are (two or more of them), become new
    early temporaries ``_h0``, ``_h1``, ... read as uniforms: the same operations in
    the same order (products and sums left to right), computed once per error vector
    instead of once per configuration.
    """

    def __init__(self, invariant: Sequence[str]):
        self._invariant = set(invariant)
        self.temps: List = []

    def _fixed(self, tree) -> bool:
        kind = tree[0]
        if kind == 's':
            return tree[1] in self._invariant
        if kind == 'n':
            return True
        if kind == '^':
            return self._fixed(tree[1])
        return all(self._fixed(argument) for argument in tree[1:])

    def _name(self, tree) -> list:
        name = f'_h{len(self.temps)}'
        self.temps.append([name, tree])
        self._invariant.add(name)
        return ['s', name]

    def tree(self, tree) -> list:
        """Return ``tree`` with its row-independent parts read from early names."""
        kind = tree[0]
        if kind in ('s', 'n'):
            return tree
        if self._fixed(tree):
            return self._name(tree)
        if kind == '^':
            return ['^', self.tree(tree[1]), tree[2]]
        if kind in ('sin', 'cos'):
            return [kind, self.tree(tree[1])]
        arguments = tree[1:]
        lead = 0
        while lead < len(arguments) and self._fixed(arguments[lead]):
            lead += 1
        if lead < 2:
            return [kind] + [self.tree(argument) for argument in arguments]
        return ([kind, self._name([kind] + arguments[:lead])]
                + [self.tree(argument) for argument in arguments[lead:]])

    def temp(self, target: str, tree) -> list:
        """Return [target, tree] rewritten, or [] with the temporary moved early."""
        if self._fixed(tree):
            self.temps.append([target, tree])
            self._invariant.add(target)
            return []
        return [target, self.tree(tree)]


def hoist(exported: Sequence[str], late, outputs) -> tuple:
    """
    Return (hoisted early temporaries, late temporaries, outputs): :class:`Hoisting`.

    ``exported``: the early names the late stage reads (its uniforms).
    """
    hoisting = Hoisting(exported)
    temps = [hoisting.temp(target, tree) for target, tree in late]
    return (hoisting.temps, [temp for temp in temps if temp],
            [hoisting.tree(tree) for tree in outputs])


def lower(uniforms: Sequence[str], inputs: Sequence[str], temps, outputs) -> dict:
    """Lower validated temporaries and output trees to ``_native.Program`` arguments."""
    lowering = Lowering(uniforms, inputs)
    lowering.plan(temps, outputs)
    return lowering.program()


def stage_programs(native, joint_names: Sequence[str], offsets: Sequence[float],
                   error_names: Sequence[str], early, late, exported: Sequence[str],
                   outputs) -> tuple:
    """
    Return the early and late ``native.Program`` of a split tape (:func:`split_stages`).

    The early program maps the error vector (``error_names``) to the ``exported``
    values; the late one maps those (its uniforms) and the joint values to the
    ``outputs``, computing each DH variable (``joint_names``) as joint value + offset
    first, as the Python prologue does. What the late trees compute the same in every
    row moves to the early program first (:func:`hoist`).
    """
    hoisted, late, outputs = hoist(exported, late, outputs)
    exported = list(exported) + [name for name, _ in hoisted]
    early_program = native.Program(**lower([], error_names, list(early) + hoisted,
                                           [['s', name] for name in exported]))
    inputs = [f'_q{i}' for i in range(len(joint_names))]
    prologue = [[name, ['+', ['s', joint], ['n', float(offset)]]]
                for joint, name, offset in zip(inputs, joint_names, offsets)]
    late_program = native.Program(**lower(exported, inputs, prologue + list(late),
                                          outputs))
    return early_program, late_program


__all__ = ['OPCODES', 'ENVIRONMENT', 'Lowering', 'lower', 'native_module',
           'stage_programs']

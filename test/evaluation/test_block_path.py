# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The block path (a batch, blocks of rows at once) computes what one configuration does.

Random programs over constants, uniforms and inputs (every operand fixed or per row, so
every scalar-operand form of the block path runs, and results read by the next
instruction, which the one-configuration path fuses where they are dead after it)
give, row by row, the bits of the one-configuration interpreter. Large results take
their memory from a pool of freed blocks and are ordinary arrays all the same.

The block path's own sin and cos (``_native.sincos``), against libm (``math.sin`` and
``math.cos``, the one-configuration path) on dense grids: within one ulp everywhere,
and libm's bits exactly where the kernel hands over to libm (tiny, huge, infinite and
NaN arguments, and those next to a multiple of pi/2); against mpmath at 200 bits on a
sample: under one ulp of the true value.
"""

import math
import os
import random

from conftest import ROBOTS
import mpmath
import numpy as np
import pytest
from scrpe_ros.evaluation.native import hoist, OPCODES
from scrpe_ros.model.robot_file import load_robot
from scrpe_ros.symbolic.build import build_compiled_model

try:
    from scrpe_ros.evaluation import _native
except ImportError:
    _native = None

needs_native = pytest.mark.skipif(_native is None, reason='native path not built')


def libm(x: np.ndarray):
    """Return libm's sines and cosines of the values (NaN where Python refuses infinity)."""
    sines = [math.sin(v) if math.isfinite(v) else math.nan for v in x]
    return np.array(sines), np.array([math.cos(v) if math.isfinite(v) else math.nan
                                      for v in x])


def ulps(ours: np.ndarray, theirs: np.ndarray) -> np.ndarray:
    """|ours - theirs| in units of the last place of the larger magnitude."""
    return np.abs(ours - theirs) / np.spacing(np.maximum(np.abs(ours), np.abs(theirs)))


def grids() -> dict:
    rng = np.random.default_rng(31)
    multiples = np.arange(-3000, 3000) * (math.pi / 2)
    return {
        'dense [-10, 10]': np.linspace(-10.0, 10.0, 200_001),
        'joint range': rng.uniform(-2 * math.pi, 2 * math.pi, 50_000),
        'large': rng.uniform(-4e5, 4e5, 50_000),
        'magnitudes 1e-30 to 1e6': np.concatenate([sign * np.logspace(-30, 6, 20_000)
                                                   for sign in (1.0, -1.0)]),
        'multiples of pi/2 and neighbours': np.concatenate([
            multiples, np.nextafter(multiples, np.inf), np.nextafter(multiples, -np.inf),
            multiples + 1e-9]),
    }


@needs_native
@pytest.mark.parametrize('name', list(grids()))
def test_within_an_ulp_of_libm(name):
    x = grids()[name]
    s, c = _native.sincos(x)
    ls, lc = libm(x)
    assert ulps(s, ls).max() <= 1.0 and ulps(c, lc).max() <= 1.0, name
    # Mostly libm's very bits (the kernels differ in the last bit now and then).
    assert (s == ls).mean() > 0.9 and (c == lc).mean() > 0.9


@needs_native
def test_under_an_ulp_of_the_true_values():
    mpmath.mp.prec = 200
    x = np.concatenate([grids()[name][::97] for name in grids()])
    s, c = _native.sincos(x)
    for ours, function in ((s, mpmath.sin), (c, mpmath.cos)):
        for v, got in zip(x, ours):
            true = function(mpmath.mpf(float(v)))
            if true != 0:
                error = abs(mpmath.mpf(float(got)) - true) / np.spacing(abs(float(true)))
                assert error < 0.8, (float(v), float(got))


@needs_native
def test_the_handover_to_libm_gives_libms_bits():
    tiny = np.array([0.0, -0.0, 5e-324, -5e-324, 1e-300, 2.0**-27, -2.0**-27,
                     np.nextafter(2.0**-26, 0)])
    huge = np.array([np.nextafter(2.0**19, np.inf), 1e6, -3e7, 1e22, 1e300, -1.7e308])
    near = np.array([k * (math.pi / 2) for k in range(1, 2000)])
    for x in (tiny, huge, near):
        s, c = _native.sincos(x)
        ls, lc = libm(x)
        assert s.tobytes() == ls.tobytes() and c.tobytes() == lc.tobytes()
    assert np.signbit(_native.sincos(np.array([-0.0]))[0][0])
    s, c = _native.sincos(np.array([np.inf, -np.inf, np.nan, 1.0]))
    assert np.isnan(s[:3]).all() and np.isnan(c[:3]).all()
    assert ulps(s[3:], np.array([math.sin(1.0)])).max() <= 1.0


@needs_native
def test_a_block_is_row_by_row():
    """Each value's result is the same in any block, full or partial, and alone."""
    x = np.random.default_rng(4).uniform(-7, 7, 77)
    s, c = _native.sincos(x)
    for k in (0, 31, 32, 50, 76):
        one = _native.sincos(x[k:k + 1])
        assert (one[0][0], one[1][0]) == (s[k], c[k])


#: Operations without sin and cos (libm's for one configuration, the kernel's in a block).
ARITHMETIC = {'copy': 1, 'neg': 1, 'add': 2, 'mul': 2, 'div': 2, 'muladd': 3, 'mul3': 3}


def random_model(rng):
    """
    Return a Model: errors (2) -> uniforms (2); late program of random arithmetic.

    Late slots: constants 0-1, uniforms 2-3, inputs 4-5, working registers 6-11; each
    operand a fixed slot, an input or a register written before (never a stale one).
    """
    early = _native.Program(code=[], constants=[], uniforms=0, inputs=2, slots=2,
                            outputs=[0, 1])
    code, readable = [], list(range(6))
    for _ in range(rng.randint(1, 16)):
        name = rng.choice(sorted(ARITHMETIC))
        destination = rng.randint(6, 11)
        # Often the last result (the pairs the one-configuration path fuses).
        operands = [readable[-1] if rng.random() < 0.4 else rng.choice(readable)
                    for _ in range(ARITHMETIC[name])]
        code += [OPCODES[name], destination] + (operands + [-1, -1])[:2] + (
            operands[2:] or [-1])
        readable.append(destination)
    outputs = [rng.choice(readable) for _ in range(3)]
    late = _native.Program(code=code, constants=[rng.uniform(-2, 2), -0.75], uniforms=2,
                           inputs=2, slots=12, outputs=outputs)
    return _native.Model(early, late, False, np.asarray,
                         lambda e: np.zeros(2) if e is None else np.asarray(e, dtype=float))


@needs_native
def test_random_programs_give_one_configurations_bits_in_every_block():
    rng = random.Random(31)
    values = np.random.default_rng(31)
    for _ in range(2000):
        model = random_model(rng)
        errors = values.uniform(-3, 3, 2)
        q = values.uniform(-3, 3, (int(values.integers(1, 80)), 2))
        batch = model.outputs(q, errors)
        for k in range(len(q)):
            assert batch[k].tobytes() == model.outputs(q[k], errors).tobytes()


def test_row_independent_parts_move_to_the_early_stage():
    """Whole subtrees, leading factors and leading terms of uniforms: same order."""
    u, v, x = ['s', 'u'], ['s', 'v'], ['s', 'x']
    late = [['t', ['+', ['*', u, v, x], ['*', x, u, v], ['sin', ['*', u, v]], x]]]
    hoisted, temps, outputs = hoist(['u', 'v'], late, [['+', u, ['*', u, v], x], u])
    assert hoisted == [['_h0', ['*', u, v]], ['_h1', ['sin', ['*', u, v]]],
                       ['_h2', ['+', u, ['*', u, v]]]]
    assert temps == [['t', ['+', ['*', ['s', '_h0'], x], ['*', x, u, v], ['s', '_h1'], x]]]
    assert outputs == [['+', ['s', '_h2'], x], u]
    # A temporary of uniforms alone moves whole, under its own name.
    hoisted, temps, _ = hoist(['u'], [['w', ['^', u, 2]], ['y', ['*', ['s', 'w'], x]]], [])
    assert hoisted == [['w', ['^', u, 2]]] and temps == [['y', ['*', ['s', 'w'], x]]]


@needs_native
def test_large_results_are_ordinary_arrays_whatever_memory_they_reuse():
    """Results from the pool of freed blocks: own data, apart, right, resizable."""
    model = build_compiled_model(load_robot(os.path.join(ROBOTS, 'planar3.yaml')), 1)
    rng = np.random.default_rng(5)
    batches = [rng.uniform(-2, 2, (m, 3)) for m in (3000, 2500, 3000, 40000, 3000)]
    reference = [[a.copy() for a in model.pose_and_delta(q)] for q in batches]
    kept = []
    for _ in range(3):          # freed blocks come back: the results stay right
        for q, (T, dT) in zip(batches, reference):
            ours = model.pose_and_delta(q)
            assert ours[0].tobytes() == T.tobytes() and ours[1].tobytes() == dT.tobytes()
            assert all(a.flags.owndata and a.flags.writeable for a in ours)
            kept.append(ours[0])
    for a, b in zip(kept, kept[1:]):
        assert not np.shares_memory(a, b)
    T = model.pose_and_delta(batches[0])[0]
    T.resize((4000, 4, 4), refcheck=False)
    assert T[:3000].tobytes() == reference[0][0].tobytes() and not T[3000:].any()
    result = model.evaluate(batches[3])
    assert np.abs(result.nominal - reference[3][0]).max() == 0

#!/usr/bin/env python3
# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The straightforward SymPy derivation of dT, the baseline for ``scrpe bench``.

Multiply the perturbed link transforms A_i(m_i + eps * Dm_i) (Eq. 4), expand the
product in eps and keep the terms up to eps^order: dT = sum_{k=1..order} eps^k T_k at
eps = 1. No differential transforms, no structure: what one writes first.

    python benchmarks/naive_sympy.py puma600 --order 2

prints the derivation time in seconds (robot names as for ``scrpe``).
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from scrpe_ros.model.robot_file import load_robot  # noqa: E402
from scrpe_ros.resources import resolve  # noqa: E402
from scrpe_ros.symbolic.model import link_transform, robot_symbols  # noqa: E402
import sympy as sp  # noqa: E402


def truncate(expr, eps, order):
    """Keep the terms of expanded ``expr`` of degree <= order in eps."""
    return sp.Add(*[t for t in sp.Add.make_args(sp.expand(expr))
                    if sp.degree(t, eps) <= order])


def naive_dT(robot, order):
    """Return dT of ``robot`` to ``order``, expanding the perturbed product in eps."""
    eps = sp.Symbol('eps')
    _, errors, nominal, _ = robot_symbols(robot)
    T = sp.eye(4)
    for m, dm in zip(nominal, errors):
        perturbed = link_transform(*[x + eps * e for x, e in zip(m, dm)])
        series = perturbed.applyfunc(
            lambda x: sp.series(x, eps, 0, order + 1).removeO())
        T = (T * series).applyfunc(lambda x: truncate(x, eps, order))
    nominal_T = T.subs(eps, 0)
    return (T - nominal_T).subs(eps, 1)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('robot')
    parser.add_argument('--order', type=int, choices=(1, 2), default=2)
    args = parser.parse_args(argv)
    robot = load_robot(resolve(args.robot))
    start = time.perf_counter()
    naive_dT(robot, args.order)
    print(f'{time.perf_counter() - start:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

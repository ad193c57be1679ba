# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Which configurations to measure: pose sets that make identification well conditioned.

The identification Jacobian of :mod:`scrpe_ros.calibration.identification` (at zero errors, the
robot file's base and tool, rows weighted as in the fit) is evaluated at M random
candidate configurations; the parameters a rich set identifies (the identifiability
rule, base and tool columns first) are kept, and each column is scaled by its RMS
over the candidates, so that every parameter counts alike whatever its unit. For a
set S of N configurations, J_S stacks their rows; its singular values
sigma_1 >= ... >= sigma_p give

- the *noise amplification index* sigma_p^2 / sigma_1 (Nahvi & Hollerbach 1996, O4;
  larger is better): how little measurement noise is amplified into the parameters;
- the condition number sigma_1 / sigma_p (smaller is better).

The set starts D-optimal (greedy: each step adds the candidate that most increases
det(J_S^T J_S)), then candidates are exchanged with members (Fedorov-style) while the
noise amplification index grows: D-optimality alone can leave a poorly conditioned
set, the exchange works on the conditioning itself. For each member, the candidates
that add most along the weakest directions of the rest of the set are tried exactly.
"""

from dataclasses import dataclass
from typing import Dict, List, Optional

import numpy as np

from .identification import Identifier
from .measurements import Measurements
from ..evaluation.compiled import CompiledModel
from ..evaluation.jacobians import CompiledJacobian

#: Default number of random candidate configurations.
DEFAULT_CANDIDATES = 2000
#: The most candidates (``scrpe plan-poses --candidates``): the planning holds a
#: Jacobian block and its p x p Gram matrix per candidate (about 8 KB a candidate for a
#: 6-joint arm, 0.8 GB at the limit; more for longer chains).
MAX_CANDIDATES = 100_000
#: Candidates tried exactly per member and exchange sweep.
TRIED = 40


@dataclass
class PosePlan:
    """
    Chosen configurations (SI, (N, dof)) and how well they condition identification.

    ``parameters``: the names of the identifiable parameters planned for.
    ``index`` / ``condition_number`` / ``smallest_singular_value``: of the chosen set
    (column-scaled J); ``random``: the same figures for random sets of the same size
    (median and best over ``random['sets']`` sets).
    """

    q: np.ndarray
    parameters: List[str]
    index: float
    condition_number: float
    smallest_singular_value: float
    random: Dict[str, float]
    sweeps: int


def set_figures(blocks: np.ndarray) -> Dict[str, float]:
    """Noise amplification index, condition number, sigma_min of stacked blocks (n, r, p)."""
    singular = np.linalg.svd(blocks.reshape(-1, blocks.shape[-1]), compute_uv=False)
    smallest, largest = float(singular[-1]), float(singular[0])
    return {'index': smallest ** 2 / largest,
            'condition_number': largest / smallest if smallest > 0 else float('inf'),
            'smallest_singular_value': smallest}


def _index(information: np.ndarray) -> float:
    """sigma_min^2 / sigma_max from J^T J (eigenvalues are the squared singular values)."""
    values = np.linalg.eigvalsh(information)
    return float(max(values[0], 0.0) / np.sqrt(values[-1]))


def plan_poses(compiled: CompiledModel, jacobian: CompiledJacobian, count: int,
               candidates: int = DEFAULT_CANDIDATES, seed: int = 0,
               estimate_base: bool = False, estimate_tool: bool = False,
               position_only: bool = False, base: Optional[np.ndarray] = None,
               tool: Optional[np.ndarray] = None, random_sets: int = 20,
               max_sweeps: int = 10) -> PosePlan:
    """Choose ``count`` of ``candidates`` random configurations (see module docstring)."""
    robot = compiled.robot
    if candidates > MAX_CANDIDATES:
        raise ValueError(f'--candidates {candidates}: at most {MAX_CANDIDATES} (the planning '
                         'holds a Gram matrix per candidate in memory)')
    if candidates < count:
        raise ValueError(f'--candidates ({candidates}) must be at least --count ({count})')
    q = robot.sample_configurations(candidates, seed)
    rows = 3 if position_only else 6
    data = Measurements(q=q, position=np.zeros((candidates, 3)),
                        rotation=None if position_only
                        else np.tile(np.eye(3), (candidates, 1, 1)))
    identifier = Identifier(compiled, jacobian, data, base=base, tool=tool)
    pinned = identifier.pinned('hayati5', (), estimate_base, estimate_tool)
    free = identifier.rich_analysis(pinned, 1e-6).free
    J = identifier.model.jacobian_matrix(robot.layout.zero_links())[:, free]
    J = J / np.sqrt(np.mean(J ** 2, axis=0) * rows)
    blocks = J.reshape(candidates, rows, len(free))
    p = len(free)
    if count * rows <= p:
        raise ValueError(f'--count {count} gives {count * rows} equations, fewer than the '
                         f'{p + 1} that {p} identifiable parameters need: plan at least '
                         f'{p // rows + 1} poses')
    grams = np.swapaxes(blocks, 1, 2) @ blocks
    chosen = _greedy_d_optimal(blocks, grams, count)
    information = grams[chosen].sum(axis=0)
    best = _index(information)
    sweeps = 0
    for sweeps in range(1, max_sweeps + 1):
        improved = False
        for slot in range(count):
            rest = information - grams[chosen[slot]]
            values, vectors = np.linalg.eigh(rest)
            weak = vectors[:, :3] / np.sqrt(np.maximum(values[:3], 1e-300))
            gain = np.sum((blocks @ weak) ** 2, axis=(1, 2))
            gain[chosen] = -np.inf
            for candidate in np.argsort(gain)[::-1][:TRIED]:
                trial = _index(rest + grams[candidate])
                if trial > best * (1 + 1e-9):
                    best, information = trial, rest + grams[candidate]
                    chosen[slot] = int(candidate)
                    improved = True
                    break
        if not improved:
            break
    figures = set_figures(blocks[chosen])
    rng = np.random.default_rng(seed + 1)
    random = [set_figures(blocks[rng.choice(candidates, count, replace=False)])
              for _ in range(random_sets)]
    summary = {'sets': random_sets,
               'index_median': float(np.median([r['index'] for r in random])),
               'index_best': float(max(r['index'] for r in random)),
               'condition_number_median': float(np.median([r['condition_number']
                                                           for r in random])),
               'condition_number_best': float(min(r['condition_number'] for r in random))}
    names = [identifier.names[k] for k in free]
    return PosePlan(q=q[np.sort(chosen)], parameters=names, index=figures['index'],
                    condition_number=figures['condition_number'],
                    smallest_singular_value=figures['smallest_singular_value'],
                    random=summary, sweeps=sweeps)


def _greedy_d_optimal(blocks: np.ndarray, grams: np.ndarray, count: int) -> List[int]:
    """Add, one at a time, the candidate that most increases det(J^T J) (regularised)."""
    p = blocks.shape[-1]
    information = 1e-6 * np.mean(np.trace(grams, axis1=1, axis2=2)) / p * np.eye(p)
    chosen: List[int] = []
    eye = np.eye(blocks.shape[1])
    for _ in range(count):
        inverse = np.linalg.inv(information)
        inner = (blocks @ inverse) @ np.swapaxes(blocks, 1, 2)
        gain = np.linalg.slogdet(eye + inner)[1]
        gain[chosen] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        information = information + grams[best]
    return chosen

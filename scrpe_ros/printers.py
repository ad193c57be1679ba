"""Printers of the symbolic model, one per output format, separate from the model.

Each printer takes an :class:`~scrpe_ros.model.ErrorModel` and a :class:`Selection`
of what to show and returns the text. Registered in :data:`PRINTERS`.
"""

from dataclasses import dataclass, field
import json
from typing import Callable, Dict, List, Tuple

import sympy as sp

from .model import ENTRY_NAMES, ErrorModel

#: What ``--show`` can select.
SHOW_CHOICES = ('A', 'iTN', 'T0N', 'dT1', 'dT2', 'dT')
DEFAULT_SHOW = ('A', 'T0N', 'dT')


@dataclass
class Selection:
    """What to print and with which substitutions."""

    show: Tuple[str, ...] = DEFAULT_SHOW
    subs: Dict[sp.Symbol, sp.Expr] = field(default_factory=dict)


def matrices(model: ErrorModel, selection: Selection) -> List[Tuple[str, sp.Matrix]]:
    """The (name, matrix) pairs selected, substitutions applied."""
    out: List[Tuple[str, sp.Matrix]] = []
    for item in selection.show:
        if item == 'A':
            out += [(f'A{i}', A) for i, A in enumerate(model.A, start=1)]
        elif item == 'iTN':
            n = len(model.A)
            out += [(f'{i}T{n}', model.iTN(i)) for i in range(1, n)]
        elif item == 'T0N':
            out.append((f'0T{len(model.A)}', model.T0N))
        elif item == 'dT1':
            out.append(('dT(1)', model.dT1))
        elif item == 'dT2':
            if model.dT2 is None:
                raise ValueError('dT2 needs a second-order model (--order 2)')
            out.append(('dT(2)', model.dT2))
        elif item == 'dT':
            out.append(('dT', model.dT))
    if selection.subs:
        out = [(name, M.subs(selection.subs)) for name, M in out]
    return out


def entries(name: str, M: sp.Matrix) -> List[Tuple[str, sp.Expr]]:
    """Named non-trivial entries: dT as dn_x ... dp_z, other matrices as NAME[r,c]."""
    if name.startswith('dT'):
        suffix = name[2:]
        return [(ENTRY_NAMES[c * 3 + r] + suffix, M[r, c])
                for c in range(4) for r in range(3)]
    return [(f'{name}[{r + 1},{c + 1}]', M[r, c]) for r in range(3) for c in range(4)]


def text(model: ErrorModel, selection: Selection) -> str:
    """Readable algebra, the paper's names."""
    lines = [f'# {model.robot.name}: {model.robot.dof} joints, order {model.order}, '
             f'simplify {model.simplify}']
    for name, M in matrices(model, selection):
        lines.append('')
        lines.append(f'{name} =')
        for label, expr in entries(name, M):
            lines.append(f'  {label} = {sp.sstr(expr)}')
    return '\n'.join(lines) + '\n'


def as_json(model: ErrorModel, selection: Selection) -> str:
    """The expressions, machine-readable."""
    doc = {'robot': model.robot.name, 'order': model.order,
           'simplify': model.simplify,
           'joint_symbols': [s.name for s in model.joint_symbols],
           'error_symbols': [[s.name for s in row] for row in model.error_symbols],
           'length_symbols': {s.name: v for s, v in model.length_values.items()},
           'matrices': {name: [[sp.sstr(M[r, c]) for c in range(4)] for r in range(4)]
                        for name, M in matrices(model, selection)}}
    return json.dumps(doc, indent=1) + '\n'


PRINTERS: Dict[str, Callable[[ErrorModel, Selection], str]] = {
    'text': text,
    'json': as_json,
}

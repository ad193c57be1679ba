# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
What ``scrpe derive`` can print and how: formats, forms, ``--show`` items, levels.

One home for the vocabulary of the printers (:mod:`scrpe_ros.symbolic.printers`), kept
free of SymPy and SymEngine so that the command line parses its arguments without
loading them.
"""

from dataclasses import dataclass, field
from typing import Dict, Tuple

#: Output formats (``--format``).
FORMATS = ('c', 'fortran', 'json', 'latex', 'python', 'text')
#: Formats that print code (they print T0N, dT1, dT2, dT only; default dT).
CODE_FORMATS = ('c', 'fortran', 'python')
#: What ``--show`` can select, and what is printed by default.
SHOW_CHOICES = ('A', 'iTN', 'T0N', 'dT1', 'dT2', 'dT')
DEFAULT_SHOW = ('A', 'T0N', 'dT')
#: What the code backends can print, and what they print by default.
CODE_SHOW = ('T0N', 'dT1', 'dT2', 'dT')
DEFAULT_CODE_SHOW = ('dT',)
#: Simplification levels: none (raw structured products), fast (expanded, grouped by
#: error monomial, compound angles: the paper's concise form), full (trigsimp of every
#: coefficient, the paper's TRIGSIMP).
SIMPLIFY_LEVELS = ('none', 'fast', 'full')
DEFAULT_SIMPLIFY = 'fast'
#: How text and LaTeX write the model (``--form``): expanded, every entry multiplied
#: out (the paper's); nested, the named partial products and dT as sums of their
#: products (Eqs. 15-16 as computed).
FORMS = ('expanded', 'nested')
DEFAULT_FORM = 'expanded'


@dataclass
class Selection:
    """
    What to print and with which substitutions and printing options.

    ``short_trig`` (text, LaTeX): the paper's short forms s1 = sin(theta1),
    c23 = cos(theta2 + theta3). ``subroutine`` (FORTRAN): a self-contained
    SUBROUTINE per matrix instead of bare assignment statements. ``subs``
    ({SymPy symbol: value}) apply to the symbolic expressions, in their units;
    ``si_subs`` ({name: SI value}) to the programs the code backends print. ``form``
    (text, LaTeX): expanded or nested.
    """

    show: Tuple[str, ...] = DEFAULT_SHOW
    subs: dict = field(default_factory=dict)
    short_trig: bool = False
    subroutine: bool = False
    si_subs: Dict[str, float] = field(default_factory=dict)
    form: str = DEFAULT_FORM


def self_contained(fmt: str, selection: Selection) -> bool:
    """Tell whether the output is code that runs on SI inputs with SI lengths in it."""
    return fmt in ('c', 'python') or (fmt == 'fortran' and selection.subroutine)


def default_show(fmt: str) -> Tuple[str, ...]:
    """Return what a format prints when ``--show`` is not given."""
    return DEFAULT_CODE_SHOW if fmt in CODE_FORMATS else DEFAULT_SHOW


#: The options only some formats use: option -> those formats.
FORMAT_OPTIONS = {'short_trig': ('text', 'latex'), 'subroutine': ('fortran',),
                  'form': ('text', 'latex')}

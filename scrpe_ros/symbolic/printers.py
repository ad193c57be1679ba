# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Printers of the symbolic model, one backend per output format, separate from the model.

Each printer takes a model and a :class:`Selection` of what to show and returns the
text; they are registered in :data:`PRINTERS`. Text, LaTeX, plain FORTRAN and JSON's
expressions print the symbolic :class:`~scrpe_ros.symbolic.model.ErrorModel`. The code
backends (C, Python, FORTRAN ``--subroutine``, JSON's ``program``) print the
straight-line program the compiled model evaluates (:mod:`scrpe_ros.symbolic.codegen`):
they need only the model's ``robot`` and ``order``, and print a
:class:`~scrpe_ros.evaluation.compiled.CompiledModel`'s own program when given one.

Call convention of the generated code (C, Python, FORTRAN ``--subroutine``),
written down once:

``q``
    The N joint values in SI (rad for revolute, m for prismatic joints), *without*
    the robot file's offsets: the code adds them (theta_i = q_i + theta_offset_i,
    d_i = q_i + d_offset_i), as :mod:`scrpe_ros.evaluation.compiled` does.
``e``
    The 5N error parameters in SI, row-major (N, 5): e[5*i + k] is parameter k
    (Dtheta, Dd, Da, Dalpha, Dbeta) of joint i+1. FORTRAN: E(5, N), E(k, i). A model
    with a base or a tool (:mod:`scrpe_ros.model.description`) takes the full vector of 5N + 12:
    e[5N .. 5N+5] the base's (x, y, z, rx, ry, rz) errors, e[5N+6 .. 5N+11] the
    tool's; FORTRAN: a second argument F(12) after E.
outputs
    The top three rows of the 4x4 matrix (dT, or 0T_N for ``T0N``), row-major:
    out[4*r + c] is entry (r+1, c+1), so dn_x = out[0], dp_x = out[3],
    dn_y = out[4]. FORTRAN: one argument per entry with the paper's names
    (DNX, DNY, ..., DPZ; NX, ..., PZ for 0T_N).
lengths
    The robot's lengths are numbers in metres (SI), so the code is usable as it is.

Plain FORTRAN (without ``--subroutine``), text, LaTeX and JSON print the model's own
symbols (theta1 = the full DH variable, lengths a1, d4 as symbols unless the numeric
substitution is selected, in the robot file's units).
"""

import json
import re
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import symengine as se
import sympy as sp
from sympy.printing.fortran import FCodePrinter

from . import codegen
from .codegen import fixed_form, FORTRAN_CONTINUATIONS, FORTRAN_WIDTH, identifier, Routine
from .expanded import expanded_text, legend_key, legend_lines, matrix_lines, nested_blocks, \
    nested_sums, nested_text, TermModel, TermPrinter
from .model import ENTRY_NAMES, ErrorModel
from .options import CODE_FORMATS, CODE_SHOW, DEFAULT_SHOW, default_show, Selection, \
    self_contained, SHOW_CHOICES
from .tapes import tree_from_sympy
from .trig import add_term, concise_entries


def _str(expr) -> str:
    """Readable algebra in the expression's stored order (sorting terms is slow)."""
    return sp.sstr(expr, order='none')


def matrices(model: ErrorModel, selection: Selection) -> List[Tuple[str, sp.Matrix]]:
    """Return the (name, matrix) pairs selected, substitutions applied."""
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
        else:
            raise ValueError(f'cannot show {item!r} (choose from {", ".join(SHOW_CHOICES)})')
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


# --- The paper's short trigonometric forms ---------------------------------------

def _short_name(func, arg, joints: Dict[sp.Symbol, str]) -> Optional[str]:
    """'s12' for sin(theta1 + theta2), None where the argument is not such a sum."""
    terms = sp.Add.make_args(arg)
    if not all(t in joints for t in terms) or len(set(terms)) != len(terms):
        return None
    indices = sorted(int(joints[t]) for t in terms)
    sep = '_' if max(indices) > 9 else ''
    return ('s' if func is sp.sin else 'c') + sep.join(str(i) for i in indices)


def short_trig(exprs: Sequence[sp.Expr], model: ErrorModel
               ) -> Tuple[List[sp.Expr], Dict[sp.Symbol, sp.Expr]]:
    """Replace sin/cos of sums of joint angles by s1, c23, ...; return the legend too."""
    joints = {s: s.name[5:] for s in model.joint_symbols if s.name.startswith('theta')}
    legend: Dict[sp.Symbol, sp.Expr] = {}

    def shorten(expr):
        name = _short_name(type(expr), expr.args[0], joints)
        if name is None:
            return expr
        symbol = sp.Symbol(name, real=True)
        legend[symbol] = expr
        return symbol

    out = [sp.sympify(e).replace(lambda e: isinstance(e, (sp.sin, sp.cos)), shorten)
           for e in exprs]
    return out, dict(sorted(legend.items(), key=lambda kv: legend_key(kv[0].name)))


def _apply_short_trig(model: ErrorModel, selection: Selection, mats):
    """(matrices with short forms, legend) when selected, else (mats, {})."""
    if not selection.short_trig:
        return mats, {}
    legend: Dict[sp.Symbol, sp.Expr] = {}
    out = []
    for name, M in mats:
        values, used = short_trig(list(M), model)
        legend.update(used)
        out.append((name, sp.Matrix(M.rows, M.cols, values)))
    return out, dict(sorted(legend.items(), key=lambda kv: legend_key(kv[0].name)))


# --- text ----------------------------------------------------------------------

def _header(model) -> str:
    return (f'{model.robot.name}: {model.robot.dof} joints, order {model.order}, '
            f'simplify {model.simplify}')


def _add_terms(out: dict, factors, rest, k) -> None:
    """out[factors, rest] += k, with cos/sin of -angle and of 0 normalised."""
    add_term(out, tuple(sorted(factors)), tuple(sorted(rest)), k)


def _terms_from_sympy(expr, joints: Dict[sp.Symbol, int], n: int) -> Optional[dict]:
    """
    Turn a SymPy polynomial in cos/sin of joint-angle sums into compound-angle terms.

    The representation of :func:`scrpe_ros.symbolic.trig.combined_terms` (no
    recombination: the 'fast' level has combined them already); None where the
    expression is not of that form ('none' and 'full' levels).
    """
    if expr.is_Add:
        out: dict = {}
        for arg in expr.args:
            part = _terms_from_sympy(arg, joints, n)
            if part is None:
                return None
            for (factors, rest), k in part.items():
                _add_terms(out, factors, rest, k)
        return out
    if expr.is_Mul:
        out = {((), ()): se.Integer(1)}
        for arg in expr.args:
            part = _terms_from_sympy(arg, joints, n)
            if part is None:
                return None
            product: dict = {}
            for (f1, r1), k1 in out.items():
                for (f2, r2), k2 in part.items():
                    rest = dict(r1)
                    for name, power in r2:
                        rest[name] = rest.get(name, 0) + power
                    _add_terms(product, f1 + f2, tuple(rest.items()), k1 * k2)
            out = product
        return out
    if expr.is_number:
        return {((), ()): se.sympify(expr)} if expr != 0 else {}
    if expr.is_Symbol:
        return {((), ((expr.name, 1),)): se.Integer(1)}
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
        base = _terms_from_sympy(expr.base, joints, n)
        if base is None or len(base) != 1:
            return None
        ((factors, rest), k), = base.items()
        p = int(expr.exp)
        return {(factors * p, tuple((name, e * p) for name, e in rest)): k ** p}
    if isinstance(expr, (sp.sin, sp.cos)):
        angle = [0] * n
        for term in sp.Add.make_args(expr.args[0]):
            coefficient, symbol = term.as_coeff_Mul()
            if symbol not in joints or not coefficient.is_Integer:
                return None
            angle[joints[symbol]] += int(coefficient)
        out = {}
        _add_terms(out, (('c' if isinstance(expr, sp.cos) else 's', tuple(angle)),), (),
                   se.Integer(1))
        return out
    return None


def _text_cells(model, selection: Selection, M: sp.Matrix, printer: TermPrinter):
    """Print a SymPy matrix's entries with the term printer where they are in term form."""
    joints = {s: i for i, s in enumerate(model.joint_symbols)}
    n = len(model.joint_symbols)
    cells = []
    for r in range(M.rows):
        row = []
        for c in range(M.cols):
            terms = _terms_from_sympy(sp.sympify(M[r, c]), joints, n)
            row.append(printer.entry(terms) if terms is not None else None)
        cells.append(row)
    return cells


def text(model, selection: Selection) -> str:
    """
    Print readable algebra with the paper's names (dn_x ... dp_z).

    A :class:`~scrpe_ros.symbolic.expanded.TermModel` prints without SymPy (expanded
    or, with ``selection.form``, nested); an ErrorModel prints its entries with the
    same term printer where they are polynomials in compound angles (the 'fast'
    level), otherwise as SymPy writes them.
    """
    if isinstance(model, TermModel):
        return (nested_text if selection.form == 'nested' else expanded_text)(model,
                                                                              selection)
    if selection.form == 'nested':
        raise ValueError('the nested form is printed from the term model')
    printer = TermPrinter([s.name for s in model.joint_symbols],
                          [s.name for s in model.flat_errors], selection.short_trig)
    blocks = []
    for name, M in matrices(model, selection):
        cells = _text_cells(model, selection, M, printer)
        if any(cell is None for row in cells for cell in row):
            shortened, legend = _apply_short_trig(model, selection, [(name, M)])
            printer.legend.update({s.name: _str(e) for s, e in legend.items()})
            M = shortened[0][1]
            cells = [[_str(M[r, c]) for c in range(M.cols)] for r in range(M.rows)]
        blocks += matrix_lines(name, cells)
    lines = [f'# {_header(model)}']
    if printer.legend:
        pairs = sorted(printer.legend.items(), key=lambda kv: legend_key(kv[0]))
        lines += legend_lines(pairs, '# ')
    return '\n'.join(lines + blocks) + '\n'


# --- LaTeX ---------------------------------------------------------------------

_LATEX_ERRORS = {'Dtheta': r'\Delta\theta', 'Dd': r'\Delta d', 'Da': r'\Delta a',
                 'Dalpha': r'\Delta\alpha', 'Dbeta': r'\Delta\beta'}


def _latex_names(model: ErrorModel) -> Dict[sp.Symbol, str]:
    """Error symbols as Delta theta_{2}; frame errors as Delta x_{base}, Delta phi_{tool,z}."""
    names = {}
    for s in model.flat_errors:
        frame = re.match(r'^D(base|tool)_(r?)([xyz])$', s.name)
        if frame:
            kind, rotation, axis = frame.groups()
            head = r'\Delta\varphi' if rotation else r'\Delta ' + axis
            sub = f'{kind},{axis}' if rotation else kind
            names[s] = head + r'_{\mathrm{' + sub + '}}'
            continue
        prefix, index = re.match(r'^(D[a-z]+?)(\d+)$', s.name).groups()
        names[s] = f'{_LATEX_ERRORS[prefix]}_{{{index}}}'
    for s in model.length_values:
        frame = re.match(r'^(base|tool)_([xyz])$', s.name)
        if frame:
            names[s] = frame.group(2) + r'_{\mathrm{' + frame.group(1) + '}}'
    return names


def _latex_label(name: str) -> str:
    """dn_x(1) -> dn_{x}^{(1)}, 0T3 -> {}^{0}T_{3}, A2 -> A_{2}."""
    match = re.match(r'^(\d+)T(\d+)$', name)
    if match:
        return f'{{}}^{{{match.group(1)}}}T_{{{match.group(2)}}}'
    match = re.match(r'^(d[noap])_([xyz])(\(\d\))?$', name)
    if match:
        head, axis, order = match.groups()
        return f'{head}_{{{axis}}}' + (f'^{{{order}}}' if order else '')
    match = re.match(r'^A(\d+)$', name)
    if match:
        return f'A_{{{match.group(1)}}}'
    match = re.match(r'^delta(A(\d+)|B|E)\((\d)\)$', name)
    if match:
        member = f'A_{{{match.group(2)}}}' if match.group(2) else match.group(1)
        return rf'\delta {member}^{{({match.group(3)})}}'
    match = re.match(r'^inv\((.+)\)$', name)
    if match:
        return f'\\left({_latex_label(match.group(1))}\\right)^{{-1}}'
    match = re.match(r'^dT\((\d)\)$', name)
    if match:
        return f'dT^{{({match.group(1)})}}'
    return name


def _term_model_view(model: TermModel):
    """Give a term model's SymPy symbols, as the LaTeX helpers read an ErrorModel."""
    from types import SimpleNamespace
    return SimpleNamespace(
        joint_symbols=tuple(sp.Symbol(n, real=True) for n in model.joint_names),
        flat_errors=tuple(sp.Symbol(n) for n in model.error_names),
        length_values={sp.Symbol(n, real=True): v for n, v in model.length_values.items()})


def nested_latex(model: TermModel, selection: Selection) -> str:
    """Print the nested form as LaTeX: named matrices, then dT as sums of products."""
    view = _term_model_view(model)
    symbols = list(view.joint_symbols) + list(view.length_values)
    printer = TermPrinter(model.joint_names, model.error_names)
    blocks = nested_blocks(model, selection.show, printer)
    mats = [(name, sp.Matrix(4, 4, concise_entries(list(model._raw_matrix(name)),
                                                   view.joint_symbols, view.flat_errors,
                                                   symbols)))
            for name, value in blocks if not (value and isinstance(value[0], str))]
    mats, legend = _apply_short_trig(view, selection, mats)
    defined = dict(mats)
    names = _latex_names(view)
    lines = [f'% {model.robot.name}: {model.dof} joints, order {model.order}, form nested '
             '(scrpe derive --format latex --form nested; needs amsmath)']
    if legend:
        lines += legend_lines([(k.name, _str(v)) for k, v in legend.items()], '% ')

    def product(factors):
        return r'\,'.join(_latex_label(f'inv({f[1]})' if isinstance(f, tuple) else f)
                          for f in factors)

    for name, value in blocks:
        body = sp.latex(defined[name], symbol_names=names) if name in defined \
            else product(value)
        lines += [r'\begin{equation*}', f'{_latex_label(name)} = {body}',
                  r'\end{equation*}']
    for name, terms in nested_sums(model, selection.show):
        lines += [r'\begin{equation*}', r'\begin{aligned}']
        rows = [(f'{_latex_label(name)} &= ' if k == 0 else '&+ ') + product(t)
                for k, t in enumerate(terms)]
        lines.append(' \\\\\n'.join(rows))
        lines += [r'\end{aligned}', r'\end{equation*}']
    return '\n'.join(lines) + '\n'


def latex(model, selection: Selection) -> str:
    """LaTeX: one ``aligned`` environment (amsmath) per matrix, in ``equation*``."""
    if isinstance(model, TermModel):
        if selection.form != 'nested':
            raise ValueError('LaTeX of a term model is printed in the nested form')
        return nested_latex(model, selection)
    mats, legend = _apply_short_trig(model, selection, matrices(model, selection))
    names = _latex_names(model)

    def tex(expr):
        return sp.latex(expr, symbol_names=names)

    lines = [f'% {_header(model)} (scrpe derive --format latex; needs amsmath)']
    if legend:
        lines += legend_lines([(k.name, _str(v)) for k, v in legend.items()], '% ')
    for name, M in mats:
        lines += [r'\begin{equation*}', r'\begin{aligned}']
        if name.startswith('dT'):
            rows = [f'{_latex_label(label)} &= {tex(expr)}' for label, expr in entries(name, M)]
        else:
            rows = [f'{_latex_label(name)} &= {tex(M)}']
        lines.append(' \\\\\n'.join(rows))
        lines += [r'\end{aligned}', r'\end{equation*}']
    return '\n'.join(lines) + '\n'


# --- JSON ----------------------------------------------------------------------

def as_json(model: ErrorModel, selection: Selection) -> str:
    """
    Print the expressions machine-readable: SymPy strings and expression trees.

    ``trees`` holds each matrix entry as the tree of :mod:`scrpe_ros.evaluation.tape`
    (``["+", ...]``, ``["*", ...]``, ``["^", x, n]``, ``["sin", x]``, ``["s", name]``,
    ``["n", value]``). ``program`` holds, for each of T0N, dT1, dT2 and dT shown, the
    straight-line program the compiled model evaluates (SI, the C code's call
    convention; :func:`scrpe_ros.symbolic.codegen.program_json`).
    """
    mats = matrices(model, selection)
    programs = [item for item in selection.show if item in CODE_SHOW]
    doc = {'robot': model.robot.name, 'order': model.order,
           'simplify': model.simplify,
           'joint_symbols': [s.name for s in model.joint_symbols],
           'error_symbols': [[s.name for s in row] for row in model.error_symbols],
           'frame_error_symbols': [s.name for s in model.frame_error_symbols],
           'length_symbols': {s.name: v for s, v in model.length_values.items()},
           'matrices': {name: [[_str(M[r, c]) for c in range(4)] for r in range(4)]
                        for name, M in mats},
           'trees': {name: [[tree_from_sympy(sp.sympify(M[r, c])) for c in range(4)]
                            for r in range(4)] for name, M in mats}}
    if programs:
        doc['program'] = codegen.program_json(model, programs, selection.si_subs)
    return json.dumps(doc, indent=1) + '\n'


# --- Code: the compiled model's program (scrpe_ros.symbolic.codegen) -------------

def exact_float(value: float) -> sp.Float:
    """Make a SymPy Float of ``value`` that prints as its shortest round-trip digits."""
    text = repr(float(value))
    digits = len(re.sub(r'^[-0.]*|e.*$', '', text).replace('.', ''))
    return sp.Float(text, max(digits, 15))


def _numbers(expr: sp.Expr) -> sp.Expr:
    """pi, sqrt(2), ... as 17-digit floats, so no printer needs a constant of its own."""
    expr = sp.sympify(expr)
    constants = [a for a in expr.atoms(sp.Pow, sp.NumberSymbol) if a.is_number]
    return expr.xreplace({a: a.evalf(17) for a in constants}) if constants else expr


def routines(model, selection: Selection, numeric_si: bool = True) -> List[Routine]:
    """
    One :class:`~scrpe_ros.symbolic.codegen.Routine` per selected matrix (T0N, dT1, dT2, dT).

    Printed from the compiled model's program, whose lengths are numbers in metres
    (``numeric_si`` cannot be false); ``selection.si_subs`` are applied.
    """
    if not numeric_si:
        raise ValueError("code is printed from the compiled program: the robot's lengths "
                         'are numbers (metres) in it')
    return codegen.routines(model, selection.show, selection.si_subs)


def c_code(model, selection: Selection) -> str:
    """Print C99 functions ``scrpe_<robot>_dT(q, e, dT)``, ... (:func:`codegen.c_code`)."""
    return codegen.c_code(model, selection.show, selection.si_subs)


def python_code(model, selection: Selection) -> str:
    """Print a Python module (math only) with ``dT(q, e)``, ... (:func:`codegen.python_code`)."""
    return codegen.python_code(model, selection.show, selection.si_subs)


# --- FORTRAN 77 fixed form: the paper's assignment statements ---------------------

def _fortran_assign(target: str, expr: sp.Expr, printer: FCodePrinter) -> List[str]:
    """
    Print TARGET = EXPR in fixed form.

    The sum is split into partial sums where it would need more than the 19
    continuation lines FORTRAN 77 allows.
    """
    # Lines broken at blanks hold fewer than 66 characters: leave a margin.
    limit = (FORTRAN_CONTINUATIONS - 6) * (FORTRAN_WIDTH - 8)
    terms = []
    for term in sp.Add.make_args(expr):
        printed = printer._print(term)
        if len(printed) > limit:
            # A coefficient too long for one statement: distribute it over its sum.
            terms += [printer._print(t) for t in sp.Add.make_args(sp.expand(term))]
        else:
            terms.append(printed)
    chunks: List[List[str]] = [[]]
    for t in terms:
        if chunks[-1] and sum(len(x) + 3 for x in chunks[-1]) + len(t) > limit:
            chunks.append([])
        chunks[-1].append(t)
    lines = []
    for k, chunk in enumerate(chunks):
        rhs = ' + '.join(chunk).replace('+ -', '- ')
        statement = f'{target} = {rhs}' if k == 0 else f'{target} = {target} + ({rhs})'
        wrapped = fixed_form(statement.upper())
        if len(wrapped) > FORTRAN_CONTINUATIONS + 1:
            raise ValueError(f'FORTRAN: the term of {target} is too long for fixed form '
                             '(use --subroutine, which pulls out common subexpressions)')
        lines += wrapped
    return lines


def fortran(model, selection: Selection) -> str:
    """
    FORTRAN 77 fixed form: assignment statements (DNX = ...), the paper's output.

    In the model's own symbols (THETA1, DTHETA1, lengths A2 unless substituted), fully
    expanded. With ``selection.subroutine``: the compiled program as one ``SUBROUTINE
    SCRPE_<ROBOT>_<ITEM>(Q, E, DNX, ..., DPZ)`` per matrix
    (:func:`codegen.fortran_subroutines`).
    """
    if selection.subroutine:
        return codegen.fortran_subroutines(model, selection.show, selection.si_subs)
    printer = FCodePrinter({'source_format': 'free', 'standard': 77})
    lines = codegen.fortran_comment(f'{_header(model)}; generated by scrpe derive '
                                    '--format fortran. THETAi, Di: the DH joint variables '
                                    '(offsets included).')
    for item in selection.show:
        if item not in CODE_SHOW:
            raise ValueError(f'code output prints {", ".join(CODE_SHOW)}; '
                             f'it cannot print {item!r}')
    for item, (_, M) in zip(selection.show, matrices(model, selection)):
        lines += ['C', f'C     {item}']
        for k in range(12):
            r, c = k % 3, k // 3
            label = codegen.labels(item)[4 * r + c]
            lines += _fortran_assign(codegen.fortran_name(label), _numbers(M[r, c]), printer)
    return '\n'.join(lines) + '\n'


PRINTERS: Dict[str, Callable[[ErrorModel, Selection], str]] = {
    'text': text,
    'latex': latex,
    'fortran': fortran,
    'c': c_code,
    'python': python_code,
    'json': as_json,
}
__all__ = ['CODE_FORMATS', 'CODE_SHOW', 'DEFAULT_SHOW', 'PRINTERS', 'Routine', 'Selection',
           'SHOW_CHOICES', 'default_show', 'entries', 'exact_float', 'fixed_form',
           'identifier', 'matrices', 'routines', 'self_contained', 'short_trig']

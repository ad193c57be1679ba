"""
Printers of the symbolic model, one backend per output format, separate from the model.

Each printer takes an :class:`~scrpe_ros.model.ErrorModel` and a :class:`Selection`
of what to show and returns the text; they are registered in :data:`PRINTERS`.
Like ``sympy.utilities.codegen``, the code backends (C, Python, FORTRAN) first turn
the model into plain :class:`Routine` data (outputs, common subexpressions, the
joint values and errors the code reads) and then print that in their language.

Call convention of the generated code (C, Python, FORTRAN ``--subroutine``),
written down once:

``q``
    The N joint values in SI (rad for revolute, m for prismatic joints), *without*
    the robot file's offsets: the code adds them (theta_i = q_i + theta_offset_i,
    d_i = q_i + d_offset_i), as :mod:`scrpe_ros.compiled` does.
``e``
    The 5N error parameters in SI, row-major (N, 5): e[5*i + k] is parameter k
    (Dtheta, Dd, Da, Dalpha, Dbeta) of joint i+1. FORTRAN: E(5, N), E(k, i). A model
    with a base or a tool (:mod:`scrpe_ros.robot`) takes the full vector of 5N + 12:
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

from dataclasses import dataclass, field
import json
import re
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.fortran import FCodePrinter
from sympy.printing.pycode import PythonCodePrinter

from .model import ENTRY_NAMES, ErrorModel
from .tapes import tree_from_sympy

#: What ``--show`` can select.
SHOW_CHOICES = ('A', 'iTN', 'T0N', 'dT1', 'dT2', 'dT')
DEFAULT_SHOW = ('A', 'T0N', 'dT')
#: What the code backends can print, and what they print by default.
CODE_SHOW = ('T0N', 'dT1', 'dT2', 'dT')
DEFAULT_CODE_SHOW = ('dT',)
#: The paper's names of the columns of 0T_N: normal, orientation, approach, position.
POSE_COLUMNS = ('n', 'o', 'a', 'p')
#: FORTRAN fixed form: statements in columns 7-72, at most 19 continuation lines.
FORTRAN_WIDTH = 72
FORTRAN_CONTINUATIONS = 19


def _str(expr) -> str:
    """Readable algebra in the expression's stored order (sorting terms is slow)."""
    return sp.sstr(expr, order='none')


@dataclass
class Selection:
    """
    What to print and with which substitutions and printing options.

    ``short_trig`` (text, LaTeX): the paper's short forms s1 = sin(theta1),
    c23 = cos(theta2 + theta3). ``subroutine`` (FORTRAN): a self-contained
    SUBROUTINE per matrix instead of bare assignment statements.
    """

    show: Tuple[str, ...] = DEFAULT_SHOW
    subs: Dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    short_trig: bool = False
    subroutine: bool = False


def self_contained(fmt: str, selection: Selection) -> bool:
    """Tell whether the output is code that runs on SI inputs with SI lengths in it."""
    return fmt in ('c', 'python') or (fmt == 'fortran' and selection.subroutine)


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
    return out, dict(sorted(legend.items(), key=lambda kv: _legend_key(kv[0].name)))


def _legend_key(name: str):
    return (len(name.replace('_', '')), name[0] == 'c', name)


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
    return out, dict(sorted(legend.items(), key=lambda kv: _legend_key(kv[0].name)))


# --- text ----------------------------------------------------------------------

def _legend(legend: Dict[sp.Symbol, sp.Expr], prefix: str) -> List[str]:
    """Define the short forms in comment lines of at most 99 characters."""
    lines = [prefix + 'where']
    for s, e in legend.items():
        item = f' {s.name} = {_str(e)},'
        if len(lines[-1]) + len(item) > 99:
            lines.append(prefix + ' ')
        lines[-1] += item
    lines[-1] = lines[-1].rstrip(',')
    return lines


def _grid(M: sp.Matrix, indent: str = '  ') -> Optional[List[str]]:
    """Lay the matrix out as aligned rows; None when its entries are too long for that."""
    cells = [[_str(M[r, c]) for c in range(M.cols)] for r in range(M.rows)]
    widths = [max(len(cells[r][c]) for r in range(M.rows)) for c in range(M.cols)]
    if sum(widths) + 3 * M.cols > 96:
        return None
    return [indent + '[ ' + '   '.join(cell.ljust(w) for cell, w in zip(row, widths))
            .rstrip() + ' ]' for row in cells]


def _header(model: ErrorModel) -> str:
    return (f'{model.robot.name}: {model.robot.dof} joints, order {model.order}, '
            f'simplify {model.simplify}')


def text(model: ErrorModel, selection: Selection) -> str:
    """Readable algebra, the paper's names (dn_x ... dp_z)."""
    mats, legend = _apply_short_trig(model, selection, matrices(model, selection))
    lines = [f'# {_header(model)}']
    if legend:
        lines += _legend(legend, '# ')
    for name, M in mats:
        lines.append('')
        lines.append(f'{name} =')
        grid = None if name.startswith('dT') else _grid(M)
        if grid is not None:
            lines += grid
            continue
        for label, expr in entries(name, M):
            lines.append(f'  {label} = {_str(expr)}')
    return '\n'.join(lines) + '\n'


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
    return name


def latex(model: ErrorModel, selection: Selection) -> str:
    """LaTeX: one ``aligned`` environment (amsmath) per matrix, in ``equation*``."""
    mats, legend = _apply_short_trig(model, selection, matrices(model, selection))
    names = _latex_names(model)

    def tex(expr):
        return sp.latex(expr, symbol_names=names)

    lines = [f'% {_header(model)} (scrpe derive --format latex; needs amsmath)']
    if legend:
        lines += _legend(legend, '% ')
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

    ``trees`` holds each matrix entry as the tree of :mod:`scrpe_ros.tape`
    (``["+", ...]``, ``["*", ...]``, ``["^", x, n]``, ``["sin", x]``, ``["s", name]``,
    ``["n", value]``).
    """
    mats = matrices(model, selection)
    doc = {'robot': model.robot.name, 'order': model.order,
           'simplify': model.simplify,
           'joint_symbols': [s.name for s in model.joint_symbols],
           'error_symbols': [[s.name for s in row] for row in model.error_symbols],
           'length_symbols': {s.name: v for s, v in model.length_values.items()},
           'matrices': {name: [[_str(M[r, c]) for c in range(4)] for r in range(4)]
                        for name, M in mats},
           'trees': {name: [[tree_from_sympy(sp.sympify(M[r, c])) for c in range(4)]
                            for r in range(4)] for name, M in mats}}
    return json.dumps(doc, indent=1) + '\n'


# --- Routines: what the code backends print --------------------------------------

@dataclass
class Routine:
    """
    One generated function: plain data, printed by a language backend.

    ``outputs`` are (row, column, label, expression) for the top three rows,
    row-major; labels are the paper's names (dn_x, ..., or n_x ... p_z for 0T_N).
    ``joints`` are (symbol, index into q, offset in SI) and ``errors`` (symbol, index
    into e) for the inputs the expressions use. ``temps`` are the common
    subexpressions, in order.
    """

    name: str
    robot_name: str
    dof: int
    takes_errors: bool
    joints: List[Tuple[sp.Symbol, int, float]]
    errors: List[Tuple[sp.Symbol, int]]
    temps: List[Tuple[sp.Symbol, sp.Expr]]
    outputs: List[Tuple[int, int, str, sp.Expr]]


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


def _labels(item: str) -> List[str]:
    if item == 'T0N':
        return [f'{POSE_COLUMNS[c]}_{"xyz"[r]}' for r in range(3) for c in range(4)]
    suffix = item[2:]
    return [ENTRY_NAMES[c * 3 + r] + suffix for r in range(3) for c in range(4)]


def routines(model: ErrorModel, selection: Selection, numeric_si: bool,
             cse: bool = True) -> List[Routine]:
    """
    One :class:`Routine` per selected matrix (T0N, dT1, dT2, dT).

    ``numeric_si`` substitutes the robot's lengths in metres; ``cse`` pulls common
    subexpressions out (sympy.cse).
    """
    for item in selection.show:
        if item not in CODE_SHOW:
            raise ValueError(f'code output prints {", ".join(CODE_SHOW)}; '
                             f'it cannot print {item!r}')
    lengths = {s: exact_float(v) for s, v in model.length_values.items()} \
        if numeric_si else {}
    offsets = {s: (j.theta if j.revolute else j.d)
               for s, j in zip(model.joint_symbols, model.robot.joints)}
    out = []
    for item, (_, M) in zip(selection.show, matrices(model, selection)):
        exprs = [_numbers(M[r, c].subs(lengths) if lengths else M[r, c])
                 for r in range(3) for c in range(4)]
        temps: List[Tuple[sp.Symbol, sp.Expr]] = []
        if cse:
            temps, exprs = sp.cse(exprs, symbols=sp.numbered_symbols('x'),
                                  optimizations='basic', order='none')
        used = set().union(*(sp.sympify(e).free_symbols for e in exprs),
                           *(e.free_symbols for _, e in temps))
        joints = [(s, i, float(offsets[s])) for i, s in enumerate(model.joint_symbols)
                  if s in used]
        errors = [(s, k) for k, s in enumerate(model.flat_errors) if s in used]
        known = {t for t, _ in temps} | {s for s, _, _ in joints} | {s for s, _ in errors}
        unknown = sorted(s.name for s in used - known)
        if unknown and numeric_si:
            raise ValueError(f'generated code cannot take symbol(s) {", ".join(unknown)}')
        labels = _labels(item)
        outputs = [(k // 4, k % 4, labels[k], sp.sympify(e)) for k, e in enumerate(exprs)]
        out.append(Routine(name=item, robot_name=model.robot.name, dof=model.robot.dof,
                           takes_errors=item != 'T0N', joints=joints, errors=errors,
                           temps=list(temps), outputs=outputs))
    return out


def _plus_offset(variable: str, offset: float,
                 number: Callable[[float], str] = repr) -> str:
    """'q[0] + 0.5', 'q[0] - 0.5' or 'q[0]': the joint value plus its DH offset."""
    if offset == 0:
        return variable
    return f'{variable} {"-" if offset < 0 else "+"} {number(abs(offset))}'


def identifier(name: str) -> str:
    """Turn a robot name into a C/FORTRAN/Python identifier part."""
    out = re.sub(r'\W', '_', name, flags=re.ASCII)
    return out if re.match(r'^[A-Za-z_]', out) else 'r' + out


# --- C -------------------------------------------------------------------------

class _CPrinter(C99CodePrinter):
    """C99 with small integer powers as products (exact, and no pow call)."""

    def _print_Pow(self, expr):
        base, exp = expr.args
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b = self.parenthesize(base, 100)
            return '(' + '*'.join([b] * int(exp)) + ')'
        return super()._print_Pow(expr)


def c_code(model: ErrorModel, selection: Selection) -> str:
    """
    Print self-contained C99 functions, one per matrix shown.

    ``void scrpe_<robot>_dT(const double q[N], const double e[5N], double dT[12])``,
    and ``_T0N(q, T)``, ``_dT1``, ``_dT2`` when shown.

    No allocation, no globals; needs only ``<math.h>`` (sin, cos). Layouts: see the
    module docstring.
    """
    printer = _CPrinter()
    n = model.robot.dof
    count = len(model.flat_errors)
    frames = ([f' * e[{5 * n}..{5 * n + 5}], e[{5 * n + 6}..{5 * n + 11}]: x, y, z, rx, ry, rz '
               'of the base and of the tool.'] if count > 5 * n else [])
    lines = ['/*', f' * {_header(model)}; generated by scrpe derive --format c.', ' *',
             f' * q[{n}]: joint values in SI (rad, m) without the DH offsets (added here).',
             f' * e[{count}]: error parameters in SI, row-major ({n}, 5): e[5*i + k] is',
             ' *   Dtheta, Dd, Da, Dalpha, Dbeta (k = 0..4) of joint i+1.'] + frames + [
             ' * out[12]: top three rows of the 4x4 matrix, row-major, out[4*r + c]:',
             ' *   dn_x = dT[0], do_x = dT[1], da_x = dT[2], dp_x = dT[3], dn_y = dT[4] ...',
             ' * Lengths are in metres. No allocation; needs <math.h> (link with -lm).',
             ' */', '#include <math.h>']
    for r in routines(model, selection, numeric_si=True):
        fname = f'scrpe_{identifier(r.robot_name)}_{r.name}'
        out_name = 'T' if r.name == 'T0N' else r.name
        args = [f'const double q[{n}]']
        if r.takes_errors:
            args.append(f'const double e[{count}]')
        args.append(f'double {out_name}[12]')
        what = 'nominal pose 0T_N' if r.name == 'T0N' else f'{r.name} of the pose-error model'
        lines += ['', f'/* {what}: {out_name}[4*r + c] = entry (r+1, c+1), top three rows. */',
                  f'void {fname}({", ".join(args)})', '{']
        if not r.joints:
            lines.append('    (void)q;')
        if r.takes_errors and not r.errors:
            lines.append('    (void)e;')
        for s, i, offset in r.joints:
            lines.append(f'    const double {s.name} = {_plus_offset(f"q[{i}]", offset)};')
        for s, k in r.errors:
            lines.append(f'    const double {s.name} = e[{k}];')
        for s, e in r.temps:
            lines.append(f'    const double {s.name} = {printer.doprint(e)};')
        for row, col, label, e in r.outputs:
            lines.append(f'    {out_name}[{4 * row + col}] = {printer.doprint(e)};'
                         f'  /* {label} */')
        lines.append('}')
    return '\n'.join(lines) + '\n'


# --- Python --------------------------------------------------------------------

def python_code(model: ErrorModel, selection: Selection) -> str:
    """
    Print a dependency-free Python module (math only): ``dT(q, e)`` -> 12-tuple.

    Also ``T0N(q)``, ``dT1(q, e)``, ``dT2(q, e)`` when shown. Layouts: see the module
    docstring of scrpe_ros.printers (same as the C function).
    """
    printer = PythonCodePrinter({'fully_qualified_modules': True})
    n = model.robot.dof
    lines = ['"""' + _header(model) + ' (generated by scrpe derive --format python).',
             '',
             'q: the N joint values in SI without the offsets (added here); e: the 5N',
             'errors in SI, row-major (N, 5) theta, d, a, alpha, beta (with a base or',
             'a tool, 12 more: x, y, z, rx, ry, rz of the base, then of the tool).',
             'Each function returns the top three rows of its 4x4 matrix, row-major',
             '(12 floats).',
             'Lengths are in metres.', '"""', '', 'import math', '', f'DOF = {n}']
    for r in routines(model, selection, numeric_si=True):
        args = 'q, e' if r.takes_errors else 'q'
        what = 'The nominal pose 0T_N' if r.name == 'T0N' else f'{r.name}'
        lines += ['', '', f'def {r.name}({args}):',
                  f'    """{what}: 12 floats, entry (r+1, c+1) at index 4*r + c."""']
        for s, i, offset in r.joints:
            lines.append(f'    {s.name} = {_plus_offset(f"q[{i}]", offset)}')
        for s, k in r.errors:
            lines.append(f'    {s.name} = e[{k}]')
        for s, e in r.temps:
            lines.append(f'    {s.name} = {printer.doprint(e)}')
        lines.append('    return (')
        for _, _, label, e in r.outputs:
            lines.append(f'        {printer.doprint(e)},  # {label}')
        lines.append('    )')
    return '\n'.join(lines) + '\n'


# --- FORTRAN 77 fixed form -----------------------------------------------------

def fixed_form(statement: str, label: str = '') -> List[str]:
    """
    One statement as fixed-form lines: columns 7-72, '@' in column 6 to continue.

    Lines are broken at blanks where possible (blanks do not matter in fixed form).
    """
    body_width = FORTRAN_WIDTH - 6
    lines = []
    rest = statement.strip()
    first = True
    while rest:
        if len(rest) <= body_width:
            piece, rest = rest, ''
        else:
            cut = rest.rfind(' ', 1, body_width + 1)
            cut = body_width if cut <= 0 else cut
            piece, rest = rest[:cut].rstrip(), rest[cut:].lstrip()
        lines.append((label.ljust(5) + ' ' if first else '     @') + piece)
        first = False
    return lines


def _fortran_name(label: str) -> str:
    """dn_x -> DNX, dn_x(2) -> DNX2, p_z -> PZ."""
    return re.sub(r'[^A-Za-z0-9]', '', label).upper()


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


def _comment(text: str) -> List[str]:
    words, lines, line = text.split(), [], 'C    '
    for word in words:
        if len(line) + 1 + len(word) > FORTRAN_WIDTH:
            lines.append(line)
            line = 'C    '
        line += ' ' + word
    return lines + [line]


def fortran(model: ErrorModel, selection: Selection) -> str:
    """
    FORTRAN 77 fixed form: assignment statements (DNX = ...), the paper's output.

    With ``selection.subroutine``: one ``SUBROUTINE SCRPE_<ROBOT>_<ITEM>(Q, E, DNX, ...,
    DPZ)`` per matrix, DOUBLE PRECISION throughout, IMPLICIT NONE, common
    subexpressions pulled out, lengths in metres (call convention in the module
    docstring; Q(N), E(5, N)).
    """
    printer = FCodePrinter({'source_format': 'free', 'standard': 77})
    sub = selection.subroutine
    lines = _comment(f'{_header(model)}; generated by scrpe derive --format fortran '
                     '--subroutine. Q(N): joint values in SI (rad, m) without the DH '
                     'offsets (added here). E(5, N): E(K, I) is error K (DTHETA, DD, DA, '
                     'DALPHA, DBETA) of joint I, SI. With a base or a tool, F(12): the '
                     "base's and the tool's X, Y, Z, RX, RY, RZ errors. Lengths in metres."
                     if sub else
                     f'{_header(model)}; generated by scrpe derive --format fortran. '
                     'THETAi, Di: the DH joint variables (offsets included).')
    n = model.robot.dof
    for r in routines(model, selection, numeric_si=sub, cse=sub):
        outputs = sorted(r.outputs, key=lambda o: (o[1], o[0]))
        names = [_fortran_name(label) for _, _, label, _ in outputs]
        if not sub:
            lines += ['C', f'C     {r.name}']
            for name, (_, _, _, e) in zip(names, outputs):
                lines += _fortran_assign(name, e, printer)
            continue
        frames = r.takes_errors and len(model.flat_errors) > 5 * n
        args = ['Q'] + (['E'] if r.takes_errors else []) + (['F'] if frames else []) + names
        lines += ['C'] + fixed_form(f'SUBROUTINE SCRPE_{identifier(r.robot_name)}_'
                                    f'{r.name}({", ".join(args)})'.upper())
        lines += fixed_form('IMPLICIT NONE')
        arrays = [f'Q({n})'] + ([f'E(5, {n})'] if r.takes_errors else []) + \
            (['F(12)'] if frames else [])
        local = [s.name.upper() for s, _, _ in r.joints] + \
            [s.name.upper() for s, _ in r.errors] + [s.name.upper() for s, _ in r.temps]
        declared = arrays + names + local
        for start in range(0, len(declared), 60):
            lines += fixed_form('DOUBLE PRECISION ' + ', '.join(declared[start:start + 60]))
        for s, i, offset in r.joints:
            value = _plus_offset(f'Q({i + 1})', offset,
                                 lambda v: printer._print(exact_float(v)))
            lines += fixed_form(f'{s.name} = {value}'.upper())
        for s, k in r.errors:
            source = f'E({k % 5 + 1}, {k // 5 + 1})' if k < 5 * n else f'F({k - 5 * n + 1})'
            lines += fixed_form(f'{s.name} = {source}'.upper())
        for s, e in r.temps:
            lines += _fortran_assign(s.name.upper(), e, printer)
        for name, (_, _, _, e) in zip(names, outputs):
            lines += _fortran_assign(name, e, printer)
        lines += fixed_form('RETURN') + fixed_form('END')
    return '\n'.join(lines) + '\n'


PRINTERS: Dict[str, Callable[[ErrorModel, Selection], str]] = {
    'text': text,
    'latex': latex,
    'fortran': fortran,
    'c': c_code,
    'python': python_code,
    'json': as_json,
}
#: Formats that print code (they print T0N, dT1, dT2, dT only; default dT).
CODE_FORMATS = ('c', 'fortran', 'python')


def default_show(fmt: str) -> Tuple[str, ...]:
    """Return what a format prints when ``--show`` is not given."""
    return DEFAULT_CODE_SHOW if fmt in CODE_FORMATS else DEFAULT_SHOW


__all__ = ['CODE_FORMATS', 'CODE_SHOW', 'DEFAULT_SHOW', 'PRINTERS', 'Routine', 'Selection',
           'SHOW_CHOICES', 'default_show', 'entries', 'exact_float', 'fixed_form',
           'identifier', 'matrices', 'routines', 'self_contained', 'short_trig']

# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The model written out as text without SymPy: the expanded form and the nested one.

:class:`TermModel` forms the products of :mod:`scrpe_ros.symbolic.links` in SymEngine,
combines compound angles on the term representation of
:func:`scrpe_ros.symbolic.trig.combined_terms` and prints the terms as plain strings,
so ``scrpe derive`` prints the paper's expanded dT (what
:func:`scrpe_ros.symbolic.model.derive_error_model` gives at the 'fast' level, the
same expressions) without loading SymPy. The nested form writes the per-link
deltaA_i, the partial products 0T_i and iT_N as named matrices and dT as sums of their
products, Eqs. 15-16 as :mod:`scrpe_ros.symbolic.model` computes them:

    dT(1) = sum_i 0T_i deltaA_i(1) iT_N
    dT(2) = sum_i 0T_i deltaA_i(2) iT_N
          + sum_{i<j} 0T_i deltaA_i(1) iT_N inv(jT_N) deltaA_j(1) jT_N

(iT_N inv(jT_N) = iT_j), O(N^2) products of 4N named matrices.
"""

import re
from typing import Dict, List, Optional, Sequence, Tuple

import symengine as se

from .links import delta_transforms, error_sums, frame_deltas, raw_links, robot_symbols
from .options import Selection
from .trig import combined_terms

#: The paper's names of the entries of dT = [dn do da dp] (rows x, y, z).
ENTRY_NAMES = tuple(f'{col}_{row}' for col in ('dn', 'do', 'da', 'dp') for row in 'xyz')
#: Text lines are kept to this width where they can be (legends, grids).
WIDTH = 99


# --- Layout shared with the SymPy printers ---------------------------------------------

def legend_lines(pairs: Sequence[Tuple[str, str]], prefix: str) -> List[str]:
    """Define the short forms (name, definition) in comment lines of <= 99 characters."""
    lines = [prefix + 'where']
    for name, definition in pairs:
        item = f' {name} = {definition},'
        if len(lines[-1]) + len(item) > WIDTH:
            lines.append(prefix + ' ')
        lines[-1] += item
    lines[-1] = lines[-1].rstrip(',')
    return lines


def legend_key(name: str):
    """Order short forms as the paper lists them: s1, c1, s2, ..., s12, c12, ..."""
    return (len(name.replace('_', '')), name[0] == 'c', name)


def grid_lines(cells: List[List[str]], indent: str = '  ') -> Optional[List[str]]:
    """Lay a matrix out as aligned rows; None when its entries are too long for that."""
    widths = [max(len(row[c]) for row in cells) for c in range(len(cells[0]))]
    if sum(widths) + 3 * len(widths) > 96:
        return None
    return [indent + '[ ' + '   '.join(cell.ljust(w) for cell, w in zip(row, widths))
            .rstrip() + ' ]' for row in cells]


def entry_labels(name: str) -> List[Tuple[int, int, str]]:
    """Named entries: dT as dn_x ... dp_z (column by column), others NAME[r,c], top rows."""
    if name.startswith('dT'):
        suffix = name[2:]
        return [(r, c, ENTRY_NAMES[c * 3 + r] + suffix) for c in range(4) for r in range(3)]
    return [(r, c, f'{name}[{r + 1},{c + 1}]') for r in range(3) for c in range(4)]


def matrix_lines(name: str, cells: List[List[str]]) -> List[str]:
    """Print ``name =`` and the matrix: a grid when it fits, else one entry a line."""
    lines = ['', f'{name} =']
    grid = None if name.startswith('dT') else grid_lines(cells)
    if grid is not None:
        return lines + grid
    return lines + [f'  {label} = {cells[r][c]}' for r, c, label in entry_labels(name)]


# --- Terms as strings ------------------------------------------------------------------

def _power(name: str, power: int) -> str:
    return name if power == 1 else f'{name}**{power}'


def _number(k) -> Tuple[bool, str, str]:
    """Split a SymEngine number into (negative, numerator factor, denominator)."""
    if isinstance(k, se.Integer):
        value = int(k)
        return value < 0, '' if abs(value) == 1 else str(abs(value)), ''
    if isinstance(k, se.Rational):
        p, q = (int(x) for x in k.get_num_den())
        return p < 0, '' if abs(p) == 1 else str(abs(p)), str(q)
    if isinstance(k, se.Mul):
        # (1/2)*sqrt(2) -> sqrt(2)/2, as SymPy writes it.
        rational = [a for a in k.args if isinstance(a, se.Rational)]
        others = [a for a in k.args if not isinstance(a, se.Rational)]
        if len(rational) == 1 and others:
            negative, numerator, denominator = _number(rational[0])
            parts = ([numerator] if numerator else []) + [
                f'({a})' if isinstance(a, se.Add) else str(a) for a in others]
            return negative, '*'.join(parts), denominator
    negative = float(k) < 0
    magnitude = -k if negative else k
    text = str(magnitude)
    if float(magnitude) == 1.0:
        text = ''
    elif any(ch in text[1:] for ch in '+- '):
        text = f'({text})'
    return negative, text, ''


class TermPrinter:
    """Print compound-angle terms as readable algebra (the paper's grouping)."""

    def __init__(self, joint_names: Sequence[str], error_names: Sequence[str],
                 short: bool = False):
        self.joint_names = list(joint_names)
        self.errors = {name: k for k, name in enumerate(error_names)}
        self.short = short
        self.legend: Dict[str, str] = {}
        self._trig: Dict[tuple, str] = {}
        self._products: Dict[tuple, List[str]] = {}

    def _argument(self, angle) -> str:
        text = ''
        for i, c in enumerate(angle):
            if c == 0:
                continue
            name = self.joint_names[i] if abs(c) == 1 else f'{abs(c)}*{self.joint_names[i]}'
            text += (' - ' if c < 0 else ' + ') + name if text else ('-' if c < 0 else '') + name
        return text

    def trig(self, factor) -> str:
        """Print cos(theta1 + theta2), or its short form c12 (recorded in the legend)."""
        text = self._trig.get(factor)
        if text is None:
            kind, angle = factor
            full = f'{"cos" if kind == "c" else "sin"}({self._argument(angle)})'
            text = full
            if self.short and all(c in (0, 1) for c in angle):
                indices = [str(i + 1) for i, c in enumerate(angle) if c]
                sep = '_' if any(len(x) > 1 for x in indices) else ''
                text = kind + sep.join(indices)
                self.legend[text] = full
            self._trig[factor] = text
        return text

    def _product(self, k, factors: List[str]) -> Tuple[bool, str]:
        negative, numerator, denominator = _number(k)
        parts = ([numerator] if numerator else []) + factors
        body = '*'.join(parts) if parts else '1'
        return negative, body + (f'/{denominator}' if denominator else '')

    def _trig_factors(self, factors) -> List[str]:
        found = self._products.get(factors)
        if found is not None:
            return found
        out: List[str] = []
        previous, count = None, 0
        # Joint by joint: cos(theta1)*cos(theta2 + theta3)*sin(theta5).
        ordered = sorted(factors, key=lambda f: (tuple(-x for x in f[1]), f[0]))
        for factor in ordered + [None]:
            if factor == previous:
                count += 1
                continue
            if previous is not None:
                out.append(_power(self.trig(previous), count))
            previous, count = factor, 1
        self._products[factors] = out
        return out

    def entry(self, terms: Dict[tuple, object]) -> str:
        """Print one entry's terms, grouped by error monomial: Dtheta1*(-a1*s1 - a2*s12)."""
        if not terms:
            return '0'
        groups: Dict[tuple, list] = {}
        for (factors, rest), k in terms.items():
            monomial = tuple(x for x in rest if x[0] in self.errors)
            others = tuple(x for x in rest if x[0] not in self.errors)
            groups.setdefault(monomial, []).append((others, factors, k))
        pieces: List[Tuple[bool, str]] = []
        for monomial in sorted(groups, key=lambda m: (sum(p for _, p in m), [
                (self.errors[n], p) for n, p in m])):
            mono = [_power(n, p) for n, p in monomial]
            parts = [(others, factors, k) for others, factors, k in sorted(
                groups[monomial], key=lambda x: (x[0], x[1]))]
            if len(parts) == 1:
                others, factors, k = parts[0]
                pieces.append(self._product(k, mono + [_power(n, p) for n, p in others]
                                            + self._trig_factors(factors)))
                continue
            inner = _join([self._product(k, [_power(n, p) for n, p in others]
                                         + self._trig_factors(factors))
                           for others, factors, k in parts])
            pieces.append((False, '*'.join(mono + [f'({inner})']) if mono else inner))
        return _join(pieces)


def _join(pieces: List[Tuple[bool, str]]) -> str:
    text = ''
    for negative, body in pieces:
        if not text:
            text = ('-' if negative else '') + body
        else:
            text += (' - ' if negative else ' + ') + body
    return text


# --- The model as terms ----------------------------------------------------------------

class TermModel:
    """
    The derived model of one robot as compound-angle terms, printed as plain text.

    Matrices are made on first use: ``A{i}``, ``0T{i}``, ``{i}T{N}`` (the links only),
    ``T`` (the whole chain, base . 0T_N . tool), ``dT1``, ``dT2``, ``dT``,
    ``deltaA{i}(1)``, ``deltaA{i}(2)`` (i from 1) and, for a robot file with a base or
    a tool, ``B``, ``E``, ``deltaB(k)``, ``deltaE(k)``; each as 16 term dictionaries
    (row-major).
    """

    def __init__(self, robot, order: int, subs: Optional[Dict[str, object]] = None):
        """
        Set up the model of ``robot``; ``subs`` ({name: number}) fixes symbols first.

        Lengths (a2), joint variables (theta1, d3) and errors (Dtheta1) can be given;
        numbers are SymEngine numbers or floats, in the units the text is to have.
        """
        if order not in (1, 2):
            raise ValueError(f'order must be 1 or 2, got {order!r}')
        self.robot = robot
        self.order = order
        self.simplify = 'fast'
        joint_symbols, error_symbols, nominal, lengths = robot_symbols(robot)
        self.joint_names = [s.name for s in joint_symbols]
        self.error_names = [s.name for row in error_symbols for s in row]
        self.length_values = {s.name: v for s, v in lengths.items()}
        values = {se.Symbol(name): se.sympify(v) for name, v in (subs or {}).items()}
        for i, s in enumerate(joint_symbols):
            if s in values and s.name.startswith('theta'):
                value = values.pop(s)
                values[se.Symbol(f'_c{i}')] = se.cos(value)
                values[se.Symbol(f'_s{i}')] = se.sin(value)
        members = raw_links(joint_symbols, nominal)
        deltas = [delta_transforms(m[2], m[3], m[4], errs)
                  for m, errs in zip(nominal, error_symbols)]
        self.frames = bool(getattr(robot, 'has_frames', False))
        if self.frames:
            # The base and the tool are two more members of the chain (SymPy builds them).
            from .model import frame_error_symbols, robot_frames
            base, tool, frame_lengths = robot_frames(robot)
            errors = frame_error_symbols()
            self.error_names += [s.name for s in errors]
            self.length_values.update({s.name: v for s, v in frame_lengths.items()})
            members = ([se.DenseMatrix(base.tolist())] + members
                       + [se.DenseMatrix(tool.tolist())])
            deltas = [frame_deltas(errors[:6])] + deltas + [frame_deltas(errors[6:])]
        self._members = [M.subs(values) if values else M for M in members]
        self._deltas = [tuple(M.subs(values).expand() if values else M for M in pair)
                        for pair in deltas]
        self._offset = 1 if self.frames else 0
        self._products: Dict[Tuple[int, int], object] = {}
        self._matrices: Dict[str, list] = {}
        self._dT = None

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def product(self, i: int, j: int):
        """Return members i+1 ... j of the chain multiplied out, SymEngine (i <= j)."""
        key = (i, j)
        if key not in self._products:
            if i == j:
                value = se.eye(4)
            elif j - i == 1:
                value = self._members[i]
            elif i == 0:
                value = (self.product(0, j - 1) * self._members[j - 1]).expand()
            else:
                value = (self._members[i] * self.product(i + 1, j)).expand()
            self._products[key] = value
        return self._products[key]

    def _sums(self):
        """dT(1) and dT(2) (Eqs. 15, 16 premultiplied by 0T_N), SymEngine."""
        if self._dT is None:
            self._dT = self._make_sums()
        return self._dT

    def _make_sums(self):
        return error_sums(self.order, self._block, self._deltas, lambda: se.zeros(4, 4))

    def _block(self, i: int, j: int):
        """iT_j, multiplied out: from the base for i = 0, else built from the left."""
        if i == 0 or j - i <= 1:
            return self.product(i, j)
        if (i, j) not in self._products:
            self._products[(i, j)] = (self._block(i, j - 1)
                                      * self._members[j - 1]).expand()
        return self._products[(i, j)]

    def _raw_matrix(self, name: str):
        o, n = self._offset, self.dof
        if name in ('dT1', 'dT2', 'dT'):
            dT1, dT2 = self._sums()
            if dT2 is None and name == 'dT2':
                raise ValueError('dT2 needs a second-order model (--order 2)')
            return {'dT1': dT1, 'dT2': dT2, 'dT': dT1 if dT2 is None else dT1 + dT2}[name]
        match = re.match(r'^delta(A(\d+)|B|E)\((\d)\)$', name)
        if match:
            member = {'B': 0, 'E': n + 1}.get(match.group(1))
            member = int(match.group(2)) - 1 + o if member is None else member
            return self._deltas[member][int(match.group(3)) - 1]
        if name in ('B', 'E'):
            return self._members[0 if name == 'B' else n + 1]
        if name.startswith('A'):
            return self._members[int(name[1:]) - 1 + o]
        if name == 'T':
            return self.product(0, len(self._members))
        i, j = (int(x) for x in name.split('T'))
        return self.product(i + o, j + o)

    def matrix(self, name: str) -> list:
        """Return the 16 term dictionaries (row-major) of a named matrix."""
        if name not in self._matrices:
            self._matrices[name] = combined_terms(list(self._raw_matrix(name)), self.dof)
        return self._matrices[name]

    def cells(self, name: str, printer: TermPrinter) -> List[List[str]]:
        """Return the named matrix as 4 x 4 printed entries."""
        terms = self.matrix(name)
        return [[printer.entry(terms[4 * r + c]) for c in range(4)] for r in range(4)]


#: Terms per member and per product term in the expanded dT: dT has about
#: TERMS_PER_PRODUCT_TERM * m * R terms at order 1 and that times (m + 1) at order 2, for
#: m members (links, base, tool) and R terms in the top rows of the expanded product of
#: the chain (before compound angles are combined). Measured on 4..12-joint chains
#: (alternating, generic and parallel twists): 1.2-2.2 at first order, 0.4-2.4 at
#: second, so the estimate is an upper bound, within 2x for twisted chains and up to 7x
#: for planar ones, whose compound angles combine most (and cost the most per term).
TERMS_PER_PRODUCT_TERM = 2.5
#: Printed characters per term of an N-joint robot's expanded text: about 15 + 8N.
CHARACTERS_PER_TERM = (15, 8)


def _product_terms(matrix) -> int:
    """Count the terms of the top three rows of an expanded SymEngine matrix."""
    return sum(len(se.Add.make_args(matrix[r, c])) for r in range(3) for c in range(4)
               if matrix[r, c] != 0)


def _shown_terms(model: TermModel, show: Sequence[str], chain_terms: int,
                 link_terms: int) -> float:
    """Estimate the terms of the expanded matrices ``show`` from the chain's terms."""
    members = len(model._members)
    first = TERMS_PER_PRODUCT_TERM * members * chain_terms
    second = first * members if model.order == 2 else 0.0
    per_item = {'A': link_terms, 'T0N': chain_terms, 'iTN': (members - 1) * chain_terms,
                'dT1': first, 'dT2': second, 'dT': first + second}
    return sum(per_item[item] for item in show)


def expanded_size(model: TermModel, show: Sequence[str], limit: float
                  ) -> Tuple[float, float, bool]:
    """
    Estimate the terms and characters of the expanded matrices ``show``, cheaply.

    From the terms R of the expanded product of the chain (Eq. 2) and the number of
    members (:data:`TERMS_PER_PRODUCT_TERM`), before any dT is formed. The product
    is formed member by member (and kept in ``model`` for the text); it stops once the
    part of the chain formed so far gives ten times ``limit``, since a longer chain's
    product has at least the terms of its start: a 40-joint chain is refused in a
    fraction of a second. Returns (terms, characters, complete), ``complete`` False
    when the estimate stopped early (the real size is larger still).
    """
    members = len(model._members)
    link_terms = sum(_product_terms(M) for M in model._members)
    for k in range(1, members + 1):
        terms = _shown_terms(model, show, _product_terms(model.product(0, k)), link_terms)
        if terms > 10 * limit:
            break
    base, per_joint = CHARACTERS_PER_TERM
    return terms, terms * (base + per_joint * model.dof), k == members


def _header(model: TermModel, form: str) -> str:
    return (f'{model.robot.name}: {model.dof} joints, order {model.order}, '
            f'simplify fast, form {form}')


def _selected(model: TermModel, show: Sequence[str]) -> List[Tuple[str, str]]:
    """Return (printed name, matrix name) of what ``show`` selects, in order."""
    n = model.dof
    out = []
    for item in show:
        if item == 'A':
            out += [(f'A{i}', f'A{i}') for i in range(1, n + 1)]
        elif item == 'iTN':
            out += [(f'{i}T{n}', f'{i}T{n}') for i in range(1, n)]
        elif item == 'T0N':
            out.append((f'0T{n}', 'T'))
        elif item in ('dT1', 'dT2', 'dT'):
            if item == 'dT2' and model.order == 1:
                raise ValueError('dT2 needs a second-order model (--order 2)')
            out.append(({'dT1': 'dT(1)', 'dT2': 'dT(2)', 'dT': 'dT'}[item], item))
        else:
            raise ValueError(f'cannot show {item!r}')
    return out


def _document(header: str, printer: TermPrinter, body: List[str]) -> str:
    lines = [f'# {header}']
    if printer.legend:
        pairs = sorted(printer.legend.items(), key=lambda kv: legend_key(kv[0]))
        lines += legend_lines(pairs, '# ')
    return '\n'.join(lines + body) + '\n'


def expanded_text(model: TermModel, selection: Selection) -> str:
    """Print the selected matrices expanded (the paper's form) as readable algebra."""
    printer = TermPrinter(model.joint_names, model.error_names, selection.short_trig)
    body: List[str] = []
    for label, name in _selected(model, selection.show):
        body += matrix_lines(label, model.cells(name, printer))
    header = _header(model, 'expanded').rsplit(', form', 1)[0]
    return _document(header, printer, body)


#: The nested form writes a partial product out entry by entry while it takes at most
#: this many characters (every one of the PUMA's does), else as the product of the
#: previous one and a link transform (Eqs. 2-3), so that it stays O(N^2) in size.
NESTED_LIMIT = 2500


def nested_blocks(model: TermModel, show: Sequence[str], printer: TermPrinter
                  ) -> List[Tuple[str, object]]:
    """
    Return the named matrices of the nested form for ``show``, in order.

    Each (name, cells) with 4 x 4 printed entries, or (name, [factor names]) for a
    partial product written as a product (0T_i = 0T_{i-1} A_i, iT_N = A_{i+1}
    (i+1)T_N) once it would exceed :data:`NESTED_LIMIT` characters.
    """
    n = model.dof
    wants_dT = any(item in show for item in ('dT1', 'dT2', 'dT'))
    blocks: List[Tuple[str, object]] = []
    if 'A' in show or wants_dT or 'T0N' in show or 'iTN' in show:
        blocks += [(f'A{i}', model.cells(f'A{i}', printer)) for i in range(1, n + 1)]
        if model.frames:
            blocks += [(name, model.cells(name, printer)) for name in ('B', 'E')]
    if wants_dT:
        orders = (1, 2) if model.order == 2 and ('dT2' in show or 'dT' in show) else (1,)
        names = [f'A{i}' for i in range(1, n + 1)] + (['B', 'E'] if model.frames else [])
        blocks += [(f'delta{name}({k})', model.cells(f'delta{name}({k})', printer))
                   for name in names for k in orders]

    def chain(names, factors):
        out, explicit = [], True
        for name, product in zip(names, factors):
            cells = model.cells(name, printer) if explicit else None
            if cells is not None and sum(len(c) for row in cells for c in row) <= NESTED_LIMIT:
                out.append((name, cells))
            else:
                explicit = False
                out.append((name, product))
        return out

    if wants_dT or 'T0N' in show:
        blocks += chain([f'0T{i}' for i in range(1, n + 1)],
                        [['A1']] + [[f'0T{i - 1}', f'A{i}'] for i in range(2, n + 1)])
    if wants_dT or 'iTN' in show:
        backwards = chain([f'{i}T{n}' for i in range(n - 1, 0, -1)],
                          [[f'A{n}']] + [[f'A{i + 1}', f'{i + 1}T{n}']
                                         for i in range(n - 2, 0, -1)])
        blocks += backwards[::-1]
    return blocks


def _members(model: TermModel) -> List[Tuple[list, str, list]]:
    """(left factors, differential's name, right factors) of each chain member."""
    n = model.dof
    links = [([f'0T{i}'], f'deltaA{i}', [f'{i}T{n}'] if i < n else [])
             for i in range(1, n + 1)]
    if not model.frames:
        return links
    return ([(['B'], 'deltaB', [f'0T{n}', 'E'])]
            + [(['B'] + left, name, right + ['E']) for left, name, right in links]
            + [(['B', f'0T{n}', 'E'], 'deltaE', [])])


def _cancel(factors: list) -> list:
    """Drop X inv(X) pairs: 1T6 E inv(E) inv(2T6) -> 1T6 inv(2T6)."""
    out: list = []
    for factor in factors:
        if out and isinstance(factor, tuple) and out[-1] == factor[1]:
            out.pop()
        else:
            out.append(factor)
    return out


def nested_sums(model: TermModel, show: Sequence[str]) -> List[Tuple[str, List[list]]]:
    """
    Return dT(1), dT(2), dT as sums of products of named matrices (Eqs. 15-16).

    Each is (name, terms) with every term a list of factors: a matrix name, or
    ``('inv', name)`` for its inverse; dT is ``[['dT(1)'], ['dT(2)']]``. With a base
    B and a tool E they are two more members of the chain (B 0T_N E).
    """
    members = _members(model)
    first = [left + [f'{name}(1)'] + right for left, name, right in members]
    second = [left + [f'{name}(2)'] + right for left, name, right in members]
    for k, (left, name, right) in enumerate(members):
        for _, other, other_right in members[k + 1:]:
            inverse = [('inv', f) for f in reversed(other_right)]
            second.append(_cancel(left + [f'{name}(1)'] + right + inverse
                                  + [f'{other}(1)'] + other_right))
    out = []
    if 'dT1' in show or 'dT' in show:
        out.append(('dT(1)', first))
    if model.order == 2 and ('dT2' in show or 'dT' in show):
        out.append(('dT(2)', second))
    if 'dT' in show:
        out.append(('dT', [['dT(1)']] + ([['dT(2)']] if model.order == 2 else [])))
    return out


def _product_text(term) -> str:
    return ' '.join(f'inv({f[1]})' if isinstance(f, tuple) else f for f in term)


def nested_text(model: TermModel, selection: Selection) -> str:
    """Print the nested form: named A_i, deltaA_i, 0T_i, iT_N and dT as sums of products."""
    printer = TermPrinter(model.joint_names, model.error_names, selection.short_trig)
    body: List[str] = []
    for name, value in nested_blocks(model, selection.show, printer):
        if value and isinstance(value[0], str):
            body += ['', f'{name} =', '  ' + _product_text(value)]
        else:
            body += matrix_lines(name, value)
    for name, terms in nested_sums(model, selection.show):
        body += ['', f'{name} =']
        body += [('  ' if k == 0 else '  + ') + _product_text(t) for k, t in enumerate(terms)]
    return _document(_header(model, 'nested'), printer, body)

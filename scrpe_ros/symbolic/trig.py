# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Compound angles on a polynomial representation: what SymPy's TR10i does, much faster.

The 'fast' level of :mod:`scrpe_ros.symbolic.model` forms its products in SymEngine as
polynomials in c_i = cos(theta_i), s_i = sin(theta_i); :func:`concise_entries` combines
their terms pairwise by the sum formulas into cos/sin of sums of joint angles and groups
them by error monomial, as the paper prints them.
"""

import operator
import re
from typing import Dict, List

import symengine as se


_SYMBOL = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')


class _Combiner:
    """
    Compound-angle terms with small integers for their factors (fast to hash).

    A term is {(trig factor ids, sorted), rest id}: coefficient; ``factors[id]`` is
    (kind, angle), ``rests[id]`` the other factors ((name, power), ...).
    """

    def __init__(self, n: int):
        self.n = n
        self.factor_ids: Dict[tuple, int] = {}
        self.factors: List[tuple] = []
        self.rest_ids: Dict[tuple, int] = {}
        self.rests: List[tuple] = []
        self.tokens: Dict[str, tuple] = {}
        self.candidates: Dict[tuple, list] = {}
        self.normal: Dict[tuple, tuple] = {}
        self.monomials: Dict[str, tuple] = {}
        self.angle_of: List[int] = []
        self.angle_ids: Dict[tuple, int] = {}

    def factor(self, kind: str, angle: tuple) -> int:
        key = (kind, angle)
        index = self.factor_ids.get(key)
        if index is None:
            index = self.factor_ids[key] = len(self.factors)
            self.factors.append(key)
            self.angle_of.append(self.angle_ids.setdefault(angle, len(self.angle_ids)))
        return index

    def rest(self, rest: tuple) -> int:
        index = self.rest_ids.get(rest)
        if index is None:
            index = self.rest_ids[rest] = len(self.rests)
            self.rests.append(rest)
        return index

    def _token(self, text: str) -> tuple:
        """Classify one factor of a printed monomial: trig, other symbol or number."""
        name, _, power = text.partition('^')
        if _SYMBOL.match(name) and (not power or power.isdigit()):
            power = int(power or 1)
            match = re.match(r'^_([cs])(\d+)$', name)
            if match and int(match.group(2)) < self.n:
                i = int(match.group(2))
                angle = tuple(1 if k == i else 0 for k in range(self.n))
                return 't', (self.factor(match.group(1), angle),) * power
            return 'r', (name, power)
        return 'n', se.sympify(text.replace('^', '**'))

    def terms(self, expr) -> Dict[tuple, object]:
        """Split an expanded SymEngine polynomial into terms."""
        out: Dict[tuple, object] = {}
        expanded = se.expand(expr)
        if expanded == 0:
            return out
        for monomial, k in expanded.as_coefficients_dict().items():
            text = str(monomial)
            if text == '1' and k == 0:
                # An Add's constant term is listed even when it is zero.
                continue
            parsed = self.monomials.get(text)
            if parsed is None:
                parsed = self.monomials[text] = self._monomial(monomial, text)
            factors, rest, number = parsed
            key = (factors, rest)
            coefficient = k if number is None else k * number
            previous = out.get(key)
            if previous is None:
                out[key] = coefficient
                continue
            total = previous + coefficient
            if total == 0:
                del out[key]
            else:
                out[key] = total
        return out

    def _monomial(self, monomial, text: str):
        """Return (trig factor ids, rest id, number factor or None) of a monomial."""
        if '(' in text and re.search(r'\([^)]*[* ]', text):
            pieces = [str(f).replace('**', '^') for f in (
                monomial.args if isinstance(monomial, se.Mul) else (monomial,))]
        else:
            pieces = text.replace('**', '^').split('*')
        factors: List[int] = []
        rest: List[tuple] = []
        number = None
        for piece in pieces:
            kind = self.tokens.get(piece)
            if kind is None:
                kind = self.tokens[piece] = self._token(piece)
            if kind[0] == 't':
                factors += kind[1]
            elif kind[0] == 'r':
                rest.append(kind[1])
            else:
                number = kind[1] if number is None else number * kind[1]
        return tuple(sorted(factors)), self.rest(tuple(sorted(rest))), number

    def _normal(self, kind: str, angle: tuple):
        """Return (factor id or None for 1, sign, vanishes) of cos/sin(angle)."""
        key = (kind, angle)
        found = self.normal.get(key)
        if found is None:
            first = next((x for x in angle if x), 0)
            if first == 0:
                found = (None, 1, kind == 's')
            elif first < 0:
                found = (self.factor(kind, tuple(-x for x in angle)),
                         -1 if kind == 's' else 1, False)
            else:
                found = (self.factor(kind, angle), 1, False)
            self.normal[key] = found
        return found

    def _candidates(self, factors: tuple) -> list:
        """Partners a term with these factors may combine with (cached per factors)."""
        found = self.candidates.get(factors)
        if found is not None:
            return found
        found = []
        count = len(factors)
        for p in range(count):
            for q in range(count):
                (kp, A), (kq, B) = self.factors[factors[p]], self.factors[factors[q]]
                if p == q or (kp == kq and p > q) or (kp, kq) == ('c', 's'):
                    continue
                others = [f for i, f in enumerate(factors) if i not in (p, q)]
                if kp == kq:
                    pair = [self.factor(_SWAP[kp], A), self.factor(_SWAP[kq], B)]
                else:
                    pair = [self.factor('c', A), self.factor('s', B)]
                partner = tuple(sorted(others + pair))
                if partner == factors:
                    continue
                found.append((partner, others, kp == kq, kp, A, B))
        self.candidates[factors] = found
        return found

    def combine(self, terms: Dict[tuple, object]) -> None:
        """
        Apply the sum formulas until no pair of terms combines (compound angles).

        c(A)c(B) k_c + s(A)s(B) k_s = k_c c(A+B) if k_s = -k_c, k_c c(A-B) if k_s = k_c;
        s(A)c(B) k_1 + c(A)s(B) k_2 = k_1 s(A+B) if k_2 = k_1, k_1 s(A-B) if k_2 = -k_1.
        """
        # A term combines only with one of the same other factors and the same angles
        # (c(A)c(B) with s(A)s(B), s(A)c(B) with c(A)s(B)): alone in its group, it does
        # not, unless with a term made here (which is queued and finds it).
        angle_of = self.angle_of
        groups: Dict[tuple, int] = {}
        signatures = {}
        for key in terms:
            signature = (key[1], tuple(sorted(angle_of[f] for f in key[0])))
            signatures[key] = signature
            groups[signature] = groups.get(signature, 0) + 1
        queue = [key for key in terms if groups[signatures[key]] > 1]
        while queue:
            key = queue.pop()
            k = terms.get(key)
            if k is None:
                continue
            factors, rest = key
            for partner, others, same, kp, A, B in self._candidates(factors):
                other = terms.get((partner, rest))
                if other is None:
                    continue
                if same:
                    base, partner_k = (k, other) if kp == 'c' else (other, k)
                    sign = 1 if partner_k == -base else -1 if partner_k == base else 0
                    coefficient = base
                else:
                    sign = 1 if other == k else -1 if other == -k else 0
                    coefficient = k
                if sign == 0:
                    continue
                new = self._normal('c' if same else 's', _plus(A, B, sign))
                del terms[key]
                del terms[(partner, rest)]
                index, sign, vanishes = new
                if not vanishes:
                    factors_new = tuple(sorted(others + ([index] if index is not None
                                                         else [])))
                    new_key = (factors_new, rest)
                    total = terms.get(new_key, 0) + sign * coefficient
                    if total == 0:
                        terms.pop(new_key, None)
                    else:
                        terms[new_key] = total
                        queue.append(new_key)
                break

    def export(self, terms: Dict[tuple, object]) -> Dict[tuple, object]:
        """Return the terms as {((kind, angle), ...), ((name, power), ...)): k}."""
        return {(tuple(sorted(self.factors[f] for f in factors)), self.rests[rest]): k
                for (factors, rest), k in terms.items()}


def add_term(terms, factors, rest, coefficient):
    """terms[factors, rest] += coefficient, normalising cos/sin of 0 and of -angle."""
    normal = []
    for kind, angle in factors:
        first = 0
        for x in angle:
            if x:
                first = x
                break
        if first == 0:
            if kind == 's':
                return
            continue
        if first < 0:
            angle = tuple(-x for x in angle)
            if kind == 's':
                coefficient = -coefficient
        normal.append((kind, angle))
    key = (tuple(sorted(normal)), rest)
    total = terms.get(key, 0) + coefficient
    if total == 0:
        terms.pop(key, None)
        return None
    terms[key] = total
    return key


_SWAP = {'c': 's', 's': 'c'}


def _plus(A, B, sign):
    return tuple(map(operator.add if sign > 0 else operator.sub, A, B))


def combined_terms(exprs, n: int) -> List[Dict[tuple, object]]:
    """
    Turn SymEngine polynomials in c_i, s_i (i < n) into compound-angle terms.

    Each expression becomes {(trig factors, other factors): coefficient}: trig factors
    ('c' or 's', angle) with the angle an integer vector over the n joint variables
    (cos(theta1 + theta2) is ('c', (1, 1, 0, ...))), other factors (name, power),
    coefficients SymEngine numbers; expanded, then combined pairwise by the sum
    formulas (what SymPy's TR10i does, on this representation).
    """
    combiner = _Combiner(n)
    out = []
    for expr in exprs:
        terms = combiner.terms(expr)
        combiner.combine(terms)
        out.append(combiner.export(terms))
    return out


def concise_entries(exprs, joint_symbols, errors, symbols) -> list:
    """
    Turn SymEngine polynomials in c_i, s_i into SymPy compound-angle form (fast).

    :func:`combined_terms`, grouped by error monomial as the paper prints it.
    """
    import sympy as sp
    named = {s.name: s for s in list(symbols) + list(errors)}
    error_names = {s.name for s in errors}
    # SymPy objects made once: trig factors, numbers, symbol powers.
    factor_cache: Dict[tuple, sp.Expr] = {}
    number_cache: Dict[object, sp.Expr] = {}
    power_cache: Dict[tuple, sp.Expr] = {}

    def trig_factor(factor):
        value = factor_cache.get(factor)
        if value is None:
            kind, angle = factor
            argument = sp.Add(*[c * joint_symbols[i] for i, c in enumerate(angle) if c])
            value = sp.cos(argument) if kind == 'c' else sp.sin(argument)
            factor_cache[factor] = value
        return value

    def number(k):
        value = number_cache.get(k)
        if value is None:
            value = number_cache[k] = sp.sympify(k)
        return value

    def power(name, exponent):
        value = power_cache.get((name, exponent))
        if value is None:
            symbol = named.get(name) or sp.Symbol(name)
            value = power_cache[(name, exponent)] = symbol ** exponent
        return value

    out = []
    for terms in combined_terms(exprs, len(joint_symbols)):
        groups: Dict[tuple, list] = {}
        for (factors, rest), k in terms.items():
            factor_list = [number(k)] + [trig_factor(f) for f in factors]
            monomial = []
            for name, exponent in rest:
                (monomial if name in error_names else factor_list).append(
                    power(name, exponent))
            groups.setdefault(tuple(monomial), []).append(sp.Mul(*factor_list))
        out.append(sp.Add(*[sp.Mul(sp.Add(*parts), *monomial)
                            for monomial, parts in groups.items()]))
    return out

"""
Compound angles on a polynomial representation: what SymPy's TR10i does, much faster.

The 'fast' level of :mod:`scrpe_ros.symbolic.model` forms its products in SymEngine as
polynomials in c_i = cos(theta_i), s_i = sin(theta_i); :func:`concise_entries` combines
their terms pairwise by the sum formulas into cos/sin of sums of joint angles and groups
them by error monomial, as the paper prints them.
"""

from typing import Dict, List, Tuple

import symengine as se


def _factor_kind(f, trig: Dict[str, Tuple[str, int]], n: int):
    """Classify one factor of a term: ('number', f), ('trig', [...]) or ('rest', x)."""
    if not f.free_symbols:
        return 'number', f
    base, power = f.args if isinstance(f, se.Pow) else (f, se.Integer(1))
    name = str(base)
    if name in trig:
        kind, index = trig[name]
        angle = tuple(1 if k == index else 0 for k in range(n))
        return 'trig', [(kind, angle)] * int(power)
    return 'rest', (name, int(power))


def _trig_terms(expr, trig: Dict[str, Tuple[str, int]], n: int,
                kinds: Dict[object, tuple]) -> Dict[tuple, object]:
    """
    Split an expanded SymEngine polynomial into {(trig, other factors): coeff}.

    Trig factors are (kind, angle) with kind 'c' or 's' and the angle an integer
    vector over the joint variables; other factors are (name, power) pairs.
    ``kinds`` caches the classification of factors across calls.
    """
    terms: Dict[tuple, object] = {}
    for term in (expr.args if isinstance(expr, se.Add) else (expr,)):
        coefficient = se.Integer(1)
        factors: List[Tuple[str, tuple]] = []
        rest: List[Tuple[str, int]] = []
        for f in (term.args if isinstance(term, se.Mul) else (term,)):
            kind = kinds.get(f)
            if kind is None:
                kind = kinds[f] = _factor_kind(f, trig, n)
            if kind[0] == 'number':
                coefficient = coefficient * f
            elif kind[0] == 'trig':
                factors += kind[1]
            else:
                rest.append(kind[1])
        # Single-angle factors are normal already (cos/sin of +theta_i).
        key = (tuple(sorted(factors)), tuple(sorted(rest)))
        total = terms.get(key, 0) + coefficient
        if total == 0:
            terms.pop(key, None)
        else:
            terms[key] = total
    return terms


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


def _candidates(factors) -> list:
    """
    List the partners a term with these trig factors may combine with.

    Each (partner factors, remaining factors, kinds equal, kind, A, B); the same trig
    factors recur with many other factors, so callers cache this.
    """
    out = []
    count = len(factors)
    for p in range(count):
        for q in range(count):
            (kp, A), (kq, B) = factors[p], factors[q]
            if p == q or (kp == kq and p > q) or (kp, kq) == ('c', 's'):
                continue
            others = [f for i, f in enumerate(factors) if i not in (p, q)]
            if kp == kq:
                partner = tuple(sorted(others + [(_SWAP[kp], A), (_SWAP[kq], B)]))
            else:
                partner = tuple(sorted(others + [('c', A), ('s', B)]))
            if partner != factors:
                out.append((partner, others, kp == kq, kp, A, B))
    return out


def _partner(terms, factors, rest, k, cache):
    """
    Find a term that combines with (factors, rest, k), and the combined factor.

    c(A)c(B) k_c + s(A)s(B) k_s = k_c c(A+B) if k_s = -k_c, k_c c(A-B) if k_s = k_c;
    s(A)c(B) k_1 + c(A)s(B) k_2 = k_1 s(A+B) if k_2 = k_1, k_1 s(A-B) if k_2 = -k_1.
    Returns (partner key, remaining factors, new factor, coefficient) or None.
    """
    candidates = cache.get(factors)
    if candidates is None:
        candidates = cache[factors] = _candidates(factors)
    for partner, others, same, kp, A, B in candidates:
        other = terms.get((partner, rest))
        if other is None:
            continue
        if same:
            base, partner_k = (k, other) if kp == 'c' else (other, k)
            if partner_k == -base:
                return partner, others, ('c', _plus(A, B, 1)), base
            if partner_k == base:
                return partner, others, ('c', _plus(A, B, -1)), base
        else:
            if other == k:
                return partner, others, ('s', _plus(A, B, 1)), k
            if other == -k:
                return partner, others, ('s', _plus(A, B, -1)), k
    return None


def _plus(A, B, sign):
    return tuple(x + sign * y for x, y in zip(A, B))


def _combine(terms, cache) -> None:
    """Apply the sum formulas until no pair of terms combines (compound angles)."""
    queue = list(terms)
    while queue:
        key = queue.pop()
        k = terms.get(key)
        if k is None:
            continue
        factors, rest = key
        found = _partner(terms, factors, rest, k, cache)
        if found is None:
            continue
        partner, others, factor, coefficient = found
        del terms[key]
        del terms[(partner, rest)]
        new = add_term(terms, tuple(others + [factor]), rest, coefficient)
        if new is not None:
            queue.append(new)


def combined_terms(exprs, n: int) -> List[Dict[tuple, object]]:
    """
    Turn SymEngine polynomials in c_i, s_i (i < n) into compound-angle terms.

    Each expression becomes {(trig factors, other factors): coefficient}: trig factors
    ('c' or 's', angle) with the angle an integer vector over the n joint variables
    (cos(theta1 + theta2) is ('c', (1, 1, 0, ...))), other factors (name, power),
    coefficients SymEngine numbers; expanded, then combined pairwise by the sum
    formulas (what SymPy's TR10i does, on this representation).
    """
    trig = {}
    for i in range(n):
        trig[f'_c{i}'] = ('c', i)
        trig[f'_s{i}'] = ('s', i)
    kinds: Dict[object, tuple] = {}
    cache: Dict[tuple, list] = {}
    out = []
    for expr in exprs:
        terms = _trig_terms(se.expand(expr), trig, n, kinds)
        _combine(terms, cache)
        out.append(terms)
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

"""Flat-output pieces p0, pT: the trajectories whose states start and end a transfer.

A source is anything with ``derivatives(t, order) -> array (order+1, len(t))``
holding q(t), q'(t), ..., q^(order)(t) at the times t (the one method a new
kind of source needs, like python-control's ``eval_deriv``). Built in:

- :class:`Constant` -- a steady state, rest at that cart position (Remark 4.3);
- :class:`ExponentialPolynomial` -- sum a t^n e^(lambda t), exact derivatives
  (Problem 1 uses 1 + 10 t^2 e^(-2t)); sin, cos, sinh, cosh are rewritten as
  exponentials with complex lambda.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import numpy as np
import sympy as sp

from flatbeam.common.errors import PlanError
from flatbeam.symbolic.expressions import check_analytic, parse_expression

t_sym = sp.Symbol("t", real=True)


@runtime_checkable
class FlatOutputSource(Protocol):
    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        """q^(k)(t) for k = 0..order, shape (order+1, len(t))."""


class Constant:
    """q(t) = value: rest at cart position ``value``."""

    def __init__(self, value: float):
        self.value = float(value)

    def derivatives(self, t, order):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((order + 1, t.size))
        out[0] = self.value
        return out

    def __repr__(self):
        return f"{self.value:g}"


class ExponentialPolynomial:
    """q(t) = Re sum_i a_i t^n_i exp(lambda_i t)."""

    def __init__(self, terms: list[tuple[complex, int, complex]], text: str = ""):
        self.terms = [(complex(a), int(n), complex(lam)) for a, n, lam in terms]
        self.text = text

    @classmethod
    def parse(cls, expr: Any, field: str) -> "ExponentialPolynomial":
        if isinstance(expr, str):  # the safe expression language: an ast walk, never eval/sympify
            e = parse_expression(expr, t_sym, field, PlanError)
        elif isinstance(expr, sp.Basic):
            e = check_analytic(expr, field, PlanError, domain="in t")
        else:
            raise PlanError(f"{field} = {expr!r}: must be a number, a string in t or a sympy expression")
        e = e.xreplace({s: t_sym for s in e.free_symbols if s.name == "t"})
        others = e.free_symbols - {t_sym}
        if others:
            raise PlanError(f"{field} = {expr!r}: may depend on t only, found {', '.join(sorted(map(str, others)))}")
        size = _expanded_terms(e)
        if size > MAX_EXPANDED_TERMS:
            raise PlanError(f"{field} = {_short(expr)}: expands to about {size:.3g} terms a*t^n*exp(lambda*t) "
                            f"(t^n counting n + 1); at most {MAX_EXPANDED_TERMS} are allowed")
        e = sp.expand(sp.powsimp(sp.expand(e.rewrite(sp.exp)), combine="exp"))
        terms = []
        for term in sp.Add.make_args(e):
            coeff, rest = term.as_independent(t_sym, as_Add=False)
            n, lam = 0, sp.Integer(0)
            for factor in sp.Mul.make_args(rest):
                base, power = factor.as_base_exp()
                if base == t_sym and power.is_Integer and power >= 0:
                    n += int(power)
                elif isinstance(factor, sp.exp) or (base == sp.E):
                    arg = sp.expand(factor.args[0] if isinstance(factor, sp.exp) else power)
                    offset, slope = arg.as_independent(t_sym, as_Add=True)
                    lam_i = sp.simplify(slope / t_sym)
                    if lam_i.has(t_sym):
                        raise PlanError(f"{field} = {expr!r}: exponent {arg} is not linear in t; allowed: "
                                        "sums of a*t^n*exp(lambda*t)")
                    lam += lam_i
                    coeff *= sp.exp(offset)
                elif factor != 1:
                    raise PlanError(f"{field} = {expr!r}: term {term} is not of the form a*t^n*exp(lambda*t)")
            try:
                terms.append((complex(coeff), n, complex(lam)))
            except TypeError as exc:
                raise PlanError(f"{field} = {expr!r}: coefficient {coeff} is not a number") from exc
        if not all(math.isfinite(abs(a)) and math.isfinite(abs(l)) for a, _, l in terms):
            raise PlanError(f"{field} = {expr!r}: coefficients must be finite")
        return cls(terms, str(expr))

    def derivatives(self, t, order):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((order + 1, t.size), dtype=complex)
        for a, n, lam in self.terms:
            e = a * np.exp(lam * t)
            powers = [t ** (n - i) for i in range(n + 1)]  # t^(n-i)
            for k in range(order + 1):
                # d^k [t^n e^(lam t)] = e^(lam t) sum_i C(k,i) n!/(n-i)! t^(n-i) lam^(k-i)
                acc = np.zeros(t.size, dtype=complex)
                for i in range(min(k, n) + 1):
                    acc += math.comb(k, i) * math.perm(n, i) * powers[i] * lam ** (k - i)
                out[k] += e * acc
        return out.real

    def __repr__(self):
        return self.text or " + ".join(f"{a}*t^{n}*exp({lam}*t)" for a, n, lam in self.terms)


MAX_EXPANDED_TERMS = 2000  # terms a*t^n*exp(lambda*t) a flat output may expand to, t^n counting n + 1


def _short(expr) -> str:
    text = str(expr)
    return repr(text if len(text) <= 80 else text[:60] + f"... ({len(text)} characters)")


def _expanded_terms(e: sp.Expr) -> float:
    """An upper bound, before expanding, on the work of the expanded exponential form: its terms,
    a term a*t^n*exp(lambda*t) counting n + 1 (its derivatives take n + 1 products per order), so
    (1+t)**300 (301 terms of degree up to 300, a minute's work) is refused as 45451."""
    terms, degree = _terms_degree(e)
    return terms * (degree + 1) if math.isfinite(terms) else math.inf


def _terms_degree(e: sp.Expr) -> tuple[float, int]:
    """(upper bound on the terms, upper bound on the degree in t) of e expanded."""
    if e.is_Add:
        parts = [_terms_degree(a) for a in e.args]
        return sum(p[0] for p in parts), max(p[1] for p in parts)
    if e.is_Mul:
        parts = [_terms_degree(a) for a in e.args]
        return math.prod(p[0] for p in parts), sum(p[1] for p in parts)
    if e.is_Pow:
        base, n = e.args
        if n.is_Integer and n >= 0:
            k, d = _terms_degree(base)
            terms = float(math.comb(int(k) + int(n) - 1, int(n))) if k < 1e6 else math.inf
            return terms, d * int(n)
        return 1.0, 0
    if e == t_sym:
        return 1.0, 1
    if isinstance(e, (sp.sin, sp.cos, sp.sinh, sp.cosh)):
        return 2.0, 0
    return 1.0, 0


def as_source(value: Any, field: str) -> FlatOutputSource:
    """A number -> Constant, a string or sympy expression in t -> ExponentialPolynomial, a source as is."""
    if isinstance(value, bool):
        raise PlanError(f"{field} = {value!r}: must be a number, an expression in t or a source object")
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise PlanError(f"{field} = {value!r}: must be finite")
        return Constant(value)
    if isinstance(value, (str, sp.Basic)):
        src = ExponentialPolynomial.parse(value, field)
        if all(n == 0 and lam == 0 for _, n, lam in src.terms):
            return Constant(sum(a.real for a, _, _ in src.terms))
        return src
    if isinstance(value, FlatOutputSource):
        return value
    raise PlanError(f"{field} = {value!r}: must be a number, an expression in t, or an object with "
                    "derivatives(t, order)")

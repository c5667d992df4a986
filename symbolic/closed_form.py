"""Exact generating functions when EI = c (1 + beta x)^p and rho is a polynomial.

With xi = 1 + beta x (or xi = x when EI is constant), 1/EI is the monomial
xi^(-p)/c, so the four nested integrals of the paper (eqs. g1sol, gksol,
h1sol) map sums of xi^a log^j xi with rational coefficients to sums of the same
kind: every g_k, h_k is such a sum, exactly, for every k. ``LogPoly`` is that
algebra. Plain ``sympy.integrate`` on the nested integrals stalls near k = 10;
this takes milliseconds per k.

Values at x = L cancel catastrophically (by ~1e29 at k = 20), so they are
formed as exact rationals times powers of log(xi_L), and only the final
combination is done in mpmath, at a precision raised until two precisions
agree.

The rationals are gmpy2.mpq when gmpy2 is installed (the ``fast`` extra), else
fractions.Fraction: the same exact values either way (``Rational`` below).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import sympy as sp

from flatbeam.common.errors import NumericalError

from .beam import Beam, x

try:  # the same exact rationals as Fraction, in C (GMP): bit-identical results, several times faster
    from gmpy2 import mpq as Rational
except ImportError:  # pragma: no cover - gmpy2 is an optional extra
    Rational = Fraction

Key = tuple[Fraction, int]  # (power a of xi, power j of log xi)


class LogPoly:
    """A finite sum  sum coef * xi^a * log(xi)^j  with rational coef and a, integer j >= 0."""

    __slots__ = ("terms",)

    def __init__(self, terms: dict[Key, Fraction] | None = None):
        self.terms = {k: v for k, v in (terms or {}).items() if v != 0}

    @classmethod
    def polynomial(cls, coeffs: dict[int, Fraction]) -> LogPoly:
        return cls({(Rational(a), 0): Rational(c) for a, c in coeffs.items()})

    def __add__(self, other: LogPoly) -> LogPoly:
        out = dict(self.terms)
        for k, v in other.terms.items():
            out[k] = out.get(k, 0) + v
        return LogPoly(out)

    @classmethod
    def _of(cls, terms: dict) -> LogPoly:
        """A LogPoly of terms known to be nonzero (no filtering pass)."""
        out = cls.__new__(cls)
        out.terms = terms
        return out

    def scale(self, c: Fraction) -> LogPoly:
        if not c:
            return LogPoly()
        return LogPoly._of({k: v * c for k, v in self.terms.items()})

    def shift(self, q: Fraction) -> LogPoly:
        """Multiply by xi^q."""
        return LogPoly._of({(a + q, j): v for (a, j), v in self.terms.items()})

    def shift_scale(self, q: Fraction, c: Fraction) -> LogPoly:
        """Multiply by c xi^q (c != 0): shift(q).scale(c) in one pass."""
        return LogPoly._of({(a + q, j): v * c for (a, j), v in self.terms.items()})

    def mul_poly(self, poly: LogPoly) -> LogPoly:
        out: dict[Key, Fraction] = {}
        for (a, j), v in self.terms.items():
            for (b, i), w in poly.terms.items():
                key = (a + b, i + j)
                out[key] = out.get(key, 0) + v * w
        return LogPoly(out)

    def derivative(self, factor: Fraction | None = None) -> LogPoly:
        """d/dxi (times ``factor``, if given: the same exact values as derivative().scale(factor))."""
        out: dict[Key, Fraction] = {}
        get = out.get
        for (a, j), v in self.terms.items():
            if factor is not None:
                v = v * factor
            a1 = a - 1
            if a != 0:
                key = (a1, j)
                out[key] = get(key, 0) + v * a
            if j > 0:
                key = (a1, j - 1)
                out[key] = get(key, 0) + v * j
        return LogPoly(out)

    def integral(self, xi0: int, factor: Fraction | None = None) -> LogPoly:
        """The integral from xi0 (1, or 0 for polynomials) to xi (times ``factor``, if given: the same
        exact values as integral(xi0).scale(factor)). The antiderivative of v xi^a log^j xi is
        v xi^(a+1) sum_i (-1)^i j!/(j-i)! log^(j-i) xi / (a+1)^(i+1) (a != -1), v log^(j+1) xi / (j+1)
        (a = -1): see _antiderivative, which this unrolls."""
        out: dict[Key, Fraction] = {}
        get = out.get
        constant = Rational(0)
        zero = Rational(0)
        for (a, j), v in self.terms.items():
            if factor is not None:
                v = v * factor
            if xi0 == 0 and (j or a < 0):
                raise ValueError("integral from xi = 0 of a term with a log or a negative power")
            if a == -1:
                key = (zero, j + 1)
                out[key] = get(key, 0) + v / (j + 1)
                continue
            a1 = a + 1
            w = v / a1
            for i in range(j + 1):
                key = (a1, j - i)
                out[key] = get(key, 0) + w
                if i < j:
                    w = -w * (j - i) / a1
            if xi0 != 0:  # the value at xi = 1, where only the log-free term (the last w) survives
                constant += w
        if constant:
            key = (zero, 0)
            out[key] = get(key, 0) - constant
        return LogPoly(out)

    def value_at_xi0(self, xi0: int) -> Fraction:
        """Exact value at the lower limit xi0 (log xi0 = 0, or xi0 = 0 for polynomials)."""
        if xi0 == 1:
            return sum((v for (a, j), v in self.terms.items() if j == 0), Rational(0))
        if any(j or a < 0 or a.denominator != 1 for (a, j) in self.terms):
            raise ValueError("value at xi = 0 of a sum with logs or negative powers")
        return self.terms.get((Rational(0), 0), Rational(0))

    def is_zero(self) -> bool:
        return not self.terms

    def grouped(self) -> dict[tuple[Fraction, int], dict[int, Fraction]]:
        """Terms grouped by (fractional part of a, j): integer parts summed exactly at evaluation."""
        groups: dict[tuple[Fraction, int], dict[int, Fraction]] = {}
        for (a, j), v in self.terms.items():
            whole = math.floor(a)
            groups.setdefault((a - whole, j), {})[whole] = v
        return groups

    def exact_parts(self, xi: Fraction) -> list[tuple[Fraction, int, Fraction]]:
        """The value at xi as sum R * xi^frac * log(xi)^j: (frac, j, exact rational R) triples."""
        cache: dict[int, Fraction] = {}  # xi^n, shared by the groups (exact either way)

        def power(n: int) -> Fraction:
            if n not in cache:
                cache[n] = xi**n
            return cache[n]

        return [(frac, j, sum((v * power(n) for n, v in powers.items()), Rational(0)))
                for (frac, j), powers in self.grouped().items()]

    def evaluate(self, xi: Fraction, dps: int, parts=None) -> mpmath.mpf:
        """Value at xi (exact rational) at dps decimal digits of working precision."""
        parts = self.exact_parts(xi) if parts is None else parts
        with mpmath.workdps(dps):
            xi_mp = mpmath.mpf(xi.numerator) / xi.denominator
            log_xi = mpmath.log(xi_mp)
            total = mpmath.mpf(0)
            for frac, j, exact in parts:
                term = mpmath.mpf(exact.numerator) / exact.denominator
                if frac:
                    term *= mpmath.power(xi_mp, mpmath.mpf(frac.numerator) / frac.denominator)
                if j:
                    term *= log_xi**j
                total += term
            return +total

    def evaluate_adaptive(self, xi: Fraction, digits: int) -> mpmath.mpf:
        """Value at xi correct to ``digits`` significant digits: exact when rational, else the
        precision is raised until two working precisions agree to that many digits."""
        exact = self.exact_value(xi)
        if exact is not None:
            with mpmath.workdps(digits + 5):
                return mpmath.mpf(exact.numerator) / exact.denominator
        parts = self.exact_parts(xi)
        dps = digits + 20
        while True:
            low = self.evaluate(xi, dps, parts)
            high = self.evaluate(xi, dps + digits + 20, parts)
            with mpmath.workdps(dps + digits + 20):
                if low == high or abs(low - high) <= abs(high) * mpmath.mpf(10) ** (-digits - 1):
                    return high
            if dps > 100000:
                raise NumericalError("closed-form evaluation did not settle")
            dps *= 2

    def exact_value(self, xi: Fraction) -> Fraction | None:
        """The value as an exact rational when there are no logs and no fractional powers."""
        if self.has_log() or any(a.denominator != 1 for a, _ in self.terms):
            return None
        return sum((v * xi ** int(a) for (a, _), v in self.terms.items()), Rational(0))

    def has_log(self) -> bool:
        return any(j for _, j in self.terms)

    def to_sympy(self, xi: sp.Expr) -> sp.Expr:
        return sp.Add(*[sp.Rational(v.numerator, v.denominator)
                        * xi ** sp.Rational(a.numerator, a.denominator) * sp.log(xi) ** j
                        for (a, j), v in sorted(self.terms.items(), key=lambda kv: (kv[0][1], kv[0][0]))])


def _antiderivative(a: Fraction, j: int) -> dict[Key, Fraction]:
    """An antiderivative of xi^a log^j xi (repeated integration by parts); do not modify it."""
    return _antiderivative_of_type(type(a), a, j)


@functools.lru_cache(maxsize=4096)
def _antiderivative_of_type(kind: type, a: Fraction, j: int) -> dict[Key, Fraction]:
    """_antiderivative, cached per rational type, so that a Fraction run never sees mpq values."""
    if a == -1:
        return {(Rational(0), j + 1): Rational(1, j + 1)}
    a1 = a + 1
    out = {}
    coef = Rational(1) / a1
    for i in range(j + 1):  # xi^(a+1) * sum_i (-1)^i j!/(j-i)! log^(j-i) / (a+1)^(i+1)
        out[(a1, j - i)] = coef
        coef = -coef * (j - i) / a1
    return out


@dataclass(frozen=True)
class MonomialEI:
    """EI(x) = c * xi^p with xi = xi0 + b x; xi0 = 1 (b = beta) or xi0 = 0, b = 1, p = 0 (constant EI)."""

    c: Fraction
    p: Fraction
    xi0: int
    b: Fraction

    def xi_of_x(self, value: Fraction) -> Fraction:
        return self.xi0 + self.b * Rational(value)

    def xi_symbol_expr(self) -> sp.Expr:
        return self.xi0 + sp.Rational(self.b.numerator, self.b.denominator) * x


def _fraction(value: sp.Expr) -> Fraction:
    value = sp.Rational(value)
    return Rational(int(value.p), int(value.q))


def monomial_form(beam: Beam) -> MonomialEI | None:
    """Detect EI = c (1 + beta x)^p with rational c, beta, p (constant EI included), polynomial rho,
    on a beam of one segment without attachments (segmented beams: :func:`segment_forms`)."""
    if beam.is_segmented:
        return None
    return monomial_form_of(beam.rho.expr, beam.EI.expr)


def monomial_form_of(rho: sp.Expr | None, EI_expr: sp.Expr | None) -> MonomialEI | None:
    """:func:`monomial_form` of the expressions rho(x), EI(x) (None: a callable profile)."""
    if rho is None or EI_expr is None or not rho.is_polynomial(x):
        return None
    if not all(c.is_Rational for c in sp.Poly(rho, x).all_coeffs()):
        return None
    EI = sp.expand(EI_expr)
    if EI.is_Rational:
        return MonomialEI(c=_fraction(EI), p=Rational(0), xi0=0, b=Rational(1))
    if EI.is_polynomial(x):
        poly = sp.Poly(EI, x)
        if not all(c.is_Rational for c in poly.all_coeffs()):
            return None
        d = poly.degree()
        c0 = poly.eval(0)
        beta = poly.diff(x).eval(0) / (d * c0)
        if sp.expand(c0 * (1 + beta * x) ** d - EI) == 0:
            return MonomialEI(c=_fraction(c0), p=Rational(d), xi0=1, b=_fraction(beta))
        return None
    # c * (b0 + b1 x)^p with rational p and rational c * b0^p
    coeff, rest = sp.factor(EI_expr).as_coeff_Mul()
    if not (rest.is_Pow and rest.exp.is_Rational and coeff.is_Rational):
        return None
    base = sp.Poly(rest.base, x) if rest.base.is_polynomial(x) else None
    if base is None or base.degree() != 1 or not all(c.is_Rational for c in base.all_coeffs()):
        return None
    b1, b0 = base.all_coeffs()
    scale = sp.nsimplify(b0 ** rest.exp)
    if b0 <= 0 or not scale.is_Rational:
        return None
    return MonomialEI(c=_fraction(coeff * scale), p=_fraction(rest.exp), xi0=1, b=_fraction(b1 / b0))


@dataclass
class ClosedForms:
    """Exact g_k, h_k (k = 0..N) as LogPolys in xi, with the substitution they are written in."""

    form: MonomialEI
    g: list[LogPoly]
    h: list[LogPoly]
    rho_xi: LogPoly
    m: Fraction
    J: Fraction

    @property
    def N(self) -> int:
        return len(self.g) - 1

    def _d_dx(self, f: LogPoly) -> LogPoly:
        return f.derivative(self.form.b)

    def _times_EI(self, f: LogPoly) -> LogPoly:
        return f.shift_scale(self.form.p, self.form.c)

    def residuals(self) -> list[tuple[bool, bool]]:
        """For each k >= 1, whether g_k and h_k satisfy their ODE and four initial conditions exactly.

        Checked by differentiating (the construction integrates), in exact arithmetic."""
        xi0 = self.form.xi0
        out = []
        for k in range(1, self.N + 1):
            row = []
            for fam, name in ((self.g, "g"), (self.h, "h")):
                f = fam[k]
                f1 = self._d_dx(f)
                moment = self._times_EI(self._d_dx(f1))
                shear = self._d_dx(moment)
                ode = self._d_dx(shear) + fam[k - 1].mul_poly(self.rho_xi)
                want = [0, 0, 0, 0]
                if k == 1 and name == "g":
                    want[3] = -self.m
                if k == 1 and name == "h":
                    want[2] = self.J
                got = [f.value_at_xi0(xi0), f1.value_at_xi0(xi0),
                       moment.value_at_xi0(xi0), shear.value_at_xi0(xi0)]
                row.append(ode.is_zero() and got == want)
            out.append(tuple(row))
        return out

    def derivative_x(self, f: LogPoly) -> LogPoly:
        return self._d_dx(f)

    def sympy_expr(self, f: LogPoly, in_xi: bool = False) -> sp.Expr:
        xi = sp.Symbol("xi", positive=True) if in_xi else self.form.xi_symbol_expr()
        return f.to_sympy(xi)


def closed_forms(beam: Beam, N: int) -> ClosedForms | None:
    """All g_k, h_k for k <= N exactly, or None when EI is not c(1+beta x)^p or rho not polynomial."""
    form = monomial_form(beam)
    if form is None:
        return None
    # rho as a polynomial in xi: x = (xi - xi0) / b
    xi = sp.Symbol("xi")
    x_of_xi = (xi - form.xi0) / sp.Rational(form.b.numerator, form.b.denominator)
    rho_in_xi = sp.Poly(sp.expand(beam.rho.expr.subs(x, x_of_xi)), xi)
    rho_xi = LogPoly.polynomial({m[0]: _fraction(c) for m, c in zip(rho_in_xi.monoms(), rho_in_xi.coeffs())})
    inv_b = 1 / form.b
    inv_c = 1 / form.c
    m, J = _fraction(beam.m), _fraction(beam.J)

    def integrate(f: LogPoly, factor: Fraction = Rational(1)) -> LogPoly:  # integral in x from 0: dx = dxi / b
        return f.integral(form.xi0, inv_b * factor)

    def over_EI(f: LogPoly) -> LogPoly:
        return f.shift_scale(-form.p, inv_c)

    def four_fold(source: LogPoly) -> LogPoly:
        """-int int (1/EI) int int source, every integral from x = 0 (the sign folded into the last)."""
        return integrate(integrate(over_EI(integrate(integrate(source)))), Rational(-1))

    one = LogPoly.polynomial({0: Rational(1)})
    x_poly = LogPoly.polynomial({1: inv_b, 0: -form.xi0 * inv_b})  # x in terms of xi
    g = [one]
    h = [x_poly]
    # g_1 adds  -m int int x / EI  (eq. g1sol); h_1 adds  J int int 1/EI  (eq. h1sol)
    g1_tip = integrate(integrate(over_EI(x_poly))).scale(-m)
    h1_tip = integrate(integrate(over_EI(one))).scale(J)
    for k in range(1, N + 1):
        gk = four_fold(g[k - 1].mul_poly(rho_xi))
        hk = four_fold(h[k - 1].mul_poly(rho_xi))
        if k == 1:
            gk, hk = gk + g1_tip, hk + h1_tip
        g.append(gk)
        h.append(hk)
    return ClosedForms(form=form, g=g, h=h, rho_xi=rho_xi, m=m, J=J)


@dataclass
class SegmentForms:
    """The exact transfer of one piece [a, b] of a segmented beam, in the local u = x - a.

    ``basis[n][j]`` (n = 0..N, j = 0..3) is the LogPoly (in xi = xi0 + b u) whose state
    (f, f', EI f'', (EI f'')') at u = 0 is the j-th unit vector for n = 0 and zero for n > 0, with
    (EI B^n'')'' = -rho B^(n-1). Any g_k on the piece is then sum_(k', j) s_(k', j) B^(k-k')_j, where
    s_(k') is the state of g_(k') entering the piece: the boundary values are exact closed forms,
    only the states carried from piece to piece are numbers (at the working precision)."""

    form: MonomialEI
    length: Fraction
    basis: list[list[LogPoly]]
    rho_xi: LogPoly

    def _d_dx(self, f: LogPoly) -> LogPoly:
        return f.derivative(self.form.b)

    def _state(self, f: LogPoly) -> list[LogPoly]:
        """(f, f', EI f'', (EI f'')') as LogPolys."""
        f1 = self._d_dx(f)
        moment = f1.derivative(self.form.b).shift_scale(self.form.p, self.form.c)
        return [f, f1, moment, self._d_dx(moment)]

    def residuals_ok(self) -> bool:
        """Every basis function satisfies its ODE and its initial state exactly (by differentiation)."""
        xi0 = self.form.xi0
        for n, row in enumerate(self.basis):
            for j, f in enumerate(row):
                state = self._state(f)
                ode = self._d_dx(state[3])
                if n > 0:
                    ode = ode + self.basis[n - 1][j].mul_poly(self.rho_xi)
                want = [Rational(int(n == 0 and i == j)) for i in range(4)]
                if not ode.is_zero() or [g.value_at_xi0(xi0) for g in state] != want:
                    return False
        return True

    def transfer(self, dps: int) -> list:
        """E[n][j][r]: component r of the state of B^n_j at u = length, as mpmath numbers to dps digits."""
        xi = self.form.xi_of_x(self.length)
        return [[[f.evaluate_adaptive(xi, dps) for f in self._state(b)] for b in row] for row in self.basis]


def segment_forms(rho: sp.Expr | None, EI: sp.Expr | None, a: sp.Rational, b: sp.Rational,
                  N: int) -> SegmentForms | None:
    """The exact transfer basis of the piece [a, b] with profiles rho(x), EI(x) in the global x, or None
    when, in u = x - a, EI is not c (1 + beta u)^p with rational c, beta, p or rho is not a polynomial."""
    if rho is None or EI is None:
        return None
    u = sp.Symbol("u")
    local = [sp.expand(e.subs(x, x + a)) if e.is_polynomial(x) else e.subs(x, u + a).subs(u, x) for e in (rho, EI)]
    form = monomial_form_of(*local)
    if form is None:
        return None
    xi = sp.Symbol("xi")
    x_of_xi = (xi - form.xi0) / sp.Rational(form.b.numerator, form.b.denominator)
    rho_in_xi = sp.Poly(sp.expand(local[0].subs(x, x_of_xi)), xi)
    rho_xi = LogPoly.polynomial({m[0]: _fraction(c) for m, c in zip(rho_in_xi.monoms(), rho_in_xi.coeffs())})
    inv_b, inv_c = 1 / form.b, 1 / form.c

    def integrate(f: LogPoly, factor: Fraction = Rational(1)) -> LogPoly:  # in u from 0: du = dxi / b
        return f.integral(form.xi0, inv_b * factor)

    def over_EI(f: LogPoly) -> LogPoly:
        return f.shift_scale(-form.p, inv_c)

    one = LogPoly.polynomial({0: Rational(1)})
    u_poly = LogPoly.polynomial({1: inv_b, 0: -form.xi0 * inv_b})
    basis = [[one, u_poly, integrate(integrate(over_EI(one))), integrate(integrate(over_EI(u_poly)))]]
    for _ in range(N):
        basis.append([integrate(integrate(over_EI(integrate(integrate(f.mul_poly(rho_xi))))), Rational(-1))
                      for f in basis[-1]])
    return SegmentForms(form=form, length=_fraction(b - a), basis=basis, rho_xi=rho_xi)

"""Generating functions g_k, h_k, their boundary values and the planner's series coefficients.

The one entry point is :func:`generating_functions`. It picks, per k, the best
method the beam admits:

- ``exact``: closed form in xi^a log^j xi (EI = c (1 + beta x)^p, rho a polynomial);
- ``taylor``: piecewise Taylor stepping at the working precision, for every other profile;
- ``sympy``: plain sympy.integrate, only when asked for (method="sympy").

The choice depends on the input alone (no time budget): the same input gives the
same methods and digits everywhere.

Series coefficients. With y1 = L2 p, y2 = -L1 p the solution is
w = W1 L2 p - W2 L1 p (paper, Remark 4.4), so

    w(x, t) = sum_l a_l(x) p^(2l)(t),  a_l(x) = sum_{j+k=l} g_k(x) h_j'(L) - h_k(x) g_j'(L).

(The printed formula in Section 5 has '+': the definitions give '-'.) The
input is f = w(L, t) (c_l = a_l(L)); since g_k(0) = delta_k0, h_k(0) = 0,
g_k'(0) = 0 and h_k'(0) = delta_k0, the tip is w(0, t) with a_l(0) = h_l'(L)
and the tip slope has a_l'(0) = -g_l'(L). The slope at the clamp has
a_l'(L) = 0 identically (it is the commutation L1 L2 = L2 L1).
The c_l cancel by about 4^l, so they are formed from boundary values carried
with that many guard digits and rounded once.
"""

from __future__ import annotations

import functools
import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

import mpmath
import numpy as np
import sympy as sp

from flatbeam.common.checks import terms, whole_number
from flatbeam.common.errors import InputError, NumericalError

from .beam import Beam, x
from .closed_form import ClosedForms, SegmentForms, closed_forms, segment_forms
from .sympy_route import sympy_closed_forms
from .taylor import (
    PrecisionUnavailable,
    TaylorGeneratingFunctions,
    TaylorPiece,
    ode_residual,
    taylor_generating_functions,
)

#: The routes to g_k, h_k; ``GeneratingFunctions.methods`` names the one used for each k
#: ("exact", "sympy" or "taylor"), the same words as the CLI output and the README.
METHODS = ("auto", "exact", "taylor", "sympy")
MAX_DIGITS = 1000
FLOAT64_DIGITS = 15  # above this a float64-only callable profile is an error
FLOAT64_GUARANTEED = 13  # digits of g_k, h_k at x = L that the float64 Taylor route holds (measured >= 13.9)


def guard_digits(N: int) -> int:
    """Extra digits that absorb the ~4^l cancellation in the c_l."""
    return math.ceil(N * math.log10(4)) + 10


@dataclass
class GeneratingFunctions:
    """g_k, h_k for k = 0..N: boundary values (mpmath, ``working_dps`` digits), method per k,
    float64 values anywhere on [0, L], and sympy/LaTeX expressions where a closed form exists."""

    beam: Beam
    N: int
    digits: int
    working_dps: int
    methods: list[str]
    g_L: list
    dg_L: list
    h_L: list
    dh_L: list
    #: the float64 Taylor route (values anywhere on [0, L], the cross-checks), or a callable that makes it:
    #: the exact route computes it on first use (see :attr:`taylor`), which coefficients alone never need
    taylor_route: TaylorGeneratingFunctions | Callable[[], TaylorGeneratingFunctions]
    closed: ClosedForms | None = None
    sympy_forms: list = field(default_factory=list)
    checks: dict = field(default_factory=dict)  # name -> measured value (see CHECKS)
    #: digits of the Taylor route where it was used: None for float64 (a float-only callable), else its precision
    taylor_dps: int | None = None
    #: the route of each of the beam's segments (``Beam.segments``): "exact" (closed forms per segment,
    #: the states between segments carried at the working precision), "taylor" or "sympy"
    segment_routes: list[str] = field(default_factory=list)
    #: (EI g_k'', (EI g_k'')', EI h_k'', (EI h_k'')') at x = L (mpmath, working precision) where the route
    #: computed them on its way (stepping carries the whole state to the clamp); None otherwise
    clamp_values: tuple | None = None

    def __post_init__(self):
        if not self.segment_routes:  # one segment: the route of the highest k
            self.segment_routes = [self.methods[-1]] * len(self.beam.segments)

    @property
    def taylor(self) -> TaylorGeneratingFunctions:
        """The float64 Taylor route (made here on first use when the boundary values came another way)."""
        if callable(self.taylor_route):
            self.taylor_route = self.taylor_route()
        return self.taylor_route

    @property
    def digits_guaranteed(self) -> int:
        """Digits of the boundary values that the route carries: ``digits`` except for float64 boundary values."""
        if "taylor" in self.methods and self.taylor_dps is None:
            return min(self.digits, FLOAT64_GUARANTEED)
        return self.digits

    def expressions(self, k: int) -> tuple[sp.Expr, sp.Expr] | None:
        """(g_k(x), h_k(x)) as sympy expressions, or None if k was computed numerically."""
        k = whole_number("k", k, 0, self.N)
        if self.closed is not None:
            return self.closed.sympy_expr(self.closed.g[k]), self.closed.sympy_expr(self.closed.h[k])
        if k == 0:
            return sp.Integer(1), x
        if k <= len(self.sympy_forms):
            return self.sympy_forms[k - 1]
        return None

    def latex(self, k: int) -> str:
        """g_k and h_k in LaTeX (in xi = 1 + beta x for the exact family)."""
        k = whole_number("k", k, 0, self.N)
        if self.closed is not None:
            form = self.closed.form
            in_xi = bool(form.xi0)  # constant EI is written in x itself
            g, h = (self.closed.sympy_expr(f[k], in_xi=in_xi) for f in (self.closed.g, self.closed.h))
            text = f"g_{{{k}}} = {sp.latex(g)}\n\nh_{{{k}}} = {sp.latex(h)}"
            if in_xi:
                text += f"\n\n\\text{{where }} \\xi = {sp.latex(form.xi_symbol_expr())}"
            return text
        exprs = self.expressions(k)
        if exprs is None and self.beam.is_segmented:
            raise InputError(f"k = {k}: a segmented beam has no one expression of g_k, h_k on [0, L] (they are "
                             "piecewise); LaTeX is for beams of one segment")
        if exprs is None:  # asked for explicitly: sympy.integrate up to k, an error if it cannot
            forms = sympy_closed_forms(self.beam, k, SYMPY_TIMEOUT)
            if len(forms) < k:
                raise InputError(f"k = {k}: sympy.integrate found no closed form of g_k, h_k beyond k = {len(forms)} "
                                 f"within {SYMPY_TIMEOUT:g} s (these k are computed by Taylor stepping)")
            exprs = forms[k - 1]
        return f"g_{{{k}}} = {sp.latex(exprs[0])}\n\nh_{{{k}}} = {sp.latex(exprs[1])}"

    def values(self, xs, derivative: int = 0) -> np.ndarray:
        """Float64 d^q/dx^q g_k, h_k at xs (relative accuracy ~1e-15): shape (N+1, len(xs), 2)."""
        return self.taylor.values(xs, derivative)

    def coefficients(self) -> SeriesCoefficients:
        return series_coefficients(self)


#: generating functions computed in this process, by value of their inputs (most recent last)
_MEMO: OrderedDict = OrderedDict()
MEMO_SIZE = 16


def _memo_key(beam: Beam, N: int, digits: int, method: str, verify: bool):
    """The inputs as a value, or None for a beam with a callable profile (its values are no key)."""
    if any(s.rho.expr is None or s.EI.expr is None for s in beam.segments):
        return None
    segments = tuple((s.start, s.end, s.rho.expr, s.EI.expr) for s in beam.segments)
    masses = tuple((a.at, a.m, a.J) for a in beam.masses)
    return (beam.L, beam.m, beam.J, segments, masses, N, digits, method, verify)


def generating_functions(beam: Beam, N: int = 20, digits: int = 30, method: str = "auto",
                         verify: bool = True, progress=None, cache: bool = True) -> GeneratingFunctions:
    """The generating functions g_k, h_k for k <= N, with boundary values to ``digits`` digits.

    The choice of route depends on the input only, never on time or load: the same input gives the
    same method, digits and output on every machine (the docs' method page says how each route
    works and how accurate it is).

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam.
    N : int
        The highest k (0..200).
    digits : int
        Significant digits of the boundary values g_k(L), g_k'(L), h_k(L), h_k'(L); the work is done
        with guard digits for the ~4^l cancellation in c_l.
    method : str
        ``"auto"`` (the exact closed form if the beam admits it, else Taylor stepping), ``"exact"``
        (an error if no closed form exists), ``"taylor"`` (Taylor stepping only), ``"sympy"``
        (plain ``sympy.integrate`` for every k, an error if sympy does not finish).
    verify : bool
        Run the checks (``CHECKS``: ODE residuals, agreement with the independent float64 route) and
        raise ``NumericalError`` if one fails.
    progress : callable, optional
        Told what is being computed, one ``str`` at a time (for long runs).
    cache : bool
        The result is a pure function of the inputs, so a beam given by expressions is computed
        once per process (the last ``MEMO_SIZE`` inputs) and later calls return the same object:
        treat it as read-only. ``False`` computes afresh.

    Returns
    -------
    flatbeam.symbolic.generating.GeneratingFunctions
        Boundary values (mpmath), the method per k, float64 values anywhere on [0, L]
        (``.taylor``), sympy expressions and LaTeX (``.expressions(k)``, ``.latex(k)``) where a
        closed form exists, and the checks' measured values.
    """
    N = terms("N", N)
    digits = whole_number("digits", digits, 1, MAX_DIGITS)
    if method not in METHODS:
        raise InputError(f"method = {method!r}: must be one of {', '.join(METHODS)}")
    key = _memo_key(beam, N, digits, method, verify) if cache else None
    if key is not None and key in _MEMO:
        _MEMO.move_to_end(key)
        return _MEMO[key]
    gf = _compute(beam, N, digits, method, verify, progress or (lambda msg: None))
    if key is not None:
        _MEMO[key] = gf
        while len(_MEMO) > MEMO_SIZE:
            _MEMO.popitem(last=False)
    return gf


def _pieces(beam: Beam) -> list[tuple[sp.Rational, sp.Rational, int]]:
    """(a, b, segment index) of the intervals between consecutive breakpoints (segment ends, attachments)."""
    cuts = sorted({s.start for s in beam.segments} | {beam.L} | {a.at for a in beam.masses})
    return [(a, b, next(i for i, s in enumerate(beam.segments) if s.start <= a < s.end))
            for a, b in zip(cuts, cuts[1:])]


def _segment_forms(beam: Beam, N: int) -> tuple[list, list[str]] | None:
    """The transfer of every piece of a segmented beam, exact (closed forms) where the piece admits them,
    else by Taylor stepping, and the route of each segment; None when no piece has a closed form (then
    the whole beam is stepped in one Taylor run, which carries g_k, h_k themselves)."""
    out, routes = [], ["exact"] * len(beam.segments)
    for a, b, i in _pieces(beam):
        seg = beam.segments[i]
        forms = segment_forms(seg.rho.expr, seg.EI.expr, a, b, N)
        if forms is None:
            forms = TaylorPiece(seg.rho, seg.EI, a, b, N, beam.L)
            routes[i] = "taylor"
        out.append(forms)
    return None if "exact" not in routes else (out, routes)


def _step_pieces(beam: Beam, N: int, pieces: list, wdps: int, say) -> list:
    """Boundary values at x = L from the pieces' transfers (SegmentForms or TaylorPiece): the state
    (f, f', EI f'', (EI f'')') of every g_k, h_k from the tip's, across each piece, and an attachment's
    jumps (the tip's rule: shear - m_a f_(k-1), moment + J_a f_(k-1)') where a piece starts at one."""
    masses = {a.at: a for a in beam.masses}
    with mpmath.workdps(wdps):
        one = mpmath.mpf(1)
        zero = mpmath.mpf(0)
        state = [[[zero, zero] for _ in range(4)] for _ in range(N + 1)]  # [k][row][family]
        state[0][0][0] = one  # g_0 = 1
        state[0][1][1] = one  # h_0 = x
        if N >= 1:
            state[1][3][0] = -mpmath.mpf(int(beam.m.p)) / int(beam.m.q)
            state[1][2][1] = mpmath.mpf(int(beam.J.p)) / int(beam.J.q)
        for (a, b, _), forms in zip(_pieces(beam), pieces):
            if a in masses:
                m, J = (mpmath.mpf(int(v.p)) / int(v.q) for v in (masses[a].m, masses[a].J))
                for k in range(N, 0, -1):
                    for fam in range(2):
                        state[k][3][fam] -= m * state[k - 1][0][fam]
                        state[k][2][fam] += J * state[k - 1][1][fam]
            say(f"{'exact' if isinstance(forms, SegmentForms) else 'Taylor'} transfer of [{float(a):g}, {float(b):g}]")
            E = forms.transfer(wdps)
            state = [[[mpmath.fsum(E[n][j][r] * state[k - n][j][fam] for n in range(k + 1) for j in range(4))
                       for fam in range(2)] for r in range(4)] for k in range(N + 1)]
        return [[state[k][r][fam] for k in range(N + 1)] for r, fam in ((0, 0), (1, 0), (0, 1), (1, 1))], \
            tuple([state[k][r][fam] for k in range(N + 1)] for fam, r in ((0, 2), (0, 3), (1, 2), (1, 3)))


def _compute(beam: Beam, N: int, digits: int, method: str, verify: bool, say) -> GeneratingFunctions:
    wdps = digits + guard_digits(N)
    closed = closed_forms(beam, N) if method in ("auto", "exact") else None
    found = _segment_forms(beam, N) if method in ("auto", "exact") and beam.is_segmented else None
    if method == "exact" and found is not None and "taylor" in found[1]:
        found = None  # an error below: "exact" promises closed forms on every segment
    if found is not None:
        pieces, routes = found
        say(f"exact closed forms per segment for k <= {N} ({routes.count('taylor')} segment(s) by Taylor stepping)")
        if verify and not all(p.residuals_ok() for p in pieces if isinstance(p, SegmentForms)):
            raise NumericalError("segment closed forms fail their ODEs/initial states")
        values, clamp = _step_pieces(beam, N, pieces, wdps, say)
        checks = {"ode_residual_exact": 0.0} if verify else {}
        methods = ["exact"] * (N + 1) if "taylor" not in routes else ["exact"] + ["taylor"] * N
        gf = GeneratingFunctions(beam, N, digits, wdps, methods, *values,
                                 taylor_route=functools.partial(taylor_generating_functions, beam, N), checks=checks,
                                 clamp_values=clamp, segment_routes=routes,
                                 taylor_dps=max(wdps, 20) if "taylor" in routes else None)  # Taylor pieces: mpmath
        if verify:
            _run_checks(gf)
        return gf
    if method == "exact" and beam.is_segmented:
        raise InputError("method = 'exact': needs, on every segment, EI = c*(1+beta*u)^p in u = x - start with "
                         "rational c, beta, p and a polynomial rho; got " + _profiles(beam))
    if method == "exact" and closed is None:
        raise InputError("method = 'exact': needs EI = c*(1+beta*x)^p with rational c, beta, p and a "
                         f"polynomial rho; got EI = {beam.EI}, rho = {beam.rho}")
    checks: dict = {}
    if closed is not None:
        say(f"exact closed forms for k <= {N}")
        if verify:
            bad = [k + 1 for k, ok in enumerate(closed.residuals()) if not all(ok)]
            if bad:
                raise NumericalError(f"closed forms fail their ODE/initial conditions at k = {bad}")
            checks["ode_residual_exact"] = 0.0
        xiL = closed.form.xi_of_x(Fraction(int(beam.L.p), int(beam.L.q)))
        say(f"boundary values at {wdps} digits")
        values = [[f.evaluate_adaptive(xiL, wdps) for f in fam]
                  for fam in (closed.g, [closed.derivative_x(f) for f in closed.g],
                              closed.h, [closed.derivative_x(f) for f in closed.h])]
        # the float64 Taylor route only when something needs it (values on [0, L], the checks)
        gf = GeneratingFunctions(beam, N, digits, wdps, ["exact"] * (N + 1), *values,
                                 taylor_route=functools.partial(taylor_generating_functions, beam, N), closed=closed,
                                 checks=checks)
    else:
        taylor64 = taylor_generating_functions(beam, N)
        forms = []
        if method == "sympy":
            say(f"sympy.integrate for k <= {N}")
            forms = sympy_closed_forms(beam, N, SYMPY_TIMEOUT)
            if len(forms) < N:
                raise NumericalError(f"method = 'sympy': sympy.integrate did not give g_k, h_k for "
                                      f"k = {len(forms) + 1} within {SYMPY_TIMEOUT:g} s; use method 'taylor'")
        g_L, dg_L, h_L, dh_L = [], [], [], []
        taylor_dps = None
        methods = ["exact"]  # g_0 = 1, h_0 = x
        with mpmath.workdps(wdps):
            for vals, val in zip((g_L, dg_L, h_L, dh_L), (1, 0, beam.L, 1)):
                vals.append(mpmath.mpf(int(sp.Rational(val).p)) / int(sp.Rational(val).q))
        for g, h in forms:
            for vals, expr in zip((g_L, dg_L, h_L, dh_L), (g, sp.diff(g, x), h, sp.diff(h, x))):
                vals.append(_evalf_adaptive(expr.subs(x, beam.L), wdps))
            methods.append("sympy")
        if len(forms) < N:
            # boundary values always at the working precision, so every printed digit is carried
            say(f"Taylor stepping for k <= {N} at {max(wdps, 20)} digits")
            try:
                num = taylor_generating_functions(beam, N, dps=max(wdps, 20))
                taylor_dps = num.dps
            except PrecisionUnavailable:
                if digits > FLOAT64_DIGITS:
                    raise
                # a float64-only callable profile: float64 boundary values, good to ~14 digits
                # (the c_l then lose their ~4^l cancellation: digits_guaranteed says so)
                num, taylor_dps = taylor64, None
            if verify and num.dps is not None:
                checks["ode_residual_taylor"] = ode_residual(num, beam)
            bounds = num.boundary()
            with mpmath.workdps(wdps):
                for k in range(len(forms) + 1, N + 1):
                    for vals, b in zip((g_L, dg_L, h_L, dh_L), bounds):
                        vals.append(+b[k])
                    methods.append("taylor")
        gf = GeneratingFunctions(beam, N, digits, wdps, methods, g_L, dg_L, h_L, dh_L,
                                 taylor_route=taylor64, sympy_forms=forms, checks=checks, taylor_dps=taylor_dps)
    if verify:
        _run_checks(gf)
    return gf


# what the checks mean and the thresholds they must meet (relative)
CHECKS = {
    "ode_residual_exact": "closed forms satisfy their ODEs and initial conditions exactly",
    "ode_residual_taylor": "max |(EI f_k'')'' + rho f_(k-1)| / |terms| of the Taylor series at 3 points per "
                           "segment, with the true profiles; must be below 10^-(working digits - 15)",
    "ode_residual_float64": "the same for the float64 Taylor series used for values on [0, L]; below 1e-7",
    "route_agreement": "max relative difference of g_k, g_k', h_k, h_k' at x = L between the boundary values "
                       "and the independent float64 Taylor route (where float64 does not underflow); below 1e-11",
}
SYMPY_TIMEOUT = 120.0


def _profiles(beam) -> str:
    """The beam's profiles as a failed check names them: the profiles are what the series follow."""
    return f"beam.rho = {str(beam.rho)!r}, beam.EI = {str(beam.EI)!r}"


def _run_checks(gf: GeneratingFunctions) -> None:
    checks = gf.checks
    res = checks.get("ode_residual_taylor")
    if res is not None and res > 10.0 ** -(max(gf.working_dps, 20) - 15):
        raise NumericalError(f"{_profiles(gf.beam)}: the Taylor series of the generating functions fail their "
                             f"ODEs (relative residual {res:.2g} at {gf.working_dps} digits)")
    res64 = ode_residual(gf.taylor, gf.beam)
    checks["ode_residual_float64"] = res64
    if res64 is not None and res64 > 1e-7:
        raise NumericalError(f"{_profiles(gf.beam)}: the float64 Taylor series of the generating functions fail "
                             f"their ODEs (relative residual {res64:.2g})")
    worst = 0.0
    for exact, approx in zip((gf.g_L, gf.dg_L, gf.h_L, gf.dh_L), gf.taylor.boundary()):
        for k in range(gf.N + 1):
            a, b = float(exact[k]), float(approx[k])
            if a != b and min(abs(a), abs(b)) > 1e-280:  # float64 values near underflow carry no digits
                worst = max(worst, abs(a - b) / max(abs(a), abs(b)))
    checks["route_agreement"] = worst
    if worst > 1e-11:
        raise NumericalError(f"{_profiles(gf.beam)}: the boundary values and the float64 Taylor route of the "
                             f"generating functions disagree by {worst:.2g} (relative)")


def _evalf_adaptive(expr: sp.Expr, digits: int) -> mpmath.mpf:
    """evalf at rising precision until two precisions agree to ``digits``."""
    dps = digits + 10
    while True:
        low, high = sp.N(expr, dps), sp.N(expr, dps + digits)
        if low == high or abs(low - high) <= abs(high) * sp.Float(10, dps) ** (-digits - 1):
            with mpmath.workdps(digits + 5):
                return mpmath.mpf(high)
        if dps > 20000:
            raise NumericalError(f"evaluation of {expr} did not settle")
        dps *= 2


@dataclass
class SeriesCoefficients:
    """Coefficients of the series in p^(2l), l = 0..N, at ``working_dps`` digits (mpmath)."""

    input: list  # f(t) = w(L, t)
    tip: list  # w(0, t)
    tip_slope: list  # w_x(0, t)
    gf: GeneratingFunctions = field(repr=False)

    def as_float(self, name: str = "input") -> np.ndarray:
        return np.array([float(v) for v in getattr(self, name)])

    def profile(self, xs, derivative: int = 0) -> np.ndarray:
        """a_l^(q)(x) at float xs, shape (N+1, len(xs)), float64 from the Taylor values.

        Float64 values of g_k, h_k cancel by ~4^l here: fine for the terms a plan keeps,
        use ``input``/``tip`` for the boundary series."""
        vals = self.gf.values(xs, derivative)  # (N+1, n, 2)
        dg = np.array([float(v) for v in self.gf.dg_L])
        dh = np.array([float(v) for v in self.gf.dh_L])
        N = self.gf.N
        out = np.zeros((N + 1, vals.shape[1]))
        for l in range(N + 1):
            k = np.arange(l + 1)
            out[l] = dh[l - k] @ vals[k, :, 0] - dg[l - k] @ vals[k, :, 1]
        return out


def series_coefficients(gf: GeneratingFunctions) -> SeriesCoefficients:
    """The series coefficients c_l of the cart position, and those of the tip and the tip slope.

    c_l = sum_(j+k=l) g_k(L) h_j'(L) - h_k(L) g_j'(L): the minus sign follows from the definitions
    (the paper's Section 5 prints +, with which the plant does not come to rest). The sums cancel by
    about 4^l, so they are formed at the working precision of ``gf`` and rounded once.

    Parameters
    ----------
    gf : flatbeam.symbolic.generating.GeneratingFunctions
        From :func:`flatbeam.generating_functions`.

    Returns
    -------
    flatbeam.symbolic.generating.SeriesCoefficients
        ``.input`` the c_l (f = sum_l c_l p^(2l)), ``.tip`` the h_l'(L) (w(0, t)), ``.tip_slope`` the
        -g_l'(L) (w_x(0, t)), as mpmath numbers for l = 0..N.
    """
    N = gf.N
    with mpmath.workdps(gf.working_dps):
        c = [mpmath.fsum(gf.g_L[k] * gf.dh_L[l - k] - gf.h_L[k] * gf.dg_L[l - k] for k in range(l + 1))
             for l in range(N + 1)]
        tip = [+v for v in gf.dh_L]
        tip_slope = [-v for v in gf.dg_L]
    return SeriesCoefficients(input=c, tip=tip, tip_slope=tip_slope, gf=gf)

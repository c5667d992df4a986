"""The "taylor" route to the generating functions, for any smooth rho, EI: piecewise Taylor series stepped from x = 0.

Why Taylor stepping: g_k and h_k vanish like x^(4k-1) at x = 0 and g_20(L) is
~1e-147 of g_1(L). Methods with an absolute error (global Chebyshev
collocation, plain ODE solvers) lose relative accuracy from k ~ 12. Carrying
every g_k as a truncated Taylor series on short segments keeps the exact zeros
of the low coefficients on the first segment, so the error stays relative
(about 1e-15 in float64 for k = 20).

On each segment [x0, x0 + h], rho and a = 1/EI are replaced by their Chebyshev
interpolants (sampled, so callables work), written as polynomials in
sigma = (x - x0)/h. The segments are bisected until both interpolants are
resolved with a low degree, which keeps the nearest complex singularity of rho
and 1/EI several segment lengths away, so the Taylor series of g_k converge
fast. The chain of first-order integrals per k is, with V = (EI g'')' and
Mo = EI g'',

    V  = V(x0)  - h int rho g_{k-1},   Mo = Mo(x0) + h int V,
    g' = g'(x0) + h int a Mo,           g  = g(x0)  + h int g'.

Precision: float64 by default; ``dps=...`` runs the same recurrences on
mpmath numbers (object arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mpmath
import numpy as np
import sympy as sp

from flatbeam.common.checks import terms, whole_number
from flatbeam.common.errors import InputError, NumericalError

from .beam import Beam, x

# segments are split until the Taylor series converge at least like 2^-n (mpmath) or 5^-n
# (float64: a longer float64 segment loses digits of g_20, measured 12 at 0.5 and 14.5 at 0.2
# against tests/reference_analytic.py; shorter ones cost digits of the high x-derivatives, as
# d^4/dx^4 magnifies the coefficients' rounding by (L/h)^4)
MAX_TAYLOR_RATIO = 0.5
MAX_TAYLOR_RATIO_FLOAT64 = 0.2
MIN_SEGMENTS_FLOAT64 = 4  # one float64 segment over [0, L] loses digits by cancellation (g_20: 1e-12)
FIT_DPS = 34  # precision of the interpolant fits behind the float64 series


class PrecisionUnavailable(InputError):
    """A callable profile computes in float64 only, so the arbitrary-precision mode cannot use it."""


class _Arith:
    """Float64 or mpmath arithmetic on numpy arrays (object dtype for mpmath)."""

    def __init__(self, dps: int | None):
        self.dps = dps
        self.mp = dps is not None

    def array(self, values) -> np.ndarray:
        if not self.mp:
            return np.asarray(values, dtype=float)
        return np.array([mpmath.mpf(v) for v in np.ravel(values)], dtype=object).reshape(np.shape(values))

    def zeros(self, shape) -> np.ndarray:
        if not self.mp:
            return np.zeros(shape)
        out = np.empty(shape, dtype=object)
        out.fill(mpmath.mpf(0))
        return out

    def number(self, v):
        return mpmath.mpf(v) if self.mp else float(v)

    def rational(self, r: sp.Rational):
        """An exact sympy rational at this precision."""
        r = sp.Rational(r)
        return mpmath.mpf(int(r.p)) / int(r.q) if self.mp else float(r)

    def cos(self, v):
        return mpmath.cos(v) if self.mp else math.cos(v)

    @property
    def pi(self):
        return +mpmath.pi if self.mp else math.pi

    @property
    def eps(self) -> float:
        return 10.0 ** (-self.dps) if self.mp else 2.2e-16


class _Sampler:
    """Evaluates one profile at float or mpmath points."""

    def __init__(self, profile, arith: _Arith):
        self.arith = arith
        self.profile = profile
        if not arith.mp:
            return
        if profile.expr is not None:
            self._mp = sp.lambdify(x, profile.expr, modules="mpmath")
            return
        self._mp = profile.callable
        probe = self._mp(mpmath.mpf("0.1"))
        if not isinstance(probe, mpmath.mpf):
            raise PrecisionUnavailable(f"beam.{profile.field}: a callable that returns {type(probe).__name__} "
                             "cannot be evaluated beyond float64; give it as an expression, or "
                             "make it accept and return mpmath numbers, for the arbitrary-precision mode")

    def __call__(self, points: np.ndarray) -> np.ndarray:
        if not self.arith.mp:
            return self.profile(points)
        return np.array([mpmath.mpf(self._mp(p)) for p in points], dtype=object)


def _chebyshev_nodes(n: int, arith: _Arith) -> tuple[np.ndarray, np.ndarray]:
    """First-kind nodes on [-1, 1] and the matrix mapping values to Chebyshev coefficients."""
    theta = [arith.pi * (j + arith.number(0.5)) / n for j in range(n)]
    nodes = arith.array([arith.cos(t) for t in theta])
    mat = arith.zeros((n, n))
    for k in range(n):
        for j in range(n):
            mat[k, j] = arith.cos(k * theta[j]) * 2 / n
    mat[0, :] = mat[0, :] / 2
    return nodes, mat


def _chebyshev_to_sigma_monomials(c: np.ndarray, arith: _Arith) -> np.ndarray:
    """Monomial coefficients in sigma in [0, 1] of sum c_k T_k(2 sigma - 1)."""
    n = len(c)
    out = arith.zeros(n)
    t_prev = arith.zeros(n)
    t_prev[0] = arith.number(1)
    t_cur = arith.zeros(n)
    if n > 1:
        t_cur[0], t_cur[1] = arith.number(-1), arith.number(2)
    out += c[0] * t_prev
    for k in range(1, n):
        out += c[k] * t_cur
        if k + 1 < n:  # T_{k+1} = 2 (2 sigma - 1) T_k - T_{k-1}
            t_next = -2 * t_cur - t_prev
            t_next[1:] += 4 * t_cur[:-1]
            t_prev, t_cur = t_cur, t_next
    return out


@dataclass
class _Segment:
    x0: float
    h: float
    rho: np.ndarray  # sigma-monomial coefficients
    a: np.ndarray
    ratio: float  # h / distance to the nearest singularity of rho, 1/EI: Taylor convergence rate
    piece: int = 0  # the beam segment (Beam.segments) whose profiles these are
    jump: tuple | None = None  # (m, J) of an attachment at x0: applied to the state entering here
    # coefficient arrays of g_k, h_k on this segment, shape (N+1, M+1, 2)
    series: np.ndarray = field(default=None, repr=False)


class _Segmenter:
    """Splits an interval of one beam segment into Taylor segments where rho and 1/EI are resolved
    by a low-degree interpolant."""

    def __init__(self, rho, EI, arith: _Arith, L):
        self.arith = arith
        self.longest = arith.number(L) if arith.mp else arith.number(L) / MIN_SEGMENTS_FLOAT64
        # float64 series from expression profiles: the interpolants are fitted and turned into
        # monomials at FIT_DPS digits and rounded once, so each coefficient is good to an ulp (a
        # float64 fit carries ~1e-14 of noise into every g_k, i.e. ~k*1e-14 into g_k)
        exact_profiles = rho.expr is not None and EI.expr is not None
        self.fit = _Arith(FIT_DPS) if not arith.mp and exact_profiles else arith
        with self._fit_precision():
            self.rho = _Sampler(rho, self.fit)
            self.EI = _Sampler(EI, self.fit)
            # degree high enough for the precision, small enough that resolution means a far singularity
            self.degree = 16 if not arith.mp else max(16, int(0.75 * arith.dps) + 8)
            self.nodes, self.to_cheb = _chebyshev_nodes(self.degree + 1, self.fit)
        # tail at the rounding floor of the values (a few ulps summed over the nodes)
        self.tol = 50 * arith.eps

    def _fit_precision(self):
        return mpmath.workdps(FIT_DPS) if self.fit is not self.arith else _NoContext()

    def _fit(self, x0, h):
        """Chopped Chebyshev coefficients of rho and 1/EI on [x0, x0+h], or None if unresolved,
        and the estimated ratio q = h / (distance from x0 to their nearest singularity)."""
        if self.fit is not self.arith:
            x0, h = mpmath.mpf(x0), mpmath.mpf(h)
        pts = x0 + (self.nodes + 1) * (h / 2)
        cheb = [_chop(self.to_cheb.dot(v), self.tol) for v in (self.rho(pts), 1 / self.EI(pts))]
        if any(len(c) > self.degree - 2 for c in cheb):
            return None, None
        # coefficients decaying to tol by degree n mean a Bernstein ellipse of parameter
        # R = tol^(-1/n) is free of singularities; its semi-major axis (R + 1/R)/2 (in half
        # segments) bounds the distance from the left end to the nearest singularity
        n = max(len(c) for c in cheb)
        if n <= 1:
            return cheb, 0.0
        R = float(self.tol) ** (-1.0 / (n - 1))
        reach = ((R + 1 / R) / 2 - 1) / 2  # in segment lengths
        return cheb, 1 / reach

    def segments(self, a, b, max_segments: int = 4000) -> list[_Segment]:
        """Taylor segments from a to b (exact rationals: both ends exactly where the beam's are)."""
        out = []
        x0 = self.arith.rational(a)
        L = self.arith.rational(b)
        longest = self.longest
        h = longest
        while x0 < L:
            h = min(h, L - x0, longest)
            with self._fit_precision():
                cheb, q = self._fit(x0, h)
            if cheb is None or q > (MAX_TAYLOR_RATIO if self.arith.mp else MAX_TAYLOR_RATIO_FLOAT64):
                h = h / 2
                if len(out) + L / h > max_segments:
                    raise InputError(f"rho or EI is not smooth enough on [{float(a):g}, {float(b):g}] to be "
                                     f"resolved with {max_segments} segments near x = {float(x0):.6g}")
                continue
            with self._fit_precision():
                mono = [_chebyshev_to_sigma_monomials(c, self.fit) for c in cheb]
                if self.fit is not self.arith:
                    mono = [np.array([float(v) for v in m]) for m in mono]
            out.append(_Segment(x0=x0, h=h, rho=mono[0], a=mono[1], ratio=q))
            x0 = x0 + h if L - (x0 + h) > h * 1e-12 else L
            h = 2 * h  # try a longer one next: the singularity may be behind us
        return out


def _chop(cheb: np.ndarray, tol: float) -> np.ndarray:
    """Zero the Chebyshev coefficients at the rounding floor and drop the trailing ones.

    Why: in the monomial basis on [0, 1] the noise in c_n is amplified by ~5.8^n
    into large, alternating coefficients; they cancel on [0, 1] but not after the
    truncated products of the Taylor recurrence. A polynomial rho keeps its few terms."""
    scale = max(abs(v) for v in cheb)
    out = cheb.copy()
    for i, v in enumerate(cheb):
        if abs(v) <= tol * scale:
            out[i] = 0 * v
    n = len(out)
    while n > 1 and out[n - 1] == 0:
        n -= 1
    return out[:n]


def _banded_product(poly: np.ndarray, series: np.ndarray) -> np.ndarray:
    """Truncated product of a short polynomial (len D+1) with series of shape (M+1, ...)."""
    out = series * poly[0]  # array first: mpf * ndarray would try to convert the array
    for j in range(1, min(len(poly), len(series))):
        out[j:] += series[:-j] * poly[j]
    return out


def _integrate(series: np.ndarray, scale, start) -> np.ndarray:
    """start + scale * antiderivative (from sigma = 0), truncated to the same length."""
    out = np.empty_like(series)
    out[0] = start
    n = np.arange(1, len(series)).reshape((-1,) + (1,) * (series.ndim - 1))
    out[1:] = series[:-1] * scale / n
    return out


@dataclass
class TaylorGeneratingFunctions:
    """g_k, h_k (k = 0..N) as piecewise Taylor series; evaluate with ``values``."""

    N: int
    L: float
    dps: int | None
    segments: list[_Segment]
    end: np.ndarray  # shape (N+1, 4, 2): [g, g', EI g'', (EI g'')'] at x = L, columns g, h
    order: int = 0  # Taylor order M used on every segment
    tail_size: float = 0.0  # largest relative size of the last Taylor terms (below the precision)

    def boundary(self):
        """(g(L), g'(L), h(L), h'(L)) as arrays over k."""
        e = self.end
        return e[:, 0, 0], e[:, 1, 0], e[:, 0, 1], e[:, 1, 1]

    def values(self, xs, derivative: int = 0) -> np.ndarray:
        """d^q/dx^q of g_k, h_k at float xs: shape (N+1, len(xs), 2) (last axis: g, h)."""
        xs = np.atleast_1d(np.asarray(xs, dtype=float))
        if np.any((xs < 0) | (xs > self.L)) or not np.all(np.isfinite(xs)):
            raise InputError(f"x must lie in [0, L] = [0, {self.L}], got {xs[(xs < 0) | (xs > self.L)][:3]}")
        starts = np.array([float(s.x0) for s in self.segments])
        index = np.clip(np.searchsorted(starts, xs, side="right") - 1, 0, len(starts) - 1)
        out = np.zeros((self.N + 1, len(xs), 2))
        for i in np.unique(index):
            seg = self.segments[i]
            sel = index == i
            sigma = (xs[sel] - float(seg.x0)) / float(seg.h)
            coeffs = seg.series.astype(float)
            for _ in range(derivative):
                n = np.arange(1, coeffs.shape[1]).reshape(1, -1, 1)
                coeffs = coeffs[:, 1:] * n / float(seg.h)
            acc = np.zeros((self.N + 1, sigma.size, 2))
            for c in coeffs[:, ::-1].transpose(1, 0, 2):  # Horner over the Taylor order
                acc = acc * sigma[None, :, None] + c[:, None, :]
            out[:, sel] = acc
        return out


def taylor_generating_functions(beam: Beam, N: int = 20, dps: int | None = None) -> TaylorGeneratingFunctions:
    """All g_k, h_k for k <= N by piecewise Taylor stepping, in float64 (dps=None) or at dps digits."""
    N = terms("N", N)
    if dps is not None:
        dps = whole_number("dps", dps, 16)  # None: float64
    arith = _Arith(dps)
    ctx = mpmath.workdps(dps) if dps is not None else _NoContext()
    with ctx:
        segments = _taylor_segments(beam, arith)
        # Taylor terms kept beyond x^(4N), which g_N needs exactly (_converged chooses how many)
        state, size, M = _converged(lambda M: _step_all(beam, segments, arith, N, M), N, segments, arith,
                                    16 if dps is None else dps)
    return TaylorGeneratingFunctions(N=N, L=float(beam.L), dps=dps, segments=segments, end=state, order=M,
                                      tail_size=float(size))


def _converged(step, N: int, segments, arith, digits: int, where: str = ""):
    """(result, size, M) of ``step(M)`` -> (result, size of its last terms) at the Taylor order M = 4 N + tail.

    The first tail comes from the segments' singularity distance; the series' own last terms then decide
    (deterministically): the tail grows until they are below the working precision."""
    worst = max(seg.ratio for seg in segments)
    tail = 10 + (math.ceil(digits / -math.log10(worst)) if worst > 0 else 0)
    for _ in range(MAX_ORDER_ROUNDS):
        M = 4 * N + tail
        result, size = step(M)
        if size <= arith.eps:
            return result, size, M
        tail = tail + max(16, tail // 2)
    raise NumericalError(f"the Taylor series{where} did not converge to {digits} digits with order {M} "
                         f"(last terms {size:.2g} of the values)")

@dataclass
class TaylorPiece:
    """The transfer of one piece [a, b] of a segmented beam by Taylor stepping (no closed form there):
    the basis functions B^n_j of ``closed_form.SegmentForms`` (state e_j at x = a for n = 0, zero for
    n > 0, (EI B^n'')'' = -rho B^(n-1)) as Taylor series, their states at x = b the transfer."""

    rho: object  # the segment's Profiles
    EI: object
    a: sp.Rational
    b: sp.Rational
    N: int
    L: sp.Rational

    def transfer(self, dps: int) -> list:
        """E[n][j][r]: component r of the state of B^n_j at x = b, mpmath at ``dps`` digits."""
        arith = _Arith(max(dps, 20))
        with mpmath.workdps(arith.dps):
            segments = _Segmenter(self.rho, self.EI, arith, self.L).segments(self.a, self.b)
            end, _, _ = _converged(lambda M: _step_basis(segments, arith, self.N, M), self.N, segments, arith,
                                   arith.dps, f" on [{float(self.a):g}, {float(self.b):g}]")
            return [[[+end[n, r, j] for r in range(4)] for j in range(4)] for n in range(self.N + 1)]


def _step_basis(segments, arith, N, M):
    """_step_all for the four basis columns j (state e_j at the start for n = 0, zero above): every
    order n, n = 0 included, by the same chain of integrals (n = 0 with a zero source)."""
    state = arith.zeros((N + 1, 4, 4))  # [n, row, column j]
    for j in range(4):
        state[0, j, j] = arith.number(1)
    worst = 0.0
    for seg in segments:
        series = arith.zeros((N + 1, M + 1, 4))
        new_state = arith.zeros((N + 1, 4, 4))
        for n in range(N + 1):
            source = _banded_product(seg.rho, series[n - 1]) if n else arith.zeros((M + 1, 4))
            series[n], tail = _one_order(seg, source, state[n], new_state[n])
            worst = max(worst, tail)
        state = new_state
    return state, worst


def _taylor_segments(beam: Beam, arith: _Arith) -> list[_Segment]:
    """Taylor segments over [0, L]: every beam segment boundary and every attachment is a boundary
    (the profiles jump there, or the shear and moment do), each interval fitted with its own
    segment's profiles."""
    cuts = sorted({s.start for s in beam.segments} | {s.end for s in beam.segments} | {a.at for a in beam.masses})
    masses = {a.at: a for a in beam.masses}
    out = []
    for a, b in zip(cuts, cuts[1:]):
        piece = next(i for i, s in enumerate(beam.segments) if s.start <= a < s.end)
        seg = beam.segments[piece]
        parts = _Segmenter(seg.rho, seg.EI, arith, beam.L).segments(a, b)
        for part in parts:
            part.piece = piece
        if a in masses:
            parts[0].jump = (arith.rational(masses[a].m), arith.rational(masses[a].J))
        out += parts
    return out


MAX_ORDER_ROUNDS = 8
TAIL_TERMS = 4  # the last terms of each truncated series that must be negligible


def _one_order(seg, source, start, end):
    """One order across a segment, for every column at once: the chain of four integrals of
    (EI f'')'' = -source from the start state (rows f, f', EI f'', (EI f'')'), as in _step_all and
    _step_basis. Writes the end state into ``end``; returns the series of f and the largest share of
    the last TAIL_TERMS terms in any of the four series (relative to the sum of its terms' magnitudes)."""
    h = seg.h
    shear = _integrate(source, -h, start[3])
    moment = _integrate(shear, h, start[2])
    slope = _integrate(_banded_product(seg.a, moment), h, start[1])
    f = _integrate(slope, h, start[0])
    worst = 0.0
    for row, part in enumerate((f, slope, moment, shear)):
        end[row] = part.sum(axis=0)
        mags = np.abs(part)
        total = mags.sum(axis=0)
        last = mags[-TAIL_TERMS:].sum(axis=0)
        for col in range(part.shape[1]):
            if total[col] > 0:
                worst = max(worst, float(last[col] / total[col]))
    return f, worst


def _step_all(beam, segments, arith, N, M):
    """Step all g_k, h_k across the segments with Taylor order M; the largest size of the last
    TAIL_TERMS terms (times sigma^n at sigma = 1) of any series, relative to the sum of its
    terms' magnitudes, is returned with the end state."""
    one = arith.number(1)
    # state at x = 0 per k: [f, f', EI f'', (EI f'')'] for columns g, h (paper's initial conditions)
    state = arith.zeros((N + 1, 4, 2))
    state[0, 0, 0] = one
    if N >= 1:
        state[1, 3, 0] = -arith.rational(beam.m)
        state[1, 2, 1] = arith.rational(beam.J)
    worst = 0.0
    for seg in segments:
        if seg.jump is not None:  # an attachment: jumps like the tip's, from the functions of order k-1 there
            m, J = seg.jump
            state = state.copy()
            state[1:, 3] = state[1:, 3] - m * state[:-1, 0]
            state[1:, 2] = state[1:, 2] + J * state[:-1, 1]
        series = arith.zeros((N + 1, M + 1, 2))
        h = seg.h
        series[0, 0, 0] = one
        series[0, 0, 1], series[0, 1, 1] = seg.x0, h  # h_0 = x
        new_state = arith.zeros((N + 1, 4, 2))
        new_state[0, 0, 0], new_state[0, 0, 1], new_state[0, 1, 1] = one, seg.x0 + h, one
        for k in range(1, N + 1):
            series[k], tail = _one_order(seg, _banded_product(seg.rho, series[k - 1]), state[k], new_state[k])
            worst = max(worst, tail)
        seg.series = series
        state = new_state
    return state, worst


def ode_residual(num: TaylorGeneratingFunctions, beam: Beam, samples=(0.35, 0.7, 1.0)) -> float | None:
    """Largest relative residual of (EI f_k'')'' + rho f_(k-1) = 0 for every g_k, h_k (k >= 1) at a few
    points of every segment, from the Taylor series and the TRUE profiles (not their interpolants).

    None when a profile is a callable (no derivatives of EI to check with). A value near the
    precision means the interpolants, the Taylor order and the stepping hold; it can fail."""
    if any(s.rho.expr is None or s.EI.expr is None for s in beam.segments):
        return None
    mp = num.dps is not None
    ctx = mpmath.workdps(num.dps) if mp else _NoContext()
    worst = 0.0
    with ctx:
        module = "mpmath" if mp else "math"
        pieces = [(sp.lambdify(x, s.rho.expr, module), [sp.lambdify(x, sp.diff(s.EI.expr, x, q), module)
                                                        for q in range(3)]) for s in beam.segments]
        conv = mpmath.mpf if mp else float
        floor = 0 if mp else 1e-250
        for seg in num.segments:
            rho, EI = pieces[seg.piece]
            c = seg.series  # (N+1, M+1, 2)
            h = conv(seg.h)
            M = c.shape[1] - 1
            for sigma in samples:
                sg = conv(sigma)
                xv = conv(seg.x0) + h * sg
                powers = [sg**n for n in range(M + 1)]
                ders = []  # d^q/dx^q f at xv for q = 0, 2, 3, 4: arrays (N+1, 2)
                for q in (0, 2, 3, 4):
                    w = [math.perm(n, q) * powers[n - q] if n >= q else 0 for n in range(M + 1)]
                    w = np.array(w, dtype=object if mp else float)
                    ders.append(np.tensordot(c, w, axes=([1], [0])) / h**q)
                f0, f2, f3, f4 = ders
                r, e0, e1, e2 = conv(rho(xv)), conv(EI[0](xv)), conv(EI[1](xv)), conv(EI[2](xv))
                for k in range(1, num.N + 1):
                    for fam in range(2):
                        lhs = [e2 * f2[k, fam], 2 * e1 * f3[k, fam], e0 * f4[k, fam], r * f0[k - 1, fam]]
                        scale = sum(abs(v) for v in lhs)
                        if scale > floor:  # float64 terms near underflow carry no digits to check
                            worst = max(worst, float(abs(sum(lhs)) / scale))
    return worst


class _NoContext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

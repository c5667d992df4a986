"""Independent references for the tests (no code shared with the package's algorithms).

`taylor_reference` integrates the generating-function ODEs for POLYNOMIAL rho and
EI with a textbook Taylor-series method at high precision: uniform steps, exact
rational Taylor shifts of rho and EI at each step, and division by the EI
series (the package instead interpolates 1/EI on adaptive segments). It returns
g_k(L), g_k'(L), h_k(L), h_k'(L) as mpmath numbers.
"""

from __future__ import annotations

import mpmath
import sympy as sp

X = sp.Symbol("x", real=True)
S = sp.Symbol("s")


def _shifted(poly_expr, x0, h, dps):
    """Exact Taylor coefficients of p(x0 + h s) in s, as mpf."""
    coeffs = sp.Poly(sp.expand(poly_expr.subs(X, x0 + h * S)), S).all_coeffs()[::-1]
    with mpmath.workdps(dps):
        return [mpmath.mpf(sp.Rational(c).p) / int(sp.Rational(c).q) for c in coeffs]


def _mul(a, b, M):
    out = [mpmath.mpf(0)] * M
    for i, ai in enumerate(a):
        if ai == 0:
            continue
        for j in range(M - i):
            out[i + j] += ai * b[j]
    return out


def _div(num, den, M):
    q = [mpmath.mpf(0)] * M
    for n in range(M):
        acc = num[n]
        for j in range(1, min(n, len(den) - 1) + 1):
            acc -= den[j] * q[n - j]
        q[n] = acc / den[0]
    return q


def _integrate(series, h, start, M):
    return [start] + [series[n - 1] * h / n for n in range(1, M)]


def taylor_reference(rho, EI, L, m, J, N, dps=70, steps=40, tail=60):
    """(g_L, dg_L, h_L, dh_L) lists for k = 0..N; rho, EI sympy polynomials in x, L, m, J rationals."""
    L, m, J = sp.Rational(L), sp.Rational(m), sp.Rational(J)
    M = 4 * N + tail
    with mpmath.workdps(dps):
        zero = mpmath.mpf(0)
        # state[k][fam] = [f, f', EI f'', (EI f'')'] at the current x; fam 0 = g, 1 = h
        state = [[[zero] * 4 for _ in range(2)] for _ in range(N + 1)]
        state[0][0] = [mpmath.mpf(1), zero, zero, zero]
        state[0][1] = [zero, mpmath.mpf(1), zero, zero]
        if N >= 1:
            state[1][0][3] = -mpmath.mpf(m.p) / int(m.q)
            state[1][1][2] = mpmath.mpf(J.p) / int(J.q)
        h = L / steps
        hm = mpmath.mpf(h.p) / int(h.q)
        for i in range(steps):
            x0 = h * i
            r = _shifted(rho, x0, h, dps)
            e = _shifted(EI, x0, h, dps)
            prev = [[mpmath.mpf(1)] + [zero] * (M - 1),
                    [mpmath.mpf(x0.p) / int(x0.q), hm] + [zero] * (M - 2)]
            new = [[[zero] * 4 for _ in range(2)] for _ in range(N + 1)]
            new[0][0] = [mpmath.mpf(1), zero, zero, zero]
            new[0][1] = [mpmath.mpf((x0 + h).p) / int((x0 + h).q), mpmath.mpf(1), zero, zero]
            for k in range(1, N + 1):
                cur = []
                for fam in range(2):
                    f0, d0, mo0, v0 = state[k][fam]
                    shear = _integrate([-c for c in _mul(r, prev[fam], M)], hm, v0, M)
                    moment = _integrate(shear, hm, mo0, M)
                    slope = _integrate(_div(moment, e, M), hm, d0, M)
                    value = _integrate(slope, hm, f0, M)
                    new[k][fam] = [mpmath.fsum(p) for p in (value, slope, moment, shear)]
                    cur.append(value)
                prev = cur
            state = new
        return ([state[k][0][0] for k in range(N + 1)], [state[k][0][1] for k in range(N + 1)],
                [state[k][1][0] for k in range(N + 1)], [state[k][1][1] for k in range(N + 1)])


def c_from(values, dps=70):
    """c_l = sum_{j+k=l} g_k h_j' - h_k g_j' from boundary values."""
    g, dg, hh, dh = values
    with mpmath.workdps(dps):
        return [mpmath.fsum(g[k] * dh[l - k] - hh[k] * dg[l - k] for k in range(l + 1)) for l in range(len(g))]


def rel_digits(a, b) -> float:
    """Number of agreeing significant digits of a and b (inf if equal)."""
    if a == b:
        return float("inf")
    return float(-mpmath.log10(abs(a - b) / max(abs(a), abs(b))))

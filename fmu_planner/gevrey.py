"""The Gevrey step psi(t; T, s) of the paper (Section 4, eq. psi) and its
time derivatives of any order.

    psi(t)  = 1 - int_0^t psi0 / int_0^T psi0,
    psi0(t) = exp(-[(1 - t/T) t/T]^(-1/(s-1)))   on (0, T), 0 at the ends,

so psi(0) = 1, psi(T) = 0 and every derivative vanishes at both ends.

Numerics, in the scaled time tau = t/T (psi^(k)(t) = T^-k d^k psi/dtau^k):

* psi0 is replaced by g(tau) = psi0 * exp(4^sigma), sigma = 1/(s-1), i.e.
  g = exp(-E) with E = 4^sigma ((4u)^-sigma - 1) >= 0, u = tau(1-tau).
  The literal psi0 peaks at exp(-4^sigma) and underflows for s < ~1.25; the
  factor cancels in psi.  E is evaluated without cancellation: through
  log1p(-(1-2tau)^2) near the middle, log(4 tau (1-tau)) near the ends.
* psi^(k+1) = -g^(k) / (T^(k+1) J), J = int_0^1 g.  The Taylor coefficients
  of g are computed by truncated power series arithmetic (symbolic.tps) in a
  local variable h, tau = tau0 + rho*h, with rho a power of two of the size of
  the interval over which E changes by O(1).  The coefficients in h then stay
  O(1) however close tau0 is to an end, and the huge factors exp(-E0) and
  rho^-k are applied exactly as a binary exponent (ldexp) at the very end: a
  value is 0 only where the true value underflows.
* psi itself needs int_0^tau g to full precision: Gauss-Legendre on panels
  whose ends are level sets of E (E changes by at most _DELTA_E per panel, so
  g is tame on each panel's Bernstein ellipse), cumulative panel sums cached
  per GevreyStep, and the symmetry psi(1-tau) = 1 - psi(tau) so that only
  integrals over [0, tau <= 1/2] are ever formed.
"""

import functools
import math

import mpmath
import numpy as np

from flatbeam.common.checks import in_range, positive, whole_number
from flatbeam.common.errors import InputError
from flatbeam.symbolic import tps

__all__ = ["GevreyStep", "gevrey_step"]

# 20-point Gauss-Legendre per panel: with E changing by at most _DELTA_E per
# panel this is converged to rounding (checked against mpmath.quad)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(20)
_DELTA_E = 4.0     # max change of the exponent E over one quadrature panel
_E_MAX = 760.0     # exp(-E) < 1e-330 beyond: the integral is 0 in double
# Beyond this exponent every derivative of any practical order underflows to
# 0 (its magnitude is ~exp(-E) * E^(2k)); cutting there keeps the series
# arithmetic finite for points arbitrarily close to the ends.
_E_CUT = 1e15
# Narrowest transition (in units of T) accepted; s -> 1 makes it arbitrarily
# narrow, first unresolvable in double precision, then 4^sigma overflows.
_LOG2_MIN_WIDTH = -40


def _check_T_s(T, s):
    """T and s validated and as floats."""
    return positive("T", T), in_range("s", s, 1, 2, open_low=True, open_high=True)


class GevreyStep:
    """psi(t; T, s) with its normalising integral cached.

    T > 0 is the transition time, s in (1, 2) the Gevrey order.  Attribute
    ``integral`` is the scaled normalising integral J = int_0^1 g(tau) dtau,
    i.e. int_0^T psi0 dt = T * J * exp(-4^(1/(s-1))).
    """

    def __init__(self, T, s):
        self.T, self.s = _check_T_s(T, s)
        self._sigma = 1.0 / (self.s - 1.0)
        # Near tau = 1/2, E ~ sigma 4^(sigma+1) (tau - 1/2)^2: the transition
        # has a width of about (sigma 4^(sigma+1))^(-1/2), which double
        # precision cannot resolve as s -> 1.
        log2_width = -0.5 * (math.log2(self._sigma) + 2 * (self._sigma + 1))
        if log2_width < _LOG2_MIN_WIDTH:
            raise InputError(
                f"s = {s!r} is too close to 1: the step would rise within "
                f"2^{log2_width:.0f} T of T/2, which double precision cannot "
                f"resolve; s must be in (1, 2) with a transition width of at "
                f"least 2^{_LOG2_MIN_WIDTH} T (s >= 1.03 is always fine)")
        self._peak = 4.0 ** self._sigma   # E = peak * ((4u)^-sigma - 1)
        self._build_panels()
        self._constants_cache = (np.zeros(0), np.zeros(0, dtype=np.int64))

    # -- the scaled integrand g = exp(-E) ------------------------------------

    def _exponent(self, tau, tau_c, delta):
        """E >= 0 at tau, given tau_c = 1 - tau and delta = 1 - 2 tau, each
        computed without cancellation by the caller."""
        w = delta * delta
        with np.errstate(divide="ignore", over="ignore"):
            # (np.where evaluates both branches: keep log1p's argument sane)
            log_4u = np.where(w < 0.5, np.log1p(-np.minimum(w, 0.5)),
                              np.log(4.0 * tau * tau_c))
            return self._peak * np.expm1(-self._sigma * log_4u)

    def _g_left(self, tau):
        """g at tau in [0, 1/2]."""
        return np.exp(-self._exponent(tau, 1.0 - tau, 1.0 - 2.0 * tau))

    def _build_panels(self):
        # Panel ends where E = _E_MAX, ..., 2*_DELTA_E, _DELTA_E, 0 on
        # (0, 1/2]: invert E for 4u = (1 + E/peak)^(-1/sigma), then
        # tau = 2u / (1 + sqrt(1 - 4u)).
        levels = np.arange(_E_MAX, 0.0, -_DELTA_E)
        log_4u = -np.log1p(levels / self._peak) / self._sigma
        u = 0.25 * np.exp(log_4u)
        tau = 2.0 * u / (1.0 + np.sqrt(-np.expm1(log_4u)))
        ends = [0.0]
        # split panels wider than half their distance from the singular end
        # point tau = 0, so that the singularity stays outside the ellipse
        for a, b in zip(tau, np.append(tau[1:], 0.5)):
            pieces = max(1, math.ceil((b - a) / (0.5 * a)))
            ends.extend(a + (b - a) * np.arange(pieces) / pieces)
        ends.append(0.5)
        self._ends = np.array(ends)
        panel = self._gauss(self._ends[:-1], self._ends[1:])
        self._cumulative = np.concatenate(([0.0], np.cumsum(panel)))
        self.integral = 2.0 * self._cumulative[-1]  # J = int_0^1 g

    def _gauss(self, a, b):
        """int_a^b g for arrays a <= b inside one panel each."""
        half = 0.5 * (b - a)
        nodes = (a + half) + half * _GL_X[:, None]
        return half * (_GL_W @ self._g_left(nodes))

    def _left_integral(self, tau):
        """int_0^tau g for tau in [0, 1/2]."""
        j = np.clip(np.searchsorted(self._ends, tau, side="right") - 1,
                    0, len(self._ends) - 2)
        return self._cumulative[j] + self._gauss(self._ends[j], tau)

    # -- public evaluation ---------------------------------------------------
    def transition_points(self) -> np.ndarray:
        """Scaled times tau in [0, 1] that resolve where psi changes (the quadrature panel ends,
        mirrored): a grid for sampling the step that cannot miss a sharp transition (s near 1)."""
        return np.unique(np.concatenate((self._ends, 1.0 - self._ends)))


    def derivatives(self, t, order):
        """psi^(k)(t) for k = 0..order, shape (order+1,) + shape(t).

        psi = 1 and all derivatives 0 for t <= 0; psi = 0 and all derivatives
        0 for t >= T.
        """
        order = whole_number("order", order, 0)
        t_in = np.asarray(t, dtype=np.float64)
        if not np.all(np.isfinite(t_in)):
            bad = t_in.flat[np.flatnonzero(~np.isfinite(t_in))[0]]
            raise InputError(
                f"t must be finite everywhere, got {float(bad)!r} (any finite "
                f"t is allowed: outside [0, T] psi keeps its end values)")
        t = t_in.ravel()
        T = self.T
        out = np.zeros((order + 1, t.size))
        out[0] = np.where(t <= 0.0, 1.0, 0.0)
        inside = (t > 0.0) & (t < T)
        ti = t[inside]
        # tau, 1 - tau and 1 - 2 tau from t directly: T - t and T - 2t are
        # exact where they matter (Sterbenz), unlike 1 - t/T.
        tau, tau_c, delta = ti / T, (T - ti) / T, (T - 2.0 * ti) / T
        out[0, inside] = self._psi(tau, tau_c)
        if order:
            exponent = self._exponent(tau, tau_c, delta)
            near = exponent <= _E_CUT
            idx = np.flatnonzero(inside)[near]
            out[1:, idx] = self._tail(tau[near] * tau_c[near], delta[near],
                                      exponent[near], order)
        return out.reshape((order + 1,) + t_in.shape)

    def _psi(self, tau, tau_c):
        left = tau <= 0.5
        psi = np.empty_like(tau)
        psi[left] = 1.0 - self._left_integral(tau[left]) / self.integral
        psi[~left] = self._left_integral(tau_c[~left]) / self.integral
        return psi

    def _tail(self, u0, delta, exponent, order):
        """psi^(k) for k = 1..order at points with u0 = tau(1-tau) > 0."""
        K = order - 1  # highest Taylor order of g needed
        sigma = self._sigma
        # rho = 2^-m <= u0 / (1 + sigma*v0).  Near an end dE/dtau ~
        # sigma*v0/u0, so over |h| <= 1 E changes by O(1) and its
        # h-coefficients stay bounded; rho < u0 also keeps h = 1 inside the
        # radius of convergence.  A power of two makes the rescaling exact.
        v0 = u0 ** -sigma
        m = np.frexp((1.0 + sigma * v0) / u0)[1]
        rho = np.ldexp(1.0, -m)
        # u(tau0 + rho h) = u0 + (1 - 2 tau0) rho h - rho^2 h^2, exactly
        u = np.zeros((K + 1, u0.size))
        u[0] = u0
        if K >= 1:
            u[1] = delta * rho
        if K >= 2:
            u[2] = -rho * rho
        # coefficients of g/g(tau0) = exp(-(v - v0)) in h, v = u^-sigma
        a = -tps.power(u, -sigma)
        a[0] = 0.0
        r = tps.exp(a)
        # g^(j)/j! = r_j exp(-E0) rho^-j, and
        # psi^(j+1) = -j! g^(j)/j! / (T^(j+1) J): combine mantissas, collect
        # all powers of two in one exponent, apply it once.
        r_mant, r_exp = np.frexp(r)
        e_int = np.floor(exponent / math.log(2.0))
        g0_mant = np.exp(-(exponent - e_int * math.log(2.0)))  # in (0.5, 1]
        c_mant, c_exp = self._constants(K)
        j = np.arange(K + 1)[:, None]
        mant = -r_mant * g0_mant * c_mant[:, None]
        # clipping keeps the exponent an int32; past +-1200 ldexp gives 0/inf
        # either way
        expo = np.clip(r_exp + m * j - e_int + c_exp[:, None], -1200, 1200)
        return np.ldexp(mant, expo.astype(np.int32))

    def _constants(self, K):
        """j! / (T^(j+1) J) for j = 0..K as (mantissa, binary exponent),
        correctly rounded (mpmath), so no factorial can overflow."""
        mant, expo = self._constants_cache
        if len(mant) <= K:
            with mpmath.workdps(30):
                T, J = mpmath.mpf(self.T), mpmath.mpf(self.integral)
                pairs = [mpmath.frexp(mpmath.factorial(j) / (T ** (j + 1) * J))
                         for j in range(K + 1)]
            mant = np.array([float(f) for f, _ in pairs])
            expo = np.array([e for _, e in pairs], dtype=np.int64)
            self._constants_cache = (mant, expo)
        return mant[:K + 1], expo[:K + 1]


@functools.lru_cache(maxsize=32)
def _cached_step(T, s):
    return GevreyStep(T, s)


def gevrey_step(t, T, s, order):
    """psi^(k)(t; T, s) for k = 0..order, shape (order+1,) + shape(t).

    Same as GevreyStep(T, s).derivatives(t, order), with the GevreyStep of
    recent (T, s) pairs cached."""
    return _cached_step(*_check_T_s(T, s)).derivatives(t, order)

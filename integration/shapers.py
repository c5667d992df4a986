"""Input shapers for one undamped mode: the classical baselines the flat plans are compared with.

A shaper is a train of impulses A_i at times t_i (sum A_i = 1, A_i >= 0); convolving a move with it
multiplies the spectrum of the move by A(omega) = sum A_i exp(-i omega t_i), so a mode at omega is
left with |A(omega)| of the vibration the unshaped move leaves: the "percentage vibration"
V(omega) = |A(omega)|. The plant is undamped, so each shaper here is its undamped (zeta = 0) form,
with tau = 2 pi / omega the period of the mode it is designed for:

- ZV: 1/2, 1/2 at 0, tau/2; ZVD: binomial 1/4, 1/2, 1/4 at 0, tau/2, tau; ZVDD: 1/8, 3/8, 3/8, 1/8
  (V = |cos(pi r / 2)|^n, r = omega / omega_design, n = 1, 2, 3);
- MZV: three impulses tau/3 apart that zero V at omega (equal thirds when undamped, duration 2 tau/3);
- EI (extra-insensitive, Singhose 1994): (1 + V)/4, (1 - V)/2, (1 + V)/4 at 0, tau/2, tau: V(omega)
  = Vtol at the design frequency and zero at two frequencies on either side;
- 2-hump EI: A_1 = A_4 = (3 X^2 + 2 X + 3 Vtol^2) / (16 X), A_2 = A_3 = 1/2 - A_1 at 0, tau/2, tau,
  3 tau/2, X = (Vtol^2 (sqrt(1 - Vtol^2) + 1))^(1/3);
- SI (specified insensitivity, Singhose 1996): the shortest train with V <= Vtol over a given band
  [omega_lo, omega_hi]: a linear programme over non-negative impulses on a fine time grid (V at
  ``SI_FREQUENCIES`` points of the band, |.| by a polygon), the duration bisected.

``SHAPERS`` is the registry: name -> function(omega, **options) -> Shaper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse

from flatbeam.common.errors import InputError
from flatbeam.fmu_planner.robust import polygon_rows

VTOL = 0.05  # the EI family's and SI's tolerable vibration (5 %)
SI_FREQUENCIES = 41  # points of the SI band where V <= Vtol is imposed
SI_STEP = 1 / 400  # SI impulse times on a grid of this many periods (of the band's centre)
SI_SIDES = 64  # polygon sides of |A| <= Vtol in SI's programme (0.1 % too strict)


@dataclass(frozen=True)
class Shaper:
    """Impulses ``amplitudes`` at ``times`` (s): a convex combination of delayed copies of a move."""

    name: str
    amplitudes: np.ndarray
    times: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def vibration(self, omega) -> np.ndarray:
        """V(omega) = |sum A_i exp(-i omega t_i)|: the share of a mode's vibration left after shaping."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        return np.abs(np.exp(-1j * np.outer(omega, self.times)) @ self.amplitudes)


def _period(omega: float) -> float:
    if not (isinstance(omega, (int, float)) and math.isfinite(omega) and omega > 0):
        raise InputError(f"omega = {omega!r}: must be a finite frequency > 0 (rad/s)")
    return 2 * math.pi / float(omega)


def _train(name: str, amplitudes, periods, omega: float) -> Shaper:
    return Shaper(name, np.asarray(amplitudes, dtype=float), np.asarray(periods, dtype=float) * _period(omega))


def zv(omega: float) -> Shaper:
    return _train("ZV", [1 / 2, 1 / 2], [0, 1 / 2], omega)


def zvd(omega: float) -> Shaper:
    return _train("ZVD", [1 / 4, 1 / 2, 1 / 4], [0, 1 / 2, 1], omega)


def zvdd(omega: float) -> Shaper:
    return _train("ZVDD", [1 / 8, 3 / 8, 3 / 8, 1 / 8], [0, 1 / 2, 1, 3 / 2], omega)


def mzv(omega: float) -> Shaper:
    return _train("MZV", [1 / 3, 1 / 3, 1 / 3], [0, 1 / 3, 2 / 3], omega)


def _vtol(vtol) -> float:
    if not (isinstance(vtol, (int, float)) and 0 < vtol < 1):
        raise InputError(f"vtol = {vtol!r}: must be a vibration share in (0, 1), e.g. 0.05")
    return float(vtol)


def ei(omega: float, vtol: float = VTOL) -> Shaper:
    v = _vtol(vtol)
    return _train("EI", [(1 + v) / 4, (1 - v) / 2, (1 + v) / 4], [0, 1 / 2, 1], omega)


def ei2(omega: float, vtol: float = VTOL) -> Shaper:
    v = _vtol(vtol)
    X = (v**2 * (math.sqrt(1 - v**2) + 1)) ** (1 / 3)
    a1 = (3 * X**2 + 2 * X + 3 * v**2) / (16 * X)
    return _train("2-hump EI", [a1, 0.5 - a1, 0.5 - a1, a1], [0, 1 / 2, 1, 3 / 2], omega)


def si(omega_lo: float, omega_hi: float, vtol: float = VTOL) -> Shaper:
    """The shortest impulse train (on a grid of SI_STEP periods) with V <= vtol over [omega_lo, omega_hi]."""
    v = _vtol(vtol)
    if not (_period(omega_lo) and _period(omega_hi) and omega_lo < omega_hi):
        raise InputError(f"SI band = [{omega_lo!r}, {omega_hi!r}]: must satisfy 0 < low < high")
    band = np.linspace(omega_lo, omega_hi, SI_FREQUENCIES)
    dt = SI_STEP * _period(0.5 * (omega_lo + omega_hi))
    lo, hi = 0, int(round(1 / SI_STEP))  # a ZVD-length train; grow until feasible
    while _si_weights(band, dt, hi, v) is None:
        lo, hi = hi, 2 * hi
        if hi > 64 / SI_STEP:
            raise InputError(f"SI band = [{omega_lo:g}, {omega_hi:g}]: no train up to 64 periods meets vtol = {v:g}")
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _si_weights(band, dt, mid, v) is None:
            lo = mid
        else:
            hi = mid
    amps = _si_weights(band, dt, hi, v)
    keep = amps > 1e-9  # the programme's basic solution: a few impulses, the rest zero
    return Shaper("SI", amps[keep] / amps[keep].sum(), dt * np.flatnonzero(keep))


def _si_weights(band: np.ndarray, dt: float, steps: int, vtol: float):
    """Impulses at 0, dt, ..., steps dt with sum 1, >= 0, and |A(omega)| <= vtol on the band; None if none."""
    t = dt * np.arange(steps + 1)
    rows = [polygon_rows(np.cos(w * t), -np.sin(w * t), SI_SIDES) for w in band]
    A_ub = np.vstack([r for r, _ in rows])
    b_ub = np.full(A_ub.shape[0], vtol * rows[0][1])  # the polygon inside the circle of radius vtol
    res = scipy.optimize.linprog(np.zeros(t.size), A_ub=scipy.sparse.csr_array(A_ub), b_ub=b_ub,
                                 A_eq=np.ones((1, t.size)), b_eq=[1.0], bounds=(0, None), method="highs")
    return res.x if res.status == 0 else None


SHAPERS = {"ZV": zv, "ZVD": zvd, "ZVDD": zvdd, "MZV": mzv, "EI": ei, "2-hump EI": ei2}


def shaper(name: str, omega: float, **options) -> Shaper:
    """The named shaper of the registry for the mode at omega (rad/s); SI needs :func:`si` (a band)."""
    if name not in SHAPERS:
        raise InputError(f"shaper = {name!r}: must be one of {', '.join(SHAPERS)} (or SI through si())")
    return SHAPERS[name](omega, **options)

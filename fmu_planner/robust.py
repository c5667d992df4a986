"""Plans that survive model error: the ``[robust]`` table.

An exact plan is exact for the model it was made for. The residual of a linear plant after a
rest-to-rest move is set by the spectrum of the cart motion at the plant's natural frequencies;
for a flat plan that spectrum is

    F(omega) = C(-omega^2) P(omega),   C(lambda) = sum_l c_l lambda^l,

and C vanishes at every natural frequency of the nominal beam (its roots are -omega_k^2). A plant
whose first frequency is off by d omega is left with a residual proportional to
C'(-omega_1^2) 2 omega_1 d omega P(omega_1): first order in the error. A robust plan also zeroes
P at chosen frequencies (fmu_planner.shaped: two linear equalities per frequency on the weights
of the shaped flat output):

- the nominal omega_1 (points = 1): F has a double zero there, the residual is second order in
  d omega (the flat analogue of a ZV shaper, on top of the exact cancellation of every mode);
- the first frequencies of the beams at both ends of each range (points = 2), or both ends and
  the nominal one (points = 3, the default): F vanishes at three frequencies spanning the range,
  so a plant anywhere in it is left with a residual of the order of the product of the distances
  to the three zeros.

Table keys (all optional; each a relative half-range, e.g. m = 0.1 for +-10 % tip mass):
``m``, ``J``, ``EI``, ``rho``, ``L``; ``points`` (1, 2 or 3) and ``modes`` (how many modes get the
extra zeros, default 1).

The perturbed frequencies are the roots of the perturbed beam's own C(lambda), computed from its
generating functions (the symbolic layer): no plant model is needed here.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import mpmath
import numpy as np
import sympy as sp

from flatbeam.common.errors import PlanError
from flatbeam.symbolic.beam import Beam, load_toml, reject_unknown_keys
from flatbeam.symbolic.generating import generating_functions

PARAMETERS = ("m", "J", "EI", "rho", "L")
ROBUST_KEYS = PARAMETERS + ("points", "modes")


@dataclass
class Robust:
    ranges: dict[str, float] = field(default_factory=dict)
    points: int = 3
    modes: int = 1

    def __post_init__(self):
        for name, value in self.ranges.items():
            if name not in PARAMETERS:
                raise PlanError(f"robust.{name}: unknown parameter; allowed: {', '.join(PARAMETERS)}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 0.9:
                raise PlanError(f"robust.{name} = {value!r}: must be a relative half-range in (0, 0.9), "
                                "e.g. 0.1 for +-10 %")
        if self.points not in (1, 2, 3) or isinstance(self.points, bool):
            raise PlanError(f"robust.points = {self.points!r}: must be 1 (nominal), 2 (range ends) or 3 (both)")
        if isinstance(self.modes, bool) or not isinstance(self.modes, int) or not 1 <= self.modes <= 5:
            raise PlanError(f"robust.modes = {self.modes!r}: must be a whole number in [1, 5]")

    @classmethod
    def from_mapping(cls, table: dict) -> Robust:
        reject_unknown_keys(table, ROBUST_KEYS, "robust", PlanError)
        ranges = {k: v for k, v in table.items() if k in PARAMETERS}
        if not ranges:
            raise PlanError(f"[robust] names no parameter: give at least one of {', '.join(PARAMETERS)}")
        return cls(ranges=ranges, points=table.get("points", 3), modes=table.get("modes", 1))


def load_robust(path: str | Path) -> Robust | None:
    data = load_toml(path)
    return Robust.from_mapping(data["robust"]) if "robust" in data else None


def perturbed(beam: Beam, **factors: float) -> Beam:
    """The beam with m, J, L multiplied and rho, EI scaled by the given factors (1 = unchanged)."""
    for name in factors:
        if name not in PARAMETERS:
            raise PlanError(f"parameter {name!r}: must be one of {', '.join(PARAMETERS)}")
    for name, f in factors.items():
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0:
            raise PlanError(f"factor for {name} = {f!r}: must be a finite number > 0")

    def rational(f):
        return sp.Rational(repr(float(f)))

    def profile(p, f):
        if f == 1:
            return p.expr if p.expr is not None else p.callable
        if p.expr is not None:
            return rational(f) * p.expr
        return lambda xs, _p=p, _f=float(f): _f * _p(xs)

    L = beam.L * rational(factors.get("L", 1.0))
    rho, EI = profile(beam.rho, factors.get("rho", 1.0)), profile(beam.EI, factors.get("EI", 1.0))
    return Beam(L=L, m=beam.m * rational(factors.get("m", 1.0)), J=beam.J * rational(factors.get("J", 1.0)),
                rho=rho, EI=EI)


def natural_frequencies(beam: Beam, count: int = 1, N: int = 20, gf=None) -> np.ndarray:
    """The lowest natural angular frequencies (rad/s) of the clamped beam: roots of C(-omega^2)."""
    gf = gf or generating_functions(beam, N=N, digits=30)
    c = gf.coefficients().input
    with mpmath.workdps(gf.working_dps):
        def C(omega):
            lam = -mpmath.mpf(omega) ** 2
            return mpmath.fsum(c[l] * lam**l for l in range(len(c)))

        # the roots grow like k^2: scan on a geometric grid from below the first
        roots, grid = [], np.geomspace(1e-3, 1e5, 4000) / math.sqrt(abs(float(c[1])) or 1.0)
        prev = C(grid[0])
        for a, b in itertools.pairwise(grid):
            cur = C(b)
            if prev * cur < 0:
                roots.append(float(mpmath.findroot(C, (a, b), solver="anderson")))
                if len(roots) == count:
                    break
            prev = cur
    if len(roots) < count:
        raise PlanError(f"found only {len(roots)} natural frequencies in the series' range of validity")
    return np.array(roots)


def robust_frequencies(beam: Beam, spec: Robust, N: int = 20) -> np.ndarray:
    """The frequencies at which a robust plan's flat-output spectrum must vanish."""
    freqs = []
    if spec.points in (1, 3):
        freqs.extend(natural_frequencies(beam, spec.modes, N))
    if spec.points in (2, 3):
        for name, half in spec.ranges.items():
            for f in (1 - half, 1 + half):
                freqs.extend(natural_frequencies(perturbed(beam, **{name: f}), spec.modes, N))
    return np.unique(np.round(np.array(freqs), 12))


def flat_output_spectrum(plan, omega, samples: int = 20001) -> np.ndarray:
    """P(omega) up to the factor 1/(i omega): int_0^T p'(t) exp(-i omega t) dt (trapezoid rule,
    spectrally accurate since p' is smooth with all derivatives zero at both ends)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    t = np.linspace(0.0, plan.T, samples)
    dp = plan.flat_output(t, 1)[1] / plan.T
    weights = np.full(samples, t[1] - t[0])
    weights[[0, -1]] *= 0.5
    return np.exp(-1j * np.outer(omega, t)) @ (weights * dp)


def robust_fastest(beam: Beam, start: float, end: float, limits, spec: Robust, s_values=(1.9,), w_values=(0.5,),
                   gf=None, **kw):
    """The shortest shaped plan within the limits whose spectrum vanishes at the robust frequencies."""
    from .shaped import shaped_fastest

    freqs = robust_frequencies(beam, spec)
    return shaped_fastest(beam, start, end, limits, s_values=s_values, w_values=w_values, gf=gf,
                          robust_frequencies=freqs, **kw), freqs

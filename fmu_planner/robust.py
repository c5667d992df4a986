"""Plans that survive model error: the ``[robust]`` table.

An exact plan is exact for the model it was made for. The residual of a linear undamped plant after
a rest-to-rest move is set by the spectrum V(omega) = int f'(t) exp(-i omega t) dt of the cart
velocity at the plant's own natural frequencies. With the tip series T(lambda) = sum_l tip_l lambda^l
and C(lambda) = sum_l c_l lambda^l of that plant (its tip w(0) = T(D^2) p when f = C(D^2) p), the
transfer function f -> tip is T(s^2) / C(s^2); its residue at s = i omega_k gives the amplitude of
mode k after the move,

    r_k = G_k |V(omega_k)|,   G_k = |T(-omega_k^2)| / (|C'(-omega_k^2)| omega_k^2),

and max |tip - end| after T lies between max_k r_k and sum_k r_k (the residual :func:`residual_bound`
reports is the sum). A flat plan made for the nominal beam has V(omega) = C_nom(-omega^2) P1(omega)
with P1 = int p' exp(-i omega t) dt, zero at the nominal frequencies and first order in their error.

Two designs:

- ``tolerance`` (m): the worst residual over the joint uncertainty box (every named parameter
  anywhere in its range at once) must stay below it. The box is sampled at its corners and an
  interior grid (``grid`` points per axis); each sample is a beam with its own frequencies and gains
  (roots of its own C, from the symbolic layer). The modes that get constraints are those whose
  potential residual (the plain step's, |A| = 1) exceeds MODE_SHARE of the tolerance somewhere in the
  box; the shaped programme (fmu_planner.shaped) bounds sum_k r_k <= tolerance at every design sample
  (linear rows: the residual is linear in the weights), and the result is checked on a finer grid
  (2 grid - 1 points per axis) with every mode of MAX_MODES; a violating sample joins the design.
- without ``tolerance``, zeros (the earlier design): P vanishes at the first frequency of the beam
  with each named parameter at the ends of its range (points = 2), at the nominal one (points = 1),
  or both (points = 3, the default).

Table keys (all optional; each range a relative half-range, e.g. m = 0.1 for +-10 % tip mass):
``m``, ``J``, ``EI``, ``rho``, ``L``; ``tolerance`` (m) and ``grid`` (2..7, default 3) for the
tolerance design; ``points`` (1, 2 or 3) and ``modes`` (1..5) for the zeros design.

No plant model is needed here: the frequencies and gains come from each sample beam's generating
functions. Beams that differ only in EI share them: EI x a maps C(lambda) to C(lambda / a) and
T likewise, so omega scales by sqrt(a) and G is unchanged.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import mpmath
import numpy as np

from flatbeam.common.errors import PlanError
from flatbeam.symbolic.beam import Beam, load_toml, reject_unknown_keys
from flatbeam.symbolic.generating import generating_functions

PARAMETERS = ("m", "J", "EI", "rho", "L")
ROBUST_KEYS = PARAMETERS + ("points", "modes", "tolerance", "grid")
MAX_MODES = 4  # modes whose residual the tolerance design checks (the higher ones are below 1e-6 of mode 1's)
MODE_SHARE = 0.02  # a mode whose potential residual stays below this share of the tolerance gets no rows


def _number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


@dataclass
class Robust:
    """The ``[robust]`` table: which beam parameters may be off, by how much, and how to plan for it.

    With a ``tolerance`` the plan's residual must stay below it over the joint box of every named
    parameter in its range (sampled at corners and a ``grid`` inside); without one the flat output's
    spectrum is zeroed at the first frequencies of the beam at the ranges' ends (``points``).
    ``Robust.from_mapping(table)`` reads a config's table.

    Parameters
    ----------
    ranges : dict of str to float
        Relative half-ranges of the parameters ``m``, ``J``, ``EI``, ``rho``, ``L``, each in (0, 0.9).
    points : int
        The zeros design: 1 a double zero at the nominal first frequency, 2 zeros at the ranges' ends,
        3 both.
    modes : int
        The zeros design: how many of the lowest modes get zeros.
    tolerance : float, optional
        The tolerance design: the largest residual (m) allowed anywhere in the box.
    grid : int
        Samples per axis of the design grid (the check grid has 2 grid - 1).
    """

    ranges: dict[str, float] = field(default_factory=dict)
    points: int = 3
    modes: int = 1
    tolerance: float | None = None  # m: worst residual over the joint box (the tolerance design)
    grid: int = 3  # samples per axis of the design grid (the check grid has 2 grid - 1)

    def __post_init__(self):
        for name, value in self.ranges.items():
            if name not in PARAMETERS:
                raise PlanError(f"robust.{name}: unknown parameter; allowed: {', '.join(PARAMETERS)}")
            if not _number(value) or not 0 < value < 0.9:
                raise PlanError(f"robust.{name} = {value!r}: must be a relative half-range in (0, 0.9), "
                                "e.g. 0.1 for +-10 %")
        if self.points not in (1, 2, 3) or isinstance(self.points, bool):
            raise PlanError(f"robust.points = {self.points!r}: must be 1 (nominal), 2 (range ends) or 3 (both)")
        if isinstance(self.modes, bool) or not isinstance(self.modes, int) or not 1 <= self.modes <= 5:
            raise PlanError(f"robust.modes = {self.modes!r}: must be a whole number in [1, 5]")
        if self.tolerance is not None and (not _number(self.tolerance) or self.tolerance <= 0):
            raise PlanError(f"robust.tolerance = {self.tolerance!r}: must be a finite residual > 0 (m)")
        if isinstance(self.grid, bool) or not isinstance(self.grid, int) or not 2 <= self.grid <= 7:
            raise PlanError(f"robust.grid = {self.grid!r}: must be a whole number in [2, 7]")

    @classmethod
    def from_mapping(cls, table: dict) -> Robust:
        reject_unknown_keys(table, ROBUST_KEYS, "robust", PlanError)
        ranges = {k: v for k, v in table.items() if k in PARAMETERS}
        if not ranges:
            raise PlanError(f"[robust] names no parameter: give at least one of {', '.join(PARAMETERS)}")
        if "tolerance" in table:
            for key in ("points", "modes"):
                if key in table:
                    raise PlanError(f"robust.{key} = {table[key]!r}: belongs to the zeros design, not with "
                                    "robust.tolerance (which chooses its own modes)")
        elif "grid" in table:
            raise PlanError(f"robust.grid = {table['grid']!r}: needs robust.tolerance")
        return cls(ranges=ranges, points=table.get("points", 3), modes=table.get("modes", 1),
                   tolerance=table.get("tolerance"), grid=table.get("grid", 3))

    def samples(self, per_axis: int) -> list[dict[str, float]]:
        """The joint box on a tensor grid of ``per_axis`` factors per parameter (corners included)."""
        axes = [[(name, float(f)) for f in np.linspace(1 - h, 1 + h, per_axis)] for name, h in self.ranges.items()]
        return [dict(point) for point in itertools.product(*axes)]


def load_robust(path: str | Path) -> Robust | None:
    """The [robust] table of a TOML file; None if there is none."""
    return robust_from_tables(load_toml(path))


def robust_from_tables(data: dict) -> Robust | None:
    """The schema of [robust] (a config's tables, parsed): None if there is no [robust] table."""
    return Robust.from_mapping(data["robust"]) if "robust" in data else None


def perturbed(beam: Beam, **factors: float) -> Beam:
    """The beam with m, J, L multiplied and rho, EI scaled by the given factors (1 = unchanged)."""
    for name in factors:
        if name not in PARAMETERS:
            raise PlanError(f"parameter {name!r}: must be one of {', '.join(PARAMETERS)}")
    for name, f in factors.items():
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0:
            raise PlanError(f"factor for {name} = {f!r}: must be a finite number > 0")

    return beam.scaled(**{name: float(f) for name, f in factors.items()})  # segments and attachments kept


def natural_frequencies(beam: Beam, count: int = 1, N: int = 20, gf=None) -> np.ndarray:
    """The lowest natural angular frequencies (rad/s) of the clamped beam: roots of C(-omega^2)."""
    gf = gf or generating_functions(beam, N=N, digits=30)
    c = gf.coefficients().input
    with mpmath.workdps(gf.working_dps):
        def C(omega):
            lam = -mpmath.mpf(omega) ** 2
            return mpmath.fsum(c[l] * lam**l for l in range(len(c)))

        # the roots grow like k^2: scan on a geometric grid from below the first; the signs in float64
        # first (one vectorised pass), each sign change confirmed and refined in mpmath
        roots, grid = [], np.geomspace(1e-3, 1e5, 4000) / math.sqrt(abs(float(c[1])) or 1.0)
        with np.errstate(over="ignore", invalid="ignore"):
            rough = np.polynomial.polynomial.polyval(-grid**2, np.array([float(v) for v in c]))
        for i in np.flatnonzero(np.sign(rough[:-1]) * np.sign(rough[1:]) <= 0):
            a, b = grid[i], grid[i + 1]
            if C(a) * C(b) < 0:
                roots.append(float(mpmath.findroot(C, (a, b), solver="anderson")))
                if len(roots) == count:
                    break
    if len(roots) < count:
        raise PlanError(f"found only {len(roots)} natural frequencies in the series' range of validity")
    return np.array(roots)


def _series(values, lam, derivative: bool = False):
    """sum_l v_l lam^l (or its lambda-derivative) in mpmath at the current precision."""
    if derivative:
        return mpmath.fsum(l * values[l] * lam ** (l - 1) for l in range(1, len(values)))
    return mpmath.fsum(v * lam**l for l, v in enumerate(values))


def series_modes(beam: Beam, count: int, N: int = 20, gf=None) -> tuple[np.ndarray, np.ndarray]:
    """(omega_k, G_k), k < count: the natural frequencies of the clamped beam and each mode's residual gain
    G_k = |T(-omega_k^2)| / (|C'(-omega_k^2)| omega_k^2) (module docstring: tip amplitude per |V(omega_k)|)."""
    gf = gf or generating_functions(beam, N=N, digits=30)
    omega = natural_frequencies(beam, count, N, gf=gf)
    co = gf.coefficients()
    with mpmath.workdps(gf.working_dps):
        gains = []
        for w in omega:
            lam = -mpmath.mpf(float(w)) ** 2
            gains.append(float(abs(_series(co.tip, lam)) / (abs(_series(co.input, lam, True)) * -lam)))
    return omega, np.array(gains)


def input_series_modulus(gf, omega) -> np.ndarray:
    """|C(-omega^2)| of the beam of ``gf`` at each omega (mpmath: the c_l cancel at the higher modes)."""
    c = gf.coefficients().input
    omega = np.asarray(omega, dtype=float)
    with mpmath.workdps(gf.working_dps):
        out = [float(abs(_series(c, -mpmath.mpf(float(w)) ** 2))) for w in omega.ravel()]
    return np.array(out).reshape(omega.shape)


@dataclass
class BoxModes:
    """Frequencies and residual gains of sample beams of an uncertainty box (one row per sample).

    ``gain``: tip amplitude of each mode per unit |V(omega)| (any cart motion); ``flat``: the same per
    unit |P1(omega)| = |int p' exp(-i omega t) dt| of a flat plan made for the nominal beam
    (gain |C_nom(-omega^2)|)."""

    samples: list[dict[str, float]]
    omega: np.ndarray  # (samples, modes), rad/s
    gain: np.ndarray
    flat: np.ndarray

    def residuals(self, velocity_spectrum) -> np.ndarray:
        """sum_k gain |V(omega_k)| per sample; ``velocity_spectrum``: omega array -> V, same shape."""
        return (self.gain * np.abs(velocity_spectrum(self.omega))).sum(axis=1)

    def flat_residuals(self, flat_spectrum) -> np.ndarray:
        """The same for a flat plan of the nominal beam from its P1 (e.g. :func:`flat_output_spectrum`)."""
        return (self.flat * np.abs(flat_spectrum(self.omega))).sum(axis=1)

    def subset(self, rows) -> BoxModes:
        rows = list(rows)
        return BoxModes([self.samples[i] for i in rows], self.omega[rows], self.gain[rows], self.flat[rows])


def box_modes(beam: Beam, samples, count: int = MAX_MODES, N: int = 20, nominal_gf=None) -> BoxModes:
    """:class:`BoxModes` of ``perturbed(beam, **sample)`` for each sample; beams that differ only in EI
    share one set of generating functions (omega x sqrt(a), G unchanged: module docstring)."""
    nominal_gf = nominal_gf or generating_functions(beam, N=N, digits=30)
    base: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
    omega, gain = [], []
    for sample in samples:
        rest = tuple(sorted((k, v) for k, v in sample.items() if k != "EI" and v != 1.0))
        if rest not in base:
            b = perturbed(beam, **dict(rest))
            # a sample beam's functions come from the nominal's code path at other m, J, L: the nominal's
            # own check of its two routes stands for them (half the box's cost)
            gf = nominal_gf if not rest else generating_functions(b, N=N, digits=30, verify=False)
            base[rest] = series_modes(b, count, N, gf=gf)
        w, g = base[rest]
        omega.append(w * math.sqrt(sample.get("EI", 1.0)))
        gain.append(g)
    omega, gain = np.array(omega), np.array(gain)
    return BoxModes(list(samples), omega, gain, gain * input_series_modulus(nominal_gf, omega))


@dataclass
class ResidualTarget:
    """The tolerance design's requirement: residual <= ``tolerance`` (m) at every sample of ``design``
    (the programme's rows) and, once a plan is found, at every sample of ``check`` (a finer grid)."""

    design: BoxModes
    check: BoxModes
    tolerance: float


def residual_target(beam: Beam, spec: Robust, nominal_gf=None) -> ResidualTarget:
    """The design grid (``spec.grid`` per axis: corners and interior) and the check grid (2 grid - 1)."""
    if spec.tolerance is None:
        raise PlanError("robust.tolerance: the tolerance design needs it")
    fine = box_modes(beam, spec.samples(2 * spec.grid - 1), nominal_gf=nominal_gf)
    coarse = set(map(_key, spec.samples(spec.grid)))
    design = fine.subset(i for i, s in enumerate(fine.samples) if _key(s) in coarse)
    return ResidualTarget(design=design, check=fine, tolerance=float(spec.tolerance))


def _key(sample: dict) -> tuple:
    return tuple(sorted((k, round(v, 12)) for k, v in sample.items()))


def polygon_rows(re: np.ndarray, im: np.ndarray, sides: int = 16) -> tuple[np.ndarray, float]:
    """Rows bounding the modulus of z = (re + i im) x by a linear variable u: cos t re x + sin t im x <=
    cos(pi/sides) u for ``sides`` angles t (returned as (rows, cos(pi/sides)): row x - c u <= 0).
    The polygon lies inside the circle of radius u, so the rows imply |z| <= u (at most 1/cos(pi/sides)
    too strict: 2 % at 16 sides)."""
    theta = 2 * math.pi * np.arange(sides) / sides
    return np.cos(theta)[:, None] * re[None, :] + np.sin(theta)[:, None] * im[None, :], math.cos(math.pi / sides)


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

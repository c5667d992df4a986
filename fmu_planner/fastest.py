"""The shortest transfer within given limits (``flatbeam plan --fastest``).

For the Gevrey-step plan the free choices are the duration T and the order s. For each s on a
grid over the configured range the shortest feasible T is bracketed and bisected until the
bracket is below 0.1 % of T or 1 ms, whichever is coarser; the best s of the grid is then
refined by golden-section search on T_min(s). Feasible means: the series converges (N auto)
and every limit holds for the continuous signals (fmu_planner.limits.check).

The returned T is the upper end of the final bracket, so the plan it describes is feasible;
its lower end was found infeasible. (Feasibility need not be monotone in T; the bracket is
therefore re-checked at 1 % below the result.)

A rest-to-rest move is searched on a screen (:class:`_Screen`): with p = p_T + (p_0 - p_T) psi(t/T),
every limited quantity is q(tau) = sum_l b_l T^(-2l-d) d^(2l+d)psi/dtau^(2l+d), so one table of the
step's derivatives per s gives q on the sample grid for every T by one matrix product, instead of a
plan and a continuous check per trial T. The screen decides the bracket (to SCREEN_TOL of T); the
result is then made and checked exactly (continuous peaks), T growing by 0.05 % until that check
holds (the grid's peaks lie below the continuous ones by far less). Other moves: a plan per trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from flatbeam.common.errors import PlanError
from flatbeam.symbolic.generating import generating_functions

from .flat_output import Constant
from .limits import ACTIVE_MARGIN, Feasibility, Limits, check
from .planner import AUTO_N_MAX, Transfer, make_plan

S_RANGE = (1.05, 1.95)
REL_TOL, ABS_TOL = 1e-3, 1e-3
SCREEN_TOL = 1e-4  # the screened bisection's resolution (relative): the active limit's margin stays below 0.1 %
T_MAX = 1000.0


@dataclass
class FastestResult:
    plan: object
    T: float
    s: float
    N: int
    report: Feasibility
    evaluations: int
    curve: list[tuple[float, float]]  # (s, T_min(s)) of every s tried

    @property
    def active(self) -> list[str]:
        """The limits at their bound: relative margin <= ACTIVE_MARGIN."""
        return self.report.active(ACTIVE_MARGIN)


def _resolution(T: float) -> float:
    return max(REL_TOL * T, ABS_TOL)


class _Search:
    def __init__(self, beam, transfer: Transfer, limits: Limits, gf, samples: int):
        self.beam, self.transfer, self.limits, self.gf, self.samples = beam, transfer, limits, gf, samples
        self.evaluations = 0

    def feasible(self, T: float, s: float):
        self.evaluations += 1
        try:
            plan = make_plan(self.beam, replace(self.transfer, T=T, s=s), gf=self.gf)
        except (PlanError, ValueError, FloatingPointError, OverflowError):
            return None
        with np.errstate(over="ignore", invalid="ignore"):
            try:
                report = check(plan, self.limits, self.samples)
            except ValueError:  # a non-finite signal: the series is unusable at this T
                return None
        return (plan, report) if report.ok else None

    def shortest(self, s: float, guess: float) -> tuple[float, object]:
        """(T_min, (plan, report)) for this s; (inf, None) if nothing up to T_MAX is feasible."""
        hi = guess
        found = self.feasible(hi, s)
        while found is None:
            hi *= 1.5
            if hi > T_MAX:
                return math.inf, None
            found = self.feasible(hi, s)
        lo = hi
        while True:
            lo = lo / 1.25
            if lo < 1e-3:
                return hi, found
            got = self.feasible(lo, s)
            if got is None:
                break
            hi, found = lo, got
        while hi - lo > _resolution(hi):
            mid = 0.5 * (lo + hi)
            got = self.feasible(mid, s)
            if got is None:
                lo = mid
            else:
                hi, found = mid, got
        return hi, found


class _Screen:
    """Rest-to-rest screening (module docstring): ``z(T, s)`` = max over the limits of the sampled peak / limit
    (inf where the series has not converged to the transfer's tol with AUTO_N_MAX terms)."""

    def __init__(self, transfer: Transfer, limits: Limits, gf, samples: int):
        from types import SimpleNamespace

        from .limits import quantities

        self.transfer, self.limits, self.samples = transfer, limits, samples
        self.T0 = 1.0 if transfer.T is None else float(transfer.T)  # the coefficients' reference duration
        probe = SimpleNamespace(coefficients=gf.coefficients(), N=min(gf.N, AUTO_N_MAX), T=self.T0)
        names = [n for n, _ in limits.items()]
        self.qs = quantities(probe, names, limits.cart_mass)
        self.top = max(2 * (len(b) - 1) + d for q in self.qs.values() for b, d in q.terms)
        self.p0, self.pT = float(transfer.p0.value), float(transfer.pT.value)
        self.tables: dict[float, list] = {}
        self.evaluations = 0

    def _table(self, s: float):
        """Per quantity and term: (d, b_l(T0) P_(2l+d)(tau) as rows), P the flat output's tau-derivatives."""
        if s not in self.tables:
            from .gevrey import GevreyStep, gevrey_step

            tau = np.union1d(np.linspace(0.0, 1.0, self.samples), GevreyStep(1.0, s).transition_points())
            P = (self.p0 - self.pT) * gevrey_step(tau, 1.0, s, self.top)
            P[0] += self.pT
            self.tables[s] = [[(d, b[:, None] * P[d::2][: len(b)]) for b, d in q.terms] for q in self.qs.values()]
        return self.tables[s]

    def z(self, T: float, s: float) -> float:
        self.evaluations += 1
        r = (self.T0 / T) ** (2 * np.arange(self.top // 2 + 2))
        worst = 0.0
        with np.errstate(over="ignore", invalid="ignore"):
            for (name, limit), terms in zip(self.limits.items(), self._table(s)):
                q = sum(r[: rows.shape[0]] @ rows / T**d for d, rows in terms)
                last = sum(np.abs(r[rows.shape[0] - 1] * rows[-1]).max() / T**d for d, rows in terms)
                if not np.all(np.isfinite(q)):
                    return math.inf
                if last > self.transfer.tol * max(np.abs(q).max(), 1e-300):  # the series has not converged
                    return math.inf
                if isinstance(limit, tuple):
                    lo, hi = limit
                    worst = max(worst, 1.0 + max(lo - q.min(), q.max() - hi) / (hi - lo))
                else:
                    worst = max(worst, float(np.abs(q).max()) / limit)
        return worst

    def shortest(self, s: float, guess: float) -> float:
        """The shortest T with z <= 1 at this s, bracketed like _Search.shortest (inf if none up to T_MAX)."""
        hi = guess
        while self.z(hi, s) > 1.0:
            hi *= 1.5
            if hi > T_MAX:
                return math.inf
        lo = hi
        while True:
            lo = lo / 1.25
            if lo < 1e-3:
                return hi
            if self.z(lo, s) > 1.0:
                break
            hi = lo
        while hi - lo > SCREEN_TOL * hi:
            mid = 0.5 * (lo + hi)
            if self.z(mid, s) > 1.0:
                lo = mid
            else:
                hi = mid
        return hi


def _exact(search: _Search, T: float, s: float):
    """(T, (plan, report)): the screened T, grown by 0.05 % steps until the exact check holds."""
    for _ in range(40):
        found = search.feasible(T, s)
        if found is not None:
            return T, found
        T *= 1.0005
    raise PlanError(f"the screened duration T = {T:.6g} s at s = {s:g} fails the exact limit check")


def fastest(beam, transfer: Transfer, limits: Limits, s_range: tuple[float, float] = S_RANGE,
            s_step: float = 0.1, samples: int = 2001, gf=None) -> FastestResult:
    """The shortest Gevrey-step plan, and its order s, within every limit (``plan --fastest --family gevrey``).

    For each s on a grid over ``s_range`` the shortest feasible T is bracketed and bisected to 0.1 % of T
    or 1 ms, whichever is coarser; the best s is then refined by golden-section search on T_min(s).
    Feasible means the series converges (N = "auto") and every limit holds for the continuous signals
    (:func:`flatbeam.check`). The returned T is the upper end of the final bracket, so its plan is feasible.

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam.
    transfer : flatbeam.Transfer
        The move; its start, end and tol are kept, its T and s are searched.
    limits : flatbeam.Limits
        At least one limit.
    s_range : (float, float)
        The Gevrey orders searched, 1 < min <= max < 2.
    s_step : float
        The spacing of the grid of s before the refinement.
    samples : int
        Grid points on [0, T] of each feasibility check before the peaks are refined.
    gf : GeneratingFunctions, optional
        Generating functions of ``beam`` computed before (enough terms for N = "auto").

    Returns
    -------
    FastestResult
        ``plan``, ``T``, ``s``, ``N``, the feasibility ``report``, ``active`` (the limits that bind),
        ``curve`` (s, T_min(s)) of every s tried and the number of ``evaluations``.

    Raises
    ------
    flatbeam.InputError
        No limit, a bad s range or step, or no feasible plan (a ``PlanError``).
    """
    if not limits:
        raise PlanError("--fastest needs at least one limit: add a [limits] table")
    lo_s, hi_s = (float(v) for v in s_range)
    if not (1 < lo_s <= hi_s < 2):
        raise PlanError(f"s range = [{lo_s}, {hi_s}]: must satisfy 1 < min <= max < 2")
    if not (s_step > 0 and math.isfinite(s_step)):
        raise PlanError(f"s step = {s_step!r}: must be a finite number > 0")
    if gf is None:
        gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    search = _Search(beam, transfer, limits, gf, samples)
    screen = None
    if isinstance(transfer.p0, Constant) and isinstance(transfer.pT, Constant):
        screen = _Screen(transfer, limits, gf, samples)

    def shortest(s, guess):
        if screen is None:
            return search.shortest(s, guess)
        return screen.shortest(s, guess), None

    grid = np.unique(np.r_[np.arange(lo_s, hi_s, s_step), hi_s])
    curve: dict[float, tuple[float, object]] = {}
    guess = transfer.T
    for s in grid[::-1]:  # large s first: the series converges most easily there
        T, found = shortest(float(s), guess)
        curve[float(s)] = (T, found)
        if math.isfinite(T):
            guess = T
    best_s = min(curve, key=lambda s: curve[s][0])
    if not math.isfinite(curve[best_s][0]):
        raise PlanError(f"no duration up to {T_MAX:g} s satisfies the limits for s in [{lo_s}, {hi_s}]")
    # golden-section refinement of s around the best grid point
    a, b = max(lo_s, best_s - s_step), min(hi_s, best_s + s_step)
    g = (math.sqrt(5) - 1) / 2

    def at(s):
        if s not in curve:
            curve[s] = shortest(s, curve[best_s][0])
        return curve[s][0]

    c, d = b - g * (b - a), a + g * (b - a)
    for _ in range(6 if b > a else 0):
        if at(c) <= at(d):
            b, d = d, c
            c = b - g * (b - a)
        else:
            a, c = c, d
            d = a + g * (b - a)
    best_s = min(curve, key=lambda s: curve[s][0])
    T, found = curve[best_s]
    if found is None:  # screened: the plan made and checked exactly
        T, found = _exact(search, T, best_s)
        curve[best_s] = (T, found)
    plan, report = found
    # the final report at the full sample density
    report = check(plan, limits, 4001)
    return FastestResult(plan=plan, T=T, s=best_s, N=plan.N, report=report,
                         evaluations=search.evaluations + (screen.evaluations if screen else 0),
                         curve=sorted((s, v[0]) for s, v in curve.items()))


def transfer_toml(transfer: Transfer, T: float, s: float, N: int | str) -> str:
    """A [transfer] table for the given T, s, N (other fields as in ``transfer``)."""
    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        return repr(float(v)) if isinstance(v, float) else str(v)

    start = transfer.start if isinstance(transfer.start, (int, float, str)) else repr(transfer.p0)
    end = transfer.end if isinstance(transfer.end, (int, float, str)) else repr(transfer.pT)
    lines = ["[transfer]", f"T = {value(float(T))}", f"s = {value(float(s))}", f"N = {value(N)}",
             f"start = {value(start)}", f"end = {value(end)}", f"tol = {value(float(transfer.tol))}"]
    return "\n".join(lines) + "\n"


def write_transfer(path: str | Path, transfer: Transfer, result: FastestResult) -> Path:
    """Write the fastest plan's [transfer] table (TOML) to path, atomically (its folder must exist)."""
    from flatbeam.common.files import atomic_write

    return atomic_write(path, transfer_toml(transfer, result.T, result.s, result.N), name="--write-transfer")


#: the flat-output families of :func:`fastest_plan`; "fastest" plans the other two and keeps the shorter
FAMILIES = ("fastest", "gevrey", "shaped")
SHAPED_S = 1.9  # the shaped family's Gevrey order (clamped into the s range)


@dataclass
class FastestPlan:
    """The fastest plan of :func:`fastest_plan`: ``plan``, its ``family`` and the result of every family
    searched (``results``: family -> FastestResult or ShapedResult; ``failures``: family -> why none)."""

    plan: object
    family: str
    results: dict
    failures: dict

    @property
    def T(self) -> float:
        return self.result.T

    @property
    def result(self):
        """The chosen family's own result (its report, active limits, curve, residual claim)."""
        return self.results[self.family]


def fastest_plan(beam, transfer: Transfer, limits: Limits, family: str = "fastest", robust=None,
                 s_range: tuple[float, float] = S_RANGE, gf=None) -> FastestPlan:
    """The shortest plan within every limit, of the fastest family by default (``flatbeam plan --fastest``).

    ``family = "fastest"`` (the default, as on the command line) plans the Gevrey step (:func:`fastest`) and
    the shaped superposition of short Gevrey steps (:func:`flatbeam.shaped_fastest` at s = 1.9 over three
    step widths) and keeps the shorter; "gevrey" or "shaped" plans that family alone. A ``robust`` table
    (:class:`flatbeam.Robust`) always gives a shaped plan: with a tolerance, the shortest plan whose residual
    stays below it over the uncertainty box; without, the spectrum zeros design. The Gevrey step alone where
    a shaped plan cannot be had: a move that does not start and end at rest, or no shaped plan within the
    limits (``failures`` says why).

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam.
    transfer : flatbeam.Transfer
        The move; its start, end and tol are kept, T and s are searched.
    limits : flatbeam.Limits
        At least one limit.
    family : {"fastest", "gevrey", "shaped"}
        The flat-output family.
    robust : flatbeam.Robust, optional
        The uncertainty to plan for (a shaped plan).
    s_range : (float, float)
        The Gevrey orders allowed, 1 < min <= max < 2 (the shaped family uses 1.9 clamped into it).
    gf : GeneratingFunctions, optional
        Generating functions of ``beam`` computed before.

    Returns
    -------
    FastestPlan
        ``plan``, ``T``, ``family`` (the one chosen), ``result`` (its own result: the feasibility
        report, ``active``, for a tolerance design the residual claim), ``results`` of every family searched.

    Raises
    ------
    flatbeam.InputError
        No limit, an unknown family, a shaped family for a move that is not rest-to-rest, or no feasible
        plan (a ``PlanError``).
    """
    from .shaped import is_rest_to_rest

    if family not in FAMILIES:
        raise PlanError(f"family = {family!r}: must be one of {', '.join(FAMILIES)}")
    if not limits:
        raise PlanError("--fastest needs at least one limit: add a [limits] table")
    if gf is None:
        gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    if robust is not None:
        family = "shaped"
    results, failures = {}, {}
    if family in ("fastest", "gevrey"):
        results["gevrey"] = fastest(beam, transfer, limits, s_range=tuple(s_range), gf=gf)
    if family in ("fastest", "shaped"):
        if not is_rest_to_rest(transfer):
            if family == "shaped":
                raise PlanError("the shaped flat output plans rest-to-rest moves: transfer.start and transfer.end "
                                "must be numbers")
            failures["shaped"] = "the move does not start and end at rest"
        else:
            try:
                results["shaped"] = _shaped(beam, transfer, limits, robust, s_range, gf)
            except PlanError as exc:
                if family == "shaped":
                    raise
                failures["shaped"] = str(exc)
    best = min(results, key=lambda k: results[k].T)
    return FastestPlan(plan=results[best].plan, family=best, results=results, failures=failures)


def _shaped(beam, transfer: Transfer, limits: Limits, robust, s_range, gf):
    """The shaped family: s = SHAPED_S clamped into s_range, the widths CLI_WIDTH_FACTORS x default_width;
    a robust table's design."""
    from .robust import residual_target, robust_frequencies
    from .shaped import CLI_WIDTH_FACTORS, default_width, shaped_fastest

    tolerance = robust is not None and robust.tolerance is not None
    freqs = robust_frequencies(beam, robust) if robust is not None and not tolerance else ()
    target = residual_target(beam, robust, nominal_gf=gf) if tolerance else None
    start, end = transfer.p0.value, transfer.pT.value
    w0 = default_width(limits, end - start)
    lo, hi = s_range
    res = shaped_fastest(beam, start, end, limits, s_values=(min(max(SHAPED_S, lo), hi),),
                         w_values=tuple(round(w0 * f, 4) for f in CLI_WIDTH_FACTORS), gf=gf,
                         robust_frequencies=freqs, residual=target)
    res.zeros = np.asarray(freqs) if len(freqs) else None
    return res

"""The shortest transfer within given limits (``flatbeam plan --fastest``).

For the Gevrey-step plan the free choices are the duration T and the order s. For each s on a
grid over the configured range the shortest feasible T is bracketed and bisected until the
bracket is below 0.1 % of T or 1 ms, whichever is coarser; the best s of the grid is then
refined by golden-section search on T_min(s). Feasible means: the series converges (N auto)
and every limit holds for the continuous signals (fmu_planner.limits.check).

The returned T is the upper end of the final bracket, so the plan it describes is feasible;
its lower end was found infeasible. (Feasibility need not be monotone in T; the bracket is
therefore re-checked at 1 % below the result.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from flatbeam.common.errors import PlanError
from flatbeam.fmu_planner.limits import Feasibility, Limits, check
from flatbeam.fmu_planner.planner import AUTO_N_MAX, Transfer, make_plan
from flatbeam.symbolic.generating import generating_functions

S_RANGE = (1.05, 1.95)
REL_TOL, ABS_TOL = 1e-3, 1e-3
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
        return self.report.active()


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
    grid = np.unique(np.r_[np.arange(lo_s, hi_s, s_step), hi_s])
    curve: dict[float, tuple[float, object]] = {}
    guess = transfer.T
    for s in grid[::-1]:  # large s first: the series converges most easily there
        T, found = search.shortest(float(s), guess)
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
            curve[s] = search.shortest(s, curve[best_s][0])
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
    T, (plan, report) = curve[best_s]
    # the final report at the full sample density
    report = check(plan, limits, 4001)
    return FastestResult(plan=plan, T=T, s=best_s, N=plan.N, report=report, evaluations=search.evaluations,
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
    """Write the fastest plan's [transfer] table (TOML) to path, atomically."""
    import os
    import tempfile

    path = Path(path)
    text = transfer_toml(transfer, result.T, result.s, result.N)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".toml")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)
    return path

"""Peaks of a smooth signal over a continuous interval: sample, then refine every local extremum.

A plan's signals are series in the derivatives of the flat output, so both a signal q and its
time derivative q' can be evaluated anywhere. :func:`continuous_peaks` samples q on a grid
(plus any points the caller knows to matter, e.g. where a sharp Gevrey step rises), takes every
sample that is a local maximum or minimum of the samples, and refines it:

- with q' given: the root of q' in the neighbouring sample intervals (Brent, to ~1e-15 of the
  interval), so the value is the continuous extremum to rounding;
- without q': bounded Brent minimisation of -q (or q) over the two neighbouring intervals.

The interval ends are candidates too. The result is the largest and the smallest value of the
continuous signal and where they occur; ``peak`` is the one of larger magnitude.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize

Signal = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Peaks:
    """Extrema of a signal on [t0, t1]."""

    max: float
    t_max: float
    min: float
    t_min: float

    @property
    def peak(self) -> float:
        """max |q|."""
        return max(abs(self.max), abs(self.min))

    @property
    def t_peak(self) -> float:
        return self.t_max if abs(self.max) >= abs(self.min) else self.t_min


def _scalar(fun: Signal, t: float) -> float:
    return float(np.asarray(fun(np.array([t])), dtype=float).ravel()[0])


def _refine(fun: Signal, dfun: Signal | None, grid: np.ndarray, values: np.ndarray, i: int,
            sign: float) -> tuple[float, float]:
    """The extremum (sign=+1 max, -1 min) of the continuous signal next to sample i."""
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    best_t, best_v = grid[i], values[i]
    candidates = []
    if dfun is not None:
        pts = np.array([lo, grid[i], hi])
        d = np.asarray(dfun(pts), dtype=float)
        for (a, b), (da, db) in zip(((pts[0], pts[1]), (pts[1], pts[2])), ((d[0], d[1]), (d[1], d[2]))):
            if a < b and da * db < 0:
                root = scipy.optimize.brentq(lambda t: _scalar(dfun, t), a, b, xtol=1e-15 * max(1.0, abs(b)),
                                             rtol=4 * np.finfo(float).eps, maxiter=200)
                candidates.append(root)
            elif a < b and db == 0:
                candidates.append(b)
    else:
        if hi > lo:
            res = scipy.optimize.minimize_scalar(lambda t: -sign * _scalar(fun, t), bounds=(lo, hi),
                                                 method="bounded",
                                                 options={"xatol": 1e-13 * max(1.0, abs(hi))})
            candidates.append(float(res.x))
    if candidates:
        vals = np.asarray(fun(np.array(candidates)), dtype=float)
        k = int(np.argmax(sign * vals))
        if sign * vals[k] > sign * best_v:
            best_t, best_v = candidates[k], float(vals[k])
    return float(best_t), float(best_v)


def _sample_grid(t0: float, t1: float, samples: int, extra) -> np.ndarray:
    """``samples`` uniform times on [t0, t1] and the ``extra`` times inside it, sorted."""
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ValueError(f"interval [{t0!r}, {t1!r}]: must be finite with t1 > t0")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 3:
        raise ValueError(f"samples = {samples!r}: must be a whole number >= 3")
    grid = np.linspace(t0, t1, samples)
    if extra is not None:
        extra = np.asarray(extra, dtype=float)
        grid = np.union1d(grid, extra[(extra >= t0) & (extra <= t1)])
    return grid


def continuous_peaks(fun: Signal, t0: float, t1: float, dfun: Signal | None = None, samples: int = 2001,
                     extra: np.ndarray | None = None) -> Peaks:
    """Largest and smallest value of the smooth signal ``fun`` on [t0, t1].

    fun, dfun: vectorised t -> q(t), t -> q'(t) (dfun optional, but makes the refinement exact).
    samples: the uniform grid; extra: more sample times inside [t0, t1] (e.g. where the signal
    changes fast). An extremum narrower than the grid spacing that no sample sees is missed:
    choose the grid for the signal (the planner's signals vary on the scale of T / 100 at most
    for s >= 1.2; the Gevrey step's transition points cover s near 1).
    """
    grid = _sample_grid(t0, t1, samples, extra)
    values = np.asarray(fun(grid), dtype=float)
    if values.shape != grid.shape or not np.all(np.isfinite(values)):
        raise ValueError("the signal is not finite on the sample grid")
    out = []
    for sign in (1.0, -1.0):
        v = sign * values
        inner = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] >= v[2:])) + 1
        best_t, best_v = grid[int(np.argmax(v))], float(values[int(np.argmax(v))])
        # only extrema that can beat the best sample need refining: between samples a smooth
        # signal exceeds its samples by O(dt^2 q''), far below 1 % of its range on a usable grid
        slack = 0.01 * (float(v.max() - v.min()) + 1e-300)
        inner = inner[v[inner] >= v.max() - slack]
        for i in (0, grid.size - 1):  # the ends are candidates
            if sign * values[i] > sign * best_v:
                best_t, best_v = grid[i], float(values[i])
        for i in inner:
            t, val = _refine(fun, dfun, grid, values, int(i), sign)
            if sign * val > sign * best_v:
                best_t, best_v = t, val
        out.append((best_v, float(best_t)))
    (vmax, tmax), (vmin, tmin) = out
    return Peaks(max=vmax, t_max=tmax, min=vmin, t_min=tmin)


def joint_peaks(evaluate: Callable[[np.ndarray, int], np.ndarray], count: int, t0: float, t1: float,
                samples: int = 2001, extra: np.ndarray | None = None) -> list[Peaks]:
    """:func:`continuous_peaks` (with the derivative) of ``count`` signals at once.

    evaluate(t, n): array (count, n, t.size) of q, q', ..., q^(n-1) of every signal at the times t
    (n = 2 or 3). One call samples q and q' of every signal on the grid; the same candidates as
    :func:`continuous_peaks` (the ends, and each local extremum of the samples within 1 % of the
    best) are refined together: where q' changes sign next to a candidate, its root is found by
    Newton steps on q' (with q''), safeguarded by bisection inside the sign-change bracket, to
    1e-15 of the time. A call of ``evaluate`` per Newton step serves every signal, instead of one
    per Brent step per extremum per signal: the same peaks (the value at the root of q' agrees to
    rounding; only the peak time of two equal extrema may differ)."""
    grid = _sample_grid(t0, t1, samples, extra)
    sampled = np.asarray(evaluate(grid, 2), dtype=float)
    if sampled.shape != (count, 2, grid.size) or not np.all(np.isfinite(sampled[:, 0])):
        raise ValueError("the signal is not finite on the sample grid")
    values, slopes = sampled[:, 0], sampled[:, 1]
    best = {}
    brackets, points = [], []  # (j, sign, a, b, q'(a), q'(b)); (j, sign, t)
    last = grid.size - 1
    for j in range(count):
        for sign in (1.0, -1.0):
            v = sign * values[j]
            inner = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] >= v[2:])) + 1
            k = int(np.argmax(v))
            best_t, best_v = grid[k], float(values[j, k])
            slack = 0.01 * (float(v.max() - v.min()) + 1e-300)
            inner = inner[v[inner] >= v.max() - slack]
            for i in (0, last):
                if sign * values[j, i] > sign * best_v:
                    best_t, best_v = grid[i], float(values[j, i])
            best[j, sign] = (best_v, float(best_t))
            for i in inner:
                idx = (max(i - 1, 0), i, min(i + 1, last))
                for lo, hi in ((idx[0], idx[1]), (idx[1], idx[2])):
                    a, b, da, db = grid[lo], grid[hi], slopes[j, lo], slopes[j, hi]
                    if a < b and da * db < 0:
                        brackets.append((j, sign, a, b, da, db))
                    elif a < b and db == 0:
                        points.append((j, sign, b))
    if brackets:
        js = np.array([br[0] for br in brackets])
        roots = _newton_roots(evaluate, js, *(np.array([br[n] for br in brackets]) for n in (2, 3, 4, 5)))
        points += [(br[0], br[1], float(r)) for br, r in zip(brackets, roots)]
    if points:
        ts = np.array([p[2] for p in points])
        vals = np.asarray(evaluate(ts, 1), dtype=float)[:, 0]
        for n, (j, sign, t) in enumerate(points):
            val = float(vals[j, n])
            if sign * val > sign * best[j, sign][0]:
                best[j, sign] = (val, t)
    return [Peaks(max=best[j, 1.0][0], t_max=best[j, 1.0][1], min=best[j, -1.0][0], t_min=best[j, -1.0][1])
            for j in range(count)]


def _newton_roots(evaluate, js, a, b, ga, gb, max_steps: int = 100) -> np.ndarray:
    """Roots of q'_j in the brackets (a, b) with q'(a) q'(b) < 0: Newton on q' from the secant point,
    a bisection step wherever Newton would leave the bracket; to 1e-15 max(1, |t|) (brentq's xtol) or
    until a Newton step no longer halves the previous one (q' is then at its rounding noise, where the
    value q, stationary at the root, no longer changes)."""
    a, b, ga, gb = (np.array(v, dtype=float) for v in (a, b, ga, gb))
    x = a - ga * (b - a) / (gb - ga)
    x = np.where((x > a) & (x < b), x, 0.5 * (a + b))
    active = np.ones(x.size, dtype=bool)
    last = np.full(x.size, np.inf)  # the previous Newton step of each root
    for _ in range(max_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        E = np.asarray(evaluate(x[idx], 3), dtype=float)
        g, h = E[js[idx], 1, np.arange(idx.size)], E[js[idx], 2, np.arange(idx.size)]
        same = np.sign(g) == np.sign(ga[idx])
        a[idx] = np.where(same, x[idx], a[idx])
        ga[idx] = np.where(same, g, ga[idx])
        b[idx] = np.where(same, b[idx], x[idx])
        gb[idx] = np.where(same, gb[idx], g)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = g / h
        new = x[idx] - step
        inside = np.isfinite(new) & (new >= a[idx]) & (new <= b[idx])
        moved = np.abs(step)
        tol = 1e-15 * np.maximum(1.0, np.abs(x[idx])) + 4 * np.finfo(float).eps * np.abs(x[idx])
        # converged, or at the rounding floor of q' (a Newton step no longer halves: noise, not error)
        done = (g == 0) | (b[idx] - a[idx] <= tol) | (inside & ((moved <= tol) | (moved >= 0.5 * last[idx])))
        last[idx] = np.where(inside, moved, np.inf)
        new = np.where(inside, new, 0.5 * (a[idx] + b[idx]))
        x[idx] = np.where(g == 0, x[idx], new)
        active[idx[done]] = False
    return x

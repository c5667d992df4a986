"""Signals of a superposition of shifted copies of one step plan, from a checked table of that plan.

A shaped plan (fmu_planner.shaped) has the flat output p = p_0 + (p_T - p_0) sum_i a_i U((t - t_i)/w),
and every planned signal is linear in p, so each signal of the shaped plan is

    q(t) = p_0 Q(w) + (p_T - p_0) sum_i a_i Q(t - t_i),      Q(x) = 0 for x <= 0, Q(w) for x >= w,

with Q the same signal of the step plan of width w from 0 to 1. Evaluating q directly needs the
Gevrey step's high-order derivatives for every (step, time) pair (about w / h = 32 pairs per
time); here Q is evaluated once, on [0, w], into a piecewise Chebyshev table:

- [0, w] is cut into ``PIECES`` equal pieces; on each, Q is interpolated at the ``DEGREE + 1``
  Chebyshev points of the first kind (the direct series of the step plan, one call for every node);
- each piece is then checked against the direct series at the ``DEGREE + 2`` Chebyshev extrema
  (second kind, the piece's ends included: none of them is a node), and accepted if every signal
  of the table agrees to ``RTOL`` of that signal's largest value over all nodes and check points;
- a piece that fails is halved (up to ``MAX_SPLITS`` times); one that still fails is evaluated by
  the direct series whenever a point falls in it, so the table never gives a value it has not
  checked to RTOL.

RTOL = 5e-13: the direct series itself carries rounding noise of about 1e-13 of the largest value
in the highest signal used (the derivative of the jerk, f''''), the floor of any such check.
The error of q is at most RTOL |p_T - p_0| sum_i |a_i| max|Q| (tests/test_fastest.py holds the
table to it against the direct evaluation at points that are not nodes).
"""

from __future__ import annotations

import numpy as np

PIECES = 64
DEGREE = 24
RTOL = 5e-13
MAX_SPLITS = 4

_N = DEGREE + 1
_THETA = np.pi * (np.arange(_N) + 0.5) / _N
_NODES = np.cos(_THETA)  # first kind, in (-1, 1)
_TO_COEF = 2.0 / _N * np.cos(np.outer(np.arange(_N), _THETA))  # c = _TO_COEF @ values
_TO_COEF[0] *= 0.5
_CHECK = np.cos(np.pi * np.arange(_N + 1) / _N)  # second kind, ends included: no node among them
_AT_CHECK = np.cos(np.outer(np.arccos(np.clip(_CHECK, -1.0, 1.0)), np.arange(_N)))  # values = _AT_CHECK @ c


def series_values(plan, signals, x) -> np.ndarray:
    """The direct series: each signal a list of terms (b, k), q = sum_l b_l P_{2l+k}(x) / T^k with
    P_n the plan's flat output derivatives (as fmu_planner.limits.Quantity.evaluate). (signals, x)."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    top = max(2 * (len(b) - 1) + k for terms in signals for b, k in terms)
    P = plan.flat_output(x, top)
    out = np.zeros((len(signals), x.size))
    for j, terms in enumerate(signals):
        for b, k in terms:
            out[j] += (b[:, None] * P[k::2][: len(b)]).sum(axis=0) / plan.T**k
    return out


class StepTable:
    """The signals of one step plan (width w = step_plan.T) on [0, w] as a checked piecewise Chebyshev table.

    signals: each a list of terms (b, k) in the step plan's own scaling (see :func:`series_values`)."""

    def __init__(self, step_plan, signals, rtol: float = RTOL, pieces: int = PIECES, max_splits: int = MAX_SPLITS):
        self.plan, self.signals, self.w = step_plan, [list(s) for s in signals], float(step_plan.T)
        with np.errstate(over="ignore", invalid="ignore"):
            self.after = series_values(step_plan, self.signals, [self.w])[:, 0]  # Q(x) for x >= w
        ends = np.linspace(0.0, self.w, pieces + 1)
        todo = [(a, b, 0) for a, b in zip(ends[:-1], ends[1:])]
        accepted, direct = [], []
        scale, worst = None, 0.0
        while todo:
            a = np.array([p[0] for p in todo])
            b = np.array([p[1] for p in todo])
            mid, half = 0.5 * (a + b), 0.5 * (b - a)
            nodes = mid[:, None] + half[:, None] * _NODES[None, :]
            check = mid[:, None] + half[:, None] * _CHECK[None, :]
            with np.errstate(over="ignore", invalid="ignore"):
                v = series_values(step_plan, self.signals, nodes.ravel()).reshape(len(self.signals), len(todo), _N)
                ref = series_values(step_plan, self.signals, check.ravel()).reshape(len(self.signals), len(todo),
                                                                                    _N + 1)
            coef = v @ _TO_COEF.T  # (signals, pieces, N)
            if scale is None:  # each signal's largest value (nodes and check points of the first layout)
                scale = np.maximum(np.abs(v).max(axis=(1, 2)), np.abs(ref).max(axis=(1, 2)))
                scale = np.where(scale > 0, scale, 1.0)
            err = np.abs(coef @ _AT_CHECK.T - ref).max(axis=2) / scale[:, None]  # (signals, pieces)
            good = np.all(np.isfinite(err) & (err <= rtol), axis=0)
            nxt = []
            for i, (pa, pb, depth) in enumerate(todo):
                if good[i]:
                    accepted.append((pa, pb, coef[:, i, :]))
                    worst = max(worst, float(err[:, i].max()))
                elif depth < max_splits:
                    m = 0.5 * (pa + pb)
                    nxt += [(pa, m, depth + 1), (m, pb, depth + 1)]
                else:
                    direct.append((pa, pb, np.full((len(self.signals), _N), np.nan)))
            todo = nxt
        pieces_ = sorted(accepted + direct, key=lambda p: p[0])
        self.starts = np.array([p[0] for p in pieces_])
        self.widths = np.array([p[1] - p[0] for p in pieces_])
        self.coef = np.stack([p[2] for p in pieces_], axis=2)  # (signals, N, pieces)
        self.direct = np.isnan(self.coef[:, 0, :]).any(axis=0)
        self.scale = scale  # each signal's largest value on [0, w] (its samples)
        self.error = worst  # the largest checked error of an accepted piece, relative to scale

    def __call__(self, x, j: int) -> np.ndarray:
        """Signal j at the points x, all inside (0, w)."""
        x = np.asarray(x, dtype=float)
        p = np.clip(np.searchsorted(self.starts, x, side="right") - 1, 0, self.starts.size - 1)
        u = 2.0 * (x - self.starts[p]) / self.widths[p] - 1.0
        c = self.coef[j]
        b1 = np.zeros_like(u)
        b2 = np.zeros_like(u)
        u2 = 2.0 * u
        for k in range(_N - 1, 0, -1):  # Clenshaw
            b1, b2 = c[k][p] + u2 * b1 - b2, b1
        out = c[0][p] + u * b1 - b2
        slow = self.direct[p]
        if slow.any():
            out[slow] = series_values(self.plan, [self.signals[j]], x[slow])[0]
        return out


def superpose(table: StepTable, j: int, t, shifts, weights, start: float, end: float) -> np.ndarray:
    """q(t) = start Q_j(w) + (end - start) sum_i weights_i Q_j(t - shifts_i) (module docstring)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    keep = weights != 0
    a, shifts = (end - start) * weights[keep], shifts[keep]
    x = t[:, None] - shifts[None, :]  # (times, steps)
    out = np.full(t.size, start * table.after[j])
    if table.after[j] != 0:
        out += table.after[j] * ((x >= table.w) * a[None, :]).sum(axis=1)
    i, k = np.nonzero((x > 0) & (x < table.w))
    if i.size:
        out += np.bincount(i, weights=a[k] * table(x[i, k], j), minlength=t.size)
    return out

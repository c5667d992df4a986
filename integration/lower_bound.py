"""A lower bound on the duration of any rest-to-rest move within the limits (and a residual tolerance).

The move's jerk is piecewise constant on N equal intervals of [0, T]; acceleration, velocity and
position follow exactly (a_(n+1) = a_n + h j_n, v and p likewise), so the limits |j| <= jerk,
|a| <= acceleration (a is piecewise linear: exact at the nodes) and |v| <= velocity (at the nodes;
between them v may exceed it by h^2 jerk / 8, a relaxation) are bounds on linear variables. The
residual of a linear plant is linear in the jerk too:
V(omega) = int f' exp(-i omega t) dt = -(1 / omega^2) int j exp(-i omega t) dt (f', f'' vanish at
both ends), and each sample plant of a box (fmu_planner.robust.BoxModes) has residual
sum_k G_k |V(omega_k)|, bounded here through the polygon *around* each circle (a relaxation:
|z| <= u / cos(pi / 16) is allowed). Feasibility is a linear programme (HiGHS, sparse); T is
bisected to ``rel_tol``. Fewer constraints than the flat plans meet (their smoothness, the finer
check grid, the higher modes) only lower the bound; the grid of N intervals costs at most a few
T / N against the continuous optimum. Without a residual constraint the bound is the time-optimal
jerk-limited duration (Ruckig's; tests/test_comparison.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse

from flatbeam.common.errors import InputError
from flatbeam.fmu_planner.robust import polygon_rows

INTERVALS = 1000


@dataclass
class LowerBound:
    """The shortest T found feasible and the piecewise-constant jerk of that move (a cart: t -> f, f', f'')."""

    T: float
    jerk: np.ndarray
    start: float
    programmes: int

    @property
    def duration(self) -> float:
        return self.T

    def __call__(self, t):
        """f, f', f'' at t (held constant outside [0, T])."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.T)
        h = self.T / self.jerk.size
        a, v, p = _nodes(self.jerk, h, self.start)
        n = np.minimum((t / h).astype(int), self.jerk.size - 1)
        s, j = t - n * h, self.jerk[n]
        return (p[n] + v[n] * s + a[n] * s**2 / 2 + j * s**3 / 6, v[n] + a[n] * s + j * s**2 / 2, a[n] + j * s)


def _nodes(jerk: np.ndarray, h: float, start: float):
    a = np.r_[0.0, np.cumsum(h * jerk)]
    v = np.r_[0.0, np.cumsum(h * a[:-1] + h**2 / 2 * jerk)]
    p = start + np.r_[0.0, np.cumsum(h * v[:-1] + h**2 / 2 * a[:-1] + h**3 / 6 * jerk)]
    return a, v, p


def _dynamics(N: int, h: float, start: float, end: float):
    """Equalities over x = (j_0..j_(N-1), a_0..a_N, v_0..v_N, p_0..p_N): the exact steps and the ends."""
    n = np.arange(N)
    J, A, V, P = 0, N, 2 * N + 1, 3 * N + 2
    rows, cols, vals = [], [], []

    def add(r, c, v):
        rows.append(r), cols.append(c), vals.append(np.broadcast_to(v, r.shape))

    for block, (own, terms) in enumerate(((A, [(A, 1.0), (J, h)]),
                                          (V, [(V, 1.0), (A, h), (J, h**2 / 2)]),
                                          (P, [(P, 1.0), (V, h), (A, h**2 / 2), (J, h**3 / 6)]))):
        r = block * N + n
        add(r, own + n + 1, -1.0)
        for base, coef in terms:
            add(r, base + n, coef)
    ends = 3 * N + np.arange(6)
    add(ends, np.array([A, V, P, A + N, V + N, P + N]), 1.0)
    M = scipy.sparse.csr_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(3 * N + 6, 4 * N + 3))
    return M, np.r_[np.zeros(3 * N), 0.0, 0.0, start, 0.0, 0.0, end]


def _residual_rows(N: int, h: float, box, tolerance: float, modes: int):
    """Rows over (x, u): |G_k V(omega_k)| <= u_jk (outer polygon), sum_k u_jk <= tolerance per sample."""
    t = h * np.arange(N + 1)
    pairs = [(j, k) for j in range(len(box.samples)) for k in range(min(modes, box.omega.shape[1]))]
    blocks, n_x = [], 4 * N + 3
    for i, (j, k) in enumerate(pairs):
        om, g = box.omega[j, k], box.gain[j, k]
        e = np.exp(-1j * om * t)
        c = -g * (e[:-1] - e[1:]) / (1j * om) / om**2  # V = sum_n c_n j_n
        rows, _ = polygon_rows(c.real, c.imag)
        u = np.zeros((rows.shape[0], len(pairs)))
        u[:, i] = -1.0
        blocks.append(np.c_[rows, np.zeros((rows.shape[0], n_x - N)), u])
    sums = np.zeros((len(box.samples), n_x + len(pairs)))
    for i, (j, _) in enumerate(pairs):
        sums[j, n_x + i] = 1.0
    A = np.vstack(blocks + [sums])
    b = np.r_[np.zeros(A.shape[0] - len(box.samples)), np.full(len(box.samples), tolerance)]
    return scipy.sparse.csr_array(A), b, len(pairs)


def _zero_rows(N: int, h: float, zeros):
    """Equalities over x: Re and Im of V(omega) = 0 at each omega of ``zeros`` (that mode left at rest)."""
    t = h * np.arange(N + 1)
    rows = []
    for om in zeros:
        e = np.exp(-1j * om * t)
        c = (e[:-1] - e[1:]) / (1j * om)  # int_n exp(-i omega t) dt over each interval: V ~ sum_n c_n j_n
        rows += [c.real, c.imag]
    A = np.zeros((len(rows), 4 * N + 3))
    if rows:
        A[:, :N] = np.array(rows)
    return scipy.sparse.csr_array(A)


def _feasible(T: float, start, end, limits, box, tolerance, modes, N, zeros=()):
    h = T / N
    A_eq, b_eq = _dynamics(N, h, start, end)
    if len(zeros):
        A_eq = scipy.sparse.vstack([A_eq, _zero_rows(N, h, zeros)]).tocsr()
        b_eq = np.r_[b_eq, np.zeros(2 * len(zeros))]
    bounds = [(-limits.jerk, limits.jerk)] * N + [(-limits.acceleration, limits.acceleration)] * (N + 1)
    bounds += [(-limits.velocity, limits.velocity)] * (N + 1) + [(None, None)] * (N + 1)
    A_ub = b_ub = None
    if box is not None:
        A_ub, b_ub, n_u = _residual_rows(N, h, box, tolerance, modes)
        A_eq = scipy.sparse.hstack([A_eq, scipy.sparse.csr_array((A_eq.shape[0], n_u))]).tocsr()
        bounds += [(0, None)] * n_u
    res = scipy.optimize.linprog(np.zeros(A_eq.shape[1]), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                                 bounds=bounds, method="highs")
    return res.x[:N] if res.status == 0 else None


def lower_bound(start: float, end: float, limits, box=None, tolerance: float | None = None, modes: int = 2,
                intervals: int = INTERVALS, rel_tol: float = 1e-3, zeros=()) -> LowerBound:
    """The shortest T (bisected to rel_tol) with a piecewise-constant-jerk move within ``limits`` (velocity,
    acceleration and jerk all needed) and, with ``box``, residual <= ``tolerance`` at its samples' first
    ``modes`` modes (module docstring); with ``zeros`` (rad/s), V(omega) = 0 there: the modes of those
    frequencies left at rest (the vibration-free bound of a nominal plant)."""
    if any(getattr(limits, k) is None for k in ("velocity", "acceleration", "jerk")):
        raise InputError("limits: the lower bound needs velocity, acceleration and jerk limits")
    if box is not None and not (tolerance and tolerance > 0):
        raise InputError(f"tolerance = {tolerance!r}: must be a residual > 0 (m) with a box")
    D = abs(end - start)
    lo = max(D / limits.velocity, 2 * math.sqrt(D / limits.acceleration), (32 * D / limits.jerk) ** (1 / 3))
    count = 0

    def feasible(T):
        nonlocal count
        count += 1
        return _feasible(T, start, end, limits, box, tolerance, modes, intervals, zeros)

    hi = lo
    found = feasible(hi)
    while found is None:
        lo, hi = hi, 1.25 * hi
        found = feasible(hi)
    lo *= 0.999 if lo == hi else 1.0
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        got = feasible(mid)
        if got is None:
            lo = mid
        else:
            hi, found = mid, got
    return LowerBound(T=hi, jerk=found, start=float(start), programmes=count)

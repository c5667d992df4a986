"""Planner speed and accuracy on the paper's problems (N = 20, 3001 points).

Prints, in one run: the time for f, f', f'' and the tip on 3001 points for Problems 1 and 2,
as a ratio against the naive route measured here (repeated sympy differentiation of psi0,
lambdified, as far as it gets within --naive-limit seconds), and the largest error of the
float64 plan against a 50-digit mpmath evaluation of the same plan (tests/reference_plan.py),
relative to the largest value of each signal.

    python benchmarks/bench_planner.py [--naive-limit 60]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np
import sympy as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _timing import best_of  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from reference_plan import plan_reference  # noqa: E402

from flatbeam.fmu_planner.planner import make_plan, problem  # noqa: E402


def _naive_worker(order, conn):
    """psi^(k) on 3001 points by repeated symbolic differentiation of psi0 (s = 1.5, T = 3)."""
    t = sp.Symbol("t")
    T, s = sp.Integer(3), sp.Rational(3, 2)
    psi0 = sp.exp(-(((1 - t / T) * (t / T)) ** (-1 / (s - 1))))
    grid = np.linspace(1e-3, 3 - 1e-3, 3001)
    t0 = time.perf_counter()
    d = psi0
    for k in range(1, order + 1):
        try:
            sp.lambdify(t, d, "numpy")(grid)
        except RecursionError:  # the expression has swollen past what Python can compile
            conn.send((k - 1, None))
            return
        conn.send((k, time.perf_counter() - t0))
        d = sp.diff(d, t)


def naive(order, limit):
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_naive_worker, args=(order, child), daemon=True)
    proc.start()
    reached, elapsed = 0, 0.0
    deadline = time.monotonic() + limit
    while reached < order and parent.poll(max(0.0, deadline - time.monotonic())):
        k, dt = parent.recv()
        if dt is None:
            print(f"  (naive route: order {k + 1} no longer compiles: RecursionError in lambdify)")
            break
        reached, elapsed = k, dt
    proc.terminate()
    proc.join()
    return reached, elapsed


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--naive-limit", type=float, default=60.0)
    args = ap.parse_args()
    t = np.linspace(0, 3, 3001)
    order = 2 * 20 + 2
    reached, naive_time = naive(order, args.naive_limit)
    note = ("" if reached == order
            else f" (reached order {reached} of {order} in {args.naive_limit:.0f} s: a lower bound)")
    print(f"baseline  naive sympy differentiation of psi0, orders 0..{reached} on 3001 points: "
          f"{naive_time:.2f} s{note}")
    for number in (1, 2):
        beam, tr = problem(number)
        plan = make_plan(beam, tr)
        dt = best_of(lambda: plan.signals(t), 10)
        print(f"problem {number}: f, f', f'', tip on 3001 points, N = 20: {dt * 1e3:7.2f} ms "
              f"(goal <= 30 ms), {naive_time / dt:8.0f}x faster than the baseline")
        times = np.linspace(0.05, 2.95, 30)
        ref = np.array([[float(v) for v in row]
                        for row in plan_reference(beam, tr.T, tr.s, tr.N, tr.start, tr.end, times)])
        sig = plan.signals(times)
        got = np.column_stack([sig.f, sig.f_dot, sig.f_ddot, sig.tip])
        err = (np.abs(got - ref).max(axis=0) / np.abs(ref).max(axis=0))
        print(f"           largest error vs 50-digit mpmath plan (30 times), relative to max|signal|: "
              f"f {err[0]:.1e}, f' {err[1]:.1e}, f'' {err[2]:.1e}, tip {err[3]:.1e}")


if __name__ == "__main__":
    main()

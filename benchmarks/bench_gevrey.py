"""Benchmark the Gevrey-step derivatives psi^(k), k = 0..44, on 3001 points.

Taylor-mode arithmetic (fmu_planner.gevrey) against a naive baseline measured
in the same run: psi0 differentiated again and again with sympy, each
derivative lambdified and evaluated on the grid (psi^(k+1) = -psi0^(k)/I),
for as many orders as fit in the time budget.  The ratio compares both at
the highest order the baseline reached.

    python benchmarks/bench_gevrey.py [--points 3001] [--order 44] [--s 1.5]
                                      [--T 1] [--budget 30]
"""

import argparse
import time

import numpy as np
import sympy

from flatbeam.fmu_planner.gevrey import GevreyStep


def best_time(fn, repeat):
    """Smallest wall time of fn() over repeat runs, and its last result."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def naive(t, T, s, order, budget):
    """psi0^(k)(t), k = 0.. by repeated sympy differentiation; stops before
    the next order would (judging by the last step's growth) pass budget."""
    x = sympy.Symbol("t", positive=True)
    sigma = 1 / (sympy.nsimplify(s) - 1)
    tau = x / sympy.nsimplify(T)
    expr = sympy.exp(-((1 - tau) * tau) ** -sigma)
    values, steps = [], []
    start = time.perf_counter()
    for k in range(order):
        step_start = time.perf_counter()
        if k:
            expr = sympy.diff(expr, x)
        with np.errstate(all="ignore"):
            values.append(sympy.lambdify(x, expr, "numpy")(t))
        steps.append(time.perf_counter() - step_start)
        growth = steps[-1] / steps[-2] if len(steps) > 1 else 1.0
        if time.perf_counter() - start + steps[-1] * max(growth, 1.0) > budget:
            break
    return np.array(values), time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=3001)
    parser.add_argument("--order", type=int, default=44)
    parser.add_argument("--s", type=float, default=1.5)
    parser.add_argument("--T", type=float, default=1.0)
    parser.add_argument("--budget", type=float, default=30.0,
                        help="seconds for the naive baseline")
    args = parser.parse_args()
    T, s, order = args.T, args.s, args.order
    t = np.linspace(0.0, T, args.points)

    setup, step = best_time(lambda: GevreyStep(T, s), 5)
    fast, _ = best_time(lambda: step.derivatives(t, order), 20)
    print(f"Taylor mode: psi^(0..{order}) at {args.points} points, s = {s}, "
          f"T = {T}: {fast * 1e3:.2f} ms (best of 20); GevreyStep(T, s) "
          f"(normalising integral) {setup * 1e3:.2f} ms")

    inner = t[1:-1]  # the closed form psi0 is 0/0 at the ends
    slow_values, slow = naive(inner, T, s, order, args.budget)
    reached = len(slow_values)  # psi^(1..reached)
    print(f"naive sympy diff + lambdify: psi^(1..{reached}) in {slow:.1f} s "
          f"(budget {args.budget:g} s)")

    same, same_psi = best_time(lambda: step.derivatives(t, reached), 20)
    print(f"Taylor mode for psi^(0..{reached}): {same * 1e3:.2f} ms -> "
          f"naive / Taylor mode = {slow / same:.0f}x")

    # int_0^T psi0 = T * J * exp(-4^sigma)
    naive_psi = -slow_values / (T * step.integral
                                * np.exp(-4.0 ** (1 / (s - 1))))
    sup = np.abs(same_psi[1:, 1:-1]).max(axis=1)
    with np.errstate(invalid="ignore"):
        dev = np.nanmax(np.abs(naive_psi - same_psi[1:, 1:-1]), axis=1) / sup
    print(f"max |naive - Taylor mode| / sup |psi^(k)| for k = 1..{reached}: "
          + " ".join(f"{d:.0e}" for d in dev))


if __name__ == "__main__":
    main()

"""Time to the boundary values g_k(L), g_k'(L), h_k(L), h_k'(L) for the paper's beam.

Prints, in one run: the exact closed forms (N = 20, 30 digits, with and without the exact
ODE check) and the float64 Taylor fallback (N = 20), each as a ratio against the baseline
measured here: plain sympy.integrate of the paper's nested integrals for k <= 6.

    python benchmarks/bench_symbolic.py [--baseline-limit SECONDS]
"""

from __future__ import annotations

import argparse
import time

from _timing import best_of  # benchmarks/ is on sys.path when run as a script

from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import generating_functions
from flatbeam.symbolic.sympy_route import sympy_closed_forms
from flatbeam.symbolic.taylor import taylor_generating_functions


def sympy_baseline(K: int, limit: float):
    """(highest k reached, seconds) for plain sympy.integrate of the nested integrals, k <= K,
    stopped after ``limit`` s: the package's own sympy route, which runs exactly that."""
    t0 = time.perf_counter()
    forms = sympy_closed_forms(Beam.experiment(), K, budget=limit)
    return len(forms), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-limit", type=float, default=300.0, help="stop the sympy baseline after this")
    args = ap.parse_args()
    beam = Beam.experiment()

    exact = best_of(lambda: generating_functions(beam, N=20, digits=30, cache=False), 3)
    exact_noverify = best_of(lambda: generating_functions(beam, N=20, digits=30, verify=False, cache=False), 3)
    float64 = best_of(lambda: taylor_generating_functions(beam, 20), 20)
    mp30 = best_of(lambda: taylor_generating_functions(beam, 20, dps=30), 1)
    reached, base = sympy_baseline(6, args.baseline_limit)
    note = "" if reached == 6 else f" (stopped at k = {reached} after {args.baseline_limit:.0f} s: a lower bound)"
    print(f"baseline  sympy.integrate nested integrals, k <= {reached}: {base:8.3f} s{note}")
    rows = [
        ("exact closed forms N=20, 30 digits, ODE-checked", exact, 0.5),
        ("exact closed forms N=20, 30 digits, unchecked", exact_noverify, 0.5),
        ("float64 Taylor fallback N=20", float64, 0.020),
        ("arbitrary-precision Taylor N=20, 30 digits", mp30, None),
    ]
    for name, t, goal in rows:
        goal_txt = f"goal <= {goal * 1e3:.0f} ms" if goal else ""
        print(f"{name:<50} {t * 1e3:10.2f} ms   {base / t:10.0f}x faster than baseline   {goal_txt}")


if __name__ == "__main__":
    main()

"""Why flatbeam depends on highspy: a kept HiGHS model beside scipy's public linprog, in the constraint exchange.

A shaped plan's linear programme is solved by constraint exchange: a relaxation on a subset of the
grid rows, then the violated rows added, again and again. With HiGHS's public bindings (the
``highspy`` package) one model is kept and the dual simplex restarts from the last optimal basis; the
only public alternative, scipy.optimize.linprog(method="highs"), builds and solves every relaxation
afresh (fmu_planner.shaped._BINDINGS = False). scipy's own bindings (scipy.optimize._highspy) are
private, so they are no option for the product.

Problem 2 within the peaks of the paper's plan, ``ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9,
w=0.45)`` as in tests/test_fastest.py. Rows: the programmes at the durations the bisection visits, and
the whole fastest search; CPU time (time.process_time, best of --repeat) of linprog per relaxation
(the baseline) and of the kept model, measured in this run, their ratio, and whether both found the
same optimum (z to 1e-5 relative, the same T).

    python benchmarks/bench_highs.py [--repeat 1]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from _timing import cpu_timed  # noqa: E402  (benchmarks/ is on sys.path when run as a script)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()

    import flatbeam.fmu_planner.shaped as shaped
    from flatbeam.fmu_planner.limits import Limits, signal_peaks
    from flatbeam.fmu_planner.planner import AUTO_N_MAX, make_plan, problem
    from flatbeam.symbolic.generating import generating_functions

    beam, transfer = problem(2)
    pk = signal_peaks(make_plan(beam, transfer))
    limits = Limits(velocity=pk["f'"].peak, acceleration=pk["f''"].peak, jerk=pk["f'''"].peak)
    gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)

    def designer():
        return shaped.ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf)

    probe, visited = designer(), []
    lp = probe._lp
    probe._lp = lambda T, *a, **k: visited.append(T) or lp(T, *a, **k)
    probe.fastest(T_hi=1.6)

    def with_bindings(on: bool, fn):
        def run():
            shaped._BINDINGS = on
            try:
                return fn()
            finally:
                shaped._BINDINGS = True
        return run

    def programmes():
        d = designer()
        return [d._lp(T)[0] for T in visited], d.relaxations

    def search():
        d = designer()
        return d.fastest(T_hi=1.6).T, d.relaxations

    print(f"Problem 2, shaped s = 1.9, w = 0.45: {len(visited)} programmes of the bisection (CPU seconds)")
    print(f"  {'':<34}{'linprog':>10}{'highspy':>10}{'ratio':>9}")
    for what, fn, same in (("the programmes", programmes,
                            lambda a, b: all(abs(x - y) <= 1e-5 * abs(y) for x, y in zip(a, b))),
                           ("the whole fastest search", search, lambda a, b: a == b)):
        base_t, (base_res, base_counts) = cpu_timed(with_bindings(False, fn), args.repeat)
        new_t, (new_res, new_counts) = cpu_timed(with_bindings(True, fn), args.repeat)
        print(f"  {what:<34}{base_t:9.3f}s{new_t:9.3f}s{base_t / new_t:8.1f}x  "
              f"{'same optimum' if same(new_res, base_res) else 'DIFFERENT'}; relaxations {new_counts} "
              f"vs {base_counts}", flush=True)


if __name__ == "__main__":
    main()

"""Benchmark the shaped, robust and plain-Gevrey fastest planners: today's method beside the baseline.

Problem 2 within the peaks of the paper's plan (T = 3, s = 1.5), the case of tests/test_fastest.py:
``ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45).fastest(T_hi=1.6)``. Each row is CPU time
(time.process_time, the best of --repeat runs) of the baseline and of the new method, measured in this
run, and their ratio:

- LP search: the linear programmes at every duration the bisection visits; baseline HiGHS on every
  grid row (exchange=False), new the constraint exchange with a warm-started relaxation;
- check: the exact continuous check of the final plan; baseline the direct series for every
  (step, time) pair (ShapedPlan table=False), new the step plan's checked table (its build included:
  a fresh step plan each run);
- fastest: the whole search, baseline exchange=False and table=False;
- Gevrey fastest (fmu_planner.fastest.fastest, s in [1.8, 1.95]): baseline per-quantity Brent
  refinement of the peaks (per_quantity: one quantity_peaks each), new joint Newton refinement;
- with --robust: the robust plan of tests/test_robust.py (m +-5 %, points = 2), whole search; and the
  tolerance design over the joint box (tip mass +-10 %, EI +-5 %, 2.4e-4 m), its box included.

Each pair must give the same T (bit for bit: the bisection takes the same decisions); the script
says so. OPENBLAS_NUM_THREADS=1 is set before numpy loads.

With --planning, instead: the planning CPU of every ``plan --fastest`` family (fmu_planner.fastest.fastest_plan:
gevrey, shaped, fastest = both, and the tolerance design of [robust] m = 0.1, EI = 0.05, tolerance = 2.4e-4)
on Problem 2's limits and on the long uniform beam of issue 24 (L = 1.2 m, EI = 50 N m^2, rho = 2 kg/m,
tip 1 kg, 0 -> 1 m, v/a/j = 1/4/40), against the same calls of the code before the issue-24 speed-up
(benchmarks/_planning_baseline: its fastest.py and shaped.py, the Gevrey search by a plan per trial T, the
shaped T search by bisection on every stacked grid row), both in this run with the same generating
functions; the generating functions and the box's modes are inside each timing.

    python benchmarks/bench_shaped.py [--repeat 1] [--robust] [--skip-baseline]
    python benchmarks/bench_shaped.py --planning [--repeat 1] [--skip-baseline]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from _timing import cpu_timed  # noqa: E402  (benchmarks/ is on sys.path when run as a script)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--robust", action="store_true", help="also the robust plan (its baseline takes ~50 s)")
    parser.add_argument("--skip-baseline", action="store_true", help="only the new methods (no ratios)")
    parser.add_argument("--planning", action="store_true", help="the planning CPU of every --fastest family")
    args = parser.parse_args()
    if args.planning:
        return planning(args)

    from flatbeam.fmu_planner.fastest import fastest
    from flatbeam.fmu_planner.limits import Limits, check, signal_peaks
    from flatbeam.fmu_planner.planner import AUTO_N_MAX, Transfer, make_plan, problem
    from flatbeam.fmu_planner.robust import Robust, residual_target, robust_frequencies
    from flatbeam.fmu_planner.shaped import ShapedDesigner, ShapedPlan, default_width
    from flatbeam.symbolic.generating import generating_functions

    beam, transfer = problem(2)
    pk = signal_peaks(make_plan(beam, transfer))
    limits = Limits(velocity=pk["f'"].peak, acceleration=pk["f''"].peak, jerk=pk["f'''"].peak)
    gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    rows = []

    def row(what, base, new, same=""):
        ratio = f"{base / new:8.1f}x" if base is not None and new > 0 else "        "
        text = f"  {what:<44}{'' if base is None else f'{base:9.3f} s':>11}{new:9.3f} s {ratio}  {same}"
        rows.append(text)
        print(text, flush=True)

    def paired(what, new, base, same):
        """One row: ``new()`` timed against ``base()`` (unless --skip-baseline); ``same(new_res, base_res)``
        says whether both found the same thing (base_res None without the baseline)."""
        new_t, new_res = cpu_timed(new, args.repeat)
        base_t, base_res = cpu_timed(base, args.repeat) if not args.skip_baseline else (None, None)
        row(what(new_res) if callable(what) else what, base_t, new_t, same(new_res, base_res))

    def designer(**kw):
        return ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf, **kw)

    print("Problem 2, shaped s = 1.9, w = 0.45, T_hi = 1.6 (CPU seconds)")
    print(f"  {'':<44}{'baseline':>11}{'new':>11}{'ratio':>9}")
    # the durations the bisection visits (recorded from one run of the new search)
    probe = designer()
    visited = []
    lp = probe._lp
    probe._lp = lambda T, *a, **k: visited.append(T) or lp(T, *a, **k)
    probe.fastest(T_hi=1.6)
    Ts = visited
    def search(exchange):
        des = designer(exchange=exchange)  # its tables are built outside the timing
        t0 = time.process_time()
        z = [des._lp(T)[0] for T in Ts]
        return time.process_time() - t0, z

    new_t, new_z = min((search(True) for _ in range(args.repeat)), key=lambda r: r[0])
    base_t, same = None, ""
    if not args.skip_baseline:
        base_t, base_z = min((search(False) for _ in range(args.repeat)), key=lambda r: r[0])
        worst = max(abs(a - b) / b for a, b in zip(new_z, base_z) if b != float("inf"))
        sides = all((a <= 1) == (b <= 1) for a, b in zip(new_z, base_z))
        same = f"z agrees to {worst:.1e} (relative), on the same side of 1: {sides}"
    row(f"LP search ({len(Ts)} programmes)", base_t, new_t, same)

    res = designer().fastest(T_hi=1.6)
    plan = res.plan

    def fresh(table):
        step = make_plan(beam, Transfer(T=0.45, s=1.9, N="auto", start=0.0, end=1.0), gf=gf)
        return ShapedPlan(beam, 1.9, 0.45, plan.shifts, plan.weights, 0.4, 0.0, step, table=table)

    def timed_check(table):
        p = fresh(table)
        t0 = time.process_time()
        rep = check(p, limits)
        return time.process_time() - t0, rep

    new_t, new_rep = min((timed_check(True) for _ in range(args.repeat)), key=lambda r: r[0])
    base_t, same = None, ""
    if not args.skip_baseline:
        base_t, base_rep = min((timed_check(False) for _ in range(args.repeat)), key=lambda r: r[0])
        worst = max(abs(a.peak - b.peak) / b.peak for a, b in zip(new_rep.rows, base_rep.rows))
        same = f"peaks agree to {worst:.1e} (relative)"
    row("check of the final plan (table built in it)", base_t, new_t, same)

    paired("fastest (whole search)", lambda: designer().fastest(T_hi=1.6),
           lambda: designer(exchange=False, table=False).fastest(T_hi=1.6),
           lambda n, b: "" if b is None else f"T = {n.T!r} (baseline {b.T!r}, same: {n.T == b.T})")
    new_t, new_res = cpu_timed(lambda: designer().fastest(), args.repeat)
    row("fastest, T_hi = 4 w (integration.comparison's call)", None, new_t, f"T = {new_res.T!r}")

    print("Problem 2, Gevrey step, s in [1.8, 1.95] (fmu_planner.fastest)")
    def gevrey(**kw):
        return fastest(beam, transfer, limits, s_range=(1.8, 1.95), s_step=0.05, gf=gf, **kw)

    paired(lambda n: f"fastest ({n.evaluations} plans tried)", gevrey, lambda: per_quantity(gevrey),
           lambda n, b: "" if b is None else (f"T = {n.T!r}, s = {n.s:.6f} (same T, s and T_min(s) curve: "
                                              f"{(n.T, n.s, n.curve) == (b.T, b.s, b.curve)})"))

    if args.robust:
        print("robust (m +-5 %, points = 2), shaped s = 1.9 (fmu_planner.robust / shaped_fastest)")
        lim = Limits(velocity=0.578141, acceleration=2.51921, jerk=29.0674)
        freqs = robust_frequencies(beam, Robust({"m": 0.05}, points=2))
        w = default_width(lim, -0.4)

        def robust(**kw):
            return ShapedDesigner(beam, 0.4, 0.0, lim, s=1.9, w=w, gf=gf, robust_frequencies=freqs, **kw).fastest()

        paired("robust fastest (whole search)", robust, lambda: robust(exchange=False, table=False),
               lambda n, b: "" if b is None else f"T = {n.T!r} (same: {n.T == b.T})")

        print("robust tolerance design (tip mass +-10 %, EI +-5 % at once, residual <= 2.4e-4 m), s = 1.9, w = 0.45")
        spec = Robust({"m": 0.1, "EI": 0.05}, tolerance=2.4e-4)

        def tolerance(**kw):
            target = residual_target(beam, spec, nominal_gf=gf)
            return ShapedDesigner(beam, 0.4, 0.0, lim, s=1.9, w=0.45, gf=gf, residual=target, **kw).fastest()

        paired("tolerance design (box, then search)", tolerance, lambda: tolerance(exchange=False, table=False),
               lambda n, b: "" if b is None else f"T = {n.T!r} (same: {n.T == b.T}), worst {n.residual.worst:.4g} m")


def per_quantity(run):
    """``run()`` with the baseline's peaks: each limited quantity refined on its own (quantity_peaks, Brent)
    instead of all of them together from one flat-output call per step."""
    from flatbeam.fmu_planner import limits as limits_module

    def peaks_of(plan, qs, samples=4001):
        return {name: limits_module.quantity_peaks(plan, q, samples) for name, q in qs.items()}

    joint = limits_module.peaks_of
    limits_module.peaks_of = peaks_of  # check() looks it up in its module at each call
    try:
        return run()
    finally:
        limits_module.peaks_of = joint


def planning_cases():
    """(title, beam, transfer, limits) of Problem 2's limits and the long uniform beam of issue 24."""
    from flatbeam.fmu_planner.limits import Limits
    from flatbeam.fmu_planner.planner import Transfer, problem
    from flatbeam.symbolic.beam import Beam

    beam, transfer = problem(2)
    yield ("Problem 2 (0.4 -> 0 m, v/a/j = 0.578/2.519/29.07)", beam, transfer,
           Limits(velocity=0.578141, acceleration=2.51921, jerk=29.0674))
    yield ("long uniform beam (L 1.2 m, EI 50, rho 2, tip 1 kg; 0 -> 1 m, v/a/j = 1/4/40)",
           Beam(L="1.2", EI="50", rho="2", m="1", J="0.01"), Transfer(start=0.0, end=1.0),
           Limits(velocity=1.0, acceleration=4.0, jerk=40.0))


def planning(args) -> None:
    """Planning CPU of every --fastest family, today's fastest_plan against the code before (module docstring)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent / "_planning_baseline"))
    import fastest_before
    import shaped_before

    from flatbeam.fmu_planner.fastest import fastest_plan
    from flatbeam.fmu_planner.planner import AUTO_N_MAX
    from flatbeam.fmu_planner.robust import Robust, residual_target
    from flatbeam.symbolic.generating import _MEMO as generated  # (the per-process memo, emptied per timing)
    from flatbeam.symbolic.generating import generating_functions

    spec = Robust({"m": 0.1, "EI": 0.05}, tolerance=2.4e-4)

    def before(beam, transfer, limits, family, robust, gf):
        start, end = transfer.p0.value, transfer.pT.value
        w0 = shaped_before.default_width(limits, end - start)
        widths = tuple(round(w0 * f, 4) for f in (1.0, 1.15, 1.3))

        def shaped():
            target = residual_target(beam, robust, nominal_gf=gf) if robust else None
            return shaped_before.shaped_fastest(beam, start, end, limits, s_values=(1.9,), w_values=widths, gf=gf,
                                                residual=target)
        if robust is not None or family == "shaped":
            return shaped()
        gev = fastest_before.fastest(beam, transfer, limits, gf=gf)
        return gev if family == "gevrey" else min((gev, shaped()), key=lambda r: r.T)

    print(f"planning CPU of plan --fastest (s, best of {args.repeat}; generating functions and box included)")
    print(f"  {'':<34}{'before':>9}{'today':>9}{'ratio':>8}  {'T before':>9}{'T today':>9}  today's active limits")
    for title, beam, transfer, limits in planning_cases():
        print(f"  {title}")
        for family, robust in (("gevrey", None), ("shaped", None), ("fastest", None), ("robust tolerance", spec)):
            def new():
                generated.clear()  # every timing computes the generating functions (the nominal and the box's)
                gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
                return fastest_plan(beam, transfer, limits, "shaped" if robust else family, robust, gf=gf)

            def old():
                generated.clear()
                gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
                return before(beam, transfer, limits, family, robust, gf)

            new_t, new_res = cpu_timed(new, args.repeat)
            base_t, base_res = cpu_timed(old, args.repeat) if not args.skip_baseline else (None, None)
            ratio = f"{base_t / new_t:7.1f}x" if base_t else ""
            print(f"    {family:<32}{'' if base_t is None else f'{base_t:8.2f}':>9}{new_t:8.2f} {ratio:>8}  "
                  f"{'' if base_res is None else f'{base_res.T:9.4f}':>9}{new_res.T:9.4f}  "
                  f"{', '.join(new_res.result.active) or '-'}", flush=True)
    print(f"  (load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()

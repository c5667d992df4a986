"""Durations and residuals over an uncertainty box: Ruckig, Ruckig + shapers, the LP bound, the flat plans.

Run: .venv/bin/python benchmarks/bench_comparison.py [--quick] [--uniform]

Problem 2 of the paper (0.4 m -> 0 on the experiment's beam, limits = the peaks of the paper's
T = 3 s, s = 1.5 plan; with --uniform also a uniform beam with a lighter tip, 0.3 m, v/a/j =
0.5/2/20). The box: tip mass +-10 % with EI +-5 % at once (DESIGN.md: ZVDD is the best classical
shaper there). Every residual is max |tip - end| after T on a Hermite FE plant (n = 50) simulated from
rest, on the 5 x 5 grid of the box (corners included). Rows:

- Ruckig (time-optimal jerk-limited) alone and with each shaper of integration.shapers on the
  nominal first mode (SI over the box's band of first frequencies, 5 % vibration);
- the LP lower bound (integration.lower_bound) without vibration constraints (= Ruckig) and with
  residual <= the tolerance at the box's design samples (modes 1, 2);
- the flat plans: Gevrey --fastest, shaped --fastest (its three widths), and the tolerance design
  (fmu_planner.robust) with the tolerance set to the best shaper's worst residual over the box (so the
  durations compare at equal robustness), as plan --fastest makes it and (without --quick) with the
  width search (s = 1.9, 1.95; shaped_fastest refine=True).

Durations are printed as ratios against Ruckig's and the LP bound's, both computed in the same run;
the robust plan's planning CPU time is printed beside the zeros design's (the baseline) measured here.
Needs the optional extra 'compare' (PyPI ruckig).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from flatbeam.fmu_planner.fastest import fastest  # noqa: E402
from flatbeam.fmu_planner.limits import Limits, signal_peaks  # noqa: E402
from flatbeam.fmu_planner.planner import AUTO_N_MAX, Transfer, make_plan, problem  # noqa: E402
from flatbeam.fmu_planner.robust import Robust, box_modes, residual_target  # noqa: E402
from flatbeam.fmu_planner.shaped import CLI_WIDTH_FACTORS, default_width, shaped_fastest  # noqa: E402
from flatbeam.integration.comparison import PlanCart, baseline_carts, box_residuals  # noqa: E402
from flatbeam.integration.lower_bound import lower_bound  # noqa: E402
from flatbeam.integration.shapers import SHAPERS  # noqa: E402
from flatbeam.symbolic.beam import Beam  # noqa: E402
from flatbeam.symbolic.generating import generating_functions  # noqa: E402

BOX = {"m": 0.1, "EI": 0.05}


def moves(uniform: bool):
    beam, transfer = problem(2)
    pk = signal_peaks(make_plan(beam, transfer))
    yield ("Problem 2 (experiment's beam, 0.4 m -> 0)", beam, transfer,
           Limits(velocity=pk["f'"].peak, acceleration=pk["f''"].peak, jerk=pk["f'''"].peak))
    if uniform:
        beam = Beam(L="0.6", m="0.2", J="1e-4", rho="0.2", EI="0.5")
        yield ("uniform beam (L 0.6 m, EI 0.5, rho 0.2, m 0.2), 0 -> 0.3 m", beam,
               Transfer(T=3.0, s=1.5, start=0.0, end=0.3), Limits(velocity=0.5, acceleration=2.0, jerk=20.0))


def cpu(fn):
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def table(rows, ruckig, bound):
    width = max(len(r[0]) for r in rows) + 2
    print(f"  {'trajectory':<{width}}{'duration':>10}{'x Ruckig':>10}{'x LP bound':>11}{'nominal':>10}"
          f"{'worst, box':>12}{'claimed':>10}")
    for label, T, nominal, worst, claimed in rows:
        print(f"  {label:<{width}}{T:>9.3f}s{T / ruckig:>10.3f}{T / bound:>11.3f}{nominal:>10.1e}{worst:>12.2e}"
              f"{'' if claimed is None else format(claimed, '.2e'):>10}")


def run(quick: bool, uniform: bool) -> None:
    spec_box = Robust(dict(BOX), tolerance=1.0)
    samples = spec_box.samples(5)
    nominal_index = samples.index({k: 1.0 for k in BOX})
    for title, beam, transfer, limits in moves(uniform):
        t0 = time.perf_counter()
        gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
        start, end = transfer.p0.value, transfer.pT.value
        band = box_modes(beam, spec_box.samples(2), count=1, nominal_gf=gf).omega[:, 0]
        carts = baseline_carts(beam, start, end, limits.velocity, limits.acceleration, limits.jerk,
                               kinds=tuple(SHAPERS), band=(float(band.min()), float(band.max())))
        fe = box_residuals(beam, carts, end, samples)
        shapers = [lab for lab in carts if "+" in lab]
        best = min(shapers, key=lambda lab: fe[lab].max())
        tol = float(fe[best].max())
        spec = Robust(dict(BOX), tolerance=tol)
        free = lower_bound(start, end, limits)
        target = residual_target(beam, spec, nominal_gf=gf)
        bound = lower_bound(start, end, limits, target.design, tol)
        rows = [(lab, c.duration, fe[lab][nominal_index], fe[lab].max(), None) for lab, c in carts.items()]
        rows += [("LP lower bound, no vibration constraint", free.T, np.nan, np.nan, None),
                 (f"LP lower bound, residual <= {tol:.2e} m (design samples)", bound.T, np.nan, np.nan, None)]
        plans = {}
        fg = fastest(beam, transfer, limits, s_range=(1.8, 1.95) if quick else (1.05, 1.95), gf=gf)
        plans[f"flat, Gevrey fastest (s = {fg.s:.3f})"] = (fg.plan, None)
        w = default_width(limits, end - start)
        widths = tuple(round(w * f, 4) for f in CLI_WIDTH_FACTORS)  # as plan --fastest
        sh = shaped_fastest(beam, start, end, limits, s_values=(1.9,), w_values=widths, gf=gf)
        plans[f"flat, shaped fastest (s = 1.9, w = {sh.plan.w:.3g} s)"] = (sh.plan, None)
        t_rob, rob = cpu(lambda: shaped_fastest(beam, start, end, limits, s_values=(1.9,), w_values=widths, gf=gf,
                                                residual=residual_target(beam, spec, nominal_gf=gf)))
        plans[f"flat, robust, tolerance {tol:.2e} m (w = {rob.plan.w:.3g} s)"] = (rob.plan, rob.residual.worst)
        if not quick:
            t_search, found = cpu(lambda: shaped_fastest(beam, start, end, limits, s_values=(1.9, 1.95), gf=gf,
                                                         residual=target, refine=True))
            plans[f"flat, robust, width search (s = {found.plan.s:g}, w = {found.plan.w:.3g} s)"] = (
                found.plan, found.residual.worst)
        fe_plans = box_residuals(beam, {lab: PlanCart(p) for lab, (p, _) in plans.items()}, end, samples)
        rows += [(lab, p.T, fe_plans[lab][nominal_index], fe_plans[lab].max(), claim)
                 for lab, (p, claim) in plans.items()]
        print(f"\n== {title}; limits |f'| <= {limits.velocity:.4g} m/s, |f''| <= {limits.acceleration:.4g} m/s^2, "
              f"|f'''| <= {limits.jerk:.4g} m/s^3; box: tip mass +-10 %, EI +-5 % ({len(samples)} FE plants, n = 50)")
        table(rows, carts["Ruckig (time-optimal, jerk-limited)"].duration, bound.T)
        print(f"  best shaper over the box: {best} (worst {tol:.2e} m), the robust plan's tolerance")
        t_zero, _ = cpu(lambda: shaped_fastest(beam, start, end, limits, s_values=(1.9,), w_values=widths, gf=gf,
                                               robust_frequencies=np.unique(band)))
        print(f"  planning CPU: robust tolerance design {t_rob:.2f} s (box and search over {len(widths)} widths), "
              f"zeros design at the box's first frequencies {t_zero:.2f} s (baseline); ratio {t_zero / t_rob:.2f}x"
              + ("" if quick else f"; the width search {t_search:.1f} s"))
        print(f"  ({time.perf_counter() - t0:.0f} s wall; load {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="Gevrey --fastest over s in [1.8, 1.95] only, no width search")
    ap.add_argument("--uniform", action="store_true", help="also the uniform beam")
    args = ap.parse_args()
    run(args.quick, args.uniform)

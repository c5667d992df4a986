"""Durations, residuals, planning CPU over an uncertainty box: Ruckig, + shapers, the LP bounds, the flat plans.

Run: .venv/bin/python benchmarks/bench_comparison.py [--quick] [--uniform]

Two moves (issue 24): Problem 2 of the paper (0.4 m -> 0 on the experiment's beam, limits = the peaks of
the paper's T = 3 s, s = 1.5 plan) and the long uniform beam (L = 1.2 m, EI = 50 N m^2, rho = 2 kg/m, tip
1 kg, J = 0.01 kg m^2; 0 -> 1 m within v/a/j = 1/4/40); with --uniform also a short uniform beam with a
light tip (0.3 m, v/a/j = 0.5/2/20). The box: tip mass +-10 % with EI +-5 % at once. Every residual is
max |tip - end| over 3 s after T on a Hermite FE plant (n = 50) simulated from rest, on the 5 x 5 grid of
the box (corners included). Rows:

- Ruckig (time-optimal jerk-limited) alone and with each shaper of integration.shapers on the nominal
  first mode (SI over the box's band of first frequencies), and each shaper on modes 1 and 2 (two shapers
  in series);
- the LP lower bounds (integration.lower_bound, piecewise-constant jerk on 3000 intervals): without
  vibration constraints (= Ruckig), with modes 1 and 2 of the nominal plant left at rest (the
  vibration-free bound the fastest non-robust plan is measured against), and with residual <= the
  tolerance at the box's design samples;
- the flat plans of fmu_planner.fastest.fastest_plan, as ``plan --fastest --family ...`` makes them:
  gevrey, shaped, fastest (the shorter), and the tolerance design with the tolerance = the best shaper's
  worst residual over the box (so the durations compare at equal robustness).

Columns: duration, x Ruckig, x the vibration-free bound, nominal and worst residual over the box, the
plan's own claim, and the planning CPU (time.process_time of making the trajectory from the limits: the
generating functions, the box's modes and the search included; Ruckig's and a shaper's own design for the
baselines). The goals checked and printed: the robust plan <= 0.85 x the best shaper's duration, the
fastest non-robust plan <= 1.03 x the vibration-free bound, the LP bound without constraints = Ruckig.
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

from flatbeam.fmu_planner.fastest import fastest_plan  # noqa: E402
from flatbeam.fmu_planner.limits import Limits, signal_peaks  # noqa: E402
from flatbeam.fmu_planner.planner import AUTO_N_MAX, Transfer, make_plan, problem  # noqa: E402
from flatbeam.fmu_planner.robust import Robust, box_modes, natural_frequencies, residual_target  # noqa: E402
from flatbeam.integration.comparison import PlanCart, RuckigCart, ShapedCart, box_residuals  # noqa: E402
from flatbeam.integration.lower_bound import lower_bound  # noqa: E402
from flatbeam.integration.shapers import SHAPERS, si  # noqa: E402
from flatbeam.symbolic.beam import Beam  # noqa: E402
from flatbeam.symbolic.generating import _MEMO as generated  # noqa: E402  (emptied before each planning timing)
from flatbeam.symbolic.generating import generating_functions  # noqa: E402

BOX = {"m": 0.1, "EI": 0.05}
AFTER = 3.0  # s of residual after the move
INTERVALS = 3000  # the LP bounds' jerk intervals


def moves(uniform: bool):
    beam, transfer = problem(2)
    pk = signal_peaks(make_plan(beam, transfer))
    yield ("Problem 2 (experiment's beam, 0.4 m -> 0)", beam, transfer,
           Limits(velocity=pk["f'"].peak, acceleration=pk["f''"].peak, jerk=pk["f'''"].peak))
    yield ("long uniform beam (L 1.2 m, EI 50, rho 2, tip 1 kg, J 0.01), 0 -> 1 m",
           Beam(L="1.2", EI="50", rho="2", m="1", J="0.01"), Transfer(T=3.0, s=1.5, start=0.0, end=1.0),
           Limits(velocity=1.0, acceleration=4.0, jerk=40.0))
    if uniform:
        yield ("uniform beam (L 0.6 m, EI 0.5, rho 0.2, m 0.2), 0 -> 0.3 m", Beam(L="0.6", m="0.2", J="1e-4",
               rho="0.2", EI="0.5"), Transfer(T=3.0, s=1.5, start=0.0, end=0.3),
               Limits(velocity=0.5, acceleration=2.0, jerk=20.0))


def cpu(fn):
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def planned(fn):
    """(CPU, result) of a planning call that computes its own generating functions (the memo emptied)."""
    generated.clear()
    return cpu(fn)


def table(rows, ruckig, bound):
    width = max(len(r[0]) for r in rows) + 2
    print(f"  {'trajectory':<{width}}{'duration':>10}{'x Ruckig':>10}{'x vib-free':>11}{'nominal':>10}"
          f"{'worst, box':>12}{'claimed':>10}{'CPU':>8}")
    for label, T, nominal, worst, claimed, t_cpu in rows:
        print(f"  {label:<{width}}{T:>9.3f}s{T / ruckig:>10.3f}{T / bound:>11.3f}{nominal:>10.1e}{worst:>12.2e}"
              f"{'' if claimed is None else format(claimed, '.2e'):>10}"
              f"{'' if t_cpu is None else format(t_cpu, '.2f') + 's':>8}")


def run(quick: bool, uniform: bool) -> None:
    spec_box = Robust(dict(BOX), tolerance=1.0)
    samples = spec_box.samples(3 if quick else 5)
    nominal_index = samples.index({k: 1.0 for k in BOX})
    for title, beam, transfer, limits in moves(uniform):
        t0 = time.perf_counter()
        gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
        start, end = transfer.p0.value, transfer.pT.value
        v, a, j = limits.velocity, limits.acceleration, limits.jerk
        omega = natural_frequencies(beam, 2, gf=gf)
        band = box_modes(beam, spec_box.samples(2), count=1, nominal_gf=gf).omega[:, 0]
        carts, t_cpu = {}, {}
        t_cpu["Ruckig (time-optimal, jerk-limited)"], rk = cpu(lambda: RuckigCart(start, end, v, a, j))
        carts["Ruckig (time-optimal, jerk-limited)"] = rk
        for kind in SHAPERS:
            label = f"Ruckig + {kind} (mode 1)"
            t_cpu[label], carts[label] = cpu(lambda: ShapedCart(RuckigCart(start, end, v, a, j), kind, omega[0]))
            label = f"Ruckig + {kind} (modes 1, 2)"
            t_cpu[label], carts[label] = cpu(lambda: ShapedCart(ShapedCart(RuckigCart(start, end, v, a, j), kind,
                                                                           omega[0]), kind, omega[1]))
        label = f"Ruckig + SI ({band.min():.4g}..{band.max():.4g} rad/s)"
        t_cpu[label], carts[label] = cpu(lambda: ShapedCart(RuckigCart(start, end, v, a, j),
                                                            si(band.min(), band.max())))
        fe = box_residuals(beam, carts, end, samples, after=AFTER)
        shapers = [lab for lab in carts if "+" in lab]
        best = min(shapers, key=lambda lab: fe[lab].max())
        tol = float(fe[best].max())
        spec = Robust(dict(BOX), tolerance=tol)
        free = lower_bound(start, end, limits, intervals=INTERVALS)
        still = lower_bound(start, end, limits, zeros=omega, intervals=INTERVALS)
        target = residual_target(beam, spec, nominal_gf=gf)
        robust_bound = lower_bound(start, end, limits, target.design, tol, intervals=INTERVALS)
        rows = [(lab, c.duration, fe[lab][nominal_index], fe[lab].max(), None, t_cpu[lab]) for lab, c in carts.items()]
        rows += [("LP lower bound, no vibration constraint", free.T, np.nan, np.nan, None, None),
                 ("LP lower bound, modes 1, 2 at rest (vibration-free)", still.T, np.nan, np.nan, None, None),
                 (f"LP lower bound, residual <= {tol:.2e} m (design samples)", robust_bound.T, np.nan, np.nan, None,
                  None)]
        plans = {}
        for family in ("gevrey", "shaped", "fastest"):
            t, res = planned(lambda: fastest_plan(beam, transfer, limits, family))
            plans[f"flat, --fastest --family {family} ({res.family}, T search {res.result.T:.4f} s)"] = (
                res.plan, None, t)
            if family == "fastest":
                fast = res
        t, rob = planned(lambda: fastest_plan(beam, transfer, limits, robust=spec))
        plans[f"flat, robust, tolerance {tol:.2e} m (w = {rob.plan.w:.3g} s)"] = (rob.plan, rob.result.residual.worst,
                                                                                  t)
        fe_plans = box_residuals(beam, {lab: PlanCart(p) for lab, (p, _, _) in plans.items()}, end, samples,
                                 after=AFTER)
        rows += [(lab, p.T, fe_plans[lab][nominal_index], fe_plans[lab].max(), claim, t)
                 for lab, (p, claim, t) in plans.items()]
        print(f"\n== {title}; limits |f'| <= {v:.4g} m/s, |f''| <= {a:.4g} m/s^2, |f'''| <= {j:.4g} m/s^3; box: "
              f"tip mass +-10 %, EI +-5 % ({len(samples)} FE plants, n = 50, {AFTER:g} s after T); modes 1, 2: "
              f"{omega[0]:.4g}, {omega[1]:.4g} rad/s")
        table(rows, rk.duration, still.T)
        print(f"  best shaper over the box: {best} (worst {tol:.2e} m, {carts[best].duration:.3f} s), the robust "
              f"plan's tolerance")
        print(f"  goals: robust / best shaper = {rob.T / carts[best].duration:.3f} (<= 0.85); fastest non-robust / "
              f"vibration-free bound = {fast.T / still.T:.3f} (<= 1.03); LP bound without constraints / Ruckig = "
              f"{free.T / rk.duration:.4f}; every flat plan's nominal residual <= 1e-8 m: "
              f"{all(fe_plans[lab][nominal_index] <= 1e-8 for lab in plans)}")
        print(f"  ({time.perf_counter() - t0:.0f} s wall; load {os.getloadavg()[0]:.2f})", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the box on a 3 x 3 grid of FE plants")
    ap.add_argument("--uniform", action="store_true", help="also the short uniform beam")
    args = ap.parse_args()
    run(args.quick, args.uniform)

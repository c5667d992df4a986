"""Durations and residuals: Ruckig, Ruckig + ZV/ZVD and the project's plans, nominal and under tip-mass error.

Run: .venv/bin/python benchmarks/bench_comparison.py [--quick]

Two moves: Problem 2 of the paper (0.4 m -> 0 on the experiment's beam, limits = the peaks of the
paper's T = 3 s, s = 1.5 plan) and a uniform beam with a lighter tip (0.3 m, v/a/j = 0.5/2/20).
Every residual is max |tip - end| after T on a Hermite FE plant (n = 50) simulated from rest;
durations are printed as ratios against Ruckig's time-optimal duration computed in the same run.
Needs the optional extra 'compare' (PyPI ruckig).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flatbeam.fmu_planner.fastest import fastest  # noqa: E402
from flatbeam.fmu_planner.limits import Limits, signal_peaks  # noqa: E402
from flatbeam.fmu_planner.planner import AUTO_N_MAX, Transfer, make_plan, problem  # noqa: E402
from flatbeam.fmu_planner.robust import Robust, robust_frequencies  # noqa: E402
from flatbeam.fmu_planner.shaped import ShapedDesigner, default_width, shaped_fastest  # noqa: E402
from flatbeam.integration.comparison import PlanCart, baseline_carts, compare  # noqa: E402
from flatbeam.symbolic.beam import Beam  # noqa: E402
from flatbeam.symbolic.generating import generating_functions  # noqa: E402


def moves():
    beam, transfer = problem(2)
    pk = signal_peaks(make_plan(beam, transfer))
    yield ("Problem 2 (experiment's beam, 0.4 m -> 0)", beam, transfer,
           Limits(velocity=pk["f'"].peak, acceleration=pk["f''"].peak, jerk=pk["f'''"].peak))
    uniform = Beam(L="0.6", m="0.2", J="1e-4", rho="0.2", EI="0.5")
    yield ("uniform beam (L 0.6 m, EI 0.5, rho 0.2, m 0.2), 0 -> 0.3 m", uniform,
           Transfer(T=3.0, s=1.5, start=0.0, end=0.3), Limits(velocity=0.5, acceleration=2.0, jerk=20.0))


def run(quick: bool = False) -> None:
    for title, beam, transfer, limits in moves():
        t0 = time.perf_counter()
        gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
        start, end = transfer.p0.value, transfer.pT.value
        carts = baseline_carts(beam, start, end, limits.velocity, limits.acceleration, limits.jerk)
        carts[f"flat, Gevrey s = {transfer.s}, T = {transfer.T:g} s"] = PlanCart(make_plan(beam, transfer, gf=gf))
        fg = fastest(beam, transfer, limits, s_range=(1.8, 1.95) if quick else (1.05, 1.95), gf=gf)
        carts[f"flat, Gevrey fastest (s = {fg.s:.3f})"] = PlanCart(fg.plan)
        w = default_width(limits, end - start)
        shaped = shaped_fastest(beam, start, end, limits, s_values=(1.9,), w_values=(w,) if quick else (w, 1.5 * w),
                                gf=gf)
        carts[f"flat, shaped fastest (s = 1.9, w = {shaped.plan.w:.3g} s)"] = PlanCart(shaped.plan)
        for label, spec in (("robust, first order (zero at omega_1)", Robust({"m": 0.1}, points=1)),
                            ("robust, zeros at omega_1 of tip mass x0.95, x1.05", Robust({"m": 0.05}, points=2))):
            freqs = robust_frequencies(beam, spec)
            rob = ShapedDesigner(beam, start, end, limits, s=1.9, w=w, gf=gf, robust_frequencies=freqs).fastest()
            carts[f"flat, {label}"] = PlanCart(rob.plan)
        comp = compare(beam, end, carts, n=50, dt=5e-4)
        print(f"\n== {title}; limits |f'| <= {limits.velocity:.4g} m/s, |f''| <= {limits.acceleration:.4g} m/s^2, "
              f"|f'''| <= {limits.jerk:.4g} m/s^3")
        print(comp.duration_table(reference="Ruckig (time-optimal, jerk-limited)"))
        print("\nresidual after T [m] with the plant's tip mass scaled (plans made for the nominal beam):")
        print(comp.error_table())
        print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="Gevrey --fastest over s in [1.8, 1.95], one shaped width")
    run(ap.parse_args().quick)

"""Whole co-simulation of Problem 2 (3000 steps of 1 ms plus 2 s after): wall time.

Prints, in one run: the fmpy master (planner FMU -> plant FMU, input derivatives passed), as a
ratio against the baseline measured here, the Python reference plant (same FD mesh) integrated
by scipy.integrate.solve_ivp (Radau, sparse Jacobian, rtol 1e-6) with the planner in Python, and
against the same coupled system run from its SSP archive by libcosim (libcosimpy).

    python benchmarks/bench_system.py
"""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _baselines import radau_cart_frame  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from _timing import timed  # noqa: E402

from flatbeam.fmu_planner.planner import make_plan, problem  # noqa: E402
from flatbeam.integration.scenario import run_python_plant  # noqa: E402
from flatbeam.integration.ssp import simulate_with_libcosim  # noqa: E402
from flatbeam.integration.system import build_system, export_ssp, run_system  # noqa: E402


def solve_ivp_run(plan, model, t_end):
    """The Radau baseline driven by the Python planner's f''(t); returns (t, tip)."""
    t = np.linspace(0, t_end, int(round(t_end / 1e-3)) + 1)
    sol = radau_cart_frame(model, lambda s: plan.signals(np.array([min(max(s, 0.0), plan.T)])).f_ddot[0],
                           t_end, t, rtol=1e-6, atol=1e-10)
    f = plan.signals(t).f
    return t, model.outputs["tip"](sol.y[:model.n].T + np.outer(f, model.r), f)


def main():
    plan = make_plan(*problem(2))
    t_end = plan.T + 2.0
    with tempfile.TemporaryDirectory() as work:
        fmus = build_system(plan, work, name="bench")
        ssp = export_ssp(plan, fmus, os.path.join(work, "bench.ssp"))
        t_master, (result, _) = timed(lambda: run_system(plan, fmus), 3)
        t_cosim, _ = timed(lambda: simulate_with_libcosim(ssp, t_end, 1e-3, "plant", ["tip"]), 3)
        t_ivp, (t, tip_ivp) = timed(lambda: solve_ivp_run(plan, fmus.model, t_end), repeat=1)
        ref, _ = run_python_plant(plan, fmus.model)
    err_ivp = np.abs(tip_ivp - ref.tip).max()
    err_fmu = np.abs(result["plant.tip"] - ref.tip).max()
    print(f"baseline  Python plant + scipy solve_ivp Radau (rtol 1e-6): {t_ivp:8.3f} s  (tip error {err_ivp:.1e} m)")
    print(f"fmpy master, planner FMU -> plant FMU, 5000 steps:          {t_master:8.3f} s  (tip error {err_fmu:.1e} m)"
          f"  {t_ivp / t_master:6.1f}x faster than the baseline, goal <= 0.3 s")
    print(f"libcosim running the SSP archive (zero-order hold inputs):   {t_cosim:8.3f} s  "
          f"-> the fmpy master takes {t_master / t_cosim:.2f}x libcosim's time")


if __name__ == "__main__":
    main()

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
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.integrate  # noqa: E402
import scipy.sparse  # noqa: E402

from fmu_planner.planner import make_plan, problem  # noqa: E402
from integration.scenario import run_python_plant  # noqa: E402
from integration.ssp import simulate_with_libcosim  # noqa: E402
from integration.system import build_system, export_ssp, run_system  # noqa: E402


def timed(fn, repeat=3):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def solve_ivp_run(plan, model, t_end):
    """M u'' + K u = relative_load f'' in the cart frame, Radau with the sparse Jacobian."""
    M = model.M.diagonal()
    K = model.K
    load = model.relative_load
    n = model.n
    jac = scipy.sparse.bmat([[None, scipy.sparse.identity(n)], [-scipy.sparse.diags(1 / M) @ K, None]]).tocsc()

    def rhs(t, y):
        f_dd = plan.signals(np.array([min(max(t, 0.0), plan.T)])).f_ddot[0]
        u, v = y[:n], y[n:]
        return np.concatenate((v, (load * f_dd - K @ u) / M))

    t = np.linspace(0, t_end, int(round(t_end / 1e-3)) + 1)
    sol = scipy.integrate.solve_ivp(rhs, (0, t_end), np.zeros(2 * n), method="Radau", t_eval=t,
                                    jac=jac, rtol=1e-6, atol=1e-10)
    c = model.outputs["tip"].c
    return t, sol.y[:n].T @ c + model.outputs["tip"].d0 * plan.signals(t).f + (c @ model.r) * plan.signals(t).f


def main():
    plan = make_plan(*problem(2))
    t_end = plan.T + 2.0
    with tempfile.TemporaryDirectory() as work:
        fmus = build_system(plan, work, name="bench")
        ssp = export_ssp(plan, fmus, os.path.join(work, "bench.ssp"))
        t_master, (result, _) = timed(lambda: run_system(plan, fmus))
        t_cosim, _ = timed(lambda: simulate_with_libcosim(ssp, t_end, 1e-3, "plant", ["tip"]))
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

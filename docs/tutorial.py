"""flatbeam tutorial: describe a beam, inspect c_l, plan within limits, export and co-simulate the FMUs,
run a small robustness sweep. ``python docs/tutorial.py [OUT_DIR]``; tests/test_tutorial.py runs
``main`` and checks the numbers it returns."""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import flatbeam
from flatbeam.plant.model import natural_frequencies


def describe_beam() -> flatbeam.Beam:
    # 1. The experiment's tapered beam: numbers are read exactly, profiles are expressions in x.
    return flatbeam.Beam(L="0.5", m="0.402", J="1.9e-4", rho="0.11*(1+3*x)", EI="0.297*(1+3*x)")


def inspect_coefficients(beam: flatbeam.Beam) -> dict:
    # 2. g_k, h_k exactly (EI = c (1 + beta x)^p admits closed forms), boundary values to 30 digits.
    gf = flatbeam.generating_functions(beam, N=20, digits=30)
    print("methods:", set(gf.methods))
    print(gf.latex(1))  # what `flatbeam coefficients --latex 1` prints
    c = flatbeam.series_coefficients(gf).input  # f = sum_l c_l p^(2l)
    for l in range(4):
        print(f"c_{l} = {float(c[l]):.12g}")
    # The cross-check of the method: sum_l c_l lambda^l = 0 at lambda = -omega^2 for every natural
    # frequency omega of the beam clamped to a standing cart.
    lam = np.roots([float(v) for v in reversed(c[:12])])
    series_omega = np.sort(np.sqrt(-lam[(abs(lam.imag) < 1e-9 * abs(lam)) & (lam.real < 0)].real))[:2]
    plant_omega = natural_frequencies(flatbeam.HermiteBeam(beam, 40), 2)
    print("first frequencies from c_l:", series_omega, "rad/s; from the FE plant:", plant_omega)
    return {"gf": gf, "c": c, "series_omega": series_omega, "plant_omega": plant_omega}


def plan_within_limits(beam: flatbeam.Beam, gf) -> dict:
    # 3. A 0.4 m rest-to-rest move in T = 3 s, checked against the drive's limits.
    transfer = flatbeam.Transfer(T=3.0, s=1.5, N=20, start=0.4, end=0.0)
    plan = flatbeam.make_plan(beam, transfer, gf)
    limits = flatbeam.Limits(velocity=0.6, acceleration=2.6, jerk=30.0)
    report = flatbeam.check(plan, limits)
    for row in report.rows:
        print(f"{row.name}: peak {row.peak:.6g} at t = {row.time:.4g} s, limit {row.limit:g}, ok = {row.ok}")
    return {"transfer": transfer, "plan": plan, "limits": limits, "report": report}


def export_and_cosimulate(beam, transfer, plan, out: Path) -> dict:
    # 4. Both FMUs for this machine only (every desktop platform is the default).
    planner = flatbeam.export_planner_fmu(out / "planner.fmu", beam, transfer, platforms="host")
    plant = flatbeam.export_plant_fmu(out / "plant.fmu", beam, 150, f0=0.4, platforms="host")
    # 5. Planner -> plant in FMPy, 1 ms steps to T + 1 s; the plant starts at rest at f(0).
    result = flatbeam.cosimulate(planner, plant, plan.T + 1.0, 1e-3,
                                 connections={"f": "f", "f_dot": "f_dot", "f_ddot": "f_ddot"},
                                 record={"planner": ["f"], "plant": ["tip"]})
    t = result.t
    fmu_vs_python = float(np.max(np.abs(result["planner.f"] - plan.signals(t).f)))
    after = t > plan.T
    residual = float(np.max(np.abs(result["plant.tip"][after] - transfer.end)))
    print(f"planner FMU vs Python plan: {fmu_vs_python:.2e} m; residual after T: {residual:.3e} m")
    return {"fmu_vs_python": fmu_vs_python, "residual": residual}


STUDY = """\
[beam]                # the experiment's beam (every missing key: the paper's Problem 2)
[transfer]
T = 3.0
[plant]
kind = "fe"           # the Hermite FE plant in Python
n = 20
after = 1.0
[sweep.plant]         # model error: the plant's tip mass, the plan stays nominal
m = { linspace = [-0.05, 0.05, 3], relative = true }
"""


def robustness_sweep(out: Path) -> dict:
    # 6. The nominal plan on plants whose tip mass is 5 % off, in this process (workers=0, no dask).
    from flatbeam.integration.sweep import run_study  # needs the sweep extra (pyarrow)

    (out / "study.toml").write_text(STUDY)
    study = flatbeam.load_study(out / "study.toml")
    result = run_study(study, out / "sweep", workers=0, progress=False, figures=False)
    rows = sorted(result.rows, key=lambda r: r["plant.m.rel"])
    for r in rows:
        print(f"tip mass {r['plant.m.rel']:+.0%}: residual {r['residual']:.2e} m ({r['status']})")
    return {"rows": rows}


def main(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    beam = describe_beam()
    found = inspect_coefficients(beam)
    planned = plan_within_limits(beam, found["gf"])
    cosim = export_and_cosimulate(beam, planned["transfer"], planned["plan"], out)
    return found | planned | cosim | robustness_sweep(out)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))

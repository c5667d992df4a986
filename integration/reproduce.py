"""`flatbeam reproduce`: the paper's Section 5, end to end.

For each case (Problems 1 and 2, or the user's config): plan it, build the
planner FMU and the plant FMU, co-simulate them with fmpy past T, drive the same
plan through the Python reference plant, and report the figures of merit; then
draw the paper's Figures 2-4.
"""

from __future__ import annotations

import json
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from fmu_planner.planner import Transfer, load_config, make_plan, problem
from plant import simulate
from symbolic.beam import Beam
from symbolic.generating import generating_functions

from .plots import plot_plan, plot_profile, plot_tip
from .scenario import cart_signal, run_python_plant
from .system import build_system, export_ssp, run_system

AFTER = 2.0  # seconds simulated past T, where residual vibration shows


@contextmanager
def step(label: str):
    """Print a step as it starts and how long it took, so a long run shows progress."""
    print(f"  {label} ...", end="", flush=True)
    t0 = time.perf_counter()
    yield
    print(f" {time.perf_counter() - t0:.2f} s", flush=True)


def cases(config: str | None) -> list[tuple[str, Beam, Transfer]]:
    if config is None:
        return [(f"problem {n}", *problem(n)) for n in (1, 2)]
    beam, transfer = load_config(config)
    return [(Path(config).stem, beam, transfer)]


def run(out: str | Path = "out", config: str | None = None, n_intervals: int = 150) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    todo = cases(config)
    print(f"beam: {todo[0][1].describe()}")
    with step("generating functions k <= 30 and series coefficients"):
        gf = generating_functions(todo[0][1], N=30, digits=30)
    summary, plans, cosims = {}, {}, {}
    for name, beam, transfer in todo:
        t0 = time.perf_counter()
        slug = name.replace(" ", "")
        with step(f"{name}: plan (T = {transfer.T} s, s = {transfer.s}, N = {transfer.N})"):
            plan = make_plan(beam, transfer, gf=gf)
        with step(f"{name}: build planner and plant FMUs ({n_intervals} intervals)"):
            fmus = build_system(plan, out, n_intervals, name=slug)
        with step(f"{name}: co-simulate with fmpy to T + {AFTER:g} s, 1 ms steps"):
            cosim, m = run_system(plan, fmus, AFTER)
        with step(f"{name}: same plan on the Python reference plant"):
            _, ref = run_python_plant(plan, fmus.model, AFTER)
        export_ssp(plan, fmus, out / f"{slug}_system.ssp", AFTER)
        plans[name], cosims[name] = plan, cosim
        summary[name] = {"max_abs_f": m.max_abs_f, "tip_at_T": m.tip_at_T, "residual_after_T": m.residual,
                         "residual_python_plant": ref.residual, "energy_ratio": m.energy_ratio, "N": plan.N,
                         "wall_time": time.perf_counter() - t0}
    with step("figures 2-4"):
        figures(out, plans, cosims, n_intervals)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print_summary(summary)
    print(f"\nwrote {out}/: figure2_inputs.png figure3_profile.png figure4_tip.png summary.json, FMUs, SSP")
    return summary


def figures(out: Path, plans: dict, cosims: dict, n_intervals: int) -> None:
    sigs = [(name, plan.signals(np.linspace(0, plan.T, 3001))) for name, plan in plans.items()]
    plot_plan(out / "figure2_inputs.png", sigs)
    # Figure 3: w(x, t) of the first case, simulated (the paper's figure is a simulation)
    name, plan = next(iter(plans.items()))
    from plant import FiniteDifferenceBeam

    model = FiniteDifferenceBeam(plan.beam, n_intervals)
    z0 = plan.start_state(model.x)
    sim = simulate(model, cart_signal(plan), plan.T, 0.01, w0=z0["w"], w0_t=z0["w_t"], nodes=True)
    plot_profile(out / "figure3_profile.png", sim.x, sim.t, sim.w, title=f"w(x, t), {name} (finite differences)")
    # Figure 4: tip of the last case: planned, and the plant FMU driven by the planner FMU
    name, plan = list(plans.items())[-1]
    cosim = cosims[name]
    plot_tip(out / "figure4_tip.png", [("planned", cosim.t, plan.signals(cosim.t).tip),
                                        ("plant FMU driven by planner FMU", cosim.t, cosim["plant.tip"])])


def print_summary(summary: dict) -> None:
    head = (f"{'case':<12}{'max|f| m':>10}{'tip at T m':>13}{'residual m':>13}{'(Python plant)':>16}"
            f"{'E(T)/Emax':>11}{'N':>4}{'wall s':>8}")
    print("\n" + head)
    for name, r in summary.items():
        print(f"{name:<12}{r['max_abs_f']:>10.4f}{r['tip_at_T']:>13.2e}{r['residual_after_T']:>13.2e}"
              f"{r['residual_python_plant']:>16.2e}{r['energy_ratio']:>11.1e}{r['N']:>4}{r['wall_time']:>8.2f}")

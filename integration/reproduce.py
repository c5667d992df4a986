"""`flatbeam reproduce`: the paper's Section 5, end to end.

Steps: generating functions and c_l; Problems 1 and 2 planned; (as they are
available) both FMUs built and co-simulated; a summary table and Figures 2-4.
"""

from __future__ import annotations

import json
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from fmu_planner.planner import MotionPlan, Transfer, make_plan, problem
from symbolic.beam import Beam
from symbolic.generating import generating_functions

from .plots import plot_plan, plot_profile, plot_tip


@contextmanager
def step(label: str, stream=sys.stdout):
    """Print a step as it starts and how long it took, so a long run shows progress."""
    print(f"  {label} ...", end="", flush=True, file=stream)
    t0 = time.perf_counter()
    yield
    print(f" {time.perf_counter() - t0:.2f} s", file=stream, flush=True)


def scenarios(config: str | None) -> list[tuple[str, Beam, Transfer]]:
    if config is None:
        return [(f"problem {n}", *problem(n)) for n in (1, 2)]
    from fmu_planner.planner import load_config

    beam, transfer = load_config(config)
    return [(Path(config).stem, beam, transfer)]


def run(out: str | Path = "out", config: str | None = None) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cases = scenarios(config)
    beam = cases[0][1]
    print(f"beam: {beam.describe()}")
    with step("generating functions k <= 30 and series coefficients"):
        gf = generating_functions(beam, N=30, digits=30)
        co = gf.coefficients()
    plans: dict[str, MotionPlan] = {}
    for name, b, tr in cases:
        with step(f"plan {name} (T = {tr.T} s, s = {tr.s}, N = {tr.N})"):
            plans[name] = make_plan(b, tr, gf=gf)
    summary = {}
    for name, plan in plans.items():
        t = np.linspace(0, plan.T, 3001)
        sig = plan.signals(t)
        summary[name] = {"max_abs_f": float(np.abs(sig.f).max()), "planned_tip_at_T": float(sig.tip[-1]),
                         "N": plan.N, "truncation": plan.truncation}
    with step("figures"):
        sigs = [(name, plan.signals(np.linspace(0, plan.T, 3001))) for name, plan in plans.items()]
        plot_plan(out / "figure2_inputs.png", sigs)
        first = next(iter(plans.values()))
        x = np.linspace(0, float(first.beam.L), 61)
        t = np.linspace(0, first.T, 301)
        plot_profile(out / "figure3_profile.png", x, t, first.profile(x, t), title=f"planned w(x,t), {next(iter(plans))}")
        last_name, last = list(plans.items())[-1]
        tl = np.linspace(0, last.T, 3001)
        plot_tip(out / "figure4_tip.png", [(f"planned, {last_name}", tl, last.signals(tl).tip)])
    (out / "coefficients.json").write_text(json.dumps({"c": [str(v) for v in co.input], "method": gf.methods}))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print_summary(summary)
    return summary


def print_summary(summary: dict) -> None:
    print(f"\n{'case':<14}{'max|f| [m]':>12}{'tip at T [m]':>15}{'N':>4}{'truncation':>12}")
    for name, row in summary.items():
        print(f"{name:<14}{row['max_abs_f']:>12.4f}{row['planned_tip_at_T']:>15.2e}{row['N']:>4}{row['truncation']:>12.1e}")

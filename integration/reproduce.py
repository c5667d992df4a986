"""`flatbeam reproduce`: the paper's Section 5, end to end, and a one-page report.

For each case (Problems 1 and 2, or the user's config): plan it, build the
planner FMU and the plant FMU, co-simulate them with fmpy past T, drive the same
plan through the Python reference plants (the same finite-difference mesh as the
plant FMU, and a Hermite finite-element mesh, O(h^4)), and report the figures of
merit. The last case is also driven by the series with the paper's printed `+`
sign in c_l. Then the figures, `summary.json`, `figures.json` (what each figure
drew) and `report.html` (one self-contained page).
"""

from __future__ import annotations

import copy
import json
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import mpmath
import numpy as np

from flatbeam.common import settings
from flatbeam.common.files import atomic_write
from flatbeam.fmu_planner.planner import MotionPlan, Transfer, make_plan, problem
from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam, simulate
from flatbeam.plant.model import natural_frequencies
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import GeneratingFunctions, generating_functions

from .background import Background
from .config import Config, read_config
from .plots import TipCase, plot_plan, plot_plan_detail, plot_profile, plot_sign_error, plot_tip
from .report import FigureEntry, write_report
from .scenario import cart_signal, run_python_plant
from .system import build_system, export_ssp, run_system

AFTER = 2.0  # seconds simulated past T, where residual vibration shows
FE_ELEMENTS = 80  # Hermite FE reference plant, O(h^4): residual 1.7e-9 m (Problem 1), 6e-11 m (Problem 2)
PROFILE_STEP = 0.01  # s, time step of the w(x, t) map of Figure 3
PROFILE_AFTER = 1.0  # s past T drawn in Figure 3

FD_LABEL = "Python FD plant"
FMU_LABEL = "plant FMU"
FE_LABEL = f"Python FE plant ({FE_ELEMENTS} el.)"


@contextmanager
def step(label: str):
    """Print a step as it starts and how long it took (wall, and the CPU time of this process and of the
    child processes it waited for, the compilers among them, which a loaded machine does not inflate), so a
    long run shows progress; on stderr, as all progress is (stdout holds the results)."""
    print(f"  {label} ...", end="", file=sys.stderr, flush=True)
    t0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
    try:
        yield
    except BaseException:
        print(file=sys.stderr, flush=True)  # end the step's line: an error is a line of its own
        raise
    children = _children_cpu() - k0
    cpu = f"CPU {time.process_time() - c0:.2f} s"
    if children >= 0.005:
        cpu += f" + {children:.2f} s in child processes"
    print(f" {time.perf_counter() - t0:.2f} s ({cpu})", file=sys.stderr, flush=True)


def _children_cpu() -> float:
    """User and system CPU of the terminated child processes waited for (compilers, tools)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def cases(config: str | Path | Config | None) -> list[tuple[str, Beam, Transfer]]:
    """Problems 1 and 2, or the one case of a config (a path, or the Config the command line read)."""
    if config is None:
        return [(f"problem {n}", *problem(n)) for n in (1, 2)]
    found = config if isinstance(config, Config) else read_config(config)
    return [(Path(found.source).stem, *found.problem)]


@dataclass
class CaseRun:
    """Everything one case produced: the plan and the three plants' runs."""

    plan: MotionPlan
    cosim: object  # CosimResult of planner FMU -> plant FMU
    fd: object  # SimulationResult, Python FD plant (the plant FMU's mesh)
    fe: object  # SimulationResult, Python FE plant
    plus: object | None = None  # SimulationResult of the printed '+' series on the FE plant


def printed_sign_plan(plan: MotionPlan, gf: GeneratingFunctions) -> MotionPlan:
    """The same transfer with the paper's printed formula c_l = sum g_k(L) h'_j(L) + h_k(L) g'_j(L)
    (j + k = l); the correct one has '−'. Only f changes: tip and profile series are the plan's."""
    co = copy.copy(plan.coefficients)
    with mpmath.workdps(gf.working_dps):
        co.input = [mpmath.fsum(gf.g_L[k] * gf.dh_L[l - k] + gf.h_L[k] * gf.dg_L[l - k] for k in range(l + 1))
                    for l in range(len(plan.coefficients.input))]
    return MotionPlan(plan.beam, plan.transfer, co, plan.N, float("nan"), plan.term_sizes)


def run(out: str | Path = "out", config: str | Path | Config | None = None, n_intervals: int = 150,
        extra_figures: list[tuple[str | Path, str]] | None = None, compare: bool = True,
        background: bool | None = None, shown: str | Path | None = None, platforms: str = "host") -> dict:
    """Run every case, write figures, summary.json, figures.json and report.html into ``out``.

    platforms: the binaries of the FMUs it builds (see fmukit.build_fmu); "host" by default, the one
    platform they are run on here (every desktop platform costs a first run minutes of compiling).

    compare: for the paper's problems, also compare with what a user would otherwise pick
    (Ruckig, Ruckig + ZVD) within the same drive limits (integration/comparison.py).

    extra_figures: (path, caption) pairs of further PNG or SVG figures to put into the report
    (see :func:`more_figures`, the place for the comparison figures of other modules).

    background: draw the figures and run the comparison in a second process while this one builds,
    co-simulates and simulates (integration/background.py; the same files, numbers and output as the
    serial path). None: $FLATBEAM_REPRODUCE_BACKGROUND ("0" for the serial path), default on.

    shown: the folder the messages name, when ``out`` is a staging folder that becomes it (the CLI).
    """
    if background is None:
        background = background_setting()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    todo = cases(config)
    beam0 = todo[0][1]
    print(f"beam: {beam0.describe()}")
    with step("generating functions k <= 30 and series coefficients"):
        gf = generating_functions(beam0, N=30, digits=30)
    plans, plan_time = {}, {}
    for name, beam, transfer in todo:  # first, so that the figures of the plans can start
        t0 = time.perf_counter()
        with step(f"{name}: plan (T = {transfer.T} s, s = {transfer.s}, N = {transfer.N})"):
            plans[name] = make_plan(beam, transfer, gf=gf)
        plan_time[name] = time.perf_counter() - t0
    compare = compare and config is None
    summary, runs = {}, {}
    figure_work = Background(_figure_job, out, plans, n_intervals, gf, enabled=background,
                             name="figures 2-5 and the sign error")
    comparison_work = Background(_comparison_job, out, gf, enabled=background and compare,
                                 name="the comparison with Ruckig")
    with comparison_work, figure_work:
        metrics_of, elapsed = {}, dict(plan_time)
        for i, (name, beam, transfer) in enumerate(todo):  # the Python plants first: their figure can start
            t0 = time.perf_counter()
            plan = plans[name]
            with step(f"{name}: same plan on the Python FD plant and on the FE plant ({FE_ELEMENTS} elements)"):
                fd_sim, fd = run_python_plant(plan, FiniteDifferenceBeam(plan.beam, n_intervals), AFTER)
                fe_model = HermiteBeam(beam, FE_ELEMENTS)
                fe_sim, fe = run_python_plant(plan, fe_model, AFTER)
            runs[name] = CaseRun(plan, None, fd_sim, fe_sim)
            metrics_of[name] = {"fd": fd, "fe": fe}
            if i == len(todo) - 1:
                with step(f"{name}: the paper's printed '+' series on the FE plant"):
                    wrong = printed_sign_plan(plan, gf)
                    runs[name].plus, metrics_of[name]["plus"] = run_python_plant(wrong, fe_model, AFTER)
            elapsed[name] += time.perf_counter() - t0
        figure_work.send({name: _curves(r) for name, r in runs.items()})
        for name, beam, transfer in todo:
            t0 = time.perf_counter()
            slug = name.replace(" ", "")
            plan = plans[name]
            with step(f"{name}: build planner and plant FMUs ({n_intervals} intervals)"):
                fmus = build_system(plan, out, n_intervals, name=slug, platforms=platforms)
            with step(f"{name}: co-simulate with fmpy to T + {AFTER:g} s, 1 ms steps"):
                cosim, m = run_system(plan, fmus, AFTER)
            export_ssp(plan, fmus, out / f"{slug}_system.ssp", AFTER)
            runs[name].cosim = cosim
            fd, fe = metrics_of[name]["fd"], metrics_of[name]["fe"]
            summary[name] = {"max_abs_f": m.max_abs_f, "tip_at_T": m.tip_at_T, "residual_after_T": m.residual,
                             "residual_python_plant": fd.residual, "residual_fe_plant": fe.residual,
                             "energy_ratio": m.energy_ratio, "N": plan.N}
            if "plus" in metrics_of[name]:
                summary[name]["residual_printed_plus_fe"] = metrics_of[name]["plus"].residual
            summary[name]["wall_time"] = time.perf_counter() - t0 + elapsed[name]
            figure_work.check()  # a figure or the comparison that failed already stops the run here
            comparison_work.check()
        figure_work.send({name: r.cosim for name, r in runs.items()})
        freqs = natural_frequencies(HermiteBeam(beam0, FE_ELEMENTS), 3) / (2 * np.pi)
        if figure_work.enabled:
            with step("waiting for the figures and the comparison (second and third process)"):
                figs, drawn = figure_work.result(echo=False)
                extra = comparison_work.result(echo=False) if compare else []
            for work in (figure_work, comparison_work):
                if work.pid is not None and work.printed:  # the other processes' steps: progress too
                    print(f"  in process {work.pid}, alongside the above:", file=sys.stderr)
                    print(work.printed, end="", file=sys.stderr, flush=True)
        else:
            figs, drawn = figure_work.result()
            extra = comparison_work.result() if compare else []
    for p, title, caption in [*extra, *((p, "", c) for p, c in extra_figures or [])]:
        p = Path(p).resolve()
        inside = p.parent == out.resolve()
        figs.append(FigureEntry(p.name if inside else str(p), title, caption))
    if beam0.is_segmented:  # issue 25: a picture of the segments and attachments the table lists
        from .plots import plot_beam

        drawn["beam"] = plot_beam(out / "beam.png", beam0)
        figs.insert(0, FigureEntry("beam.png", "The beam", "ρ(x) and EI(x) per segment (dotted: segment "
                                   "boundaries), the tip mass and the attachments (dashed) with their m and J."))
    atomic_write(out / "summary.json", json.dumps(summary, indent=1))
    atomic_write(out / "figures.json", json.dumps({"figures": [f.__dict__ for f in figs], "drawn": drawn}, indent=1))
    report = write_report(out / "report.html", beam=beam0, frequencies_hz=freqs, gf_methods=gf.methods,
                          plans={name: r.plan for name, r in runs.items()}, summary=summary, figures=figs,
                          n_intervals=n_intervals, fe_elements=FE_ELEMENTS, after=AFTER,
                          segment_routes=gf.segment_routes)
    print_summary(summary)
    shown = Path(shown) if shown is not None else out
    print(f"\nwrote {shown}/: {', '.join(f.file for f in figs)}, summary.json, FMUs, SSP")
    print(f"report: {(shown / report.name).resolve()}")
    return summary


def _curves(r: CaseRun) -> CaseRun:
    """What the figures of a case's runs draw (the plan stays behind: the figure process has it)."""
    return CaseRun(None, r.cosim, r.fd, r.fe, r.plus)


def _figure_job(receive, out: Path, plans: dict, n_intervals: int, gf: GeneratingFunctions):
    """Every built-in figure, each as soon as what it draws is there: first what needs only the plans,
    then (``receive()``: {name: CaseRun without its plan and co-simulation}) the sign-error figure of the
    Python plants, then (``receive()``: {name: CosimResult}) Figure 4. Returns (entries, drawn)."""
    with step("figures 2, 3 and 5 (the plans)"):
        parts = plan_figures(out, plans, n_intervals)
    runs = {name: CaseRun(plans[name], None, r.fd, r.fe, r.plus) for name, r in receive().items()}
    with step("the sign-error figure (the Python plants)"):
        parts.update(sign_error_figure(out, runs))
    for name, cosim in receive().items():
        runs[name].cosim = cosim
    with step("figure 4 (the co-simulations)"):
        parts.update(tip_figure(out, runs, n_intervals))
    return assemble_figures(parts)


def _comparison_job(receive, out: Path, gf: GeneratingFunctions) -> list:
    return more_figures(out, gf)


def background_setting() -> bool:
    """$FLATBEAM_REPRODUCE_BACKGROUND: on (the default) or off (the serial path)."""
    return settings.reproduce_background()


def more_figures(out: Path, gf: GeneratingFunctions | None = None) -> list[tuple[Path, str, str]]:
    """EXTRA FIGURES: figures of other modules, as (path, title, caption) of PNG or SVG files written
    into ``out``; the report shows them after the built-in figures, in this order. Now: Problem 2's
    move compared with Ruckig and Ruckig + ZVD within the same drive limits (integration/comparison.py)."""
    try:
        import ruckig  # noqa: F401  (the optional extra flatbeam[compare])
    except ImportError:
        print("  comparison with Ruckig skipped: pip install 'flatbeam[compare]'")
        return []
    from .comparison import comparison_figures

    with step("Problem 2 within the drive limits: Ruckig, Ruckig + ZVD and the fastest flat plan"):
        trajectories, mass_error = comparison_figures(out, gf=gf)
    return [(trajectories, "Figure 6: Ruckig, Ruckig + ZVD and the fastest flat plan",
             "Problem 2's move within the peaks of the paper's plan (velocity, acceleration and jerk) on the "
             "Hermite FE plant: the time-optimal Ruckig move is the shortest but leaves the beam ringing, "
             "Ruckig + ZVD comes to rest at the end of its longer move, and the fastest flat plan (a shaped "
             "flat output) lies between the two and rests exactly."),
            (mass_error, "Figure 7: residual against tip-mass error",
             "Residual after the move against the plant's tip mass, every plan made for the nominal beam: the "
             "flat plan is exact at the nominal mass, but a few percent off it leaves more vibration than "
             "Ruckig + ZVD; robust plans ([robust], flatbeam robustness) buy that back with time.")]


FIGURE_ORDER = ("figure2", "figure3", "figure4", "figure5", "sign_error")


def assemble_figures(parts: dict) -> tuple[list, dict]:
    """{key: (FigureEntry, what it drew or None)} -> (entries, drawn) in the report's order."""
    entries, drawn = [], {}
    for key in FIGURE_ORDER:
        if key in parts:
            entry, what = parts[key]
            entries.append(entry)
            if what is not None:
                drawn[key] = what
    return entries, drawn


def plan_figures(out: Path, plans: dict[str, MotionPlan], n_intervals: int) -> dict:
    """Figures 2, 3 and 5: what needs only the plans (Figure 3 simulates the first case on the FD
    plant). Returns {key: (FigureEntry, drawn or None)}."""
    names = list(plans)
    last = names[-1]
    parts = {}

    sigs = [(name, plan.signals(np.linspace(0, plan.T, 3001))) for name, plan in plans.items()]
    plot_plan(out / "figure2_inputs.png", sigs)
    peaks_f = ", ".join(f"{n} {np.max(np.abs(s.f)):.3g} m" for n, s in sigs)
    parts["figure2"] = (FigureEntry(
        "figure2_inputs.png", "Figure 2: cart input and planned tip",
        f"Top: the planned cart position f(t); bottom: the tip position w(0, t) the plan promises. Look at the "
        f"cart excursion needed to move the tip (largest |f|: {peaks_f}) and at how both curves arrive at the end "
        f"position with zero slope at t = T: the move ends at rest, with no overshoot to settle."), None)

    # Figure 3: w(x, t) of the first case, simulated on the FD plant (the paper's figure is a simulation)
    name, plan = names[0], plans[names[0]]
    model = FiniteDifferenceBeam(plan.beam, n_intervals)
    z0 = plan.start_state(model.x)
    sim = simulate(model, cart_signal(plan), plan.T + PROFILE_AFTER, PROFILE_STEP, w0=z0["w"], w0_t=z0["w_t"],
                   nodes=True)
    peak = plot_profile(out / "figure3_profile.png", sim.x, sim.t, sim.w, sim.f, plan.T,
                        title=f"Figure 3: the beam's deflection relative to the cart, {name} (FD plant)")["max_abs"]
    w0_dev = float(np.max(np.abs(z0["w"] - z0["w"][-1])))
    after = sim.t > plan.T + 1e-12
    rest = float(np.max(np.abs(sim.w[after] - sim.f[after, None]))) if after.any() else float("nan")
    drawn3 = {"case": name, "max_abs_deflection": peak, "start_deflection": w0_dev,
              "max_abs_deflection_after_T": rest}
    if w0_dev > 1e-6 * peak:
        start = (f"Look at the bottom row and at the t = 0 curve below: the beam starts bent (by up to "
                 f"{length(w0_dev)} relative to the clamp), the non-rest starting state of {name}.")
    else:
        start = "The beam starts at rest and straight (a rest-to-rest move): the bottom row is white."
    parts["figure3"] = (FigureEntry(
        "figure3_profile.png", "Figure 3: deflection w(x, t) − f(t)",
        f"Top left: the beam's deflection relative to the cart, red and blue for the two directions, white for "
        f"none (colour scale ±{length(peak)}, centred on zero). {start} The deflection swings during the move "
        f"and is white after the dashed line t = T (largest |w − f| after T: {rest:.2g} m, the FD plant's "
        f"discretisation error). Top right: the absolute position w(x, t), dominated by the cart travel, in "
        f"which the deflection cannot be seen. Bottom: the deflection shape at five times from 0 to T and at the "
        f"largest tip deflections either way."), drawn3)

    # Figure 5: f and its derivatives (the limits' panels once a [limits] table is given)
    peaks = plot_plan_detail(out / "figure5_derivatives.png", list(plans.items()),
                             title="Figure 5: cart motion f and its derivatives f′, f″, f‴; planned tip")
    peaks = peaks["peaks"]
    p = peaks[last]
    parts["figure5"] = (FigureEntry(
        "figure5_derivatives.png", "Figure 5: f, f′, f″, f‴ and the planned tip",
        f"What the drive must deliver: position, velocity, acceleration and jerk of the cart, with their peaks "
        f"in the legend ({last}: |f′| ≤ {p['f_dot']:.4g} m/s, |f″| ≤ {p['f_ddot']:.4g} m/s², "
        f"|f‴| ≤ {p['f_dddot']:.4g} m/s³). Every derivative starts and ends smoothly at zero for a rest-to-rest "
        f"move; these are the numbers to hold against a drive's limits."), peaks)

    return parts


def _planned_tip(plan: MotionPlan):
    """t -> the plan's tip on t, evaluated once per distinct grid (the plants share one time grid)."""
    seen: list[tuple[np.ndarray, np.ndarray]] = []

    def planned(t):
        t = np.asarray(t)
        for grid, tip in seen:
            if grid.shape == t.shape and np.array_equal(grid, t):
                return tip
        tip = plan.signals(t).tip
        seen.append((t.copy(), tip))
        return tip

    return planned


def tip_figure(out: Path, runs: dict[str, CaseRun], n_intervals: int) -> dict:
    """Figure 4: the tip, planned and simulated on every plant, every case."""
    parts = {}

    # Figure 4: tip planned and simulated, tracking error and residual after T, every case
    tip_cases = []
    for name, r in runs.items():
        planned = _planned_tip(r.plan)
        tip_cases.append(TipCase(name, r.plan.T, (r.cosim.t, planned(r.cosim.t)), [
            (FMU_LABEL, r.cosim.t, r.cosim["plant.tip"], planned(r.cosim.t)),
            (FD_LABEL, r.fd.t, r.fd.tip, planned(r.fd.t)),
            (FE_LABEL, r.fe.t, r.fe.tip, planned(r.fe.t))], ["FMU", "FD", "FE"]))
    res = plot_tip(out / "figure4_tip.png", tip_cases)
    text = "; ".join(f"{n}: FMU {d[FMU_LABEL]:.2g} m, FD {d[FD_LABEL]:.2g} m, FE {d[FE_LABEL]:.2g} m"
                     for n, d in res.items())
    gap = min(d[FD_LABEL] / d[FE_LABEL] for d in res.values() if d[FE_LABEL] > 0)
    parts["figure4"] = (FigureEntry(
        "figure4_tip.png", "Figure 4: tip, planned and simulated; tracking error and residual",
        f"Top: the planned tip (thick grey) and the plant FMU's co-simulated tip lie on top of each other. "
        f"Bottom, on a log scale: |tip − planned tip| for the plant FMU, the Python FD plant on the same mesh "
        f"(dashed; it coincides with the FMU) and the Hermite FE plant, with each residual after T as a dashed "
        f"horizontal line and its value above it ({text}). The FD–FE gap (a factor {gap:.3g} or more) is the "
        f"O(h²) discretisation error of the {n_intervals}-interval FD mesh, not an error of the plan: the O(h⁴) "
        f"FE plant, driven by the same plan, stays that much closer to it."), res)
    return parts


def sign_error_figure(out: Path, runs: dict[str, CaseRun]) -> dict:
    """The paper's sign error: the last case on the FE plant with '+' and with '−' (if it was run)."""
    last = list(runs)[-1]
    parts = {}

    # the paper's sign error, last case, FE plant
    r = runs[last]
    if r.plus is not None:
        planned = _planned_tip(r.plan)
        curves = [("corrected '−' (this project)", r.fe.t, r.fe.f, r.fe.tip, planned(r.fe.t)),
                  ("printed '+' (paper, Sec. 5)", r.plus.t, r.plus.f, r.plus.tip, planned(r.plus.t))]
        sign = plot_sign_error(out / "figure_sign_error.png", last, r.plan.T, curves)
        drawn = {"case": last, "minus": sign[curves[0][0]], "plus": sign[curves[1][0]]}
        df = float(np.max(np.abs(r.plus.f - r.fe.f)))
        parts["sign_error"] = (FigureEntry(
            "figure_sign_error.png", "The paper's sign error",
            f"The {last} transfer on the FE plant, driven by the series with the corrected '−' in c_l and with the "
            f"'+' printed in the paper's Section 5. The two inputs differ by up to {df:.3g} m (top); "
            f"with '+' the tip keeps vibrating after T: residual {drawn['plus']:.2g} m against "
            f"{drawn['minus']:.2g} m with '−' (bottom, log scale)."), drawn)
    return parts


def length(v: float) -> str:
    """A length in m, mm or µm, whichever reads best."""
    a = abs(v)
    return f"{v:.3g} m" if a >= 0.1 else f"{v * 1e3:.3g} mm" if a >= 1e-4 else f"{v * 1e6:.3g} µm"


SUMMARY_HEAD = (("case", "", 12, None), ("max|f| m", "max_abs_f", 10, ".4f"), ("tip(T) m", "tip_at_T", 11, ".2e"),
                ("res FMU m", "residual_after_T", 11, ".2e"), ("res FD m", "residual_python_plant", 11, ".2e"),
                ("res FE m", "residual_fe_plant", 11, ".2e"), ("E(T)/Emax", "energy_ratio", 11, ".1e"),
                ("N", "N", 4, "d"), ("wall s", "wall_time", 8, ".2f"))


def print_summary(summary: dict) -> None:
    print("\n" + "".join(f"{h:<{w}}" if not k else f"{h:>{w}}" for h, k, w, _ in SUMMARY_HEAD))
    for name, r in summary.items():
        print("".join(f"{name:<{w}}" if not k else f"{r[k]:>{w}{fmt}}" for _, k, w, fmt in SUMMARY_HEAD))
    print("res = residual after T: max |tip − planned end position| for T < t ≤ T + "
          f"{AFTER:g} s (plant FMU co-simulated; Python FD plant, same mesh; Python FE plant, {FE_ELEMENTS} elements)")
    plus = {n: r["residual_printed_plus_fe"] for n, r in summary.items() if "residual_printed_plus_fe" in r}
    for n, v in plus.items():
        print(f"{n} with the paper's printed '+' in c_l (FE plant): residual {v:.2e} m")

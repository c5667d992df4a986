"""`flatbeam reproduce`, warm and cold, each in a fresh process, against its serial path in the same run.

Run: .venv/bin/python benchmarks/bench_reproduce.py [--repeat 3] [--cold-repeat 1] [--no-cold] [--no-compare]

- warm: the build cache is the user's (every FMU binary and the shaped plan cached); goal <= 4 s wall.
- cold: an empty build cache (a fresh temporary FLATBEAM_BUILD_CACHE per run), the compilers' own caches
  warm; goal <= 8 s wall. Every binary is compiled again (zig), every model description validated, the
  shaped plan optimised.
- baseline, measured beside it in the same run (runs alternate, so a load on the machine hits both):
  FLATBEAM_REPRODUCE_BACKGROUND=0, the serial path (figures and the comparison in the main process, after
  the cases), with matplotlib's constrained layout (benchmarks/_constrained_layout.py), and for cold also
  FLATBEAM_SOURCE_TREES=off (each build compiles from a fresh temporary folder, which zig's cache, keyed by
  path and inode, misses): the path of this morning.

Printed: wall (best of the repeats) and CPU (user + sys of the process and its children, from that run),
their ratios against the baseline, the load average, and the stage breakdown reproduce prints itself
(wall and the stage's own process CPU; stages of the second and third process run alongside the main one).
Every run's summary.json is checked equal to the first run's (wall times aside). Last, the five figures
drawn in this process with explicit margins against constrained layout (CPU, alternating).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy (the in-process figure timing)
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

STEP = re.compile(r"^\s+(?P<label>.+?) \.\.\. (?P<wall>[0-9.]+) s \(CPU (?P<cpu>[0-9.]+) s\)$")


def reproduce_once(out: Path, env: dict, compare: bool, constrained: bool = False) -> dict:
    """One `flatbeam reproduce` in a fresh interpreter: wall, CPU (with children), its printed stages.
    ``constrained``: the figures with the baseline layout (benchmarks/_constrained_layout.py)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    launcher = [str(Path(__file__).with_name("_constrained_layout.py"))] if constrained else ["-m", "flatbeam"]
    cmd = [sys.executable, *launcher, "reproduce", "--out", str(out)]
    if not compare:
        cmd.append("--no-compare")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"reproduce failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    stages = [(m["label"], float(m["wall"]), float(m["cpu"])) for m in map(STEP.match, proc.stdout.splitlines())
              if m]
    summary = json.loads((out / "summary.json").read_text())
    for case in summary.values():
        case.pop("wall_time", None)
    return {"wall": wall, "cpu": cpu, "stages": stages, "summary": summary, "stdout": proc.stdout}


def variants(cold: bool) -> list[tuple[str, dict, bool]]:
    """(name, extra environment, constrained layout) of the measured path and its baseline."""
    fast = {"FLATBEAM_REPRODUCE_BACKGROUND": "1"}
    base = {"FLATBEAM_REPRODUCE_BACKGROUND": "0"}
    if cold:
        base["FLATBEAM_SOURCE_TREES"] = "off"
        return [("now: 3 processes, source trees", fast, False),
                ("baseline: serial, constr., temp. sources", base, True)]
    return [("now: 3 processes, explicit layout", fast, False), ("baseline: serial, constrained layout", base, True)]


def measure(cold: bool, repeat: int, compare: bool, work: Path) -> dict[str, list[dict]]:
    runs: dict[str, list[dict]] = {name: [] for name, _, _ in variants(cold)}
    for i in range(repeat):
        for name, extra, constrained in variants(cold):
            env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", **extra}
            if cold:
                cache = Path(tempfile.mkdtemp(prefix="bench-empty-cache-", dir=work))
                env["FLATBEAM_BUILD_CACHE"] = str(cache)
            out = work / f"{'cold' if cold else 'warm'}-{i}-{len(runs[name])}-{name[:3]}"
            runs[name].append(reproduce_once(out, env, compare, constrained))
            shutil.rmtree(out, ignore_errors=True)
            if cold:
                shutil.rmtree(cache, ignore_errors=True)
    return runs


def report(title: str, runs: dict[str, list[dict]], goal: float) -> None:
    (now_name, now), (base_name, base) = runs.items()
    best_now, best_base = min(now, key=lambda r: r["wall"]), min(base, key=lambda r: r["wall"])
    print(f"\n== {title} (best of {len(now)}; load average now {os.getloadavg()[0]:.2f}) ==")
    print(f"  {'':40}{'wall s':>9}{'CPU s':>9}")
    for name, r in ((now_name, best_now), (base_name, best_base)):
        print(f"  {name:40}{r['wall']:>9.2f}{r['cpu']:>9.2f}")
    print(f"  ratio now / baseline: wall {best_now['wall'] / best_base['wall']:.2f}, "
          f"CPU {best_now['cpu'] / best_base['cpu']:.2f}; goal <= {goal:g} s wall: "
          f"{'met' if best_now['wall'] <= goal else 'not met'} ({best_now['wall']:.2f} s)")
    walls = [", ".join(f"{r['wall']:.2f}" for r in rs) for rs in (now, base)]
    print(f"  every run's wall s: now {walls[0]}; baseline {walls[1]}")
    print(f"  stages of the best '{now_name}' run (wall s, that process's CPU s):")
    for label, wall, cpu in best_now["stages"]:
        print(f"    {label[:92]:92}{wall:>7.2f}{cpu:>7.2f}")
    print(f"  stages of the best '{base_name}' run:")
    for label, wall, cpu in best_base["stages"]:
        print(f"    {label[:92]:92}{wall:>7.2f}{cpu:>7.2f}")


def check_same(all_runs: list[dict]) -> None:
    first = all_runs[0]["summary"]
    for r in all_runs[1:]:
        if r["summary"] != first:
            raise SystemExit("summary.json differs between runs (wall times aside):\n"
                             f"{json.dumps(first)}\n{json.dumps(r['summary'])}")
    print(f"\nsummary.json identical in all {len(all_runs)} runs (wall times aside)")


def figure_layouts(repeat: int) -> None:
    """reproduce's five figures drawn in this process, explicit margins against constrained layout,
    alternating (the plants' runs from the Python FD and FE plants; the FD run stands in for the FMU's)."""
    from flatbeam.fmu_planner.planner import make_plan, problem
    from flatbeam.integration import reproduce as R
    from flatbeam.integration.cosim import CosimResult
    from flatbeam.integration.scenario import run_python_plant
    from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam
    from flatbeam.symbolic.generating import generating_functions

    gf = generating_functions(problem(1)[0], N=30, digits=30)
    runs = {}
    for n in (1, 2):
        plan = make_plan(*problem(n), gf=gf)
        fd, _ = run_python_plant(plan, FiniteDifferenceBeam(plan.beam, 150), R.AFTER)
        fe_model = HermiteBeam(plan.beam, R.FE_ELEMENTS)
        fe, _ = run_python_plant(plan, fe_model, R.AFTER)
        runs[f"problem {n}"] = R.CaseRun(plan, CosimResult(fd.t, {"plant.tip": fd.tip}), fd, fe)
    runs["problem 2"].plus, _ = run_python_plant(R.printed_sign_plan(runs["problem 2"].plan, gf), fe_model, R.AFTER)
    times: dict[str, list[float]] = {"explicit": [], "constrained": []}

    def draw(out: Path):  # what reproduce's figure process and its main process draw, here in one
        parts = R.plan_figures(out, {name: r.plan for name, r in runs.items()}, 150)
        parts.update({**R.tip_figure(out, runs, 150), **R.sign_error_figure(out, runs)})
        return R.assemble_figures(parts)

    from _constrained_layout import constrained_figure

    from flatbeam.integration import plots

    explicit_figure = plots.figure
    with tempfile.TemporaryDirectory(prefix="bench-figures-") as tmp:
        draw(Path(tmp))  # warm-up: fonts, caches
        for _ in range(repeat):
            for engine, figure in (("explicit", explicit_figure), ("constrained", constrained_figure)):
                plots.figure = figure
                t0 = time.process_time()
                draw(Path(tmp))
                times[engine].append(time.process_time() - t0)
    plots.figure = explicit_figure
    best = {k: min(v) for k, v in times.items()}
    print(f"\n== Figures 2-5 and the sign error in one process (CPU s, best of {repeat}) ==")
    print(f"  explicit margins {best['explicit']:.2f}, constrained layout (baseline) {best['constrained']:.2f}: "
          f"ratio {best['explicit'] / best['constrained']:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="warm runs of each variant (default 3)")
    ap.add_argument("--cold-repeat", type=int, default=1, help="cold runs of each variant (default 1)")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold runs (each takes 20-50 s)")
    ap.add_argument("--no-compare", action="store_true", help="reproduce --no-compare (no Ruckig comparison)")
    ap.add_argument("--no-figures", action="store_true", help="skip the in-process figure-layout comparison")
    args = ap.parse_args()
    compare = not args.no_compare
    print(f"flatbeam reproduce{'' if compare else ' --no-compare'}: fresh processes, OPENBLAS_NUM_THREADS=1, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start")
    with tempfile.TemporaryDirectory(prefix="bench-reproduce-") as tmp:
        work = Path(tmp)
        # one warm-up run fills the user's build cache (and the source trees) if they are not yet
        reproduce_once(work / "warm-up", {**os.environ, "OPENBLAS_NUM_THREADS": "1"}, compare)
        warm = measure(False, args.repeat, compare, work)
        report("warm build cache", warm, 4.0)
        every = [r for rs in warm.values() for r in rs]
        if not args.no_cold:
            # a cold build compiles from source trees that outlive the build cache: make sure they exist
            # (a build with an empty cache writes them; the compiler caches what it compiles from there)
            primer = Path(tempfile.mkdtemp(prefix="bench-primer-cache-", dir=work))
            reproduce_once(work / "primer", {**os.environ, "OPENBLAS_NUM_THREADS": "1",
                                             "FLATBEAM_BUILD_CACHE": str(primer)}, False)
            cold = measure(True, args.cold_repeat, compare, work)
            report("empty build cache, compilers' caches warm", cold, 8.0)
            every += [r for rs in cold.values() for r in rs]
        check_same(every)
    if not args.no_figures:
        figure_layouts(max(args.repeat, 3))


if __name__ == "__main__":
    main()

"""Planner FMU speed (issue 15): the time per doStep plus reading the five outputs, the table against
the direct evaluation it replaces, measured in the same run.

Prints, for Problems 1 and 2 (N = 20, steps inside the motion, T = 3 s):
- a C host without Python (compiled here, -O2): the FMU as built (outputs from the piecewise
  Chebyshev table) and the baseline, the same sources compiled with -DPLANNER_DIRECT (the series
  evaluated at every step, as before the table), runs interleaved, best of --repeats, wall and CPU
  time, their ratio; the goal is <= 1 us per step;
- instructions per step (valgrind callgrind, the difference of two run lengths), load-independent,
  if valgrind is installed (--no-instructions skips it);
- the table: pieces, bytes, the ModelData size (copied as the FMU state), build time (the exit of
  initialization in the C host, and the build alone in tests/c/planner_probe.c);
- the toolkit's own per-step cost: a trivial FMU of the same toolkit with the same five outputs (y = t);
- fmpy driving the planner FMU and the trivial one;
- initialization after fmi2Reset (the tables are kept) against the initialization of a fresh instance
  (the baseline: a reset that keeps nothing, as before);
- the Problem 2 co-simulation (planner -> plant, n = 150, 5000 steps of 1 ms) with tools/cosim_host.c,
  the whole process (load, instantiate, initialize, steps), with the table and with the direct planner
  (--cosim-instructions: also its callgrind instruction count).
- the motion block (issue 23: Problem 2 with the README's limits, stroke [-0.05, 0.45] m): a step inside a
  move on command, a step at rest, and a step that ends one move and starts the next (target alternating
  0.35 / 0 m, steps of 1.4 s, longer than any design): the move-start cost is its excess over the step at
  rest; against today's step (the Problem 2 row above) in the same run (--no-motion skips it); in Model
  Exchange, a point at rest and one whose event (the target changed) ends a move and starts the next.
The machine's load average is printed with the results: the machine is shared, CPU time and
instruction counts are the figures to compare.

    python benchmarks/bench_planner_fmu.py [--c-steps 200000] [--repeats 5] [--fmpy-steps 20000]
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("FLATBEAM_PLATFORMS", "host")

import numpy as np  # noqa: E402
from _c_host import CPU_CLOCK, HOST_PREAMBLE  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from flatbeam.fmu_planner.fmu import OUTPUTS, build_planner_fmu  # noqa: E402
from flatbeam.fmu_planner.planner import make_plan, problem  # noqa: E402
from flatbeam.fmukit import ModelTable, build_fmu  # noqa: E402
from flatbeam.fmukit.build import CFLAGS  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
PROBE = REPO / "tests" / "c" / "planner_probe.c"
COSIM_HOST = REPO / "tools" / "cosim_host.c"

HOST_C = HOST_PREAMBLE + CPU_CLOCK + r"""
/* host LIB GUID STEPS DURATION VR...: steps of DURATION / STEPS, reading the VRs after each. Prints the
 * exit of initialization (wall, CPU), the time per step (wall, CPU) and a checksum of the first VR. */
int main(int argc, char **argv) {
    void *lib = argc >= 6 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    fmi2ValueReference vr[16];
    fmi2Real y[16], checksum = 0.0, t0, c0;
    const int steps = atoi(argv[3]), n_vr = argc - 5;
    const double h = atof(argv[4]) / steps;
    fmi2Component c;
    if (!lib || n_vr > 16) return 1;
    for (int i = 0; i < n_vr; i++) vr[i] = (fmi2ValueReference)atoi(argv[5 + i]);
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2DoStep); LOAD(fmi2GetReal); LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK) return 3;
    t0 = now();
    c0 = cpu_now();
    if (fmi2ExitInitializationMode(c) != fmi2OK) return 3;
    printf("%.9g %.9g ", now() - t0, cpu_now() - c0);
    t0 = now();
    c0 = cpu_now();
    for (int n = 0; n < steps; n++) {
        if (fmi2DoStep(c, n * h, h, fmi2True) != fmi2OK || fmi2GetReal(c, vr, n_vr, y) != fmi2OK) return 4;
        checksum += y[0];
    }
    printf("%.9g %.9g %.17g\n", (now() - t0) / steps, (cpu_now() - c0) / steps, checksum);
    fmi2FreeInstance(c);
    return 0;
}
"""

TRIVIAL_C = r"""
#include "fmu_model.h"
bool model_check(const ModelData *m, char *msg) { (void)m; (void)msg; return true; }
bool model_initialize(ModelData *m, char *msg) { (void)m; (void)msg; return true; }
bool model_do_step(ModelData *m, double h, char *msg) { (void)m; (void)h; (void)msg; return true; }
void model_update_outputs(ModelData *m) { m->f = m->f_dot = m->f_ddot = m->tip = m->tip_slope = m->time; }
"""


MOTION_HOST_C = HOST_PREAMBLE + CPU_CLOCK + r"""
/* motion LIB GUID STEPS H T0 VR_TARGET A B VR_F: one step to T0 (the end of the scripted move), then STEPS
 * steps of H, the target set to A before even and B before odd steps, f read after each. Prints the CPU
 * time per step and a checksum. */
int main(int argc, char **argv) {
    void *lib = argc == 10 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const int steps = atoi(argv[3]);
    const double h = atof(argv[4]), t0 = atof(argv[5]), a = atof(argv[7]), b = atof(argv[8]);
    const fmi2ValueReference vr_target = (fmi2ValueReference)atoi(argv[6]), vr_f = (fmi2ValueReference)atoi(argv[9]);
    fmi2Real f, checksum = 0.0, t = t0, c0;
    fmi2Component c;
    if (!lib) return 1;
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2DoStep); LOAD(fmi2GetReal); LOAD(fmi2SetReal);
    LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK ||
        fmi2DoStep(c, 0.0, t0, fmi2True) != fmi2OK) return 3;
    c0 = cpu_now();
    f = now();  /* the wall clock is not reported: the machine is shared */
    (void)f;
    for (int i = 0; i < steps; i++) {
        const fmi2Real target = i % 2 ? b : a;
        if (fmi2SetReal(c, &vr_target, 1, &target) != fmi2OK || fmi2DoStep(c, t, h, fmi2True) != fmi2OK ||
            fmi2GetReal(c, &vr_f, 1, &f) != fmi2OK) return 4;
        checksum += f;
        t += h;
    }
    printf("%.9g %.17g\n", (cpu_now() - c0) / steps, checksum);
    fmi2FreeInstance(c);
    (void)argc;
    return 0;
}
"""
MOTION_ME_HOST_C = HOST_PREAMBLE + CPU_CLOCK + r"""
/* motion-me LIB GUID STEPS H T0 VR_TARGET A B VR_F: Model Exchange, time T0 (the end of the scripted move) as an
 * event, then STEPS points H apart: the target set to A at even and B at odd points in Continuous-Time Mode,
 * fmi2CompletedIntegratorStep, and, if it asks for one or a time event is due, an event (Event Mode,
 * fmi2NewDiscreteStates, back to Continuous-Time Mode); f read at each point. Prints CPU time per point. */
static fmi2EventInfo info;
int main(int argc, char **argv) {
    void *lib = argc == 10 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const int steps = atoi(argv[3]);
    const double h = atof(argv[4]), t0 = atof(argv[5]), a = atof(argv[7]), b = atof(argv[8]);
    const fmi2ValueReference vr_target = (fmi2ValueReference)atoi(argv[6]), vr_f = (fmi2ValueReference)atoi(argv[9]);
    fmi2Real f, checksum = 0.0, t = t0, c0;
    fmi2Boolean event, stop;
    fmi2Component c;
    if (!lib) return 1;
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2GetReal); LOAD(fmi2SetReal); LOAD(fmi2FreeInstance);
    LOAD(fmi2SetTime); LOAD(fmi2EnterEventMode); LOAD(fmi2NewDiscreteStates); LOAD(fmi2EnterContinuousTimeMode);
    LOAD(fmi2CompletedIntegratorStep);
    c = fmi2Instantiate("bench", fmi2ModelExchange, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK ||
        fmi2NewDiscreteStates(c, &info) != fmi2OK || fmi2EnterContinuousTimeMode(c) != fmi2OK ||
        fmi2SetTime(c, t0) != fmi2OK || fmi2EnterEventMode(c) != fmi2OK || fmi2NewDiscreteStates(c, &info) != fmi2OK ||
        fmi2EnterContinuousTimeMode(c) != fmi2OK) return 3;
    (void)now();  /* the wall clock is not reported: the machine is shared */
    c0 = cpu_now();
    for (int i = 0; i < steps; i++) {
        const fmi2Real target = i % 2 ? b : a;
        t += h;
        if (fmi2SetTime(c, t) != fmi2OK || fmi2SetReal(c, &vr_target, 1, &target) != fmi2OK ||
            fmi2CompletedIntegratorStep(c, fmi2True, &event, &stop) != fmi2OK) return 4;
        if (event || (info.nextEventTimeDefined && info.nextEventTime <= t)) {
            if (fmi2EnterEventMode(c) != fmi2OK || fmi2NewDiscreteStates(c, &info) != fmi2OK ||
                fmi2EnterContinuousTimeMode(c) != fmi2OK) return 5;
        }
        if (fmi2GetReal(c, &vr_f, 1, &f) != fmi2OK) return 6;
        checksum += f;
    }
    printf("%.9g %.17g\n", (cpu_now() - c0) / steps, checksum);
    fmi2FreeInstance(c);
    return 0;
}
"""
MOTION_CONFIG = dict(position=(-0.05, 0.45), velocity=0.578141, acceleration=2.51921, jerk=29.0674)


def motion_rows(folder: Path, include: Path, repeats: int, steps: int) -> dict[str, float]:
    """CPU per step of the motion block: inside a move, at rest, ending and starting a move (module docstring)."""
    from flatbeam.fmu_planner.fmu.export import motion_ladder
    from flatbeam.fmu_planner.limits import Limits

    beam, tr = problem(2)
    ladder = motion_ladder(beam, tr, Limits(**MOTION_CONFIG))
    work = folder / "motion"
    work.mkdir()
    p = Unpacked(build_planner_fmu(make_plan(beam, tr), work / "motion.fmu", ladder=ladder), work / "fmu")
    for name, code in (("host", MOTION_HOST_C), ("host_me", MOTION_ME_HOST_C)):
        (work / f"{name}.c").write_text(code)
        run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", include, work / f"{name}.c", "-o",
             work / name, "-ldl"])
    by_name = {v.name: v.valueReference for v in read_model_description(p.fmu).modelVariables}
    longest = max(d.T for d in ladder.designs)
    cases = {"inside a move": ("host", steps, 1e-4, 0.35, 0.35),
             "at rest": ("host", steps // 10, longest + 0.05, 0.0, 0.0),
             "ending one move and starting the next": ("host", steps // 10, longest + 0.05, 0.35, 0.0),
             # Model Exchange (FMI 2): a point is setTime + setReal + completedIntegratorStep (+ an event) + getReal
             "ME: a point at rest": ("host_me", steps // 10, longest + 0.05, 0.0, 0.0),
             "ME: an event ending one move, one starting the next": ("host_me", steps // 10, longest + 0.05, 0.35,
                                                                      0.0)}
    best = {k: float("inf") for k in cases}
    for _ in range(repeats):
        for label, (host, n, h, a, b) in cases.items():
            out = run([work / host, p.binary, p.guid, n, repr(h), repr(tr.T), by_name["target"], repr(a), repr(b),
                       by_name["f"]])
            best[label] = min(best[label], float(out.split()[0]))
    best["move start (excess over rest)"] = best["ending one move and starting the next"] - best["at rest"]
    best["ME: move start at an event (excess over rest)"] = (best["ME: an event ending one move, one starting the "
                                                                  "next"] - best["ME: a point at rest"])
    best["designs"] = len(ladder.designs)
    return best


def run(cmd, **kw) -> str:
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if out.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed ({out.returncode}): {out.stderr[-2000:]}")
    return out.stdout


def trivial_fmu(folder: Path) -> Path:
    table = ModelTable("trivial", model_exchange=False)
    for name in OUTPUTS:
        table.output(name)
    (folder / "trivial.c").write_text(TRIVIAL_C)
    return build_fmu(table, [folder / "trivial.c"], folder / "trivial.fmu", platforms="host")


def output_vrs(fmu: Path) -> list[int]:
    by_name = {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}
    return [by_name[n] for n in OUTPUTS]


class Unpacked:
    """An FMU extracted: its binary, guid, sources, and (planner) the -DPLANNER_DIRECT baseline binary."""

    def __init__(self, fmu: Path, folder: Path, direct: bool = False):
        self.fmu, self.root = fmu, Path(extract(fmu, folder))
        md = read_model_description(fmu)
        self.guid, self.sources = md.guid, self.root / "sources"
        self.binary = next((self.root / "binaries").rglob("*.so"))
        self.direct = None
        if direct:
            files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
            self.direct = folder / "direct" / self.binary.name
            self.direct.parent.mkdir()
            run(["cc", *CFLAGS, "-DPLANNER_DIRECT", "-I", self.sources, *(self.sources / f for f in files), "-o",
                 self.direct, "-lm"])


def compile_host(folder: Path, include: Path) -> Path:
    (folder / "host.c").write_text(HOST_C)
    run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", include, folder / "host.c", "-o",
         folder / "host", "-ldl"])
    return folder / "host"


def c_host(host: Path, lib: Path, guid: str, vrs, steps: int, duration: float) -> tuple[float, ...]:
    """(init wall, init CPU, step wall, step CPU, checksum) of one run."""
    return tuple(float(v) for v in run([host, lib, guid, steps, repr(duration), *vrs]).split())


def instructions(cmd, folder: Path) -> int:
    out = folder / "callgrind.out"
    run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *cmd])
    for line in out.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise RuntimeError("no callgrind summary")


def per_step_instructions(host: Path, lib: Path, guid: str, vrs, duration: float, folder: Path) -> float:
    counts = [instructions([host, lib, guid, n, repr(duration), *vrs], folder) for n in (2000, 4000)]
    return (counts[1] - counts[0]) / 2000


def probe(sources: Path, folder: Path, T: float, s: float) -> dict[str, float]:
    """The table's build alone (tests/c/planner_probe.c): pieces, tolerance, build seconds, bytes."""
    exe = folder / "probe"
    if not exe.exists():
        run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", sources, PROBE,
             sources / "gevrey.c", sources / "motion.c", "-o", exe, "-lm"])
    words = run([exe, repr(T), repr(s)], input="", cwd=folder).splitlines()[0].split()
    return {words[i]: float(words[i + 1]) for i in range(0, len(words), 2)}


def fmpy_loop(folder: Path, fmu: Path, steps: int, duration: float) -> float:
    """doStep + getReal through fmpy's FMU2Slave, seconds per step."""
    md = read_model_description(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, folder / ("fmpy-" + fmu.stem)),
                  modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vrs, h = output_vrs(fmu), duration / steps
    t0 = time.perf_counter()
    for n in range(steps):
        s.doStep(n * h, h)
        s.getReal(vrs)
    per_step = (time.perf_counter() - t0) / steps
    s.terminate()
    s.freeInstance()
    return per_step


def reinit_cycle(folder: Path, fmu: Path, cycles: int = 100) -> tuple[float, float]:
    """CPU seconds per (initialization after fmi2Reset, which keeps the tables) and per (initialization
    of a fresh instance, the baseline: what every reset cost while a reset kept nothing)."""
    md = read_model_description(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, folder / ("reinit-" + fmu.stem)),
                  modelIdentifier=md.coSimulation.modelIdentifier)

    def initialize():
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()

    s.instantiate()
    initialize()
    c0 = time.process_time()
    for _ in range(cycles):
        s.reset()
        initialize()
    after_reset = (time.process_time() - c0) / cycles
    c0 = time.process_time()
    for _ in range(cycles):
        s.fmi2FreeInstance(s.component)  # fmpy's freeInstance would also unload the library
        s.instantiate()
        initialize()
    fresh = (time.process_time() - c0) / cycles
    s.terminate()
    s.freeInstance()
    return after_reset, fresh


def timed_process(cmd) -> tuple[float, float]:
    """(wall, CPU of the child) of one run of cmd."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed ({proc.returncode}): {proc.stderr.read()[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime


def cosim_rows(folder: Path, repeats: int, count: bool = False) -> dict[str, tuple[float, float]]:
    """Problem 2 through tools/cosim_host.c (5000 steps of 1 ms): best (wall, CPU) per planner variant."""
    from flatbeam.integration.system import build_system

    plan = make_plan(*problem(2))
    (folder / "system").mkdir()
    fmus = build_system(plan, folder / "system", name="bench")
    planner = Unpacked(fmus.planner, folder / "cosim_planner", direct=True)
    plant = Unpacked(fmus.plant, folder / "cosim_plant")
    host = folder / "cosim_host"
    run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", planner.sources, COSIM_HOST, "-o", host, "-ldl"])
    vr_p = {v.name: v.valueReference for v in read_model_description(fmus.planner).modelVariables}
    vr_q = {v.name: v.valueReference for v in read_model_description(fmus.plant).modelVariables}
    vrs = [*(vr_p[n] for n in ("f", "f_dot", "f_ddot")), *(vr_q[n] for n in ("f", "f_dot", "f_ddot", "tip"))]
    best = {}
    for _ in range(repeats):
        for label, lib in (("table", planner.binary), ("direct", planner.direct)):
            wall, cpu = timed_process([host, lib, planner.guid, plant.binary, plant.guid, 5000, "0.001",
                                       folder / f"tip_{label}.bin", *vrs])
            w, c = best.get(label, (float("inf"), float("inf")))
            best[label] = (min(w, wall), min(c, cpu))
    if count:  # the whole process under callgrind: load-independent
        for label, lib in (("table", planner.binary), ("direct", planner.direct)):
            n = instructions([host, lib, planner.guid, plant.binary, plant.guid, 5000, "0.001",
                              folder / f"tip_{label}.bin", *vrs], folder)
            best[label + " instructions"] = (float(n),) * 2
    tips = {label: np.fromfile(folder / f"tip_{label}.bin") for label in ("table", "direct")}
    best["tip deviation"] = (float(np.abs(tips["table"] - tips["direct"]).max() / np.abs(tips["direct"]).max()),) * 2
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--c-steps", type=int, default=200_000)
    ap.add_argument("--direct-steps", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmpy-steps", type=int, default=20_000)
    ap.add_argument("--no-instructions", action="store_true", help="skip the callgrind counts")
    ap.add_argument("--no-cosim", action="store_true", help="skip the co-simulation row")
    ap.add_argument("--no-motion", action="store_true", help="skip the motion block's rows")
    ap.add_argument("--cosim-instructions", action="store_true",
                    help="also count the co-simulation's instructions (callgrind, ~1 min)")
    args = ap.parse_args()
    count = not args.no_instructions and shutil.which("valgrind") is not None
    with tempfile.TemporaryDirectory(prefix="bench-planner-fmu-") as tmp:
        folder = Path(tmp)
        trivial = Unpacked(trivial_fmu(folder), folder / "trivial")
        host = compile_host(folder, trivial.sources)
        tvrs = output_vrs(trivial.fmu)
        results, tables = {}, {}
        for k in (1, 2):
            plan = make_plan(*problem(k))
            work = folder / f"planner{k}"
            work.mkdir()
            p = Unpacked(build_planner_fmu(plan, work / "planner.fmu"), work / "fmu", direct=True)
            vrs = output_vrs(p.fmu)
            best = {}
            for _ in range(args.repeats):  # interleaved: the machine's load falls on both alike
                for label, lib, steps in (("table", p.binary, args.c_steps), ("direct", p.direct, args.direct_steps)):
                    r = c_host(host, lib, p.guid, vrs, steps, plan.T)
                    old = best.get(label, (float("inf"),) * 4)
                    best[label] = tuple(min(a, b) for a, b in zip(old, r[:4]))
            if count:
                for label, lib in (("table", p.binary), ("direct", p.direct)):
                    best[label + " instructions"] = per_step_instructions(host, lib, p.guid, vrs, plan.T, work)
            best["fmpy"] = fmpy_loop(work, p.fmu, args.fmpy_steps, plan.T)
            best["reinit"] = reinit_cycle(work, p.fmu)
            results[k] = best
            tables[k] = probe(p.sources, work, plan.T, plan.transfer.s)
        overhead = min((c_host(host, trivial.binary, trivial.guid, tvrs, args.c_steps, 3.0)
                        for _ in range(args.repeats)), key=lambda r: r[3])
        overhead_instr = per_step_instructions(host, trivial.binary, trivial.guid, tvrs, 3.0, folder) if count else None
        fmpy_trivial = fmpy_loop(folder, trivial.fmu, args.fmpy_steps, 3.0)
        cosim = None if args.no_cosim else cosim_rows(folder, args.repeats, count and args.cosim_instructions)
        motion = None if args.no_motion else motion_rows(folder, trivial.sources, args.repeats, args.c_steps // 4)
        load = os.getloadavg()

    print("planner FMU: doStep + getReal of the 5 outputs, C host (steps inside the motion, T = 3 s)")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores; best of "
          f"{args.repeats} interleaved runs\n")
    print(f"{'':44} {'Problem 1':>12} {'Problem 2':>12}")

    def row(label, values, unit="us", scale=1e6, fmt="9.3f"):
        cells = " ".join(f"{v * scale:{fmt}} {unit}" for v in values)
        print(f"{label:44} {cells}")

    r1, r2 = results[1], results[2]
    row("table, wall", [r1["table"][2], r2["table"][2]])
    row("table, CPU", [r1["table"][3], r2["table"][3]])
    row("direct (baseline), wall", [r1["direct"][2], r2["direct"][2]])
    row("direct (baseline), CPU", [r1["direct"][3], r2["direct"][3]])
    row("ratio table / direct, CPU", [r["table"][3] / r["direct"][3] for r in (r1, r2)], "", 1.0)
    if count:
        row("instructions per step, table", [r1["table instructions"], r2["table instructions"]], "", 1.0, "9.0f")
        row("instructions per step, direct", [r1["direct instructions"], r2["direct instructions"]], "", 1.0, "9.0f")
        row("  of which the toolkit (trivial FMU)", [overhead_instr] * 2, "", 1.0, "9.0f")
    row("trivial FMU (toolkit overhead), CPU", [overhead[3]] * 2)
    row("exit initialization (table build), CPU", [r1["table"][1], r2["table"][1]], "ms", 1e3)
    row("exit initialization, direct, CPU", [r1["direct"][1], r2["direct"][1]], "ms", 1e3)
    row("table build alone (planner_probe.c), CPU", [tables[1]["build_seconds"], tables[2]["build_seconds"]], "ms", 1e3)
    row("table pieces (16 coefficients x 14 signals)", [tables[1]["pieces"], tables[2]["pieces"]], "", 1.0, "9.0f")
    row("table in use", [tables[1]["table_bytes"], tables[2]["table_bytes"]], "kB", 1e-3, "9.1f")
    row("ModelData (capacity; copied as FMU state)", [tables[1]["model_data_bytes"], tables[2]["model_data_bytes"]],
        "kB", 1e-3, "9.1f")
    row("init. after fmi2Reset (tables kept), CPU", [r1["reinit"][0], r2["reinit"][0]], "ms", 1e3)
    row("init. of a fresh instance (baseline), CPU", [r1["reinit"][1], r2["reinit"][1]], "ms", 1e3)
    row("ratio after reset / fresh", [r["reinit"][0] / r["reinit"][1] for r in (r1, r2)], "", 1.0)
    row("planner FMU via fmpy (table)", [r1["fmpy"], r2["fmpy"]])
    row("trivial FMU via fmpy (overhead)", [fmpy_trivial] * 2)
    worst = max(r1["table"][3], r2["table"][3])
    print(f"\nC host, table: at most {worst * 1e6:.3f} us CPU per step (goal <= 1 us: "
          f"{'met' if worst <= 1e-6 else 'NOT met'}); the direct evaluation is "
          f"{r1['direct'][3] / r1['table'][3]:.1f}x / {r2['direct'][3] / r2['table'][3]:.1f}x slower")
    if motion:
        print(f"\nmotion block (Problem 2, README limits, {motion['designs']} designs), C host, CPU per doStep + "
              "setReal(target) + getReal(f):")
        for label in ("inside a move", "at rest", "ending one move and starting the next",
                      "move start (excess over rest)"):
            print(f"  {label:40} {motion[label] * 1e6:9.3f} us")
        print("  Model Exchange, CPU per setTime + setReal(target) + completedIntegratorStep (+ event) + getReal(f):")
        for label in ("ME: a point at rest", "ME: an event ending one move, one starting the next",
                      "ME: move start at an event (excess over rest)"):
            print(f"  {label:52} {motion[label] * 1e6:9.3f} us")
        print(f"  today's step (Problem 2, table, above)   {r2['table'][3] * 1e6:9.3f} us; goal: a step <= 0.2 us "
              f"({'met' if motion['inside a move'] <= 0.2e-6 else 'NOT met'}), a move start <= tens of us")
    if cosim:
        print("\nProblem 2 co-simulation, tools/cosim_host.c, 5000 steps of 1 ms, whole process (load, "
              "instantiate, initialize, steps):")
        for label in ("table", "direct"):
            wall, cpu = cosim[label]
            extra = cosim.get(label + " instructions")
            extra = f"   {extra[0] / 1e6:7.1f} M instructions" if extra else ""
            print(f"  planner {label:6}  wall {wall * 1e3:7.2f} ms   CPU {cpu * 1e3:7.2f} ms{extra}")
        print(f"  goal <= 25 ms: {'met' if cosim['table'][1] <= 25e-3 else 'NOT met'} (CPU); the plant's tip with the "
              f"table differs from the one with the direct planner by {cosim['tip deviation'][0]:.1e} of max|tip|")


if __name__ == "__main__":
    main()

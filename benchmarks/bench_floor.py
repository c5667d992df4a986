"""Near the floor (issue 15): every row of the issue's table in one run, each beside its baseline
measured in the same run.

The baseline is today's method where it was replaced: the C sources of the FMUs as they were at
BASELINE_COMMIT (dense reconstruction of the plant's state at every read, Jacobi SVD, a ModelData
copy per set call, a scan of all variables per step), compiled here with the same flags against
the same generated config.h, and Fraction arithmetic for the exact coefficients. Rows:

- plant FMU step in a C host (fmi2SetReal x3 + fmi2DoStep + fmi2GetReal tip), n = 25 ... 600, with
  the growth exponent of the step time over n (least squares in log-log) and the agreement of the
  tip with the baseline's (relative to max |tip|);
- plant FMU initialisation (the modes), n = 150 and 600;
- planner FMU step in a C host (doStep + five outputs), Problems 1 and 2;
- Problem 2 co-simulation (5000 steps of 1 ms): the fmpy master of integration.cosim and a C
  host doing the same calls (planner outputs and 3 derivative orders -> plant inputs);
- exact coefficients N = 20 / 40 (the closed forms, their exact ODE check and the boundary values
  of generating_functions(verify=False)): gmpy2.mpq against Fraction, with the boundary values
  compared for bit-identity;
- `flatbeam reproduce` with one BLAS thread (the CLI's default now) and with one per core (the
  old default), only with --reproduce (it takes a minute);
- with --instructions, valgrind callgrind instruction counts per step (load-independent) of the
  plant (n = 150) and planner steps, new and baseline.

- with --suite [WORKERS], the test suite (full and -m "not slow") as pytest subprocesses, in one
  process (the baseline) and with pytest-xdist -n WORKERS (the README's command), once each: wall
  time, CPU time of the run and its children, and pytest's closing line.

Times are best of --repeats; the machine load (os.getloadavg) is printed with the results.

    python benchmarks/bench_floor.py [--sizes 25,50,100,150,300,600] [--repeats 5] [--instructions]
                                     [--reproduce] [--suite [WORKERS]]
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from fractions import Fraction
from pathlib import Path

# One BLAS thread, set before numpy loads (as the CLI does now).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
_USER_PLATFORMS = os.environ.get("FLATBEAM_PLATFORMS")  # reproduce is timed with the user's (default: every platform)
os.environ.setdefault("FLATBEAM_PLATFORMS", "host")  # only this machine's binaries are timed

import numpy as np  # noqa: E402
from _c_host import CPU_CLOCK, HOST_PREAMBLE  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from fmpy import extract, read_model_description  # noqa: E402

from flatbeam.fmu_planner.fmu.export import OUTPUTS as PLANNER_OUTPUTS  # noqa: E402
from flatbeam.fmu_planner.fmu.export import build_planner_fmu  # noqa: E402
from flatbeam.fmu_planner.planner import make_plan, problem  # noqa: E402
from flatbeam.fmukit.build import CFLAGS  # noqa: E402
from flatbeam.integration.system import build_system, plant_start, run_system  # noqa: E402
from flatbeam.plant import FiniteDifferenceBeam  # noqa: E402
from flatbeam.plant.fmu.export import INPUTS, build_plant_fmu  # noqa: E402
from flatbeam.symbolic.beam import Beam  # noqa: E402


def cpu_and_wall(fn, repeat: int) -> tuple[float, float]:
    """(shortest CPU time, shortest wall time) of ``repeat`` calls of fn()."""
    cpu, wall = float("inf"), float("inf")
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - t0)
    return cpu, wall

#: The sources the baseline is compiled from (the commit issue 15 started from).
BASELINE_COMMIT = "65b28a0"
REPO = Path(__file__).resolve().parent.parent
TOOLKIT = {name: f"integration/fmu/c/{name}" for name in ("fmu_core.c", "fmu_core.h", "fmu_model.h",
                                                          "fmi2_functions.c")}
BASELINE_SOURCES = {
    "plant": {**TOOLKIT, **{name: f"plant/c/{name}" for name in ("plant.c", "jacobi_svd.c", "jacobi_svd.h")}},
    "planner": {**TOOLKIT, **{name: f"fmu_planner/c/{name}" for name in ("planner.c", "gevrey.c", "gevrey.h")}},
}
BASELINE_C_FILES = {"plant": ("plant.c", "jacobi_svd.c", "fmu_core.c", "fmi2_functions.c"),
                    "planner": ("planner.c", "gevrey.c", "fmu_core.c", "fmi2_functions.c")}

PLANT_HOST = HOST_PREAMBLE + CPU_CLOCK + r"""
#include <math.h>
/* host LIB GUID STEPS H REPEATS VR_F VR_F_DOT VR_F_DDOT VR_TIP TIP.bin
 * Each step: fmi2SetReal of f, f', f'' (a smooth cart motion), fmi2DoStep, fmi2GetReal of the tip.
 * Prints the initialization time and the best time per step, wall and CPU; writes the tip after each step. */
int main(int argc, char **argv) {
    void *lib = argc == 11 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const int steps = atoi(argv[3]), repeats = atoi(argv[5]);
    const double h = atof(argv[4]), a = 0.05, w = 2.0 * 3.141592653589793 * 0.7;
    fmi2ValueReference in[3], tip_vr;
    fmi2Real u[3] = {0.0, 0.0, a * w * w}, best = 1e300, best_cpu = 1e300, t0, c0;
    double *tip = malloc(sizeof(double) * (steps + 1));
    fmi2FMUstate start = NULL;
    fmi2Component c;
    FILE *file;
    if (!lib || !tip) return 1;
    for (int i = 0; i < 3; i++) in[i] = (fmi2ValueReference)atoi(argv[6 + i]);
    tip_vr = (fmi2ValueReference)atoi(argv[9]);
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2DoStep); LOAD(fmi2GetReal);
    LOAD(fmi2GetFMUstate); LOAD(fmi2SetFMUstate); LOAD(fmi2FreeFMUstate); LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2SetReal(c, in, 3, u) != fmi2OK) return 3;
    t0 = now();
    c0 = cpu_now();
    if (fmi2ExitInitializationMode(c) != fmi2OK) return 3;
    printf("%.9g %.9g ", now() - t0, cpu_now() - c0);
    if (fmi2GetFMUstate(c, &start) != fmi2OK) return 3;
    for (int r = 0; r < repeats; r++) {
        if (fmi2SetFMUstate(c, start) != fmi2OK) return 4;
        t0 = now();
        c0 = cpu_now();
        for (int n = 0; n < steps; n++) {  /* f = a (1 - cos w t) */
            const double t = n * h;
            u[0] = a * (1.0 - cos(w * t));
            u[1] = a * w * sin(w * t);
            u[2] = a * w * w * cos(w * t);
            if (fmi2SetReal(c, in, 3, u) != fmi2OK || fmi2DoStep(c, t, h, fmi2True) != fmi2OK ||
                fmi2GetReal(c, &tip_vr, 1, tip + n + 1) != fmi2OK) return 4;
        }
        if (now() - t0 < best) best = now() - t0;
        if (cpu_now() - c0 < best_cpu) best_cpu = cpu_now() - c0;
    }
    printf("%.9g %.9g\n", best / steps, best_cpu / steps);
    tip[0] = 0.0;
    if (!(file = fopen(argv[10], "wb")) || fwrite(tip, sizeof(double), steps + 1, file) != (size_t)(steps + 1))
        return 5;
    fclose(file);
    fmi2FreeFMUstate(c, &start);
    fmi2FreeInstance(c);
    return 0;
}
"""

PLANNER_HOST = HOST_PREAMBLE + CPU_CLOCK + r"""
/* host LIB GUID STEPS DURATION REPEATS VR...: doStep + fmi2GetReal of the VRs, STEPS steps over DURATION */
int main(int argc, char **argv) {
    void *lib = argc >= 7 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    fmi2ValueReference vr[16];
    fmi2Real y[16], checksum = 0.0, best = 1e300, best_cpu = 1e300, t0, c0;
    const int steps = atoi(argv[3]), repeats = atoi(argv[5]), n_vr = argc - 6;
    const double h = atof(argv[4]) / steps;
    fmi2FMUstate start = NULL;
    fmi2Component c;
    if (!lib || n_vr > 16) return 1;
    for (int i = 0; i < n_vr; i++) vr[i] = (fmi2ValueReference)atoi(argv[6 + i]);
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2DoStep); LOAD(fmi2GetReal); LOAD(fmi2GetFMUstate);
    LOAD(fmi2SetFMUstate); LOAD(fmi2FreeFMUstate); LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK ||
        fmi2GetFMUstate(c, &start) != fmi2OK) return 3;
    for (int r = 0; r < repeats; r++) {
        if (fmi2SetFMUstate(c, start) != fmi2OK) return 4;
        t0 = now();
        c0 = cpu_now();
        for (int n = 0; n < steps; n++) {
            if (fmi2DoStep(c, n * h, h, fmi2True) != fmi2OK || fmi2GetReal(c, vr, n_vr, y) != fmi2OK) return 4;
            checksum += y[0];
        }
        if (now() - t0 < best) best = now() - t0;
        if (cpu_now() - c0 < best_cpu) best_cpu = cpu_now() - c0;
    }
    printf("%.9g %.9g %.17g\n", best / steps, best_cpu / steps, checksum);
    fmi2FreeFMUstate(c, &start);
    fmi2FreeInstance(c);
    return 0;
}
"""

COSIM_HOST = HOST_PREAMBLE + CPU_CLOCK + r"""
/* host PLANNER.so GUID PLANT.so GUID STEPS H REPEATS PARAMS.bin N_PARAMS TIP.bin VR...
 * VR: planner f, f_dot, f_ddot; plant f, f_dot, f_ddot, tip; then N_PARAMS plant parameter VRs
 * whose values are in PARAMS.bin. The calls of integration.cosim: planner outputs -> plant inputs,
 * their derivatives of orders 1..3 -> plant input derivatives, plant doStep, planner doStep. */
typedef struct {
    fmi2InstantiateTYPE *instantiate; fmi2SetupExperimentTYPE *setup; fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit; fmi2SetRealTYPE *set; fmi2GetRealTYPE *get; fmi2DoStepTYPE *step;
    fmi2GetRealOutputDerivativesTYPE *get_ders; fmi2SetRealInputDerivativesTYPE *set_ders;
    fmi2FreeInstanceTYPE *free_instance; fmi2Component c;
} Fmu;

static int load(Fmu *f, const char *path, const char *guid, fmi2CallbackFunctions *callbacks) {
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) return 0;
    *(void **)&f->instantiate = dlsym(lib, "fmi2Instantiate");
    *(void **)&f->setup = dlsym(lib, "fmi2SetupExperiment");
    *(void **)&f->enter = dlsym(lib, "fmi2EnterInitializationMode");
    *(void **)&f->exit = dlsym(lib, "fmi2ExitInitializationMode");
    *(void **)&f->set = dlsym(lib, "fmi2SetReal");
    *(void **)&f->get = dlsym(lib, "fmi2GetReal");
    *(void **)&f->step = dlsym(lib, "fmi2DoStep");
    *(void **)&f->get_ders = dlsym(lib, "fmi2GetRealOutputDerivatives");
    *(void **)&f->set_ders = dlsym(lib, "fmi2SetRealInputDerivatives");
    *(void **)&f->free_instance = dlsym(lib, "fmi2FreeInstance");
    if (!f->instantiate || !f->free_instance) return 0;
    f->c = f->instantiate("bench", fmi2CoSimulation, guid, "", callbacks, fmi2False, fmi2False);
    return f->c != NULL;
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const int steps = argc >= 11 ? atoi(argv[5]) : 0, repeats = argc >= 11 ? atoi(argv[7]) : 0;
    const int n_params = argc >= 11 ? atoi(argv[9]) : 0;
    const double h = argc >= 11 ? atof(argv[6]) : 0.0;
    fmi2ValueReference src_vr[3], dst_vr[3], tip_vr, ders_src[9], ders_dst[9], *param_vr;
    fmi2Integer orders[9];
    fmi2Real y[3], d[9], best = 1e300, best_cpu = 1e300, t0, c0;
    double *params, *tip = malloc(sizeof(double) * (steps + 1));
    FILE *file;
    if (argc != 11 + 7 + n_params || !tip) return 1;
    param_vr = malloc(sizeof *param_vr * (n_params + 1));
    params = malloc(sizeof *params * (n_params + 1));
    if (!param_vr || !params) return 1;
    for (int i = 0; i < 3; i++) {
        src_vr[i] = (fmi2ValueReference)atoi(argv[11 + i]);
        dst_vr[i] = (fmi2ValueReference)atoi(argv[14 + i]);
    }
    tip_vr = (fmi2ValueReference)atoi(argv[17]);
    for (int i = 0; i < n_params; i++) param_vr[i] = (fmi2ValueReference)atoi(argv[18 + i]);
    for (int o = 0; o < 3; o++)
        for (int i = 0; i < 3; i++) {
            ders_src[3 * o + i] = src_vr[i];
            ders_dst[3 * o + i] = dst_vr[i];
            orders[3 * o + i] = o + 1;
        }
    if (!(file = fopen(argv[8], "rb")) || fread(params, sizeof(double), n_params, file) != (size_t)n_params)
        return 1;
    fclose(file);
    for (int r = 0; r < repeats; r++) {
        Fmu src, dst;
        t0 = now();  /* instantiation and initialization included, as in the fmpy master */
        c0 = cpu_now();
        if (!load(&src, argv[1], argv[2], &callbacks) || !load(&dst, argv[3], argv[4], &callbacks)) return 2;
        if (src.setup(src.c, fmi2False, 0.0, 0.0, fmi2True, steps * h) != fmi2OK ||
            dst.setup(dst.c, fmi2False, 0.0, 0.0, fmi2True, steps * h) != fmi2OK ||
            src.enter(src.c) != fmi2OK || dst.enter(dst.c) != fmi2OK ||
            dst.set(dst.c, param_vr, n_params, params) != fmi2OK || src.exit(src.c) != fmi2OK ||
            src.get(src.c, src_vr, 3, y) != fmi2OK || dst.set(dst.c, dst_vr, 3, y) != fmi2OK ||
            dst.exit(dst.c) != fmi2OK) return 3;
        for (int n = 0; n <= steps; n++) {
            if (src.get(src.c, src_vr, 3, y) != fmi2OK || dst.set(dst.c, dst_vr, 3, y) != fmi2OK ||
                dst.get(dst.c, &tip_vr, 1, tip + n) != fmi2OK) return 4;
            if (n == steps) break;
            if (src.get_ders(src.c, ders_src, 9, orders, d) != fmi2OK ||
                dst.set_ders(dst.c, ders_dst, 9, orders, d) != fmi2OK ||
                dst.step(dst.c, n * h, h, fmi2True) != fmi2OK || src.step(src.c, n * h, h, fmi2True) != fmi2OK)
                return 4;
        }
        src.free_instance(src.c);
        dst.free_instance(dst.c);
        if (now() - t0 < best) best = now() - t0;
        if (cpu_now() - c0 < best_cpu) best_cpu = cpu_now() - c0;
    }
    printf("%.9g %.9g\n", best, best_cpu);
    if (!(file = fopen(argv[10], "wb")) || fwrite(tip, sizeof(double), steps + 1, file) != (size_t)(steps + 1))
        return 5;
    fclose(file);
    return 0;
}
"""


# ---- building the new and the baseline binaries ----------------------------------------

def compile_host(folder: Path, name: str, text: str, include: Path) -> Path:
    (folder / f"{name}.c").write_text(text)
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(include),
                    str(folder / f"{name}.c"), "-o", str(folder / name), "-ldl", "-lm"], check=True)
    return folder / name


def git_show(commit: str, path: str) -> bytes:
    return subprocess.run(["git", "-C", str(REPO), "show", f"{commit}:{path}"], capture_output=True,
                          check=True).stdout


def unpacked(fmu: Path, folder: Path) -> tuple[Path, Path, str, dict[str, int]]:
    """(sources folder, the FMU's binary, guid, value references by name)."""
    root = Path(extract(fmu, folder))
    md = read_model_description(fmu)
    binary = next((root / "binaries").rglob("*.so"))
    return root / "sources", binary, md.guid, {v.name: v.valueReference for v in md.modelVariables}


def baseline_binary(kind: str, sources: Path, folder: Path, identifier: str) -> Path:
    """The FMU's sources with the C files of BASELINE_COMMIT, compiled as fmukit compiles them."""
    old = folder / "sources"
    shutil.copytree(sources, old)
    for name, path in BASELINE_SOURCES[kind].items():
        (old / name).write_bytes(git_show(BASELINE_COMMIT, path))
    binary = folder / f"{identifier}.so"
    subprocess.run(["cc", *CFLAGS, "-I", str(old), *(str(old / f) for f in BASELINE_C_FILES[kind]), "-o",
                    str(binary), "-lm"], check=True, capture_output=True)
    return binary


def with_binary(fmu: Path, binary: Path, out: Path) -> Path:
    """A copy of the FMU whose shared library is replaced by binary."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            if item.filename.startswith("binaries/") and item.filename.endswith(".so"):
                dst.writestr(item, binary.read_bytes())
            else:
                dst.writestr(item, src.read(item.filename))
    return out


# ---- the rows ---------------------------------------------------------------------------

def run(cmd: list[str]) -> list[str]:
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed ({out.returncode}): {out.stderr[-2000:]}")
    return out.stdout.split()


def instructions(cmd: list[str], folder: Path) -> int:
    """Instructions executed by cmd under valgrind --tool=callgrind."""
    out = folder / "callgrind.out"
    run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *cmd])
    for line in out.read_text().splitlines():
        if line.startswith("summary:") or line.startswith("totals:"):
            return int(line.split()[1])
    raise RuntimeError("no callgrind summary")


def plant_rows(sizes, repeats, folder: Path, count_instructions: bool):
    """{n: {"new"/"baseline": (init s, step s, init CPU s, step CPU s)}}, tip agreement per n, instruction
    counts at n = 150."""
    beam = Beam.experiment()
    results, agreement, counts = {}, {}, {}
    host = None
    for n in sizes:
        work = folder / f"plant{n}"
        work.mkdir()
        fmu = build_plant_fmu(FiniteDifferenceBeam(beam, n), work / "plant.fmu")
        sources, binary, guid, vr = unpacked(fmu, work / "new")
        old = baseline_binary("plant", sources, work / "old", binary.stem)
        if host is None:
            host = compile_host(folder, "plant_host", PLANT_HOST, sources)
        args = [*(vr[k] for k in INPUTS), vr["tip"]]
        results[n], tips = {}, {}
        for label, lib, steps in (("new", binary, 20000), ("baseline", old, 3000)):
            init, init_cpu, step, step_cpu = (float(v) for v in run([host, lib, guid, steps, "1e-3", repeats,
                                                                     *args, work / f"{label}.bin"]))
            results[n][label] = (init, step, init_cpu, step_cpu)
            tips[label] = np.fromfile(work / f"{label}.bin")[:3001]
        agreement[n] = float(np.max(np.abs(tips["new"] - tips["baseline"])) / np.max(np.abs(tips["baseline"])))
        if count_instructions and n == 150:
            for label, lib in (("new", binary), ("baseline", old)):
                per = [instructions([host, lib, guid, s, "1e-3", 1, *args, work / "cg.bin"], work)
                       for s in (200, 400)]
                counts[label] = (per[1] - per[0]) / 200
    return results, agreement, counts


def growth_exponent(sizes, times) -> float:
    """Slope of log(time) over log(n), least squares."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def planner_rows(repeats, folder: Path, count_instructions: bool):
    rows, counts = {}, {}
    host = None
    for k in (1, 2):
        work = folder / f"planner{k}"
        work.mkdir()
        plan = make_plan(*problem(k))
        fmu = build_planner_fmu(plan, work / "planner.fmu")
        sources, binary, guid, vr = unpacked(fmu, work / "new")
        old = baseline_binary("planner", sources, work / "old", binary.stem)
        if host is None:
            host = compile_host(folder, "planner_host", PLANNER_HOST, sources)
        vrs = [vr[name] for name in PLANNER_OUTPUTS]
        rows[k] = {}
        for label, lib in (("new", binary), ("baseline", old)):
            per_step, per_step_cpu, checksum = run([host, lib, guid, 100000, repr(plan.T), repeats, *vrs])
            rows[k][label] = (float(per_step), float(checksum), float(per_step_cpu))
            if count_instructions:
                per = [instructions([host, lib, guid, s, repr(plan.T), 1, *vrs], work) for s in (1000, 2000)]
                counts[(k, label)] = (per[1] - per[0]) / 1000
    return rows, counts


def cosim_rows(repeats, folder: Path):
    """Problem 2, T + 2 s in 1 ms steps: (fmpy master s, C host s) for new and baseline, and the tips."""
    plan = make_plan(*problem(2))
    (folder / "system").mkdir()
    fmus = build_system(plan, folder / "system", name="floor")
    steps = round((plan.T + 2.0) / 1e-3)
    out, tips = {}, {}
    variants = {"new": fmus}
    old_dir = folder / "system_old"
    old_dir.mkdir()
    replaced = {}
    for kind, fmu in (("planner", fmus.planner), ("plant", fmus.plant)):
        sources, binary, _, _ = unpacked(fmu, old_dir / f"{kind}_new")
        replaced[kind] = with_binary(fmu, baseline_binary(kind, sources, old_dir / kind, binary.stem),
                                     old_dir / f"{kind}.fmu")
    variants["baseline"] = type(fmus)(replaced["planner"], replaced["plant"], fmus.model)
    start = plant_start(plan, fmus.model)
    host = None
    for label, system in variants.items():
        master = cpu_and_wall(lambda: run_system(plan, system), repeats)
        result, _ = run_system(plan, system)
        p_src, p_bin, p_guid, p_vr = unpacked(system.planner, folder / f"cosim_{label}_planner")
        _, q_bin, q_guid, q_vr = unpacked(system.plant, folder / f"cosim_{label}_plant")
        if host is None:
            host = compile_host(folder, "cosim_host", COSIM_HOST, p_src)
        names = list(start)
        np.array([start[k] for k in names], dtype=np.float64).tofile(folder / "params.bin")
        tip_file = folder / f"cosim_{label}.bin"
        c_time, c_cpu = run([host, p_bin, p_guid, q_bin, q_guid, steps, "1e-3", repeats, folder / "params.bin",
                         len(names), tip_file, *(p_vr[k] for k in ("f", "f_dot", "f_ddot")),
                         *(q_vr[k] for k in ("f", "f_dot", "f_ddot", "tip")), *(q_vr[k] for k in names)])
        out[label] = (master, float(c_time), float(c_cpu))
        tips[label] = (result["plant.tip"], np.fromfile(tip_file))
    return out, tips, steps


def coefficient_rows(repeats):
    import flatbeam.symbolic.closed_form as cf
    from flatbeam.symbolic.generating import generating_functions

    beam = Beam.experiment()
    rows = {}
    fast = cf.Rational
    for N in (20, 40):
        values, times = {}, {}
        for label, kind in (("new", fast), ("baseline", Fraction)):
            saved = cf.Rational
            cf.Rational = kind
            try:
                def once():
                    cf._antiderivative_of_type.cache_clear()  # no help from an earlier run
                    # the exact route alone: with verify=True generating_functions also runs the
                    # float64 Taylor cross-checks, which are not closed-form arithmetic (and at N = 40
                    # reject the run: the float64 route is off by ~1e-7 there)
                    forms = cf.closed_forms(beam, N)
                    assert all(all(ok) for ok in forms.residuals())  # the exact ODE check, in the timing
                    return generating_functions(beam, N=N, digits=30, verify=False, cache=False)
                times[label] = cpu_and_wall(once, repeats)
                gf = once()
            finally:
                cf.Rational = saved
            values[label] = [list(v) for v in (gf.g_L, gf.dg_L, gf.h_L, gf.dh_L)]
        rows[N] = (times["new"], times["baseline"], values["new"] == values["baseline"])
    return rows, fast.__module__ + "." + fast.__name__


def reproduce_rows(folder: Path):
    """`flatbeam reproduce` (every platform unless FLATBEAM_PLATFORMS says otherwise): "new" with one BLAS
    thread and the build cache warm (a run before fills it), "baseline" with one thread per core, and
    "cold" with an empty build cache (compiler caches warm). {label: (CPU s incl. children, wall s)}."""
    rows = {}
    base_env = {k: v for k, v in os.environ.items() if k != "FLATBEAM_PLATFORMS"}
    if _USER_PLATFORMS is not None:
        base_env["FLATBEAM_PLATFORMS"] = _USER_PLATFORMS
    cores = str(os.cpu_count() or 1)
    for label, threads, cache in (("warm-up", "1", None), ("new", "1", None), ("baseline", cores, None),
                                  ("cold", "1", folder / "empty-build-cache")):
        env = dict(base_env, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
        if cache is not None:
            env["FLATBEAM_BUILD_CACHE"] = str(cache)
        c0, t0 = os.times(), time.perf_counter()
        subprocess.run([sys.executable, "-m", "flatbeam", "reproduce", "--out", str(folder / label)],
                       check=True, capture_output=True, env=env, cwd=REPO)
        c1 = os.times()
        rows[label] = (c1.children_user + c1.children_system - c0.children_user - c0.children_system,
                       time.perf_counter() - t0)
    return rows


def suite_rows(workers: str | None) -> dict:
    """The test suite, full and ``-m "not slow"``, each run as a pytest subprocess: the one-process run
    (the baseline) and, with ``workers``, pytest-xdist's ``-n workers --dist loadfile``.
    {(selection, variant): (CPU s of the run and its children, wall s, pytest's closing line)}."""
    rows = {}
    # --dist loadfile: a file's tests share one worker, so its module-scoped FMU builds run once
    variants = [("one process", ["-n", "0"])] + ([(f"-n {workers}", ["-n", workers, "--dist", "loadfile"])]
                                                 if workers else [])
    for selection, marks in (("full", []), ('-m "not slow"', ["-m", "not slow"])):
        for variant, extra in variants:
            c0, t0 = os.times(), time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *marks, *extra],
                                  capture_output=True, text=True, cwd=REPO)
            c1 = os.times()
            lines = [line for line in done.stdout.splitlines() if line.strip()]
            rows[(selection, variant)] = (c1.children_user + c1.children_system - c0.children_user
                                          - c0.children_system, time.perf_counter() - t0,
                                          lines[-1].strip("= ") if lines else f"exit {done.returncode}")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="25,50,100,150,300,600", help="plant mesh sizes n (intervals)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per figure, best taken (default 5)")
    parser.add_argument("--instructions", action="store_true", help="also count instructions with callgrind")
    parser.add_argument("--reproduce", action="store_true", help="also time `flatbeam reproduce` (a minute)")
    parser.add_argument("--suite", nargs="?", const="2", default=None, metavar="WORKERS",
                        help="also time the test suite, full and -m 'not slow', in one process and with "
                             "pytest-xdist -n WORKERS (default 2; 0: one process only); takes many minutes")
    args = parser.parse_args(argv)
    sizes = sorted({int(s) for s in args.sizes.split(",")})
    if args.instructions and not shutil.which("valgrind"):
        parser.error("--instructions needs valgrind")

    with tempfile.TemporaryDirectory(prefix="bench-floor-") as tmp:
        folder = Path(tmp)
        load_before = os.getloadavg()
        plant, agreement, plant_counts = plant_rows(sizes, args.repeats, folder, args.instructions)
        planner, planner_counts = planner_rows(args.repeats, folder, args.instructions)
        cosim, cosim_tips, cosim_steps = cosim_rows(max(1, args.repeats // 2), folder)
        coefficients, rational = coefficient_rows(max(1, args.repeats // 2))
        reproduce = reproduce_rows(folder) if args.reproduce else None
        suite = suite_rows(None if args.suite in (None, "0") else args.suite) if args.suite is not None else None
        load_after = os.getloadavg()

    print(f"bench_floor: baseline = the C sources at {BASELINE_COMMIT} (and Fraction), best of {args.repeats}; "
          f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} cores")
    print("CPU = the process's CPU time (what the work costs; a loaded machine inflates the wall time)")
    print(f"\n{'row':<56}{'new CPU':>10}{'base CPU':>10}{'ratio':>8}{'new wall':>10}{'base wall':>10}   goal; check")

    def row(label, new, old, scale, goal="", note=""):
        """new, old: (cpu, wall) in s; scale: to the unit in the label."""
        print(f"{label:<56}{new[0] * scale:10.3f}{old[0] * scale:10.3f}{old[0] / new[0]:7.1f}x"
              f"{new[1] * scale:10.3f}{old[1] * scale:10.3f}   {goal}{'; ' if goal and note else ''}{note}")

    for n in sizes:
        new, old = plant[n]["new"], plant[n]["baseline"]
        row(f"plant FMU step, n = {n}, C host (us)", (new[3], new[1]), (old[3], old[1]), 1e6,
            {150: "<= 1.5 us", 600: "<= 8 us"}.get(n, ""), f"tip vs baseline {agreement[n]:.1e}")
    if len(sizes) > 1:
        exponents = [growth_exponent(sizes, [plant[n][label][3] for n in sizes]) for label in ("new", "baseline")]
        print(f"{f'  growth exponent of the step (CPU) over n = {sizes[0]}..{sizes[-1]}':<56}"
              f"{exponents[0]:10.2f}{exponents[1]:10.2f}{'':>28}   <= 1.1")
    for n, goal in ((150, "<= 5 ms"), (600, "<= 150 ms")):
        if n in plant:
            new, old = plant[n]["new"], plant[n]["baseline"]
            row(f"plant FMU initialisation (modes), n = {n} (ms)", (new[2], new[0]), (old[2], old[0]), 1e3, goal)
    for k in (1, 2):
        (new, c_new, new_cpu), (old, c_old, old_cpu) = planner[k]["new"], planner[k]["baseline"]
        same = "checksums equal" if c_new == c_old else f"checksum rel diff {abs(c_new - c_old) / abs(c_old):.1e}"
        row(f"planner FMU step, C host, Problem {k} (us)", (new_cpu, new), (old_cpu, old), 1e6, "<= 1 us", same)
    tip_new, tip_old = cosim_tips["new"][0], cosim_tips["baseline"][0]
    diff = np.max(np.abs(tip_new - tip_old)) / np.max(np.abs(tip_old))
    row(f"Problem 2 co-simulation, {cosim_steps} steps, fmpy master (s)", cosim["new"][0], cosim["baseline"][0], 1.0,
        "<= 0.12 s", f"tip vs baseline {diff:.1e}")
    row(f"Problem 2 co-simulation, {cosim_steps} steps, C host (s)", (cosim["new"][2], cosim["new"][1]),
        (cosim["baseline"][2], cosim["baseline"][1]), 1.0, "<= 25 ms",
        f"tip as the fmpy master's to {np.max(np.abs(cosim_tips['new'][0] - cosim_tips['new'][1])):.1e} m")
    for N, (new, old, identical) in coefficients.items():
        row(f"exact coefficients N = {N}, {rational} vs Fraction (s)", new, old, 1.0,
            {20: "<= 0.1 s", 40: "<= 0.5 s"}[N], f"bit-identical: {identical}")
    if reproduce:
        row("flatbeam reproduce, 1 BLAS thread vs one per core (s)", reproduce["new"], reproduce["baseline"], 1.0,
            "<= 4 s with a warm build cache")
        row("flatbeam reproduce, empty build cache vs warm (s)", reproduce["cold"], reproduce["new"], 1.0,
            "<= 8 s with an empty build cache")
    else:
        print("flatbeam reproduce: not timed (pass --reproduce)")
    if suite:
        for (selection, variant), (cpu, wall, closing) in suite.items():
            goal = "<= 120 s" if selection == "full" else "<= 30 s"
            print(f"{f'test suite, {selection}, {variant} (s)':<56}{cpu:10.1f}{'':>18}{wall:10.1f}{'':>10}   "
                  f"{goal} wall; {closing}")
        for selection in ("full", '-m "not slow"'):
            one = suite.get((selection, "one process"))
            other = [v for (sel, var), v in suite.items() if sel == selection and var != "one process"]
            if one and other:
                print(f"{f'  {selection}: wall one process / parallel':<56}{'':>28}{one[1] / other[0][1]:7.2f}x")
    else:
        print("test suite: not timed (pass --suite; it runs pytest, full and -m 'not slow')")
    if plant_counts:
        print(f"\ninstructions per plant step, n = 150 (callgrind): new {plant_counts['new']:.0f}, "
              f"baseline {plant_counts['baseline']:.0f}")
    for (k, label), count in sorted(planner_counts.items()):
        print(f"instructions per planner step, Problem {k} (callgrind), {label}: {count:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Plant FMU speed and accuracy: 3 s of motion with 1 ms communication steps on the default mesh.

Prints, in one run, for the finite-difference beam (N = 150 intervals, 302 states):
- the Python reference plant.simulate (exact modal propagation);
- the plant FMU in a C host without Python (dlopen, compiled here with -O2), each step
  setting f, f_dot, f_ddot and three input derivatives, stepping and reading all six
  outputs; the goal is <= 20 us per step;
- the same FMU driven by fmpy (FMU2Slave, the same calls);
- scipy.integrate.solve_ivp (Radau with the exact sparse Jacobian, cart-frame
  coordinates) on the same model and input, tolerance by tolerance until a run
  exceeds the time cap;
and each method's time as a ratio against the cheapest Radau run that reaches the
method's accuracy. When no run does, the ratio uses the cap and is a lower bound.

Model Exchange (issue 11): one derivative evaluation (fmi2SetTime, fmi2SetContinuousStates,
fmi2GetDerivatives) in the C host, for the physical ME (302 states) and the modal plant
(model_exchange="modal", ME_MODES modes), as a ratio measured in the same run; and fmpy's
simulate_fmu with CVode at the modal FMU's default tolerance on Problem 2 (the physical ME
does not finish there).

The input is Problem 2's planned cart motion. plant.simulate and the FMU get f, f_t,
f_tt on the 1 ms grid, the FMU also the 3rd to 5th derivatives from the series (what
a planner FMU passes as output derivatives); Radau gets the quintic Hermite
interpolant of f, f_t, f_tt sampled every 0.25 ms (the plan itself costs 0.6 ms per
call). Accuracy is the largest tip error relative to max |tip| against plant.simulate
on that 0.25 ms input with a 0.25 ms step (the two inputs differ by about 1e-13 in
the response).

    python benchmarks/bench_plant_fmu.py [--cap 45] [--repeats 5]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

# One BLAS thread, set before numpy loads: every method here runs on one core, and idle
# OpenBLAS threads on a loaded machine make plant.simulate's timings erratic (0.02 to 1.3 s).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import numpy as np  # noqa: E402
from _baselines import Capped, radau_cart_frame  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from _c_host import HOST_PREAMBLE  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from flatbeam.fmu_planner.planner import make_plan, problem  # noqa: E402
from flatbeam.plant import CartSamples, FiniteDifferenceBeam, simulate  # noqa: E402
from flatbeam.plant.fmu import INPUTS, OUTPUTS, export_plant_fmu  # noqa: E402
from flatbeam.plant.fmu.export import ME_MODES, ME_TOLERANCE  # noqa: E402

T_END, STEP = 3.0, 1e-3
N_STEPS = round(T_END / STEP)
# rtol = atol in cart-frame coordinates: a tighter atol, or absolute coordinates, only slow Radau down
RADAU_TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)

HOST_C = HOST_PREAMBLE + r"""
/* host LIB GUID INPUTS.bin TIP.bin STEPS H REPEATS VR_F VR_F_DOT VR_F_DDOT VR_OUT1..VR_OUT6
 * INPUTS.bin: (STEPS + 1) rows of f, f', f'', f''', f'''', f'''''; TIP.bin: the first output. */
int main(int argc, char **argv) {
    void *lib = argc == 17 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const int steps = atoi(argv[5]), repeats = atoi(argv[7]);
    const double h = atof(argv[6]);
    fmi2ValueReference in[3], ders[3], out[6];
    const fmi2Integer orders[3] = {1, 2, 3};
    fmi2Real y[6], best = 1e300, t0;
    double *u = malloc(sizeof(double) * 6 * (steps + 1)), *tip = malloc(sizeof(double) * (steps + 1));
    fmi2FMUstate start = NULL;
    fmi2Component c;
    FILE *file;
    if (!lib || !u || !tip) return 1;
    for (int i = 0; i < 3; i++) in[i] = (fmi2ValueReference)atoi(argv[8 + i]);
    for (int i = 0; i < 3; i++) ders[i] = in[2];
    for (int i = 0; i < 6; i++) out[i] = (fmi2ValueReference)atoi(argv[11 + i]);
    if (!(file = fopen(argv[3], "rb")) || fread(u, sizeof(double), 6 * (steps + 1), file) != 6 * (size_t)(steps + 1))
        return 1;
    fclose(file);
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2SetRealInputDerivatives);
    LOAD(fmi2DoStep); LOAD(fmi2GetReal); LOAD(fmi2GetFMUstate); LOAD(fmi2SetFMUstate);
    LOAD(fmi2FreeFMUstate); LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2SetReal(c, in, 3, u) != fmi2OK) return 3;
    t0 = now();
    if (fmi2ExitInitializationMode(c) != fmi2OK) return 3;
    printf("%.9g ", now() - t0);
    if (fmi2GetFMUstate(c, &start) != fmi2OK) return 3;
    for (int r = 0; r < repeats; r++) {
        if (fmi2SetFMUstate(c, start) != fmi2OK || fmi2GetReal(c, out, 1, tip) != fmi2OK) return 4;
        t0 = now();
        for (int n = 0; n < steps; n++) {
            const double *row = u + 6 * n;
            if (fmi2SetReal(c, in, 3, row) != fmi2OK ||
                fmi2SetRealInputDerivatives(c, ders, 3, orders, row + 3) != fmi2OK ||
                fmi2DoStep(c, n * h, h, fmi2True) != fmi2OK || fmi2GetReal(c, out, 6, y) != fmi2OK) return 4;
            tip[n + 1] = y[0];
        }
        if (now() - t0 < best) best = now() - t0;
    }
    printf("%.9g\n", best / steps);
    if (!(file = fopen(argv[4], "wb")) || fwrite(tip, sizeof(double), steps + 1, file) != (size_t)(steps + 1))
        return 5;
    fclose(file);
    fmi2FreeFMUstate(c, &start);
    fmi2FreeInstance(c);
    return 0;
}
"""


ME_HOST_C = HOST_PREAMBLE + r"""
/* me_host LIB GUID NX CALLS: the best time of one fmi2SetTime + fmi2SetContinuousStates + fmi2GetDerivatives
 * in Continuous-Time Mode, over 5 rounds of CALLS calls, the states moved a little each call. */
int main(int argc, char **argv) {
    void *lib = argc == 5 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const int nx = atoi(argv[3]), calls = atoi(argv[4]);
    double *x = malloc(sizeof(double) * nx), *dx = malloc(sizeof(double) * nx), best = 1e300, sum = 0.0;
    fmi2Component c;
    fmi2EventInfo info;
    if (!lib || !x || !dx) return 1;
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2NewDiscreteStates); LOAD(fmi2EnterContinuousTimeMode);
    LOAD(fmi2SetTime); LOAD(fmi2GetContinuousStates); LOAD(fmi2SetContinuousStates); LOAD(fmi2GetDerivatives);
    LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("bench", fmi2ModelExchange, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK ||
        fmi2NewDiscreteStates(c, &info) != fmi2OK || fmi2EnterContinuousTimeMode(c) != fmi2OK ||
        fmi2GetContinuousStates(c, x, nx) != fmi2OK) return 3;
    for (int r = 0; r < 5; r++) {
        const double t0 = now();
        for (int n = 0; n < calls; n++) {
            x[n % nx] += 1e-9;
            if (fmi2SetTime(c, 1e-6 * n) != fmi2OK || fmi2SetContinuousStates(c, x, nx) != fmi2OK ||
                fmi2GetDerivatives(c, dx, nx) != fmi2OK) return 4;
            sum += dx[0];
        }
        if ((now() - t0) / calls < best) best = (now() - t0) / calls;
    }
    printf("%.9g %g\n", best, sum);
    fmi2FreeInstance(c);
    return 0;
}
"""


def me_derivative_time(fmu: Path, folder: Path, calls: int = 20000) -> float:
    """Best seconds per ME derivative evaluation of the FMU in a C host."""
    md = read_model_description(fmu)
    unzipped = Path(extract(fmu, folder / "fmu"))
    (folder / "me_host.c").write_text(ME_HOST_C)
    host = folder / "me_host"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(unzipped / "sources"),
                    str(folder / "me_host.c"), "-o", str(host), "-ldl"], check=True)
    library = next((unzipped / "binaries").rglob("*.so"))
    out = subprocess.run([str(host), str(library), md.guid, str(len(md.derivatives)), str(calls)],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"the ME host failed ({out.returncode}): {out.stderr}")
    return float(out.stdout.split()[0])


def fmpy_me_problem2(fmu: Path, plan) -> tuple[float, float]:
    """(wall time, residual) of fmpy's simulate_fmu, ME, CVode at the FMU's default tolerance, Problem 2 + 2 s."""
    from fmpy import simulate_fmu

    from flatbeam.integration.scenario import metrics

    t = np.arange(0.0, plan.T + 2.0 + STEP / 2, STEP)
    s = plan.signals(t)
    signal = np.array(list(zip(t, s.f, s.f_dot, s.f_ddot)), dtype=[("time", float)] + [(n, float) for n in INPUTS])
    t0 = time.perf_counter()
    r = simulate_fmu(fmu, fmi_type="ModelExchange", solver="CVode", stop_time=plan.T + 2.0, output_interval=STEP,
                     input=signal, start_values={"f": float(s.f[0])}, output=["tip", "energy", "f"])
    elapsed = time.perf_counter() - t0
    return elapsed, metrics(plan, r["time"], r["tip"], r["energy"], r["f"]).residual


def plan_input(plan, t) -> np.ndarray:
    """Rows f, f_t, ..., the 5th derivative of the plan at times t (the series, as the planner FMU has them)."""
    P = plan.flat_output(t, 2 * plan.N + 5)
    c = np.array([float(v) / plan.T ** (2 * l) for l, v in enumerate(plan.coefficients.input[: plan.N + 1])])
    return np.stack([(c[:, None] * P[k::2][: plan.N + 1]).sum(axis=0) / plan.T**k for k in range(6)], axis=1)


def c_host(fmu: Path, folder: Path, inputs: np.ndarray, repeats: int):
    """(initialization time, best time per step, tip trajectory) of the FMU in the C host."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = Path(extract(fmu, folder / "fmu"))
    (folder / "host.c").write_text(HOST_C)
    host = folder / "host"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(unzipped / "sources"),
                    str(folder / "host.c"), "-o", str(host), "-ldl"], check=True)
    inputs.astype(np.float64).tofile(folder / "inputs.bin")
    library = next((unzipped / "binaries").rglob("*.so"))
    out = subprocess.run([str(host), str(library), md.guid, str(folder / "inputs.bin"), str(folder / "tip.bin"),
                          str(N_STEPS), repr(STEP), str(repeats), *(str(vr[n]) for n in INPUTS),
                          *(str(vr[n]) for n in OUTPUTS)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"the C host failed ({out.returncode}): {out.stderr}")
    init, per_step = (float(v) for v in out.stdout.split())
    return init, per_step, np.fromfile(folder / "tip.bin")


def fmpy_run(fmu: Path, folder: Path, inputs: np.ndarray):
    """(initialization time, time per step, tip trajectory) with fmpy's FMU2Slave, the C host's calls."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, folder / "fmpy"),
                      modelIdentifier=md.coSimulation.modelIdentifier)
    u = inputs.tolist()
    in_vr, out_vr, ders = [vr[n] for n in INPUTS], [vr[n] for n in OUTPUTS], [vr["f_ddot"]] * 3
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal(in_vr, u[0][:3])
    t0 = time.perf_counter()
    slave.exitInitializationMode()
    init = time.perf_counter() - t0
    tip = [slave.getReal(out_vr[:1])[0]]
    t0 = time.perf_counter()
    for n in range(N_STEPS):
        slave.setReal(in_vr, u[n][:3])
        slave.setRealInputDerivatives(ders, [1, 2, 3], u[n][3:])
        slave.doStep(currentCommunicationPoint=n * STEP, communicationStepSize=STEP)
        tip.append(slave.getReal(out_vr)[0])
    per_step = (time.perf_counter() - t0) / N_STEPS
    slave.terminate()
    slave.freeInstance()
    return init, per_step, np.array(tip)


def radau(model: FiniteDifferenceBeam, cart: CartSamples, tol: float, cap: float):
    """(time, tip on the grid) of the Radau baseline, or (time, None) if capped."""
    t_start = time.perf_counter()
    grid = np.linspace(0.0, T_END, N_STEPS + 1)
    try:
        sol = radau_cart_frame(model, lambda t: cart(t)[2], T_END, grid, tol, tol, cap=cap)
    except Capped:
        return time.perf_counter() - t_start, None
    tip = sol.y[model.n - model.n_intervals] + cart(grid)[0]  # w_0 = u_0 + f
    return time.perf_counter() - t_start, tip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cap", type=float, default=45.0, help="seconds allowed per Radau run (default 45)")
    parser.add_argument("--repeats", type=int, default=5, help="C-host runs of the 3 s, best taken (default 5)")
    args = parser.parse_args(argv)

    beam, transfer = problem(2)
    plan = make_plan(beam, transfer)
    grid = np.linspace(0.0, T_END, N_STEPS + 1)
    inputs = plan_input(plan, grid)
    fine = np.linspace(0.0, T_END, 4 * N_STEPS + 1)
    fine_cart = CartSamples(fine, *plan_input(plan, fine)[:, :3].T)
    model = FiniteDifferenceBeam(beam)
    truth = simulate(model, fine_cart, T_END, STEP / 4).tip[::4]
    scale = np.max(np.abs(truth))

    def error(tip):
        return float(np.max(np.abs(tip - truth)) / scale)

    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        ref = simulate(FiniteDifferenceBeam(beam), CartSamples(grid, *inputs[:, :3].T), T_END, STEP)  # modes included
        times.append(time.perf_counter() - t0)
    rows = [("plant.simulate (Python, modes included)", min(times), error(ref.tip))]

    with tempfile.TemporaryDirectory(prefix="bench-plant-") as tmp:
        folder = Path(tmp)
        fmu = export_plant_fmu(folder / "plant.fmu", beam)
        init, per_step, tip_c = c_host(fmu, folder, inputs, args.repeats)
        rows.append(("plant FMU, C host (init + steps)", init + per_step * N_STEPS, error(tip_c)))
        init_py, per_step_py, tip_py = fmpy_run(fmu, folder, inputs)
        rows.append(("plant FMU, fmpy FMU2Slave (init + steps)", init_py + per_step_py * N_STEPS, error(tip_py)))
        me_physical = me_derivative_time(fmu, folder / "physical")
        modal = export_plant_fmu(folder / "modal.fmu", beam, model_exchange="modal")
        me_modal = me_derivative_time(modal, folder / "modal")
        me_wall, me_residual = fmpy_me_problem2(modal, plan)

    runs = []  # (tol, time, error or None if capped)
    for tol in RADAU_TOLERANCES:
        elapsed, tip = radau(model, fine_cart, tol, args.cap)
        runs.append((tol, elapsed, None if tip is None else error(tip)))
        if tip is None:
            break  # tighter tolerances only take longer

    print(f"Plant FMU benchmark: FD beam, N = {model.n_intervals} ({2 * model.n} states, omega_max = "
          f"{model.modes[0][-1]:.3g} rad/s), {T_END:g} s of Problem 2 (T = {transfer.T:g}, s = {transfer.s:g}), "
          f"{N_STEPS} steps of {STEP * 1e3:g} ms")
    print(f"C host: {per_step * 1e6:.2f} us per step (set inputs + 3 input derivatives, doStep, 6 outputs; "
          f"goal <= 20 us), initialization (modes by the band SVD) {init * 1e3:.1f} ms")
    print(f"fmpy:   {per_step_py * 1e6:.2f} us per step, initialization {init_py * 1e3:.1f} ms; "
          f"tip identical to the C host's: {np.array_equal(tip_c, tip_py)}")
    print(f"ME derivative (C host, SetTime + SetContinuousStates + GetDerivatives): physical "
          f"({2 * model.n} states) {me_physical * 1e6:.3f} us, modal ({2 * ME_MODES} states) {me_modal * 1e6:.3f} us: "
          f"ratio physical / modal {me_physical / me_modal:.3g}")
    print(f"fmpy simulate_fmu ME CVode (default tolerance {ME_TOLERANCE:g}), modal plant, Problem 2 to T + 2 s: "
          f"{me_wall:.2f} s, residual {me_residual:.4e} m")
    print("\nsolve_ivp Radau (sparse exact Jacobian, rtol = atol):")
    for tol, elapsed, err in runs:
        shown = f"tip error {err:.1e}" if err is not None else f"not finished within the cap of {args.cap:g} s"
        print(f"  tol {tol:.0e}: {elapsed:8.2f} s, {shown}")
    capped = runs[-1][2] is None
    print(f"\n{'method':<44}{'time [s]':>10}{'tip error':>11}   time ratio solve_ivp / method")
    for name, elapsed, err in rows:
        reached = [r for r in runs if r[2] is not None and r[2] <= err]
        if reached:
            ratio = f"{min(r[1] for r in reached) / elapsed:.3g}"
        elif capped:
            ratio = f">= {args.cap / elapsed:.3g} (lower bound: Radau did not reach {err:.0e} within the cap)"
        else:
            ratio = f"not measured: Radau did not reach {err:.0e} with tol >= {RADAU_TOLERANCES[-1]:.0e}"
        print(f"{name:<44}{elapsed:>10.4f}{err:>11.1e}   {ratio}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

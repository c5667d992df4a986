"""The paper's plant FMU (plant.fmu, model_exchange="physical"): validated, driven in Co-Simulation (by hand,
by fmpy, FMI 3 with each wiring of the inputs) and compared with the Python reference plant.simulate on the same
model; its Model Exchange derivatives against the Python model and the Co-Simulation state; the declared ranges
of its parameters are what it accepts. (The modal plant, the FMI 2 default: tests/test_plant_me.py.)"""
from __future__ import annotations

import functools
import itertools
import math
import subprocess
import zipfile
from ctypes import c_double, c_int, c_uint, c_void_p
from pathlib import Path

import numpy as np
import pytest
from fmi_harness import rejected, slave2
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from scipy.interpolate import BPoly

from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.fmukit.build import CFLAGS
from flatbeam.integration.scenario import metrics
from flatbeam.plant import CartSamples, FiniteDifferenceBeam, simulate
from flatbeam.plant.fmu import INPUTS, OUTPUTS, export_plant_fmu, start_parameters
from flatbeam.plant.fmu.export import BOUNDS
from flatbeam.plant.inputs import smoothstep_cart
from flatbeam.plant.simulate import initial_state
from flatbeam.symbolic.beam import Beam

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

N = 150
STEP = 1e-3
T_END = 3.0
GRID = np.linspace(0.0, T_END, round(T_END / STEP) + 1)
TOL = 1e-9  # CS against the reference, relative to max |signal|


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The paper's plant (model_exchange="physical"; FMI 3, Co-Simulation only, has no other)."""
    folder = tmp_path_factory.mktemp("plant")
    return {v: export_plant_fmu(folder / f"plant_fmi{v}.fmu", Beam.experiment(), fmi_version=v,
                                model_exchange="physical") for v in (2, 3)}


@pytest.fixture(scope="module")
def fmu(fmus):
    return fmus[2]


@pytest.fixture(scope="module")
def unzipped(fmu, tmp_path_factory):
    return extract(fmu, tmp_path_factory.mktemp("unzipped"))


@functools.lru_cache(maxsize=None)
def fd_model(**beam) -> FiniteDifferenceBeam:
    return FiniteDifferenceBeam(Beam(**beam) if beam else Beam.experiment(), N)


@functools.lru_cache(maxsize=None)
def plan(k):
    return make_plan(*problem(k))


# ---- instances with captured log messages (tests/fmi_harness.py), driven by hand ----------

instance = functools.partial(slave2, name="plant")  # (fmu, unzipped folder, model=False)


def set_values(inst, values):
    for name, value in values.items():
        if isinstance(value, int):
            inst.setInteger([inst.vr[name]], [value])
        else:
            inst.setReal([inst.vr[name]], [value])


def start(inst, cart0, parameters=None):
    """Initialize with the cart state cart0 = (f, f_t, f_tt) and parameters set in initialization mode."""
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    set_values(inst, parameters or {})
    inst.setReal([inst.vr[n] for n in INPUTS], [float(v) for v in cart0])
    inst.exitInitializationMode()
    return inst


def run_cs(inst, cart, derivatives=None, outputs=OUTPUTS, parameters=None):
    """Outputs on GRID[:len(f)] with the inputs set at every communication point.

    cart = (f, f_t, f_tt) on the grid; derivatives: d^k f_ddot/dt^k, k = 1..3, at the
    step starts (None: zero-order hold of f_ddot).
    """
    f, f_t, f_tt = cart
    start(inst, (f[0], f_t[0], f_tt[0]), parameters)
    in_vr, out_vr = [inst.vr[n] for n in INPUTS], [inst.vr[n] for n in outputs]
    values = [inst.getReal(out_vr)]
    for j in range(len(f) - 1):
        inst.setReal(in_vr, [f[j], f_t[j], f_tt[j]])
        if derivatives is not None:
            inst.setRealInputDerivatives([inst.vr["f_ddot"]] * 3, [1, 2, 3], [d[j] for d in derivatives])
        inst.doStep(GRID[j], STEP)
        values.append(inst.getReal(out_vr))
    inst.terminate()
    return dict(zip(outputs, np.array(values).T))


def hermite_derivatives(cart):
    """f''', f'''', f''''' at the step starts of the quintic Hermite interpolant of (f, f', f''):
    the input plant.simulate sees between grid points (an independent implementation)."""
    spline = BPoly.from_derivatives(GRID[: len(cart[0])], np.c_[cart])
    return [spline.derivative(k)(GRID[: len(cart[0])]) for k in (3, 4, 5)]


def plan_signals(k):
    """(f, f_t, f_tt) of Problem k on GRID and f''' .. f''''' from the series (what a planner FMU passes)."""
    p = plan(k)
    s = p.signals(GRID)
    P = p.flat_output(GRID, 2 * p.N + 5)
    c = np.array([float(v) / p.T ** (2 * l) for l, v in enumerate(p.coefficients.input[: p.N + 1])])
    taylor = [(c[:, None] * P[j::2][: p.N + 1]).sum(axis=0) / p.T**j for j in (3, 4, 5)]
    return (s.f, s.f_dot, s.f_ddot), taylor


def relative_error(got, want):
    return np.max(np.abs(np.asarray(got) - want)) / np.max(np.abs(want))


def problem1_start(model):
    """Problem 1's planned start state: parameters for the FMU and (w0, w0_t) for plant.simulate.

    The tip slope is the one plant.simulate derives from the node values, so that both
    start from the same coordinates."""
    p = plan(1)
    state = p.start_state(model.x)
    s0 = p.signals([0.0])
    q0, q0_t = initial_state(model, state["w"], state["w_t"], s0.f[0], s0.f_dot[0])
    return start_parameters(model, state["w"], state["w_t"], q0[0], q0_t[0]), state["w"], state["w_t"]


# ---- the description ------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_validate_fmu_reports_no_problems_and_the_interface_is_declared(fmus, version):
    assert validate_fmu(str(fmus[version])) == []
    md = read_model_description(fmus[version])
    assert (md.modelExchange is not None) == (version == 2)
    variables = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == list(INPUTS)
    assert [v.name for v in md.modelVariables if v.causality == "output"] == list(OUTPUTS)
    model = fd_model()
    assert float(variables["rho[1]"].start) == model.sample("rho", model.x)[0]
    assert float(variables[f"EI[{N + 1}]"].start) == model.sample("EI", model.x)[-1]
    assert variables["node"].type in ("Integer", "Int32") and variables["dt"].variability == "tunable"
    if version == 2:
        assert md.coSimulation.canInterpolateInputs and not md.coSimulation.maxOutputDerivativeOrder
        assert len(md.derivatives) == 2 * N + 2
    with zipfile.ZipFile(fmus[version]) as zf:
        assert {"sources/plant.c", "sources/jacobi_svd.c", "sources/jacobi_svd.h"} <= set(zf.namelist())
    # the same model behind both versions' entry points (f'' = 1, the FMU extrapolates f)
    runs = [simulate_fmu(fmus[v], stop_time=0.1, output_interval=STEP, start_values={"f_ddot": 1.0},
                         output=["tip", "energy"]) for v in (2, version)]
    assert np.array_equal(runs[0]["tip"], runs[1]["tip"]) and runs[1]["energy"][-1] > 0


def test_frequencies_match_the_python_model(fmu, unzipped):
    inst = start(instance(fmu, unzipped), (0.0, 0.0, 0.0))
    omega = np.array(inst.getReal([inst.vr[f"omega[{k}]"] for k in range(1, N + 1)]))
    inst.terminate()
    inst.freeInstance()
    reference = fd_model().modes[0][:N]
    # the lowest from the SVD of the stiffness factor: both have errors ~ eps omega_max
    assert np.max(np.abs(omega - reference) / reference) < 1e-10


# ---- Co-Simulation against the reference --------------------------------------------

def test_cs_matches_the_reference_for_a_rest_to_rest_plan(fmu, unzipped):
    cart, taylor = plan_signals(2)
    ref = simulate(fd_model(), CartSamples(GRID, *cart), T_END, STEP, nodes=True)
    got = run_cs(instance(fmu, unzipped), cart, hermite_derivatives(cart))
    for name in ("tip", "tip_slope", "clamp_moment", "energy"):
        assert relative_error(got[name], getattr(ref, name)) < TOL, name
    # a third difference of the displacements: 1/h times the moments' rounding
    assert relative_error(got["clamp_shear"], ref.clamp_shear) < 300 * TOL
    assert relative_error(got["w_node"], ref.w[:, N // 2]) < TOL  # the default node: mid-span
    assert abs(got["tip"][-1]) < 1e-5 and got["energy"][-1] < 1e-9  # the plan comes to rest

    # the series' own derivatives differ from the quintic interpolant by O(dt^4) in f'';
    # a zero-order hold of f'' is first order
    planner_fed = run_cs(instance(fmu, unzipped), cart, taylor, outputs=["tip"])["tip"]
    held = run_cs(instance(fmu, unzipped), cart, None, outputs=["tip"])["tip"]
    assert relative_error(planner_fed, ref.tip) < 1e-9
    assert 1e-6 < relative_error(held, ref.tip) < 1e-2
    # the propagation is exact for the step's polynomial input: sub-steps change only rounding
    split = run_cs(instance(fmu, unzipped), cart, taylor, outputs=["tip"], parameters={"dt": 2.5e-4})["tip"]
    assert relative_error(split, planner_fed) < 1e-12


def test_cs_matches_the_reference_from_a_non_rest_start(fmu, unzipped):
    model = fd_model()
    cart, _ = plan_signals(1)
    parameters, w0, w0_t = problem1_start(model)
    ref = simulate(model, CartSamples(GRID, *cart), T_END, STEP, w0=w0, w0_t=w0_t)
    got = run_cs(instance(fmu, unzipped), cart, hermite_derivatives(cart), parameters=parameters)
    assert got["energy"][0] == pytest.approx(ref.energy[0], rel=1e-10) and ref.energy[0] > 1e-3
    for name in ("tip", "tip_slope", "clamp_moment", "energy"):
        assert relative_error(got[name], getattr(ref, name)) < TOL, name


def test_beam_parameters_and_the_node_output_are_honoured(fmu, unzipped):
    """Another beam set through the parameters (and J = 0, where the slope is condensed)."""
    for beam in (dict(L=0.6, m=0.2, J=5e-5, rho="0.3", EI="0.5*(1+x)"), dict(J=0)):
        model = fd_model(**beam)
        parameters = {"L": model.L, "m": model.m, "J": model.J, "node": 40}
        for name in ("rho", "EI"):
            parameters.update({f"{name}[{i + 1}]": v for i, v in enumerate(model.sample(name, model.x))})
        steps = 800
        cart = smoothstep_cart(0.0, 0.3, 0.5)(GRID[: steps + 1])
        ref = simulate(model, CartSamples(GRID[: steps + 1], *cart), GRID[steps], STEP, nodes=True)
        got = run_cs(instance(fmu, unzipped), cart, hermite_derivatives(cart), parameters=parameters)
        for name in ("tip", "tip_slope", "clamp_moment", "energy"):
            assert relative_error(got[name], getattr(ref, name)) < TOL, (beam, name)
        assert relative_error(got["w_node"], ref.w[:, 40]) < TOL


def test_a_coarse_mesh_builds_and_matches_its_reference(tmp_path):
    """N = 5: six coordinates, so the mode shapes need no padding (N = 150 has 151)."""
    fmu = export_plant_fmu(tmp_path / "coarse.fmu", Beam.experiment(), n_intervals=5, model_exchange="physical")
    model = FiniteDifferenceBeam(Beam.experiment(), 5)
    steps = 500
    cart = smoothstep_cart(0.0, 0.3, 0.4)(GRID[: steps + 1])
    ref = simulate(model, CartSamples(GRID[: steps + 1], *cart), GRID[steps], STEP)
    got = run_cs(instance(fmu, extract(fmu, tmp_path / "x")), cart, hermite_derivatives(cart))
    for name in ("tip", "tip_slope", "clamp_shear", "clamp_moment", "energy"):
        assert relative_error(got[name], getattr(ref, name)) < TOL, name


def test_inputs_are_extrapolated_to_the_step_end(fmu, unzipped):
    """Outputs read before the master sets new inputs belong to the end of the step."""
    inst = start(instance(fmu, unzipped), (0.1, 0.2, 0.3), {"node": N})  # node N is the clamp
    inst.setRealInputDerivatives([inst.vr["f_ddot"]] * 3 + [inst.vr["f"]], [1, 2, 3, 1], [4.0, 5.0, 6.0, 9.0])
    inst.doStep(0.0, 0.5)
    h = 0.5
    taylor = [0.1, 0.2, 0.3, 4.0, 5.0, 6.0]  # f's own first derivative is f_dot's value
    expected = [sum(c * h ** (k - i) / math.factorial(k - i) for k, c in enumerate(taylor) if k >= i)
                for i in range(3)]
    assert inst.getReal([inst.vr[n] for n in INPUTS]) == pytest.approx(expected, rel=1e-15)
    assert inst.getReal([inst.vr["w_node"]]) == pytest.approx([expected[0]], rel=1e-15)
    inst.terminate()
    inst.freeInstance()


def test_energy_is_conserved_while_the_cart_stands_still(fmu, unzipped):
    parameters, _, _ = problem1_start(fd_model())
    hold = np.full(1001, 0.7), np.zeros(1001), np.zeros(1001)
    energy = run_cs(instance(fmu, unzipped), hold, parameters=parameters, outputs=["energy"])["energy"]
    assert energy[0] > 1e-3 and np.ptp(energy) < 1e-11 * energy[0]


def test_fmu_state_round_trip(fmu, unzipped):
    """A snapshot holds the modal state: restoring it replays the same steps exactly."""
    cart, _ = plan_signals(2)
    inst = start(instance(fmu, unzipped), (cart[0][0], 0.0, 0.0))
    in_vr, tip_vr = [inst.vr[n] for n in INPUTS], [inst.vr["tip"]]

    def steps(first, last):
        for j in range(first, last):
            inst.setReal(in_vr, [c[j] for c in cart])
            inst.doStep(GRID[j], STEP)
        return inst.getReal(tip_vr)[0]

    steps(0, 1200)
    state = inst.getFMUstate()
    tip = steps(1200, 1300)
    inst.setFMUstate(state)
    assert steps(1200, 1300) == tip and abs(tip - cart[0][1300]) > 1e-4
    inst.freeFMUstate(state)
    inst.terminate()
    inst.freeInstance()


# ---- Model Exchange -----------------------------------------------------------------

def test_me_derivatives_are_the_python_models(fmu, unzipped):
    model = fd_model()
    rng = np.random.default_rng(1)
    q, q_t, f = 0.4 + 1e-3 * rng.standard_normal(N + 1), rng.standard_normal(N + 1), 0.4
    me = start(instance(fmu, unzipped, model=True), (f, 0.0, 0.0))
    me.enterContinuousTimeMode()
    x, dx = (c_double * (2 * N + 2))(*q, *q_t), (c_double * (2 * N + 2))()
    me.setContinuousStates(x, 2 * N + 2)
    me.getDerivatives(dx, 2 * N + 2)
    # the derivatives through the factored stiffness, as plant/model.py defines K and b0
    u = q - model.r * f
    want = -(model.G.T @ (model.strain_weights * (model.G @ u))) / model.M.diagonal()
    assert np.array_equal(np.array(dx)[: N + 1], q_t)
    assert relative_error(np.array(dx)[N + 1:], want) < 1e-12
    energy = me.getReal([me.vr["energy"]])[0]
    assert energy == pytest.approx(float(model.energy(q, q_t, f, 0.0)), rel=1e-12)
    me.terminate()
    me.freeInstance()


def test_me_operator_has_the_frequencies_that_cs_propagates(fmu, unzipped):
    """The ME derivatives are linear in (q, q', f): probed column by column, their stiffness block -M^-1 K has
    the eigenvalues -omega_k^2 of the modes Co-Simulation propagates (the calculated parameter omega), and the
    rigid translation q = r f is at rest. No third-party integrator (its step control) is involved."""
    model, n = fd_model(), 2 * N + 2
    me = start(instance(fmu, unzipped, model=True), (0.0, 0.0, 0.0))
    me.enterContinuousTimeMode()
    omega = np.array(me.getReal([me.vr[f"omega[{k}]"] for k in range(1, N + 1)]))
    columns = []
    for i in range(N + 1):
        x, dx = (c_double * n)(), (c_double * n)()
        x[i] = 1.0
        me.setContinuousStates(x, n)
        me.getDerivatives(dx, n)
        columns.append(np.array(dx)[N + 1:])
    me.setReal([me.vr["f"]], [0.3])
    rigid, dx = (c_double * n)(*([0.0] + [0.3] * N + [0.0] * (N + 1))), (c_double * n)()
    me.setContinuousStates(rigid, n)
    me.getDerivatives(dx, n)
    me.freeInstance()
    stiffness = np.array(columns).T  # -M^-1 K; M^1/2 (.) M^-1/2 is symmetric with the same eigenvalues
    root = np.sqrt(model.M.diagonal())
    eig = np.sort(-np.linalg.eigvalsh(root[:, None] * stiffness / root[None, :]))
    assert np.allclose(np.sqrt(eig[:N]), omega, rtol=1e-6, atol=0.0)
    assert not any(dx)


# ---- fmpy's simulate_fmu -----------------------------------------------------------

def test_simulate_fmu_runs_the_co_simulation(fmu, unzipped):
    """fmpy's CS master: it interpolates the inputs linearly and holds them within a step (no derivatives).
    The physical plant's Model Exchange is not run by a generic integrator here: its modes reach 6e5 rad/s
    undamped, and the project documents it for integrators that handle that (README); its derivatives are
    tested against the Python model, and the modal plant is the ME that CVode runs (tests/test_plant_me.py)."""
    model = fd_model()
    cart, _ = plan_signals(2)
    signal = np.array(list(zip(GRID, *cart)), dtype=[("time", float)] + [(n, float) for n in INPUTS])
    ref = simulate(model, CartSamples(GRID, *cart), T_END, STEP)
    cs = simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=T_END, output_interval=STEP, input=signal,
                      start_values={"f": cart[0][0]}, output=["tip", "energy"])
    assert relative_error(cs["tip"], ref.tip) < 1e-3


def test_me_outputs_are_the_cs_outputs_for_the_same_state(fmu, unzipped):
    """One plant behind both interfaces: the CS state after 1.5 s of Problem 2, set into Model Exchange with the
    same inputs, gives the same outputs and the Python model's derivatives."""
    model = fd_model()
    cart, _ = plan_signals(2)
    cs = start(instance(fmu, unzipped), (cart[0][0], 0.0, 0.0))
    in_vr = [cs.vr[n] for n in INPUTS]
    for j in range(1500):
        cs.setReal(in_vr, [c[j] for c in cart])
        cs.doStep(GRID[j], STEP)
    names = ["slope", *(f"w[{i}]" for i in range(1, N + 1)), "slope_dot", *(f"w_dot[{i}]" for i in range(1, N + 1))]
    x, inputs = cs.getReal([cs.vr[v] for v in names]), cs.getReal(in_vr)
    outputs = cs.getReal([cs.vr[o] for o in OUTPUTS])
    cs.freeInstance()
    me = start(instance(fmu, unzipped, model=True), (cart[0][0], 0.0, 0.0))
    me.enterContinuousTimeMode()
    n = 2 * N + 2
    me.setReal(in_vr, inputs)
    me.setContinuousStates((c_double * n)(*x), n)
    dx = (c_double * n)()
    me.getDerivatives(dx, n)
    got = me.getReal([me.vr[o] for o in OUTPUTS])
    me.freeInstance()
    q = np.array(x[: N + 1])
    want = -(model.G.T @ (model.strain_weights * (model.G @ (q - model.r * inputs[0])))) / model.M.diagonal()
    assert relative_error(np.array(dx)[N + 1:], want) < 1e-6  # q - f in absolute states: digits cancel
    # the clamp shear is a third difference of the absolute w: 1e-7 of it is the digits of w - f
    assert np.allclose(got, outputs, rtol=1e-6, atol=0.0) and abs(outputs[0] - inputs[0]) > 1e-4
    assert got[0] == pytest.approx(outputs[0], rel=1e-14)


# ---- the wirings of FMI 3 Co-Simulation ------------------------------------------------

@functools.lru_cache(maxsize=None)
def python_residual() -> float:
    """Problem 2 on the full Python FD plant to T + 2 s (exact modal propagation, quintic Hermite input)."""
    p = plan(2)
    t = np.arange(0.0, p.T + 2.0 + STEP / 2, STEP)
    s = p.signals(t)
    r = simulate(fd_model(), CartSamples(t, s.f, s.f_dot, s.f_ddot), t[-1], STEP)
    return metrics(p, r.t, r.tip, r.energy, r.f).residual


@pytest.mark.parametrize("names", [("f",), ("f", "f_ddot"), INPUTS], ids=["f", "f+f_ddot", "all"])
def test_every_wiring_gives_the_python_residual_in_fmi3_co_simulation(fmus, names):
    """FMI 3 has no input derivatives: f alone (f'' from the samples' cubic), f and f_ddot, all three (f'' held
    within a step), through fmpy's FMI 3 master: the Problem 2 residual of the Python plant (3.15885e-6 m) to
    1e-3 of it."""
    p = plan(2)
    t = np.arange(0.0, p.T + 2.0 + STEP / 2, STEP)
    s = p.signals(t)
    signal = np.array(list(zip(t, *(getattr(s, n) for n in names))),
                      dtype=[("time", float)] + [(n, float) for n in names])
    r = simulate_fmu(fmus[3], stop_time=t[-1], step_size=STEP, output_interval=STEP, input=signal,
                     start_values={"f": float(s.f[0])}, output=["tip", "energy", "f"])
    got = metrics(p, r["time"], r["tip"], r["energy"], r["f"]).residual
    assert abs(got - python_residual()) < 1e-3 * python_residual(), got


# ---- declared ranges: every value inside works ----------------------------------------

def _beam_values(L, rho, EI, m, J, deflected):
    values = {"L": L, "m": m, "J": J, **{f"rho[{i}]": rho for i in range(1, N + 2)},
              **{f"EI[{i}]": EI for i in range(1, N + 2)}}
    if deflected:
        values.update({f"deflection_start[{i}]": BOUNDS["deflection_start"][(i % 2)] for i in range(1, N + 1)})
        values.update({f"deflection_dot_start[{i}]": BOUNDS["deflection_dot_start"][1] for i in range(1, N + 1)})
        values.update({"slope_start": BOUNDS["slope_start"][0], "slope_dot_start": BOUNDS["slope_dot_start"][1]})
    return values


def test_the_declared_ranges_are_bounds(fmu):
    md = read_model_description(fmu)
    variables = {v.name: v for v in md.modelVariables}
    for name, (lo, hi) in BOUNDS.items():
        v = variables.get(name) or variables[f"{name}[1]"]
        assert (float(v.min), float(v.max)) == (lo, hi), name
    assert BOUNDS["L"][0] > 0 and BOUNDS["rho"][0] > 0 and BOUNDS["EI"][0] > 0


@pytest.mark.parametrize("form", ["physical", "modal"])
def test_every_corner_of_the_declared_ranges_initializes_and_steps(fmu, tmp_path, form):
    """All 2^3 corners of L, rho, EI with (m, J) at (0, 0), (max, 1e-300), (0, max), deflected to the limits or
    not: initialization (the modes) and three CS steps give finite outputs, ME finite derivatives. J = 1e-300 is
    condensed (the mode solver failed after 4.5 s on it before)."""
    if form == "modal":
        fmu = export_plant_fmu(tmp_path / "modal.fmu", Beam.experiment(), platforms="host")
    n = len(read_model_description(fmu).derivatives)
    for L, rho, EI in itertools.product(BOUNDS["L"], BOUNDS["rho"], BOUNDS["EI"]):
        for k, (m, J) in enumerate(((0.0, 0.0), (BOUNDS["m"][1], 1e-300), (0.0, BOUNDS["J"][1]))):
            values = _beam_values(L, rho, EI, m, J, deflected=k != 1)
            cs = start(instance(fmu, tmp_path / "cs"), (0.0, 0.0, 1.0), values)
            for j in range(3):
                cs.setReal([cs.vr[v] for v in INPUTS], [0.5 * (j * STEP) ** 2, j * STEP, 1.0])
                cs.doStep(j * STEP, STEP)
            assert all(map(math.isfinite, cs.getReal([cs.vr[o] for o in OUTPUTS]))), (L, rho, EI, m, J)
            cs.freeInstance()
            me = start(instance(fmu, tmp_path / "me", model=True), (0.0, 0.0, 1.0), values)
            me.enterContinuousTimeMode()
            dx = (c_double * n)()
            me.getDerivatives(dx, n)
            assert all(map(math.isfinite, dx)) and all(map(math.isfinite, me.getReal([me.vr[o] for o in OUTPUTS])))
            me.freeInstance()


def test_a_negligible_rotary_inertia_is_the_condensed_beam(fmu, unzipped):
    """J = 1e-300 (inside [0, max]) runs as J = 0: the slope is condensed below 1e-12 (m + rho h/2) h^2."""
    cart = smoothstep_cart(0.0, 0.3, 0.5)(GRID[:601])
    tips = [run_cs(instance(fmu, unzipped), cart, hermite_derivatives(cart), outputs=["tip"], parameters={"J": J})
            ["tip"] for J in (0.0, 1e-300)]
    assert np.array_equal(tips[0], tips[1]) and np.ptp(tips[0]) > 0.1


# ---- errors ---------------------------------------------------------------------------

def test_invalid_parameters_are_rejected_with_a_message(fmu, unzipped):
    inst = instance(fmu, unzipped)
    vr = inst.vr
    assert "must be a finite number" in rejected(inst, inst.setReal, [vr["rho[2]"]], [math.nan])
    assert "\"m\" = -1 is outside [0, 1000000]" in rejected(inst, inst.setReal, [vr["m"]], [-1.0])
    assert "\"J\" = -1e-05 is outside" in rejected(inst, inst.setReal, [vr["J"]], [-1e-5])
    assert "\"EI[7]\" = -2 is outside" in rejected(inst, inst.setReal, [vr["EI[7]"]], [-2.0])
    assert f"\"node\" = {N + 1} is outside [0, {N}]" in rejected(inst, inst.setInteger, [vr["node"]], [N + 1])
    assert "calculated parameter \"omega[1]\" cannot be set" in rejected(inst, inst.setReal, [vr["omega[1]"]], [1.0])
    for name, value in (("rho[3]", 0.0), ("EI[151]", 0.0), ("L", 0.0), ("deflection_start[3]", 1e200), ("m", 1e7)):
        assert f"\"{name}\" = {value:.15g} is outside" in rejected(inst, inst.setReal, [vr[name]], [value])  # at once
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.exitInitializationMode()
    assert "fixed parameter \"L\" cannot be set in step mode" in rejected(inst, inst.setReal, [vr["L"]], [1.0])
    assert "\"dt\" = 0 is outside [1e-06, 1]" in rejected(inst, inst.setReal, [vr["dt"]], [0.0])  # tunable, undone
    assert inst.getReal([vr["dt"]]) == [STEP]
    inst.setReal([vr["dt"]], [2.5e-4])
    inst.setInteger([vr["node"]], [0])
    inst.doStep(0.0, STEP)
    assert inst.getReal([vr["w_node"]]) == inst.getReal([vr["tip"]])
    inst.terminate()
    inst.freeInstance()


def test_calls_in_the_wrong_state_are_rejected_with_a_message(fmu, unzipped):
    inst = instance(fmu, unzipped)
    assert "fmi2DoStep must not be called in instantiated mode" in rejected(inst, inst.doStep, 0.0, STEP)
    assert "must not be called in instantiated mode" in rejected(inst, inst.exitInitializationMode)
    start(inst, (0.0, 0.0, 0.0))
    assert "must not be called in step mode" in rejected(inst, inst.enterInitializationMode)
    assert "differs from the FMU time" in rejected(inst, inst.doStep, 1.0, STEP)
    assert "order 4 of \"f_ddot\" is not in [1, 3]" in rejected(
        inst, inst.setRealInputDerivatives, [inst.vr["f_ddot"]], [4], [0.0])
    assert inst.dll.fmi2EnterEventMode(c_void_p(inst.component)) == 3  # FMU2Slave has no ME methods
    assert "fmi2EnterEventMode is a Model Exchange function" in inst.log[-1].message
    inst.terminate()
    assert "must not be called in terminated mode" in rejected(inst, inst.doStep, 0.0, STEP)
    inst.freeInstance()

    me = instance(fmu, unzipped, model=True)
    me.setupExperiment(startTime=0.0)
    me.enterInitializationMode()
    assert me.dll.fmi2SetRealInputDerivatives(c_void_p(me.component), (c_uint * 1)(me.vr["f"]), 1,
                                              (c_int * 1)(1), (c_double * 1)(1.0)) == 3  # no ME wrapper
    assert "is a Co-Simulation function, but this is a Model Exchange instance" in me.log[-1].message
    me.exitInitializationMode()
    me.enterContinuousTimeMode()
    assert f"expected {2 * N + 2} continuous states, got 3" in rejected(
        me, me.getContinuousStates, (c_double * 3)(), 3)
    me.terminate()
    me.freeInstance()


# ---- the sources in the FMU -------------------------------------------------------------

def test_sources_in_the_fmu_rebuild_standalone(fmu, tmp_path):
    folder = Path(extract(fmu, tmp_path / "fmu"))
    md = read_model_description(fmu)
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    binary = next((folder / "binaries").rglob("flatbeam_plant.so"))
    original = simulate_fmu(fmu, stop_time=0.2, output_interval=STEP, start_values={"f_ddot": 1.0}, output=["tip"])
    binary.unlink()
    subprocess.run(["cc", *CFLAGS, *files, "-o", str(binary), "-lm"], cwd=folder / "sources",
                   check=True, capture_output=True)
    rebuilt = simulate_fmu(folder, stop_time=0.2, output_interval=STEP, start_values={"f_ddot": 1.0},
                           output=["tip"])
    assert np.array_equal(rebuilt["tip"], original["tip"]) and np.ptp(original["tip"]) > 1e-3

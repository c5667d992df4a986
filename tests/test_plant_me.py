"""The modal plant (issue 11, "Model Exchange that standard integrators can run"; issue 21, one plant behind
both interfaces): the plant FMU exported with ``model_exchange="modal"`` (the FMI 2 default) has the lowest
``me_modes`` modes of the absolute displacement as its states, driven by the cart position f, so that a generic
integrator runs its Model Exchange at default settings.

- the truncation, in Python (plant.simulate(modes=...)), against the full plant: the default ME_MODES keeps the
  residual and every output of Problem 2;
- modal damping in Python against an independent reference (Radau on the FD model with its damping matrix);
- the FMU's Co-Simulation against plant.simulate with the same modes and damping, its ME derivatives against its
  own exact CS step, its states against plant/fd.py's modes, its ME outputs against its CS outputs for the same
  state, its declared dependencies against the ones found numerically;
- the goal: fmpy's simulate_fmu with CVode at the FMU's default tolerance runs Problem 2 to a residual within 2x
  of the Co-Simulation residual, for every wiring; fmusim's Co-Simulation finds the Python residual;
- the wirings (f alone, f and f_ddot, all three; with and without input derivatives) give the full Python
  plant's residual in Co-Simulation, and inputs that contradict each other are refused with a message.
"""
from __future__ import annotations

import functools
import math
import subprocess
from ctypes import c_double
from pathlib import Path

import numpy as np
import pytest
from fmi_harness import checker, rejected, slave2
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly

from flatbeam.common.errors import InputError
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.scenario import cart_signal, metrics
from flatbeam.plant import CartSamples, FiniteDifferenceBeam, simulate
from flatbeam.plant.fmu import INPUTS, OUTPUTS, export_plant_fmu, start_parameters
from flatbeam.plant.fmu.export import DAMPING_RANGE, ME_MODES, ME_TOLERANCE, modal_dependencies
from flatbeam.plant.inputs import smoothstep_cart

pytestmark = pytest.mark.fmu

STEP = 1e-3
AFTER = 2.0  # residual: max |tip - planned end| over (T, T + AFTER], as integration.scenario measures it
TOL = 1e-9


@functools.lru_cache(maxsize=None)
def plan(k):
    return make_plan(*problem(k))


@functools.lru_cache(maxsize=None)
def fd(n: int) -> FiniteDifferenceBeam:
    return FiniteDifferenceBeam(plan(2).beam, n)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The Problem 2 plant (N = 150) as a default export (the modal plant, default modes), and a small one
    (N = 20, 5 modes)."""
    folder = tmp_path_factory.mktemp("plant_me")
    beam = plan(2).beam
    return {"p2": export_plant_fmu(folder / "default.fmu", beam, 150, platforms="host"),
            "small": export_plant_fmu(folder / "small.fmu", beam, 20, model_exchange="modal", me_modes=5,
                                      platforms="host")}


def instance(fmus, key, tmp_path, model=False):
    return slave2(fmus[key], tmp_path / f"{key}-{'me' if model else 'cs'}", model=model, name="plant")


def start(inst, cart0=(0.0, 0.0, 0.0), parameters=None):
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    for name, value in (parameters or {}).items():
        if isinstance(value, int):
            inst.setInteger([inst.vr[name]], [value])
        else:
            inst.setReal([inst.vr[name]], [value])
    inst.setReal([inst.vr[n] for n in INPUTS], [float(v) for v in cart0])
    inst.exitInitializationMode()
    return inst


def states(kept: int) -> list[str]:
    return [f"eta[{k}]" for k in range(1, kept + 1)] + [f"eta_dot[{k}]" for k in range(1, kept + 1)]


def relative_error(got, want):
    return np.max(np.abs(np.asarray(got) - want)) / np.max(np.abs(want))


#: What a tool user connects (README, "The plant FMU's inputs")
WIRINGS = {"f": ("f",), "f+f_ddot": ("f", "f_ddot"), "all": INPUTS}


def plan_input(k: int, step: float = STEP, held: bool = False, names=INPUTS) -> np.ndarray:
    """Problem k's inputs ``names`` sampled every ``step`` as fmpy's ``input`` array; ``held``: as steps (each
    sample repeated at the next time), so that fmpy sees an input event there and restarts its solver."""
    p = plan(k)
    t = np.arange(0.0, p.T + AFTER + step / 2, step)
    s = p.signals(t)
    columns = [getattr(s, n) for n in names]
    rows = []
    for i in range(t.size):
        if held and i:
            rows.append((t[i], *(c[i - 1] for c in columns)))
        rows.append((t[i], *(c[i] for c in columns)))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


def residual(k: int, result) -> float:
    return metrics(plan(k), result["time"], result["tip"], result["energy"], result["f"]).residual


# ---- the truncation and the damping, in Python ---------------------------------------------------------------

def _python_run(k, modes=None, damping=0.0):
    p, model = plan(k), fd(150)
    z0 = p.start_state(model.x)
    r = simulate(model, cart_signal(p), p.T + AFTER, STEP, w0=z0["w"], w0_t=z0["w_t"], modes=modes, damping=damping)
    return r, metrics(p, r.t, r.tip, r.energy, r.f)


@pytest.mark.slow
def test_the_default_truncation_keeps_the_full_plants_residual_and_outputs():
    """The table behind ME_MODES (README): Problem 2 through the lowest ME_MODES modes, the others quasi-static,
    against all 151 modes. Without the quasi-static part, or with one mode, the clamp shear is visibly off."""
    full, full_m = _python_run(2)
    cut, cut_m = _python_run(2, ME_MODES)
    assert abs(cut_m.residual - full_m.residual) < 1e-9 * full_m.residual
    assert np.max(np.abs(cut.tip - full.tip)) < 1e-12  # m
    for name in ("tip_slope", "clamp_shear", "clamp_moment", "energy"):
        assert relative_error(getattr(cut, name), getattr(full, name)) < 1e-7, name
    one, one_m = _python_run(2, 1)
    assert relative_error(one.clamp_shear, full.clamp_shear) > 1e-4
    assert abs(one_m.residual - full_m.residual) < 1e-6 * full_m.residual  # the residual is the first mode's
    # the quasi-static part of the modes left out: without it the shear is 1.6 % off
    model = fd(150)
    omega, phi = model.modes
    gamma = phi.T @ model.relative_load
    static = phi[:, ME_MODES:] @ (gamma[ME_MODES:] / omega[ME_MODES:] ** 2)
    bare = cut.clamp_shear - (model.outputs["clamp_shear"].c @ static) * cut.f_tt
    assert relative_error(bare, full.clamp_shear) > 1e-2
    # Problem 1 starts in motion: the modes left out carry part of its start state, the tip keeps it to 1e-8 m
    full1, full1_m = _python_run(1)
    cut1, cut1_m = _python_run(1, ME_MODES)
    assert abs(cut1_m.residual - full1_m.residual) < 1e-3 * full1_m.residual
    assert np.max(np.abs(cut1.tip - full1.tip)) < 1e-8


@pytest.mark.slow
def test_python_damping_matches_radau_on_the_damped_fd_model():
    """plant.simulate(damping=zeta) against scipy's Radau on M q'' + C (q' - r f') + K q = b0 f with the modal
    damping matrix C = M Phi diag(2 zeta omega) Phi^T M (all modes): the damping acts on the deformation rate
    (Kelvin-Voigt-like), not on the rigid motion r f' with the cart."""
    model, cart, t_end, zeta = fd(10), smoothstep_cart(0.0, 0.3, 0.6), 1.2, 0.03
    omega, phi = model.modes
    M, K = model.M.toarray(), model.K.toarray()
    C = M @ phi @ np.diag(2 * zeta * omega) @ phi.T @ M
    n = model.n
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    load = np.r_[np.zeros(n), np.linalg.solve(M, model.b0)]
    load_rate = np.r_[np.zeros(n), np.linalg.solve(M, C @ model.r)]

    def rhs(t, y):
        f, f_t, _ = cart(np.array(t))
        return A @ y + load * f + load_rate * f_t

    ref = simulate(model, cart, t_end, STEP, damping=zeta)
    sol = solve_ivp(rhs, (0.0, t_end), np.r_[model.rest(0.0), np.zeros(n)], method="Radau", jac=A, rtol=1e-11,
                    atol=1e-14, t_eval=ref.t)
    assert sol.success
    tip = model.outputs["tip"](sol.y[:n].T)
    assert relative_error(ref.tip, tip) < 1e-7
    undamped = simulate(model, cart, t_end, STEP)
    assert relative_error(undamped.tip, tip) > 1e-3  # the damping is visible
    assert ref.energy[-1] < 0.9 * undamped.energy[-1]
    with pytest.raises(InputError, match="damping = 1.5"):
        simulate(model, cart, t_end, STEP, damping=1.5)
    with pytest.raises(InputError, match="modes = 0"):
        simulate(model, cart, t_end, STEP, modes=0)


# ---- the FMU: description, Co-Simulation, Model Exchange -------------------------------------------------------

@pytest.mark.slow
def test_the_modal_fmu_validates_and_declares_its_modes(fmus):
    for key, kept in (("p2", ME_MODES), ("small", 5)):
        assert validate_fmu(str(fmus[key])) == []
        md = read_model_description(fmus[key])
        assert [d.variable.derivative.name for d in md.derivatives] == states(kept)
        assert float(md.defaultExperiment.tolerance) == ME_TOLERANCE
        damping = next(v for v in md.modelVariables if v.name == "damping")
        assert (float(damping.start), float(damping.min), float(damping.max)) == (0.0, *DAMPING_RANGE)
        assert [v.name for v in md.modelVariables if v.causality == "output"] == list(OUTPUTS)


def _run_cs(inst, cart, derivatives, parameters=None, outputs=OUTPUTS):
    f, f_t, f_tt = cart
    start(inst, (f[0], f_t[0], f_tt[0]), parameters)
    in_vr, out_vr = [inst.vr[n] for n in INPUTS], [inst.vr[n] for n in outputs]
    values = [inst.getReal(out_vr)]
    for j in range(len(f) - 1):
        inst.setReal(in_vr, [f[j], f_t[j], f_tt[j]])
        inst.setRealInputDerivatives([inst.vr["f_ddot"]] * 3, [1, 2, 3], [d[j] for d in derivatives])
        inst.doStep(j * STEP, STEP)
        values.append(inst.getReal(out_vr))
    inst.terminate()
    inst.freeInstance()
    return dict(zip(outputs, np.array(values).T))


@pytest.mark.slow
@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_cs_of_the_modal_fmu_matches_the_python_truncated_plant(fmus, tmp_path, zeta):
    """Problem 2 with f'' the quintic Hermite interpolant's (as plant.simulate sees it), ME_MODES modes."""
    p = plan(2)
    grid = np.arange(0.0, p.T + 0.5 + STEP / 2, STEP)
    s = p.signals(grid)
    cart = (s.f, s.f_dot, s.f_ddot)
    spline = BPoly.from_derivatives(grid, np.c_[cart])
    derivatives = [spline.derivative(k)(grid) for k in (3, 4, 5)]
    ref = simulate(fd(150), CartSamples(grid, *cart), grid[-1], STEP, modes=ME_MODES, damping=zeta)
    got = _run_cs(instance(fmus, "p2", tmp_path), cart, derivatives, {"damping": zeta})
    for name in ("tip", "tip_slope", "clamp_moment", "energy"):
        assert relative_error(got[name], getattr(ref, name)) < TOL, name
    # a third difference of the displacements: 1/h times the moments' rounding (as for the full plant)
    assert relative_error(got["clamp_shear"], ref.clamp_shear) < 300 * TOL


@pytest.mark.slow
def test_a_damped_mode_decays_as_the_analytic_oscillator(fmus, tmp_path):
    """Started in the first mode shape with the cart held, the tip of the damped FMU (CS) follows
    A e^(-zeta omega t) (cos omega_d t + zeta/sqrt(1 - zeta^2) sin omega_d t), omega_d = omega sqrt(1 - zeta^2)."""
    model, zeta = fd(20), 0.05
    omega, phi = model.modes
    shape = 1e-3 * phi[:, 0] / abs(phi[1, 0])  # (slope, w_0, ..., w_(N-1)), tip deflection 1 mm
    values = {**start_parameters(model, np.r_[shape[1:], 0.0], np.zeros(21), shape[0], 0.0), "damping": zeta}
    s = start(instance(fmus, "small", tmp_path), (0.3, 0.0, 0.0), values)
    tip = [s.getReal([s.vr["tip"]])[0]]
    for j in range(1500):
        s.doStep(j * STEP, STEP)
        tip.append(s.getReal([s.vr["tip"]])[0])
    s.freeInstance()
    t = np.arange(1501) * STEP
    sigma = math.sqrt(1 - zeta**2)
    exact = 0.3 + shape[1] * np.exp(-zeta * omega[0] * t) * (np.cos(sigma * omega[0] * t)
                                                              + zeta / sigma * np.sin(sigma * omega[0] * t))
    assert np.max(np.abs(np.array(tip) - exact)) < 1e-9 * abs(shape[1])
    assert abs(tip[-1] - 0.3) < 0.7 * abs(shape[1])  # it did decay (e^(-zeta omega t) = 0.64 at 1.5 s)


def _start_values(model: FiniteDifferenceBeam, seed: int = 3) -> dict[str, float]:
    """A beam in motion: smooth start profiles (so that every kept mode is excited)."""
    x = model.x
    rng = np.random.default_rng(seed)
    a, b = rng.standard_normal(3), rng.standard_normal(3)
    w = sum(c * 1e-3 * np.cos((k + 0.5) * np.pi * x / model.L) for k, c in enumerate(a))
    v = sum(c * 1e-2 * np.sin((k + 1) * np.pi * x / model.L) for k, c in enumerate(b))
    return start_parameters(model, w - w[-1], v - v[-1], 0.01, -0.02)


@pytest.mark.slow
def test_me_derivatives_are_the_slope_of_the_exact_cs_step(fmus, tmp_path):
    """At the same start state and inputs, the ME derivatives equal (x(d) - x(0))/d of the CS step (exact for
    its polynomial input), extrapolated to d -> 0 (Richardson, d = 1e-6 and 5e-7): O(d^2 omega^2) ~ 1e-9."""
    values = {**_start_values(fd(20)), "damping": 0.03}
    cart0 = (0.1, 0.2, 0.7)
    n = 10

    def cs_after(d):
        s = start(instance(fmus, "small", tmp_path / str(d)), cart0, values)
        x0 = np.array(s.getReal([s.vr[v] for v in states(5)]))
        if d:
            s.doStep(0.0, d)
        x = np.array(s.getReal([s.vr[v] for v in states(5)]))
        s.freeInstance()
        return x0, x

    x0, _ = cs_after(0.0)
    slopes = [(cs_after(d)[1] - x0) / d for d in (1e-6, 5e-7)]
    extrapolated = 2 * slopes[1] - slopes[0]
    me = start(instance(fmus, "small", tmp_path, model=True), cart0, values)
    me.enterContinuousTimeMode()
    x, dx = (c_double * n)(), (c_double * n)()
    me.getContinuousStates(x, n)
    me.getDerivatives(dx, n)
    me.freeInstance()
    assert np.array_equal(np.array(x), x0)  # the same start state, projected on the modes
    assert relative_error(np.array(dx), extrapolated) < 1e-7
    # the states are the modes phi_k^T M (q - f_ref) / sqrt(M_total) in m in the frame of the last input event,
    # here the start's: the cart-frame modes (plant/fd.py's modes; signs are free)
    model = fd(20)
    omega, phi = model.modes
    w = np.array([values[f"deflection_start[{i}]"] for i in range(1, 21)])
    w_t = np.array([values[f"deflection_dot_start[{i}]"] for i in range(1, 21)])
    mass = model.M.diagonal()
    q, q_t = np.r_[values["slope_start"], w], np.r_[values["slope_dot_start"], w_t]
    scale = math.sqrt(mass[1:].sum())
    eta, eta_dot = phi[:, :5].T @ (mass * q) / scale, phi[:, :5].T @ (mass * q_t) / scale
    assert np.allclose(np.abs(x0[:5]), np.abs(eta), rtol=1e-9, atol=0.0)
    assert np.allclose(x0[:5] * x0[5:], eta * eta_dot, rtol=1e-9, atol=0.0)


@pytest.mark.slow
def test_me_outputs_are_the_cs_outputs_for_the_same_state(fmus, tmp_path):
    p = plan(2)
    cs = start(instance(fmus, "small", tmp_path), parameters={"damping": 0.02})
    in_vr = [cs.vr[name] for name in INPUTS]
    for j in range(1500):
        s = p.signals(np.array([j * STEP]))
        cs.setReal(in_vr, [s.f[0], s.f_dot[0], s.f_ddot[0]])
        cs.doStep(j * STEP, STEP)
    x = cs.getReal([cs.vr[v] for v in states(5)])
    inputs = cs.getReal(in_vr)
    outputs = cs.getReal([cs.vr[o] for o in OUTPUTS])
    cs.freeInstance()
    me = start(instance(fmus, "small", tmp_path, model=True), parameters={"damping": 0.02})
    me.enterContinuousTimeMode()
    me.setContinuousStates((c_double * 10)(*x), 10)
    me.setReal(in_vr, inputs)
    got = me.getReal([me.vr[o] for o in OUTPUTS])
    me.freeInstance()
    assert inputs[2] != 0.0 and np.max(np.abs(np.array(x))) > 1e-3
    assert np.allclose(got, outputs, rtol=1e-12, atol=0.0)


def _found_dependencies(fmus, tmp_path, J: float, node: int) -> dict[str, set[str]]:
    s = start(instance(fmus, "small", tmp_path / f"{J}-{node}", model=True), (0.1, 0.2, 0.3),
              {**_start_values(fd(20)), "J": J, "node": node, "damping": 0.03})
    s.enterContinuousTimeMode()
    names = states(5)
    n = len(names)
    ders = [f"der({v})" for v in names]
    x0 = (c_double * n)()
    s.getContinuousStates(x0, n)

    def evaluate():
        dx = (c_double * n)()
        s.getDerivatives(dx, n)
        return dict(zip(ders, dx)) | dict(zip(OUTPUTS, s.getReal([s.vr[o] for o in OUTPUTS])))

    base, found = evaluate(), {}
    for i, name in enumerate(names):
        x = (c_double * n)(*x0)
        x[i] += 0.01 * max(abs(x0[i]), 1.0)
        s.setContinuousStates(x, n)
        for unknown, value in evaluate().items():
            if abs(value - base[unknown]) > 1e-13 * max(abs(value), abs(base[unknown]), 1e-300):
                found.setdefault(unknown, set()).add(name)
        s.setContinuousStates(x0, n)
    for name, value in zip(INPUTS, (0.1, 0.2, 0.3)):
        s.setReal([s.vr[name]], [value + 1.0])  # large: the quasi-static terms in f'' are ~1e-9 m per m/s2
        for unknown, v in evaluate().items():
            if abs(v - base[unknown]) > 1e-13 * max(abs(v), abs(base[unknown]), 1e-300):
                found.setdefault(unknown, set()).add(name)
        s.setReal([s.vr[name]], [value])
    s.freeInstance()
    return found


@pytest.mark.slow
def test_the_declared_dependencies_are_the_ones_found_numerically(fmus, tmp_path):
    """Every state and input moved in Continuous-Time Mode, for J > 0 and J = 0 and every output node: the union
    is exactly what the FMU declares (ModelStructure), and what modal_dependencies says."""
    found: dict[str, set[str]] = {}
    for J in (plan(2).beam.J, 0.0):
        for node in (0, 1, 10, 19, 20):
            for unknown, knowns in _found_dependencies(fmus, tmp_path, J, node).items():
                found.setdefault(unknown, set()).update(knowns)
    md = read_model_description(fmus["small"])
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in [*md.outputs, *md.derivatives]}
    assert declared == {name: set(knowns) for name, knowns in modal_dependencies(5).items()}
    assert found == declared


@pytest.mark.slow
def test_a_damping_outside_its_declared_range_is_refused(fmus, tmp_path):
    s = instance(fmus, "small", tmp_path)
    for bad in (-0.01, 0.95, math.nan):
        rejected(s, s.setReal, [s.vr["damping"]], [bad])
    s.setReal([s.vr["damping"]], [DAMPING_RANGE[1]])  # the declared max is accepted, and runs
    start(s)
    s.doStep(0.0, 0.01)
    s.freeInstance()


def test_an_input_change_asks_for_an_event_that_moves_the_frame_and_not_the_beam(fmus, tmp_path):
    """ME: a changed f makes fmi2CompletedIntegratorStep ask for an event; there fmi2NewDiscreteStates reports
    the states changed (so the importer restarts CVode) and the states move into the frame of the cart now,
    by load_k (f - f_ref) = gamma_k / sqrt(M_total) times the cart's travel, while every output stays as it was:
    the same beam in a new frame. An unchanged input asks for nothing."""
    n = 2 * 5
    s = start(instance(fmus, "small", tmp_path, model=True), (0.1, 0.0, 0.0), _start_values(fd(20)))
    s.enterContinuousTimeMode()
    x0, x1 = (c_double * n)(), (c_double * n)()
    s.getContinuousStates(x0, n)
    assert s.completedIntegratorStep()[0] is False  # nothing moved yet
    s.setTime(0.01)
    s.setReal([s.vr["f"]], [0.35])
    assert s.completedIntegratorStep()[0] is True
    before = s.getReal([s.vr[o] for o in OUTPUTS])
    s.enterEventMode()
    needed, _, _, values_changed, _, _ = s.newDiscreteStates()
    assert values_changed and not needed
    s.enterContinuousTimeMode()
    s.getContinuousStates(x1, n)
    after = s.getReal([s.vr[o] for o in OUTPUTS])
    assert np.allclose(after, before, rtol=1e-12, atol=1e-15)
    model = fd(20)
    omega, phi = model.modes
    mass = model.M.diagonal()
    gamma = -phi[:, :5].T @ (mass * np.r_[0.0, np.ones(20)])  # -phi_k^T M r, r the rigid translation
    moved = np.array(x1)[:5] - np.array(x0)[:5]
    assert np.allclose(np.abs(moved), np.abs(gamma / math.sqrt(mass[1:].sum()) * 0.25), rtol=1e-9)
    assert s.completedIntegratorStep()[0] is False  # the event took it
    s.freeInstance()


@pytest.mark.parametrize("kw, message", [
    (dict(model_exchange="bogus"), "model_exchange = 'bogus'"),
    (dict(model_exchange="physical", me_modes=3), "only the modal Model Exchange"),
    (dict(fmi_version=3, me_modes=3), "only the modal Model Exchange"),  # FMI 3: physical (CS only)
    (dict(model_exchange="modal", me_modes=0), "me_modes = 0"),
    (dict(model_exchange="modal", me_modes=21), "me_modes = 21"),
    (dict(model_exchange="modal", fmi_version=3), "fmi_version = 3"),
])
def test_bad_model_exchange_options_are_refused_before_building(tmp_path, kw, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(")):
        export_plant_fmu(tmp_path / "p.fmu", plan(2).beam, 20, platforms="host", **kw)
    assert not (tmp_path / "p.fmu").exists()


# ---- the goal: generic integrators run Problem 2 -----------------------------------------------------------------

@pytest.fixture(scope="module")
def cs_residual(fmus):
    """Problem 2 through the default FMU's Co-Simulation in fmpy (all three inputs, held within each 1 ms step)."""
    r = simulate_fmu(fmus["p2"], fmi_type="CoSimulation", stop_time=plan(2).T + AFTER, step_size=STEP,
                     output_interval=STEP, input=plan_input(2), start_values={"f": float(plan(2).signals([0.0]).f[0])},
                     output=["tip", "energy", "f"])
    return residual(2, r)


@functools.lru_cache(maxsize=None)
def python_residual(k: int = 2) -> float:
    """The independent reference: the full FD plant (all modes), exact modal propagation in Python."""
    return _python_run(k)[1].residual


@pytest.mark.slow
def test_the_modal_cs_residual_is_the_full_plants(cs_residual):
    assert abs(cs_residual - python_residual()) < 1e-3 * python_residual()  # 3.1589e-6 m; the hold: 1e-4 of it


@pytest.mark.slow
@pytest.mark.parametrize("held", [False, True], ids=["sampled", "held"])
@pytest.mark.parametrize("wiring", WIRINGS)
def test_fmpy_cvode_at_the_default_tolerance_runs_problem_2(fmus, cs_residual, wiring, held):
    """fmpy's simulate_fmu, ME, CVode, no tolerance given (it reads the DefaultExperiment's), the plan's samples
    as fmpy takes them (sampled: set between integrator steps, where the FMU asks for an event and so a CVode
    restart; held: as steps, input events) and each wiring: the ME is driven by f, so every run finds the CS
    residual (measured: 3.15884e-6 m sampled, CS 3.15885e-6 m)."""
    p = plan(2)
    r = simulate_fmu(fmus["p2"], fmi_type="ModelExchange", solver="CVode", stop_time=p.T + AFTER,
                     output_interval=STEP, input=plan_input(2, held=held, names=WIRINGS[wiring]),
                     start_values={"f": float(p.signals([0.0]).f[0])}, output=["tip", "energy", "f"])
    ratio = residual(2, r) / cs_residual
    assert 0.5 < ratio < 2.0, ratio
    assert abs(residual(2, r) - python_residual()) < 0.1 * python_residual()


def _fmusim(fmus, tmp_path, interface, names) -> float:
    exe = checker("fmusim")
    p = plan(2)
    table = plan_input(2, names=names)
    np.savetxt(tmp_path / "in.csv", np.array(table.tolist()), delimiter=",", header=",".join(table.dtype.names),
               comments="", fmt="%.17g")
    solver = ["--solver", "cvode"] if interface == "me" else []  # fmusim's default solver is explicit Euler
    run = subprocess.run([exe, "--interface-type", interface, *solver, "--stop-time", str(p.T + AFTER), "--log-level",
                          "warning", "--start-value", "f", repr(float(table["f"][0])), "--input-file",
                          str(tmp_path / "in.csv"), "--output-interval", str(STEP),
                          *(a for name in ("tip", "energy", "f") for a in ("--output-variable", name)),
                          "--output-file", str(tmp_path / "out.csv"), str(fmus["p2"])],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    data = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True)
    assert data["time"][-1] == pytest.approx(p.T + AFTER) and np.all(np.isfinite(data["tip"]))
    return residual(2, data)


@pytest.mark.slow
@pytest.mark.parametrize("wiring", ["f", "all"])
def test_fmusim_co_simulation_finds_the_python_residual(fmus, tmp_path, wiring):
    """fmusim (Reference-FMUs v0.0.39) in CS: its master sets the sampled inputs at each 1 ms step; f alone
    (the FMU forms f'' from the samples) or all three."""
    got = _fmusim(fmus, tmp_path, "cs", WIRINGS[wiring])
    assert abs(got - python_residual()) < 1e-3 * python_residual(), got


@pytest.mark.slow
@pytest.mark.parametrize("wiring", ["f", "all"])
def test_fmusim_model_exchange_with_cvode_at_its_defaults_finds_the_cs_residual(fmus, tmp_path, cs_residual, wiring):
    """fmusim's ME with CVode at its own defaults (relative tolerance 1e-4, absolute 1e-4 times each state's
    nominal): it restarts CVode only where the FMU reports changed states, which it does at the event it asks
    for after each input change, and the declared nominals (1e-6 m) resolve the vibration (measured 0.975 of
    the CS residual; with nominals of 1 it was 2.0x)."""
    got = _fmusim(fmus, tmp_path, "me", WIRINGS[wiring])
    assert 0.5 < got / cs_residual < 2.0, got
    assert abs(got - python_residual()) < 0.1 * python_residual(), got


# ---- the wirings a tool user tries: one plant whatever the master connects ------------------------------------

@functools.lru_cache(maxsize=None)
def cart_derivatives(k: int = 2) -> tuple[np.ndarray, list[np.ndarray]]:
    """Problem k's grid to T + AFTER and f, f', ..., f^(5) on it from the series (what a planner FMU outputs)."""
    p = plan(k)
    t = np.arange(0.0, p.T + AFTER + STEP / 2, STEP)
    P = p.flat_output(t, 2 * p.N + 5)
    c = np.array([float(v) / p.T ** (2 * l) for l, v in enumerate(p.coefficients.input[: p.N + 1])])
    return t, [(c[:, None] * P[j::2][: p.N + 1]).sum(axis=0) / p.T**j for j in range(6)]


ORDER = {"f": 0, "f_dot": 1, "f_ddot": 2}


def run_wired(inst, names, derivatives: bool, scale=None, k: int = 2):
    """Co-Simulation of Problem k, the master setting only ``names`` (and, with ``derivatives``, their
    derivatives of order 1..3) at each step; ``scale``: a factor per input (a wrong unit). Returns the residual
    and the instance's log."""
    t, d = cart_derivatives(k)
    scale = scale or {}
    vr = [inst.vr[n] for n in names]
    inst.setupExperiment(startTime=0.0)
    inst.enterInitializationMode()
    inst.setReal(vr, [scale.get(n, 1.0) * d[ORDER[n]][0] for n in names])
    inst.exitInitializationMode()
    out_vr = [inst.vr[n] for n in ("tip", "energy", "f")]
    rows = [inst.getReal(out_vr)]
    for j in range(t.size - 1):
        inst.setReal(vr, [scale.get(n, 1.0) * d[ORDER[n]][j] for n in names])
        if derivatives:
            for n in names:
                inst.setRealInputDerivatives([inst.vr[n]] * 3, [1, 2, 3], [d[ORDER[n] + o][j] for o in (1, 2, 3)])
        inst.doStep(t[j], STEP)
        rows.append(inst.getReal(out_vr))
    tip, energy, f = np.array(rows).T
    return metrics(plan(k), t, tip, energy, f).residual


@pytest.mark.slow
@pytest.mark.parametrize("derivatives", [False, True], ids=["samples", "derivatives"])
@pytest.mark.parametrize("wiring", WIRINGS)
def test_every_wiring_gives_the_python_residual_in_co_simulation(fmus, tmp_path, wiring, derivatives):
    """f alone, f and f_ddot, all three; with and without input derivatives (FMI 2 CS, the default FMU): the
    residual of Problem 2 is the full Python plant's, and nothing is logged above OK. Measured, against
    3.15885e-6 m: without derivatives 3.1591e-6 (f alone, f'' from the samples' cubic) and 3.1588e-6 m (f_ddot
    held within a step); with derivatives 6e-6 of it off for f alone (its derivatives reach the third: f'' is
    linear within a step) and 3e-7 of it where f_ddot's reach the fifth."""
    inst = instance(fmus, "p2", tmp_path)
    got = run_wired(inst, WIRINGS[wiring], derivatives)
    assert not [e for e in inst.log if e.status > 0], inst.log[-3:]
    inst.freeInstance()
    tol = 1e-3 if not derivatives else 1e-4 if wiring == "f" else 1e-6
    assert abs(got - python_residual()) < tol * python_residual(), got


@pytest.mark.slow
@pytest.mark.parametrize("names, scale, culprit", [
    (("f", "f_ddot"), {"f_ddot": 1e3}, "f_ddot"),          # f_ddot in mm/s2
    (("f", "f_dot", "f_ddot"), {"f_dot": 1e3}, "f_dot"),   # f_dot in mm/s
    (("f", "f_ddot"), {"f": 1e3}, "f_ddot"),               # f in mm
    (("f", "f_ddot"), {"f": 0.0}, "f_ddot"),               # f connected to a source that stands still
    (("f", "f_ddot"), {"f_ddot": 0.0}, "f_ddot"),          # f_ddot connected to a source that gives zeros
], ids=["f_ddot-mm", "f_dot-mm", "f-mm", "f-frozen", "f_ddot-zero"])
def test_inputs_that_contradict_each_other_are_refused_with_a_message(fmus, tmp_path, names, scale, culprit):
    """The same plant would otherwise follow one input and report another: the step is refused (error, one-line
    message naming the input) during the move, and every output read before it was finite."""
    inst = instance(fmus, "p2", tmp_path)
    with pytest.raises(FMICallException):
        run_wired(inst, names, False, scale)
    errors = [e.message for e in inst.log if e.status == 3]
    assert errors and f"{culprit} = " in errors[0] and "disagrees with the samples of f" in errors[0], errors
    assert "\n" not in errors[0]
    t = float(errors[0].split("at t = ")[1].split(":")[0])
    assert 0.0 < t < plan(2).T, errors[0]
    inst.freeInstance()


@pytest.mark.slow
def test_me_of_every_wiring_is_the_same_plant(fmus, tmp_path):
    """ME is driven by f: f_dot only adds the cart-frame kinetic energy (and damping), f_ddot the quasi-static
    part of the modes left out and the clamp shear's inertia term. Derivatives equal across wirings."""
    p, n = plan(2), 2 * ME_MODES
    t = 1.2
    s = p.signals([t])
    derivatives = []
    for names in WIRINGS.values():
        me = start(instance(fmus, "p2", tmp_path, model=True))
        me.enterContinuousTimeMode()
        me.setTime(t)
        me.setReal([me.vr[m] for m in names], [float(getattr(s, m)[0]) for m in names])
        dx = (c_double * n)()
        me.getDerivatives(dx, n)
        derivatives.append(np.array(dx))
        me.freeInstance()
    assert all(np.array_equal(d, derivatives[0]) for d in derivatives) and np.max(np.abs(derivatives[0])) > 0


# ---- the project's FMI fuzzer on the modal plant ----------------------------------------------------------------

FUZZ_SEQUENCES, FUZZ_SEED = 2000, 2026
GRAVE = ("non-finite", "silent error", "reset refused")  # as tests/test_fmi_fuzz.py


@pytest.mark.slow
@pytest.mark.parametrize("interface", ["cs", "me"])
def test_the_fuzzer_finds_no_crash_no_non_finite_ok_and_no_state_table_departure(fmus, interface):
    """tests/fmi_fuzz.py (illegal call orders, NaN/Inf/huge values, bad steps, corrupted states) on the small
    modal plant, both interfaces, 2,000 sequences with a fixed seed."""
    import json
    import sys

    fuzzer = Path(__file__).parent / "fmi_fuzz.py"
    run = subprocess.run([sys.executable, str(fuzzer), str(fmus["small"]), "--interface", interface, "--sequences",
                          str(FUZZ_SEQUENCES), "--seed", str(FUZZ_SEED)], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, f"the FMU crashed the process ({run.returncode}):\n{run.stderr[-3000:]}"
    result = json.loads(run.stdout.strip().splitlines()[-1])
    counts = result["counts"]
    assert counts["sequences"] == FUZZ_SEQUENCES and counts["calls"] > 15 * FUZZ_SEQUENCES, counts
    grave = {kind: n for kind, n in result["by_kind"].items() if kind in GRAVE}
    assert not grave, (grave, result["violations"])
    assert counts["violations"] == 0, (result["by_kind"], result["violations"])


@pytest.mark.slow
@pytest.mark.parametrize("wiring", ["f", "all"])
def test_tiny_steps_of_a_master_are_no_contradiction(fmus, tmp_path, wiring):
    """50 steps of 1e-15 s in the middle of the move (an event iteration of a master): the second differences
    of f are then rounding, of the order eps |f| / h^2 = 1e13 m/s2, which the consistency check allows for
    (without the allowance it refuses the step); f alone: a step start that close replaces the last sample
    (its differences would be noise). The residual is unchanged."""
    p = plan(2)
    tiny = 1.0 + 1e-15 * np.arange(51)
    times = np.r_[np.arange(0.0, 1.0, STEP), tiny, np.arange(1.0 + STEP, p.T + AFTER, STEP)]
    s = p.signals(times)
    names = WIRINGS[wiring]
    inst = start(instance(fmus, "p2", tmp_path), (s.f[0], 0.0, 0.0))
    vr = [inst.vr[n] for n in (*INPUTS, "tip", "energy")]
    rows = []
    for j in range(times.size - 1):
        inst.setReal([inst.vr[n] for n in names], [float(getattr(s, n)[j]) for n in names])
        inst.doStep(times[j], times[j + 1] - times[j])
        rows.append(inst.getReal(vr))
    inst.freeInstance()
    f, _, _, tip, energy = np.array(rows).T
    got = metrics(p, times[1:], tip, energy, f).residual
    assert abs(got - python_residual()) < 1e-3 * python_residual(), got

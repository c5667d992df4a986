"""A tabulated beam (a CSV profile) through the FMUs (issue 25): the planner FMU co-simulated with the plant FMU
is the Python FD plant to 1e-10 m, with and without a mid-span attachment (tests/test_axis_fmu.py: stepped)."""

import numpy as np
import pytest

from flatbeam.fmu_planner.fmu import build_planner_fmu
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.cosim import cosimulate
from flatbeam.integration.scenario import run_python_plant
from flatbeam.integration.system import CONNECTIONS, RECORD
from flatbeam.plant import FiniteDifferenceBeam
from flatbeam.plant.fmu import build_plant_fmu, start_parameters
from flatbeam.plant.simulate import initial_state
from flatbeam.symbolic.beam import Beam

pytestmark = [pytest.mark.fmu]

#: a measured profile: piecewise linear between the rows, two segments (the exact route on each)
TABLE = "x,rho,EI\n# tip to clamp\n0,0.11,0.297\n0.2,0.15,0.4\n0.5,0.22,0.6\n"
TIP = {"m": "0.402", "J": "1.9e-4"}
MID_SPAN = {"at": "0.25", "m": "0.05", "J": "0"}  # node 20 of n = 40
N = 40


def tabulated(folder, masses=()):
    (folder / "profile.csv").write_text(TABLE)
    return Beam.from_mapping({**TIP, "table": "profile.csv", "mass": list(masses)}, base=folder)


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    """The plant FMU exported from the tabulated beam with the mid-span mass (its attachment_m[1] as start value)."""
    folder = tmp_path_factory.mktemp("axis2")
    model = FiniteDifferenceBeam(tabulated(folder, [MID_SPAN]), N)
    return folder, build_plant_fmu(model, folder / "plant.fmu", 2, platforms="host", model_exchange="physical")


@pytest.mark.parametrize("attached", [False, True], ids=["tabulated", "tabulated_with_mid_span_mass"])
def test_planner_and_plant_fmus_reproduce_the_python_fd_plant_of_a_tabulated_beam(plant_fmu, attached):
    """Problem 2's move planned for the beam itself (with the mass when it has one), through the planner FMU
    and the plant FMU (the mass set to 0 for the plain tabulated beam), against the Python FD plant."""
    folder, plant = plant_fmu
    beam = tabulated(folder, [MID_SPAN] if attached else [])
    model = FiniteDifferenceBeam(beam, N)
    assert model.n_intervals == N and np.abs(model.x - 0.2).min() < 1e-15  # the table's breakpoint is a node
    plan = make_plan(beam, problem(2)[1])
    planner = build_planner_fmu(plan, folder / f"planner_{attached}.fmu", 2, platforms="host")
    parameters = {} if attached else {"attachment_m[1]": 0.0}
    result = cosimulate(planner, plant, plan.T + 1.0, 1e-3, connections=CONNECTIONS, record=RECORD,
                        plant_parameters=parameters)
    ref, ref_metrics = run_python_plant(plan, model, after=1.0)
    assert np.abs(result["plant.tip"] - ref.tip).max() <= 1e-10
    assert np.abs(result["plant.tip"]).max() > 0.3  # the move itself, not a beam at rest
    # the plan fits the beam the plant carries: only the FD plant's own O(h^2) residual is left
    assert ref_metrics.residual < 1e-3, ref_metrics


# -- attached rotary inertias: the plant FMU gives each its own slope coordinate, as plant/fd.py does ----------

STEPPED = ("0.5", "0.402", "1.9e-4", [("0.25", "0.11", "0.297"), ("0.5", "0.22", "0.6")])
#: a point mass with a rotary inertia at x = 0.1 (node 8), one at x = 0.3 (node 24), off the step at x = 0.25
ROTARY = [("0.1", "0.05", "1e-5"), ("0.3", "0.02", "2e-5")]


@pytest.fixture(scope="module")
def rotary_fmus(tmp_path_factory):
    """Problem 2 planned for the stepped beam with the two attachments, its planner FMU and the plant FMU (n = 40)."""
    from tests.test_axis_plants import segmented

    folder = tmp_path_factory.mktemp("rotary")
    beam = segmented(*STEPPED, masses=ROTARY)
    model = FiniteDifferenceBeam(beam, N)
    plan = make_plan(beam, problem(2)[1])
    return model, plan, build_planner_fmu(plan, folder / "planner.fmu", 2, platforms="host"), \
        build_plant_fmu(model, folder / "plant.fmu", 2, platforms="host", model_exchange="physical")


@pytest.mark.parametrize("k", [2, 1], ids=["problem2", "problem1_deflected_start"])
def test_planner_and_plant_fmus_reproduce_the_python_fd_plant_with_attached_inertias(rotary_fmus, k, tmp_path):
    """The co-simulation against the Python FD plant, whose attachments have their slope coordinates (two more
    than the plain beam's); the inertias matter: without them the same FD plant moves by far more than 1e-10.
    Problem 1 starts deflected and moving: the attachments' start slopes (attachment_slope_start) are the FD
    plant's (from the node values)."""
    from tests.test_axis_plants import segmented

    model, plan, planner, plant = rotary_fmus
    if k == 1:
        plan = make_plan(model.beam, problem(1)[1])
        planner = build_planner_fmu(plan, tmp_path / "planner1.fmu", 2, platforms="host")
    assert model.n == model.n_intervals + 1 + len(ROTARY)
    # the start state the Python FD plant takes from the node values (slopes by its stencil, tip's included)
    state, s0 = plan.start_state(model.x), plan.signals([0.0])
    q0, q0_t = initial_state(model, state["w"], state["w_t"], s0.f[0], s0.f_dot[0])
    start = start_parameters(model, state["w"], state["w_t"], q0[0], q0_t[0])
    assert [start[f"attachment_slope_start[{k}]"] for k in (1, 2)] == list(q0[-2:])
    result = cosimulate(planner, plant, plan.T + 1.0, 1e-3, connections=CONNECTIONS, record=RECORD,
                        plant_parameters=start)
    ref, ref_metrics = run_python_plant(plan, model, after=1.0)
    assert np.abs(result["plant.tip"] - ref.tip).max() <= 1e-10
    for name in ("tip_slope", "clamp_moment", "clamp_shear", "energy"):
        want = getattr(ref, name)
        assert np.abs(result[f"plant.{name}"] - want).max() <= 1e-9 * np.abs(want).max(), name
    assert ref_metrics.residual < 1e-3, ref_metrics  # the plan fits: the FD plant's own O(h^2) residual
    without = FiniteDifferenceBeam(segmented(*STEPPED, masses=[(a, m, "0") for a, m, _ in ROTARY]), N)
    assert np.abs(run_python_plant(plan, without, after=1.0)[0].tip - ref.tip).max() > 1e-7


def test_model_exchange_derivatives_with_attached_inertias_are_the_python_models(rotary_fmus, tmp_path):
    """The physical ME states (slope, w, slope_dot, w_dot, attachment_slope, attachment_slope_dot) at a random
    state: the derivatives are plant/fd.py's -M^-1 G^T W G u, the energy its energy."""
    from ctypes import c_double

    from tests.fmi_harness import slave2

    model, _, _, plant = rotary_fmus
    n, A = model.n_intervals, len(ROTARY)
    rng = np.random.default_rng(25)
    f = 0.4
    q = np.r_[0.0, np.full(n, f), np.zeros(A)] + 1e-3 * rng.standard_normal(model.n)
    q_t = rng.standard_normal(model.n)
    me = slave2(plant, tmp_path / "me", model=True, name="plant")
    me.setupExperiment(startTime=0.0)
    me.enterInitializationMode()
    me.setReal([me.vr["f"]], [f])
    me.exitInitializationMode()
    me.enterContinuousTimeMode()
    # the FMU's state vector: (slope, w[1..n], slope_dot, w_dot[1..n], attachment_slope[1..A], ..._dot[1..A])
    x = np.r_[q[: n + 1], q_t[: n + 1], q[n + 1:], q_t[n + 1:]]
    dx = (c_double * x.size)()
    me.setContinuousStates((c_double * x.size)(*x), x.size)
    me.getDerivatives(dx, x.size)
    dx = np.array(dx)
    u = q - model.r * f
    want = -(model.G.T @ (model.strain_weights * (model.G @ u))) / model.M.diagonal()
    assert np.array_equal(np.r_[dx[: n + 1], dx[2 * n + 2: 2 * n + 2 + A]], q_t)
    got = np.r_[dx[n + 1: 2 * n + 2], dx[2 * n + 2 + A:]]
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert np.abs(want[n + 1:]).max() > 1e-3 * np.abs(want).max()  # the attachment slopes do move
    assert me.getReal([me.vr["energy"]])[0] == pytest.approx(float(model.energy(q, q_t, f, 0.0)), rel=1e-12)
    me.terminate()
    me.freeInstance()


def test_the_declared_dependencies_cover_an_attachment_on_any_node(rotary_fmus, tmp_path):
    """Physical ME, the first attachment (m and J) moved over every interior node: each state and input perturbed,
    what changes is declared (ModelStructure), and the slope's acceleration needs every node and f, as declared."""
    import math
    from ctypes import c_double

    from fmpy import read_model_description

    from tests.fmi_harness import slave2
    from tests.test_conformance import _changed, _declared

    _, _, _, plant = rotary_fmus
    md = read_model_description(plant)
    states = [u.variable.derivative.name for u in md.derivatives]
    ders = [u.variable.name for u in md.derivatives]
    outputs = ["tip", "tip_slope", "clamp_shear", "clamp_moment", "energy"]
    inputs = {"f": 0.1, "f_dot": 0.2, "f_ddot": 0.3}
    found: dict[str, set[str]] = {}
    for node in range(1, N):
        s = slave2(plant, tmp_path / "deps", model=True, name="plant")
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setInteger([s.vr["attachment_node[1]"]], [node])
        start = {"slope_start": 0.01, "slope_dot_start": -0.02, "attachment_slope_start[1]": 0.02,
                 "attachment_slope_dot_start[1]": 0.03, "attachment_slope_start[2]": -0.01,
                 "attachment_slope_dot_start[2]": 0.04, **inputs}
        for i in range(1, N + 1):
            start[f"deflection_start[{i}]"] = 1e-3 * math.sin(i)
            start[f"deflection_dot_start[{i}]"] = 1e-2 * math.cos(i)
        for name, value in start.items():
            s.setReal([s.vr[name]], [value])
        s.exitInitializationMode()
        s.enterContinuousTimeMode()
        n = len(states)
        x0 = (c_double * n)()
        s.getContinuousStates(x0, n)

        def evaluate():
            dx = (c_double * n)()
            s.getDerivatives(dx, n)
            return dict(zip(ders, dx)) | dict(zip(outputs, s.getReal([s.vr[o] for o in outputs])))

        base = evaluate()
        for i, state in enumerate(states):
            x = (c_double * n)(*x0)
            x[i] += 1e-2 * max(abs(x0[i]), 1e-2)
            s.setContinuousStates(x, n)
            for name, value in evaluate().items():
                if _changed(value, base[name]):
                    found.setdefault(name, set()).add(state)
            s.setContinuousStates(x0, n)
        for name, value in inputs.items():
            s.setReal([s.vr[name]], [value + 1e-2])
            for unknown, got in evaluate().items():
                if _changed(got, base[unknown]):
                    found.setdefault(unknown, set()).add(name)
            s.setReal([s.vr[name]], [value])
        s.terminate()
        s.freeInstance()
    declared = _declared(plant, "outputs") | _declared(plant, "derivatives")
    extra = {u: sorted(k - declared[u]) for u, k in found.items() if k - declared[u]}
    assert not extra, extra  # found but not declared
    slope = "der(attachment_slope_dot[1])"
    assert found[slope] == declared[slope] == {*(f"w[{j}]" for j in range(1, N + 1)), "f", "attachment_slope[1]"}
    assert "attachment_slope[1]" in found["clamp_shear"] and "attachment_slope[1]" in found["der(w_dot[1])"]

"""The plant FMU's O(n) Co-Simulation step: outputs from rows on the modal state, the physical state
rebuilt (O(n^2)) only when a state is read, checked against the Python model's output rows applied
to that rebuilt state; and the toolkit's undo log and non-finite checks that replaced the ModelData
copy per set call and the scan of all states per step."""
from __future__ import annotations

import functools

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.plant import FiniteDifferenceBeam
from flatbeam.plant.fmu.export import INPUTS, OUTPUTS, export_plant_fmu
from flatbeam.plant.model import OUTPUT_NAMES
from flatbeam.symbolic.beam import Beam

pytestmark = pytest.mark.fmu

N = 40  # a coarse mesh keeps the build and the dense reads cheap; the code paths are the same
STEP = 1e-3


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plant_modal")
    fmu = export_plant_fmu(folder / "plant.fmu", Beam.experiment(), n_intervals=N, platforms="host",
                           model_exchange="physical")  # the full plant's modal CS (the modal plant: test_plant_me)
    return fmu, extract(fmu, folder / "unzipped")


def slave(unzipped):
    fmu, folder = unzipped
    md = read_model_description(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)
    s.vr = {v.name: v.valueReference for v in md.modelVariables}
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


@functools.lru_cache(maxsize=None)
def plan_inputs(steps: int):
    plan = make_plan(*problem(2))
    t = np.arange(steps + 1) * STEP
    sig = plan.signals(t)
    return np.stack([sig.f, sig.f_dot, sig.f_ddot], axis=1)


def test_outputs_agree_with_the_python_rows_on_the_rebuilt_state(unzipped):
    """Each step: the outputs (rows on Re z, energy |z|^2/2), then the states, which rebuild the
    physical coordinates q = Phi Re(z)/omega + r f densely; the Python model's output rows on those
    q must give the same outputs to 1e-12 of each signal's largest value."""
    model = FiniteDifferenceBeam(Beam.experiment(), N)
    s = slave(unzipped)
    u = plan_inputs(3000)
    in_vr = [s.vr[k] for k in INPUTS]
    out_vr = [s.vr[k] for k in OUTPUTS]
    q_vr = [s.vr["slope"]] + [s.vr[f"w[{i}]"] for i in range(1, N + 1)]
    qt_vr = [s.vr["slope_dot"]] + [s.vr[f"w_dot[{i}]"] for i in range(1, N + 1)]
    got, want, rounding = [], [], {name: 0.0 for name in ("clamp_shear", "clamp_moment")}
    for n in range(0, 3000, 7):  # every 7th step read densely, the others not at all
        s.setReal(in_vr, list(u[n]))
        s.doStep(currentCommunicationPoint=n * STEP, communicationStepSize=STEP)
        for _ in range(6):  # six steps whose states are never rebuilt
            n += 1
            s.setReal(in_vr, list(u[n]))
            s.doStep(currentCommunicationPoint=n * STEP, communicationStepSize=STEP)
        outputs = s.getReal(out_vr)  # read before the states: the O(n) path
        q, q_t = np.array(s.getReal(q_vr)), np.array(s.getReal(qt_vr))
        f, f_t, f_tt = s.getReal(in_vr)  # the inputs as extrapolated to the step end
        assert s.getReal(out_vr) == outputs  # reading the states does not change the outputs
        rows = model.outputs
        node = N // 2
        want.append([rows["tip"](q, f, f_tt), rows["tip_slope"](q, f, f_tt), model.node_output(node)(q, f, f_tt),
                     rows["clamp_shear"](q, f, f_tt), rows["clamp_moment"](q, f, f_tt),
                     model.energy(q, q_t, f, f_t)])
        got.append(outputs)
        # the states are absolute (w = u + f): their own rounding, eps |q|, through the rows of the
        # clamp's differences
        for name in rounding:
            rounding[name] = max(rounding[name], np.finfo(float).eps * np.abs(rows[name].c) @ np.abs(q))
        if n + 7 >= 3000:
            break
    s.terminate()
    s.freeInstance()
    got, want = np.array(got), np.array(want)
    assert OUTPUTS == ("tip", "tip_slope", "w_node", "clamp_shear", "clamp_moment", "energy")
    assert "clamp_shear" in OUTPUT_NAMES
    scale = np.max(np.abs(want), axis=0)
    error = np.max(np.abs(got - want), axis=0) / scale
    for name, e, size in zip(OUTPUTS, error, scale):
        # the moment and the shear are second and third differences of the displacements: the
        # reference computed from the rounded absolute states carries that rounding, amplified
        # by 1/h^2 and 1/h^3 (the FMU works on the cart-frame u)
        tol = max(1e-12, 4 * rounding.get(name, 0.0) / size)
        assert e < tol, (name, e, tol)
    assert scale[0] > 1e-3  # the plan moves the beam


def test_a_rejected_set_call_is_undone_slot_by_slot(unzipped):
    s = slave(unzipped)
    vr = s.vr
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=STEP)
    before = s.getReal([vr["f"], vr["f_dot"], vr["dt"]])
    # a good value, the same slot twice, then one out of range: all of the call is undone
    with pytest.raises(FMICallException):
        s.setReal([vr["f"], vr["dt"], vr["dt"], vr["f_dot"], vr["dt"]], [0.5, 2e-3, 3e-3, 1.0, -1.0])
    assert s.getReal([vr["f"], vr["f_dot"], vr["dt"]]) == before
    # in range but rejected by model_check (dt must be > 0): undone too
    with pytest.raises(FMICallException):
        s.setReal([vr["f"], vr["dt"]], [0.25, 0.0])
    assert s.getReal([vr["f"], vr["f_dot"], vr["dt"]]) == before
    # an accepted call sticks, and the undo log starts empty again for the next one
    s.setReal([vr["f"], vr["dt"]], [0.25, 5e-4])
    assert s.getReal([vr["f"], vr["dt"]]) == [0.25, 5e-4]
    with pytest.raises(FMICallException):
        s.setReal([vr["f"]], [float("nan")])
    assert s.getReal([vr["f"], vr["dt"]]) == [0.25, 5e-4]
    s.terminate()
    s.freeInstance()


def test_a_step_to_non_finite_outputs_fails(unzipped):
    """The step checks the outputs it produces (not every state): an overflowing drive is an error."""
    s = slave(unzipped)
    s.setReal([s.vr["f_ddot"]], [1e308])
    with pytest.raises(FMICallException) as e:
        for n in range(20):
            s.doStep(currentCommunicationPoint=n * STEP, communicationStepSize=STEP)
    assert e.value.status == 3
    s.freeInstance()

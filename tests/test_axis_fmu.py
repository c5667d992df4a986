"""The plant FMU and the Modelica export of segmented beams: nodal parameters carry steps and point masses."""

import numpy as np
import pytest

from flatbeam.common.errors import InputError
from flatbeam.fmu_planner.fmu import build_planner_fmu
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.cosim import cosimulate
from flatbeam.integration.scenario import run_python_plant
from flatbeam.integration.system import CONNECTIONS, RECORD
from flatbeam.plant import FiniteDifferenceBeam
from flatbeam.plant.fmu import build_plant_fmu
from flatbeam.plant.modelica import modelica_text
from flatbeam.plant.modelica_text import array
from tests.test_axis_plants import StandIn

pytestmark = [pytest.mark.fmu]

STEPPED_WITH_MASS = StandIn("0.5", "0.402", "1.9e-4", [("0.25", "0.11", "0.297"), ("0.5", "0.22", "0.6")],
                            masses=[("0.1", "0.05", "0")])


def test_planner_and_plant_fmus_reproduce_the_python_fd_plant_of_a_stepped_beam(tmp_path):
    plan = make_plan(*problem(2))
    model = FiniteDifferenceBeam(STEPPED_WITH_MASS, 40)
    planner = build_planner_fmu(plan, tmp_path / "planner.fmu", 2, platforms="host")
    plant = build_plant_fmu(model, tmp_path / "plant.fmu", 2, platforms="host", model_exchange="physical")
    result = cosimulate(planner, plant, plan.T + 1.0, 1e-3, connections=CONNECTIONS, record=RECORD)
    ref, _ = run_python_plant(plan, model, after=1.0)
    assert np.abs(ref.tip).max() > 1e-3  # the plan is the plain beam's: this beam vibrates
    assert np.abs(result["plant.tip"] - ref.tip).max() <= 1e-10


def test_an_attached_rotary_inertia_is_refused_by_the_nodal_exports(tmp_path):
    beam = StandIn("0.5", "0.402", "0", [("0.5", "0.11", "0.297")], masses=[("0.2", "0.05", "1e-5")])
    model = FiniteDifferenceBeam(beam, 20)
    with pytest.raises(InputError, match=r"^beam.mass\[1\].J = 1e-05: the plant FMU .* allowed: J = 0"):
        build_plant_fmu(model, tmp_path / "plant.fmu", 2, platforms="host")
    assert not (tmp_path / "plant.fmu").exists()
    with pytest.raises(InputError, match=r"^beam.mass\[1\].J = 1e-05: the Modelica export"):
        modelica_text(beam, 20)


def test_the_modelica_export_carries_the_node_values():
    model = FiniteDifferenceBeam(STEPPED_WITH_MASS, 20)
    text = modelica_text(STEPPED_WITH_MASS, 20)
    i = 4  # x = 0.1: the attached mass, 0.05 kg on h = 0.025 m adds 2 kg/m
    assert model.node_rho[i] == pytest.approx(0.11 + 2.0, rel=1e-15)
    assert model.node_EI[10] == pytest.approx(2 * 0.297 * 0.6 / (0.297 + 0.6), rel=1e-15)
    assert array(model.node_rho) in text and array(model.node_EI) in text

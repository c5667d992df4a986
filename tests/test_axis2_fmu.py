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
from flatbeam.plant.fmu import build_plant_fmu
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

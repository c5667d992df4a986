"""The plant FMU and the Modelica export of segmented beams: nodal parameters carry steps and point masses."""

import json
import subprocess
import sys
from pathlib import Path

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
from flatbeam.plant.fmu.export import plant_table
from flatbeam.plant.modelica import modelica_text
from flatbeam.plant.modelica_text import array
from tests.test_axis_plants import segmented

pytestmark = [pytest.mark.fmu]

STEPPED_SPEC = ("0.5", "0.402", "1.9e-4", [("0.25", "0.11", "0.297"), ("0.5", "0.22", "0.6")])
STEPPED = segmented(*STEPPED_SPEC)
STEPPED_WITH_MASS = segmented(*STEPPED_SPEC, masses=[("0.1", "0.05", "0")])


@pytest.fixture(scope="module")
def stepped_fmus(tmp_path_factory):
    """Problem 2's move planned for the stepped beam, its planner FMU and the stepped beam's plant FMU (n = 40)."""
    folder = tmp_path_factory.mktemp("axis")
    plan = make_plan(STEPPED, problem(2)[1])
    model = FiniteDifferenceBeam(segmented(*STEPPED_SPEC, masses=[("0.45", "0", "0")]), 40)  # one slot, empty
    return plan, build_planner_fmu(plan, folder / "planner.fmu", 2, platforms="host"), \
        build_plant_fmu(model, folder / "plant.fmu", 2, platforms="host", model_exchange="physical")


@pytest.mark.parametrize("masses", [[], [("0.1", "0.05", "0")]], ids=["stepped", "stepped_with_mass"])
def test_planner_and_plant_fmus_reproduce_the_python_fd_plant_of_a_stepped_beam(stepped_fmus, masses):
    """The plant FMU of the stepped beam with one attachment of mass 0; the attached mass at x = 0.1 (node 8)
    enters as its parameters, against the Python FD plant of the beam with the [[beam.mass]]."""
    plan, planner, plant = stepped_fmus
    model = FiniteDifferenceBeam(segmented(*STEPPED_SPEC, masses=masses), 40)
    parameters = {"attachment_m[1]": 0.05, "attachment_node[1]": 8} if masses else {}
    result = cosimulate(planner, plant, plan.T + 1.0, 1e-3, connections=CONNECTIONS, record=RECORD,
                        plant_parameters=parameters)
    ref, ref_metrics = run_python_plant(plan, model, after=1.0)
    assert np.abs(result["plant.tip"] - ref.tip).max() <= 1e-10
    # the FD plant's own O(h^2) residual without the mass; the mass (not in the plan) leaves millimetres
    assert (ref_metrics.residual < 1e-3) == (not masses), ref_metrics.residual


def test_the_plant_fmu_declares_the_attached_masses():
    model = FiniteDifferenceBeam(STEPPED_WITH_MASS, 40)
    table = plant_table(model, 2, model_exchange="physical")
    assert table["attachment_m[1]"].start == 0.05 and table["attachment_node[1]"].start == 8
    assert table["rho[9]"].start == 0.11 and table["rho[21]"].start == pytest.approx(0.165, rel=1e-15)
    plain = plant_table(FiniteDifferenceBeam(STEPPED, 40), 2, model_exchange="physical")
    assert not [v for v in plain.variables if v.name.startswith("attachment")]  # a plain beam's FMU as before


def test_an_attached_rotary_inertia_on_a_segment_boundary_is_refused_by_the_nodal_exports(tmp_path):
    """The plant FMU's and the Modelica export's EI[i] is one value per node; the slope coordinate of a rotary
    inertia there needs both sides' EI (plant/fd.py's _split_rows)."""
    beam = segmented(*STEPPED_SPEC, masses=[("0.25", "0.05", "1e-5")])
    model = FiniteDifferenceBeam(beam, 20)
    with pytest.raises(InputError, match=r"^beam.mass\[1\].J = 1e-05 at x = 0.25 m, a segment boundary: the plant "
                                         r"FMU .* allowed: J = 0 there"):
        build_plant_fmu(model, tmp_path / "plant.fmu", 2, platforms="host")
    assert not (tmp_path / "plant.fmu").exists()
    with pytest.raises(InputError, match=r"^beam.mass\[1\].J = 1e-05 at x = 0.25 m, a segment boundary: the Modelica "
                                         r"export carries one EI per node"):
        modelica_text(beam, 20)
    plant_table(FiniteDifferenceBeam(segmented(*STEPPED_SPEC, masses=[("0.25", "0.05", "0")]), 20), 2)  # J = 0: fine


def test_the_modelica_export_carries_the_node_values():
    model = FiniteDifferenceBeam(STEPPED_WITH_MASS, 20)
    text = modelica_text(STEPPED_WITH_MASS, 20)
    i = 4  # x = 0.1: the attached mass, 0.05 kg on h = 0.025 m adds 2 kg/m
    rho, EI = model.nodal_parameters("the Modelica export")
    assert rho[i] == pytest.approx(0.11 + 2.0, rel=1e-15) and model.point_masses()[i] == 0.05
    assert rho[10] == pytest.approx((0.11 + 0.22) / 2, rel=1e-15)
    assert EI[10] == pytest.approx(2 * 0.297 * 0.6 / (0.297 + 0.6), rel=1e-15)
    assert array(rho) in text and array(EI) in text


@pytest.mark.parametrize("version, interface, form", [(2, "cs", "physical"), (2, "me", "physical"),
                                                     (3, "cs", "physical"), (2, "me", "modal")])
def test_random_call_sequences_on_a_plant_with_attachments_never_crash(tmp_path, version, interface, form):
    """tests/fmi_fuzz.py (random calls, values at and beyond the bounds, the new attachment_* parameters
    among them) on the plant FMU of a stepped beam with two attached masses, one with a rotary inertia."""
    beam = segmented(*STEPPED_SPEC, masses=[("0.1", "0.05", "1e-5"), ("0.3", "0.02", "0")])  # a slope coordinate
    fmu = build_plant_fmu(FiniteDifferenceBeam(beam, 20), tmp_path / "plant.fmu", version, platforms="host",
                          model_exchange=form)
    run = subprocess.run([sys.executable, str(Path(__file__).with_name("fmi_fuzz.py")), str(fmu), "--interface",
                          interface, "--sequences", "200", "--seed", "25"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["violations"] == [] and result["counts"]["bound sets"] > 50, result["counts"]


@pytest.mark.parametrize("swept, J1", [({"m1": [0.08]}, "0"), ({"m1": [0.08], "J1": [2e-5]}, "2e-5")],
                         ids=["mass", "mass_and_inertia"])
def test_a_sweep_of_an_attached_mass_on_the_plant_fmu_is_the_python_fd_plant(tmp_path, swept, J1):
    """kind = "fmu": the case's attached mass reaches the plant FMU as attachment_m (once, not also in rho), its
    rotary inertia as attachment_J (a slope coordinate, as in the Python FD plant)."""
    pytest.importorskip("distributed", reason="flatbeam[sweep] (dask[distributed]) is not installed")
    pytest.importorskip("pyarrow", reason="flatbeam[sweep] (pyarrow) is not installed")
    from flatbeam.fmu_planner.planner import Transfer
    from flatbeam.integration.sweep import parse_study, run_study

    table = {"m": 0.402, "J": 1.9e-4, "segment": [{"length": 0.25, "rho": "0.11", "EI": "0.297"},
                                                  {"length": 0.25, "rho": "0.22", "EI": "0.6"}],
             "mass": [{"at": 0.1, "m": 0.05}]}
    transfer = {"T": 3.0, "s": 1.5, "start": 0.4, "end": 0.0}
    plant = {"kind": "fmu", "n": 20, "after": 0.5, "dt": 2e-3}
    study = parse_study({"beam": table, "transfer": transfer, "plant": plant, "sweep": {"plant": swept}})
    row = run_study(study, tmp_path, workers=0, progress=False, figures=False).rows[0]
    assert row["status"] == "ok", row
    plan = make_plan(segmented(*STEPPED_SPEC, masses=[("0.1", "0.05", "0")]), Transfer(**transfer))
    _, m = run_python_plant(plan, FiniteDifferenceBeam(segmented(*STEPPED_SPEC, masses=[("0.1", "0.08", J1)]), 20),
                            after=0.5, dt=2e-3)
    assert row["residual"] == pytest.approx(m.residual, rel=1e-6)

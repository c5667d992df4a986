"""The coupled system: planner FMU -> plant FMU in the fmpy master, SSP in two other masters."""

import numpy as np
import pytest

from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.cosim import CosimError, cosimulate
from flatbeam.integration.scenario import run_python_plant
from flatbeam.integration.ssp import simulate_with_fmpy, simulate_with_libcosim
from flatbeam.integration.system import CONNECTIONS, RECORD, build_system, export_ssp, plant_start, run_system

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


@pytest.fixture(scope="module")
def systems(tmp_path_factory):
    out = tmp_path_factory.mktemp("system")
    built = {}
    for k in (1, 2):
        plan = make_plan(*problem(k))
        built[k] = plan, build_system(plan, out, name=f"p{k}")
    return out, built


@pytest.fixture(scope="module")
def runs(systems):
    return {k: run_system(plan, fmus) for k, (plan, fmus) in systems[1].items()}


@pytest.mark.parametrize("k", [1, 2])
def test_fmus_agree_with_the_python_reference_plant(systems, runs, k):
    plan, fmus = systems[1][k]
    result, m = runs[k]
    ref, ref_m = run_python_plant(plan, fmus.model)
    assert np.array_equal(result.t, ref.t)
    tip = result["plant.tip"]
    assert np.abs(tip - ref.tip).max() <= 1e-9 * np.abs(ref.tip).max()
    assert np.abs(result["plant.energy"] - ref.energy).max() <= 1e-6 * ref.energy.max()
    # the figure that matters: residual vibration after T, within a factor of 2 of the Python plant's
    assert 0.5 < m.residual / ref_m.residual < 2
    assert m.residual < (2e-5 if k == 1 else 5e-6)
    assert result.units["plant.tip"] == "m"


def test_residual_shrinks_as_h_squared_with_the_mesh(systems, runs, tmp_path):
    plan, _ = systems[1][2]
    fine = build_system(plan, tmp_path, n_intervals=300, name="fine")
    _, m_fine = run_system(plan, fine)
    ratio = runs[2][1].residual / m_fine.residual
    assert 3.5 < ratio < 4.5


@pytest.mark.parametrize("k", [1, 2])
def test_ssp_runs_in_fmpy_and_libcosim_with_the_same_tip(systems, k, tmp_path):
    """Neither SSP master passes input derivatives, so both follow f'' by zero-order hold within
    a step: they must agree with each other and with this master run the same way, and with the
    default (input-derivative) run to the O(h) of that hold."""
    plan, fmus = systems[1][k]
    ssp = export_ssp(plan, fmus, tmp_path / "system.ssp")
    T_end = plan.T + 2.0
    zoh = cosimulate(fmus.planner, fmus.plant, T_end, 1e-3, connections=CONNECTIONS, record=RECORD,
                     plant_parameters=plant_start(plan, fmus.model), derivative_orders=0)
    ref = zoh["plant.tip"]
    scale = np.abs(ref).max()
    t, out = simulate_with_libcosim(ssp, T_end, 1e-3, "plant", ["tip"])
    assert np.allclose(t, zoh.t[: len(t)], atol=1e-12) and len(t) >= len(zoh.t) - 1
    assert np.abs(out["tip"][1:] - ref[1:len(t)]).max() <= 1e-7 * scale
    default, _ = run_system(plan, fmus)
    assert np.abs(default["plant.tip"] - ref).max() <= 2e-3 * scale
    if k == 2:
        # FMPy's SSP master starts every connection at 0 for the first step, so only a start at rest
        # with zero acceleration (Problem 2) comes through it unharmed
        res = simulate_with_fmpy(ssp, T_end, 1e-3)
        fmpy_tip = res["plant.tip"]  # row i: after the step from t_i, i.e. at t_(i+1)
        assert np.abs(fmpy_tip[1:] - ref[2:len(fmpy_tip) + 1]).max() <= 1e-7 * scale


def test_master_refuses_bad_arguments(systems):
    _, fmus = systems[1][2]
    kw = dict(connections=CONNECTIONS, record=RECORD)
    with pytest.raises(CosimError, match="t_end = 0"):
        cosimulate(fmus.planner, fmus.plant, 0, **kw)
    with pytest.raises(CosimError, match="step = -0.001"):
        cosimulate(fmus.planner, fmus.plant, 1.0, -1e-3, **kw)
    with pytest.raises(CosimError, match="not a whole number of steps"):
        cosimulate(fmus.planner, fmus.plant, 1.0, 0.3, **kw)
    with pytest.raises(CosimError, match="no variable 'speed'"):
        cosimulate(fmus.planner, fmus.plant, 1.0, connections={"speed": "f"}, record=RECORD)


def test_ssd_is_valid_ssp_and_names_its_master_for_omsimulator(systems, tmp_path):
    """The SystemStructure.ssd validates against the SSP 1.0 schema (as shipped with FMPy), and
    carries the vendor annotation OMSimulator needs to tell the system's type."""
    import zipfile
    from pathlib import Path

    import fmpy
    from lxml import etree

    plan, fmus = systems[1][2]
    ssp = export_ssp(plan, fmus, tmp_path / "system.ssp")
    ssd = etree.fromstring(zipfile.ZipFile(ssp).read("SystemStructure.ssd"))
    schema_dir = Path(fmpy.__file__).parent / "ssp" / "schema"
    schema = etree.XMLSchema(etree.parse(str(schema_dir / "SystemStructureDescription.xsd")))
    assert schema.validate(ssd), schema.error_log
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}
    master = ssd.find("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']/oms:Annotations/"
                      "oms:SimulationInformation/oms:FixedStepMaster", ns)
    assert master is not None and float(master.get("stepSize")) == 1e-3

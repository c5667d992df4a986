"""The exported SSP (``flatbeam export system``, integration/ssp.py) in OMSimulator, the SSP master of
OpenModelica, next to FMPy's SSP master and flatbeam's own (tests/test_system.py runs FMPy and libcosim).

OMSimulator is built from its sources by tools/build_omsimulator.sh (no package installs it here: the
PyPI package downloads binaries when it is installed, Debian has none); without it these tests skip.
"""
from __future__ import annotations

import subprocess
import zipfile

import numpy as np
import pytest

from flatbeam.common.errors import CosimError
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.cosim import cosimulate
from flatbeam.integration.scenario import metrics
from flatbeam.integration.ssp import omsimulator_executable, simulate_with_fmpy, simulate_with_omsimulator
from flatbeam.integration.system import CONNECTIONS, RECORD, build_system, export_ssp, plant_start

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

OMS = omsimulator_executable()
needs_oms = pytest.mark.skipif(OMS is None, reason="OMSimulator is not built: tools/build_omsimulator.sh SOURCES "
                                                   "(README, 'OMSimulator') builds it into "
                                                   "~/.cache/flatbeam/omsimulator")
STEP = 1e-3


@pytest.fixture(scope="module")
def problem2(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp")
    plan = make_plan(*problem(2))
    fmus = build_system(plan, out, name="p2")
    return plan, fmus, export_ssp(plan, fmus, out / "system.ssp")


@pytest.fixture(scope="module")
def zoh(problem2):
    """flatbeam's master run as the SSP masters run it: f'' held over each step (no input derivatives)."""
    plan, fmus, _ = problem2
    return cosimulate(fmus.planner, fmus.plant, plan.T + 2.0, STEP, connections=CONNECTIONS, record=RECORD,
                      plant_parameters=plant_start(plan, fmus.model), derivative_orders=0)


@pytest.fixture(scope="module")
def oms_run(problem2):
    plan, _, ssp = problem2
    log: list[str] = []
    t, out = simulate_with_omsimulator(ssp, plan.T + 2.0, STEP, "plant", ["tip", "energy"], log=log)
    return t, out, log


@needs_oms
def test_omsimulator_runs_the_ssp_with_the_tip_of_the_other_masters(problem2, zoh, oms_run):
    """Problem 2 (a start at rest): OMSimulator's tip at every communication point is the tip of flatbeam's
    zero-order-hold master and of FMPy's SSP master, and so is the residual vibration after T."""
    plan, _, ssp = problem2
    t, out, log = oms_run
    assert not [line for line in log if line.startswith(("warning", "error"))], log  # schema-valid, no complaint
    ref = zoh["plant.tip"]
    scale = np.abs(ref).max()
    n = min(len(t), len(zoh.t))
    assert n >= len(zoh.t) - 1 and t[-1] == pytest.approx(plan.T + 2.0)
    assert np.allclose(t[:n], zoh.t[:n], atol=1e-9)
    assert np.abs(out["tip"][1:n] - ref[1:n]).max() <= 1e-7 * scale
    res = simulate_with_fmpy(ssp, plan.T + 2.0, STEP)  # row i: after the step from t_i
    fmpy_m = metrics(plan, res["time"] + STEP, res["plant.tip"], res["plant.energy"], res["planner.f"])
    oms_m = metrics(plan, t, out["tip"], out["energy"], zoh["planner.f"][: len(t)])
    zoh_m = metrics(plan, zoh.t, ref, zoh["plant.energy"], zoh["planner.f"])
    assert oms_m.residual == pytest.approx(fmpy_m.residual, rel=1e-6)
    assert oms_m.residual == pytest.approx(zoh_m.residual, rel=1e-6)
    assert 1e-7 < oms_m.residual < 5e-6  # the transfer works in OMSimulator too: micrometres left


def _without_system_annotation(ssp, out):
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                start = text.index("    <ssd:Annotations>")  # the system's, before the DefaultExperiment's
                end = text.index("    </ssd:Annotations>\n", start) + len("    </ssd:Annotations>\n")
                text = text[:start] + text[end:]
                assert "oms:FixedStepMaster" not in text
                data = text.encode()
            dst.writestr(item, data)
    return out


@needs_oms
def test_omsimulator_needs_the_master_annotation_integration_ssp_writes(problem2, tmp_path):
    """Why integration/ssp.py writes oms:SimulationInformation on the system: without it OMSimulator cannot
    tell the system's type and fails ("[NewSystem] internal error"), and the wrapper refuses such an
    archive before running it."""
    _, _, ssp = problem2
    bare = _without_system_annotation(ssp, tmp_path / "bare.ssp")
    run = subprocess.run([str(OMS), str(bare), "--stopTime=0.1", f"--resultFile={tmp_path / 'r.csv'}", "--mode=cs",
                          f"--tempDir={tmp_path}"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert "[NewSystem] internal error" in run.stdout + run.stderr
    assert run.returncode != 0 and not (tmp_path / "r.csv").exists()
    with pytest.raises(CosimError, match="no oms:FixedStepMaster"):
        simulate_with_omsimulator(bare, 1.0, STEP, "plant", ["tip"])


@needs_oms
def test_omsimulator_records_only_the_exported_outputs(problem2, oms_run):
    """The signal filter in the archive: OMSimulator writes the recorded outputs, not the 770 variables of
    both FMUs (130 MB of CSV for Problem 2 without it)."""
    plan, _, ssp = problem2
    with pytest.raises(CosimError, match="0 columns named"):
        simulate_with_omsimulator(ssp, 0.01, STEP, "plant", ["omega[1]"])
    t, _, _ = oms_run
    assert len(t) == round((plan.T + 2.0) / STEP) + 1


def test_the_omsimulator_wrapper_refuses_a_step_the_archive_does_not_name(problem2):
    _, _, ssp = problem2
    with pytest.raises(CosimError, match="step = 0.002: OMSimulator uses the archive's step 0.001"):
        simulate_with_omsimulator(ssp, 1.0, 2e-3, "plant", ["tip"], executable="/bin/true")

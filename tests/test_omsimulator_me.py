"""Issue 11's Model Exchange goal in OMSimulator: the modal plant (plant.fmu, model_exchange="modal") and the
planner, both in Model Exchange, in the SSP exported with interface="me" (a strongly coupled OMSimulator subsystem,
CVode), run Problem 2 to a residual within 2x of the same plant's Co-Simulation residual (the archive exported with
the default interface="cs", OMSimulator's fixed-step master; checked against FMPy's SSP master).

OMSimulator is built from its sources by tools/build_omsimulator.sh; without it the runs skip (the export checks
do not need it).
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from lxml import etree

from flatbeam.common.errors import CosimError, InputError
from flatbeam.fmu_planner.fmu import build_planner_fmu
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.scenario import metrics
from flatbeam.integration.ssp import (
    ME_SYSTEM,
    OMS_TOLERANCE,
    export_system,
    omsimulator_executable,
    simulate_with_fmpy,
    simulate_with_omsimulator,
)
from flatbeam.integration.system import CONNECTIONS, RECORD, plant_start
from flatbeam.plant import FiniteDifferenceBeam
from flatbeam.plant.fmu import export_plant_fmu

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

OMS = omsimulator_executable()
needs_oms = pytest.mark.skipif(OMS is None, reason="OMSimulator is not built: tools/build_omsimulator.sh SOURCES "
                                                   "(README, 'OMSimulator') builds it into "
                                                   "~/.cache/flatbeam/omsimulator")
STEP, AFTER = 1e-3, 2.0
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}


@pytest.fixture(scope="module")
def plan():
    return make_plan(*problem(2))


@pytest.fixture(scope="module")
def fmus(plan, tmp_path_factory):
    out = tmp_path_factory.mktemp("oms_me")
    f0 = float(plan.signals(np.array([0.0])).f[0])
    planner = build_planner_fmu(plan, out / "p2_planner.fmu", 2, platforms="host")
    plant = export_plant_fmu(out / "p2_modal.fmu", plan.beam, 150, model_exchange="modal", platforms="host", f0=f0)
    return out, planner, plant


def _export(plan, fmus, name, **kw):
    out, planner, plant = fmus
    model = FiniteDifferenceBeam(plan.beam, 150)
    return export_system(out / name, planner, plant, CONNECTIONS, plant_parameters=plant_start(plan, model),
                         t_end=plan.T + AFTER, outputs=RECORD, **kw)


@pytest.fixture(scope="module")
def archives(plan, fmus):
    return {"cs": _export(plan, fmus, "cs.ssp"), "me": _export(plan, fmus, "me.ssp", interface="me")}


def _ssd(ssp):
    return etree.fromstring(zipfile.ZipFile(ssp).read("SystemStructure.ssd"))


def _residual(plan, t, tip, energy):
    return metrics(plan, t, tip, energy, plan.signals(t).f).residual


def _run(plan, ssp, log=None):
    t, out = simulate_with_omsimulator(ssp, plan.T + AFTER, STEP, "plant", ["tip", "energy"], log=log)
    return t, out, _residual(plan, t, out["tip"], out["energy"])


@pytest.fixture(scope="module")
def cs_run(plan, archives):
    return _run(plan, archives["cs"])


@pytest.fixture(scope="module")
def me_run(plan, archives):
    log: list[str] = []
    return (*_run(plan, archives["me"], log), log)


# ---- the export ------------------------------------------------------------------------------------------------

def test_the_me_archive_is_valid_ssp_with_both_fmus_in_one_strongly_coupled_subsystem(archives, fmus):
    """SSP 1.0 schema (as shipped with FMPy), as tests/test_system.py checks the CS archive; the subsystem holds both
    components and the connections, its CVode runs at the plant's DefaultExperiment tolerance (OMSimulator does not
    read an FMU's own inside an SSP) with the communication step as its largest step; the root system keeps the
    fixed-step master OMSimulator needs to tell its type."""
    ssd = _ssd(archives["me"])
    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "ssp" / "schema" /
                                             "SystemStructureDescription.xsd")))
    assert schema.validate(ssd), schema.error_log
    sub = ssd.find(f"ssd:System/ssd:Elements/ssd:System[@name='{ME_SYSTEM}']", NS)
    assert [c.get("name") for c in sub.findall("ssd:Elements/ssd:Component", NS)] == ["planner", "plant"]
    assert len(sub.findall("ssd:Connections/ssd:Connection", NS)) == len(CONNECTIONS)
    assert ssd.find("ssd:System/ssd:Elements/ssd:Component", NS) is None  # nothing left in the root
    solver = sub.find("ssd:Annotations/ssc:Annotation/oms:Annotations/oms:SimulationInformation/"
                      "oms:VariableStepSolver", NS)
    tolerance = float(read_model_description(str(fmus[2])).defaultExperiment.tolerance)
    assert solver.get("description") == "cvode"
    assert float(solver.get("relativeTolerance")) == tolerance == 1e-7
    assert float(solver.get("maximumStepSize")) == STEP
    master = ssd.find("ssd:System/ssd:Annotations/ssc:Annotation/oms:Annotations/oms:SimulationInformation/"
                      "oms:FixedStepMaster", NS)
    assert float(master.get("stepSize")) == STEP
    names = zipfile.ZipFile(archives["me"]).read("resources/signalFilter.xml").decode()
    assert f'"flatbeam.flatbeam_system.{ME_SYSTEM}.plant.tip"' in names


def test_the_me_solver_annotation_validates_against_omsimulators_schema(archives):
    """oms.xsd (installed by tools/build_omsimulator.sh) requires every attribute of oms:VariableStepSolver, as
    xs:decimal (no exponent): OMSimulator reads a missing one as 0."""
    if OMS is None:
        pytest.skip("OMSimulator is not built (its schema oms.xsd comes with it): tools/build_omsimulator.sh")
    xsd = OMS.parent.parent / "share" / "OMSimulator" / "schema" / "oms.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    info = _ssd(archives["me"]).find(f"ssd:System/ssd:Elements/ssd:System[@name='{ME_SYSTEM}']/ssd:Annotations/"
                                     "ssc:Annotation/oms:Annotations/oms:SimulationInformation", NS)
    assert schema.validate(etree.ElementTree(info)), schema.error_log


def _cs_only_fmu(path: Path) -> Path:
    md = ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" modelName="cs" '
          'guid="{00000000-0000-0000-0000-000000000000}" numberOfEventIndicators="0">'
          '<CoSimulation modelIdentifier="cs"/><ModelVariables><ScalarVariable name="p" valueReference="0" '
          'causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable></ModelVariables>'
          '<ModelStructure/></fmiModelDescription>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", md)
    return path


def test_bad_me_export_options_are_refused_and_nothing_is_written(plan, fmus, tmp_path):
    _, planner, plant = fmus
    out = tmp_path / "x.ssp"
    for kw, message in ((dict(interface="ME"), "interface = 'ME': must be one of 'cs', 'me'"),
                        (dict(tolerance=1e-6), "tolerance = 1e-06: only for interface = 'me'"),
                        (dict(interface="me", tolerance=0.0),
                         r"tolerance = 0.0: must be a relative tolerance in \(0, 1\)"),
                        (dict(interface="me", tolerance=float("nan")), "tolerance = nan")):
        with pytest.raises(InputError, match=message):
            export_system(out, planner, plant, CONNECTIONS, outputs=RECORD, **kw)
    with pytest.raises(InputError, match="interface = 'me': cs.fmu offers no FMI 2 Model Exchange"):
        export_system(out, _cs_only_fmu(tmp_path / "cs.fmu"), plant, CONNECTIONS, interface="me")
    assert not out.exists()


def test_the_wrapper_reads_the_interface_and_step_of_the_me_archive(archives):
    with pytest.raises(CosimError, match="step = 0.002: OMSimulator uses the archive's step 0.001"):
        simulate_with_omsimulator(archives["me"], 1.0, 2e-3, "plant", ["tip"], executable="/bin/true")


# ---- the goal ----------------------------------------------------------------------------------------------------

@needs_oms
def test_the_modal_plants_cs_residual_in_omsimulator_is_fmpys(plan, archives, cs_run):
    """The reference of the goal: the same modal plant in Co-Simulation, OMSimulator's fixed-step master, against
    FMPy's SSP master on the same archive."""
    t, out, residual = cs_run
    res = simulate_with_fmpy(archives["cs"], plan.T + AFTER, STEP)  # row i: after the step from t_i
    assert residual == pytest.approx(_residual(plan, res["time"] + STEP, res["plant.tip"], res["plant.energy"]),
                                     rel=1e-6)
    assert 1e-7 < residual < 5e-6  # micrometres left: the transfer works


@needs_oms
def test_omsimulator_model_exchange_finishes_problem_2_within_2x_of_the_cs_residual(plan, cs_run, me_run):
    """Both FMUs in Model Exchange, OMSimulator's CVode (BDF) at the plant's DefaultExperiment tolerance 1e-7:
    the residual is within 2x of the Co-Simulation residual (measured: 1.07x), and the tip follows the CS tip all
    along. The log's CVode statistics for the subsystem show that it was integrated in Model Exchange."""
    t_cs, cs, cs_residual = cs_run
    t, me, residual, log = me_run
    assert not [line for line in log if line.startswith(("warning", "error"))], log
    assert any(f"Final Statistics for 'flatbeam.flatbeam_system.{ME_SYSTEM}'" in line for line in log), log
    assert len(t) == len(t_cs) == round((plan.T + AFTER) / STEP) + 1 and np.allclose(t, t_cs, atol=1e-9)
    assert np.all(np.isfinite(me["tip"]))
    ratio = residual / cs_residual
    assert 0.5 < ratio < 2.0, ratio
    # the whole run, not only after T: the tip within 10 CS residuals of the CS tip (measured: 4.7, at t = 1.5 s;
    # 230 at OMSimulator's default tolerance, next test)
    assert np.max(np.abs(me["tip"] - cs["tip"])) < 10 * cs_residual


@needs_oms
@pytest.mark.xfail(strict=True, reason="OMSimulator's SystemSC passes the planner's outputs to the plant only between "
                   "CVode calls (every maximumStepSize; cvode_rhs does not evaluate connections) and never restarts "
                   "CVode at those input jumps: CVode's multistep history straddles every jump, and at its default "
                   "relative tolerance 1e-4 the error test accepts it (measured: 216x the CS residual; FMPy's CVode "
                   "with OMSimulator's settings, inputs sampled the same way: 216x, restarted at each jump: 0.93x)")
def test_at_omsimulators_default_tolerance_model_exchange_meets_the_goal(plan, fmus, cs_run, tmp_path):
    """Why the export writes the FMU's DefaultExperiment tolerance (1e-7) into the subsystem: at OMSimulator's
    default 1e-4 the ME residual misses the goal, for the reason in the xfail (OMSimulator's, not the plant's)."""
    ssp = _export(plan, (tmp_path, *fmus[1:]), "me_default.ssp", interface="me", tolerance=OMS_TOLERANCE)
    _, _, residual = _run(plan, ssp)
    assert residual < 2.0 * cs_run[2], residual / cs_run[2]


@needs_oms
def test_a_run_that_omsimulator_cuts_short_is_refused(plan, fmus, tmp_path):
    """At a relative tolerance of 1e-10 OMSimulator's CVode gives up at t = 1.208 s ("the error test failed
    repeatedly or with |h| = hmin"), yet the tool exits 0 with a result that jumps from there to the stop time: the
    wrapper refuses it."""
    ssp = _export(plan, (tmp_path, *fmus[1:]), "me_tight.ssp", interface="me", tolerance=1e-10)
    with pytest.raises(CosimError, match=r"(?s)OMSimulator failed on .*\(exit 0\).*CVode failed with flag = -3"):
        _run(plan, ssp)


def test_the_wrapper_refuses_a_result_that_skips_to_the_stop_time(archives, tmp_path):
    """What OMSimulator writes when its CVode gives up at 1.208 s with the tool's exit code 0 (previous test; here a
    stand-in executable writes such a result): a last row at the stop time after a gap."""
    fake, result = tmp_path / "OMSimulator", tmp_path / "cut.csv"
    result.write_text("time, flatbeam.flatbeam_system.model_exchange.plant.tip\n0, 0.4\n0.001, 0.4\n0.002, 0.4\n"
                      "5, 0.4\n")
    fake.write_text(f'#!/bin/sh\nfor a in "$@"; do case $a in --resultFile=*) cp {result} "${{a#--resultFile=}}";; '
                    "esac; done\n")
    fake.chmod(0o755)
    with pytest.raises(CosimError, match="stops at t = 0.002, before t_end = 5.0"):
        simulate_with_omsimulator(archives["me"], 5.0, STEP, "plant", ["tip"], executable=fake)


@needs_oms
def test_the_cli_exports_the_model_exchange_system_that_omsimulator_runs(plan, cs_run, tmp_path):
    """`flatbeam export system --model-exchange modal`: the same archive through build_system/export_ssp; its
    residual in OMSimulator is within 2x of the CS residual, as the API's (test above)."""
    from flatbeam.integration.cli import main

    ssp = tmp_path / "me_cli.ssp"
    assert main(["export", "system", str(ssp), "--problem", "2", "--model-exchange", "modal",
                 "--platforms", "host"]) == 0
    assert ME_SYSTEM.encode() in zipfile.ZipFile(ssp).read("SystemStructure.ssd")
    _, _, residual = _run(plan, ssp)
    assert 0.5 < residual / cs_run[2] < 2.0, residual / cs_run[2]

"""The FMU packaging toolkit (fmukit), exercised through its demo model."""
from __future__ import annotations

import math
import re
import subprocess
import zipfile
from ctypes import c_double, c_uint, c_void_p
from pathlib import Path

import numpy as np
import pytest
from c_host import HOST_PREAMBLE  # tests/ is on sys.path (conftest)
from fmi_harness import discarded, initialized, rejected, set_reals, slave2, slave3
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from flatbeam.fmukit import FmuBuildError, ModelTable, build_fmu, config_header
from flatbeam.fmukit.build import CFLAGS
from flatbeam.fmukit.examples.oscillator import build, free_response, oscillator_table

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

STIFFNESS = (1.0, 4.0, 9.0)
TABLE = oscillator_table(STIFFNESS)
VR = {v.name: v.vr for v in TABLE.variables}

# A model without states and without Model Exchange, like the planner FMU.
RAMP_C = r"""
#include "fmu_model.h"
bool model_check(const ModelData *m, char *msg) { (void)m; (void)msg; return true; }
bool model_initialize(ModelData *m, char *msg) { (void)m; (void)msg; return true; }
bool model_do_step(ModelData *m, double h, char *msg) { (void)m; (void)h; (void)msg; return true; }
void model_update_outputs(ModelData *m) { m->y = m->slope * m->time; }
"""



def ramp_table() -> ModelTable:
    t = ModelTable("ramp", model_exchange=False)
    t.parameter("slope", 2.0)
    t.output("y")
    return t


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    return {version: build(folder / f"oscillator{version}.fmu", version, platforms="host") for version in (2, 3)}


# ---- low-level instances: tests/fmi_harness.py -----------------------------------

def get(instance, names):
    vrs = [VR[n] for n in names]
    return instance.getFloat64(vrs) if isinstance(instance, FMU3Slave) else instance.getReal(vrs)


OUTPUTS = ["x[1]", "x[2]", "x[3]", "v[1]", "v[2]", "v[3]", "energy"]


# ---- the variable table and what is generated from it -------------------------

def test_table_assigns_value_references_and_families():
    assert TABLE.variables[0].name == "time" and VR["time"] == 0
    assert [VR[f"k[{i}]"] for i in (1, 2, 3)] == [3, 4, 5]
    assert [(s.name, d.name) for s, d in TABLE.states][:2] == [("x[1]", "der(x[1])"),
                                                               ("x[2]", "der(x[2])")]
    assert all(d.derivative_of == s.vr for s, d in TABLE.states)
    assert TABLE["omega[2]"].initial == "calculated" and TABLE["k[2]"].start == 4.0
    header = config_header(TABLE)
    for name, elements in TABLE.fields:
        assert f"vr_{name} = {elements[0].vr}," in header
    assert "double k[N_k];" in header and "#define N_k 3" in header
    assert "double u_ders[1];" in header and "int substeps;" in header
    assert oscillator_table(STIFFNESS).instantiation_token == TABLE.instantiation_token
    assert oscillator_table((1.0, 2.0)).instantiation_token != TABLE.instantiation_token


@pytest.mark.parametrize("declare, error", [
    (lambda t: t.parameter("p", None), "need a start value"),
    (lambda t: t.parameter("p", 5.0, max=1.0), "outside"),
    (lambda t: t.parameter("p", math.nan), "finite"),
    (lambda t: t.input("u", 0, type="Boolean"), "Boolean start value"),
    (lambda t: t.add("n", "output", type="Integer", variability="continuous"), "cannot be continuous"),
    (lambda t: t.parameter("w", [1.0, 2.0], size=3), "2 start values for size 3"),
    (lambda t: t.output("x[1]"), "must be an identifier"),
    (lambda t: t.output("time"), "already taken"),
    (lambda t: t.add("t2", "independent"), "causality must be one of"),
    (lambda t: (t.output("a.b"), t.output("a_b")), "already taken"),
])
def test_table_rejects_bad_declarations(declare, error):
    with pytest.raises(ValueError, match=re.escape(error)):
        declare(ModelTable("m"))


def test_validate_fmu_reports_no_problems(fmus):
    assert validate_fmu(str(fmus[2])) == []
    assert validate_fmu(str(fmus[3])) == []
    md2, md3 = read_model_description(fmus[2]), read_model_description(fmus[3])
    assert md2.modelExchange and md2.coSimulation and md3.modelExchange and md3.coSimulation
    assert md2.numberOfContinuousStates == md3.numberOfContinuousStates == 6
    assert md2.coSimulation.canInterpolateInputs and md2.coSimulation.maxOutputDerivativeOrder == 2
    assert md2.guid == md3.guid == TABLE.instantiation_token
    assert {v.name: v.valueReference for v in md3.modelVariables} == VR
    with zipfile.ZipFile(fmus[3]) as zf:
        names = set(zf.namelist())
        assert TABLE.instantiation_token in zf.read("sources/config.h").decode()
    assert {"binaries/x86_64-linux/oscillator.so", "sources/buildDescription.xml",
            "sources/fmi3Functions.h", "sources/FMI_HEADERS_LICENSE.txt"} <= names
    assert md3.buildConfigurations[0].sourceFileSets[0].sourceFiles == [
        "oscillator.c", "fmu_core.c", "fmi3_functions.c"]


# ---- simulation -------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("fmi_type, tolerance", [("CoSimulation", 1e-9), ("ModelExchange", 1e-5)])
def test_simulation_matches_analytic_solution(fmus, version, fmi_type, tolerance):
    r = simulate_fmu(fmus[version], fmi_type=fmi_type, stop_time=5.0, output_interval=0.01,
                     relative_tolerance=1e-9, output=OUTPUTS + ["omega[3]", "substeps"])
    for i, k in enumerate(STIFFNESS, start=1):
        x, v = free_response(r["time"], k)
        assert np.max(np.abs(r[f"x[{i}]"] - x)) < tolerance
        assert np.max(np.abs(r[f"v[{i}]"] - v)) < 3 * tolerance
    assert r["omega[3]"][-1] == 3.0
    assert r["energy"][0] == pytest.approx(0.5 * sum(STIFFNESS))
    assert r["substeps"][-1] == (5000 if fmi_type == "CoSimulation" else 0)


def test_input_derivatives_interpolate_within_a_step(fmus, tmp_path):
    """With fmi2SetRealInputDerivatives, long CS steps follow a ramp input exactly.

    (Driven by hand: fmpy's simulate_fmu(set_input_derivatives=True) only works
    for exactly 9 continuous inputs, its buffer size is hard-coded.)"""
    rate, k, c, h = 1.5, STIFFNESS[2], 0.4, 0.25
    t = h * np.arange(1, 9)
    # particular solution rate (t/k - c/k^2) plus the free response to the remaining initial values
    exact = rate * (t / k - c / k**2) + free_response(t, k, x0=1 + rate * c / k**2, v0=-rate / k)[0]
    s = slave2(fmus[2], tmp_path)
    errors = []
    for with_derivatives in (True, False):
        initialized(s)
        x = []
        for n in range(len(t)):
            s.setReal([VR["u"]], [rate * n * h])
            if with_derivatives:
                s.setRealInputDerivatives([VR["u"]], [1], [rate])
            s.doStep(n * h, h)
            x += s.getReal([VR["x[3]"]])
        errors.append(np.max(np.abs(np.array(x) - exact)))
        s.terminate()
        s.reset()
    assert errors[0] < 1e-9 and errors[1] > 1e-2
    initialized(s)
    assert "order 2 of \"u\" is not in [1, 1]" in rejected(
        s, s.setRealInputDerivatives, [VR["u"]], [2], [0.0])
    assert "\"x[1]\" is not a continuous input" in rejected(
        s, s.setRealInputDerivatives, [VR["x[1]"]], [1], [0.0])
    s.freeInstance()


# ---- low-level API: output derivatives, FMU state ---------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_output_derivatives(fmus, tmp_path, version):
    s = initialized(slave2(fmus[2], tmp_path) if version == 2 else slave3(fmus[3], tmp_path))
    for n in range(10):
        s.doStep(n * 0.01, 0.01)
    get_derivatives = s.getRealOutputDerivatives if version == 2 else s.getOutputDerivatives
    vrs = [VR["x[2]"], VR["x[2]"], VR["v[2]"], VR["energy"]]
    d = get_derivatives(vrs, [1, 2, 1, 1])
    v2, a2 = get(s, ["v[2]", "der(v[2])"])
    power = -0.4 * sum(v * v for v in get(s, ["v[1]", "v[2]", "v[3]"]))  # u = 0: damping only
    assert d == pytest.approx([v2, a2, a2, power], rel=1e-14)
    assert "not available" in rejected(s, get_derivatives, [VR["energy"]], [2])
    assert "not available" in rejected(s, get_derivatives, [VR["x[1]"]], [3])
    assert "not available" in rejected(s, get_derivatives, [VR["m"]], [1])
    if version == 2:
        s.terminate()
    else:  # FMI 3.0, 2.3.1: after an fmi3Error the instance is in Terminated already
        assert "must not be called in terminated mode" in rejected(s, s.terminate)
    s.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_state_round_trip_restores_outputs(fmus, tmp_path, version):
    s = initialized(slave2(fmus[2], tmp_path) if version == 2 else slave3(fmus[3], tmp_path))
    get_state, set_state, free_state, serialize, deserialize = (
        (s.getFMUstate, s.setFMUstate, s.freeFMUstate, s.serializeFMUstate, s.deSerializeFMUstate)
        if version == 2 else
        (s.getFMUState, s.setFMUState, s.freeFMUState, s.serializeFMUState, s.deserializeFMUState))

    def advance(t0, t1, h=0.05):
        for n in range(round((t1 - t0) / h)):
            s.doStep(t0 + n * h, h)
        return get(s, TIMED)

    TIMED = OUTPUTS if version == 2 else ["time"] + OUTPUTS  # FMI 2 leaves time undeclared
    at_1 = advance(0.0, 1.0)
    state = get_state()
    at_2 = advance(1.0, 2.0)
    assert at_2 != at_1
    set_state(state)
    assert get(s, TIMED) == at_1
    assert advance(1.0, 2.0) == at_2  # and the continuation is bit for bit the same

    restored = deserialize(serialize(state))
    set_state(restored)
    assert get(s, TIMED) == at_1
    assert "not a serialized FMU state" in rejected(s, deserialize, b"\0" * 16)
    free_state(restored)
    free_state(state)
    if version == 2:
        s.terminate()  # FMI 3: the refused deserialization put the instance in Terminated (FMI 3.0, 2.3.1)
    s.freeInstance()


# ---- errors: bad values and wrong call sequences ------------------------------------

def test_bad_parameter_values_are_rejected_with_a_message(fmus, tmp_path):
    s = slave2(fmus[2], tmp_path)
    s.setupExperiment(startTime=0.0)
    assert "must be a finite number" in rejected(s, s.setReal, [VR["m"]], [math.nan])
    assert "outside [0, 1000000]" in rejected(s, s.setReal, [VR["c"]], [-1.0])
    # a rejected call changes nothing, also not the valid values before the bad one
    assert "outside" in rejected(s, s.setReal, [VR["k[1]"], VR["c"]], [2.0, 2e6])
    assert "is a Real variable, not Integer" in rejected(s, s.setInteger, [VR["m"]], [1])
    assert "unknown value reference 999" in rejected(s, s.setReal, [999], [1.0])
    assert "calculated parameter" in rejected(s, s.setReal, [VR["omega[1]"]], [1.0])
    # FMI 2 (state table 4.2.4): no values are read before initialization mode
    assert "fmi2GetReal must not be called in instantiated mode" in rejected(s, s.getReal, [VR["m"]])

    s.enterInitializationMode()
    assert s.getReal([VR["m"], VR["k[1]"], VR["c"]]) == [1.0, 1.0, 0.4]
    # inside [min, max], but model_check wants m > 0: refused at the set call, not later, the old value kept
    assert "the mass m must be > 0" in rejected(s, s.setReal, [VR["m"]], [0.0])
    assert s.getReal([VR["m"]]) == [1.0]
    s.setReal([VR["m"]], [2.0])
    s.exitInitializationMode()
    assert s.getReal([VR["omega[2]"]]) == [pytest.approx(math.sqrt(2.0))]

    assert "fixed parameter \"k[1]\" cannot be set in step mode" in rejected(
        s, s.setReal, [VR["k[1]"]], [2.0])
    assert "local variable \"der(x[1])\" cannot be set" in rejected(s, s.setReal, [VR["der(x[1])"]], [2.0])
    # c = 1e4 is inside [min, max] but makes RK4 unstable: model_check undoes it
    assert "RK4 would be unstable" in rejected(s, s.setReal, [VR["c"]], [1e4])
    assert s.getReal([VR["c"]]) == [0.4]
    s.setReal([VR["c"]], [0.5])  # tunable: fine between steps
    s.setBoolean([VR["forced"]], [False])
    s.doStep(0.0, 0.1)
    assert s.getReal([VR["c"]]) == [0.5] and s.getBoolean([VR["forced"]]) == [False]
    s.terminate()
    s.freeInstance()


def test_wrong_call_sequences_fmi2(fmus, tmp_path):
    s = slave2(fmus[2], tmp_path)
    assert "fmi2DoStep must not be called in instantiated mode" in rejected(s, s.doStep, 0.0, 0.1)
    assert "fmi2ExitInitializationMode must not be called in instantiated mode" in rejected(
        s, s.exitInitializationMode)
    initialized(s)
    assert "must not be called in step mode" in rejected(s, s.enterInitializationMode)
    assert "differs from the FMU time" in rejected(s, s.doStep, 1.0, 0.1)
    # FMU2Slave has no Model Exchange methods: call the binary directly
    assert s.dll.fmi2EnterEventMode(c_void_p(s.component)) == 3
    assert "fmi2EnterEventMode is a Model Exchange function" in s.log[-1].message
    s.doStep(0.0, 0.1)
    s.terminate()
    assert s.getReal([VR["x[1]"]]) == [pytest.approx(1.0, abs=0.1)]  # reading after terminate is fine
    # FMI 2 declares no time (value reference 0): unknown, like any undeclared value reference
    assert "unknown value reference 0" in rejected(s, s.getReal, [VR["time"]])
    assert "must not be called in terminated mode" in rejected(s, s.doStep, 0.1, 0.1)
    assert "fmi2SetReal must not be called in terminated mode" in rejected(s, s.setReal, [VR["u"]], [1.0])
    s.reset()  # back to instantiated, with the start values
    assert "fmi2GetReal must not be called in instantiated mode" in rejected(s, s.getReal, [VR["x[1]"]])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    assert s.getReal([VR["x[1]"]]) == [1.0]
    s.exitInitializationMode()
    s.doStep(0.0, 0.1)
    s.terminate()
    s.freeInstance()

    log = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave2(fmus[2], tmp_path / "wrong", guid="{00000000-0000-0000-0000-000000000000}", log=log)
    assert "does not match" in log[-1][2] and log[-1][:2] == (3, "logStatusError")


def test_wrong_call_sequences_model_exchange(fmus, tmp_path):
    m = slave2(fmus[2], tmp_path, model=True)
    m.setupExperiment(startTime=0.0)
    assert "must not be called in instantiated mode" in rejected(m, m.enterContinuousTimeMode)
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.newDiscreteStates()
    m.enterContinuousTimeMode()
    x = (c_double * 6)()
    assert "expected 6 continuous states, got 5" in rejected(m, m.getContinuousStates, x, 5)
    assert "must be a finite number" in rejected(m, m.setContinuousStates, (c_double * 6)(*[math.nan] * 6), 6)
    assert "must not be called in continuous-time mode" in rejected(m, m.newDiscreteStates)
    m.setTime(0.5)
    m.getDerivatives(x, 6)
    assert list(x) == [0.0, 0.0, 0.0, -1.0, -4.0, -9.0]  # at x = 1, v = 0
    m.setContinuousStates((c_double * 6)(0.0, 0.0, 0.0, 1.0, 1.0, 1.0), 6)
    assert m.getReal([VR["x[1]"], VR["v[3]"], VR["energy"]]) == [0.0, 1.0, 1.5]
    m.terminate()
    m.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_state_the_fmu_gave_always_loads_again(fmus, tmp_path, version):
    """An FMU state serialized by the FMU deserializes in the same FMU whatever it holds: one taken in
    Initialization Mode, and (FMI 3) one of an instance Terminated by a step whose outputs overflowed (u = 1e308:
    the energy is infinite). The latter used to be refused (its outputs are not finite), and in FMI 3 the refusal
    terminated the instance that tried to load it. Loaded, a non-finite value is refused by every read."""
    fmi3 = version == 3
    s = slave3(fmus[3], tmp_path) if fmi3 else slave2(fmus[2], tmp_path)
    get_state, set_state, serialize, deserialize = (
        (s.getFMUState, s.setFMUState, s.serializeFMUState, s.deserializeFMUState) if fmi3 else
        (s.getFMUstate, s.setFMUstate, s.serializeFMUstate, s.deSerializeFMUstate))
    if fmi3:
        s.enterInitializationMode(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    set_reals(s, {"m": 2.0})
    in_init = serialize(get_state())
    s.exitInitializationMode()
    blobs = [in_init]
    if fmi3:
        s.setFloat64([VR["u"]], [1e308])
        assert "non-finite" in rejected(s, s.doStep, 0.0, 0.1)
        blobs.append(serialize(get_state()))  # of Terminated, with an infinite energy
    for blob in blobs:
        set_state(deserialize(blob))
    if fmi3:
        assert "not finite" in rejected(s, s.getFloat64, [VR["energy"]])
    set_state(deserialize(in_init))  # Initialization Mode again, m = 2 kept
    assert get(s, ["m"]) == [2.0]
    s.exitInitializationMode()
    s.doStep(0.0, 0.1)
    s.freeInstance()


def test_wrong_call_sequences_fmi3(fmus, tmp_path):
    """Each refusal of a call or an argument (with its message) puts the instance in Terminated (FMI 3.0, 2.3.1);
    a reset starts again. A refused value is fmi3Discard and changes nothing."""
    s = slave3(fmus[3], tmp_path)

    def stepping():
        s.reset()
        s.enterInitializationMode(startTime=0.0, stopTime=0.15)
        s.exitInitializationMode()

    assert "fmi3DoStep must not be called in instantiated mode" in rejected(s, s.doStep, 0.0, 0.1)
    assert "must not be called in terminated mode" in rejected(s, s.doStep, 0.0, 0.1)
    s.reset()
    assert "must be a finite number" in discarded(s, s.setFloat64, [VR["k[2]"]], [math.inf])
    assert "is outside [0, 1000000]" in discarded(s, s.setFloat64, [VR["c"]], [-1.0])
    s.enterInitializationMode(startTime=0.0)  # still in Instantiated: nothing changed
    assert get(s, ["c"]) == [TABLE["c"].start]
    stepping()
    assert "fmi3EnterEventMode is a Model Exchange function" in rejected(s, s.enterEventMode)
    stepping()
    assert "fixed parameter" in rejected(s, s.setFloat64, [VR["m"]], [2.0])
    stepping()
    assert "nValues = 2, expected 1" in rejected(s, s.fmi3GetFloat64, s.component,
                                                 (c_uint * 1)(0), 1, (c_double * 2)(), 2)
    stepping()
    s.doStep(0.0, 0.1)
    assert "would pass the stop time 0.15" in rejected(s, s.doStep, 0.1, 0.1)
    stepping()
    s.doStep(0.0, 0.1)
    s.terminate()
    assert "must not be called in terminated mode" in rejected(s, s.doStep, 0.1, 0.1)
    s.freeInstance()

    log = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave3(fmus[3], tmp_path / "events", log=log, eventModeUsed=True)
    assert "eventModeUsed is not supported" in log[-1][2]


# ---- rebuilding from sources/, a C host, build errors -----------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_sources_in_the_fmu_rebuild_standalone(fmus, tmp_path, version):
    folder = Path(extract(fmus[version], tmp_path / "fmu"))
    md = read_model_description(fmus[version])
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    binary = next((folder / "binaries").rglob("oscillator.so"))
    binary.unlink()
    subprocess.run(["cc", *CFLAGS, *files, "-o", str(binary), "-lm"], cwd=folder / "sources",
                   check=True, capture_output=True)
    r = simulate_fmu(folder, stop_time=1.0, output_interval=0.1, output=["x[2]"])
    assert np.max(np.abs(r["x[2]"] - free_response(r["time"], 4.0)[0])) < 1e-9


HOST_C = HOST_PREAMBLE + r"""
int main(int argc, char **argv) {
    void *lib = argc == 3 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const fmi2ValueReference vr = VR_X1;
    fmi2Real x;
    fmi2Component c;
    if (!lib) return 1;
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2DoStep); LOAD(fmi2GetReal); LOAD(fmi2Terminate);
    LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 2.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 3;
    for (int n = 0; n < 200; n++)
        if (fmi2DoStep(c, n * 0.01, 0.01, fmi2True) != fmi2OK) return 4;
    if (fmi2GetReal(c, &vr, 1, &x) != fmi2OK) return 5;
    printf("%.17g\n", x);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    dlclose(lib);
    return 0;
}
"""


def test_c_host_program_runs_the_fmu_without_python(fmus, tmp_path):
    folder = Path(extract(fmus[2], tmp_path / "fmu"))
    (tmp_path / "host.c").write_text(HOST_C)
    host = tmp_path / "host"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", f"-DVR_X1={VR['x[1]']}",
                    "-I", str(folder / "sources"), str(tmp_path / "host.c"), "-o", str(host), "-ldl"],
                   check=True, capture_output=True)
    out = subprocess.run([str(host), str(folder / "binaries/linux64/oscillator.so"),
                          TABLE.instantiation_token], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout) == pytest.approx(free_response(2.0, 1.0)[0], abs=1e-10)


def test_model_without_states_builds_for_both_versions(tmp_path):
    (tmp_path / "ramp.c").write_text(RAMP_C)
    for version in (2, 3):
        fmu = build_fmu(ramp_table(), [tmp_path / "ramp.c"], tmp_path / f"ramp{version}.fmu", version,
                        platforms="host")
        assert read_model_description(fmu).modelExchange is None
        r = simulate_fmu(fmu, stop_time=1.0, output_interval=0.5, output=["y"])
        assert r["y"].tolist() == [0.0, 1.0, 2.0]


def test_build_errors_leave_nothing_behind(tmp_path, monkeypatch):
    broken = tmp_path / "broken.c"
    broken.write_text(RAMP_C.replace("m->slope", "m->no_such_member"))
    out = tmp_path / "out.fmu"
    with pytest.raises(FmuBuildError, match="compiling ramp failed") as e:
        build_fmu(ramp_table(), [broken], out, platforms="host")
    assert "no_such_member" in e.value.compiler_output
    missing = tmp_path / "missing.c"  # a model function left out is a link error, not a load error
    missing.write_text(RAMP_C.replace("bool model_check", "bool renamed_check"))
    with pytest.raises(FmuBuildError, match="model_check"):
        build_fmu(ramp_table(), [missing], out, platforms="host")
    assert not out.exists()

    good = tmp_path / "ramp.c"
    good.write_text(RAMP_C)
    out.write_bytes(b"old")
    import flatbeam.fmukit.build as build_module
    monkeypatch.setattr(build_module, "model_description",
                        lambda table, version, **kw: "<fmiModelDescription fmiVersion='2.0'/>")
    with pytest.raises(FmuBuildError, match="validate_fmu found") as e:
        build_fmu(ramp_table(), [good], out, platforms="host")
    assert e.value.problems
    assert out.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == [
        "broken.c", "missing.c", "out.fmu", "ramp.c"]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_input_events_and_state_nominals_reach_the_description_and_the_header(fmi_version):
    import xml.etree.ElementTree as ET

    from flatbeam.fmukit import model_description

    def table(events: bool) -> ModelTable:
        t = ModelTable("probe", input_events=events)
        t.input("u", 0.0)
        t.state("x", 0.0, nominal=1e-6, unit="m")
        return t

    root = ET.fromstring(model_description(table(True), fmi_version))
    me = root.find("ModelExchange")
    if fmi_version == 2:
        assert me.get("completedIntegratorStepNotNeeded") == "false"
        assert ET.fromstring(model_description(table(False), 2)).find("ModelExchange").get(
            "completedIntegratorStepNotNeeded") == "true"
        nominal = root.find(".//ScalarVariable[@name='x']/Real").get("nominal")
    else:
        assert me.get("needsCompletedIntegratorStep") == "true"
        assert ET.fromstring(model_description(table(False), 3)).find("ModelExchange").get(
            "needsCompletedIntegratorStep") is None
        nominal = root.find(".//Float64[@name='x']").get("nominal")
    assert float(nominal) == 1e-6
    header = config_header(table(True))
    assert "#define FMU_INPUT_EVENTS 1" in header and "#define FMU_STATE_NOMINALS { 1e-06 }" in header
    assert table(True).instantiation_token != table(False).instantiation_token
    with pytest.raises(ValueError, match="nominal 0.0 must be a finite number > 0"):
        ModelTable("bad").state("y", 0.0, nominal=0.0)

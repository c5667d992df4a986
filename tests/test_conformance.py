"""FMI conformance of both FMUs (issue 11), one test per finding:

- ModelStructure ``dependencies``: the declared ones are the ones found numerically (each known
  perturbed in a fresh instance, Co-Simulation before and after the first step, Model Exchange
  for every regime the parameters J and node select);
- the FMI Library (libcosim) parses both FMUs and the SSP with an empty warning-level log;
- the refusals the FMI 2.0 / 3.0 state tables and argument rules demand (zero and overflowing
  steps, input derivatives in Instantiated, a beam that would give non-finite outputs);
- log formats every C runtime prints (no ``%zu``);
- the Model Exchange rules of the FMI 2.0.1 table (SetTime, SetReal of a state) and the bound on
  one doStep's work;
- FMI 3 after an error: the instance is in Terminated (FMI 3.0, 2.3.1), where getters, the FMU
  state functions and reset still work and nothing else does; FMI 2 goes on after a refused
  argument (FMI 2.0 leaves that to the FMU; fmukit/c/fmi2_functions.c says why).
"""
from __future__ import annotations

import math
import re
import subprocess
import sys
import textwrap
from ctypes import byref, c_double, c_int, c_size_t, c_uint
from pathlib import Path

import pytest
from fmi_harness import discarded, initialized, rejected, slave2, slave3
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from flatbeam.fmu_planner.fmu import export_planner_fmu
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.fmukit import ModelTable
from flatbeam.fmukit.describe import model_description
from flatbeam.integration.system import build_system, export_ssp
from flatbeam.plant.fmu import export_plant_fmu
from flatbeam.plant.fmu.export import INPUTS, OUTPUTS
from flatbeam.symbolic.beam import Beam

ROOT = Path(__file__).resolve().parents[1]
N = 8  # plant mesh intervals: small, so that every known can be perturbed in a fresh instance
REL = 1e-9  # an output "changed" if it moved by more than this relative amount (rounding is ~1e-13)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("conformance")
    built = {}
    for v in (2, 3):
        built["planner", v] = export_planner_fmu(folder / f"planner{v}.fmu", *problem(1), fmi_version=v,
                                                 platforms="host")
        # the paper's physical plant (the FMI 3 form; the FMI 2 default is the modal plant, which
        # tests/test_plant_me.py and the fuzzer cover): its ME dependencies are checked numerically below
        built["plant", v] = export_plant_fmu(folder / f"plant{v}.fmu", Beam.experiment(), n_intervals=N,
                                             fmi_version=v, platforms="host", model_exchange="physical")
    return built


def _changed(a: float, b: float) -> bool:
    return abs(a - b) > REL * max(abs(a), abs(b), 1e-300)


def _declared(fmu, kind: str) -> dict[str, set[str] | None]:
    """unknown name -> the names of its declared knowns (None: no attribute, i.e. every known)."""
    md = read_model_description(fmu)
    unknowns = {"outputs": md.outputs, "derivatives": md.derivatives, "initial": md.initialUnknowns}[kind]
    return {u.variable.name: None if u.dependencies is None else {d.name for d in u.dependencies}
            for u in unknowns}


# ---- dependencies -----------------------------------------------------------------------------------

def _small_table() -> ModelTable:
    t = ModelTable("m")
    t.parameter("k", 2.0)
    t.input("u", 0.0)
    t.state("x", size=2, start=[1.0, 0.0])
    t.output("y", dependencies=["u", "x[1]"])
    t.output("z", dependencies=[])
    t.output("clock", dependencies=["time"])
    t.output("free")
    t.calculated_parameter("c")
    t.depends("der(x[1])", ["x[2]"])
    t.depends("c", ["k"], initial=True)
    return t


@pytest.mark.parametrize("declare, error", [
    (lambda t: t.depends("k", ["u"]), "only outputs and state derivatives"),
    (lambda t: t.depends("y", ["k"]), "dependency 'k' (parameter) is not a known"),
    (lambda t: t.depends("y", ["z"]), "dependency 'z' (output) is not a known"),
    (lambda t: t.depends("y", ["nope"]), "'nope' is not a declared variable"),
    (lambda t: t.depends("y", "u"), "must be a list of variable names"),
    (lambda t: t.depends("u", ["k"], initial=True), "only an initial unknown"),
    (lambda t: t.depends("c", ["z"], initial=True), "dependency 'z' (output) is not a known"),
])
def test_dependencies_are_validated(declare, error):
    with pytest.raises(ValueError, match=re.escape(error)):
        declare(_small_table())


def test_dependencies_are_written_by_position_in_fmi2_and_by_value_reference_in_fmi3():
    import xml.etree.ElementTree as ET

    t = _small_table()
    md2 = ET.fromstring(model_description(t, 2).split("\n", 1)[1])
    names2 = [sv.get("name") for sv in md2.iter("ScalarVariable")]
    assert "time" not in names2  # implicit in FMI 2
    position = {name: str(i + 1) for i, name in enumerate(names2)}
    outputs = {names2[int(u.get("index")) - 1]: u.get("dependencies") for u in md2.find("ModelStructure/Outputs")}
    assert outputs == {"y": f"{position['u']} {position['x[1]']}", "z": "", "clock": None, "free": None}
    derivatives = {names2[int(u.get("index")) - 1]: u.get("dependencies")
                   for u in md2.find("ModelStructure/Derivatives")}
    assert derivatives == {"der(x[1])": position["x[2]"], "der(x[2])": None}
    initial = {names2[int(u.get("index")) - 1]: u.get("dependencies")
               for u in md2.find("ModelStructure/InitialUnknowns")}
    assert initial["c"] == position["k"]
    der = next(sv for sv in md2.iter("ScalarVariable") if sv.get("name") == "der(x[2])")
    assert der.find("Real").get("derivative") == position["x[2]"]

    md3 = ET.fromstring(model_description(t, 3).split("\n", 1)[1])
    vr = {v.name: str(v.vr) for v in t.variables}
    outputs3 = {e.get("valueReference"): e.get("dependencies") for e in md3.find("ModelStructure").iter("Output")}
    assert outputs3 == {vr["y"]: f"{vr['u']} {vr['x[1]']}", vr["z"]: "", vr["clock"]: vr["time"], vr["free"]: None}
    assert md3.find("ModelVariables/Float64").get("name") == "time"


START = {"f": 0.1, "f_dot": 0.2, "f_ddot": 0.3}  # inputs at the communication point (all non-zero)
DELTA = 1e-2


def _start_state(s, J: float) -> None:
    """A beam in motion (every coordinate non-zero), so that no dependency hides behind a zero."""
    values = {"J": J, "slope_start": 0.01, "slope_dot_start": -0.02}
    for i in range(1, N + 1):
        values[f"deflection_start[{i}]"] = 1e-3 * math.sin(i)
        values[f"deflection_dot_start[{i}]"] = 1e-2 * math.cos(i)
    for name, value in values.items():
        s.setReal([s.vr[name]], [value])


def _cs_outputs(fmu, folder, steps: int, perturbed: str | None) -> dict[str, float]:
    """The outputs of a fresh Co-Simulation instance after ``steps`` steps and the inputs set to START
    (one of them moved by DELTA) at that communication point."""
    s = slave2(fmu, folder)
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        _start_state(s, Beam.experiment().J)
        s.exitInitializationMode()
        for n in range(steps):
            s.doStep(n * 0.01, 0.01)
        for name, value in START.items():
            s.setReal([s.vr[name]], [value + (DELTA if name == perturbed else 0.0)])
        return dict(zip(OUTPUTS, s.getReal([s.vr[name] for name in OUTPUTS])))
    finally:
        s.terminate()
        s.freeInstance()


def _me_dependencies(fmu, folder, J: float, node: int) -> dict[str, set[str]]:
    """unknown -> knowns whose perturbation changes it, in Continuous-Time Mode of one instance."""
    md = read_model_description(fmu)
    states = [u.variable.derivative.name for u in md.derivatives]
    ders = [u.variable.name for u in md.derivatives]
    s = slave2(fmu, folder, model=True)
    n = len(states)
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        _start_state(s, J)
        s.setInteger([s.vr["node"]], [node])
        for name, value in START.items():
            s.setReal([s.vr[name]], [value])
        s.exitInitializationMode()
        s.enterContinuousTimeMode()
        x0 = (c_double * n)()
        s.getContinuousStates(x0, n)

        def evaluate():
            dx = (c_double * n)()
            s.getDerivatives(dx, n)
            return dict(zip(ders, dx)) | dict(zip(OUTPUTS, s.getReal([s.vr[o] for o in OUTPUTS])))

        base = evaluate()
        found = {name: set() for name in base}
        for i, state in enumerate(states):
            x = (c_double * n)(*x0)
            x[i] += DELTA * max(abs(x0[i]), 1e-2)
            s.setContinuousStates(x, n)
            for name, value in evaluate().items():
                if _changed(value, base[name]):
                    found[name].add(state)
            s.setContinuousStates(x0, n)
        for name in INPUTS:
            s.setReal([s.vr[name]], [START[name] + DELTA])
            for unknown, value in evaluate().items():
                if _changed(value, base[unknown]):
                    found[unknown].add(name)
            s.setReal([s.vr[name]], [START[name]])
        return found
    finally:
        s.terminate()
        s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
def test_plant_dependencies_are_the_ones_found_numerically(fmus, tmp_path):
    """Co-Simulation: each input moved in a fresh instance, at the first communication point (the
    state is the start state) and after 5 steps (the modal state); Model Exchange: every state and
    input moved, for J > 0 and J = 0 (condensed slope) and every output node. The union over these
    regimes is what the FMU declares, exactly: no missing dependency and no extra one."""
    fmu = fmus["plant", 2]
    folder = Path(extract(fmu, tmp_path / "plant"))
    found: dict[str, set[str]] = {}
    for steps in (0, 5):
        base = _cs_outputs(fmu, folder, steps, None)
        for name in INPUTS:
            moved = _cs_outputs(fmu, folder, steps, name)
            for output in OUTPUTS:
                if _changed(moved[output], base[output]):
                    found.setdefault(output, set()).add(name)
    for J in (Beam.experiment().J, 0.0):
        for node in range(N + 1):
            for unknown, knowns in _me_dependencies(fmu, folder, J, node).items():
                found.setdefault(unknown, set()).update(knowns)
    declared = _declared(fmu, "outputs") | _declared(fmu, "derivatives")
    assert set(declared) == set(found)
    wrong = {u: (sorted(declared[u]), sorted(found[u])) for u in declared if declared[u] != found[u]}
    assert not wrong, wrong  # unknown: (declared, found)
    # what the issue named, in the inputs' part of it
    inputs = {u: declared[u] & set(INPUTS) for u in OUTPUTS}
    assert inputs == {"tip": {"f"}, "tip_slope": set(), "w_node": {"f"}, "clamp_moment": {"f"},
                      "clamp_shear": {"f", "f_ddot"}, "energy": {"f", "f_dot"}}


def _declared_dependencies(fmu, initial: bool) -> dict[int, list[int]]:
    """value reference -> the dependencies modelDescription.xml declares (FMI 3.0, 2.4.8), read from the XML
    itself: an unknown without a dependencies attribute depends on every known (inputs, time, continuous states;
    in Initialization Mode also the parameters, and only the states with a start value); a variable that is no
    unknown (Output and ContinuousStateDerivative at run time, InitialUnknown before) has none."""
    import xml.etree.ElementTree as ET
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = list(root.find("ModelVariables"))
    states = {int(v.get("derivative")) for v in variables if v.get("derivative") is not None}

    def known(v) -> bool:
        vr, causality = int(v.get("valueReference")), v.get("causality", "local")
        if causality in ("input", "independent") or (initial and causality == "parameter"):
            return True
        return vr in states and (not initial or v.get("start") is not None)

    knowns = [int(v.get("valueReference")) for v in variables if known(v)]
    tags = ("InitialUnknown",) if initial else ("Output", "ContinuousStateDerivative")
    declared = {int(v.get("valueReference")): [] for v in variables}
    for u in root.find("ModelStructure"):
        if u.tag in tags:
            vr, deps = int(u.get("valueReference")), u.get("dependencies")
            declared[vr] = [int(d) for d in deps.split()] if deps is not None else [k for k in knowns if k != vr]
    return declared


def _fmi3_dependencies(s, vr: int) -> list[int]:
    """fmi3GetNumberOfVariableDependencies, then fmi3GetVariableDependencies: the independents (every element
    index 0, every kind fmi3Dependent: scalars, and no dependenciesKind declared)."""
    n = c_size_t()
    s.fmi3GetNumberOfVariableDependencies(s.component, vr, byref(n))
    k = n.value
    elements, independents, their_elements, kinds = (c_size_t * k)(), (c_uint * k)(), (c_size_t * k)(), (c_int * k)()
    s.fmi3GetVariableDependencies(s.component, vr, elements, independents, their_elements, kinds, k)
    assert list(elements) == [0] * k and list(their_elements) == [0] * k and list(kinds) == [5] * k  # fmi3Dependent
    return list(independents)


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("model", ["planner", "plant"])
def test_fmi3_get_variable_dependencies_answers_what_the_description_declares(fmus, tmp_path, model):
    """FMI 3.0, 2.2.9: "If this function is called before the fmi3ExitInitializationMode call, it returns the
    initial dependencies. If this function is called after [it], it returns the runtime dependencies." It used to
    return fmi3Error, which terminated the instance."""
    fmu = fmus[model, 3]
    s = slave3(fmu, tmp_path)
    for initial in (True, False):
        if not initial:
            initialized(s)
        declared = _declared_dependencies(fmu, initial)
        assert {vr: sorted(_fmi3_dependencies(s, vr)) for vr in declared} == {vr: sorted(d) for vr, d in
                                                                               declared.items()}
        assert any(declared.values())
    assert "unknown value reference" in rejected(s, s.fmi3GetNumberOfVariableDependencies, s.component, 2**31,
                                                 byref(c_size_t()))
    s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
def test_fmi3_declares_the_same_dependencies_and_the_planner_depends_on_time_only(fmus):
    plant2, plant3 = _declared(fmus["plant", 2], "outputs"), _declared(fmus["plant", 3], "outputs")
    assert plant3 == plant2 and all(deps is not None for deps in plant2.values())
    assert _declared(fmus["plant", 3], "derivatives") == _declared(fmus["plant", 2], "derivatives")
    omega = _declared(fmus["plant", 2], "initial")["omega[1]"]
    assert omega == {"L", "m", "J", *(f"{p}[{i}]" for p in ("rho", "EI") for i in range(1, N + 2))}
    # the planner: no input, no state; FMI 3 lists its one known, time; FMI 2 cannot (time is implicit
    # there) and leaves the attribute out, which means "every known", i.e. time
    assert all(deps == {"time"} for deps in _declared(fmus["planner", 3], "outputs").values())
    assert all(deps is None for deps in _declared(fmus["planner", 2], "outputs").values())
    md2 = read_model_description(fmus["planner", 2])
    assert not [v for v in md2.modelVariables if v.causality in ("input", "independent")] and not md2.derivatives
    assert _declared(fmus["planner", 2], "initial")["N"] == set()


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("key", [("planner", 2), ("planner", 3), ("plant", 2), ("plant", 3)])
def test_fmpy_validation_is_clean(fmus, key):
    assert validate_fmu(str(fmus[key])) == []


# ---- the FMI Library (libcosim) ---------------------------------------------------------------------

LIBCOSIM = textwrap.dedent("""
    import sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ssp, fmus = sys.argv[1], sys.argv[2:]
    execution = CosimExecution.from_step_size(step_size=10_000_000)
    for k, fmu in enumerate(fmus):
        assert execution.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name=f"fmu{k}")) >= 0
    assert execution.simulate_until(target_time=100_000_000)
    system = CosimExecution.from_ssp_file(ssp, step_size=1_000_000)
    assert system.simulate_until(target_time=100_000_000)
    print("ran", len(fmus), "FMUs and the SSP")
""")


@pytest.mark.fmu
@pytest.mark.slow
def test_libcosim_loads_both_fmus_and_the_ssp_with_an_empty_warning_log(fmus, tmp_path):
    """The FMI Library (libcosim's parser, and many commercial importers') used to log "Start attribute is
    required for this causality, variability and initial combination" for the declared FMI 2 time."""
    pytest.importorskip("libcosimpy", reason="libcosimpy (libcosim and the FMI Library, FMI 2) is not installed: "
                                             "pip install libcosimpy")
    plan = make_plan(*problem(2))
    system = build_system(plan, tmp_path, n_intervals=30, name="p2")
    ssp = export_ssp(plan, system, tmp_path / "system.ssp")
    script = tmp_path / "libcosim_load.py"
    script.write_text(LIBCOSIM)
    run = subprocess.run([sys.executable, str(script), str(ssp), str(fmus["planner", 2]), str(fmus["plant", 2]),
                          str(system.planner), str(system.plant)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "ran 4 FMUs and the SSP" in run.stdout
    log = [line for line in (run.stdout + run.stderr).splitlines() if re.search(r"\[(warning|error|fatal)\]", line)]
    assert log == []


@pytest.mark.fmu
@pytest.mark.slow
def test_fmi2_descriptions_leave_time_implicit_and_fmi3_declares_it(fmus):
    """FMI 2.0 (2.2.7): "If no variable is defined as independent, it is implicitly present with name = time
    and unit = s"; FMI 3.0 (2.4.7.4): "Exactly one variable of an FMU must be defined as independent"."""
    for model in ("planner", "plant"):
        assert not [v for v in read_model_description(fmus[model, 2]).modelVariables if v.causality == "independent"]
        independent = [v for v in read_model_description(fmus[model, 3]).modelVariables
                       if v.causality == "independent"]
        assert [(v.name, v.valueReference, v.start) for v in independent] == [("time", 0, None)]


# ---- refusals -------------------------------------------------------------------------------------


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("model, version", [("planner", 2), ("planner", 3), ("plant", 2), ("plant", 3)])
def test_do_step_with_a_zero_or_negative_step_is_refused_with_a_message(fmus, tmp_path, model, version):
    s = initialized(slave2(fmus[model, version], tmp_path) if version == 2 else slave3(fmus[model, version], tmp_path))
    for h in (0.0, -0.0, -1e-3):
        assert "h > 0" in rejected(s, s.doStep, 0.0, h)
        if version == 3:  # FMI 3.0, 2.3.1: an fmi3Error enters Terminated; a reset starts again
            assert TERMINATED in rejected(s, s.doStep, 0.0, 0.01)
            s.reset()
            initialized(s)
    s.doStep(0.0, 0.01)  # FMI 2: the refusals changed nothing, the instance steps on from t = 0
    s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_a_step_that_would_overflow_the_time_is_refused(fmus, tmp_path, version):
    """doStep(1e308, 1e308) at t = 1e308: t + h = inf. It used to return OK with time +inf."""
    fmu = fmus["planner", version]
    s = slave2(fmu, tmp_path) if version == 2 else slave3(fmu, tmp_path)
    initialized(s, start_time=1e308)
    assert "finite t + h > t" in rejected(s, s.doStep, 1e308, 1e308)
    if version == 3:  # in Terminated now (FMI 3.0, 2.3.1)
        s.reset()
        initialized(s, start_time=1e308)
    assert "finite t + h > t" in rejected(s, s.doStep, 1e308, 1.0)  # lost in t: t + h == t
    get = s.getReal if version == 2 else s.getFloat64
    assert all(math.isfinite(v) for v in get([s.vr[name] for name in ("f", "tip")]))
    s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
def test_input_derivatives_are_accepted_in_instantiated_and_act_on_the_first_step(fmus, tmp_path):
    """FMI 2.0 Co-Simulation table (4.2.4): fmi2SetRealInputDerivatives is allowed in instantiated. Set
    there, the derivative drives the first step exactly as when it is set after initialization."""
    fmu = fmus["plant", 2]
    results = []
    for when in ("instantiated", "step"):
        s = slave2(fmu, tmp_path / when)
        vr = [s.vr["f_ddot"]]
        if when == "instantiated":
            s.setRealInputDerivatives(vr, [1], [2.0])
        initialized(s)
        if when == "step":
            s.setRealInputDerivatives(vr, [1], [2.0])
        s.doStep(0.0, 0.05)
        results.append(s.getReal([s.vr[name] for name in OUTPUTS + INPUTS]))
        s.freeInstance()
    assert results[0] == results[1]
    assert dict(zip(OUTPUTS + INPUTS, results[0]))["f_ddot"] == pytest.approx(2.0 * 0.05)  # extrapolated


def _tiny_density_run(fmu, folder, rho: float, *, after_refusal: bool) -> tuple[list[str], list[float] | None]:
    """Co-Simulation with rho[4] = rho: the calls refused, and the outputs read at the end (None: refused).
    Without ``after_refusal`` the run stops at the first refused call."""
    s = slave2(fmu, folder)
    refused, values = [], None
    calls = [("fmi2SetReal(rho[4])", lambda: s.setReal([s.vr["rho[4]"]], [rho])),
             ("fmi2SetupExperiment", lambda: s.setupExperiment(None, 0.0)),
             ("fmi2EnterInitializationMode", s.enterInitializationMode),
             ("fmi2ExitInitializationMode", s.exitInitializationMode),
             *((f"fmi2DoStep({n * 0.01:g}, 0.01)", lambda n=n: s.doStep(n * 0.01, 0.01)) for n in range(3)),
             ("fmi2GetReal", lambda: s.getReal([s.vr[name] for name in OUTPUTS]))]
    try:
        for name, call in calls:
            before = len(s.log)
            try:
                values = call()
            except FMICallException as e:
                assert e.status == 3 and [m for m in s.log[before:] if m.status == 3], f"{name}: error without message"
                refused.append(name)
                values = None
                if not after_refusal:
                    break
            else:
                got = values if isinstance(values, list) else []
                assert all(math.isfinite(v) for v in got) or after_refusal, f"{name} returned OK with {got}"
        return refused, values
    finally:
        s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("rho", [1e-300, 5e-324, 1e-200])
def test_a_tiny_positive_density_is_refused_before_any_non_finite_output(fmus, tmp_path, rho):
    """rho[i] <= 1e-300 passed the parameter check and every later call returned OK with NaN/Inf. Now every
    call up to the first refusal (with a message) returns finite values, and a run without a refusal ends
    with finite outputs (1e-200: a node of negligible but representable mass)."""
    refused, values = _tiny_density_run(fmus["plant", 2], tmp_path, rho, after_refusal=False)
    assert refused or (values is not None and all(math.isfinite(v) for v in values))
    if rho == 5e-324:  # its mass rho h underflows to 0: the mesh check refuses it at once, at the set call
        assert refused == ["fmi2SetReal(rho[4])"]


@pytest.mark.fmu
@pytest.mark.slow
def test_no_read_after_a_refused_step_returns_ok_with_non_finite_values(fmus, tmp_path):
    refused, values = _tiny_density_run(fmus["plant", 2], tmp_path, 5e-324, after_refusal=True)
    assert refused[0] == "fmi2SetReal(rho[4])"
    assert values is None or all(math.isfinite(v) for v in values)


@pytest.mark.fmu
@pytest.mark.slow
def test_model_exchange_never_returns_ok_with_non_finite_derivatives_for_a_tiny_density(fmus, tmp_path):
    s = slave2(fmus["plant", 2], tmp_path, model=True)
    n = 2 * N + 2
    dx = (c_double * n)()
    try:
        s.setReal([s.vr["rho[4]"]], [5e-324])
        s.setupExperiment(None, 0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.enterContinuousTimeMode()
        s.getDerivatives(dx, n)
    except FMICallException:
        return  # refused: fine
    assert all(math.isfinite(v) for v in dx), list(dx)


# ---- log formats ------------------------------------------------------------------------------------

SHIPPED_C = [*sorted((ROOT / "fmukit" / "c").glob("*.[ch]")), *sorted((ROOT / "fmu_planner" / "fmu").glob("*.[ch]")),
             *sorted((ROOT / "plant" / "fmu").glob("*.[ch]"))]
#: C99 length modifiers that older Windows C runtimes (msvcrt.dll before VS 2015, which MinGW links by
#: default) print wrongly or not at all: z (size_t), j (intmax_t), t (ptrdiff_t), ll and hh
_BAD_FORMAT = re.compile(r"%[-+ #0]*(\d+|\*)?(\.(\d+|\*))?(z|j|t|ll|hh)[diouxXn]")


def _bad_formats() -> list[str]:
    hits = []
    for path in SHIPPED_C:
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if _BAD_FORMAT.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    return hits


def test_the_format_check_finds_what_it_looks_for():
    assert _BAD_FORMAT.search('fmu_error(inst, "got %zu", n)') and _BAD_FORMAT.search('"%5lld"')
    assert not _BAD_FORMAT.search('"%lu bytes, %d states, %.17g s, 100%%"')
    assert len(SHIPPED_C) >= 10


def test_no_shipped_source_uses_a_format_older_windows_runtimes_misprint():
    assert _bad_formats() == []


# ---- Model Exchange rules of the FMI 2.0.1 table still open ------------------------------------------

def _me_in_event_mode(fmu, folder):
    s = slave2(fmu, folder, model=True)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


@pytest.mark.fmu
@pytest.mark.slow
def test_me_set_time_in_event_mode_is_refused_for_the_plant(fmus, tmp_path):
    s = _me_in_event_mode(fmus["plant", 2], tmp_path)
    rejected(s, s.setTime, 0.5)


@pytest.mark.fmu
@pytest.mark.slow
def test_me_set_real_of_a_continuous_state_in_continuous_time_mode_is_accepted(fmus, tmp_path):
    s = _me_in_event_mode(fmus["plant", 2], tmp_path)
    s.enterContinuousTimeMode()
    s.setReal([s.vr["w[3]"]], [0.01])
    n = 2 * N + 2
    x = (c_double * n)()
    s.getContinuousStates(x, n)
    states = [u.variable.derivative.name for u in read_model_description(fmus["plant", 2]).derivatives]
    assert x[states.index("w[3]")] == 0.01


# ---- FMI 3: an error enters Terminated ------------------------------------------------------------------

#: how the FMUs refuse a call in Terminated (fmukit/c/fmu_core.c, fmu_allowed)
TERMINATED = "must not be called in terminated mode"
#: the message that goes with entering it after an error (fmukit/c/fmu_core.c, fmu_fmi3_status)
NOW_TERMINATED = "returned fmi3Error: the instance is now in Terminated (FMI 3.0, 2.3.1)"


def _fmi3_errors(s):
    """Calls that return fmi3Error in Step Mode, one of each kind (name, call): an invalid argument, a call
    the state forbids, a corrupted FMU state, a bad step."""
    blob = bytearray(s.serializeFMUState(s.getFMUState()))
    blob[len(blob) // 2] ^= 0xFF
    return [("invalid argument", lambda: s.setFloat64([2**31], [0.0])),
            ("not allowed in Step Mode", lambda: s.enterInitializationMode(startTime=0.0)),
            ("corrupted FMU state", lambda: s.deserializeFMUState(bytes(blob))),
            ("communication point", lambda: s.doStep(0.5, 0.01))]


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["invalid argument", "not allowed in Step Mode", "corrupted FMU state",
                                  "communication point"])
def test_fmi3_instance_is_terminated_after_an_error(fmus, tmp_path, kind):
    """FMI 3.0, 2.3.1 (super state FMU State Settable): "If any function called in super state FMUStateSettable
    returns fmi3Error, the FMU enters state Terminated." There only the getters, the FMU state functions,
    fmi3Reset and fmi3FreeInstance are allowed (2.3.1, 2.3.8 "State: Terminated"); 2.2.4 (fmi3Error): "it is
    possible to restore a previously retrieved FMU state by calling fmi3SetFMUState or to reset the instance by
    calling fmi3Reset"."""
    s = initialized(slave3(fmus["plant", 3], tmp_path))
    outputs = [s.vr[name] for name in OUTPUTS]

    def start():
        s.setFloat64([s.vr["f_ddot"]], [2.0])  # the cart accelerates: the beam moves
        for n in range(3):
            s.doStep(n * 0.01, 0.01)

    start()
    at_3 = s.getFloat64(outputs)
    earlier = s.getFMUState()
    s.doStep(0.03, 0.01)
    at_4 = s.getFloat64(outputs)
    assert at_4 != at_3
    call = dict(_fmi3_errors(s))[kind]
    said = rejected(s, call)
    assert NOW_TERMINATED in said and said.count(NOW_TERMINATED) == 1
    since = len(s.log)
    # nothing that changes the instance or steps it is accepted, each refusal naming the state
    assert TERMINATED in rejected(s, s.doStep, 0.04, 0.01)
    assert TERMINATED in rejected(s, s.setFloat64, [s.vr["f"]], [0.0])
    assert TERMINATED in rejected(s, s.terminate)
    assert TERMINATED in rejected(s, s.exitInitializationMode)
    assert "fmi3SetInt8 " + TERMINATED in rejected(s, s.setInt8, [], [])  # a type without variables too
    assert NOW_TERMINATED not in "\n".join(e.message for e in s.log[since:])  # entered once, said once
    # what Terminated allows: the last values (for debugging), the FMU state functions (the planner's output
    # derivatives too: the fuzzer probes them there; the plant has none)
    assert s.getFloat64(outputs) == at_4
    blob = s.serializeFMUState(s.getFMUState())
    assert len(blob) > 0
    s.setDebugLogging(True, [])
    # fmi3SetFMUState of a state taken in Step Mode: Step Mode again, stepping as it did
    s.setFMUState(earlier)
    assert s.getFloat64(outputs) == at_3
    s.doStep(0.03, 0.01)
    assert s.getFloat64(outputs) == at_4
    # and fmi3Reset after a second error: Instantiated, a new run like the first
    rejected(s, s.doStep, 0.5, 0.01)
    s.reset()
    initialized(s)
    start()
    s.doStep(0.03, 0.01)
    assert s.getFloat64(outputs) == at_4
    s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
def test_fmi3_error_in_initialization_mode_enters_terminated_too(fmus, tmp_path):
    """An illegal argument in Initialization Mode is an fmi3Error like any other: Terminated, not Initialization
    Mode."""
    s = slave3(fmus["plant", 3], tmp_path)
    s.enterInitializationMode(startTime=0.0)
    said = rejected(s, s.setFloat64, [2**31], [1.0])
    assert "unknown value reference 2147483648" in said and NOW_TERMINATED in said
    assert TERMINATED in rejected(s, s.exitInitializationMode)
    assert TERMINATED in rejected(s, s.setFloat64, [s.vr["rho[4]"]], [1.0])
    s.reset()
    initialized(s)
    s.doStep(0.0, 0.01)
    s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("phase", ["instantiated", "initialization", "step"])
def test_fmi3_a_refused_value_is_discard_and_the_instance_goes_on(fmus, tmp_path, phase):
    """FMI 3.0, 2.2.4: fmi3Discard "the FMU is in the same state as before the call [...] the computation may
    continue", with "handling of min/max violation" as its example. A value outside the declared range
    (rho[4] = 5e-324, below the declared 1e-6 that keeps every node mass normal; dt = 0) or not finite is
    refused at the set call with fmi3Discard, the old value kept, and the instance runs on as without the call."""
    def run(refuse: bool):
        s = slave3(fmus["plant", 3], tmp_path / f"{phase}{refuse}")
        bad = [("rho[4]", 5e-324, "is outside [1e-06, 1000000]"), ("dt", 0.0, "is outside [1e-06, 1]"),
               ("f_ddot", math.inf, "must be a finite number")]
        if phase != "instantiated":
            s.enterInitializationMode(startTime=0.0)
        if phase == "step":
            s.exitInitializationMode()
            bad = bad[1:]  # rho is fixed: cannot be set in Step Mode at all
        for name, value, rule in bad if refuse else []:
            assert rule in discarded(s, s.setFloat64, [s.vr[name]], [value])
        if phase == "instantiated":
            s.enterInitializationMode(startTime=0.0)
        if phase != "step":
            s.exitInitializationMode()
        for n in range(3):
            s.doStep(n * 0.01, 0.01)
        values = s.getFloat64([s.vr[name] for name in [*OUTPUTS, "rho[4]", "dt", "f_ddot"]])  # the old values kept
        s.freeInstance()
        return values

    assert run(refuse=True) == run(refuse=False)


@pytest.mark.fmu
@pytest.mark.slow
def test_fmi3_probing_an_optional_function_keeps_the_instance(fmus, tmp_path):
    """Directional and adjoint derivatives, configuration mode and discrete-state evaluation are not provided:
    refused with fmi3Discard and a message, and the instance steps on."""
    s = initialized(slave3(fmus["planner", 3], tmp_path))
    c, one, vr = s.component, (c_double * 1)(), (c_uint * 1)(s.vr["f"])
    for name, call in [("fmi3GetDirectionalDerivative", lambda: s.fmi3GetDirectionalDerivative(c, vr, 1, vr, 1, one,
                                                                                                 1, one, 1)),
                       ("fmi3GetAdjointDerivative", lambda: s.fmi3GetAdjointDerivative(c, vr, 1, vr, 1, one, 1, one,
                                                                                         1)),
                       ("fmi3EnterConfigurationMode", lambda: s.fmi3EnterConfigurationMode(c)),
                       ("fmi3EvaluateDiscreteStates", lambda: s.fmi3EvaluateDiscreteStates(c))]:
        assert f"{name}" in discarded(s, call) and "is not supported" in s.log[-1].message
    s.doStep(0.0, 0.01)
    assert math.isfinite(s.getFloat64([s.vr["f"]])[0])
    s.freeInstance()


@pytest.mark.fmu
@pytest.mark.slow
def test_fmi2_goes_on_after_a_refused_argument(fmus, tmp_path):
    """FMI 2.0 asks nothing of the FMU after fmi2Error beyond accepting fmi2Reset, fmi2SetFMUstate and
    fmi2FreeInstance (2.1.3; 3.2.3: "The behavior of an FMU is undefined for such a calling sequence"): a refused
    argument leaves the instance as it was, so an importer that retries gets the same result as without the
    refusal."""
    results = []
    for refuse in (False, True):
        s = initialized(slave2(fmus["plant", 2], tmp_path / str(refuse)))
        s.doStep(0.0, 0.01)
        if refuse:
            assert "must be a finite number" in rejected(s, s.setReal, [s.vr["f"]], [math.nan])
        s.doStep(0.01, 0.01)
        results.append(s.getReal([s.vr[name] for name in OUTPUTS]))
        s.freeInstance()
    assert results[0] == results[1]


LONG_STEP = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[2])
    from fmi_harness import slave2
    from fmpy.fmi1 import FMICallException
    s = slave2(sys.argv[1], sys.argv[3])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([s.vr["dt"]], [1e-6])  # the declared min
    s.exitInitializationMode()
    t0 = time.perf_counter()
    try:
        s.doStep(0.0, 2000.0)  # 2e9 sub-steps: under the INT_MAX ceiling of plant.c
        print("done", time.perf_counter() - t0)
    except FMICallException:
        print("refused", time.perf_counter() - t0, s.log[-1].message)
""")


@pytest.mark.fmu
@pytest.mark.slow
def test_one_step_of_the_plant_does_bounded_work(fmus, tmp_path):
    script = tmp_path / "long_step.py"
    script.write_text(LONG_STEP)
    try:  # the timeout only guards against a hang (a loaded machine must not fail it); the check is "refused"
        run = subprocess.run([sys.executable, str(script), str(fmus["plant", 2]), str(Path(__file__).parent),
                              str(tmp_path / "fmu")], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("one doStep ran for more than 120 s")
    assert run.returncode == 0 and run.stdout.startswith("refused"), run.stdout + run.stderr[-2000:]

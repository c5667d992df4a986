"""The planner FMU (fmu_planner.fmu): validated, simulated by three masters
(fmpy, a C host without Python, libcosim), compared with the Python planner."""
from __future__ import annotations

import functools
import itertools
import math
import re
import subprocess
import zipfile
from collections import OrderedDict
from ctypes import c_double, c_void_p
from pathlib import Path

import numpy as np
import pytest
from c_host import HOST_PREAMBLE  # tests/ is on sys.path (conftest)
from fmi_harness import initialized, rejected, slave2, slave3, value_references
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from flatbeam.fmu_planner.flat_output import PlanError
from flatbeam.fmu_planner.fmu import OUTPUTS, export_planner_fmu
from flatbeam.fmu_planner.fmu.export import T_MARGIN, parameter_box, remainder
from flatbeam.fmu_planner.planner import PROBLEMS, Transfer, make_plan, problem
from flatbeam.fmukit.build import CFLAGS
from flatbeam.symbolic.generating import generating_functions

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

TOL = 1e-12  # relative to max |signal|
CHANGED = {"T": 2.5, "p_end": -0.3}  # set as parameters, compared with a plan built with them


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("planner")
    return {(k, v): export_planner_fmu(folder / f"planner{k}_fmi{v}.fmu", *problem(k), fmi_version=v)
            for k in (1, 2) for v in (2, 3)}


@functools.lru_cache(maxsize=None)
def _gf():
    return generating_functions(problem(2)[0], N=20, digits=30)


def reference(k, T=None, s=None, p_start=None, p_end=None):
    """The Python plan of Problem k with the values of the FMU parameters given."""
    spec = dict(PROBLEMS[k])
    for key, value in (("T", T), ("s", s), ("start", p_start), ("end", p_end)):
        if value is not None:
            spec[key] = value
    return _plan(tuple(sorted(spec.items())))


@functools.lru_cache(maxsize=None)
def _plan(spec):
    return make_plan(problem(2)[0], Transfer(**dict(spec)), gf=_gf())


def series_derivative(plan, t, k, name="input"):
    """d^k/dt^k of the series of ``name`` at times t in [0, T] (the planner's formula, any k)."""
    P = plan.flat_output(t, 2 * plan.N + k)
    c = np.array([float(v) / plan.T ** (2 * l) for l, v in enumerate(getattr(plan.coefficients, name)[: plan.N + 1])])
    return (c[:, None] * P[k::2][: plan.N + 1]).sum(axis=0) / plan.T**k


def assert_close(got, want, what):
    err = np.max(np.abs(np.asarray(got) - want)) / np.max(np.abs(want))
    assert err <= TOL, f"{what}: relative error {err:.2e}"


# ---- the model description and what the FMU ships -------------------------------

def test_every_variant_validates_and_declares_its_interface(fmus):
    for (k, version), fmu in fmus.items():
        assert validate_fmu(str(fmu)) == [], (k, version)
        md = read_model_description(fmu)
        assert (md.modelExchange is not None) == (version == 2)
        assert md.coSimulation.maxOutputDerivativeOrder == 3
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
        v = {x.name: x for x in md.modelVariables}
        assert {n: v[n].causality for n in OUTPUTS} == dict.fromkeys(OUTPUTS, "output")
        assert v["T"].variability == v["s"].variability == v["t_start"].variability == "tunable"
        # T and s: the box of the plan (parameter_box; test_the_declared_box_is_what_the_c_check_accepts)
        box = parameter_box(reference(k))
        assert (float(v["s"].min), float(v["s"].max), float(v["s"].start)) == (box.s_min, box.s_max, 1.5)
        assert (float(v["T"].min), float(v["T"].max), float(v["T"].start)) == (box.T_min, box.T_max, 3.0)
        assert 0.2 < box.T_min < 0.3 and box.T_max == 1e6 and 1.15 < box.s_min < 1.25 and box.s_max == 1.99
        # Problem 1 starts from a non-rest state: that piece is baked in, only p_end is a parameter
        assert ("p_start" in v) == (k == 2) and float(v["p_end"].start) == 0.0
        with zipfile.ZipFile(fmu) as zf:
            names = set(zf.namelist())
            header = zf.read("sources/plan_data.h").decode()
        assert {"sources/planner.c", "sources/gevrey.c", "sources/gevrey.h", "sources/config.h"} <= names
        assert ("sources/buildDescription.xml" in names) == (version == 3)
        # the c_l baked in are the doubles nearest to them, written as mantissa * 2^exponent
        block = header[header.index("PLAN_INPUT["):header.index("};")]
        baked = [math.ldexp(float(m), int(e)) for m, e in re.findall(r"\{([-0-9.e]+), (-?\d+)\}", block)]
        assert baked == [float(c) for c in reference(k).coefficients.input[:21]]
        assert ("PLAN_START_TERMS" in header) == (k == 1)


@pytest.mark.parametrize("version", [2, 3])
def test_sources_compile_with_warnings_as_errors(fmus, tmp_path, version):
    folder = Path(extract(fmus[1, version], tmp_path / "fmu"))
    md = read_model_description(fmus[1, version])
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert files == ["planner.c", "gevrey.c", "motion.c", "fmu_core.c", f"fmi{version}_functions.c"]
    subprocess.run(["cc", *CFLAGS, *files, "-o", str(tmp_path / "rebuilt.so"), "-lm"], cwd=folder / "sources",
                   check=True, capture_output=True)


def test_export_rejects_what_cannot_be_baked_in(tmp_path):
    class Cubic:
        def derivatives(self, t, order):
            return np.zeros((order + 1, np.size(t)))

    beam, _ = problem(2)
    with pytest.raises(PlanError, match="only numbers .* and exponential polynomials"):
        export_planner_fmu(tmp_path / "x.fmu", beam, Transfer(start=Cubic(), end=0.0))
    with pytest.raises(PlanError, match="needs 1.03 <= s < 2"):
        export_planner_fmu(tmp_path / "x.fmu", beam, Transfer(s=1.02))
    with pytest.raises(ValueError, match="fmi_version"):
        export_planner_fmu(tmp_path / "x.fmu", beam, Transfer(), fmi_version=1)
    assert not (tmp_path / "x.fmu").exists()


# ---- outputs against the Python planner ------------------------------------------

VARIANTS = [(2, "CoSimulation"), (2, "ModelExchange"), (3, "CoSimulation")]


@pytest.mark.parametrize("params", [{}, CHANGED, {"T": 2.0, "s": 1.8, "t_start": 0.5}],
                         ids=["as-built", "T-and-end", "T-s-start-time"])
@pytest.mark.parametrize("version, fmi_type", VARIANTS)
@pytest.mark.parametrize("k", [1, 2])
def test_outputs_match_the_python_planner(fmus, k, version, fmi_type, params):
    t_start = params.get("t_start", 0.0)
    stop = t_start + params.get("T", 3.0) + 0.5  # past the end: the outputs hold
    r = simulate_fmu(fmus[k, version], fmi_type=fmi_type, start_values=params, stop_time=stop,
                     output_interval=0.005, output=list(OUTPUTS))
    assert r["time"][0] == 0.0 and r["time"][-1] == pytest.approx(stop) and len(r) > 600
    plan = reference(k, **{n: v for n, v in params.items() if n != "t_start"})
    want = plan.signals(r["time"] - t_start)
    for name in OUTPUTS:
        assert_close(r[name], getattr(want, name), f"{name} at the communication points")


@pytest.mark.parametrize("version", [2, 3])
def test_output_derivatives_are_those_of_the_outputs(fmus, tmp_path, version):
    fmu = fmus[1, version]
    s = slave2(fmu, tmp_path) if version == 2 else slave3(fmu, tmp_path)
    initialized(s, t_start=0.3)
    get = s.getReal if version == 2 else s.getFloat64
    derivatives = s.getRealOutputDerivatives if version == 2 else s.getOutputDerivatives
    asked = [("f", 1), ("f", 2), ("f", 3), ("f_dot", 3), ("f_ddot", 1), ("f_ddot", 3), ("tip", 2),
             ("tip_slope", 3)]
    plan, h = reference(1), 0.02
    got, outputs = [], []
    for n in range(200):  # to t = 4: before, during and after the motion
        s.doStep(n * h, h)
        got.append(derivatives([s.vr[name] for name, _ in asked], [k for _, k in asked]))
        outputs.append([n * h + h, *get([s.vr[name] for name in ("f_dot", "f_ddot")])])  # the master's time
    got, outputs = np.array(got), np.array(outputs)
    t = outputs[:, 0] - 0.3  # as the FMU computes it: the derivatives jump at t = 0 (non-rest start)
    moving = (t >= 0) & (t < plan.T)
    shift = {"f": 0, "f_dot": 1, "f_ddot": 2, "tip": 0, "tip_slope": 0}
    for j, (name, k) in enumerate(asked):
        series = {"tip": "tip", "tip_slope": "tip_slope"}.get(name, "input")
        assert_close(got[moving, j], series_derivative(plan, t[moving], k + shift[name], series), f"{name}^({k})")
        assert np.all(got[~moving, j] == 0.0)  # the outputs are held there
    assert np.array_equal(got[moving, :2], outputs[moving, 1:])  # der(f) = f_dot, der(f, 2) = f_ddot
    assert "not available" in rejected(s, derivatives, [s.vr["f"]], [4])
    assert "not available" in rejected(s, derivatives, [s.vr["T"]], [1])
    if version == 2:
        s.terminate()  # FMI 3: the refused calls above left it in Terminated (FMI 3.0, 2.3.1)
    s.freeInstance()


# ---- every output and output derivative at random points; the table against the direct evaluation ----

#: A plan with a non-rest end (the beam still moving at T) besides Problem 1's non-rest start
NON_REST_END = dict(T=3.0, s=1.5, N=20, start=0.4, end="0.1 + 0.2*t*exp(-3*t)")
#: The signals of the FMU, in the order of planner.c: f^(0..5), tip^(0..3), tip slope^(0..3)
SIGNALS = [("input", k) for k in range(6)] + [("tip", k) for k in range(4)] + [("tip_slope", k) for k in range(4)]
#: How each is read through FMI: (output, derivative order; 0 = getReal)
READS = [("f", 0), ("f_dot", 0), ("f_ddot", 0), ("f_ddot", 1), ("f_ddot", 2), ("f_ddot", 3),
         ("tip", 0), ("tip", 1), ("tip", 2), ("tip", 3), ("tip_slope", 0), ("tip_slope", 1), ("tip_slope", 2),
         ("tip_slope", 3)]
RANDOM_TOL = 1e-13  # of each signal's largest value on [0, T]


@pytest.fixture(scope="module")
def cases(fmus, tmp_path_factory):
    """name -> (Python plan, FMI 2 FMU): Problems 1 and 2 as exported, and the non-rest end."""
    folder = tmp_path_factory.mktemp("non-rest-end")
    end_plan = make_plan(problem(2)[0], Transfer(**NON_REST_END), gf=_gf())
    return {"problem 1": (reference(1), fmus[1, 2]), "problem 2": (reference(2), fmus[2, 2]),
            "non-rest end": (end_plan, export_planner_fmu(folder / "end.fmu", problem(2)[0], Transfer(**NON_REST_END)))}


def python_signals(plan, t):
    """The 14 signals of the Python planner at times t in [0, T], shape (14, len(t))."""
    return np.array([series_derivative(plan, np.clip(t, 0.0, plan.T), k, name) for name, k in SIGNALS])


@pytest.mark.parametrize("case", ["problem 1", "problem 2", "non-rest end"])
def test_every_output_and_derivative_matches_the_python_planner_at_random_points(cases, tmp_path, case):
    plan, fmu = cases[case]
    rng = np.random.default_rng(15)
    # random points on [0, T], dense near the ends (where the Gevrey step is flat) and some outside
    times = np.concatenate((rng.uniform(0.0, plan.T, 1500), plan.T * 10.0 ** rng.uniform(-9, -1, 100),
                            plan.T * (1 - 10.0 ** rng.uniform(-9, -1, 100)), rng.uniform(plan.T, plan.T + 0.5, 20)))
    times = np.unique(times)
    s = slave2(fmu, tmp_path)
    initialized(s)
    got, t = [], 0.0
    plain = [s.vr[name] for name, order in READS if order == 0]
    ders = [(s.vr[name], order) for name, order in READS if order > 0]
    for t_next in times:
        s.doStep(t, t_next - t)
        t = t_next
        y = s.getReal(plain)
        d = s.getRealOutputDerivatives([v for v, _ in ders], [o for _, o in ders])
        got.append(y[:3] + d[:3] + y[3:4] + d[3:6] + y[4:5] + d[6:9])
    s.terminate()
    s.freeInstance()
    got = np.array(got).T
    moving = times < plan.T
    want = python_signals(plan, times)
    scale = np.abs(python_signals(plan, np.linspace(0.0, plan.T, 3001))).max(axis=1)
    for q, (name, k) in enumerate(SIGNALS):
        # derivatives are those of the held outputs after T (0); the values hold their end values
        expected = want[q] if k == 0 or READS[q][1] == 0 else np.where(moving, want[q], 0.0)
        err = np.max(np.abs(got[q] - expected)) / scale[q]
        assert err <= RANDOM_TOL, f"{case}: {name}^({k}) off by {err:.2e} of its largest value"


PROBE = Path(__file__).resolve().parent / "c" / "planner_probe.c"


@pytest.fixture(scope="module")
def probes(cases, tmp_path_factory):
    """case -> (probe program compiled against the case's FMU sources, its declared box)."""
    folder = tmp_path_factory.mktemp("probes")
    out = {}
    for name, (_, fmu) in cases.items():
        sources = Path(extract(fmu, folder / name.replace(" ", "-"))) / "sources"
        exe = sources.parent / "probe"
        subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(sources),
                        str(PROBE), str(sources / "gevrey.c"), str(sources / "motion.c"),
                        "-o", str(exe), "-lm"],
                       check=True, capture_output=True)
        v = {x.name: x for x in read_model_description(fmu).modelVariables}
        out[name] = exe, (float(v["T"].min), float(v["T"].max), float(v["s"].min), float(v["s"].max))
    return out


def probe_run(exe, T, s, tau=()):
    """(exit status, header numbers, piece edges, table, direct, direct's |term| sums, stderr)."""
    folder = exe.parent
    np.asarray(tau, dtype=np.float64).tofile(folder / "tau.bin")
    with open(folder / "tau.bin", "rb") as stdin:
        run = subprocess.run([str(exe), repr(T), repr(s)], stdin=stdin, capture_output=True, text=True,
                             env={"PROBE_OUT": str(folder / "out.bin")}, timeout=120)
    if run.returncode != 0:
        return run.returncode, None, None, None, None, None, run.stderr
    head, edges = run.stdout.splitlines()[:2]
    words = head.split()
    info = {words[i]: float(words[i + 1]) for i in range(0, len(words), 2)}
    data = np.fromfile(folder / "out.bin").reshape(-1, 3, int(info["signals"]))
    return 0, info, np.array(edges.split(), dtype=float), data[:, 0].T, data[:, 1].T, data[:, 2].T, run.stderr


def corners(box):
    T_min, T_max, s_min, s_max = box
    return [(T_min, s_min), (T_min, s_max), (T_max, s_min), (T_max, s_max), (3.0, s_min), (3.0, s_max)]


def table_expected(case, T, s) -> bool:
    """Where the table must build: T >= 0.5 s and s in [1.25, 1.95] (a non-rest end: also T <= 300 s).
    Elsewhere in the box the direct evaluation itself jumps by more than 1e-13 of the signals' largest
    values (the series cancels at the shortest T with s near 2 or near s_min; a non-rest end piece
    q(T - t) is evaluated at T (1 - tau), whose rounding grows with T), the table cannot be checked
    against it, and the FMU evaluates the series at every step instead (as before the table)."""
    return T >= 0.5 and 1.25 <= s <= 1.95 and (case != "non-rest end" or T <= 300.0)


@pytest.mark.parametrize("case", ["problem 1", "problem 2", "non-rest end"])
def test_the_table_agrees_with_the_direct_evaluation(probes, case):
    exe, box = probes[case]
    rng = np.random.default_rng(11)
    for T, s in [(3.0, 1.5), (0.5, 1.5), (1.0, 1.25), (1.0, 1.95), (300.0, 1.5), (box[0], 1.5), *corners(box)]:
        status, info, edges, *_ = probe_run(exe, T, s)
        assert status == 0 and (info["pieces"] > 0 or not table_expected(case, T, s)), (T, s, info)
        if info["pieces"] < 0:
            continue
        # dense random points, the ends (flat to all orders) approached geometrically, every piece boundary
        # and its neighbours, and outside [0, 1] (held)
        near = 10.0 ** np.linspace(-15, -1, 60)
        tau = np.concatenate((rng.uniform(0, 1, 8000), near, 1 - near, edges, np.nextafter(edges, -1),
                              np.nextafter(edges, 2), edges + 1e-9, edges - 1e-9, [-0.5, 0.0, 1.0, 1.5]))
        _, info, _, table, direct, sizes, _ = probe_run(exe, T, s, tau)
        largest, noise = np.abs(direct).max(axis=1), 32 * np.finfo(float).eps * sizes.max(axis=1)
        bound = np.maximum(info["tolerance"] * largest, noise)  # what the build checked, per signal
        err = np.abs(table - direct).max(axis=1)
        assert np.all(err <= 2 * bound), (T, s, err / largest)
        held = (tau <= 0) | (tau >= 1)
        assert np.array_equal(table[:, held], direct[:, held])  # the stored end values are the direct ones
        if (T, s) == (3.0, 1.5):  # the plan as exported: 1e-14 of each signal's largest value
            assert info["tolerance"] == 1e-14 and np.all(err <= 2e-14 * largest), err / largest
            assert info["pieces"] <= 40 and info["build_seconds"] < 0.1


@pytest.mark.parametrize("case", ["problem 1", "problem 2", "non-rest end"])
def test_the_declared_box_is_what_the_c_check_accepts(probes, cases, case):
    """Every (T, s) on a grid of the declared box, its corners included, passes the FMU's own check
    (model_check: the box, then the series' convergence) and gets its table; just outside is refused."""
    exe, (T_min, T_max, s_min, s_max) = probes[case]
    for T in np.geomspace(T_min, T_max, 6):
        for s in np.linspace(s_min, s_max, 6):
            status, info, *_, stderr = probe_run(exe, float(T), float(s))
            assert status == 0, (T, s, stderr)
            assert info["pieces"] > 0 or not table_expected(case, T, s), (T, s, info)
    for T, s, what in [(math.nextafter(T_min, 0), 1.5, "T"), (math.nextafter(T_max, math.inf), 1.5, "T"),
                       (3.0, math.nextafter(s_min, 0), "s"), (3.0, math.nextafter(s_max, 2), "s")]:
        status, *_, stderr = probe_run(exe, T, s)
        assert status == 3 and f"{what} = " in stderr and "is outside" in stderr, (T, s, stderr)
    # the box ends where the series stops converging (at T_min / T_MARGIN), not before
    plan = cases[case][0]
    assert remainder(plan, T_min / T_MARGIN, s_min) <= 1e-3 < remainder(plan, T_min / T_MARGIN, s_min - 2e-3)
    assert s_max == 1.99  # the upper limit of the box's search: the series converges up to there


def test_fmu_state_round_trip_and_no_jump_of_tunable_parameters(fmus, tmp_path):
    """A change of the scripted move's parameters after it started is refused (the outputs would jump) and
    changes nothing; an FMU state restores the outputs and continues bit for bit."""
    fmu = fmus[2, 2]
    s = slave2(fmu, tmp_path)
    vr = s.vr
    initialized(s)
    out = [vr[n] for n in OUTPUTS]  # FMI 2 declares no time (it is implicit)

    def advance(t0, t1, h=0.05):
        for n in range(round((t1 - t0) / h)):
            s.doStep(t0 + n * h, h)
        return s.getReal(out)

    def planned(plan, t):
        return [getattr(plan.signals([t]), n)[0] for n in OUTPUTS]

    at_1 = advance(0.0, 1.0)
    state = s.getFMUstate()
    for name, value in CHANGED.items():  # mid-move: refused, "T 3 -> 2 at 1.5 s moves f by 0.2 m" no more
        assert "cannot change any more" in rejected(s, s.setReal, [vr[name]], [value])
    assert s.getReal([vr["p_end"], vr["T"]]) == [0.0, 3.0]
    assert advance(1.0, 2.0) == pytest.approx(planned(reference(2), 2.0), rel=1e-13)
    s.setFMUstate(state)
    assert s.getReal(out) == at_1
    restored = s.deSerializeFMUstate(s.serializeFMUstate(state))
    at_2 = advance(1.0, 2.0)
    assert at_2 == pytest.approx(planned(reference(2), 2.0), rel=1e-13)
    s.setFMUstate(restored)
    assert s.getReal(out) == at_1
    assert advance(1.0, 2.0) == at_2  # and the continuation is bit for bit the same
    s.freeFMUstate(restored)
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()


def test_tunable_parameters_take_effect_before_the_move(fmus, tmp_path):
    """Before t_start the scripted move can be retuned (the outputs are at rest at p_start: no jump)."""
    s = slave2(fmus[2, 2], tmp_path)
    vr = s.vr
    initialized(s, t_start=1.0)
    s.doStep(0.0, 0.5)
    s.setReal([vr["p_end"], vr["T"]], [-0.3, 2.5])
    assert "before the current time" in rejected(s, s.setReal, [vr["t_start"]], [0.25])
    t = 0.5
    for _ in range(30):
        s.doStep(t, 0.05)
        t += 0.05
    plan = reference(2, **CHANGED)
    assert s.getReal([vr["f"]])[0] == pytest.approx(plan.signals([t - 1.0]).f[0], rel=1e-13)
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_a_reset_instance_runs_bit_for_bit_as_a_fresh_one(fmus, tmp_path, version):
    """A reset keeps the planner's caches (the Gevrey tables, the table of the signals and the convergence
    verdict, keyed on T, s, p_start, p_end): whatever ran before, the instance then runs exactly as a fresh
    one, with the same parameters and with other ones; a deserialized state's caches are rebuilt."""
    fmu = fmus[1, version]
    fmi3 = version == 3
    make = (lambda d: slave3(fmu, d)) if fmi3 else (lambda d: slave2(fmu, d))
    get = (lambda s, vrs: s.getFloat64(vrs)) if fmi3 else (lambda s, vrs: s.getReal(vrs))

    def run(inst, **parameters):
        initialized(inst, **parameters)
        out = [inst.vr[n] for n in OUTPUTS]
        rows = [get(inst, out)]
        for n in range(40):
            inst.doStep(n * 0.1, 0.1)
            rows.append(get(inst, out))
        return rows

    def fresh(**parameters):
        inst = make(tmp_path / f"fresh{len(parameters)}")
        rows = run(inst, **parameters)
        inst.terminate()
        inst.freeInstance()
        return rows

    nominal, other, longer = fresh(), fresh(T=2.5, s=1.7, p_end=-0.3), fresh(T=3.5)
    assert nominal != other and nominal != longer
    s = make(tmp_path / "reused")
    assert run(s) == nominal
    s.reset()
    assert run(s) == nominal  # the kept caches, the same keys
    s.reset()
    assert run(s, T=3.5) == longer  # one key differs: rebuilt
    s.reset()
    assert run(s, T=2.5, s=1.7, p_end=-0.3) == other
    get_state, serialize, deserialize, set_state = (
        (s.getFMUState, s.serializeFMUState, s.deserializeFMUState, s.setFMUState) if fmi3 else
        (s.getFMUstate, s.serializeFMUstate, s.deSerializeFMUstate, s.setFMUstate))
    blob = serialize(get_state())  # taken with T = 2.5 ...
    s.reset()
    assert run(s) == nominal  # ... and with the default values again after the reset
    set_state(deserialize(blob))  # its caches zeroed: rebuilt from its parameters on the next read
    assert get(s, [s.vr[n] for n in OUTPUTS]) == other[-1]
    s.reset()
    assert run(s) == nominal
    s.terminate()
    s.freeInstance()


def test_the_box_is_remembered_across_runs_and_recomputed_from_a_damaged_entry(tmp_path, monkeypatch):
    import json

    import flatbeam.fmu_planner.fmu.export as export

    monkeypatch.setenv("FLATBEAM_BUILD_CACHE", str(tmp_path))
    plan = reference(2, T=2.9)  # a transfer no other test asks for
    monkeypatch.setattr(export, "_BOXES", OrderedDict())
    box = parameter_box(plan)  # computed, and written
    entries = list(tmp_path.rglob("planner-box-1-*.json"))
    assert len(entries) == 1
    compute = export._box
    monkeypatch.setattr(export, "_BOXES", OrderedDict())  # a new run: only the entry is left
    monkeypatch.setattr(export, "_box", lambda *a: pytest.fail("the box was computed again"))
    assert parameter_box(plan) == box
    entries[0].write_text("{not json")  # a damaged entry: computed again, and written again
    monkeypatch.setattr(export, "_BOXES", OrderedDict())
    monkeypatch.setattr(export, "_box", compute)
    assert parameter_box(plan) == box and json.loads(entries[0].read_text())["T_min"] == box.T_min.hex()


def test_the_boxes_kept_in_a_process_are_bounded(tmp_path, monkeypatch):
    """A sweep exports many plans in one process: only the last BOXES_KEPT boxes stay in memory."""
    import flatbeam.fmu_planner.fmu.export as export

    monkeypatch.setenv("FLATBEAM_BUILD_CACHE", str(tmp_path))
    monkeypatch.setattr(export, "_BOXES", OrderedDict())
    monkeypatch.setattr(export, "BOXES_KEPT", 2)
    monkeypatch.setattr(export, "_box", lambda plan, T0, s0: export.ParameterBox(T0, 1e6, s0, s0))  # cheap
    plans = [reference(2, T=T) for T in (2.7, 2.8, 2.9)]
    for plan in plans + [plans[1]]:
        parameter_box(plan)
    assert len(export._BOXES) == 2
    assert [key[-2] for key in export._BOXES] == [2.9, 2.8]  # the least recently used (2.7) went first


# ---- errors: bad values and wrong call sequences ------------------------------------

def test_bad_parameters_are_rejected_with_a_message(fmus, tmp_path):
    fmu = fmus[2, 2]
    s = slave2(fmu, tmp_path)
    vr = s.vr
    s.setupExperiment(startTime=0.0)
    box = parameter_box(reference(2))
    assert "must be a finite number" in rejected(s, s.setReal, [vr["T"]], [math.nan])
    assert f"outside [{box.T_min!r}, 1000000]" in rejected(s, s.setReal, [vr["T"]], [-1.0])
    assert f"outside [{box.s_min!r}, {box.s_max!r}]" in rejected(s, s.setReal, [vr["s"]], [1.02])
    # a refused value is printed with every digit it has: just below the bound is not the bound
    below = math.nextafter(box.T_min, 0.0)
    assert f"\"T\" = {below!r} is outside [{box.T_min!r}, 1000000]" in rejected(s, s.setReal, [vr["T"]], [below])
    assert "must be a finite number" in rejected(s, s.setReal, [vr["p_end"]], [math.inf])
    assert "calculated parameter \"N\"" in rejected(s, s.setInteger, [vr["N"]], [3])
    s.enterInitializationMode()
    # T = 0 and s = 2 are outside [min, max] (what the FMU accepts), refused at the call itself
    assert "\"T\" = 0 is outside" in rejected(s, s.setReal, [vr["T"]], [0.0])
    assert "\"s\" = 2 is outside" in rejected(s, s.setReal, [vr["s"]], [2.0])
    assert "\"T\" = 0.2 is outside" in rejected(s, s.setReal, [vr["T"]], [0.2])
    s.exitInitializationMode()
    assert s.getInteger([vr["N"]]) == [20]

    s.doStep(0.0, 0.5)
    before = s.getReal([vr["f"]])
    # pairs where the series has not converged (s = 1.1 at T = 3), or overflows (s = 1.05: the step rises
    # within ~1e-7 T), are outside the box: refused by the bounds, before any check of the pair
    assert "\"s\" = 1.1 is outside" in rejected(s, s.setReal, [vr["s"]], [1.1])
    assert "\"T\" = 0.1 is outside" in rejected(s, s.setReal, [vr["T"], vr["s"]], [0.1, 1.9])
    assert "\"s\" = 1.05 is outside" in rejected(s, s.setReal, [vr["s"]], [1.05])
    assert s.getReal([vr["T"], vr["s"], vr["f"]]) == [3.0, 1.5] + before  # a rejected call changes nothing
    s.terminate()
    assert "must not be called in terminated mode" in rejected(s, s.doStep, 0.5, 0.1)
    s.reset()
    assert "fmi2DoStep must not be called in instantiated mode" in rejected(s, s.doStep, 0.0, 0.1)
    assert s.dll.fmi2SetTime(c_void_p(s.component), c_double(1.0)) == 3  # a Model Exchange function
    assert "is a Model Exchange function" in s.log[-1].message
    s.freeInstance()


def _corners(fmu) -> tuple[list[str], list[tuple[float, ...]]]:
    """The parameters with their declared [min, max] (from the FMU's description) and every corner of that box."""
    bounds = {v.name: (float(v.min), float(v.max)) for v in read_model_description(fmu).modelVariables
              if v.causality == "parameter"}
    return list(bounds), list(itertools.product(*bounds.values()))


@pytest.mark.parametrize("k, version", [(1, 2), (2, 2), (2, 3)])
def test_every_corner_of_the_declared_ranges_initializes_and_runs(fmus, tmp_path, k, version):
    """The declared min and max are exactly what the planner accepts (issue 21): every parameter at either bound,
    all at once (the box's worst case: T at its shortest with s at either end, the rest positions and t_start at
    their extremes), initializes and steps with finite outputs, before the motion, in it and after it; and each
    parameter next to a bound but outside is refused at the set call. The declared ranges are read from the
    description, the run is the FMU's own."""
    fmu = fmus[k, version]
    names, corners = _corners(fmu)
    s = slave2(fmu, tmp_path) if version == 2 else slave3(fmu, tmp_path)
    get, set_ = (s.getReal, s.setReal) if version == 2 else (s.getFloat64, s.setFloat64)
    for corner in corners:
        values = dict(zip(names, corner))
        for t in (values["t_start"] - 1.0, values["t_start"] + values["T"] / 2, values["t_start"] + values["T"] + 1):
            s.reset()
            initialized(s, start_time=t, **values)
            s.doStep(t, 1e-3)
            out = get([s.vr[n] for n in ("f", "f_dot", "f_ddot", "tip", "tip_slope")])
            assert all(math.isfinite(v) for v in out), (values, t, out)
    s.reset()
    for name, (lo, hi) in zip(names, zip(*[corners[0], corners[-1]])):
        for x in (math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)):
            with pytest.raises(FMICallException):
                set_([s.vr[name]], [x])
            assert f"\"{name}\" = {x!r} is outside" in s.log[-1].message
    s.freeInstance()


# ---- other masters: a C program without Python, libcosim ------------------------------

HOST_C = HOST_PREAMBLE + r"""
int main(int argc, char **argv) {
    void *lib = argc == 3 ? dlopen(argv[1], RTLD_NOW | RTLD_LOCAL) : NULL;
    fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
    const fmi2ValueReference params[2] = {VR_T, VR_P_END}, out = VR_F;
    const fmi2Real values[2] = {2.5, -0.3};
    fmi2Real f;
    fmi2Component c;
    if (!lib) return 1;
    LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2DoStep); LOAD(fmi2GetReal);
    LOAD(fmi2Terminate); LOAD(fmi2FreeInstance);
    c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 3.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2SetReal(c, params, 2, values) != fmi2OK ||
        fmi2ExitInitializationMode(c) != fmi2OK) return 3;
    for (int n = 0; n < 300; n++) {
        if (fmi2DoStep(c, n * 0.01, 0.01, fmi2True) != fmi2OK || fmi2GetReal(c, &out, 1, &f) != fmi2OK) return 4;
        printf("%.17g %.17g\n", (n + 1) * 0.01, f);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    dlclose(lib);
    return 0;
}
"""


@pytest.mark.parametrize("k", [1, 2])
def test_c_host_without_python_steps_the_fmu(fmus, tmp_path, k):
    fmu = fmus[k, 2]
    folder = Path(extract(fmu, tmp_path / "fmu"))
    vr = value_references(fmu)
    (tmp_path / "host.c").write_text(HOST_C)
    host = tmp_path / "host"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", f"-DVR_T={vr['T']}",
                    f"-DVR_P_END={vr['p_end']}", f"-DVR_F={vr['f']}", "-I", str(folder / "sources"),
                    str(tmp_path / "host.c"), "-o", str(host), "-ldl"], check=True, capture_output=True)
    run = subprocess.run([str(host), str(folder / "binaries/linux64/flatbeam_planner.so"),
                          read_model_description(fmu).guid], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    t, f = np.loadtxt(run.stdout.splitlines()).T
    assert len(t) == 300
    assert_close(f, reference(k, **CHANGED).signals(t).f, "f in the C host")


@pytest.mark.parametrize("k", [1, 2])
def test_libcosim_runs_the_fmu(fmus, k):
    pytest.importorskip("libcosimpy", reason="libcosimpy (the Open Simulation Platform's libcosim, FMI 2) "
                                             "is not installed: pip install libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.FATAL)  # libcosim's FMI Library logs every XML detail it reads
    execution = CosimExecution.from_step_size(step_size=10_000_000)  # ns
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmus[k, 2]), instance_name="planner"))
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for name, value in CHANGED.items():
        assert execution.real_initial_value(index, vr[name], value)
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    for name in OUTPUTS:
        assert observer.start_time_series(index, vr[name], CosimVariableType.REAL)
    assert execution.simulate_until(target_time=3_000_000_000)
    plan = reference(k, **CHANGED)
    for name in OUTPUTS:
        times, _, values = observer.time_series_real_samples(index, vr[name], from_step=0, sample_count=400)
        t = np.array(times) * 1e-9
        assert len(t) >= 299 and t[-1] > 2.9
        assert_close(values, getattr(plan.signals(t), name), f"{name} in libcosim")

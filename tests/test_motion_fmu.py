"""The planner FMU's motion block (issue 23): moves on command from the input target, each from the ladder of
designs baked in at export, against the Python move-sequence planner (fmu_planner.moves) and the Hermite FE
plant; and the no-jump rule for the scripted move's parameters."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmi_harness import checker, discarded, initialized, rejected, slave2, slave3  # tests/ is on sys.path (conftest)
from fmpy.validation import validate_fmu

from flatbeam.fmu_planner.fmu.export import export_planner_fmu, motion_ladder
from flatbeam.fmu_planner.limits import Limits
from flatbeam.fmu_planner.moves import COLUMN, RATIO, MoveSequence, design, kinematic
from flatbeam.fmu_planner.planner import AUTO_N_MAX, problem
from flatbeam.plant import CartSamples, HermiteBeam, simulate
from flatbeam.symbolic.generating import generating_functions

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

# Problem 2's move and the peaks of its T = 3 s plan as limits (README), a stroke around its positions
LIMITS = Limits(position=(-0.05, 0.45), velocity=0.578141, acceleration=2.51921, jerk=29.0674)
H = 1e-3
T_SCRIPTED = 3.0  # the scripted move (Problem 2: 0.4 -> 0 in 3 s) ends here; the commands come after it
T_END = 14.0
OUT = ("f", "f_dot", "f_ddot", "tip", "tip_slope")
TOL = 1e-12  # of each signal's largest value


def command(t: float) -> float:
    """Seven targets: a long move, a change during it and a reversal (the latest wins), a short move, a
    change at every step for 0.1 s, one out of the stroke (refused), a last long move."""
    if t < 3.2:
        return 0.0
    if t < 3.6:
        return 0.35
    if t < 3.7:
        return 0.30
    if t < 7.0:
        return 0.05
    if t < 8.5:
        return 0.07
    if t < 8.6:
        return 0.2 + (t - 8.5)
    if t < 11.0:
        return 0.29
    if t < 11.5:
        return 0.6
    return 0.4


@pytest.fixture(scope="module")
def ladder():
    beam, tr = problem(2)
    return motion_ladder(beam, tr, LIMITS)


@pytest.fixture(scope="module")
def fmus(ladder, tmp_path_factory):
    folder = tmp_path_factory.mktemp("motion")
    beam, tr = problem(2)
    return {v: export_planner_fmu(folder / f"motion{v}.fmu", beam, tr, fmi_version=v, platforms="host",
                                  limits=LIMITS) for v in (2, 3)}


def _times():
    t, out = 0.0, [0.0]
    while t < T_END - 0.5 * H:  # accumulated as the FMU accumulates its time
        t += H
        out.append(t)
    return np.array(out)


def _get(inst, vrs):
    return list((inst.getReal if hasattr(inst, "getReal") else inst.getFloat64)(vrs))


def _set(inst, vrs, values):
    (inst.setReal if hasattr(inst, "setReal") else inst.setFloat64)(vrs, values)


def _outputs(inst, vr, names=OUT):
    return _get(inst, [vr[n] for n in names])


def _derivatives(inst, vr, fmi):
    """f''' and f^(5) (the third derivatives of f and f_ddot)."""
    if fmi == 2:
        return list(inst.getRealOutputDerivatives([vr["f"], vr["f_ddot"]], [3, 3]))
    return list(inst.getOutputDerivatives([vr["f"], vr["f_ddot"]], [3, 3]))


def _run_cs(fmu, folder, fmi, times):
    inst = (slave2 if fmi == 2 else slave3)(fmu, folder)
    vr = inst.vr
    initialized(inst)
    rows, flags = [], []
    get_bool = inst.getBoolean
    for i in range(len(times)):
        if i:
            _set(inst, [vr["target"]], [command(times[i - 1])])
            inst.doStep(times[i - 1], times[i] - times[i - 1])
        rows.append(_outputs(inst, vr) + (_derivatives(inst, vr, fmi) if i else [0.0, 0.0]))
        flags.append((get_bool([vr["moving"]])[0], *(int(v) for v in _ints(inst, vr))))
    log = list(inst.log)
    inst.terminate()
    inst.freeInstance()
    return np.array(rows), np.array(flags, dtype=float), log


def _ints(inst, vr):
    get = inst.getInteger if hasattr(inst, "getInteger") else inst.getInt32
    return get([vr["move"], vr["refused"]])


def _reference(ladder, times):
    """The Python planner from the end of the scripted move (at rest at 0, the target's start value 0)."""
    seq = MoveSequence(ladder, position=0.0, target=0.0)
    after = times >= T_SCRIPTED
    t = times[after]
    targets = [command(x) for x in t]
    out = seq.cosimulate(t, targets)
    return after, out, seq


def _signal_columns(out):
    sig = out["signals"]
    return np.column_stack([sig[:, COLUMN[n]] for n in OUT] + [sig[:, 3], sig[:, 5]])


@pytest.fixture(scope="module")
def cs_runs(fmus, ladder, tmp_path_factory):
    times = _times()
    runs = {fmi: _run_cs(fmus[fmi], tmp_path_factory.mktemp(f"cs{fmi}"), fmi, times) for fmi in (2, 3)}
    return times, runs, _reference(ladder, times)


def test_motion_fmus_validate(fmus):
    for fmu in fmus.values():
        assert validate_fmu(str(fmu)) == []


def test_cs_reproduces_the_python_planner(cs_runs):
    times, runs, (after, ref, seq) = cs_runs
    want = _signal_columns(ref)
    scale = np.abs(want).max(axis=0)
    scale[scale == 0] = 1.0
    assert len(seq.moves) == 6 and len(seq.refused) == 1  # 0.35, 0.05 (0.30 overtaken), 0.07, 0.2, 0.29, 0.4
    for fmi, (rows, flags, log) in runs.items():
        got = rows[after]
        err = np.abs(got[1:] - want[1:]).max(axis=0) / scale[:]
        assert err.max() <= TOL, (fmi, err)
        assert np.array_equal(flags[after][:, 0].astype(bool), ref["moving"])
        # the FMU counts the scripted move as move 1
        assert np.array_equal(flags[after][:, 1], ref["move"] + 1)
        assert np.array_equal(flags[after][:, 2], ref["refused"])


# Model Exchange (targets at events, time events at move ends): tests/test_motion_me.py


def test_outputs_never_jump(cs_runs):
    """Consecutive samples differ by at most the largest derivative times the step (f, f', f'', tip)."""
    times, runs, _ = cs_runs
    rows = runs[2][0]
    pairs = (("f", "f_dot"), ("f_dot", "f_ddot"), ("f_ddot", 5))  # f''' is column 5
    for name, der in pairs:
        q = rows[:, OUT.index(name)]
        d = rows[:, OUT.index(der) if isinstance(der, str) else der]
        bound = np.abs(d).max() * H * 1.01 + 1e-15
        assert np.abs(np.diff(q)).max() <= bound, name
    tip = rows[:, OUT.index("tip")]
    assert np.abs(np.diff(tip)).max() <= 2.0 * np.abs(np.diff(rows[:, 0])).max() + 1e-12


def test_rest_residual_on_the_fe_plant(cs_runs, ladder):
    """The FMU's command through the Hermite FE plant (n = 50): the tip at every rest within 1e-8 m."""
    times, runs, (after, ref, seq) = cs_runs
    rows, flags, _ = runs[2]
    t = times[after] - times[after][0]
    cart = CartSamples(t, rows[after][:, 0], rows[after][:, 1], rows[after][:, 2])
    beam, _ = problem(2)
    res = simulate(HermiteBeam(beam, 50), cart, float(t[-1]), H)
    moving = flags[after][:, 0].astype(bool)
    rest = ~moving
    rest[:1] = False
    resid = np.abs(res.tip[rest] - rows[after][rest, 0])
    assert resid.max() <= 1e-8, resid.max()
    assert np.ptp(rows[after][:, 0]) > 0.3  # it moved


def test_every_move_within_the_limits(cs_runs, ladder):
    """Per move: the design's continuous (refined) peaks of f', f'', f''' times |d| / D within the limits;
    and the FMU's samples within them too."""
    _, runs, (_, _, seq) = cs_runs
    for mv in seq.moves:
        des = ladder.designs[mv.rung]
        assert abs(mv.distance) <= des.distance * (1 + 1e-12)
        for row in des.report.rows:
            if row.name in ("velocity", "acceleration", "jerk"):
                assert row.peak * abs(mv.distance) / des.distance <= row.limit, (mv, row)
    rows = runs[2][0][cs_runs[0] >= T_SCRIPTED]  # the moves on command
    for col, limit in ((1, LIMITS.velocity), (2, LIMITS.acceleration), (5, LIMITS.jerk)):
        assert np.abs(rows[:, col]).max() <= limit


def test_ladder_durations_against_the_fastest(ladder):
    """Each rung holds every limit at its distance, and a move just above the rung below (the slowest case
    of the interval) takes at most RATIO x the fastest plan for that distance."""
    beam, _ = problem(2)
    gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    assert all(d.report.ok for d in ladder.designs)
    assert [d.T for d in ladder.designs] == sorted(d.T for d in ladder.designs)
    for i in range(1, len(ladder.designs)):  # every interval (D_(i-1), D_i], just above its lower end
        d = ladder.designs[i - 1].distance * 1.02
        fastest = design(beam, d, kinematic(LIMITS), gf).T
        assert ladder.duration(d) <= RATIO * fastest, (d, ladder.duration(d), fastest)


def test_refused_target_keeps_the_axis(fmus, tmp_path):
    inst = slave2(fmus[2], tmp_path)
    vr = inst.vr
    initialized(inst)
    t = 0.0
    while t < 3.0:
        inst.doStep(t, 0.01)
        t += 0.01
    for bad in (0.6, -1.0):
        inst.setReal([vr["target"]], [bad])
        before = len(inst.log)
        inst.doStep(t, 0.01)  # the step goes on, as a warning (fmi2Warning = 1) with one line; the target does not
        warned = [e.message for e in inst.log[before:] if e.status == 1]
        assert len(warned) == 1 and f"target = {bad:g} is outside the stroke" in warned[0], warned
        assert "refused, the axis stays at 0 m" in warned[0]
        t += 0.01
        assert inst.getReal([vr["f"]])[0] == 0.0 and not inst.getBoolean([vr["moving"]])[0]
        before = len(inst.log)
        inst.doStep(t, 0.01)
        assert not [e for e in inst.log[before:] if e.status == 1]  # reported once
        t += 0.01
    assert inst.getInteger([vr["refused"]])[0] == 2
    with pytest.raises(Exception):
        inst.setReal([vr["target"]], [math.nan])  # non-finite: refused at the set call by the runtime
    inst.terminate()
    inst.freeInstance()


@pytest.mark.parametrize("name,value", [("T", 2.0), ("s", 1.8), ("p_end", 0.1), ("t_start", 0.5)])
def test_no_parameter_change_jumps(fmus, tmp_path, name, value):
    """During the scripted move (and after it) a change of its parameters is refused and the outputs go on
    as before; before t_start it takes effect (no jump: the outputs are still at the start position)."""
    for fmi in (2, 3):
        inst = (slave2 if fmi == 2 else slave3)(fmus[fmi], tmp_path / f"{fmi}{name}")
        vr = inst.vr
        initialized(inst, t_start=1.0)
        _set(inst, [vr[name]], [value if name != "t_start" else 2.0])  # before the move: accepted
        _set(inst, [vr[name]], [{"T": 3.0, "s": 1.5, "p_end": 0.0, "t_start": 1.0}[name]])  # and back
        t = 0.0
        for _ in range(150):
            inst.doStep(t, 0.01)
            t += 0.01
        f_prev = _get(inst, [vr["f"]])[0]
        call = rejected if fmi == 2 else discarded
        message = call(inst, _set, inst, [vr[name]], [value])
        assert "cannot change any more" in message
        inst.doStep(t, 0.01)
        f_now = _get(inst, [vr["f"]])[0]
        assert abs(f_now - f_prev) < 0.01 * 0.6  # one step of the unchanged plan
        inst.terminate()
        inst.freeInstance()


CONFIG = """[limits]
position = [-0.05, 0.45]
velocity = 0.578141
acceleration = 2.51921
jerk = 29.0674
"""


def _cs_signals(fmu, folder, t_end, h=H):
    inst = slave2(fmu, folder)
    vr = inst.vr
    initialized(inst)
    t, times, rows = 0.0, [0.0], [_outputs(inst, vr)]
    while t < t_end - 0.5 * h:
        inst.doStep(t, h)
        t += h
        times.append(t)
        rows.append(_outputs(inst, vr))
    inst.terminate()
    inst.freeInstance()
    return np.array(times), np.array(rows)


@pytest.mark.parametrize("robust", ["", "[robust]\nm = 0.1\n"])
def test_export_fastest_delivers_the_plan_fastest_prints(tmp_path, capsys, robust):
    """`export planner-fmu --fastest` carries the shaped (or robust) plan of `plan --fastest --family shaped`:
    f, f', f'', tip and tip slope within 1e-12 of each signal's largest value."""
    from flatbeam.fmu_planner.limits import load_limits
    from flatbeam.fmu_planner.robust import load_robust, robust_frequencies
    from flatbeam.fmu_planner.shaped import CLI_WIDTH_FACTORS, default_width, shaped_fastest
    from flatbeam.integration.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG + robust)
    out = tmp_path / "p.fmu"
    assert main(["export", "planner-fmu", str(out), "--config", str(cfg), "--fastest", "--platforms", "host"]) == 0
    beam, tr = problem(2)
    limits, spec = load_limits(cfg), load_robust(cfg)
    freqs = robust_frequencies(beam, spec) if spec is not None else ()
    w0 = default_width(limits, -0.4)  # the widths plan --fastest tries (plan_limits._shaped)
    plan = shaped_fastest(beam, 0.4, 0.0, limits, s_values=(1.9,), w_values=tuple(round(w0 * f, 4) for f in
                          CLI_WIDTH_FACTORS), robust_frequencies=freqs).plan
    from fmpy import read_model_description

    described = {v.name: v.description for v in read_model_description(str(out)).modelVariables}
    assert described["T"].startswith("Not used: the scripted move is the baked-in shaped flat output")
    times, rows = _cs_signals(out, tmp_path / "x", plan.T + 0.3)
    sig = plan.signals(times)
    for j, name in enumerate(OUT):
        want = getattr(sig, name)
        scale = np.abs(want).max() or 1.0
        assert np.abs(rows[:, j] - want).max() <= TOL * scale, name


def test_export_of_a_violated_limit_is_refused(tmp_path, capsys):
    from flatbeam.integration.cli import main

    cfg = tmp_path / "l.toml"
    cfg.write_text("[limits]\nvelocity = 1e-9\n")
    out = tmp_path / "p.fmu"
    assert main(["export", "planner-fmu", str(out), "--config", str(cfg), "--platforms", "host"]) == 3
    assert "VIOLATED" in capsys.readouterr().out and not out.exists()


@pytest.mark.parametrize("fmi, interface", [(2, "cs"), (2, "me"), (3, "cs")])
def test_the_fuzzer_finds_nothing(fmus, fmi, interface):
    """tests/fmi_fuzz.py on the motion block (random sequences with the target input, NaN/Inf, bound rounds)."""
    fuzzer = Path(__file__).with_name("fmi_fuzz.py")
    run = subprocess.run([sys.executable, str(fuzzer), str(fmus[fmi]), "--interface", interface, "--sequences", "300",
                          "--seed", "5"], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["violations"] == [] and result["counts"]["sequences"] == 300, result


def test_fmi_compliance_checker_reports_nothing(fmus, tmp_path):
    exe = checker("fmuCheck")
    run = subprocess.run([exe, "-l", "3", "-s", "14", "-o", str(tmp_path / "out.csv"), "-t", str(tmp_path),
                          str(fmus[2])], capture_output=True, text=True, timeout=300)
    report = run.stdout + run.stderr
    assert run.returncode == 0, report[-3000:]
    assert re.search(r"FMU reported:\s+0 warning\(s\) and error\(s\)", report), report[-3000:]
    assert re.search(r"Checker reported:\s+0 Warning\(s\)\s+0 Error\(s\)", report), report[-3000:]


def test_libcosim_runs_the_command_signal(fmus, ladder):
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed: pip install libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.FATAL)
    step = 10_000_000  # ns: 10 ms
    execution = CosimExecution.from_step_size(step_size=step)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmus[2]), instance_name="planner"))
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    n = round(T_END / 0.01)
    times, rows = [0.0], []
    for i in range(n):
        t = i * 0.01
        manipulator.slave_real_values(index, [vr["target"]], [command(t)])
        assert execution.step()
        times.append((i + 1) * step * 1e-9)
        rows.append(observer.last_real_values(index, [vr[name] for name in OUT]))
    times = np.array(times)
    seq = MoveSequence(ladder, position=0.0, target=0.0)
    after = times[1:] >= T_SCRIPTED
    start = int(np.argmax(times >= T_SCRIPTED))
    ref = seq.cosimulate(times[start:], [command(x) for x in times[start:]])
    want = _signal_columns(ref)[1:, :5]
    got = np.array(rows)[after][-len(want):]
    scale = np.abs(want).max(axis=0)
    scale[scale == 0] = 1.0
    assert len(seq.moves) >= 5 and (np.abs(got - want).max(axis=0) / scale).max() <= TOL


def test_the_fmu_says_what_it_was_checked_against(fmus, ladder, tmp_path):
    import zipfile

    from fmpy import read_model_description

    md = read_model_description(str(fmus[2]))
    assert "checked against the limits velocity 0.578141, acceleration 2.51921, jerk 29.0674" in md.description
    assert md.description.rstrip(")").count("OK") >= 1
    with zipfile.ZipFile(fmus[2]) as zf:
        html = zf.read("documentation/index.html").decode()
    assert "motion block: limits" in html and f"rung {len(ladder.designs)}:" in html
    inst = slave2(fmus[2], tmp_path)
    vr = inst.vr
    initialized(inst)
    k = len(ladder.designs)
    assert inst.getInteger([vr["motion.verdict"]]) == [1]
    assert _get(inst, [vr["motion.stroke_min"], vr["motion.stroke_max"]]) == list(LIMITS.position)
    assert _get(inst, [vr[f"motion.duration[{i + 1}]"] for i in range(k)]) == [d.T for d in ladder.designs]
    for name in ("velocity", "acceleration", "jerk"):
        limit = _get(inst, [vr[f"limit.{name}"]])[0]
        assert limit == getattr(LIMITS, name)
        assert max(_get(inst, [vr[f"peak.{name}[{i + 1}]"] for i in range(k)])) <= limit
    inst.terminate()
    inst.freeInstance()


def test_a_target_during_the_scripted_move_waits_for_its_end(fmus, ladder, tmp_path):
    """The scripted move (0.4 -> 0 in 3 s) is move 1; a target set during it starts at its end (t = 3 s)."""
    inst = slave2(fmus[2], tmp_path)
    vr = inst.vr
    initialized(inst)
    t, h = 0.0, 0.01
    seen = []
    while t < 3.0 + ladder.duration(0.2) + 0.2:
        if abs(t - 1.0) < 0.5 * h:
            _set(inst, [vr["target"]], [0.2])
        inst.doStep(t, h)
        t += h
        seen.append((t, inst.getInteger([vr["move"]])[0], inst.getBoolean([vr["moving"]])[0], _get(inst, [vr["f"]])[0]))
    moves = np.array([s[1] for s in seen])
    times = np.array([s[0] for s in seen])
    assert moves[times < 2.99].max() == 1 and moves[-1] == 2
    assert times[np.argmax(moves == 2)] == pytest.approx(3.0, abs=h)
    assert seen[-1][3] == pytest.approx(0.2, abs=1e-15) and not seen[-1][2]
    inst.terminate()
    inst.freeInstance()


def test_export_system_of_a_violated_limit_is_refused(tmp_path, capsys):
    from flatbeam.integration.cli import main

    cfg = tmp_path / "l.toml"
    cfg.write_text("[limits]\nvelocity = 1e-9\n")
    out = tmp_path / "s.ssp"
    assert main(["export", "system", str(out), "--config", str(cfg), "-n", "20", "--platforms", "host"]) == 3
    assert "VIOLATED" in capsys.readouterr().out and not out.exists()

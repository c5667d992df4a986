"""The planner FMU's motion block in Model Exchange (issue 23): a target starts its move at an event, and
every move's end is a time event, so a remembered target starts exactly when the move before it comes to
rest. Checked against the Python move-sequence planner (fmu_planner.moves.MoveSequence.model_exchange) and
the Hermite FE plant, through fmpy's own ME simulation (input events, CVode) and through a hand-written
fixed-step importer that sets the target between integrator steps (the step-event path)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmi_harness import initialized, rejected, slave2  # tests/ is on sys.path (conftest)

from flatbeam.fmu_planner.fmu.export import export_planner_fmu, motion_ladder
from flatbeam.fmu_planner.limits import Limits
from flatbeam.fmu_planner.moves import COLUMN, MoveSequence
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.plant import CartSamples, HermiteBeam, simulate

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

# Problem 2 (0.4 -> 0 in 3 s, the scripted move) with its T = 3 s peaks as limits and a stroke around it
LIMITS = Limits(position=(-0.05, 0.45), velocity=0.578141, acceleration=2.51921, jerk=29.0674)
H = 2e-3
T_SCRIPTED, T_END = 3.0, 14.0
OUT = ("f", "f_dot", "f_ddot", "tip", "tip_slope")
TOL = 1e-12  # of each signal's largest value


def command(t: float) -> float:
    """Seven targets: a long move, a change during it and a reversal (the latest wins), a short move, a
    change at every step for 0.1 s, one out of the stroke (refused), a last long move."""
    for until, value in ((3.2, 0.0), (3.6, 0.35), (3.7, 0.30), (7.0, 0.05), (8.5, 0.07)):
        if t < until:
            return value
    if t < 8.6:
        return 0.2 + (t - 8.5)
    return 0.29 if t < 11.0 else 0.6 if t < 11.5 else 0.4


def grid() -> np.ndarray:
    return np.arange(round(T_END / H) + 1) * H  # the points fmpy samples: start + n * interval


def changes(times) -> list[tuple[float, float]]:
    """(time, new target) at every grid point where the command changes."""
    values = [command(t) for t in times]
    return [(float(times[i]), values[i]) for i in range(1, len(times)) if values[i] != values[i - 1]]


@pytest.fixture(scope="module")
def ladder():
    beam, tr = problem(2)
    return motion_ladder(beam, tr, LIMITS)


@pytest.fixture(scope="module")
def fmu(ladder, tmp_path_factory):
    beam, tr = problem(2)
    return export_planner_fmu(tmp_path_factory.mktemp("me") / "motion.fmu", beam, tr, fmi_version=2,
                              platforms="host", limits=LIMITS)


@pytest.fixture(scope="module")
def reference(ladder):
    """The Python planner from the end of the scripted move (at rest at 0, the target's start value 0)."""
    times = grid()
    after = times >= T_SCRIPTED
    seq = MoveSequence(ladder, position=0.0, target=0.0)
    out = seq.model_exchange(changes(times), times[after])
    return after, out, seq


def _columns(out) -> np.ndarray:
    return np.column_stack([out["signals"][:, COLUMN[n]] for n in OUT])


@pytest.fixture(scope="module")
def fmpy_run(fmu):
    """fmpy's ME simulation: the command as a staircase (input events), CVode, samples on the grid."""
    from fmpy import simulate_fmu

    times = grid()
    rows = [(0.0, 0.0)]
    for t, value in changes(times):
        rows += [(t, rows[-1][1]), (t, value)]
    rows.append((T_END, rows[-1][1]))
    signal = np.array(rows, dtype=[("time", float), ("target", float)])
    messages = []
    res = simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=T_END, output_interval=H, input=signal,
                       output=[*OUT, "moving", "move", "refused"], logger=lambda *a: messages.append(a),
                       debug_logging=False, record_events=False)
    assert np.allclose(res["time"], times, rtol=0, atol=1e-12)
    return res, messages


def _check_against(rows, moving, move, refused, reference):
    after, ref, seq = reference
    want = _columns(ref)
    scale = np.abs(want).max(axis=0)
    scale[scale == 0] = 1.0
    err = (np.abs(rows[after] - want).max(axis=0) / scale)
    assert err.max() <= TOL, err
    assert np.array_equal(moving[after], ref["moving"])
    assert np.array_equal(move[after], ref["move"] + 1)  # the FMU counts the scripted move as move 1
    assert np.array_equal(refused[after], ref["refused"])


def test_reference_makes_the_moves_of_the_command(reference, ladder):
    """0.35 (0.30 overtaken by 0.05, the latest wins), 0.05, 0.07, 0.2 (the ramp's first value, at rest; its
    later values overtaken by 0.29), 0.29, 0.4; 0.6 refused. A remembered target starts at the end of the
    move before it, exactly."""
    _, _, seq = reference
    assert [round(m.start + m.distance, 12) for m in seq.moves] == [0.35, 0.05, 0.07, 0.2, 0.29, 0.4]
    assert len(seq.refused) == 1 and seq.refused[0][1] == 0.6
    first, second = seq.moves[:2]
    assert second.t0 == first.t0 + ladder.designs[first.rung].T  # a time event, not the next grid point


def test_fmpy_model_exchange_reproduces_the_python_planner(fmpy_run, reference):
    res, _ = fmpy_run
    rows = np.column_stack([res[n] for n in OUT])
    _check_against(rows, res["moving"].astype(bool), res["move"], res["refused"], reference)


def test_the_refused_target_is_a_warning_with_one_line(fmpy_run):
    _, messages = fmpy_run
    warned = [m for m in messages if m[2] == 1]  # (component, instance, status, category, message)
    assert len(warned) == 1, warned
    text = warned[0][4].decode() if isinstance(warned[0][4], bytes) else str(warned[0][4])
    assert "target = 0.6 is outside the stroke" in text and "fmi2NewDiscreteStates" in text


def _fixed_step_importer(fmu, folder, times):
    """A fixed-step ME importer: at each grid point the target is set in Continuous-Time Mode and
    fmi2CompletedIntegratorStep asks for the event; the FMU's time events are honoured between grid points."""
    inst = slave2(fmu, folder, model=True)
    vr = inst.vr
    initialized(inst)

    def event():
        inst.enterEventMode()
        while True:
            info = inst.newDiscreteStates()
            if not info[0]:
                break
        inst.enterContinuousTimeMode()
        return info[5] if info[4] else math.inf

    next_event = event()
    rows, flags = [], []
    for i, t in enumerate(times):
        while next_event < t:
            inst.setTime(next_event)
            next_event = event()
        inst.setTime(t)
        inst.setReal([vr["target"]], [command(t)])
        step_event, _ = inst.completedIntegratorStep()
        if step_event or next_event <= t:
            next_event = event()
        rows.append(inst.getReal([vr[n] for n in OUT]))
        flags.append((inst.getBoolean([vr["moving"]])[0], *inst.getInteger([vr["move"], vr["refused"]])))
    inst.terminate()
    inst.freeInstance()
    return np.array(rows), np.array(flags, dtype=float)


def test_a_target_set_between_integrator_steps_starts_at_a_step_event(fmu, reference, tmp_path):
    rows, flags = _fixed_step_importer(fmu, tmp_path, grid())
    _check_against(rows, flags[:, 0].astype(bool), flags[:, 1], flags[:, 2], reference)


def test_no_output_jumps(fmpy_run):
    """Consecutive samples differ by at most the largest derivative times the step (f, f', f'', tip)."""
    res, _ = fmpy_run
    for name, der in (("f", "f_dot"), ("f_dot", "f_ddot")):
        assert np.abs(np.diff(res[name])).max() <= np.abs(res[der]).max() * H * 1.01 + 1e-15, name
    f_ddot_steps = np.abs(np.diff(res["f_ddot"])).max()
    assert f_ddot_steps <= LIMITS.jerk * H * 1.01  # the jerk bounds f'''
    assert np.abs(np.diff(res["tip"])).max() <= 2.0 * np.abs(np.diff(res["f"])).max() + 1e-12


def test_rest_residual_on_the_fe_plant_and_limits(fmpy_run, reference, ladder):
    """The ME command through the Hermite FE plant (n = 50): the tip at every rest within 1e-8 m of the cart;
    every move's refined peaks (the design's continuous peaks scaled by |d| / D) within the limits."""
    res, _ = fmpy_run
    after, _, seq = reference
    t = res["time"][after] - res["time"][after][0]
    cart = CartSamples(t, res["f"][after], res["f_dot"][after], res["f_ddot"][after])
    beam, _ = problem(2)
    sim = simulate(HermiteBeam(beam, 50), cart, float(t[-1]), H)
    rest = ~res["moving"][after].astype(bool)
    rest[:1] = False
    assert rest.sum() > 100 and np.ptp(res["f"][after]) > 0.3
    assert np.abs(sim.tip[rest] - res["f"][after][rest]).max() <= 1e-8
    for mv in seq.moves:
        des = ladder.designs[mv.rung]
        for row in des.report.rows:
            if row.name in ("velocity", "acceleration", "jerk"):
                assert row.peak * abs(mv.distance) / des.distance <= row.limit, (mv, row)


@pytest.mark.parametrize("name, value", [("T", 2.0), ("s", 1.8), ("p_end", 0.1), ("t_start", 0.5)])
def test_no_parameter_change_jumps_in_model_exchange(fmu, tmp_path, name, value):
    """In Event Mode during the scripted move (Problem 2: 0.4 -> 0 in 3 s), a change of its parameters is
    refused with a logger line and the outputs go on as the unchanged plan."""
    plan = make_plan(*problem(2))
    inst = slave2(fmu, tmp_path, model=True)
    vr = inst.vr
    initialized(inst)
    inst.newDiscreteStates()
    inst.enterContinuousTimeMode()
    inst.setTime(1.5)
    inst.enterEventMode()
    assert "cannot change any more" in rejected(inst, inst.setReal, [vr[name]], [value])
    inst.newDiscreteStates()
    inst.enterContinuousTimeMode()
    for t in (1.5, 1.6):
        inst.setTime(t)
        f = inst.getReal([vr["f"]])[0]
        assert abs(f - float(plan.signals(np.array([t])).f[0])) <= 1e-12 * 0.4
    inst.terminate()
    inst.freeInstance()

"""A schedule of moves baked into the planner FMU (the config's [[moves]], issue 23): each entry is a command
with the rules of the input target, at its time or (no time) when the axis comes to rest after the entries
before it. Checked against the Python move-sequence planner (fmu_planner.moves.MoveSequence with the same
schedule) in fmpy CS (FMI 2 and 3) and ME, and through `export planner-fmu --config`."""
from __future__ import annotations

import numpy as np
import pytest
from fmi_harness import initialized, slave2, slave3  # tests/ is on sys.path (conftest)
from fmpy import read_model_description

from flatbeam.common.errors import PlanError
from flatbeam.fmu_planner.fmu.export import export_planner_fmu, motion_ladder
from flatbeam.fmu_planner.limits import Limits
from flatbeam.fmu_planner.moves import COLUMN, MoveSequence, Scheduled, parse_moves
from flatbeam.fmu_planner.planner import problem

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

LIMITS = Limits(position=(-0.05, 0.45), velocity=0.578141, acceleration=2.51921, jerk=29.0674)
H = 2e-3
T_SCRIPTED, T_END = 3.0, 10.0
OUT = ("f", "f_dot", "f_ddot", "tip", "tip_slope")
TOL = 1e-12
# a timed move, one at the rest after it, a timed one due during that move (remembered, starts at its end),
# a timed one at rest, then two during its move (the latest wins)
MOVES = [{"to": 0.3, "at": 3.5}, {"to": 0.1}, {"to": 0.2, "at": 4.0}, {"to": 0.0, "at": 7.3},
         {"to": 0.1, "at": 7.4}, {"to": 0.05, "at": 7.5}]


@pytest.fixture(scope="module")
def ladder():
    beam, tr = problem(2)
    return motion_ladder(beam, tr, LIMITS)


@pytest.fixture(scope="module")
def fmus(ladder, tmp_path_factory):
    folder = tmp_path_factory.mktemp("schedule")
    beam, tr = problem(2)
    return {v: export_planner_fmu(folder / f"s{v}.fmu", beam, tr, fmi_version=v, platforms="host", limits=LIMITS,
                                  moves=MOVES) for v in (2, 3)}


def _grid():
    return np.arange(round(T_END / H) + 1) * H


def _reference(ladder, times, model_exchange):
    """From the end of the scripted move (at rest at 0), the schedule and a target input that stays at 0."""
    after = times >= T_SCRIPTED
    seq = MoveSequence(ladder, position=0.0, target=0.0, schedule=parse_moves(MOVES, LIMITS.position))
    t = times[after]
    out = seq.model_exchange([], t) if model_exchange else seq.cosimulate(t, np.zeros(t.size))
    return after, out, seq


def _compare(rows, moving, ref_after):
    after, ref, _ = ref_after
    want = np.column_stack([ref["signals"][:, COLUMN[n]] for n in OUT])
    scale = np.abs(want).max(axis=0)
    scale[scale == 0] = 1.0
    assert (np.abs(rows[after] - want).max(axis=0) / scale).max() <= TOL
    assert np.array_equal(moving[after], ref["moving"])


def test_the_schedule_makes_its_moves(ladder):
    _, _, seq = _reference(ladder, _grid(), True)
    ends = [round(m.start + m.distance, 12) for m in seq.moves]
    assert ends == [0.3, 0.1, 0.2, 0.0, 0.05], ends  # 0.1 at 7.4 overtaken by 0.05 at 7.5
    first, second = seq.moves[:2]
    assert second.t0 == first.t0 + ladder.designs[first.rung].T  # "at rest": right at the end of the first


@pytest.mark.parametrize("fmi", [2, 3])
def test_cosimulation_reproduces_the_python_schedule(fmus, ladder, tmp_path, fmi):
    times = _grid()
    inst = (slave2 if fmi == 2 else slave3)(fmus[fmi], tmp_path)
    vr = inst.vr
    initialized(inst)
    get = inst.getReal if fmi == 2 else inst.getFloat64
    rows, moving = [get([vr[n] for n in OUT])], [inst.getBoolean([vr["moving"]])[0]]
    for i in range(1, len(times)):
        inst.doStep(times[i - 1], times[i] - times[i - 1])
        rows.append(get([vr[n] for n in OUT]))
        moving.append(inst.getBoolean([vr["moving"]])[0])
    inst.terminate()
    inst.freeInstance()
    _compare(np.array(rows), np.array(moving, dtype=bool), _reference(ladder, times, False))


def test_model_exchange_reproduces_the_python_schedule(fmus, ladder):
    """No input at all: every move of the schedule starts at a time event of the FMU."""
    from fmpy import simulate_fmu

    res = simulate_fmu(str(fmus[2]), fmi_type="ModelExchange", stop_time=T_END, output_interval=H,
                       output=[*OUT, "moving"], record_events=False)
    rows = np.column_stack([res[n] for n in OUT])
    _compare(rows, res["moving"].astype(bool), _reference(ladder, _grid(), True))


def test_the_model_description_lists_the_schedule(fmus):
    md = read_model_description(str(fmus[2]))
    assert "a schedule of 6 moves baked in ([[moves]]" in md.description
    assert "0.3 m at 3.5 s, 0.1 m at rest" in md.description


@pytest.mark.parametrize("entries, words", [
    ([{"at": 1.0}], "moves[1].to: missing"),
    ([{"to": 0.6}], "moves[1].to = 0.6: outside the stroke [-0.05, 0.45] m"),
    ([{"to": "x"}], "moves[1].to = 'x': must be a finite number"),
    ([{"to": 0.1, "at": 2.0}, {"to": 0.2, "at": 1.0}], "moves[2].at = 1.0: before moves[1].at = 2.0"),
    ([{"to": 0.1, "when": 2.0}], "[moves] 1] has unknown key(s) when"),
    ({"to": 0.1}, "must be an array of tables"),
])
def test_bad_schedules_are_one_line_errors(entries, words):
    with pytest.raises(PlanError) as err:
        parse_moves(entries, LIMITS.position)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_parse_keeps_order_and_times():
    got = parse_moves([{"to": 0.1}, {"to": 0.2, "at": 3}], (0.0, 1.0))
    assert got == (Scheduled(0.1, None), Scheduled(0.2, 3.0))


def test_export_planner_fmu_reads_the_config_schedule(tmp_path, capsys):
    from flatbeam.integration.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text("[limits]\nposition = [-0.05, 0.45]\nvelocity = 0.578141\nacceleration = 2.51921\n"
                   "jerk = 29.0674\n[[moves]]\nto = 0.3\nat = 3.5\n[[moves]]\nto = 0.1\n")
    out = tmp_path / "p.fmu"
    # --fastest: the transfer's own T = 3 s plan peaks at 29.06742 m/s^3, above this jerk limit (the
    # ladder of tests/test_motion_fmu.py's limits, searched once for all the motion tests)
    assert main(["export", "planner-fmu", str(out), "--config", str(cfg), "--fastest", "--platforms", "host"]) == 0
    assert "2 scheduled moves" in capsys.readouterr().out
    assert "a schedule of 2 moves baked in ([[moves]], the rules of target): 0.3 m at 3.5 s, 0.1 m at rest" in (
        read_model_description(str(out)).description)

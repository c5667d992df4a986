"""`export system` with the planning options of `plan` (issue 23): --fastest (the shaped plan here), the config's
[limits] and [[moves]]; the SSP's planner FMU is the motion block, its scripted move is the plan `plan --fastest`
makes, and its schedule runs after it. Run in libcosim (libcosimpy) against the Python plan and the Python
move-sequence planner."""
from __future__ import annotations

import re
import zipfile

import numpy as np
import pytest

from flatbeam.fmu_planner.fmu.export import motion_ladder
from flatbeam.fmu_planner.moves import MoveSequence
from flatbeam.fmu_planner.planner import problem
from flatbeam.integration.config import read_config

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

CONFIG = """[limits]
position = [-0.05, 0.45]
velocity = 0.578141
acceleration = 2.51921
jerk = 29.0674

[[moves]]
to = 0.3
at = 2.0

[[moves]]
to = 0.1
"""
STEP = 1e-3
OUT = ("f", "f_dot", "f_ddot", "tip")
TOL = 1e-12


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from flatbeam.integration.cli import main

    folder = tmp_path_factory.mktemp("system")
    cfg = folder / "c.toml"
    cfg.write_text(CONFIG)
    out = folder / "s.ssp"
    assert main(["export", "system", str(out), "--config", str(cfg), "--fastest", "-n", "20",
                 "--platforms", "host"]) == 0
    return out, cfg


@pytest.fixture(scope="module")
def plan(exported):
    """The plan `plan --fastest` prints (the same options through the same planning code)."""
    from argparse import Namespace

    from flatbeam.integration.export_planner import plan_of

    _, cfg = exported
    beam, tr = problem(2)
    args = Namespace(config=str(cfg), fastest=True, family="fastest", s_range=(1.05, 1.95), write_transfer=None)
    return plan_of(args, beam, tr)[0]


def _planner_description(ssp) -> str:
    with zipfile.ZipFile(ssp) as z:
        name = next(n for n in z.namelist() if n.endswith("_planner.fmu"))
        with z.open(name) as f, zipfile.ZipFile(f) as fmu:
            return fmu.read("modelDescription.xml").decode()


def test_the_system_carries_the_motion_block_and_the_schedule(exported, plan):
    ssp, _ = exported
    md = _planner_description(ssp)
    assert 'name="target"' in md and 'name="moving"' in md
    assert "a schedule of 2 moves baked in ([[moves]]" in md and "checked against the limits" in md
    assert type(plan).__name__ == "ShapedPlan"  # --fastest means fastest: the shaped family here
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    stop = float(re.search(r'stopTime="([^"]+)"', ssd).group(1))
    beam, _ = problem(2)
    cfg = exported[1]
    config = read_config(cfg)
    ladder = motion_ladder(beam, plan.transfer, config.limits)
    assert stop > 2.0 + ladder.duration(0.3) + ladder.duration(0.2)  # the schedule's moves fit in the run


def test_libcosim_runs_the_plan_then_the_schedule(exported, plan):
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed: pip install libcosimpy")
    from flatbeam.integration.ssp import simulate_with_libcosim

    ssp, cfg = exported
    beam, _ = problem(2)
    config = read_config(cfg)
    ladder = motion_ladder(beam, plan.transfer, config.limits)
    t_end = 2.0 + ladder.duration(0.3) + ladder.duration(0.2) + 0.2
    t, out = simulate_with_libcosim(ssp, t_end, STEP, "planner", list(OUT))
    got = np.column_stack([out[n] for n in OUT])
    during = t <= plan.T
    sig = plan.signals(t[during])
    want_plan = np.column_stack([getattr(sig, n) for n in OUT])
    seq = MoveSequence(ladder, position=0.0, target=0.0, schedule=config.moves)
    after = seq.cosimulate(np.concatenate(([plan.T], t[~during])), np.zeros(1 + (~during).sum()))
    columns = {"f": 0, "f_dot": 1, "f_ddot": 2, "tip": 6}
    want_after = np.column_stack([after["signals"][1:, columns[n]] for n in OUT])
    want = np.vstack([want_plan, want_after])
    scale = np.abs(want).max(axis=0)
    assert (np.abs(got - want).max(axis=0) / scale).max() <= TOL
    assert [round(m.start + m.distance, 12) for m in seq.moves] == [0.3, 0.1]
    assert abs(got[-1, 0] - 0.1) <= 1e-15 and np.ptp(got[~during, 0]) >= 0.3 - 1e-12

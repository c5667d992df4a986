"""flatbeam sweep: study files, the engine on dask against the serial run, Monte Carlo, restart, a killed worker."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatbeam.fmu_planner.planner import Transfer, make_plan
from flatbeam.integration.scenario import run_python_plant
from flatbeam.integration.sweep import StudyError, parse_study, run_study  # imports neither dask nor pyarrow
from flatbeam.integration.sweep.cases import grid_peaks
from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam
from flatbeam.symbolic.beam import Beam

pytest.importorskip("distributed", reason="flatbeam[sweep] (dask[distributed]) is not installed")
pytest.importorskip("pyarrow", reason="flatbeam[sweep] (pyarrow) is not installed")

# a cheap plant: coarse mesh, short tail, coarse step (every case is still a full plan + simulation)
FAST_PLANT = {"kind": "fd", "n": 8, "after": 0.5, "dt": 2e-3}


def study(sweep: dict, plant: dict | None = None, **tables):
    return parse_study({"transfer": {"T": 3.0, "s": 1.5, "start": 0.4, "end": 0.0}, "plant": plant or FAST_PLANT,
                        "sweep": sweep, **tables})


GRID = {"transfer": {"T": {"linspace": [2.0, 3.0, 8]}},
        "plant": {"m": {"linspace": [-0.1, 0.1, 5], "relative": True}}}


def same_rows(a: list[dict], b: list[dict]) -> None:
    """Every column but the timings identical (NaN equals NaN)."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            if k.endswith("_time"):
                continue
            both_nan = isinstance(x[k], float) and isinstance(y[k], float) and math.isnan(x[k]) and math.isnan(y[k])
            assert both_nan or x[k] == y[k], (k, x[k], y[k])


@pytest.fixture(scope="module")
def client():
    """The cluster `flatbeam sweep` starts itself (quiet monitors, no profiler)."""
    from distributed import Client

    from flatbeam.integration.sweep.engine import local_cluster

    with local_cluster(2) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def grid_serial(tmp_path_factory):
    return run_study(study(GRID), tmp_path_factory.mktemp("serial"), workers=0, progress=False)


# -- the engine ------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_two_parameter_study_on_two_workers_equals_serial(client, grid_serial, tmp_path):
    assert len(grid_serial.rows) == 40 and grid_serial.failed == 0
    result = run_study(study(GRID), tmp_path, client=client, batch=4, progress=False)
    assert result.batches == 10 and result.computed == 40
    same_rows(grid_serial.rows, result.rows)
    # both workers did work (the rows do not say where they ran, the scheduler's log does)
    assert len(client.run(os.getpid)) == 2
    assert (tmp_path / "results.parquet").is_file() and (tmp_path / "heatmap_fd.png").is_file()
    import pyarrow.parquet as pq

    same_rows(grid_serial.rows, pq.read_table(tmp_path / "results.parquet").to_pylist())


@pytest.mark.slow
def test_engine_rows_equal_the_bare_planner_and_plant(grid_serial):
    """The engine's shared coefficients, cached models and relative errors reproduce plain API calls."""
    for row in (grid_serial.rows[0], grid_serial.rows[17], grid_serial.rows[39]):
        plan = make_plan(Beam.experiment(), Transfer(T=row["transfer.T"], s=1.5, start=0.4, end=0.0))
        plant_beam = Beam(m=row["plant.m"])
        assert row["plant.m"] == pytest.approx(0.402 * (1 + row["plant.m.rel"]), rel=1e-15)
        _, m = run_python_plant(plan, FiniteDifferenceBeam(plant_beam, 8), after=0.5, dt=2e-3)
        assert (row["N"], row["residual"], row["energy_ratio"]) == (plan.N, m.residual, m.energy_ratio)
        assert row["status"] == "ok"


@pytest.mark.slow
def test_monte_carlo_fixed_seed_repeats(tmp_path):
    sweep = {"samples": 12, "seed": 7, "plant": {"m": {"uniform": [-0.05, 0.05], "relative": True},
                                                  "EI_scale": {"normal": [1.0, 0.02]}}}
    a = run_study(study(sweep), tmp_path / "a", workers=0, progress=False)
    b = run_study(study(sweep), tmp_path / "b", workers=0, progress=False)
    same_rows(a.rows, b.rows)
    # the documented draws: default_rng(seed), parameters in file order, `samples` each
    rng = np.random.default_rng(7)
    m_rel, ei = rng.uniform(-0.05, 0.05, 12), rng.normal(1.0, 0.02, 12)
    assert [r["plant.m.rel"] for r in a.rows] == list(m_rel)
    assert [r["plant.EI_scale"] for r in a.rows] == list(ei)
    assert len({r["residual"] for r in a.rows}) == 12 and a.failed == 0
    assert (tmp_path / "a" / "histogram_fd.png").is_file()
    sweep["seed"] = 8
    c = run_study(study(sweep), tmp_path / "c", workers=0, progress=False, figures=False)
    assert [r["plant.m.rel"] for r in c.rows] != list(m_rel)


@pytest.mark.slow
def test_interrupted_study_resumes_without_recomputing(tmp_path):
    sweep = {"transfer": {"T": [2.5, 3.0]}, "plant": {"m": {"linspace": [-0.1, 0.1, 9], "relative": True}}}

    class Stop(Exception):
        pass

    def interrupt(n, rows):
        if n == 2:
            raise Stop

    with pytest.raises(Stop):
        run_study(study(sweep), tmp_path, workers=0, batch=4, progress=False, on_batch=interrupt)
    first = {r["key"]: r for r in _parts(tmp_path)}
    assert len(first) == 8 and not (tmp_path / "results.parquet").exists()
    again = run_study(study(sweep), tmp_path, workers=0, batch=4, progress=False)
    assert (again.skipped, again.computed, len(again.rows)) == (8, 10, 18)
    for r in again.rows:  # the first 8 rows come from the parts written before the interrupt, timings included
        if r["key"] in first:
            assert r == first[r["key"]]
    third = run_study(study(sweep), tmp_path, workers=0, batch=4, progress=False)
    assert (third.skipped, third.computed) == (18, 0)
    same_rows(again.rows, third.rows)
    fresh = run_study(study(sweep), tmp_path / "fresh", workers=0, progress=False, figures=False)
    same_rows(fresh.rows, again.rows)


@pytest.mark.slow
def test_killed_sweep_process_resumes(tmp_path):
    """SIGKILL of the whole `flatbeam sweep` process mid-study: the rerun keeps every written batch."""
    import time

    path = tmp_path / "study.toml"
    path.write_text('[plant]\nkind = "fd"\nn = 8\nafter = 0.5\ndt = 2e-3\n'
                    '[sweep.transfer]\nT = { linspace = [2.0, 3.0, 40] }\n')
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "flatbeam", "sweep", str(path), "--out", str(out), "--workers", "0",
           "--batch", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    while len(list((out / "parts").glob("part-*.parquet"))) < 3 and time.monotonic() < deadline \
            and proc.poll() is None:
        time.sleep(0.05)
    proc.kill()  # the process this test started
    proc.wait()
    written = {r["key"]: r for r in _parts(out)}
    assert 6 <= len(written) < 40 and not (out / "results.parquet").exists()
    again = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"from {40 - len(written)} cases computed and {len(written)} already done" in again.stdout
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 40 and all(r["status"] == "ok" for r in rows)
    assert all(r == written[r["key"]] for r in rows if r["key"] in written)  # not recomputed


def _parts(folder: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return [r for p in sorted((folder / "parts").glob("part-*.parquet")) for r in pq.read_table(p).to_pylist()]


@pytest.mark.slow
def test_killed_worker_costs_only_a_retry(client, tmp_path):
    sweep = {"transfer": {"T": {"linspace": [2.0, 3.0, 4]}}, "plant": {"m": {"linspace": [-0.1, 0.1, 6],
                                                                                "relative": True}}}
    serial = run_study(study(sweep), tmp_path / "serial", workers=0, progress=False, figures=False)
    killed = []

    def kill_one(n, rows):
        if n == 1:
            pids = client.run(os.getpid)
            victim = min(pids.values())
            os.kill(victim, signal.SIGKILL)  # a worker process this test's cluster started
            killed.append(victim)

    result = run_study(study(sweep), tmp_path / "dask", client=client, batch=3, progress=False, on_batch=kill_one,
                       figures=False)
    assert killed and len(result.rows) == 24 and result.failed == 0
    same_rows(serial.rows, result.rows)
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it


@pytest.mark.slow
def test_a_failing_case_is_a_row(tmp_path):
    sweep = {"transfer": {"s": [1.5, 1.05], "T": [0.3, 3.0]}}
    result = run_study(study(sweep, {**FAST_PLANT, "kind": ["fd", "fe"]}), tmp_path, workers=0, progress=False)
    assert len(result.rows) == 8
    status = {(r["transfer.s"], r["transfer.T"], r["plant"]): r["status"] for r in result.rows}
    assert status[(1.5, 3.0, "fd")] == status[(1.5, 3.0, "fe")] == "ok"
    failed = [s for s in status.values() if s != "ok"]
    assert failed and all(s.startswith("failed: PlanError:") for s in failed)
    assert all(math.isnan(r["residual"]) for r in result.rows if r["status"] != "ok")


def test_a_rejected_parameter_is_a_row(tmp_path):
    sweep = {"plant": {"m": [-0.1, 0.2]}, "beam": {"L": [0.5, -1.0]}}
    rows = run_study(study(sweep), tmp_path, workers=0, progress=False, figures=False).rows
    status = {(r["beam.L"], r["plant.m"]): r["status"] for r in rows}
    assert status[(0.5, 0.2)] == "ok"
    assert status[(0.5, -0.1)] == "failed: ValueError: plant m = -0.1: must be >= 0"
    assert status[(-1.0, 0.2)].startswith("failed: BeamError: beam.L = -1.0: must be in [0.001, 100] m")


@pytest.mark.slow
def test_a_beam_without_closed_forms_runs(tmp_path):
    """EI = 0.3 exp(x) has no closed form (Taylor route); its rows are computed like any other."""
    tables = {"beam": {"EI": "0.3*exp(x)"}}
    rows = run_study(study({"plant": {"m": [0.3, 0.402]}}, **tables), None, workers=0, progress=False).rows
    assert [r["status"] for r in rows] == ["ok", "ok"]
    plan = make_plan(Beam(EI="0.3*exp(x)"), Transfer(T=3.0, s=1.5, start=0.4, end=0.0))
    _, m = run_python_plant(plan, FiniteDifferenceBeam(Beam(EI="0.3*exp(x)", m=0.3), 8), after=0.5, dt=2e-3)
    assert rows[0]["residual"] == m.residual
    # the clamp peaks need fmu_planner.limits' clamp boundary values: NaN where it cannot give them
    assert math.isnan(rows[0]["peak_clamp_moment"]) or rows[0]["peak_clamp_moment"] > 0


# -- speed settings -----------------------------------------------------------------------------------------
def test_guided_batch_sizes():
    from flatbeam.integration.sweep.engine import batch_sizes, default_batch

    for n, w in ((992, 2), (400, 2), (200, 2), (10_000, 2), (5, 2), (1, 1), (200, 0), (100_000, 16)):
        sizes = batch_sizes(n, w)
        assert sum(sizes) == n and all(s >= 1 for s in sizes) and max(sizes) <= 200
        assert all(a >= b for a, b in zip(sizes, sizes[1:]))  # large first, small last
        assert sizes[-2:] == [default_batch(n, w)] * 2 or len(sizes) < 3 or sizes[-1] < default_batch(n, w)
    assert batch_sizes(992, 2)[0] == 124  # a quarter of the cases per worker
    assert batch_sizes(23, 2, 5) == [5, 5, 5, 5, 3]  # a given size is kept


PROBE = """
import os, resource, sys
import numpy as np
from flatbeam.integration.allocator import tune_allocator

def faults():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(20):
        a = np.ones(1_000_000)  # 8 MB: above the 128 kB mmap threshold that MALLOC_TRIM_THRESHOLD_ freezes
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

untuned = faults()
ok = tune_allocator()
faults()  # the first round after tuning may still grow the heap
print(untuned, faults(), ok)
"""


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt (Linux)")
def test_tuned_allocator_reuses_memory_where_dask_defaults_refault():
    """Under dask's MALLOC_TRIM_THRESHOLD_=65536 every large array is fresh pages (page faults);
    after tune_allocator() the same allocations reuse the heap."""
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    env.pop("FLATBEAM_SWEEP_MALLOC", None)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    untuned, tuned, ok = out.stdout.split()
    if ok != "True":
        pytest.skip("not glibc: mallopt is not available")
    assert int(untuned) > 20 * 100  # 20 x 8 MB of fresh pages (8,400 faults here; 0 once tuned)
    assert int(tuned) < int(untuned) / 100
    env["FLATBEAM_SWEEP_MALLOC"] = "default"  # the opt-out leaves the allocator alone
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split()[2] == "False" and int(out.stdout.split()[1]) > 20 * 100


# -- the row's numbers against independent references ---------------------------------------------------
@pytest.mark.slow
def test_grid_peaks_against_the_plant_and_finite_differences():
    beam = Beam.experiment()
    plan = make_plan(beam, Transfer(T=3.0, s=1.5))
    peaks = grid_peaks(plan)  # sampled on 4001 points, not refined: ~1e-6 low at a smooth maximum
    t = np.linspace(0.0, 3.0, 60001)
    s = plan.signals(t)
    assert peaks["peak_f_dddot"] == pytest.approx(np.abs(np.gradient(s.f_ddot, t)).max(), rel=1e-5)
    assert peaks["peak_f_ddot"] == pytest.approx(np.abs(s.f_ddot).max(), rel=1e-5)
    # the planned clamp moment and tip deflection against what a fine FE plant driven by the plan shows
    r, _ = run_python_plant(plan, HermiteBeam(beam, 40), after=0.2, dt=5e-4)
    during = r.t <= 3.0
    assert peaks["peak_clamp_moment"] == pytest.approx(np.abs(r.clamp_moment[during]).max(), rel=1e-5)
    assert peaks["peak_tip_deflection"] == pytest.approx(np.abs(r.tip - r.f)[during].max(), rel=1e-5)


@pytest.mark.slow
def test_limits_mark_the_violated_quantities(tmp_path):
    sweep = {"transfer": {"T": [2.0, 3.0]}}
    limits = {"velocity": 0.6, "acceleration": 2.6, "position": [-0.01, 0.41]}
    result = run_study(study(sweep, limits=limits), tmp_path, workers=0, progress=False, figures=False)
    short, nominal = result.rows
    assert nominal["feasible"] is True and nominal["violated"] == ""
    assert short["feasible"] is False and short["violated"] == "velocity acceleration"
    # the margins are fmu_planner.limits' refined peaks: against a dense grid of the plan's own f'
    plan = make_plan(Beam.experiment(), Transfer(T=3.0, s=1.5, start=0.4, end=0.0))
    # a grid of 3001 points finds the peak's neighbourhood, a grid 300x finer around it its height
    coarse = np.linspace(0.0, 3.0, 3001)
    at = coarse[np.argmax(np.abs(plan.signals(coarse).f_dot))]
    dense = np.abs(plan.signals(np.linspace(at - 2e-3, at + 2e-3, 1201)).f_dot).max()
    refined = 0.6 * (1 - nominal["margin.velocity"])
    assert refined == pytest.approx(dense, rel=1e-8) and refined >= dense * (1 - 1e-15)
    assert short["margin.velocity"] < 0 and nominal["margin.position"] > 0


@pytest.mark.slow
@pytest.mark.fmu
def test_fmu_plant_agrees_with_the_python_plant_and_the_cosim_master(tmp_path):
    """Reused, reset FMU instances give the numbers of integration.system on fresh ones."""
    from flatbeam.integration.cosim import cosimulate
    from flatbeam.integration.scenario import metrics
    from flatbeam.integration.system import CONNECTIONS, RECORD, build_system, plant_start

    sweep = {"plant": {"m": [0.05, 0.0], "J": {"linspace": [0.0, 0.1, 2], "relative": True}}}
    spec = {"kind": ["fd", "fmu"], "n": 12, "after": 0.5, "dt": 1e-3}
    result = run_study(study(sweep, spec), tmp_path, workers=0, progress=False, figures=False)
    assert result.failed == 0 and len(result.rows) == 8
    for fd, fmu in zip(result.rows[0::2], result.rows[1::2]):
        assert (fd["plant"], fmu["plant"]) == ("fd", "fmu")
        assert fmu["residual"] == pytest.approx(fd["residual"], rel=1e-7)
    plan = make_plan(Beam.experiment(), Transfer(T=3.0, s=1.5, start=0.4, end=0.0))
    last = result.rows[-1]  # m = 0 (absolute), J + 10 %: the fourth case on the same instances
    (tmp_path / "fresh").mkdir()
    fmus = build_system(plan, tmp_path / "fresh", 12)
    params = {**plant_start(plan, fmus.model), "m": 0.0, "J": last["plant.J"]}
    r = cosimulate(fmus.planner, fmus.plant, 3.5, 1e-3, connections=CONNECTIONS, record=RECORD,
                   plant_parameters=params)
    m = metrics(plan, r.t, r["plant.tip"], r["plant.energy"], r["planner.f"])
    assert last["residual"] == pytest.approx(m.residual, rel=1e-12, abs=1e-15)
    assert last["energy_ratio"] == pytest.approx(m.energy_ratio, rel=1e-12, abs=1e-18)


@pytest.mark.slow
@pytest.mark.fmu
def test_fmu_instance_in_error_state_is_reset_before_the_next_case(tmp_path):
    """A case whose plant FMU fails (a denormal node mass: refused at once, fmi2SetReal returns fmi2Error)
    is a row; the kept instances are fmi2Reset, not abandoned, and the next case on them gives the
    numbers of fresh instances."""
    from flatbeam.integration.sweep import cases

    spec = {"kind": "fmu", "n": 8, "after": 0.5, "dt": 2e-3}
    fresh = run_study(study({"plant": {"rho_scale": [1.1]}}, spec), None, workers=0, progress=False,
                      figures=False).rows[0]
    assert fresh["status"] == "ok"
    for pair in cases._FMU_PAIRS.values():
        pair.close()
    cases._FMU_PAIRS.clear()

    seen = []
    rows = run_study(study({"plant": {"rho_scale": [1.0, 1e-310, 1.1]}}, spec), None, workers=0, batch=1,
                     progress=False, figures=False,
                     on_batch=lambda n, r: seen.append([id(p) for p in cases._FMU_PAIRS.values()])).rows
    assert [r["status"] for r in rows][::2] == ["ok", "ok"]
    assert rows[1]["status"].startswith("failed: FMICallException: fmi2SetReal")
    assert seen[0] == seen[1] == seen[2] and len(seen[0]) == 1  # the same instances throughout
    same_rows([fresh], [{**rows[2], "case": fresh["case"]}])


# -- bad input ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("sweep", "message"), [
    ({"plant": {"m": {"linspace": [0, 1, 0]}}}, "sweep.plant.m.linspace[2] = 0: must be a whole number in 1..100000"),
    ({"plant": {"mass": [1.0]}}, "sweep.plant.mass = [1.0]: unknown key; allowed: L, m, J, EI_scale, rho_scale"),
    ({"plant": {"m": {"normal": [0, 0.1]}}, "seed": 1}, "sweep.samples = None: a distribution needs the number"),
    ({"plant": {"m": {"normal": [0, 0.1]}}, "samples": 5}, "sweep.seed = None: a distribution needs a seed"),
    ({"plant": {"m": {"normal": [0, -1]}}, "samples": 5, "seed": 1}, "sweep.plant.m.normal[1] = -1: the standard"),
    ({"transfer": {"T": ["3"]}}, "sweep.transfer.T[0] = '3': must be a finite number"),
    ({"transfer": {"T": {"linspace": [1, 2, 3], "log": True}}}, "sweep.transfer.T.log = True: unknown key"),
    ({}, "sweep = {}: must vary at least one parameter"),
])
def test_bad_study_is_one_line_naming_the_key(sweep, message):
    with pytest.raises(StudyError) as err:
        study(sweep)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text('[plant]\nkind = "abaqus"\n[sweep.transfer]\nT = [2.0, 3.0]\n')
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "flatbeam", "sweep", str(path), "--out", str(out)],
                          check=False, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("flatbeam sweep: error: plant.kind = 'abaqus': must be one of fd, fe, fmu "
                                   "or a list of distinct ones")
    assert not out.exists()


@pytest.mark.slow
def test_cli_runs_a_study_and_resumes(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text('[plant]\nkind = "fd"\nn = 8\nafter = 0.5\ndt = 2e-3\n'
                    '[sweep.plant]\nm = { linspace = [-0.1, 0.1, 5], relative = true }\n')
    cmd = [sys.executable, "-m", "flatbeam", "sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]
    first = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert "5 rows (5 ok, 0 failed) from 5 cases computed and 0 already done" in first.stdout
    assert "sweep: 5/5 cases done, 0 failed" in first.stderr
    second = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
    assert "from 0 cases computed and 5 already done" in second.stdout
    assert (tmp_path / "o" / "results.csv").read_text().count("\n") == 6
    assert (tmp_path / "o" / "curve_fd.png").is_file()


def test_missing_extra_names_the_extra(monkeypatch):
    import importlib.util

    from flatbeam.integration.sweep.engine import MissingExtra, require_extra

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name in ("dask", "distributed") else real(name, *a))
    with pytest.raises(MissingExtra, match=r"needs dask, distributed: install the optional extra with "
                                           r"pip install 'flatbeam\[sweep\]'"):
        require_extra()

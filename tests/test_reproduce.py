"""`flatbeam reproduce` on a user's config: one case, its own report; its second and third process.

The run of the paper's two problems, with the report's checks, is in tests/test_report.py.
"""

import json
import os

import pytest

from flatbeam.common.errors import InputError
from flatbeam.integration.background import Background, BackgroundError, fork_available
from flatbeam.integration.cli import main

needs_fork = pytest.mark.skipif(not fork_available(), reason="the background path needs the 'fork' start method")


@pytest.mark.fmu
@pytest.mark.slow
def test_reproduce_with_a_config(tmp_path, capsys, monkeypatch):
    import zipfile

    monkeypatch.setenv("FLATBEAM_PLATFORMS", "all")  # the exports' default; reproduce builds for this machine
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[beam]\nm = 0.2\n[transfer]\nT = 2.5\nstart = 0\nend = 0.3\n")
    out = tmp_path / "o"
    assert main(["reproduce", "--config", str(cfg), "--out", str(out), "--no-compare"]) == 0
    captured = capsys.readouterr()
    printed, progress = captured.out, captured.err  # results on stdout, progress on stderr
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary) == ["mine"]
    mine = summary["mine"]
    assert mine["residual_after_T"] < 1e-5 and mine["residual_fe_plant"] < mine["residual_after_T"] / 100
    assert abs(mine["max_abs_f"] - 0.3) < 1e-9  # a rest-to-rest move 0 -> 0.3 m never leaves [0, 0.3]
    drawn = json.loads((out / "figures.json").read_text())["drawn"]
    assert list(drawn["figure4"]) == ["mine"] and drawn["sign_error"]["case"] == "mine"
    report = (out / "report.html").read_text(encoding="utf-8")
    assert "mine" in report and "m=1/5" not in report and "1/5 = 0.2" in report  # the config's tip mass
    assert printed.strip().splitlines()[-1].endswith("report.html")
    assert "in process" in progress and "figure 4 (the co-simulations)" in progress  # drawn in the second process
    assert " ... " not in printed
    names = zipfile.ZipFile(out / "mine_planner.fmu").namelist()
    binaries = {n.split("/")[1] for n in names if n.startswith("binaries/")}
    assert binaries == {"linux64"}


def test_a_stage_line_counts_the_cpu_of_its_child_processes(capsys):
    import subprocess
    import sys

    from flatbeam.integration.reproduce import step

    with step("a compiler's work"):
        subprocess.run([sys.executable, "-c", "sum(i * i for i in range(3_000_000))"], check=True)
    line = capsys.readouterr().err
    children = float(line.split(" + ")[1].split(" s in child processes")[0])
    assert children > 0.05, line  # the child's CPU; this process only waited for it


@pytest.mark.parametrize("variable, value", [("FLATBEAM_REPRODUCE_BACKGROUND", "maybe")])
def test_a_bad_setting_is_one_line_and_nothing_is_written(tmp_path, capsys, monkeypatch, variable, value):
    monkeypatch.setenv(variable, value)
    out = tmp_path / "o"
    assert main(["reproduce", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{variable} = {value!r}: must be one of" in err
    assert not out.exists()


@pytest.mark.fmu
@pytest.mark.slow
@needs_fork
def test_a_failing_figure_process_fails_reproduce_in_one_line(tmp_path, capsys, monkeypatch):
    """A figure that fails in the second process stops reproduce with the CLI's one-line error and
    leaves no report and no process behind."""
    import flatbeam.integration.reproduce as reproduce

    def broken(*args, **kwargs):
        raise InputError("figure 2: a deliberately broken figure")

    monkeypatch.setattr(reproduce, "plot_plan", broken)  # the forked child inherits it
    started = []
    real_enter = Background.__enter__

    def enter(self):
        started.append(real_enter(self))
        return started[-1]

    monkeypatch.setattr(Background, "__enter__", enter)
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[transfer]\nT = 2.5\nstart = 0\nend = 0.3\n")
    out = tmp_path / "o"
    out.mkdir()
    (out / "figure3_profile.png").write_bytes(b"an earlier run's figure")  # a failed run keeps it
    assert main(["reproduce", "--config", str(cfg), "--out", str(out), "--no-compare"]) == 2
    assert [p.name for p in out.iterdir()] == ["figure3_profile.png"]  # no staging folder left
    assert (out / "figure3_profile.png").read_bytes() == b"an earlier run's figure"
    err = capsys.readouterr().err.splitlines()
    lines = [ln for ln in err if ln.strip() and not ln.startswith("  ")]  # the steps' progress is indented
    assert len(lines) == 1 and "a deliberately broken figure" in lines[0] and "Traceback" not in err
    assert lines[0].startswith("flatbeam reproduce: error:")
    assert not (out / "report.html").exists() and not (out / "summary.json").exists()
    pids = [b.pid for b in started if b.pid is not None]
    assert pids
    for pid in pids:  # ended and reaped: no process left behind
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)


def _job(receive, scale):
    print("job: started")
    data = receive()
    return [scale * v for v in data], os.getpid()


def _failing_job(receive):
    raise InputError("x = 3: must be below 2")


def _dying_job(receive):
    os._exit(7)


def _unpicklable_error_job(receive):
    class Local(Exception):  # a local class does not pickle
        pass

    raise Local("only its text comes back")


@needs_fork
def test_background_job_runs_in_another_process_with_what_it_is_sent(capsys):
    with Background(_job, 3, name="test job") as bg:
        bg.send([1, 2])
        value, pid = bg.result()
    assert value == [3, 6] and pid != os.getpid() and pid == bg.pid
    assert capsys.readouterr().out == "job: started\n"  # printed by the parent, once


def test_background_disabled_runs_the_same_job_here(capsys):
    with Background(_job, 3, enabled=False) as bg:
        bg.send([1, 2])
        value, pid = bg.result()
    assert value == [3, 6] and pid == os.getpid() and bg.pid is None
    assert capsys.readouterr().out == "job: started\n"


@needs_fork
def test_background_errors_come_back_as_the_same_exception():
    with Background(_failing_job) as bg:
        with pytest.raises(InputError, match="x = 3: must be below 2") as info:
            bg.result()
    assert "Traceback" in str(info.value.__cause__)  # the child's traceback, chained
    with Background(_unpicklable_error_job) as bg:
        with pytest.raises(RuntimeError, match="Local: only its text comes back"):
            bg.result()


@needs_fork
def test_background_process_that_dies_is_a_one_line_error():
    with Background(_dying_job, name="dying job") as bg:
        with pytest.raises(BackgroundError, match=r"dying job: its process \(pid \d+\) ended with exit code 7"):
            bg.result()


@needs_fork
def test_check_raises_early_and_close_ends_the_child():
    import time

    with Background(_failing_job) as bg:
        for _ in range(200):  # the child fails at once; check() sees it without waiting for result()
            time.sleep(0.01)
            try:
                bg.check()
            except InputError:
                break
        else:
            pytest.fail("check() never raised the job's error")
    with Background(lambda receive: receive()) as bg:  # waits for data that never comes
        pid = bg.pid
    with pytest.raises(ChildProcessError):  # close() ended it and reaped it
        os.waitpid(pid, os.WNOHANG)


def _waits_for_a_flag(receive, flag):
    import time
    from pathlib import Path

    for _ in range(3000):  # up to 30 s
        if Path(flag).exists():
            break
        time.sleep(0.01)
    seen = Path(flag).exists()
    return seen, len(receive())


@needs_fork
def test_send_does_not_wait_for_the_child_to_read(tmp_path):
    """The parent goes on while the child is busy: a payload far beyond the pipe's 64 KiB is handed
    over without the child reading it (the child reads only after the parent, past send(), says so)."""
    flag = tmp_path / "sent"
    with Background(_waits_for_a_flag, str(flag)) as bg:
        bg.send(b"x" * (4 << 20))
        flag.touch()  # reached only if send() returned while the child was not reading
        seen, size = bg.result()
    assert seen and size == 4 << 20

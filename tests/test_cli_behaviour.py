"""The command line keeps its promises: one defaults rule, flags that work, help per subcommand,
--version, umask file modes, progress on stderr, and N = "auto" holding for every signal."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatbeam.fmu_planner.planner import PROBLEMS, Transfer, make_plan, problem
from flatbeam.integration.cli import build_parser, main
from flatbeam.integration.config import load_config
from flatbeam.integration.progress import Progress

ROOT = Path(__file__).resolve().parents[1]


def _run(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, *capsys.readouterr()


# -- one defaults rule ---------------------------------------------------------------------------
def test_defaults_rule_problem_2_equals_empty_and_explicit_config(tmp_path):
    """--problem 2, an empty config, and a config spelling out Problem 2's values give the same plan."""
    assert {k: getattr(Transfer(), k) for k in PROBLEMS[2]} == {k: v for k, v in PROBLEMS[2].items()}
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    explicit = tmp_path / "explicit.toml"
    explicit.write_text('[beam]\nL = 0.5\nm = 0.402\nJ = 1.9e-4\nrho = "0.11*(1+3*x)"\nEI = "0.297*(1+3*x)"\n'
                        "[transfer]\nT = 3.0\ns = 1.5\nN = 20\nstart = 0.4\nend = 0.0\ntol = 1e-12\n")
    t = np.linspace(0, 3, 301)
    ref = make_plan(*problem(2))
    for path in (empty, explicit):
        plan = make_plan(*load_config(path))
        assert plan.N == ref.N == 20
        for name in ("f", "f_dot", "f_ddot", "tip", "tip_slope"):
            assert np.array_equal(getattr(plan.signals(t), name), getattr(ref.signals(t), name)), name


def test_defaults_rule_cli(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text("[transfer]\nT = 3\n")
    assert main(["plan", "--problem", "2", "--csv", "a.csv"]) == 0
    assert main(["plan", "--config", "c.toml", "--csv", "b.csv"]) == 0
    capsys.readouterr()
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_other_tables_are_accepted_for_their_modules(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[limits]\nv_max = 1\n[cart]\nmass = 3\n[robust]\nspread = 0.05\n[sweep]\nT = [1, 2]\n")
    beam, transfer = load_config(path)
    assert transfer.N == 20


# -- N = "auto" holds for every delivered signal -----------------------------------------------
@pytest.mark.parametrize("T, s, start, end", [(2.0, 1.9, 0.0, 0.7), (3.0, 1.5, 0.4, 0.0), (1.5, 1.6, 0.0, 0.3)])
def test_auto_N_holds_tolerance_for_every_signal(T, s, start, end):
    beam = problem(2)[0]
    tol = 1e-12
    auto = make_plan(beam, Transfer(T=T, s=s, N="auto", start=start, end=end, tol=tol))
    ref = make_plan(beam, Transfer(T=T, s=s, N=30, start=start, end=end))
    t = np.linspace(0, T, 2001)
    a, r = auto.signals(t), ref.signals(t)
    for name in ("f", "f_dot", "f_ddot", "tip", "tip_slope"):
        err = np.abs(getattr(a, name) - getattr(r, name)).max() / np.abs(getattr(r, name)).max()
        assert err <= tol, (name, auto.N, err)
    # the FMU's output derivatives: up to f^(5), tip''' and tip_slope'''
    Pa = auto.flat_output(t, 2 * auto.N + 5)
    Pr = ref.flat_output(t, 2 * ref.N + 5)
    for name, top in (("input", 5), ("tip", 3), ("tip_slope", 3)):
        for k in range(top + 1):
            sa = (auto._c[name][:, None] * Pa[k::2][: auto.N + 1]).sum(axis=0)
            sr = (ref._c[name][:, None] * Pr[k::2][: ref.N + 1]).sum(axis=0)
            assert np.abs(sa - sr).max() <= tol * np.abs(sr).max(), (name, k)


@pytest.mark.slow
def test_readme_peak_for_s_1_2_T_1_against_independent_reference():
    """README: s = 1.2, T = 1 swings the cart to 666.4 m at t = 0.508 s for a 0.4 m transfer
    (a 1 ms grid shows 659.5 m). Checked against tests/reference_plan.py (50 digits, no shared code)."""
    from reference_plan import plan_reference

    beam, _ = problem(2)
    plan = make_plan(beam, Transfer(T=1.0, s=1.2, N="auto", start=0.4, end=0.0))
    t = np.linspace(0.5, 0.515, 15001)
    f = plan.f(t)
    i = int(np.argmax(f))
    t_peak, f_peak = t[i], f[i]
    grid = plan.f(np.linspace(0, 1, 1001))
    ref = plan_reference(beam, 1.0, 1.2, plan.N, 0.4, 0.0, [t_peak, 0.508], dps=40)
    (f_ref, fd_ref, fdd_ref, _), (f_grid_ref, *_) = ref
    assert abs(float(f_ref) - f_peak) <= 1e-9 * f_peak
    assert float(fdd_ref) < 0 and abs(float(fd_ref)) * 1e-6 < 1e-3 * f_peak  # a maximum to within 1 us
    assert round(float(f_ref), 1) == 666.4 and round(t_peak, 3) == 0.508
    assert round(float(grid.max()), 1) == 659.5 == round(float(f_grid_ref), 1)


# -- flags that work -------------------------------------------------------------------------------
def test_coefficients_latex_with_json(capsys):
    code, out, _ = _run(["coefficients", "-N", "3", "--latex", "2", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert data["k"] == 2 and data["g"].startswith("g_{2} =") and data["h"].startswith("h_{2} =")


def test_version(capsys):
    code, out, _ = _run(["--version"], capsys)
    assert code == 0 and out.startswith("flatbeam ")


@pytest.mark.parametrize("argv, words", [
    (["export", "planner-fmu", "--help"], ["OUT.fmu", "--fmi", "--problem", "examples:"]),
    (["export", "plant-fmu", "--help"], ["OUT.fmu", "-n N", "--fmi", "examples:"]),
    (["export", "modelica", "--help"], ["OUT.mo", "-n N", "examples:"]),
    (["export", "system", "--help"], ["OUT.ssp", "-n N", "--fmi", "examples:"]),
    (["coefficients", "--help"], ["--digits", "--latex", "examples:"]),
    (["plan", "--help"], ["--dt", "--csv", "examples:"]),
])
def test_every_subcommand_has_its_own_help(argv, words, capsys):
    code, out, _ = _run(argv, capsys)
    assert code == 0
    for w in words:
        assert w in out, w
    if "plant-fmu" in argv or "modelica" in argv:
        assert "--problem" not in out
    if "planner-fmu" in argv:
        assert "-n N" not in out


def test_every_option_has_a_description():
    parser = build_parser()

    def walk(p):
        for action in p._actions:
            if action.help is None:
                raise AssertionError(f"{p.prog}: {action.option_strings or action.dest} has no help")
            for sub in getattr(action, "choices", None) or {}:
                if isinstance(action.choices, dict):
                    walk(action.choices[sub])

    walk(parser)


def test_export_system_fmi3_is_refused_not_ignored(tmp_path, capsys):
    code, _, err = _run(["export", "system", str(tmp_path / "s.ssp"), "--fmi", "3"], capsys)
    assert code == 2 and "--fmi" in err and "invalid choice: 3" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s.ssp").exists()


@pytest.mark.fmu
def test_files_follow_the_umask(tmp_path, capsys):
    old = os.umask(0o027)
    try:
        assert main(["export", "modelica", str(tmp_path / "b.mo"), "-n", "8"]) == 0
        assert main(["plan", "--csv", str(tmp_path / "p.csv"), "--dt", "0.01"]) == 0
    finally:
        os.umask(old)
    capsys.readouterr()
    for name in ("b.mo", "p.csv"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640, name


# -- progress ----------------------------------------------------------------------------------------
def test_progress_speaks_only_for_slow_stages():
    import io
    import time

    buf = io.StringIO()
    p = Progress("test", after=0.2, stream=buf)
    p("quick stage")
    p("slow stage")
    time.sleep(1.2)
    p.close()
    text = buf.getvalue()
    assert "quick stage" not in text
    assert "flatbeam test: slow stage ..." in text and "done in" in text


@pytest.mark.slow
def test_long_run_reports_progress_on_stderr(tmp_path):
    cfg = tmp_path / "b.toml"
    cfg.write_text('[beam]\nrho = "0.1"\nEI = "0.3*exp(x)"\n')
    env = {**os.environ, "FLATBEAM_PROGRESS_AFTER": "0"}  # a fast machine must not make the stage too short to show
    proc = subprocess.run([sys.executable, "-m", "flatbeam", "coefficients", "--config", str(cfg), "-N", "30",
                           "--digits", "40"], capture_output=True, text=True, cwd=ROOT, timeout=600, check=True,
                          env=env)
    assert "Taylor stepping" in proc.stderr and "done in" in proc.stderr
    assert "taylor" in proc.stdout

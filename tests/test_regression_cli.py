"""`flatbeam regression` can fail: a missing, corrupted or non-matching reference is an error, and
an installed (non-editable) package finds its own reference runs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

import flatbeam.integration.regression as regression
from flatbeam.integration.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _fake_fresh(number, workdir):
    t = np.linspace(0, 1, 11)
    return {"t": t, "planner.f": np.sin(t + number), "plant.tip": np.cos(t)}


def _write(folder: Path, number: int, columns: dict) -> None:
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    lines = [",".join(names)] + [",".join(repr(float(v)) for v in row) for row in rows]
    (folder / f"regression_problem{number}.csv").write_text("\n".join(lines) + "\n")


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(regression, "fresh_run", _fake_fresh)


def test_matching_references_pass_and_count_columns(fake, tmp_path, capsys):
    for n in (1, 2):
        _write(tmp_path, n, _fake_fresh(n, None))
    assert regression.run(data=tmp_path) == 0
    assert "compared 4 columns: all within tolerance" in capsys.readouterr().out


def test_out_of_tolerance_fails(fake, tmp_path):
    for n in (1, 2):
        cols = _fake_fresh(n, None)
        cols["plant.tip"] = cols["plant.tip"] * (1 + 1e-6)
        _write(tmp_path, n, cols)
    assert regression.run(data=tmp_path) == 3  # a check that failed, not an internal error (1)


def test_nothing_compared_is_an_error(fake, tmp_path):
    for n in (1, 2):
        _write(tmp_path, n, {"t": np.linspace(0, 1, 11), "other": np.zeros(11)})
    with pytest.raises(regression.RegressionError, match="nothing was compared"):
        regression.run(data=tmp_path)


@pytest.mark.parametrize("content, words", [
    (None, "does not exist"),
    ("", "no data rows"),
    ("t,planner.f\n", "no data rows"),
    ("t,planner.f\n0.0,abc\n", "not numbers"),
    ("t,planner.f\n0.0,1.0,2.0\n", "not (finite )?numbers"),
    ("\x00\xff\xfe garbage", "no data rows"),
    ("t,t\n0,0\n", "malformed header"),
    ("t,planner.f\n0.0,nan\n", "finite"),
])
def test_missing_or_corrupted_reference_is_an_error(fake, tmp_path, content, words):
    for n in (1, 2):
        _write(tmp_path, n, _fake_fresh(n, None))
    target = tmp_path / "regression_problem1.csv"
    if content is None:
        target.unlink()
    else:
        target.write_text(content)
    with pytest.raises(regression.RegressionError, match=words):
        regression.run(data=tmp_path)


@pytest.mark.slow
@pytest.mark.fmu
def test_installed_package_runs_regression(tmp_path):
    """pip install . (not editable) into a fresh venv; `flatbeam regression` there compares the shipped
    references and passes; a corrupted shipped reference makes it exit non-zero."""
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv*", ".git", "__pycache__", "*.egg-info",
                                                              "build", "out", ".pytest_cache", ".ruff_cache"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    # the dependencies (numpy, sympy, fmpy, setuptools, ...) from this interpreter's site-packages; a
    # plain path line does not run that folder's .pth files, so an editable flatbeam there stays invisible
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    # a wheel built the ordinary way (isolated build: pip fetches setuptools from the package index)
    dist = tmp_path / "dist"
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(dist), str(src)],
                           capture_output=True, text=True, env=env, cwd=tmp_path, check=False)
    if built.returncode != 0:
        pytest.skip(f"cannot build a wheel here (no package index for setuptools?): {built.stderr[-300:]}")
    wheel = next(dist.glob("flatbeam-*.whl"))
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel)],
                   check=True, env=env, cwd=tmp_path)
    where = subprocess.run([str(py), "-c", "import flatbeam.integration as i; print(i.__file__)"],
                           check=True, capture_output=True, text=True, env=env, cwd=tmp_path).stdout
    assert where.startswith(site), where  # the installed copy, not the source tree
    # one namespace: the wheel puts nothing at the top of site-packages but flatbeam and its metadata
    import zipfile
    top = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert top == {"flatbeam", next(t for t in top if t.endswith(".dist-info"))}, top
    assert not Path(site, "pyproject.toml").exists() and not Path(site, "flatbeam", "pyproject.toml").exists()
    flatbeam = venv / "bin" / "flatbeam"
    version = subprocess.run([str(flatbeam), "--version"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.startswith("flatbeam 0.")
    run = subprocess.run([str(flatbeam), "regression"], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=1800)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "compared" in run.stdout and "all within tolerance" in run.stdout
    shipped = Path(site, "flatbeam", "integration", "data", "regression_problem1.csv")
    assert str(shipped) in run.stdout and shipped.exists()
    shipped.write_text("t,planner.f\n0.0,garbage\n")
    bad = subprocess.run([str(flatbeam), "regression"], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=600)
    assert bad.returncode == 2 and "regression_problem1.csv" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr


def test_cli_reports_a_missing_reference_in_one_line(fake, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(regression, "DATA", tmp_path)
    assert main(["regression"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]


def test_cli_out_of_tolerance_exits_3_with_progress_on_stderr(fake, tmp_path, monkeypatch, capsys):
    for n in (1, 2):
        cols = _fake_fresh(n, None)
        cols["plant.tip"] = cols["plant.tip"] * (1 + 1e-6)
        _write(tmp_path, n, cols)
    monkeypatch.setattr(regression, "DATA", tmp_path)
    assert main(["regression"]) == 3  # a check that ran and failed; 1 is reserved for internal errors
    out, err = capsys.readouterr()
    assert "OUT OF TOLERANCE" in out and "FAILED" in out
    assert "co-simulating" in err and "co-simulating" not in out


def test_update_refuses_an_installed_package(fake, tmp_path, monkeypatch, capsys):
    data = tmp_path / "site-packages" / "flatbeam" / "integration" / "data"  # no pyproject.toml above
    data.mkdir(parents=True)
    _write(data, 1, {"t": np.zeros(3)})
    before = (data / "regression_problem1.csv").read_bytes()
    monkeypatch.setattr(regression, "DATA", data)
    assert main(["regression", "--update"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--update" in err[0] and "installed" in err[0]
    assert (data / "regression_problem1.csv").read_bytes() == before
    assert sorted(p.name for p in data.iterdir()) == ["regression_problem1.csv"]


def test_update_writes_nothing_when_a_run_fails(tmp_path, monkeypatch):
    def fresh(number, workdir):
        if number == 2:
            raise regression.RegressionError("problem 2 failed")
        return _fake_fresh(number, workdir)

    monkeypatch.setattr(regression, "fresh_run", fresh)
    _write(tmp_path, 1, {"t": np.zeros(3)})
    before = (tmp_path / "regression_problem1.csv").read_bytes()
    with pytest.raises(regression.RegressionError):
        regression.run(update=True, data=tmp_path)
    assert (tmp_path / "regression_problem1.csv").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["regression_problem1.csv"]

"""The Modelica export (plant.modelica): the text, the argument checks, and a simulation of the
exported package by an independent toolchain, the pure-Python `modelica` package (Python >= 3.12,
run in its own venv), against the Python reference plant.simulate on the same mesh and input.

The venv is cached in $FLATBEAM_MODELICA_VENV (default: <tmp>/flatbeam-modelica-<version>) and
created from python3.12 ($FLATBEAM_PYTHON312 overrides the interpreter) when it is missing.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from flatbeam.plant import FiniteDifferenceBeam, simulate
from flatbeam.plant.inputs import smoothstep_cart
from flatbeam.plant.modelica import export_modelica
from flatbeam.symbolic.beam import Beam

pytestmark = [pytest.mark.slow]

MODELICA_VERSION = "0.0.205"
VENV = Path(os.environ.get("FLATBEAM_MODELICA_VENV",
                           Path(tempfile.gettempdir()) / f"flatbeam-modelica-{MODELICA_VERSION}"))

START, END, MOVE, STOP = 0.4, 0.0, 3.0, 4.0  # the example's defaults: rest to rest in 3 s, 1 s of vibration after
POINTS = 801  # output grid, every 5 ms
SOLVER_TOLERANCE = 1e-10  # rtol = atol of the toolchain's Radau

# max |Modelica - reference| / max |reference|. Measured (n = 30 with J, n = 20 without): tip 2e-12,
# w 5e-11, tip_slope 9e-9, clamp_moment 5e-8, clamp_shear 4e-7, energy 6e-11. All of it is the error of
# the toolchain's Radau (the reference propagates the modes exactly; its only error, the quintic
# interpolation of the degree-7 cart motion, is ~1e-18). The moment and the shear are second and
# third differences of w over h, which amplify the integration error of the high modes. Bounds ~20x above.
TOLERANCES = {"tip": 3e-11, "w": 1e-9, "tip_slope": 2e-7, "clamp_moment": 1e-6, "clamp_shear": 1e-5,
              "energy": 1e-9}

# Run by the venv's Python 3.12: parse, flatten, causalize, simulate, and save every variable on the grid.
DRIVER = """
import sys
import numpy as np
from modelica.lang import parse
from modelica.sim import causalize, flatten, simulate

source, model, out, stop, tolerance, points = sys.argv[1:]
with open(source, encoding="utf-8") as stream:
    system = causalize(flatten([parse(stream.read())], model))
grid = np.linspace(0.0, float(stop), int(points))
result = simulate(system, stop=float(stop), tolerance=float(tolerance), times=grid)
# the grid times are among the reported samples, so interpolating at them returns them exactly
np.savez(out, **{name: np.interp(grid, result.time, result[name]) for name in result.names})
"""


def _run(command, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in command], capture_output=True, text=True, **kwargs)


def _python312() -> tuple[str, dict]:
    """The python3.12 interpreter and the environment to run it in, or skip."""
    interpreter = os.environ.get("FLATBEAM_PYTHON312") or shutil.which("python3.12")
    if interpreter is None:
        pytest.skip("python3.12 not found on PATH (the `modelica` toolchain needs Python >= 3.12; "
                    "FLATBEAM_PYTHON312 names another interpreter)")
    env = {**os.environ, "PYENV_VERSION": "3.12"}  # a pyenv shim runs 3.12 only when asked for it
    probe = _run([interpreter, "-c", "import sys; print(sys.version_info >= (3, 12))"], env=env)
    if probe.returncode != 0 or probe.stdout.strip() != "True":
        pytest.skip(f"{interpreter} does not run a Python >= 3.12: {probe.stderr.strip() or probe.stdout.strip()}")
    return interpreter, env


@pytest.fixture(scope="module")
def modelica_python() -> Path:
    """The venv's interpreter with modelica[sim] at MODELICA_VERSION; created or repaired when needed."""
    python = VENV / "bin" / "python"
    if not python.exists():
        interpreter, env = _python312()
        made = _run([interpreter, "-m", "venv", "--clear", VENV], env=env)
        if made.returncode != 0:
            pytest.fail(f"cannot create the venv {VENV} with {interpreter}:\n{made.stderr}")
    version = _run([python, "-c", "import modelica, numpy, scipy; print(modelica.__version__)"])
    if version.returncode != 0 or version.stdout.strip() != MODELICA_VERSION:
        installed = _run([python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                          f"modelica[sim]=={MODELICA_VERSION}"])
        if installed.returncode != 0:
            pytest.fail(f"cannot install modelica[sim]=={MODELICA_VERSION} into {VENV}:\n{installed.stderr}")
    return python


@pytest.mark.parametrize("beam, n", [(Beam.experiment(), 30), (Beam(J=0), 20)], ids=["tip-inertia", "no-tip-inertia"])
def test_modelica_toolchain_simulation_matches_the_python_reference(modelica_python, tmp_path, beam, n):
    source = export_modelica(tmp_path / "FlatBeam.mo", beam, n)
    out = tmp_path / "result.npz"
    ran = _run([modelica_python, "-c", DRIVER, source, "FlatBeam.Examples.RestToRest", out, STOP,
                SOLVER_TOLERANCE, POINTS], timeout=300)
    assert ran.returncode == 0, f"the modelica toolchain failed:\n{ran.stderr}"
    got = np.load(out)

    every = 5  # the reference steps 1 ms, the grid 5 ms
    reference = simulate(FiniteDifferenceBeam(beam, n), smoothstep_cart(START, END, MOVE), STOP, 1e-3, nodes=True)
    np.testing.assert_allclose(got["plant.f"], reference.f[::every], rtol=0, atol=1e-14)
    expected = {name: getattr(reference, name)[::every] for name in TOLERANCES if name != "w"}
    expected["w"] = reference.w[::every]
    actual = {name: got[f"plant.{name}"] for name in TOLERANCES if name != "w"}
    actual["w"] = np.column_stack([got[f"plant.w[{i}]"] for i in range(1, n + 2)])
    errors = {name: np.abs(actual[name] - expected[name]).max() / np.abs(expected[name]).max() for name in TOLERANCES}
    assert all(errors[name] < TOLERANCES[name] for name in TOLERANCES), errors


def _declared(text: str, prefix: str) -> list[str]:
    return re.findall(rf"^\s*{prefix} Units\.\w+ (\w+)", text, re.M)


def _array_default(text: str, name: str) -> np.ndarray:
    body = re.search(rf"{name}\[n \+ 1\] = \{{([^}}]*)\}}", text).group(1)
    return np.array([float(v) for v in body.split(",")])


def test_exported_text_holds_the_interface(tmp_path):
    beam = Beam.experiment()
    text = export_modelica(tmp_path / "plant.mo", beam).read_text()
    assert text.rstrip().endswith("end FlatBeam;") and "\npackage FlatBeam " in text
    for declaration in ("parameter Integer n(min = 4) = 150 ", "parameter Units.Length L = 0.5 ",
                        "parameter Units.Mass m = 0.402 ", "parameter Units.MomentOfInertia J = 0.00019 ",
                        "parameter Units.Length f0 = 0 ", "model Plant ", "model RestToRest ",
                        "Plant plant(f0 = f_start)", 'final unit = "kg/m"', 'final unit = "N.m2"'):
        assert declaration in text, declaration
    assert _declared(text, "input") == ["f", "f_dot", "f_ddot"]
    assert _declared(text, "output") == ["w", "tip", "tip_slope", "clamp_shear", "clamp_moment", "energy"]
    assert all(line.rstrip().endswith('";') for line in text.splitlines() if re.match(r"\s*(input|output) ", line))
    x = np.linspace(0.0, 0.5, 151)
    np.testing.assert_array_equal(_array_default(text, "rho"), beam.rho_at(x))  # round-trip decimals
    np.testing.assert_array_equal(_array_default(text, "EI"), beam.EI_at(x))
    assert "initial equation" in text and "J * der(tip_rate) = M[1]" in text
    assert len(re.findall(r"\bfor i in \S+ loop", text)) == text.count("end for;") == 4


def test_zero_tip_inertia_has_the_slope_as_a_constraint(tmp_path):
    text = export_modelica(tmp_path / "plant.mo", Beam(J=0), 10).read_text()
    assert "final parameter Units.MomentOfInertia J = 0 " in text
    assert 'M[1] = 0 "' in text and "tip_slope = (w[2] - w[1]) / h" in text
    assert "tip_rate" not in text


def test_options_reach_the_text(tmp_path):
    text = export_modelica(tmp_path / "plant.mo", Beam.experiment(), 8, package="Cart", f0=0.25,
                           move_from=0.1, move_to=-0.2, move_time=2.5, stop_time=6).read_text()
    assert "\npackage Cart " in text and text.rstrip().endswith("end Cart;")
    for declaration in ("f0 = 0.25 ", "f_start = 0.1 ", "f_end = -0.2 ", "T = 2.5 ", "StopTime = 6,"):
        assert declaration in text, declaration


@pytest.mark.parametrize("arguments, name", [
    ({"n_intervals": 3}, "n_intervals"), ({"n_intervals": 0}, "n_intervals"), ({"n_intervals": -5}, "n_intervals"),
    ({"n_intervals": 2.5}, "n_intervals"), ({"move_time": 0}, "move_time"), ({"move_time": -1.0}, "move_time"),
    ({"stop_time": 0.0}, "stop_time"), ({"f0": math.nan}, "f0"), ({"move_from": math.inf}, "move_from"),
    ({"package": "2beam"}, "package"), ({"package": "model"}, "package"),
])
def test_bad_arguments_raise_naming_the_parameter_and_write_nothing(tmp_path, arguments, name):
    with pytest.raises(ValueError, match=rf"^{name} = "):
        export_modelica(tmp_path / "plant.mo", Beam.experiment(), **arguments)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "plant.mo"
    target.write_text("old")

    def refuse(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError, match="disk full"):
        export_modelica(target, Beam.experiment(), 8)
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]

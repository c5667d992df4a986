"""The Modelica export (plant.modelica): the text, the argument checks, and simulations of both
exported packages by an independent toolchain, the pure-Python `modelica` package (Python >= 3.12,
run in its own venv), against the Python reference plant.simulate on the same mesh and input.

The venv is cached in $FLATBEAM_MODELICA_VENV (default: <tmp>/flatbeam-modelica-<version>) and
created from python3.12 ($FLATBEAM_PYTHON312 overrides the interpreter) when it is missing. The flange
package needs the MSL 4.1.0 subset: $FLATBEAM_MSL, else <repo>/../shared/third_party/msl-4.1.0-subset
(the folder that holds Modelica/). The toolchain runs the scripts beside this file: modelica_run.py
(flatten, simulate), modelica_units.py (the dimensional check) and msl_loader.py (the library).
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.plant import CartSamples, FiniteDifferenceBeam, simulate
from flatbeam.plant.inputs import smoothstep_cart
from flatbeam.plant.modelica import export_modelica, modelica_text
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

HERE = Path(__file__).resolve().parent
RUNNER, UNITS = HERE / "modelica_run.py", HERE / "modelica_units.py"  # run by the venv's Python 3.12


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


def _simulate(python, source, model, out, stop, points, msl=None, tolerance=SOLVER_TOLERANCE):
    """Every variable of ``model`` on the grid of ``points`` times over [0, stop], simulated by the toolchain."""
    library = [] if msl is None else ["--msl", msl]
    ran = _run([python, RUNNER, source, model, out, "--stop", stop, "--tolerance", tolerance, "--points", points,
                *library], timeout=600)
    assert ran.returncode == 0, f"the modelica toolchain failed on {model}:\n{ran.stderr}"
    return np.load(out)


@pytest.mark.parametrize("beam, n", [(Beam.experiment(), 30), (Beam(J=0), 20)], ids=["tip-inertia", "no-tip-inertia"])
def test_modelica_toolchain_simulation_matches_the_python_reference(modelica_python, tmp_path, beam, n):
    source = export_modelica(tmp_path / "FlatBeam.mo", beam, n)
    out = tmp_path / "result.npz"
    got = _simulate(modelica_python, source, "FlatBeam.Examples.RestToRest", out, STOP, POINTS)  # no MSL

    every = 5  # the reference steps 1 ms, the grid 5 ms
    reference = simulate(FiniteDifferenceBeam(beam, n), smoothstep_cart(START, END, MOVE), STOP, 1e-3, nodes=True)
    np.testing.assert_allclose(got["plant.f"], reference.f[::every], rtol=0, atol=1e-14)
    expected = {name: getattr(reference, name)[::every] for name in TOLERANCES if name != "w"}
    expected["w"] = reference.w[::every]
    actual = {name: got[f"plant.{name}"] for name in TOLERANCES if name != "w"}
    actual["w"] = np.column_stack([got[f"plant.w[{i}]"] for i in range(1, n + 2)])
    errors = {name: np.abs(actual[name] - expected[name]).max() / np.abs(expected[name]).max() for name in TOLERANCES}
    assert all(errors[name] < TOLERANCES[name] for name in TOLERANCES), errors


# ---- the flange package, with the MSL 4.1.0 subset ------------------------------------------------------

N_FLANGE = 10  # mesh of the flange checks: small for speed; every reference is the FD plant at the same n
PLAN_STEP = 0.05  # the export's step: Problem 2's plan sampled every 50 ms (the reference takes the same samples)
HORIZON = 5.0  # the plan lasts T = 3 s, then 2 s at rest
TIP_BOUND = 1e-10  # m, the bound on the tip against the FD plant (measured 1.4e-13)
# Relative to the largest value. Measured: tip_slope 3.6e-11, clamp_moment 8.2e-9, energy 3.9e-12; the flange
# force against the reference's clamp shear 2.0e-7 (a third difference: it amplifies the integration error of
# the high modes) and against the signal plant's in the same run 0; impulse of the flange force against the
# beam's momentum 2.4e-11; cart + beam momentum against the applied impulse 4.1e-13. Bounds about 25x above.
OUTPUT_BOUNDS = {"tip_slope": 1e-9, "clamp_moment": 2e-7, "energy": 1e-10}
FORCE_BOUND, SAME_RUN_BOUND, MOMENTUM_BOUND = 5e-6, 1e-9, 1e-9

# Test models beside the exported packages: the planned move with the signal plant on the same motion and
# the flange's impulse, and three wirings the toolchain must refuse.
CHECKS = """
package Checks "Test models around the exported packages"
  model Planned "The planned move, the signal plant on the same motion, and the impulse of the flange force"
    extends FlatBeamMSL.Examples.PlannedMove;
    FlatBeam.Plant signal(f0 = plan.f_start) "The signal-input plant on the flange's motion";
    Modelica.Units.SI.Impulse impulse(start = 0, fixed = true) "Integral of plant.flange.f";
  equation
    signal.f = plant.f;
    signal.f_dot = plant.f_dot;
    signal.f_ddot = plant.f_ddot;
    der(impulse) = plant.flange.f;
  end Planned;

  connector RotationalFlange "Modelica.Mechanics.Rotational.Interfaces.Flange as the MSL declares it"
    Modelica.Units.SI.Angle phi "Absolute rotation angle of flange";
    flow Modelica.Units.SI.Torque tau "Cut torque in the flange";
  end RotationalFlange;

  model Rotational "A rotational flange on the beam's translational flange"
    RotationalFlange shaft;
    FlatBeamMSL.Plant plant;
  equation
    connect(shaft, plant.flange);
  end Rotational;

  model Signal "A RealInput on the beam's translational flange"
    Modelica.Blocks.Interfaces.RealInput u;
    FlatBeamMSL.Plant plant;
  equation
    connect(u, plant.flange);
  end Signal;

  model Twice "Two position sources on one flange"
    Modelica.Blocks.Sources.RealExpression move(y = 0);
    Modelica.Mechanics.Translational.Sources.Position first(exact = true);
    Modelica.Mechanics.Translational.Sources.Position second(exact = true);
    FlatBeamMSL.Plant plant;
  equation
    connect(move.y, first.s_ref);
    connect(move.y, second.s_ref);
    connect(first.flange, plant.flange);
    connect(second.flange, plant.flange);
  end Twice;
end Checks;
"""


@pytest.fixture(scope="module")
def msl() -> Path:
    """The Modelica/ folder of the MSL 4.1.0 subset, or skip."""
    root = Path(os.environ.get("FLATBEAM_MSL") or HERE.parent.parent / "shared" / "third_party" / "msl-4.1.0-subset")
    if not (root / "Modelica" / "package.mo").is_file():
        pytest.skip(f"the MSL 4.1.0 subset is not at {root} (FLATBEAM_MSL names the folder that holds Modelica/)")
    return root / "Modelica"


@pytest.fixture(scope="module")
def problem2():
    """Problem 2's beam, its plan sampled at PLAN_STEP on [0, T], and the same samples held at rest to HORIZON."""
    beam, transfer = problem(2)
    plan = make_plan(beam, transfer)
    grid = np.linspace(0.0, plan.T, round(plan.T / PLAN_STEP) + 1)
    s = plan.signals(grid)
    assert s.f_dot[-1] == 0 and s.f_ddot[-1] == 0  # at rest at T: the table's tail holds f(T)
    rest = plan.T + PLAN_STEP * np.arange(1, round((HORIZON - plan.T) / PLAN_STEP) + 1)
    zeros = np.zeros(rest.size)
    held = CartSamples(np.concatenate([grid, rest]), np.concatenate([s.f, zeros + s.f[-1]]),
                       np.concatenate([s.f_dot, zeros]), np.concatenate([s.f_ddot, zeros]))
    return beam, CartSamples(grid, s.f, s.f_dot, s.f_ddot), held


@pytest.fixture(scope="module")
def flange_source(problem2, tmp_path_factory) -> Path:
    """The export of Problem 2's beam on N_FLANGE intervals with its plan, and the test models after it."""
    beam, plan, _ = problem2
    source = tmp_path_factory.mktemp("flange") / "FlatBeam.mo"
    source.write_text(modelica_text(beam, N_FLANGE, plan=plan) + CHECKS, encoding="utf-8")
    return source


def _momentum(beam, got, n) -> np.ndarray:
    """The beam's momentum from its mass distribution: the tip mass and the trapezoidal rho(x) dx at the nodes,
    the clamp node moving with the cart."""
    x = np.linspace(0.0, beam.L, n + 1)
    weights = beam.rho_at(x) * beam.L / n * np.r_[0.5, np.ones(n - 1), 0.5]
    weights[0] += beam.m
    v = np.column_stack([got[f"plant.v[{i}]"] for i in range(1, n + 1)] + [got["plant.f_dot"]])
    return v @ weights


def _relative(got, want) -> float:
    return float(np.max(np.abs(got - want)) / np.max(np.abs(want)))


def test_flange_plant_on_the_plan_matches_the_fd_plant_and_its_force_is_the_momentum_rate(
        modelica_python, msl, problem2, flange_source, tmp_path):
    beam, _, held = problem2
    points = round(HORIZON / PLAN_STEP) + 1  # the reference's grid
    got = _simulate(modelica_python, flange_source, "Checks.Planned", tmp_path / "r.npz", HORIZON, points, msl)
    reference = simulate(FiniteDifferenceBeam(beam, N_FLANGE), held, HORIZON, PLAN_STEP)

    np.testing.assert_allclose(got["plant.f"], reference.f, rtol=0, atol=1e-15)  # the table is the plan's samples
    assert np.max(np.abs(got["plant.tip"] - reference.tip)) < TIP_BOUND
    errors = {name: _relative(got[f"plant.{name}"], getattr(reference, name)) for name in OUTPUT_BOUNDS}
    assert all(errors[name] < OUTPUT_BOUNDS[name] for name in OUTPUT_BOUNDS), errors
    force = got["plant.flange.f"]
    assert _relative(force, -reference.clamp_shear) < FORCE_BOUND  # the force on the beam: minus the clamp shear
    assert _relative(force, -got["signal.clamp_shear"]) < SAME_RUN_BOUND
    momentum = _momentum(beam, got, N_FLANGE)
    assert _relative(got["impulse"], momentum - momentum[0]) < MOMENTUM_BOUND  # flange.f = d/dt momentum


def test_force_driven_cart_conserves_the_applied_impulse(modelica_python, msl, problem2, flange_source, tmp_path):
    beam = problem2[0]
    got = _simulate(modelica_python, flange_source, "FlatBeamMSL.Examples.ForceDrivenCart", tmp_path / "r.npz",
                    STOP, 201, msl)
    t, F, T = np.linspace(0.0, STOP, 201), got["F"][0], got["T"][0]
    impulse = np.where(t < T, F * (t / 2 - T / (4 * np.pi) * np.sin(2 * np.pi * t / T)), F * T / 2)  # of F sin^2
    total = got["m_cart"][0] * got["cart.v"] + _momentum(beam, got, N_FLANGE)
    assert _relative(total, impulse) < MOMENTUM_BOUND
    assert np.ptp(got["plant.w[1]"]) > 0.1 and np.max(np.abs(got["plant.tip_slope"])) > 1e-3  # the beam moved


def test_flange_rest_to_rest_matches_the_fd_plant(modelica_python, msl, problem2, flange_source, tmp_path):
    got = _simulate(modelica_python, flange_source, "FlatBeamMSL.Examples.RestToRest", tmp_path / "r.npz",
                    STOP, 201, msl)
    reference = simulate(FiniteDifferenceBeam(problem2[0], N_FLANGE), smoothstep_cart(START, END, MOVE), STOP, 1e-3)
    every = 20  # the reference steps 1 ms, the grid 20 ms. Measured: tip 9.6e-13, flange force 1.9e-7
    assert _relative(got["plant.tip"], reference.tip[::every]) < TOLERANCES["tip"]
    assert _relative(got["plant.flange.f"], -reference.clamp_shear[::every]) < FORCE_BOUND


@pytest.mark.parametrize("model, refusal", [
    ("Checks.Rotational", "joins RotationalFlange to Flange_a, and the two do not carry the same variables"),
    ("Checks.Signal", "joins RealInput to Flange_a, and the two do not carry the same variables"),
    ("Checks.Twice", "over-determined"),
])
def test_wrong_wiring_is_refused_by_the_toolchain(modelica_python, msl, flange_source, tmp_path, model, refusal):
    ran = _run([modelica_python, RUNNER, flange_source, model, tmp_path / "r.npz", "--msl", msl, "--stop", 0.01],
               timeout=300)
    assert ran.returncode == 3 and refusal in ran.stderr, ran.stderr


# units every public variable of the plants declares (Modelica.Units.SI spelling)
PLANT_UNITS = {"L": "m", "m": "kg", "J": "kg.m2", "rho[1]": "kg/m", "EI[1]": "N.m2", "f0": "m", "h": "m", "x[2]": "m",
               "f": "m", "f_dot": "m/s", "f_ddot": "m/s2", "w[1]": "m", "tip": "m", "tip_slope": "rad",
               "clamp_moment": "N.m", "energy": "J", "v[1]": "m/s", "tip_rate": "rad/s", "M[1]": "N.m"}
SIGNAL_UNITS = {**PLANT_UNITS, "clamp_shear": "N"}
FLANGE_UNITS = {**PLANT_UNITS, "flange.s": "m", "flange.f": "N"}
MODELS = ["plain:FlatBeam.Plant", "plain:FlatBeam.Examples.RestToRest", "FlatBeamMSL.Plant",
          "FlatBeamMSL.Examples.PlannedMove", "FlatBeamMSL.Examples.RestToRest", "FlatBeamMSL.Examples.ForceDrivenCart",
          "plain:NoTip.Plant", "NoTipMSL.Plant", "NoTipMSL.Examples.ForceDrivenCart"]  # NoTip: J = 0


def _broken(text: str) -> str:
    """The export renamed Broken, with a wrong unit in each package: the check must find both."""
    text = text.replace("FlatBeam", "Broken")
    text = text.replace("output SI.Energy energy", "output SI.Force energy")
    return text.replace("M[n + 1] = 2 * EI[n + 1] * (w[n] - f) / h^2", "M[n + 1] = 2 * EI[n + 1] * (w[n] - f) / h")


def test_units_of_every_equation_agree_with_the_declared_si_types(modelica_python, msl, problem2, tmp_path):
    beam, plan, _ = problem2
    text = modelica_text(beam, 6, plan=plan)
    source = tmp_path / "units.mo"
    source.write_text(text + _broken(text) + modelica_text(Beam(J=0), 6, package="NoTip"), encoding="utf-8")
    broken = ["plain:Broken.Plant", "BrokenMSL.Plant"]
    ran = _run([modelica_python, UNITS, tmp_path / "units.json", "--msl", msl, source, *MODELS, *broken,
                "plain:FlatBeamMSL.Plant"], timeout=300)
    assert ran.returncode == 0, ran.stderr
    report = json.loads((tmp_path / "units.json").read_text())
    for model in MODELS:
        assert "error" not in report[model] and report[model]["problems"] == [], (model, report[model].get("error"))
    for model, expected in (("plain:FlatBeam.Plant", SIGNAL_UNITS), ("FlatBeamMSL.Plant", FLANGE_UNITS)):
        assert {name: report[model]["units"][name] for name in expected} == expected
    for model in ("plain:FlatBeam.Plant", "FlatBeamMSL.Plant", "plain:NoTip.Plant", "NoTipMSL.Plant"):
        assert report[model]["unitless"] == []  # every Real of the plants is checked, none is unknown
    assert {name: report["FlatBeamMSL.Examples.PlannedMove"]["units"][name] for name in ("plan.y", "plan.dt")} == \
        {"plan.y": "m", "plan.dt": "s"}
    assert any("M[7]" in p and "kg.m2.s-2 against kg.m3.s-2" in p for p in report["plain:Broken.Plant"]["problems"])
    assert any("energy" in p and "kg.m.s-2 against kg.m2.s-2" in p for p in report["BrokenMSL.Plant"]["problems"])
    # the signal package needs no library (flattened without it above); the flange package needs the MSL
    assert "Modelica.Units.SI" in report["plain:FlatBeamMSL.Plant"]["error"]


def test_flange_package_text(tmp_path, problem2):
    beam, plan, _ = problem2
    text = export_modelica(tmp_path / "plant.mo", beam, 8, plan=plan).read_text()
    msl_package = text[text.index("\npackage FlatBeamMSL "):]
    assert msl_package.rstrip().endswith('annotation(uses(Modelica(version = "4.1.0")));\nend FlatBeamMSL;')
    assert "uses(" not in text[:text.index("\npackage FlatBeamMSL ")]  # the signal package needs no library
    for declaration in ("Modelica.Mechanics.Translational.Interfaces.Flange_a flange", "f = flange.s;",
                        "f_dot = der(f);", "f_ddot = der(f_dot);", "parameter SI.Length L = 0.5 ",
                        "parameter BendingStiffness EI[n + 1] = ", "output SI.Torque clamp_moment",
                        "Position(exact = false)", "Sources.Position position(exact = true)",
                        "block PlanTable", "model PlannedMove", "model ForceDrivenCart", "Components.Mass cart(",
                        "parameter SI.Time dt = 0.05 ", "61 samples"):
        assert declaration in msl_package, declaration
    assert not re.search(r"(?<!Modelica\.)\bUnits\.", msl_package)  # SI types only, not the signal package's
    plant = msl_package[msl_package.index("model Plant "):msl_package.index("end Plant;")]
    assert not re.search(r"^\s*input ", plant, re.M)  # the cart motion comes through the flange
    assert msl_package.count("noEvent(time < ") == plan.t.size - 1  # one joint per sample but the first
    assert "block PlanTable" not in export_modelica(tmp_path / "plain.mo", beam, 8).read_text()  # no plan, no table


def _declared(text: str, prefix: str) -> list[str]:
    return re.findall(rf"^\s*{prefix} Units\.\w+ (\w+)", text, re.M)


def _array_default(text: str, name: str) -> np.ndarray:
    body = re.search(rf"{name}\[n \+ 1\] = \{{([^}}]*)\}}", text).group(1)
    return np.array([float(v) for v in body.split(",")])


def test_exported_text_holds_the_interface(tmp_path):
    beam = Beam.experiment()
    text = export_modelica(tmp_path / "plant.mo", beam).read_text()
    assert "\nend FlatBeam;\n" in text and "\npackage FlatBeam " in text and text.rstrip().endswith("end FlatBeamMSL;")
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
    assert len(re.findall(r"\bfor i in \S+ loop", text)) == text.count("end for;") == 8  # 4 in each plant


def test_zero_tip_inertia_has_the_slope_as_a_constraint(tmp_path):
    text = export_modelica(tmp_path / "plant.mo", Beam(J=0), 10).read_text()
    assert "final parameter Units.MomentOfInertia J = 0 " in text
    assert 'M[1] = 0 "' in text and "tip_slope = (w[2] - w[1]) / h" in text
    assert "tip_rate" not in text


def test_options_reach_the_text(tmp_path):
    text = export_modelica(tmp_path / "plant.mo", Beam.experiment(), 8, package="Cart", f0=0.25,
                           move_from=0.1, move_to=-0.2, move_time=2.5, stop_time=6).read_text()
    assert "\npackage Cart " in text and "\nend Cart;\n" in text and text.rstrip().endswith("end CartMSL;")
    for declaration in ("f0 = 0.25 ", "f_start = 0.1 ", "f_end = -0.2 ", "T = 2.5 ", "StopTime = 6,"):
        assert declaration in text, declaration


@pytest.mark.parametrize("arguments, name", [
    ({"n_intervals": 3}, "n_intervals"), ({"n_intervals": 0}, "n_intervals"), ({"n_intervals": -5}, "n_intervals"),
    ({"n_intervals": 2.5}, "n_intervals"), ({"move_time": 0}, "move_time"), ({"move_time": -1.0}, "move_time"),
    ({"stop_time": 0.0}, "stop_time"), ({"f0": math.nan}, "f0"), ({"move_from": math.inf}, "move_from"),
    ({"package": "2beam"}, "package"), ({"package": "model"}, "package"),
    ({"plan": [0.0, 1.0]}, "plan"), ({"plan": CartSamples([1, 2], [0, 0], [0, 0], [0, 0])}, "plan t\\[0\\]"),
    ({"plan": CartSamples([0, 1, 3], [0, 0, 0], [0, 0, 0], [0, 0, 0])}, "plan steps"),
    ({"plan": CartSamples([0, 1, 2], [0, 1, 2], [1, 1, 1], [0, 0, 0])}, "plan f_t\\[0\\]"),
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

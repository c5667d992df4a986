"""FMI Cross-Check artefacts for exported FMUs (the layout and formats of modelica/fmi-cross-check).

For each FMI 2 platform folder an FMU carries (linux64, win64, darwin64) the tree gets

    <DIR>/fmus/2.0/cs/<platform>/flatbeam/<version>/<Model>/
        <Model>.fmu       the FMU as exported
        <Model>_ref.csv   reference outputs, computed by the Python planner / Python plant, not by the FMU
        <Model>_ref.opt   StartTime, StopTime, StepSize, RelTol
        <Model>_in.csv    the plant's inputs f, f_dot, f_ddot (the plan), for a tool to feed the FMU
        <Model>_cc.sh / _cc.bat   the FMI Compliance Checker call of the rules; where the checker is
                          built (tools/build_checkers.sh) and runs here (linux64), also its
                          <Model>_cc.log and <Model>_cc.csv
        ReadMe.txt        what the model is, what the reference is and how it was computed

``python -m fmpy.cross_check.validate_vendor_repo DIR`` checks the tree (see :func:`validate`).
The FMI 3 FMUs have no cross-check layout in that validator; only FMI 2 FMUs are written here.
"""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from flatbeam.common import settings
from flatbeam.fmu_planner.planner import MotionPlan
from flatbeam.plant import FiniteDifferenceBeam

from .scenario import cart_signal, run_python_plant

TOOL = "flatbeam"
PLANNER_OUTPUTS = ("f", "f_dot", "f_ddot", "tip", "tip_slope")
PLANT_OUTPUTS = ("tip", "tip_slope", "clamp_shear", "clamp_moment", "energy")
PLANT_INPUTS = ("f", "f_dot", "f_ddot")
FMI2_PLATFORMS = ("linux64", "win64", "darwin64")


def tool_version() -> str:
    try:
        return metadata.version("flatbeam")
    except metadata.PackageNotFoundError:
        return "0"


@dataclass
class Case:
    """One model's reference run: the FMU, the time grid and the columns of _ref.csv (and _in.csv)."""

    fmu: Path
    t: np.ndarray
    ref: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray] | None
    step: float
    readme: str


def fmu_platforms(fmu: Path) -> list[str]:
    """The FMI 2 platform folders under binaries/ of the FMU."""
    with zipfile.ZipFile(fmu) as zf:
        found = {n.split("/")[1] for n in zf.namelist() if n.startswith("binaries/") and n.count("/") >= 2}
    return [p for p in FMI2_PLATFORMS if p in found]


def _csv(path: Path, t: np.ndarray, columns: dict[str, np.ndarray]) -> None:
    names = ["time", *columns]
    data = np.column_stack([t, *columns.values()])
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(f'"{n}"' for n in names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.12g")


def planner_case(plan: MotionPlan, fmu: Path, t_end: float, step: float) -> Case:
    t = np.linspace(0.0, t_end, int(round(t_end / step)) + 1)
    s = plan.signals(t)
    return Case(fmu, t, {name: getattr(s, name) for name in PLANNER_OUTPUTS}, None, step, (
        f"The planner FMU of flatbeam {tool_version()}: the cart trajectory f(t) of a flatness-based motion plan "
        f"of a beam with tip mass on a cart (T = {plan.T} s, Gevrey order s = {plan.transfer.s}, N = {plan.N}), "
        "and the planned tip motion, as outputs. No inputs.\n\n"
        "Reference (_ref.csv): the Python planner of flatbeam (fmu_planner.planner.MotionPlan.signals), which "
        "evaluates the same series in double precision from exact coefficients; it is not a run of the FMU.\n"
        "Simulate with the FMU's default parameters and the step size of _ref.opt.\n"))


def plant_case(plan: MotionPlan, model: FiniteDifferenceBeam, fmu: Path, t_end: float, step: float) -> Case:
    result, _ = run_python_plant(plan, model, after=t_end - plan.T, dt=step)
    f, f_dot, f_ddot = cart_signal(plan)(result.t)
    return Case(fmu, result.t, {name: getattr(result, name) for name in PLANT_OUTPUTS},
                {"f": f, "f_dot": f_dot, "f_ddot": f_ddot}, step, (
        f"The plant FMU of flatbeam {tool_version()}: a finite-difference model ({model.n_intervals} intervals) "
        "of a non-uniform Euler-Bernoulli beam with a tip mass, clamped to a cart whose position f(t) (with "
        "f_dot, f_ddot) is the input.\n\n"
        "Inputs (_in.csv): the planner's cart trajectory (Problem plan with "
        f"T = {plan.T} s, s = {plan.transfer.s}); f, f_dot and f_ddot belong together.\n"
        "Reference (_ref.csv): the Python plant of flatbeam (plant.simulate: exact modal propagation with the "
        "cart acceleration as a cubic on each step), driven by the plan itself; it is not a run of the FMU. A "
        "tool that interpolates _in.csv linearly and passes no input derivatives follows f'' piecewise linearly "
        "and deviates from the reference by a small fraction of the tip motion.\n"))


def write_case(root: Path, case: Case, version: str | None = None) -> list[Path]:
    """Write one model's artefacts under root/fmus/2.0/cs/<platform>/flatbeam/<version>/<Model>/."""
    version = version or tool_version()
    model = read_model_description(str(case.fmu)).modelName
    written = []
    for platform in fmu_platforms(case.fmu):
        folder = root / "fmus" / "2.0" / "cs" / platform / TOOL / version / model
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(case.fmu, folder / f"{model}.fmu")
        _csv(folder / f"{model}_ref.csv", case.t, case.ref)
        if case.inputs is not None:
            _csv(folder / f"{model}_in.csv", case.t, case.inputs)
        (folder / f"{model}_ref.opt").write_text(
            f"StartTime,{float(case.t[0])!r}\nStopTime,{float(case.t[-1])!r}\nStepSize,{float(case.step)!r}\n"
            "RelTol,1e-06\n")
        (folder / "ReadMe.txt").write_text(case.readme)
        _compliance_checker(folder, model, platform, case)
        written.append(folder)
    return written


def checker_path() -> Path | None:
    """fmuCheck as tools/build_checkers.sh installs it, if it is there."""
    exe = settings.checkers_dir() / "bin" / "fmuCheck"
    return exe if exe.is_file() else None


def _compliance_checker(folder: Path, model: str, platform: str, case: Case) -> None:
    """<Model>_cc.sh/.bat with the checker call of the rules; on linux64 run it when it is built."""
    args = ["-i", f"{model}_in.csv"] if case.inputs is not None else []
    args += ["-e", f"{model}_cc.log", "-o", f"{model}_cc.csv", "-l", "3", "-n", "0", "-h", repr(float(case.step)),
             "-s", repr(float(case.t[-1])), "-k", "cs", f"{model}.fmu"]
    if platform == "win64":
        (folder / f"{model}_cc.bat").write_text("fmuCheck.win64.exe " + " ".join(args) + "\r\n")
        return
    (folder / f"{model}_cc.sh").write_text(f"#!/bin/sh\n./fmuCheck.{platform} " + " ".join(args) + "\n")
    exe = checker_path()
    if platform == "linux64" and exe is not None:
        subprocess.run([str(exe), *args], cwd=folder, capture_output=True, timeout=600)


def write_cross_check(root: str | Path, plan: MotionPlan, *, planner_fmu: Path | None = None,
                      plant_fmu: Path | None = None, model: FiniteDifferenceBeam | None = None,
                      after: float = 2.0, step: float = 1e-3) -> list[Path]:
    """Artefacts for the given FMI 2 FMUs of ``plan`` (either or both); returns the model folders."""
    root = Path(root)
    t_end = plan.T + after
    written = []
    if planner_fmu is not None:
        written += write_case(root, planner_case(plan, Path(planner_fmu), t_end, step))
    if plant_fmu is not None:
        if model is None:
            raise ValueError("plant_fmu needs the FiniteDifferenceBeam it was exported from (model=)")
        written += write_case(root, plant_case(plan, model, Path(plant_fmu), t_end, step))
    return written


def validate(root: str | Path) -> tuple[int, list[str]]:
    """(number of FMUs validated, problems) from fmpy's vendor-repository validator."""
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    fmu_count, _, problems = validate_repo(str(root))
    return fmu_count, problems


def for_export(root: str | Path, beam, transfer, *, planner_fmu: Path | None = None, plant_fmu: Path | None = None,
               n_intervals: int = 150) -> list[Path]:
    """What ``flatbeam export ... --cross-check DIR`` writes: artefacts of the exported FMI 2 FMU(s), the
    references computed for (beam, transfer) (the plant is driven by that transfer's plan)."""
    from flatbeam.common.errors import InputError
    from flatbeam.fmu_planner.planner import make_plan

    for fmu in (planner_fmu, plant_fmu):
        if fmu is not None and read_model_description(str(fmu)).fmiVersion != "2.0":
            raise InputError("--cross-check: the FMI Cross-Check layout is for FMI 2 FMUs; export with --fmi 2")
    plan = make_plan(beam, transfer)
    model = FiniteDifferenceBeam(beam, n_intervals) if plant_fmu is not None else None
    return write_cross_check(root, plan, planner_fmu=planner_fmu, plant_fmu=plant_fmu, model=model)

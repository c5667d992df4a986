"""The coupled system: a plan's planner FMU driving the plant FMU, and its figures of merit."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flatbeam.fmu_planner.fmu import build_planner_fmu
from flatbeam.fmu_planner.planner import MotionPlan
from flatbeam.plant import FiniteDifferenceBeam
from flatbeam.plant.fmu import build_plant_fmu, start_parameters
from flatbeam.plant.fmu.export import check_model_exchange

from .cosim import CosimResult, cosimulate
from .scenario import TransferMetrics, metrics
from .ssp import export_system

CONNECTIONS = {"f": "f", "f_dot": "f_dot", "f_ddot": "f_ddot"}
RECORD = {"planner": ["f", "f_dot", "f_ddot", "tip"],
          "plant": ["tip", "tip_slope", "clamp_shear", "clamp_moment", "energy"]}


def plant_start(plan: MotionPlan, model: FiniteDifferenceBeam) -> dict[str, float]:
    """Plant FMU parameters that start the beam in the plan's start state z(0)."""
    z0 = plan.start_state(model.x)
    slope = float(plan.profile([0.0], [0.0], x_derivative=1)[0, 0])
    return start_parameters(model, z0["w"], z0["w_t"], slope, float(z0["tip_slope_velocity"]))


@dataclass
class SystemFmus:
    planner: Path
    plant: Path
    model: FiniteDifferenceBeam
    motion_end: float | None = None  # the end of the planner's baked-in schedule of moves, if it has one


def build_system(plan: MotionPlan, out_dir: str | Path, n_intervals: int = 150, name: str = "system",
                 fmi_version: int = 2, platforms=None, model_exchange: str = "physical", ladder=None,
                 schedule=()) -> SystemFmus:
    """Build the planner FMU of ``plan`` and the plant FMU of its beam into out_dir
    (platforms: see fmukit.build_fmu; model_exchange: the plant's form, see plant.fmu.export_plant_fmu;
    ladder and schedule: the planner's motion block, see fmu_planner.fmu.build_planner_fmu)."""
    out_dir = Path(out_dir)
    model = FiniteDifferenceBeam(plan.beam, n_intervals)
    check_model_exchange(model_exchange, None, model.n_intervals, fmi_version)  # before anything is built
    planner = build_planner_fmu(plan, out_dir / f"{name}_planner.fmu", fmi_version, platforms=platforms,
                                ladder=ladder, schedule=schedule)
    plant = build_plant_fmu(model, out_dir / f"{name}_plant.fmu", fmi_version,
                            f0=float(plan.signals(np.array([0.0])).f[0]), platforms=platforms,
                            model_exchange=model_exchange)
    return SystemFmus(planner, plant, model, schedule_end(plan, ladder, schedule))


def schedule_end(plan: MotionPlan, ladder, schedule) -> float | None:
    """When the last move of a baked-in schedule comes to rest (the Python move-sequence planner from the end
    of the scripted move), None without a schedule."""
    from flatbeam.fmu_planner.moves import MoveSequence

    if not schedule or ladder is None:
        return None
    end = float(plan.p_end if hasattr(plan, "p_end") else plan.transfer.pT.value)
    seq = MoveSequence(ladder, position=end, target=end, schedule=schedule)
    t = float(plan.T)
    seq.process(t, end)
    while math.isfinite(seq.next_event()):
        t = seq.next_event()
        seq.process(t, end)
    return t


def run_system(plan: MotionPlan, fmus: SystemFmus, after: float = 2.0, step: float = 1e-3
               ) -> tuple[CosimResult, TransferMetrics]:
    """Co-simulate planner -> plant from 0 to T + after; metrics on the plant's tip and energy."""
    result = cosimulate(fmus.planner, fmus.plant, plan.T + after, step, connections=CONNECTIONS, record=RECORD,
                        plant_parameters=plant_start(plan, fmus.model))
    return result, metrics(plan, result.t, result["plant.tip"], result["plant.energy"], result["planner.f"])


def export_ssp(plan: MotionPlan, fmus: SystemFmus, out_path: str | Path, after: float = 2.0,
               interface: str = "cs") -> Path:
    """The coupled system with the plant's start state bound as parameters (interface: see
    integration.ssp.export_system; "me" wants the modal plant)."""
    t_end = max(plan.T, fmus.motion_end or 0.0) + after  # the schedule's moves too
    return export_system(out_path, fmus.planner, fmus.plant, CONNECTIONS,
                         plant_parameters=plant_start(plan, fmus.model), t_end=t_end, outputs=RECORD,
                         interface=interface)

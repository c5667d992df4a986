"""One case of a study: plan, peaks, feasibility, plant run, one row per plant.

Everything here runs on a worker (or in-process for the serial run) and is deterministic: the
same case with the same shared context gives the same numbers, wherever it runs.
:func:`run_case` is the one function that computes a row; the shared context (coefficients per
distinct beam, FMU bytes per distinct beam and mesh) is built once by the engine and shipped.

Peaks are those of the plan's continuous signals sampled on a fine grid (``PEAK_GRID`` points in
[0, T] plus the Gevrey step's transition points); they are not refined between samples.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from flatbeam.fmu_planner.flat_output import Constant
from flatbeam.fmu_planner.gevrey import GevreyStep
from flatbeam.fmu_planner.planner import AUTO_N_MAX, MotionPlan, Transfer, make_plan
from flatbeam.integration.allocator import tune_allocator
from flatbeam.integration.scenario import metrics, run_python_plant
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import SeriesCoefficients

from .study import Study, attachment_parameters, base_beam

if TYPE_CHECKING:
    from flatbeam.integration.cosim import Coupling

PEAK_GRID = 4001
PEAK_COLUMNS = ("peak_f", "peak_f_dot", "peak_f_ddot", "peak_f_dddot", "peak_clamp_moment", "peak_clamp_shear",
                "peak_tip_deflection")
ROW_COLUMNS = ("case", "key", "plant", "status", "N", "f_min", "f_max", *PEAK_COLUMNS, "feasible", "violated",
               "residual", "energy_ratio", "plan_time", "plant_time", "wall_time", "cpu_time", "code_version")
FLOAT_COLUMNS = ("f_min", "f_max", *PEAK_COLUMNS, "residual", "energy_ratio", "plan_time", "plant_time", "wall_time",
                 "cpu_time")
NAN = float("nan")


# -- what is shared between cases ------------------------------------------------------------------
class SharedSeries:
    """The coefficients of one beam in a picklable form make_plan accepts in place of its
    GeneratingFunctions (``N`` and ``coefficients()``): boundary values and series coefficients at
    their working precision, the float64 Taylor generating functions for profiles, and the clamp
    boundary values that fmu_planner.limits needs for the clamp moment and shear (computed on the
    client from the real GeneratingFunctions, whose closed forms do not pickle)."""

    def __init__(self, gf):
        from flatbeam.fmu_planner.limits import clamp_boundary

        self.N = gf.N
        self.digits = gf.digits
        self.working_dps = gf.working_dps
        self.dg_L = list(gf.dg_L)
        self.dh_L = list(gf.dh_L)
        self.taylor = gf.taylor
        self.closed = None
        self.clamp_error = None
        try:
            self._flatbeam_clamp_values = clamp_boundary(gf)  # the cache fmu_planner.limits looks for first
        except Exception as exc:  # noqa: BLE001 - the clamp peaks of this beam become NaN, the rows stay
            self.clamp_error = f"{type(exc).__name__}: {exc}"
        co = gf.coefficients()
        self._co = SeriesCoefficients(input=list(co.input), tip=list(co.tip), tip_slope=list(co.tip_slope), gf=self)

    def values(self, xs, derivative: int = 0) -> np.ndarray:
        return self.taylor.values(xs, derivative)

    def coefficients(self) -> SeriesCoefficients:
        return self._co


@dataclass
class Context:
    """What every batch of a study needs, shipped once per worker."""

    study: Study
    code_version: str
    series: dict  # plan-beam key -> SharedSeries, or an error string
    planner_fmus: dict  # (plan-beam key, N) -> FMU bytes, or an error string
    plant_fmu: bytes | str | None  # the plant FMU of the study's mesh (its beam is set per case)


# -- the beams of a case ---------------------------------------------------------------------------
def _f(value) -> float:
    return float(value)


def beam_values(study: Study, case: dict, group: str, base: dict) -> dict:
    """L, m, J, EI_scale, rho_scale and the attachments' m1, J1, ... of ``group`` ("beam" or "plant") for a
    case, relative to ``base``."""
    out = dict(base)
    for name in ("L", "m", "J", "EI_scale", "rho_scale", *attachment_parameters(study.beam_table)):
        column = f"{group}.{name}"
        if column in case:
            p = next(p for p in study.parameters if p.column == column)
            out[name] = base[name] * (1.0 + case[column]) if p.relative else case[column]
    return out


_BASE: dict = {}


def base_beam_of(study: Study) -> Beam:
    key = repr(sorted(study.beam_table.items()))
    if key not in _BASE:
        if len(_BASE) > 4:
            _BASE.clear()
        _BASE[key] = base_beam(study)
    return _BASE[key]


def plan_beam_values(study: Study, case: dict) -> dict:
    b = base_beam_of(study)
    attached = {f"{q}{i}": _f(getattr(a, q)) for i, a in enumerate(b.masses, 1) for q in ("m", "J")}
    return beam_values(study, case, "beam", {"L": _f(b.L), "m": _f(b.m), "J": _f(b.J),
                                              "EI_scale": 1.0, "rho_scale": 1.0, **attached})


def beam_key(study: Study, values: dict) -> str:
    """A beam's identity: the base [beam] table (its profiles) and the case's L, m, J and scales.
    Worker caches outlive a study (a cluster runs many), so the base table is part of the key."""
    base = repr(sorted((k, repr(v)) for k, v in study.beam_table.items()))
    names = ("L", "m", "J", "EI_scale", "rho_scale", *attachment_parameters(study.beam_table))
    return base + ":" + ",".join(f"{k}={values[k]!r}" for k in names)


def _scaled_profile(profile, scale: float):
    if scale == 1.0:
        return profile.expr if profile.expr is not None else profile.callable
    if profile.expr is not None:
        return sp.Rational(repr(scale)) * profile.expr
    return lambda xs, f=profile.callable: scale * np.asarray(f(xs), dtype=float)


def make_beam(study: Study, values: dict) -> Beam:
    """The Beam of the plan (exact values, as the planner needs them)."""
    b = base_beam_of(study)
    if b.is_segmented:  # segments and attachments kept; positions move with L
        return _segmented(b, values)
    return Beam(L=values["L"], m=values["m"], J=values["J"], rho=_scaled_profile(b.rho, values["rho_scale"]),
                EI=_scaled_profile(b.EI, values["EI_scale"]))


def _segmented(b: Beam, values: dict) -> Beam:
    """The segmented base beam with the case's L, m, J, scales and attachment values (exact decimals)."""
    def exact(v):
        return sp.Rational(repr(float(v)))

    attached = [(exact(values[f"m{i}"]), exact(values[f"J{i}"])) for i in range(1, len(b.masses) + 1)]
    moved = b.scaled(L=exact(values["L"]) / b.L, rho=values["rho_scale"], EI=values["EI_scale"], attached=attached)
    return Beam(L=moved.L, m=exact(values["m"]), J=exact(values["J"]), segments=moved.segments, masses=moved.masses)


class PlantBeam:
    """The beam the plant simulates: the study's base beam with the case's values (floats only; a
    segmented one is a Beam of exact decimals)."""

    def __init__(self, base: Beam, values: dict):
        self.L, self.m, self.J = values["L"], values["m"], values["J"]
        if not (math.isfinite(self.L) and self.L > 0):
            raise ValueError(f"plant L = {self.L!r}: must be > 0")
        for name in ("m", "J"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"plant {name} = {getattr(self, name)!r}: must be >= 0")
        self._base, self._rho, self._EI = base, values["rho_scale"], values["EI_scale"]
        for name in ("rho_scale", "EI_scale"):
            if not (math.isfinite(values[name]) and values[name] > 0):
                raise ValueError(f"plant {name} = {values[name]!r}: must be > 0")

        # a segmented plant beam is a Beam: its segments and attachments are what the plants mesh on
        self._beam = _segmented(base, values) if base.is_segmented else None
        self.segments = self._beam.segments if self._beam else ()
        self.masses = self._beam.masses if self._beam else ()

    def rho_at(self, xs):
        if self._beam is not None:
            return self._beam.rho_at(xs)
        return self._rho * np.asarray(self._base.rho_at(xs), dtype=float)

    def EI_at(self, xs):
        if self._beam is not None:
            return self._beam.EI_at(xs)
        return self._EI * np.asarray(self._base.EI_at(xs), dtype=float)


def case_transfer(study: Study, case: dict) -> Transfer:
    table = dict(study.transfer_table)
    for name in ("T", "s", "start", "end"):
        column = f"transfer.{name}"
        if column in case:
            p = next(p for p in study.parameters if p.column == column)
            base = Transfer.from_mapping(dict(study.transfer_table))
            base_value = getattr(base, name) if name in ("T", "s") else None
            table[name] = base_value * (1.0 + case[column]) if (p.relative and base_value is not None) \
                else case[column]
    return Transfer.from_mapping(table)


def series_N(study: Study) -> int:
    N = study.transfer_table.get("N", "auto")
    return AUTO_N_MAX if N == "auto" else max(int(N), 1)


# -- peaks and limits ------------------------------------------------------------------------------
PEAK_QUANTITIES = {"peak_f": "f", "peak_f_dot": "f'", "peak_f_ddot": "f''", "peak_f_dddot": "f'''",
                   "peak_clamp_moment": "clamp_moment", "peak_clamp_shear": "clamp_shear",
                   "peak_tip_deflection": "tip_deflection"}


def grid_peaks(plan: MotionPlan, points: int = PEAK_GRID) -> dict[str, float]:
    """Peaks of |f|, |f'|, |f''|, |f'''|, the clamp moment EI(L) w_xx(L, t), the clamp shear and the tip
    deflection |w(0, t) - f(t)| of the plan: the series of fmu_planner.limits evaluated on ``points``
    times in [0, T] plus the Gevrey step's transition points, from one evaluation of the flat output
    (sampled, not refined: fmu_planner.limits.check refines the limited ones)."""
    from flatbeam.fmu_planner.limits import quantities

    T = plan.T
    clamp = getattr(plan.coefficients.gf, "clamp_error", None) is None
    names = [n for n in PEAK_QUANTITIES.values() if clamp or n not in ("clamp_moment", "clamp_shear")]
    qs = quantities(plan, tuple(names))
    tau = np.union1d(np.linspace(0.0, 1.0, points), GevreyStep(1.0, plan.transfer.s).transition_points())
    top = max(2 * (len(b) - 1) + d for q in qs.values() for b, d in q.terms)
    P = plan.flat_output(tau * T, top)
    values = {name: sum((b[:, None] * P[d::2][: len(b)]).sum(axis=0) / T**d for b, d in q.terms)
              for name, q in qs.items()}
    peaks = {column: float(np.max(np.abs(values[name]))) if name in values else NAN
             for column, name in PEAK_QUANTITIES.items()}
    peaks["f_min"], peaks["f_max"] = float(values["f"].min()), float(values["f"].max())
    return peaks


def feasibility(limits, plan: MotionPlan) -> tuple[bool | None, str, dict]:
    """(all limits hold, the violated ones, relative margins) from fmu_planner.limits.check, which
    refines the peak of every limited quantity on the continuous interval; (None, "", {}) without limits."""
    if not limits:
        return None, "", {}
    from flatbeam.fmu_planner.limits import check

    report = check(plan, limits)
    return report.ok, " ".join(report.violated), {f"margin.{k}": v for k, v in report.relative_margin().items()}


# -- worker-local caches ---------------------------------------------------------------------------
class _LRU(OrderedDict):
    def __init__(self, size: int, close=None):
        super().__init__()
        self.size = size
        self.close = close  # how an evicted value is closed (default its own close(), if any)

    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key]
        value = self[key] = make()
        while len(self) > self.size:
            _, old = self.popitem(last=False)
            if self.close is not None:
                self.close(old)
            elif hasattr(old, "close"):
                old.close()
        return value


_PLAN_BEAMS = _LRU(16)
_MODELS = _LRU(8)


def _model(kind: str, n: int, plant_beam: PlantBeam, key: str):
    from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam

    cls = FiniteDifferenceBeam if kind in ("fd", "fmu") else HermiteBeam
    return _MODELS.get_or((kind, n, key), lambda: cls(plant_beam, n))


# -- the FMU plant ---------------------------------------------------------------------------------
_FMU_DIR: list = []
def _close_quietly(pair: Coupling) -> None:
    try:
        pair.close()
    except Exception:  # noqa: BLE001 - an instance in error state may refuse to terminate
        pass


_FMU_PAIRS = _LRU(4, close=_close_quietly)  # the worker's kept masters, by (planner, plant) file
#: what the FMU plant case connects (as integration.system.CONNECTIONS) and records (the residual's signals)
FMU_CONNECTIONS = {"f": "f", "f_dot": "f_dot", "f_ddot": "f_ddot"}
FMU_RECORD = {"planner": ["f"], "plant": ["tip", "energy"]}


def _fmu_file(key: str, data: bytes) -> Path:
    if not _FMU_DIR:
        _FMU_DIR.append(Path(tempfile.mkdtemp(prefix=f"flatbeam-sweep-{os.getpid()}-")))
    path = _FMU_DIR[0] / f"{key}.fmu"
    if not path.exists():
        path.write_bytes(data)
    return path


def run_fmus(pair: Coupling, plan: MotionPlan, plant_beam: PlantBeam, model, after: float, step: float):
    """planner FMU -> plant FMU from 0 to T + after on the worker's kept instances (integration.cosim's
    master, reset between cases)."""
    from flatbeam.plant.fmu import start_parameters

    t_end = plan.T + after
    n = round(t_end / step)
    step = t_end / n
    tr = plan.transfer
    planner_params = {"T": tr.T, "s": tr.s, "t_start": 0.0}
    if isinstance(tr.p0, Constant):
        planner_params["p_start"] = tr.p0.value
    if isinstance(tr.pT, Constant):
        planner_params["p_end"] = tr.pT.value
    x = model.x
    z0 = plan.start_state(x)
    slope = float(plan.profile([0.0], [0.0], x_derivative=1)[0, 0])
    plant_params = start_parameters(model, z0["w"], z0["w_t"], slope, float(z0["tip_slope_velocity"]))
    plant_params.update({"L": plant_beam.L, "m": plant_beam.m, "J": plant_beam.J, "dt": step})
    model.rotary_attachments_off_steps("the sweep's plant FMU")  # one EI per node, as the FMU
    rho, EI = model.node_rho, model.node_EI  # the plant FMU's own nodal form (a step's sides' means)
    for i in range(x.size):
        plant_params[f"rho[{i + 1}]"] = float(rho[i])
        plant_params[f"EI[{i + 1}]"] = float(EI[i])
    for k, (_, m_a, J_a) in enumerate(model.attachments, start=1):  # the case's attachments (plant.m1, J1, ...)
        plant_params[f"attachment_m[{k}]"] = m_a
        plant_params[f"attachment_J[{k}]"] = J_a
    r = pair.run(t_end, step, connections=FMU_CONNECTIONS, record=FMU_RECORD, planner_parameters=planner_params,
                 plant_parameters=plant_params)
    tip, energy = r["plant.tip"], r["plant.energy"]
    if not (np.all(np.isfinite(tip)) and np.all(np.isfinite(energy))):
        raise ArithmeticError("the plant FMU returned a non-finite output")
    return metrics(plan, r.t, tip, energy, r["planner.f"])


# -- one case --------------------------------------------------------------------------------------
class SharedFailure(Exception):
    """The shared context of this case could not be built (its message names the original error)."""


def _status(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, SharedFailure):
        return f"failed: {text}"[:300]
    return f"failed: {type(exc).__name__}: {text}"[:300]


def run_case(context: Context, index: int, case: dict, keys: dict[str, str]) -> list[dict]:
    """The rows of one case, one per plant kind in ``keys`` (kind -> row key). Never raises:
    a case that cannot be planned or simulated is a row with status ``failed: reason``."""
    study = context.study
    spec = study.plant
    base = {"case": index, "code_version": context.code_version, **{k: v for k, v in case.items()}}
    for p in study.parameters:  # the absolute value of a relative parameter next to its fraction
        if p.relative:
            base[p.column + ".rel"] = case[p.column]
    empty = {c: NAN for c in FLOAT_COLUMNS}
    empty.update({"N": -1, "feasible": None, "violated": ""})
    start, cpu = time.perf_counter(), time.process_time()
    try:
        plan_values = plan_beam_values(study, case)
        bkey = beam_key(study, plan_values)
        series = context.series.get(bkey)
        if isinstance(series, str) or series is None:
            raise SharedFailure(series or f"no coefficients for the beam {bkey}")
        beam = _PLAN_BEAMS.get_or(bkey, lambda: make_beam(study, plan_values))
        transfer = case_transfer(study, case)
        plan = make_plan(beam, transfer, gf=series)
        peaks = grid_peaks(plan)
        feasible, violated, margins = feasibility(study.limits, plan)
        plant_values = beam_values(study, case, "plant", plan_values)
        for p in study.parameters:  # the value used, next to the swept fraction of a relative parameter
            if p.group != "transfer":
                base[p.column] = (plan_values if p.group == "beam" else plant_values)[p.name]
            elif p.name in ("T", "s"):
                base[p.column] = getattr(transfer, p.name)
        plant_beam = PlantBeam(base_beam_of(study), plant_values)  # the scales are the base's (not the plan's again)
        common = {"N": plan.N, "feasible": feasible, "violated": violated, **peaks, **margins}
    except Exception as exc:  # noqa: BLE001 - a case that fails is a row
        plan_time = time.perf_counter() - start
        return [{**base, **empty, "key": key, "plant": kind, "status": _status(exc), "plan_time": plan_time,
                 "plant_time": 0.0, "wall_time": plan_time, "cpu_time": time.process_time() - cpu}
                for kind, key in keys.items()]
    plan_time, plan_cpu = time.perf_counter() - start, time.process_time() - cpu
    rows = []
    for kind, key in keys.items():
        t0, c0 = time.perf_counter(), time.process_time()
        row = {**base, **empty, **common, "key": key, "plant": kind, "plan_time": plan_time}
        try:
            pkey = beam_key(study, plant_values)
            model = _model(kind, spec.n, plant_beam, pkey)
            if kind == "fmu":
                m = run_fmu_case(context, bkey, plan, plant_beam, model)
            else:
                _, m = run_python_plant(plan, model, after=spec.after, dt=spec.dt)
            if not (math.isfinite(m.residual) and math.isfinite(m.energy_ratio)):
                raise ArithmeticError(f"non-finite result: residual {m.residual}, energy ratio {m.energy_ratio}")
            row.update(residual=m.residual, energy_ratio=m.energy_ratio, status="ok")
        except Exception as exc:  # noqa: BLE001
            row["status"] = _status(exc)
        row["plant_time"] = time.perf_counter() - t0
        row["wall_time"] = plan_time + row["plant_time"]
        row["cpu_time"] = plan_cpu + time.process_time() - c0
        rows.append(row)
    return rows


def run_fmu_case(context: Context, bkey: str, plan: MotionPlan, plant_beam: PlantBeam, model):
    planner = context.planner_fmus.get((bkey, plan.N))
    if planner is None or isinstance(planner, str):
        raise SharedFailure(planner or f"no planner FMU for N = {plan.N}")
    if isinstance(context.plant_fmu, str) or context.plant_fmu is None:
        raise SharedFailure(context.plant_fmu or "no plant FMU")
    pkey = "planner-" + hashlib.sha256(repr((bkey, plan.N, context.code_version)).encode()).hexdigest()[:16]
    ppath = _fmu_file(pkey, planner)
    qpath = _fmu_file(f"plant-{context.study.plant.n}-{context.code_version}", context.plant_fmu)
    key = (str(ppath), str(qpath))
    from flatbeam.integration.cosim import Coupling  # fmpy: only where the FMU plant runs

    pair = _FMU_PAIRS.get_or(key, lambda: Coupling(ppath, qpath))
    try:
        return run_fmus(pair, plan, plant_beam, model, context.study.plant.after, context.study.plant.dt)
    except Exception:
        # an instance left in the error state is reset before the next case, or freed if it refuses
        if not pair.recover():
            _FMU_PAIRS.pop(key, None)
            _close_quietly(pair)
        raise


def run_batch(context: Context, batch: list[tuple[int, dict, dict]]) -> list[dict]:
    """All rows of a batch of (index, case values, {plant kind: row key}).

    A worker whose flatbeam sources differ from the client's (a cluster with another version
    installed) computes nothing: its rows would not be the numbers the code version promises."""
    from .engine import code_version

    tune_allocator()
    mine = code_version()
    if mine != context.code_version:
        status = f"failed: worker runs flatbeam {mine}, the client {context.code_version}: install the same version"
        return [{"case": i, **case, "key": key, "plant": kind, "code_version": mine, "status": status}
                for i, case, keys in batch for kind, key in keys.items()]
    rows = []
    for index, case, keys in batch:
        rows += run_case(context, index, case, keys)
    return rows

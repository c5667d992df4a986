"""The planner FMU: a motion plan as a self-contained C FMU, a trajectory source
for any FMI co-simulation tool.

The FMU evaluates the same series as :class:`fmu_planner.planner.MotionPlan`
in C at each communication point (C model code beside this file). What is
baked in at export: N and the c_l of the cart position, the tip and the tip
slope (they depend on the beam only, not on T or s), and the start and end
pieces of the flat output that are not rest states (exponential polynomials,
e.g. Problem 1's start). Tunable parameters (start values from the transfer):

- ``T``       duration, ``s`` Gevrey order: both in a box [T_min, T_max] x [s_min, s_max] computed at
  export (:func:`parameter_box`) in which the baked-in series of N terms converges for every pair;
  the declared min and max are the box, so they are exactly what the FMU accepts;
- ``t_start`` start time of the motion;
- ``p_start`` / ``p_end`` rest positions of a start / end that is a rest
  state; a non-rest start or end is baked in as built and has no parameter.

A change of T, s, t_start or p_end takes effect before t_start and is refused (logger message) once the scripted
move has started, so that no change makes the outputs jump; p_start is fixed. With a ladder of designs
(fmu_planner.moves, ``motion_ladder``) the FMU also has the motion block (motion.c): moves on command from
the input ``target``.
Every change is checked in C: the box, and (a safety net, it cannot fail inside the box) a series
that has clearly not converged (estimated remainder after N above 1e-3 of max|f|, sampled on a
coarse grid and at the level sets of the Gevrey exponent) or that overflows is rejected with a
logger message.

The outputs and their derivatives are read from a piecewise Chebyshev table of every signal in the
scaled time, built from the direct evaluation of the series when the plan (T, s, p_start, p_end)
changes and checked against it (planner.c): a step costs a table look-up instead of the series.

Outputs ``f``, ``f_dot``, ``f_ddot``, ``tip``, ``tip_slope``: before t_start
they hold their start values, after t_start + T their end values (the Python
planner's clamp). Output derivatives up to order 3 are the derivatives of
these outputs (zero where they are held).
"""
from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import mpmath
import numpy as np

from flatbeam.common import settings
from flatbeam.common.about import fmu_identity
from flatbeam.common.errors import InputError
from flatbeam.fmukit import BuildCache, DefaultExperiment, ModelTable, build_fmu
from flatbeam.fmukit.docs import Documentation
from flatbeam.fmukit.platforms import PLATFORM_NAMES
from flatbeam.symbolic.beam import Beam

from ..flat_output import Constant, ExponentialPolynomial, PlanError
from ..gevrey import GevreyStep
from ..limits import check
from ..moves import kinematic, parse_moves
from ..planner import MotionPlan, Transfer, make_plan
from ..remembered import recall, remember

MODEL_IDENTIFIER = "flatbeam_planner"
C_DIR = Path(__file__).parent
MODEL_FILES = ("planner.c", "gevrey.c", "gevrey.h", "motion.c", "motion.h")
PLAN_HEADER = "plan_data.h"
MOTION_HEADER = "motion_data.h"
OUTPUTS = ("f", "f_dot", "f_ddot", "tip", "tip_slope")
OUTPUT_DERIVATIVE_ORDER = 3
S_MIN, S_MAX = 1.03, 2.0
#: The widest range of s the box may take (the Gevrey step's own range is [1.03, 2); near 2 the
#: series stops converging for any T).
S_BOX_LIMITS = (1.03, 1.99)
T_RANGE = (1e-3, 1e6)  # s: what export accepts as the plan's T; the box's T_max is T_RANGE[1]
#: The series must converge for every s of the box at T_min / T_MARGIN: the C check and this one
#: sample slightly different points, so the box keeps away from where either would refuse.
T_MARGIN = 1.25
CONVERGENCE_TOL = 1e-3  # as planner.c: the estimated remainder after N, relative to max|f|
N_CHECK_POINTS = 121  # as planner.c: the uniform part of the check's points
#: The table of the outputs (planner.c): Chebyshev coefficients per piece and signal, and the most
#: pieces an instance holds (Problem 2 needs ~26; the box's corners more).
TABLE_ORDER = 16
TABLE_PIECES = 160
T_START_RANGE = (-1e9, 1e9)  # s
POSITION_RANGE = (-1e6, 1e6)  # m
#: Quadrature panel ends kept per instance; gevrey.py needs at most 197 on [1.03, 2).
GEVREY_MAX_ENDS = 256


def _rest(source) -> bool:
    if isinstance(source, Constant):
        return True
    if isinstance(source, ExponentialPolynomial):
        return False
    raise PlanError(f"flat output piece {source!r}: only numbers (rest states) and exponential polynomials "
                    "can be baked into the planner FMU")


@dataclass(frozen=True)
class ParameterBox:
    """The declared [min, max] of T and s: the series converges for every (T, s) in the box."""

    T_min: float
    T_max: float
    s_min: float
    s_max: float


def remainder(plan: MotionPlan, T: float, s: float) -> float:
    """The C check's estimate (planner.c, converged()) for the plan's series at (T, s): the geometric
    tail after term N from the ratio of the last two term sizes max|c_l p^(2l)|, relative to max|f|, on
    the same points (a uniform grid and the Gevrey step's panel ends, mirrored); inf if the terms do not
    decrease or overflow."""
    tr, N = plan.transfer, plan.N
    probe = MotionPlan(plan.beam, Transfer(T=T, s=s, N=N, start=tr.start, end=tr.end), plan.coefficients, N,
                       math.nan, np.zeros(0))
    tau = np.concatenate((np.linspace(0.0, 1.0, N_CHECK_POINTS), GevreyStep(1.0, s).transition_points()))
    with np.errstate(over="ignore", invalid="ignore"):
        P = probe.flat_output(tau * T, 2 * N)
        terms = probe._c["input"][:, None] * P[0::2][: N + 1]
        sizes, f_max = np.abs(terms).max(axis=1), float(np.abs(terms.sum(axis=0)).max())
    if not (np.all(np.isfinite(sizes)) and math.isfinite(f_max)):
        return math.inf
    if N == 0:
        return 0.0
    ratio = sizes[N] / sizes[N - 1] if sizes[N - 1] > 0 else 0.0
    tail = sizes[N] * ratio / (1.0 - ratio) if ratio < 1.0 else math.inf
    return tail / f_max if f_max > 0 else (0.0 if tail == 0 else math.inf)


def _converges(plan: MotionPlan, T: float, s: float) -> bool:
    return remainder(plan, T, s) <= CONVERGENCE_TOL


#: the boxes of the last few plans in this process (the same plan is often exported for FMI 2 and 3)
_BOXES: OrderedDict[tuple, ParameterBox] = OrderedDict()
BOXES_KEPT = 16


def parameter_box(plan: MotionPlan) -> ParameterBox:
    """The box [T_min, T_max] x [s_min, s_max] of the planner FMU's T and s, from the plan's coefficients.

    T_max = 1e6 s. T_min = the shortest T (bisection, rounded up to 3 digits) at which the series converges
    at T / T_MARGIN for s = 1.99, the top of S_BOX_LIMITS (or the plan's T if that is shorter), so that
    the box does not depend on the plan's T (a sweep sets T and s per case on one FMU). [s_min, s_max]:
    the widest interval around the plan's s within S_BOX_LIMITS in which the series converges at
    T_min / T_MARGIN (bisection to 5e-4, rounded inwards to 1e-3): s near 1 makes the step sharp, s
    near 2 its derivatives grow fast, both need a longer T.
    A longer T only helps (each term c_l p^(2l) shrinks like T^-2l relative to the first), so the box's
    worst pairs are at T_min; the tests check a grid of the box and its corners with the C check.
    Remembered in this process and across runs (fmu_planner.remembered: keyed on the coefficients, the
    transfer and the planner's code)."""
    tr = plan.transfer
    T0, s0 = float(tr.T), float(tr.s)
    key = (plan.N, *(float(getattr(plan.coefficients, name)[l]) for name in ("input", "tip", "tip_slope")
                     for l in range(plan.N + 1)), repr(tr.p0), repr(tr.pT), T0, s0)
    if key not in _BOXES:
        parts = [float(v).hex() if isinstance(v, float) else repr(v) for v in key]
        data = recall("planner-box-1", parts)
        try:
            box = ParameterBox(*(float.fromhex(data[k]) for k in ("T_min", "T_max", "s_min", "s_max")))
        except (TypeError, KeyError, ValueError):  # none remembered, or a damaged entry: compute it
            box = _box(plan, T0, s0)
            remember("planner-box-1", parts, {k: float(getattr(box, k)).hex() for k in ("T_min", "T_max", "s_min",
                                                                                       "s_max")})
        _BOXES[key] = box
        while len(_BOXES) > BOXES_KEPT:  # bounded: a sweep exports many plans in one process
            _BOXES.popitem(last=False)
    _BOXES.move_to_end(key)
    return _BOXES[key]


def _box(plan: MotionPlan, T0: float, s0: float) -> ParameterBox:
    if not _converges(plan, T0 / T_MARGIN, s0):
        raise PlanError(f"transfer.T = {T0!r}, transfer.s = {s0!r}: the planner FMU needs a T at which the series "
                        f"of N = {plan.N} terms converges with a margin (also at T / {T_MARGIN}): choose a longer T")
    s_top = S_BOX_LIMITS[1]
    if _converges(plan, T0 / T_MARGIN, s_top):  # the shortest T at s_top, by bisection in log T
        bad, good = T0 * 1e-6, T0
        if _converges(plan, bad / T_MARGIN, s_top):
            good = bad
        while good / bad > 1.01:
            mid = math.sqrt(bad * good)
            bad, good = (bad, mid) if _converges(plan, mid / T_MARGIN, s_top) else (mid, good)
        T_min = good
    else:  # the plan's own T is shorter than what s_top needs: the box starts there
        T_min = T0
    digits = 2 - math.floor(math.log10(T_min))  # 3 significant digits, rounded up: still converges
    T_min = min(math.ceil(T_min * 10.0**digits) / 10.0**digits, T0)
    T_check = T_min / T_MARGIN

    def widest(limit: float, direction: int) -> float:
        if _converges(plan, T_check, limit):
            return limit
        good, bad = s0, limit
        while abs(bad - good) > 5e-4:
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if _converges(plan, T_check, mid) else (good, mid)
        rounded = (math.ceil(good * 1000.0) if direction < 0 else math.floor(good * 1000.0)) / 1000.0
        return min(rounded, s0) if direction < 0 else max(rounded, s0)

    return ParameterBox(T_min=T_min, T_max=T_RANGE[1], s_min=widest(S_BOX_LIMITS[0], -1),
                        s_max=widest(S_BOX_LIMITS[1], 1))


def planner_table(plan: MotionPlan, fmi_version: int = 2, box: ParameterBox | None = None, ladder=None,
                  schedule=()) -> ModelTable:
    """The variables of the planner FMU for ``plan``: Co-Simulation, plus Model Exchange for FMI 2; with a
    ladder (fmu_planner.moves.Ladder) the motion block's input ``target`` and outputs ``moving``, ``move``,
    ``refused``."""
    tr = plan.transfer
    start_rest, end_rest = _rest(tr.p0), _rest(tr.pT)
    t = ModelTable(MODEL_IDENTIFIER, **fmu_identity(),
                   description="Flatness-based motion plan of a moving beam with tip mass: cart "
                               "trajectory f(t) and planned tip motion" + motion_summary(ladder)
                               + schedule_summary(schedule),
                   model_exchange=fmi_version == 2, max_output_derivative_order=OUTPUT_DERIVATIVE_ORDER,
                   # Model Exchange: a target starts its move at an event (a step event after a target set
                   # between integrator steps), and each move's start and end is a time event
                   input_events=ladder is not None, time_events=ladder is not None,
                   default_experiment=DefaultExperiment(stop_time=1.25 * tr.T, step_size=tr.T / 600))
    box = box or parameter_box(plan)
    t.parameter("T", tr.T, tunable=True, min=box.T_min, max=box.T_max, unit="s",
                description=f"Duration of the scripted move. {NO_JUMP} Bounds: the series of N = {plan.N} "
                            f"terms converges for every T >= min and every s in [{box.s_min}, {box.s_max}] "
                            f"(checked at export with a margin of {T_MARGIN}: min is the shortest such T for "
                            f"s = {S_BOX_LIMITS[1]}); a shorter T is refused")
    t.parameter("t_start", 0.0, tunable=True, min=T_START_RANGE[0], max=T_START_RANGE[1], unit="s",
                description=f"Start time of the scripted move. {NO_JUMP} A t_start before the current time is "
                            "refused too")
    if start_rest:  # fixed: a new start position would move the outputs at once
        t.parameter("p_start", tr.p0.value, min=POSITION_RANGE[0], max=POSITION_RANGE[1], unit="m",
                    display_unit="mm", description="Cart position of the rest state at the start (fixed: a change "
                                                   "after initialization would make the outputs jump)")
    if end_rest:
        t.parameter("p_end", tr.pT.value, tunable=True, min=POSITION_RANGE[0], max=POSITION_RANGE[1], unit="m",
                    display_unit="mm", description=f"Cart position of the rest state at the end. {NO_JUMP}")
    t.parameter("s", tr.s, tunable=True, min=box.s_min, max=box.s_max,
                description=f"Gevrey order of the step of the scripted move. {NO_JUMP} Bounds: the widest range "
                            f"around s_start within [{S_BOX_LIMITS[0]}, {S_BOX_LIMITS[1]}] in which the series of "
                            f"N = {plan.N} terms converges for every T in [{box.T_min}, {box.T_max}] s (smaller s: "
                            "a sharper step, larger s: faster-growing derivatives; both need a longer T)")
    t.calculated_parameter("N", type="Integer", description="Index of the last series term c_N p^(2N) (baked in)")
    t.output("f", unit="m", display_unit="mm", description="Cart position")
    t.output("f_dot", unit="m/s", display_unit="mm/s", description="Cart velocity")
    t.output("f_ddot", unit="m/s2", description="Cart acceleration")
    t.output("tip", unit="m", display_unit="mm", description="Planned tip position w(0, t)")
    t.output("tip_slope", unit="rad", display_unit="deg",
             description="Planned tip slope w_x(0, t) (small-angle: the slope in rad)")
    if _shaped(plan):  # T and s only tune the Gevrey step, which this FMU's scripted move does not use
        for name in ("T", "s"):
            v = next(x for x in t.variables if x.name == name)
            t.variables[t.variables.index(v)] = dataclasses.replace(
                v, description=f"Not used: the scripted move is the baked-in {plan.describe()} (T = {plan.T!r} s). "
                               + v.description)
    if ladder is not None:
        _motion_variables(t, ladder, tr.pT.value)
        t.annotation = motion_annotation(ladder, schedule)
    _motion_internals(t)
    # the outputs are functions of time and the parameters: no input, no state (FMI 2's time is implicit,
    # so there the attribute is left out, which says "every known", i.e. time; FMI 3 lists time)
    parameters = [v.name for v in t.variables if v.causality == "parameter"]
    inputs = ["target"] if ladder is not None else []
    t.depends("N", [], initial=True)
    for name in OUTPUTS + (MOTION_OUTPUTS if ladder is not None else ()):
        t.depends(name, ["time", *inputs])
        t.depends(name, ["time", *inputs, *parameters], initial=True)
    # the Gevrey tables, the scaled coefficients and the table of the signals: keyed on s, T, p_start, p_end
    # (refresh() in planner.c), so a reset keeps them
    def cache(name, **kw):
        t.internal(name, cache=True, **kw)

    cache("step_s", description="s the Gevrey tables were built for (0: none)")
    cache("step_n", ctype="int", description="Number of quadrature panel ends")
    cache("step_ends", shape=GEVREY_MAX_ENDS, description="Quadrature panel ends on [0, 1/2]")
    cache("step_sums", shape=GEVREY_MAX_ENDS, description="Integral of g from 0 to each panel end")
    cache("coef_T", description="T the scaled coefficients are for (0: none)")
    for name in ("c_input", "c_tip", "c_slope"):
        cache(name, shape=plan.N + 1, description="c_l T^-2l of the series")
    signals = (3 + OUTPUT_DERIVATIVE_ORDER) + 2 * (1 + OUTPUT_DERIVATIVE_ORDER)
    for name, what in (("tab_T", "T"), ("tab_s", "s"), ("tab_p_start", "p_start"), ("tab_p_end", "p_end")):
        cache(name, description=f"{what} the table of the signals was built for")
    cache("tab_converged", ctype="int", description="1: the series converges for the table's T, s, p_start, p_end")
    cache("tab_tol", description="Tolerance the table was built to, relative to each signal's largest value")
    cache("tab_n", ctype="int", description="Pieces of the table (0: none yet, -1: direct evaluation)")
    cache("tab_edges", shape=TABLE_PIECES + 1, description="Left edges of the table's pieces in tau, then 1")
    cache("tab_coef", shape=TABLE_PIECES * TABLE_ORDER * signals,
          description="Chebyshev coefficients [piece][order][signal]")
    cache("tab_hold0", shape=signals, description="The signals at tau = 0 (held before the motion)")
    cache("tab_hold1", shape=signals, description="The signals at tau = 1 (held after the motion)")
    t.internal("f_ders", shape=3 + OUTPUT_DERIVATIVE_ORDER, description="f^(k) at the current time")
    t.internal("tip_ders", shape=1 + OUTPUT_DERIVATIVE_ORDER, description="Tip derivatives")
    t.internal("slope_ders", shape=1 + OUTPUT_DERIVATIVE_ORDER, description="Tip slope derivatives")
    return t


NO_JUMP = ("A change is refused (fmi2Error, fmi3Discard, logger message) once the scripted move has started "
           "(t >= t_start) and while the motion block drives the outputs, so that no change makes the outputs jump; "
           "before t_start it takes effect.")
MOTION_OUTPUTS = ("moving", "move", "refused")


def _shaped(plan) -> bool:
    from ..shaped import ShapedPlan

    return isinstance(plan, ShapedPlan)


def _motion_variables(t: ModelTable, ladder, rest: float) -> None:
    lo, hi = ladder.stroke
    t.input("target", rest, unit="m", display_unit="mm",
            description=f"Commanded position: a new value starts a rest-to-rest move from the current position at "
                        f"the next communication point (Co-Simulation) or evaluation (Model Exchange) once the axis "
                        f"is at rest (the scripted move included); a value that changes during a move is "
                        f"remembered, the latest wins. A value outside the stroke [{lo!r}, {hi!r}] m, or whose move "
                        f"would leave it, is refused for that move (counted in refused) and the axis stays")
    t.output("moving", type="Boolean", description="A move (the scripted one or one on command) is in progress")
    t.output("move", type="Integer", description="Index of the move in progress, else of the last one (1: the "
                                                 "scripted move if it goes anywhere)")
    t.output("refused", type="Integer", description="Targets refused so far (outside the stroke)")
    _checked_against(t, ladder)


def motion_summary(ladder) -> str:
    """The model description's account of the motion block: what every move was checked against."""
    if ladder is None:
        return ""
    lims = ", ".join(f"{n} {getattr(ladder.limits, n):g}" for n in limit_names(ladder))
    ok = all(d.report.ok for d in ladder.designs)
    count = {f: sum(d.family == f for d in ladder.designs) for f in ("shaped", "gevrey")}
    families = ", ".join(f"{n} {f}" for f, n in count.items() if n)
    return (f"; moves on command (input target) within the stroke [{ladder.stroke[0]:g}, {ladder.stroke[1]:g}] m, "
            f"each made with one of {len(ladder.designs)} designs for distances up to "
            f"{max(d.distance for d in ladder.designs):g} m "
            f"checked against the limits {lims}"
            f"{'' if ladder.robust is None else f', robust to {ladder.robust!r}'}: {'OK' if ok else 'VIOLATED'} "
            f"({families}; margins: the parameters margin.*, peak.* and limit.*, the flatbeam annotation, "
            "documentation/index.html)")


def schedule_summary(schedule) -> str:
    """The model description's account of a baked-in schedule ([[moves]])."""
    if not schedule:
        return ""
    entries = ", ".join(f"{e.to:g} m" + (f" at {e.at:g} s" if e.at is not None else " at rest") for e in schedule)
    return f"; a schedule of {len(schedule)} moves baked in ([[moves]], the rules of target): {entries}"


def limit_names(ladder) -> list[str]:
    """The limits every design was checked against (all but the stroke, which is checked per move)."""
    return [name for name, _ in ladder.limits.items() if name != "position"]


def _checked_against(t: ModelTable, ladder) -> None:
    """Read-only values (calculated parameters) of what the motion block was checked against."""
    k = len(ladder.designs)
    t.calculated_parameter("motion.stroke_min", unit="m", description="Stroke: the smallest target accepted")
    t.calculated_parameter("motion.stroke_max", unit="m", description="Stroke: the largest target accepted")
    t.calculated_parameter("motion.verdict", type="Integer",
                           description="1: every design holds every limit at its distance (checked at export with "
                                       "the continuous peaks of fmu_planner.limits)")
    t.calculated_parameter("motion.distance", size=k, unit="m", description="Distance of each design of the ladder")
    t.calculated_parameter("motion.duration", size=k, unit="s", description="Duration of each design")
    t.calculated_parameter("motion.family", type="Integer", size=k,
                           description="The flat output of each design: 1 a shaped superposition of Gevrey steps "
                                       "(fmu_planner.shaped), 0 the plain Gevrey step")
    for name in limit_names(ladder):
        t.calculated_parameter(f"limit.{name}", description=f"The {name} limit of every move")
        t.calculated_parameter(f"peak.{name}", size=k,
                               description=f"The continuous peak of |{name}| of each design at its distance "
                                           f"(a shorter move scales it by distance / design distance)")
        t.calculated_parameter(f"margin.{name}", size=k,
                               description=f"(limit - peak) / limit of {name} for each design at its distance "
                                           "(>= 0: the limit holds)")
    if ladder.robust is not None:
        for name, value in _robust_values(ladder.robust):
            t.calculated_parameter(f"robust.{name}", type="Integer" if isinstance(value, int) else "Real",
                                   description=ROBUST_DESCRIPTIONS.get(name, f"Relative half-range of {name} the "
                                                                             "designs are robust to ([robust])"))


ROBUST_DESCRIPTIONS = {"tolerance": "Largest residual (m) allowed over the joint box of [robust] (tolerance design)",
                       "points": "Zeros design: 1 nominal, 2 the ranges' ends, 3 both ([robust] points)",
                       "modes": "Zeros design: the lowest modes given zeros ([robust] modes)"}


def _robust_values(robust) -> list[tuple[str, float | int]]:
    """The [robust] specification as (name, value): the relative half-ranges, then the design's settings."""
    out = [(name, float(v)) for name, v in sorted(robust.ranges.items())]
    if robust.tolerance is not None:
        return out + [("tolerance", float(robust.tolerance))]
    return out + [("points", int(robust.points)), ("modes", int(robust.modes))]


def margin(row) -> float:
    """(limit - peak) / limit of a feasibility row (fmu_planner.limits)."""
    return (float(row.limit) - float(row.peak)) / float(row.limit)


def motion_annotation(ladder, schedule=()) -> tuple:
    """ModelTable.annotation of the motion block: the limits, the robustness, and per design its family, T,
    verdict, peak and margin of every limit; the schedule."""
    ok = all(d.report.ok for d in ladder.designs)
    elements = [("Limit", {"name": name, "value": repr(float(getattr(ladder.limits, name)))}, ())
                for name in limit_names(ladder)]
    if ladder.robust is not None:
        elements.append(("Robustness", {name: repr(v) for name, v in _robust_values(ladder.robust)}, ()))
    for k, des in enumerate(ladder.designs):
        rows = {r.name: r for r in des.report.rows}
        attrs = {"index": k + 1, "distance": repr(des.distance), "duration": repr(des.T), "family": des.family,
                 "verdict": "OK" if des.report.ok else "VIOLATED"}
        for name in limit_names(ladder):
            attrs[f"{name}Peak"] = repr(float(rows[name].peak))
            attrs[f"{name}Margin"] = repr(margin(rows[name]))
        elements.append(("Design", attrs, ()))
    elements += [("ScheduledMove", {"to": repr(e.to), **({"at": repr(e.at)} if e.at is not None else {})}, ())
                 for e in schedule]
    block = {"strokeMin": repr(ladder.stroke[0]), "strokeMax": repr(ladder.stroke[1]),
             "designs": len(ladder.designs), "verdict": "OK" if ok else "VIOLATED"}
    return ("flatbeam", ("MotionBlock", block, tuple(elements)))


def _motion_internals(t: ModelTable) -> None:
    """The block's state (part of an FMU state, never a cache) and the parameters the outputs are made with."""
    for name, what in (("run_on", "1 after initialization: the no-jump rule applies"),
                       ("mv_engaged", "1: the motion block drives the outputs (the scripted move is over)"),
                       ("mv_moving", "1: a move on command is in progress"), ("mv_rung", "its design"),
                       ("mv_has_pending", "1: a target waits for the end of the move"),
                       ("mv_scheduled", "1: the scripted move (a baked-in design) waits for t_start"),
                       ("mv_count", "moves on command started"),
                       ("mv_next_entry", "the schedule's ([[moves]]) next entry")):
        t.internal(name, ctype="int", description=what)
    t.internal("mv_refused_why", ctype="int", description="Why the last target was refused, until a step reports it")
    for name, what in (("run_T", "T"), ("run_s", "s"), ("run_t_start", "t_start"), ("run_p_end", "p_end")):
        t.internal(name, description=f"{what} the outputs are made with")
    for name, what in (("mv_t0", "start time of the move"), ("mv_from", "its start position"),
                       ("mv_dist", "its distance"), ("mv_pos", "the rest position"),
                       ("mv_last", "the last target read"), ("mv_pending", "the remembered target"),
                       ("mv_refused_target", "the last refused target"), ("mv_refused_at", "where the axis stayed")):
        t.internal(name, description=what)


def ladder_rows(ladder) -> list[tuple[str, str]]:
    """What the motion block was checked against: the limits, the robustness, and per rung the design and the
    margin of every limit (peak / limit of the design at its distance; a shorter move scales every peak down)."""
    rows = [("motion block: limits", repr(ladder.limits.as_mapping())),
            ("motion block: robustness", repr(ladder.robust) if ladder.robust is not None else "none"),
            ("motion block: stroke", f"[{ladder.stroke[0]!r}, {ladder.stroke[1]!r}] m")]
    for k, des in enumerate(ladder.designs):
        margins = ", ".join(f"{r.name} {r.peak:.6g} of {r.limit:.6g} (margin {margin(r):.2%})"
                            for r in des.report.rows if not isinstance(r.limit, tuple))
        rows.append((f"rung {k + 1}: D <= {des.distance:.6g} m",
                     f"{des.family}, T = {des.T:.6g} s, {'OK' if des.report.ok else 'VIOLATED'}: {margins}"))
    return rows


def _doubles(values) -> str:
    return ", ".join(repr(float(v)) for v in np.ravel(values))


def motion_header(ladder, end_rest: bool, scripted: int = -1, schedule=()) -> str:
    """motion_data.h: the ladder's designs as checked Chebyshev tables of U = signal / D (motion.c); scripted:
    the rung that makes the scripted move (-1: the Gevrey plan of T and s); schedule: the baked-in [[moves]]
    (fmu_planner.moves.Scheduled)."""
    lines = [f"/* {MOTION_HEADER}: the motion block's designs, generated by fmu_planner.fmu. Do not edit. */",
             "#ifndef MOTION_DATA_H", "#define MOTION_DATA_H", f"#define MOTION_END_REST {int(end_rest)}"]
    if ladder is None:
        return "\n".join(lines + ["#define MOTION_RUNGS 0", "#endif", ""])
    from ..superposition import DEGREE

    lo, hi = ladder.stroke
    lines += [f"#define MOTION_RUNGS {len(ladder.designs)}", f"#define MOTION_DEGREE {DEGREE + 1}",
              f"#define MOTION_SCRIPTED {scripted}",
              f"#define MOTION_STROKE_MIN {lo!r}", f"#define MOTION_STROKE_MAX {hi!r}",
              f"static const double MOTION_REST[MOTION_SIGNALS] = {{{_doubles(ladder.designs[0].rest)}}};"]
    rows = []
    for k, des in enumerate(ladder.designs):
        table = motion_table(des)
        n = table.starts.size
        coef = np.transpose(table.coef, (2, 1, 0)) / des.distance  # [piece][degree][signal] of U
        lines += [f"/* rung {k}: {des.family}, D = {des.distance!r} m, T = {des.T!r} s */",
                  f"static const double RUNG{k}_STARTS[{n}] = {{{_doubles(table.starts)}}};",
                  f"static const double RUNG{k}_WIDTHS[{n}] = {{{_doubles(table.widths)}}};",
                  f"static const double RUNG{k}_COEF[{coef.size}] = {{{_doubles(coef)}}};"]
        rows.append(f"    {{{des.distance!r}, {des.T!r}, {des.excursion[0]!r}, {des.excursion[1]!r}, {n}, "
                    f"RUNG{k}_STARTS, RUNG{k}_WIDTHS, RUNG{k}_COEF}},")
    lines += ["static const MotionRung MOTION_LADDER[MOTION_RUNGS] = {", *rows, "};", *_constants(ladder),
              *_schedule(schedule), "#endif", ""]
    return "\n".join(lines)


def _schedule(schedule) -> list[str]:
    """The [[moves]] as arrays: the target, whether it has a time, the time."""
    n = len(schedule)
    if not n:
        return ["#define MOTION_SCHEDULE_N 0"]
    timed = [str(int(e.at is not None)) for e in schedule]
    return [f"#define MOTION_SCHEDULE_N {n}",
            f"static const double MOTION_SCHEDULE_TO[{n}] = {{{_doubles([e.to for e in schedule])}}};",
            f"static const int MOTION_SCHEDULE_TIMED[{n}] = {{{', '.join(timed)}}};",
            f"static const double MOTION_SCHEDULE_AT[{n}] = {{{_doubles([e.at or 0.0 for e in schedule])}}};"]


def _constants(ladder) -> list[str]:
    """motion_constants(m): the read-only values of _checked_against."""
    lo, hi = ladder.stroke
    body = [f"    m->motion_stroke_min = {lo!r};", f"    m->motion_stroke_max = {hi!r};",
            f"    m->motion_verdict = {int(all(d.report.ok for d in ladder.designs))};"]
    for k, des in enumerate(ladder.designs):
        body += [f"    m->motion_distance[{k}] = {des.distance!r};", f"    m->motion_duration[{k}] = {des.T!r};"]
        rows = {r.name: r for r in des.report.rows}
        body.append(f"    m->motion_family[{k}] = {int(des.family == 'shaped')};")
        for name in limit_names(ladder):
            body.append(f"    m->peak_{name}[{k}] = {float(rows[name].peak)!r};")
            body.append(f"    m->margin_{name}[{k}] = {margin(rows[name])!r};")
    for name in limit_names(ladder):
        body.append(f"    m->limit_{name} = {float(getattr(ladder.limits, name))!r};")
    if ladder.robust is not None:
        body += [f"    m->robust_{name} = {v!r};" for name, v in _robust_values(ladder.robust)]
    return ["#define MOTION_CONSTANTS 1", "static void motion_constants(ModelData *m) {", *body, "}"]


#: the tolerances a design's table is tried at, relative to each signal's largest value (the direct series of a
#: shaped plan, a sum of ~60 steps, is itself noisy at ~5e-13 in f^(5) in places)
MOTION_TABLE_RTOLS = (5e-13, 1e-12, 2e-12)


def motion_table(des):
    """The design's checked table (superposition.StepTable); refused if a piece would need the direct series
    at every tolerance tried (the FMU has no direct evaluation for designs)."""
    from ..moves import signal_terms
    from ..superposition import StepTable

    table = des.table
    for rtol in MOTION_TABLE_RTOLS if table is None else ():
        table = StepTable(des.plan, signal_terms(des.plan), rtol=rtol, pieces=16, max_splits=8)
        if not table.direct.any():
            des.table = table
            break
    else:
        if table is None or table.direct.any():
            raise PlanError(f"the design for distance = {des.distance!r} m: its table does not reach "
                            f"{MOTION_TABLE_RTOLS[-1]} of each signal everywhere")
    return table


def plan_header(plan: MotionPlan, box: ParameterBox | None = None) -> str:
    """plan_data.h: N, the c_l as exact (mantissa, exponent) pairs, the box of (T, s) and the non-rest pieces."""
    tr = plan.transfer
    box = box or parameter_box(plan)
    lines = [
        f"/* {PLAN_HEADER}: the motion plan baked into {MODEL_IDENTIFIER}, generated by",
        " * fmu_planner.fmu from the Python plan. Do not edit; export again. */",
        "#ifndef PLAN_DATA_H",
        "#define PLAN_DATA_H",
        "",
        f"/* T = {tr.T!r}, s = {tr.s!r} at export (the start values of the parameters) */",
        f"#define PLAN_N {plan.N}",
        f"#define PLAN_TABLE_ORDER {TABLE_ORDER}",
        "/* the box of (T, s) in which the series converges (export.parameter_box) */",
        f"#define PLAN_T_MIN {box.T_min!r}",
        f"#define PLAN_T_MAX {box.T_max!r}",
        f"#define PLAN_S_MIN {box.s_min!r}",
        f"#define PLAN_S_MAX {box.s_max!r}",
        "",
    ]
    for c_name, attr in (("PLAN_INPUT", "input"), ("PLAN_TIP", "tip"), ("PLAN_TIP_SLOPE", "tip_slope")):
        lines.append(f"static const PlanCoefficient {c_name}[PLAN_N + 1] = {{")
        for v in getattr(plan.coefficients, attr)[: plan.N + 1]:
            mantissa, exponent = mpmath.frexp(v)
            lines.append(f"    {{{float(mantissa)!r}, {int(exponent)}}},")
        lines += ["};", ""]
    for side, source in (("START", tr.p0), ("END", tr.pT)):
        rest = _rest(source)
        lines.append(f"#define PLAN_{side}_REST {int(rest)}")
        if not rest:
            lines.append(f"/* {source!r} */")
            lines.append(f"#define PLAN_{side}_N_TERMS {len(source.terms)}")
            lines.append(f"static const PlanTerm PLAN_{side}_TERMS[PLAN_{side}_N_TERMS] = {{")
            for a, n, lam in source.terms:
                lines.append(f"    {{{a.real!r}, {a.imag!r}, {n}, {lam.real!r}, {lam.imag!r}}},")
            lines.append("};")
        lines.append("")
    lines += ["#endif /* PLAN_DATA_H */", ""]
    return "\n".join(lines)


def planner_documentation(plan: MotionPlan, box: ParameterBox | None = None, ladder=None,
                          schedule=()) -> Documentation:
    """documentation/index.html of the planner FMU: the plan it carries and a plot from the Python planner."""
    tr = plan.transfer
    box = box or parameter_box(plan)
    summary = plan.summary()
    t = np.linspace(0.0, 1.25 * tr.T, 601)
    sig = plan.signals(t)
    carries = [("beam", repr(plan.beam)), ("T (start value)", f"{tr.T} s"), ("s (start value)", str(tr.s)),
               ("N", str(plan.N)), ("start", repr(tr.p0)), ("end", repr(tr.pT)),
               ("series truncation", f"{plan.truncation:.3g}"),
               ("max |f|, |f'|, |f''|", f"{summary['max_abs_f']:.6g} m, {summary['max_abs_f_dot']:.6g} m/s, "
                                        f"{summary['max_abs_f_ddot']:.6g} m/s2")]
    if ladder is not None:
        carries += ladder_rows(ladder)
    if schedule:
        carries.append(("schedule ([[moves]])", schedule_summary(schedule).split(": ", 1)[1]))
    return Documentation(
        summary=__doc__.split("\n\n")[0] + "\n\n" + "The cart position f(t) and its derivatives are the "
                "outputs to connect to a plant's inputs (a drive's set point); the tip outputs are what the "
                "plan promises the tip does on the nominal beam.",
        carries=carries,
        plot={"f": (t, sig.f), "f_dot": (t, sig.f_dot), "f_ddot": (t, sig.f_ddot), "tip": (t, sig.tip)},
        plot_title="Outputs at the start values (Python planner)",
        notes=f"Parameters T and s take values in the box T in [{box.T_min}, {box.T_max}] s, s in [{box.s_min}, "
              f"{box.s_max}] (their declared min and max), in which the baked-in series of N = {plan.N} terms "
              "converges for every pair; a value outside is rejected with a logger message (the FMU stays at "
              "the previous values).")


def build_planner_fmu(plan: MotionPlan, out_path: str | os.PathLike, fmi_version: int = 2, *,
                      platforms=None, ladder=None, schedule=()) -> Path:
    """Build, package and check the planner FMU of an existing plan (platforms: see fmukit.build_fmu); with a
    ladder (fmu_planner.moves.build_ladder) the motion block too, and with it a baked-in schedule of moves
    (fmu_planner.moves.parse_moves)."""
    if schedule and ladder is None:
        raise PlanError("[[moves]]: a schedule of moves needs the motion block: a [limits] table with a motion "
                        "limit (velocity, acceleration, jerk, ...) and a rest-to-rest transfer")
    with tempfile.TemporaryDirectory(prefix="planner-fmu-") as tmp:
        header, motion = Path(tmp, PLAN_HEADER), Path(tmp, MOTION_HEADER)
        box = parameter_box(plan)
        header.write_text(plan_header(plan, box))
        ladder, scripted = _with_scripted(plan, ladder)  # the same ladder in the header and the table
        motion.write_text(motion_header(ladder, _rest(plan.transfer.pT), scripted, schedule))
        return build_fmu(planner_table(plan, fmi_version, box, ladder, schedule),
                         [*(C_DIR / f for f in MODEL_FILES), header, motion],
                         out_path, fmi_version,
                         platforms=settings.platforms(PLATFORM_NAMES) if platforms is None else platforms,
                         cache=BuildCache(settings.build_cache_dir(), settings.source_trees_dir()),
                         documentation=planner_documentation(plan, box, ladder, schedule), icon="planner")


def _with_scripted(plan, ladder):
    """A plan the Gevrey machinery cannot make (a shaped or robust plan) joins the ladder as the rung of the
    scripted move; returns (ladder, its index or -1)."""
    from ..moves import Design, Ladder, finish_design
    from ..shaped import ShapedPlan

    if not isinstance(plan, ShapedPlan):
        return ladder, -1
    if ladder is None:
        raise PlanError("a shaped plan needs the motion block: give the limits it was made for")
    D = plan.p_end - plan.p_start
    step = ShapedPlan(plan.beam, plan.s, plan.w, plan.shifts, plan.weights, 0.0, abs(D), plan.step_plan)
    des = finish_design(Design(abs(D), step, "shaped", check(step, kinematic(ladder.limits))))
    designs = [*ladder.designs, des]
    return Ladder(designs, ladder.stroke, ladder.limits, ladder.robust), len(designs) - 1


def motion_ladder(beam: Beam, transfer: Transfer, limits=None, robust=None):
    """The ladder of the motion block, or None: it needs a limit on the motion (velocity, acceleration,
    jerk, ...) and a rest-to-rest transfer. The stroke: [limits] position, else the transfer's span."""
    from ..moves import build_ladder, kinematic

    if not limits or not kinematic(limits) or not (_rest(transfer.p0) and _rest(transfer.pT)):
        return None
    a, b = transfer.p0.value, transfer.pT.value
    stroke = limits.position or (min(a, b), max(a, b))
    key = (repr(beam), repr(limits), stroke, repr(robust))
    if key not in _LADDERS:
        _LADDERS[key] = build_ladder(beam, limits, stroke, robust)
    return _LADDERS[key]


_LADDERS: dict[tuple, object] = {}


def export_planner_fmu(out_path: str | os.PathLike, beam: Beam, transfer: Transfer, fmi_version: int = 2, *,
                       platforms=None, limits=None, robust=None, moves=()) -> Path:
    """Plan the transfer and export it as a planner FMU (FMI 2: CS + ME, FMI 3: CS).

    Parameters
    ----------
    out_path : str or os.PathLike
        The .fmu to write (atomically; its folder must exist).
    beam : flatbeam.Beam
        The beam.
    transfer : flatbeam.Transfer
        The scripted move, e.g. from :func:`flatbeam.problem` or :func:`flatbeam.load_config`.
    fmi_version : int
        2 or 3.
    platforms : str or list of str, optional
        None for every platform of the standard, "host" for this machine only, or a list of
        ``flatbeam.fmukit.platforms`` names.
    limits : flatbeam.Limits, optional
        With a motion limit (and a rest-to-rest transfer) the FMU is a motion block: an input ``target``
        and a ladder of designs checked against these limits (``motion_ladder`` in this module).
    robust : flatbeam.Robust, optional
        The robustness of the ladder's designs (shaped plans).
    moves : list of dict, optional
        A schedule baked in, as the config's ``[[moves]]``: tables with ``to`` (m) and an optional ``at``
        (s), each commanded like the input ``target`` (``fmu_planner.moves.parse_moves``); needs ``limits``.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    if fmi_version not in (2, 3):
        raise InputError(f"fmi_version = {fmi_version!r}: must be 2 or 3")
    for source in (transfer.p0, transfer.pT):
        _rest(source)  # fail before planning if a piece cannot be baked in
    if not S_MIN <= transfer.s < S_MAX:
        raise PlanError(f"transfer.s = {transfer.s!r}: the planner FMU needs {S_MIN} <= s < {S_MAX}")
    if not T_RANGE[0] <= transfer.T <= T_RANGE[1]:
        raise PlanError(f"transfer.T = {transfer.T!r}: the planner FMU needs {T_RANGE[0]} <= T <= {T_RANGE[1]} (s)")
    for name, source in (("start", transfer.p0), ("end", transfer.pT)):
        if isinstance(source, Constant) and not POSITION_RANGE[0] <= source.value <= POSITION_RANGE[1]:
            raise PlanError(f"transfer.{name} = {source.value!r}: the planner FMU needs a position in "
                            f"[{POSITION_RANGE[0]:g}, {POSITION_RANGE[1]:g}] m")
    ladder = motion_ladder(beam, transfer, limits, robust)
    schedule = parse_moves(list(moves), ladder.stroke if ladder is not None else None)
    return build_planner_fmu(make_plan(beam, transfer), out_path, fmi_version, platforms=platforms, ladder=ladder,
                             schedule=schedule)

"""Moves on command: a ladder of rest-to-rest designs and the move-sequence planner that the planner
FMU's motion block reproduces (fmu_planner/fmu/planner.c).

Every planned signal is linear in the flat output, so a rest-to-rest move from a to a + d made with a
design for the distance D (a plan from 0 to D of duration T_D) is

    q(t) = a q_rest + d U(t - t0),    U = (the design's signal) / D,

and its peaks of every limited quantity (velocity, acceleration, jerk, clamp moment and shear, tip
deflection, drive force: all linear in p) are |d| / D times the design's: a design for D serves every
|d| <= D within the limits it was checked against. The ladder holds designs for distances D_1 < ... < D_K
= the stroke width, each the fastest plan the project makes for its distance (the shaped family where it
finds a plan, the plain Gevrey step otherwise; only shaped with [robust]), spaced so that a move of any
distance in (D_(k-1), D_k] takes at most RATIO x the fastest duration of the distance D_(k-1)
(T grows with the distance, so that bounds the ratio against every distance of the interval). A move
takes the first rung with D_k >= |d|; below D_1 the first rung.

:class:`MoveSequence` runs targets through the rules of the FMU's motion block (processing instants: the
communication points in Co-Simulation; in Model Exchange the events, the block's own time events at the end
of each move included, so that a remembered target starts exactly when the move before it comes to rest):

1. a move whose time is up ends (rest at its end position; :func:`reached`);
2. at rest, the remembered target (if any) starts its move now;
3. a target that differs from the previous one is checked (finite, inside the stroke, its move's
   excursion inside the stroke: else refused, counted, the axis stays); at rest its move starts now,
   during a move it is remembered (the latest wins).

The signals use each design's own evaluation (the direct series of the plan), not the FMU's tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from flatbeam.common.errors import PlanError

from .limits import Feasibility, Limits, check
from .planner import AUTO_N_MAX, Transfer
from .superposition import series_values

#: T of the rung above over the fastest T of a distance: the ladder's target and the promise (1.1).
RATIO_TARGET, RATIO = 1.07, 1.1
#: a target within this fraction of the stroke width of the position starts no move (a master's rounding)
RESOLUTION = 1e-12
SMALLEST = 1e-2  # the ladder stops at this fraction of the stroke width (or where T stops falling)
MAX_RUNGS = 24
#: the signals of a design, in the FMU's order: f^(0..5), tip^(0..3), tip slope^(0..3)
F_ORDERS, TIP_ORDERS = 6, 4
N_SIGNALS = F_ORDERS + 2 * TIP_ORDERS
NAMES = ("f", "f_dot", "f_ddot", "tip", "tip_slope")
COLUMN = {"f": 0, "f_dot": 1, "f_ddot": 2, "tip": F_ORDERS, "tip_slope": F_ORDERS + TIP_ORDERS}


def signal_terms(plan) -> list[list[tuple[np.ndarray, int]]]:
    """The 14 signals as series terms (fmu_planner.superposition.series_values)."""
    c = plan._c
    return ([[(c["input"], k)] for k in range(F_ORDERS)] + [[(c["tip"], k)] for k in range(TIP_ORDERS)]
            + [[(c["tip_slope"], k)] for k in range(TIP_ORDERS)])


@dataclass
class Design:
    """One rung: the plan from 0 to ``distance`` and what it was checked against."""

    distance: float
    plan: object
    family: str
    report: Feasibility
    excursion: tuple[float, float] = (0.0, 1.0)  # min and max of f / distance over the move
    rest: np.ndarray = field(default_factory=lambda: np.zeros(N_SIGNALS))  # the signals at rest at 1
    table: object = field(default=None, repr=False, compare=False)  # the FMU's checked table (fmu.export.motion_table)

    @property
    def T(self) -> float:
        return float(self.plan.T)

    def unit(self, x) -> np.ndarray:
        """(signals, times): U at the move's local time x (clamped to [0, T])."""
        x = np.clip(np.atleast_1d(np.asarray(x, dtype=float)), 0.0, self.T)
        with np.errstate(over="ignore", invalid="ignore"):
            return series_values(self.plan, signal_terms(self.plan), x) / self.distance


def kinematic(limits: Limits) -> Limits:
    """The limits a design is made for: all but the stroke (a move's excursion is checked per move)."""
    return replace(limits, position=None)


def design(beam, distance: float, limits: Limits, gf, robust_frequencies=()) -> Design:
    """The fastest plan for the distance: shaped (default width, s = 1.9, as ``plan --fastest --family shaped``)
    and, without robustness zeros, the plain Gevrey step (``plan --fastest``); the shorter that holds."""
    from .fastest import fastest
    from .shaped import default_width, shaped_fastest

    lim = kinematic(limits)
    found = []
    try:
        res = shaped_fastest(beam, 0.0, distance, lim, s_values=(1.9,), w_values=(default_width(lim, distance),),
                             gf=gf, robust_frequencies=robust_frequencies)
        found.append(("shaped", res.plan, res.report))
    except PlanError:
        pass
    if not len(robust_frequencies):
        try:
            res = fastest(beam, Transfer(T=3.0, s=1.5, N="auto", start=0.0, end=distance), lim, gf=gf)
            found.append(("gevrey", res.plan, res.report))
        except PlanError:
            pass
    if not found:
        raise PlanError(f"distance = {distance!r}: no plan within the limits (shaped or Gevrey)")
    family, plan, report = min(found, key=lambda f: f[1].T)
    return finish_design(Design(distance, plan, family, report))


def finish_design(d: Design) -> Design:
    """The excursion and the rest signals of a design."""
    u = d.unit(np.linspace(0.0, d.T, 4001))[0]
    d.excursion = (min(0.0, float(u.min())), max(1.0, float(u.max())))
    rest = d.unit([d.T])[:, 0]  # the signals at rest at position 1: f = 1, tip = 1, every derivative 0
    d.rest = np.where(np.abs(rest) > 1e-9, np.round(rest), 0.0)
    return d
    return d


@dataclass
class Ladder:
    """Designs for increasing distances (T increasing too: a dominated rung is dropped)."""

    designs: list[Design]
    stroke: tuple[float, float]
    limits: Limits
    robust: object = None

    def rung(self, distance: float) -> int:
        d = abs(distance)
        for k, des in enumerate(self.designs):
            if d <= des.distance * (1 + 1e-12):
                return k
        return len(self.designs) - 1

    def duration(self, distance: float) -> float:
        return self.designs[self.rung(distance)].T


def _record(d: Design) -> dict:
    p = d.plan
    if d.family == "shaped":
        return {"family": "shaped", "distance": d.distance.hex(), "s": p.s.hex(), "w": p.w.hex(),
                "shifts": [float(v).hex() for v in p.shifts], "weights": [float(v).hex() for v in p.weights]}
    tr = p.transfer
    return {"family": "gevrey", "distance": d.distance.hex(), "T": float(tr.T).hex(), "s": float(tr.s).hex(),
            "N": p.N}


def _restore(beam, record: dict, limits: Limits, gf) -> Design:
    from .planner import make_plan
    from .shaped import ShapedPlan

    x = float.fromhex
    D = x(record["distance"])
    if record["family"] == "shaped":
        s, w = x(record["s"]), x(record["w"])
        step = make_plan(beam, Transfer(T=w, s=s, N="auto", start=0.0, end=1.0), gf=gf)
        plan = ShapedPlan(beam, s, w, [x(v) for v in record["shifts"]], [x(v) for v in record["weights"]], 0.0, D,
                          step)
    else:
        plan = make_plan(beam, Transfer(T=x(record["T"]), s=x(record["s"]), N=record["N"], start=0.0, end=D), gf=gf)
    return finish_design(Design(D, plan, record["family"], check(plan, kinematic(limits))))


def build_ladder(beam, limits: Limits, stroke: tuple[float, float], robust=None, gf=None) -> Ladder:
    """The ladder (:func:`search_ladder`), remembered across runs (fmu_planner.remembered: keyed on the beam,
    the limits, the stroke, the robustness and the planner's code)."""
    from flatbeam.symbolic.generating import generating_functions

    from .remembered import recall, remember

    gf = gf or generating_functions(beam, N=AUTO_N_MAX, digits=30)
    parts = [repr(beam), repr(limits), repr(tuple(stroke)), repr(robust)]
    data = recall("motion-ladder-1", parts)
    try:
        designs = [_restore(beam, r, limits, gf) for r in data["designs"]]
        return Ladder(designs, (float(stroke[0]), float(stroke[1])), limits, robust)
    except (TypeError, KeyError, ValueError):  # none remembered, or a damaged entry
        ladder = search_ladder(beam, limits, stroke, robust, gf)
        remember("motion-ladder-1", parts, {"designs": [_record(d) for d in ladder.designs]})
        return ladder


def search_ladder(beam, limits: Limits, stroke: tuple[float, float], robust=None, gf=None) -> Ladder:
    """The ladder from the stroke width down (module docstring): the next distance from the last two
    rungs' growth T ~ D^alpha, r = RATIO_TARGET^(1/alpha); shrunk while the ratio is missed."""
    from .robust import robust_frequencies

    lo, hi = (float(v) for v in stroke)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise PlanError(f"limits.position = {stroke!r}: the stroke of the moves must be [min, max] with min < max")
    freqs = robust_frequencies(beam, robust) if robust is not None else ()
    rungs = [design(beam, hi - lo, limits, gf, freqs)]
    alpha = 0.5
    while len(rungs) < MAX_RUNGS and rungs[-1].distance > SMALLEST * (hi - lo):
        upper, used = rungs[-1], min(d.T for d in rungs)  # a move just below upper takes `used`
        r, below = RATIO_TARGET ** (1.0 / alpha), None
        while r >= 1.02:
            try:
                below = design(beam, upper.distance / r, limits, gf, freqs)
            except PlanError:
                below = None
                break
            if used <= RATIO_TARGET * below.T:
                break
            r = r ** 0.6
        if below is None:
            break
        alpha = min(1.0, max(0.15, math.log(upper.T / below.T) / math.log(r))) if below.T < upper.T else 0.15
        rungs.append(below)
        if below.family == upper.family and below.T >= upper.T / 1.005:  # T no longer falls: the floor
            break
    designs = sorted(rungs, key=lambda d: d.distance)
    kept = [d for i, d in enumerate(designs) if all(d.T < e.T for e in designs[i + 1:])]
    return Ladder(kept, (lo, hi), limits, robust)


def reached(now: float, t: float) -> bool:
    """Time t has come at ``now``: within 1e-9 of t (relative, at least 1e-9 s), as importers merge a time
    event with a communication point that close (FMPy: math.isclose); motion.c makes the same test."""
    slack = 1e-9 * max(1.0, abs(t))
    return now >= t - slack


MOVES_KEYS = ("to", "at")


@dataclass(frozen=True)
class Scheduled:
    """One entry of a baked-in schedule ([[moves]]): the target ``to`` (m), commanded at ``at`` (s) or, with
    ``at`` None, as soon as the axis is at rest after the entries before it."""

    to: float
    at: float | None = None


def _number(value, where: str, rule: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PlanError(f"{where} = {value!r}: {rule}")
    return float(value)


def parse_moves(entries, stroke: tuple[float, float] | None = None) -> tuple[Scheduled, ...]:
    """The config's ``[[moves]]`` (a list of tables, each ``to`` and an optional ``at``) as a schedule.

    Each entry is a command like the FMU's input ``target`` with the same rules (the latest wins during a
    move); ``at`` must not fall before an earlier entry's ``at``; without ``at`` the entry is commanded when
    the axis comes to rest after the entries before it (a sequence). ``to`` must lie in the stroke."""
    from flatbeam.symbolic.beam import reject_unknown_keys

    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise PlanError(f"moves = {entries!r}: must be an array of tables, [[moves]] with to = position (m) "
                        "and optionally at = time (s)")
    out, last_at = [], None
    for i, entry in enumerate(entries, 1):
        reject_unknown_keys(entry, MOVES_KEYS, f"[moves] {i}", PlanError)
        if "to" not in entry:
            raise PlanError(f"moves[{i}].to: missing; every [[moves]] needs the target position to (m)")
        to = _number(entry["to"], f"moves[{i}].to", "must be a finite number (m)")
        if stroke is not None and not stroke[0] <= to <= stroke[1]:
            raise PlanError(f"moves[{i}].to = {to!r}: outside the stroke [{stroke[0]!r}, {stroke[1]!r}] m "
                            "([limits] position)")
        at = None
        if "at" in entry:
            at = _number(entry["at"], f"moves[{i}].at", "must be a finite time (s)")
            if last_at is not None and at < last_at[1]:
                raise PlanError(f"moves[{i}].at = {at!r}: before moves[{last_at[0]}].at = {last_at[1]!r}; the "
                                "times of a schedule must not decrease")
            last_at = (i, at)
        out.append(Scheduled(to, at))
    return tuple(out)


@dataclass
class Move:
    index: int
    t0: float
    start: float
    distance: float
    rung: int


class MoveSequence:
    """The motion block's rules (module docstring) on a ladder, from rest at ``position``."""

    def __init__(self, ladder: Ladder, position: float, target: float | None = None, schedule=()):
        self.ladder, self.position = ladder, float(position)
        self.last = self.position if target is None else float(target)
        self.schedule, self.next_entry = tuple(schedule), 0  # [[moves]]: the entries not yet commanded
        self.pending: float | None = None
        self.move: Move | None = None
        self.moves: list[Move] = []
        self.refused: list[tuple[float, float, str]] = []

    def refusal(self, target: float) -> str | None:
        lo, hi = self.ladder.stroke
        if not math.isfinite(target):
            return f"target = {target!r}: must be a finite number"
        if not lo <= target <= hi:
            return f"target = {target!r}: outside the stroke [{lo!r}, {hi!r}] m"
        frm = self.move.start + self.move.distance if self.move else self.position
        d = target - frm
        e0, e1 = self.ladder.designs[self.ladder.rung(d)].excursion
        ends = (frm + d * e0, frm + d * e1)
        if min(ends) < lo or max(ends) > hi:
            return f"target = {target!r}: its move from {frm!r} m would leave the stroke [{lo!r}, {hi!r}] m"
        return None

    def _start(self, target: float, t: float) -> None:
        d = target - self.position
        lo, hi = self.ladder.stroke
        if abs(d) <= RESOLUTION * (hi - lo):  # already there (motion.c: MOTION_RESOLUTION)
            return
        self.move = Move(len(self.moves) + 1, t, self.position, d, self.ladder.rung(d))
        self.moves.append(self.move)

    def process(self, t: float, target: float) -> None:
        """One processing instant: end, start the remembered target, read the target."""
        if self.move and reached(t, self.move.t0 + self.ladder.designs[self.move.rung].T):
            self.position = self.move.start + self.move.distance
            self.move = None
        if self.move is None and self.pending is not None:
            self._start(self.pending, t)
            self.pending = None
        if target != self.last and not (math.isnan(target) and math.isnan(self.last)):
            self.last = target
            self.command(t, target)
        while self.next_entry < len(self.schedule):  # then the schedule's entries that are due, in order
            entry = self.schedule[self.next_entry]
            if not (reached(t, entry.at) if entry.at is not None else self.move is None and self.pending is None):
                break
            self.next_entry += 1
            self.command(t, entry.to)

    def command(self, t: float, target: float) -> None:
        """A new target (the input's or a schedule entry's): refused, started now at rest, or remembered."""
        why = self.refusal(target)
        if why:
            self.refused.append((t, target, why))
        elif self.move is None:
            self._start(target, t)
        else:
            self.pending = target

    def signals(self, t: float) -> np.ndarray:
        """The 14 signals at t (>= the last processing instant)."""
        if self.move is None:
            return self.position * self.ladder.designs[0].rest
        des = self.ladder.designs[self.move.rung]
        return self.move.start * des.rest + self.move.distance * des.unit([t - self.move.t0])[:, 0]

    def _sample(self, out: dict, i: int, t: float) -> None:
        out["signals"][i] = self.signals(t)
        out["moving"][i] = self.move is not None
        out["move"][i] = len(self.moves)
        out["refused"][i] = len(self.refused)

    @staticmethod
    def _outputs(n: int) -> dict[str, np.ndarray]:
        return {"signals": np.zeros((n, N_SIGNALS)), "moving": np.zeros(n, bool), "move": np.zeros(n, int),
                "refused": np.zeros(n, int)}

    def next_event(self) -> float:
        """The FMU's next time event: the end of the move in progress, or the next ``at`` of the schedule."""
        end = self.move.t0 + self.ladder.designs[self.move.rung].T if self.move else math.inf
        entry = self.schedule[self.next_entry] if self.next_entry < len(self.schedule) else None
        return min(end, entry.at if entry is not None and entry.at is not None else math.inf)

    def model_exchange(self, changes, times) -> dict[str, np.ndarray]:
        """Model Exchange: the target changes only at events, ``changes`` = (time, target) pairs in time order
        (an input event each), and the block adds a time event at the end of every move; the outputs are
        sampled at ``times`` (after the events at that time), functions of time between events."""
        out = self._outputs(len(times))
        changes, j, target = list(changes), 0, self.last
        for i, t in enumerate(times):
            while True:
                t_change = changes[j][0] if j < len(changes) else math.inf
                t_event = min(t_change, self.next_event())
                if t_event > t and not reached(t, t_event):
                    break
                if j < len(changes) and t_change <= t_event:
                    target = changes[j][1]
                    j += 1
                self.process(t_event, target)
            self._sample(out, i, float(t))
        return out

    def cosimulate(self, times, targets) -> dict[str, np.ndarray]:
        """Co-Simulation: a step from times[i] to times[i + 1] with targets[i] set at times[i] processes at its
        start and at its end (where it is sampled); out[0] is times[0] before any step."""
        out = self._outputs(len(times))
        self._sample(out, 0, float(times[0]))
        for i in range(len(times) - 1):
            self.process(float(times[i]), float(targets[i]))
            self.process(float(times[i + 1]), float(targets[i]))
            self._sample(out, i + 1, float(times[i + 1]))
        return out

    def cart(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f, f', f'') at any times from the moves made so far (for a plant simulation)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        f = np.full(t.size, self.moves[0].start if self.moves else self.position)
        f_t, f_tt = np.zeros(t.size), np.zeros(t.size)
        for mv in self.moves:
            des = self.ladder.designs[mv.rung]
            after = t >= mv.t0
            inside = after & (t < mv.t0 + des.T)
            f[after] = mv.start + mv.distance
            if inside.any():
                u = des.unit(t[inside] - mv.t0)
                f[inside] = mv.start + mv.distance * u[0]
                f_t[inside], f_tt[inside] = mv.distance * u[1], mv.distance * u[2]
        return f, f_t, f_tt

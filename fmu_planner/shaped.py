"""A richer flat output: an optimised superposition of short Gevrey steps ("shaped" plans).

    p(t) = p_0 + (p_T - p_0) sum_{i=0}^{K-1} a_i U((t - t_i) / w),   sum_i a_i = 1,

with U(tau) = 1 - psi(tau; 1, s) the Gevrey step rising from 0 to 1 over [0, 1], equally spaced
shifts t_i = i h, and the duration T = t_{K-1} + w. Every U((t - t_i)/w) is Gevrey of order
s < 2 and constant outside [t_i, t_i + w], so p is too: the series f = sum c_l p^(2l) converges
(it is a finite sum of convergent series, term by term bounded by sum |a_i| times the series of
one step of duration w) and the plan is rest-to-rest exact on the nominal beam like any flat plan.

Because the series is linear in p, every planned signal is the same superposition of one short
step plan Q_w (the step of duration w from 0 to 1):

    q(t) = sum_i a_i (p_T - p_0) Q_w(t - t_i),

so any limit |q(t)| <= q_max is a linear constraint on the weights a. For a given T the weights
come from a linear programme (HiGHS): minimise z subject to |q(t_j)| <= z q_max on a dense grid
t_j, sum a_i = 1 and the optional robustness equalities below; T is bisected to the shortest with
z <= 1, and the continuous peaks of the result are then checked exactly (fmu_planner.limits).
The programme is solved by constraint exchange (ShapedDesigner._solve_exchange): HiGHS sees a
subset of the grid rows, the full grid is evaluated by one matrix product, the violated rows join,
until none is violated, which makes the relaxed optimum the full-grid optimum (exchange=False hands
HiGHS every row, the reference). The same linearity makes every signal of a shaped plan a sum of
table look-ups of the one step plan Q_w (fmu_planner.superposition; table=False: the direct series).
In the frequency domain this is an input shaper built into the flat output: the spectrum of f is
C(-omega^2) P(omega) with C(lambda) = sum c_l lambda^l vanishing at every natural frequency of
the nominal beam, and P(omega) = P_w(omega) A(omega), A(omega) = sum a_i exp(-i omega t_i).

Robust plans (fmu_planner.robust) add A(omega_r) = 0 at chosen frequencies omega_r (the first
natural frequency of the nominal and of perturbed beams): two real linear equalities each. The
residual of a linear plant after a rest-to-rest move is set by the input spectrum at its natural
frequencies, so a plant whose first frequency is omega_r is left exactly at rest too, and the
residual of a plant between those frequencies is of the order of the product of the distances.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np
import scipy.interpolate
import scipy.optimize

from flatbeam.common.errors import PlanError

from .flat_output import Constant
from .gevrey import GevreyStep, gevrey_step
from .limits import ACTIVE_MARGIN, Feasibility, Limits, check, quantities, values_of
from .planner import AUTO_N_MAX, MotionPlan, Signals, Transfer, make_plan
from .robust import MODE_SHARE, BoxModes, ResidualTarget, flat_output_spectrum, polygon_rows
from .superposition import StepTable, superpose

MAX_STEPS = 400
FLAT_TABLE_ORDER = 3  # ShapedPlan.flat_output up to this order from the table (higher: the direct series)
EXCHANGE_STRIDE = 25  # the first subset of the constraint exchange: every 25th grid time
EXCHANGE_TOL = 1e-9  # a row is violated when it exceeds its bound by this much of its own size
EXCHANGE_MAXITER = 20000  # simplex iterations of one relaxation (deterministic, unlike a time limit)
POLYGON_SIDES = 16  # |g A(omega)| <= u by this many rows (inside the circle: at most 2 % too strict)
FIRST_SIDES = 4  # the constraint exchange starts with every 4th side of each polygon
NEAR_LIMIT, NEAR_LIMIT_FINER = 1e-3, 4  # after a failed check: the times within 0.1 % of a violated limit
RESIDUAL_ACTIVE = 0.025  # the residual binds within this share of its tolerance (the polygon rows: 2 % too strict)
FREEZE_K = 0.03  # the T search holds K once its bracket is this narrow (relative)
STEP_SPECTRUM_SAMPLES = 4001  # trapezoid samples of one step's spectrum (within 1e-15 of 20001 on [0, w])
_BINDINGS = True  # keep one HiGHS model across the exchange (highspy); False: linprog each time


#: step plan -> {key: StepTable}: the tables of one Gevrey step shared by every shaped plan made of it, gone
#: with the step plan (weak keys)
_STEP_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class ShapedPlan(MotionPlan):
    """The plan of the flat output p = p_0 + (p_T - p_0) sum a_i U((t - t_i)/w) (module docstring).

    ``table``: evaluate the limited quantities, :meth:`signals` and the flat output up to its
    FLAT_TABLE_ORDER-th derivative (the spectrum of fmu_planner.robust) by superposing a checked table of the
    step plan (fmu_planner.superposition, within 5e-13 of each step signal's largest value); False:
    the direct series for every (step, time) pair, the reference the table is tested against."""

    def __init__(self, beam, s: float, w: float, shifts, weights, start: float, end: float, step_plan: MotionPlan,
                 table: bool = True):
        self.w, self.s, self.table = float(w), float(s), bool(table)
        self.shifts = np.asarray(shifts, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        self.p_start, self.p_end = float(start), float(end)
        T = float(self.shifts[-1] + self.w)
        transfer = Transfer(T=T, s=s, N=step_plan.N, start=start, end=end, tol=step_plan.transfer.tol)
        sizes = step_plan.term_sizes * float(np.abs(self.weights).sum()) * abs(end - start)
        super().__init__(beam, transfer, step_plan.coefficients, step_plan.N, step_plan.truncation, sizes)
        self.step_plan = step_plan

    def flat_output(self, t, order: int) -> np.ndarray:
        if self.table and order <= FLAT_TABLE_ORDER:  # p and its first derivatives from the step's table
            table = self._step_table(("flat",), lambda: [[(np.ones(1), k)] for k in range(FLAT_TABLE_ORDER + 1)])
            return np.array([self.T**n * self._superposed(table, n, t) for n in range(order + 1)])
        T, w = self.T, self.w
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, T)
        jump = self.p_end - self.p_start
        keep = self.weights != 0
        a, shifts = jump * self.weights[keep], self.shifts[keep]
        sig = (t[None, :] - shifts[:, None]) / w  # (steps, times)
        out = np.zeros((order + 1, t.size))
        out[0] = self.p_start + (a[:, None] * (sig >= 1)).sum(axis=0)
        i, j = np.nonzero((sig > 0) & (sig < 1))
        if i.size:  # every (step, time) pair inside a transition in one call
            d = gevrey_step(sig[i, j], 1.0, self.s, order)
            scale = (T / w) ** np.arange(order + 1)  # d/dtau = T d/dt and d/dt = (1/w) d/dsigma
            contrib = a[i] * d
            contrib[0] = a[i] * (1.0 - d[0])
            contrib[1:] *= -scale[1:, None]
            for n in range(order + 1):
                out[n] += np.bincount(j, weights=contrib[n], minlength=t.size)
        return out

    def _step_table(self, key, signals) -> StepTable:
        """The step plan's table of ``signals()`` (shared by every shaped plan of the same step plan)."""
        cache = _STEP_TABLES.setdefault(self.step_plan, {})
        if key not in cache:
            cache[key] = StepTable(self.step_plan, signals())
        return cache[key]

    def _superposed(self, table: StepTable, j: int, t) -> np.ndarray:
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.T)
        return superpose(table, j, t, self.shifts, self.weights, self.p_start, self.p_end)

    def quantity_values(self, quantity, t, extra_derivative: int = 0):
        """A limited quantity (fmu_planner.limits.quantities of this plan) and its first derivative from
        the step plan's table; None (the caller evaluates the series) for anything else."""
        origin = quantity.origin
        if (not self.table or origin is None or extra_derivative not in (0, 1) or origin[2] is not self.coefficients
                or origin[3] != self.T):
            return None
        name, cart_mass = origin[0], origin[1]

        def signals():
            q = quantities(self.step_plan, [name], cart_mass)[name]
            return [[(b, d + e) for b, d in q.terms] for e in (0, 1)]

        return self._superposed(self._step_table(("quantity", name, cart_mass), signals), extra_derivative, t)

    def signals(self, t) -> Signals:
        if not self.table:
            return super().signals(t)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        c = self.step_plan._c
        table = self._step_table(("signals",), lambda: [[(c["input"], 0)], [(c["input"], 1)], [(c["input"], 2)],
                                                         [(c["tip"], 0)], [(c["tip_slope"], 0)]])
        f, f_dot, f_ddot, tip, slope = (self._superposed(table, j, t) for j in range(5))
        return Signals(t=t, f=f, f_dot=f_dot, f_ddot=f_ddot, tip=tip, tip_slope=slope)

    def sample_points(self) -> np.ndarray:
        """The shifts, and for sharp steps (s < 1.3) each step's transition points."""
        if self.s >= 1.3:
            return self.shifts.copy()
        pts = GevreyStep(1.0, self.s).transition_points()
        return np.unique((self.shifts[:, None] + self.w * pts[None, :]).ravel())

    def spectrum_factor(self, omega) -> np.ndarray:
        """A(omega) = sum a_i exp(-i omega t_i): P(omega) = P_w(omega) A(omega)."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        return np.exp(-1j * np.outer(omega, self.shifts)) @ self.weights

    def to_mapping(self) -> dict:
        """Everything that fixes the plan besides the beam, exactly (floats as hex strings): the Gevrey
        order s, the width w, the step plan's N, the shifts t_i and weights a_i, start and end. What a
        planner that evaluates the superposition itself (e.g. a planner FMU) needs; :meth:`from_mapping`
        rebuilds the same plan."""
        def hex_(v):
            return float(v).hex()

        return {"family": "shaped", "s": hex_(self.s), "w": hex_(self.w), "N": int(self.N),
                "start": hex_(self.p_start), "end": hex_(self.p_end),
                "shifts": [hex_(v) for v in self.shifts], "weights": [hex_(v) for v in self.weights]}

    @classmethod
    def from_mapping(cls, beam, data: dict, gf=None) -> ShapedPlan:
        """The plan of :meth:`to_mapping`'s ``data`` for ``beam`` (its step plan made again with the same N)."""
        if data.get("family") != "shaped":
            raise PlanError(f"family = {data.get('family')!r}: must be 'shaped'")
        s, w = float.fromhex(data["s"]), float.fromhex(data["w"])
        start, end = float.fromhex(data["start"]), float.fromhex(data["end"])
        step = make_plan(beam, Transfer(T=w, s=s, N=int(data["N"]), start=0.0, end=1.0), gf=gf)
        return cls(beam, s, w, [float.fromhex(v) for v in data["shifts"]], [float.fromhex(v) for v in data["weights"]],
                   start, end, step)

    def describe(self) -> str:
        return (f"shaped flat output: {self.weights.size} Gevrey steps (s = {self.s:g}, width w = {self.w:.4g} s, "
                f"spacing h = {self.shifts[1] - self.shifts[0] if self.shifts.size > 1 else 0:.4g} s)")


@dataclass
class ResidualReport:
    """What a tolerance-designed plan claims: the spectrum formula's residual (fmu_planner.robust) at
    every sample of the check grid, all of them within ``tolerance``."""

    tolerance: float
    samples: list[dict[str, float]]  # the check grid's factors
    residuals: np.ndarray  # m, per sample (sum over the MAX_MODES modes of each sample beam)
    modes: list[int]  # the modes (0 = first) that had rows in the programme
    design_samples: int  # samples whose rows the final programme had (the design grid and any that joined)

    @property
    def worst(self) -> float:
        return float(self.residuals.max())

    @property
    def worst_sample(self) -> dict[str, float]:
        return self.samples[int(np.argmax(self.residuals))]


@dataclass
class ShapedResult:
    """The fastest shaped plan: ``plan`` (its T, s, w, shifts and weights describe it completely), the
    exact limit check ``report``, and for a tolerance design the residual claim ``residual``."""

    plan: ShapedPlan
    T: float
    report: Feasibility
    lp_value: float  # z of the linear programme (max peak / limit on its grid)
    evaluations: int
    residual: ResidualReport | None = None
    curve: list[tuple[float, float, int, float]] = field(default_factory=list)  # shaped_fastest: (s, w, K, T)
    zeros: np.ndarray | None = None  # the zeros design's frequencies (rad/s), when fastest_plan made it

    @property
    def active(self) -> list[str]:
        """The limits at their bound (margin <= ACTIVE_MARGIN) and, for a tolerance design whose claim is
        within RESIDUAL_ACTIVE of its tolerance, "residual"."""
        out = self.report.active(ACTIVE_MARGIN)
        if self.residual is not None and self.residual.worst >= (1 - RESIDUAL_ACTIVE) * self.residual.tolerance:
            out.append("residual")
        return out


class _Table:
    """One quantity of the step plan Q_w tabulated on [0, w] (value and derivative, cubic Hermite)."""

    def __init__(self, t, values, slopes, after: float):
        self.spline = scipy.interpolate.CubicHermiteSpline(t, values, slopes)
        self.w, self.after = float(t[-1]), after  # value for t > w (1 for the position, 0 otherwise)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        out = np.where(t >= self.w, self.after, 0.0)
        inside = (t > 0) & (t < self.w)
        out[inside] = self.spline(t[inside])
        return out


def _tables(step_plan, qs: dict, samples: int) -> dict[str, _Table]:
    """The limited quantities of the step plan and their slopes from one flat-output evaluation."""
    t = np.linspace(0.0, step_plan.T, samples)
    v = values_of(step_plan, list(qs.values()), t, 2)
    return {n: _Table(t, v[i, 0], v[i, 1], 1.0 if n == "position" else 0.0) for i, n in enumerate(qs)}


class _Result:
    def __init__(self, status: int, x=None):
        self.status, self.x = status, x


class _Relaxation:
    """min cost x subject to A_ub[rows] x <= b_ub[rows], A_eq x = b_eq, bounds, for a growing set of rows.

    With the HiGHS bindings (the public ``highspy`` package) the model is kept and each call adds only
    the new rows, so the dual simplex restarts from the previous optimal basis (a few iterations);
    with ``_BINDINGS`` off every call is a fresh scipy.optimize.linprog. Status as linprog's: 0 optimal,
    2 infeasible, anything else a failure (e.g. ``EXCHANGE_MAXITER`` simplex iterations)."""

    def __init__(self, cost, A_ub, b_ub, A_eq, b_eq, bounds, counts: dict | None = None):
        self.cost, self.A_ub, self.b_ub, self.A_eq, self.b_eq, self.bounds = cost, A_ub, b_ub, A_eq, b_eq, bounds
        self.counts = counts if counts is not None else {}  # relaxations solved by "kept" model / "linprog"
        self.have = np.zeros(len(b_ub), dtype=bool)
        self.highs = None
        if not _BINDINGS:
            return
        import highspy  # the public bindings: scipy's own (scipy.optimize._highspy) are private

        try:
            self.core, inf = highspy, highspy.kHighsInf
            h = highspy.Highs()
            h.setOptionValue("output_flag", False)
            h.setOptionValue("presolve", "off")
            h.setOptionValue("simplex_iteration_limit", EXCHANGE_MAXITER)
            lp = highspy.HighsLp()
            n = len(cost)
            lp.num_col_, lp.num_row_ = n, len(b_eq)
            lp.col_cost_ = np.asarray(cost, dtype=float)
            lp.col_lower_ = np.array([-inf if lo is None else lo for lo, _ in bounds], dtype=float)
            lp.col_upper_ = np.array([inf if hi is None else hi for _, hi in bounds], dtype=float)
            lp.row_lower_ = lp.row_upper_ = np.asarray(b_eq, dtype=float)
            lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
            lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n, len(b_eq)
            lp.a_matrix_.start_ = np.arange(len(b_eq) + 1, dtype=np.int32) * n
            lp.a_matrix_.index_ = np.tile(np.arange(n, dtype=np.int32), len(b_eq))
            lp.a_matrix_.value_ = np.ascontiguousarray(A_eq, dtype=float).ravel()
            if h.passModel(lp) != highspy.HighsStatus.kOk:
                return
            self.highs, self.inf = h, inf
        except (AttributeError, TypeError, RuntimeError):  # pragma: no cover - bindings of another shape
            self.highs = None

    def solve(self, rows) -> _Result:
        if self.highs is not None:
            try:
                res = self._solve_kept(rows)
                self.counts["kept"] = self.counts.get("kept", 0) + 1
                return res
            except (AttributeError, TypeError, RuntimeError, ValueError):  # pragma: no cover - other bindings
                self.highs = None
        self.counts["linprog"] = self.counts.get("linprog", 0) + 1
        res = scipy.optimize.linprog(self.cost, A_ub=self.A_ub[rows], b_ub=self.b_ub[rows], A_eq=self.A_eq,
                                     b_eq=self.b_eq, bounds=self.bounds, method="highs",
                                     options={"maxiter": EXCHANGE_MAXITER})
        return _Result(res.status, res.x)

    def _solve_kept(self, rows) -> _Result:
        new = np.flatnonzero(rows & ~self.have)
        self.have[new] = True
        core, h, n = self.core, self.highs, len(self.cost)
        if new.size:
            added = h.addRows(new.size, np.full(new.size, -self.inf), self.b_ub[new], new.size * n,
                              np.arange(new.size, dtype=np.int32) * n, np.tile(np.arange(n, dtype=np.int32), new.size),
                              np.ascontiguousarray(self.A_ub[new]).ravel())
            if added not in (core.HighsStatus.kOk, core.HighsStatus.kWarning):  # (a warning: entries below
                raise RuntimeError("HiGHS refused the rows")  # 1e-9 of the unit row dropped, as linprog does)
        h.run()
        status = h.getModelStatus()
        if status == core.HighsModelStatus.kOptimal:
            return _Result(0, np.array(h.getSolution().col_value))
        if status == core.HighsModelStatus.kInfeasible:
            return _Result(2)
        return _Result(4)


class _Rows:
    """The programme's inequality rows A x <= b over x = (weights, u, z), kept as blocks and never stacked.

    A limit block is sign G a + c z <= b over a (grid x K) matrix G (one quantity's step signals at the
    grid times minus the shifts); the residual rows are one small dense block. Rows are formed only where
    the exchange hands them to HiGHS (``rows[index]``, each divided by its ``scale``: a row of size 1),
    the full product A x by one G a per quantity: what the full stacked matrix cost (15,000 x 110 for a
    robust plan: copies, scaling, a product per relaxation) is then a product per quantity."""

    def __init__(self, K: int, n_u: int):
        self.K, self.n_u, self.blocks = K, n_u, []  # (G, sign, c, b) or (dense rows, None, None, b)

    def add(self, G, sign: float, c: float, b) -> None:
        self.blocks.append((G, sign, c, np.broadcast_to(np.asarray(b, dtype=float), (G.shape[0],))))

    def add_dense(self, A, b) -> None:
        self.blocks.append((A, None, None, np.asarray(b, dtype=float)))

    def finish(self) -> None:
        """b, each row's size (the largest of its coefficients and |b|) and the blocks' row offsets."""
        self.b = np.concatenate([blk[3] for blk in self.blocks])
        sizes = []
        for A, sign, c, b in self.blocks:
            own = np.abs(A).max(axis=1, initial=0.0)
            sizes.append(np.maximum(own if sign is None else np.maximum(own, abs(c)), np.abs(b)))
        scale = np.concatenate(sizes)
        self.scale = np.where(scale > 0, scale, 1.0)
        self.offsets = np.cumsum([0] + [blk[0].shape[0] for blk in self.blocks])

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def product(self, x) -> np.ndarray:
        """A x for every row."""
        a, z = x[: self.K], x[-1]
        out = []
        for A, sign, c, _ in self.blocks:
            out.append(A @ x if sign is None else sign * (A @ a) + c * z)
        return np.concatenate(out)

    def dense(self, index=None, scaled: bool = False) -> np.ndarray:
        """The rows ``index`` (a boolean mask or indices; all by default) as a dense matrix."""
        index = np.arange(len(self)) if index is None else np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        out = np.zeros((index.size, self.K + self.n_u + 1))
        block = np.searchsorted(self.offsets, index, side="right") - 1
        for j in np.unique(block):
            pick = block == j
            local = index[pick] - self.offsets[j]
            A, sign, c, _ = self.blocks[j]
            if sign is None:
                out[pick] = A[local]
            else:
                out[np.flatnonzero(pick)[:, None], np.arange(self.K)] = sign * A[local]
                out[pick, -1] = c
        return out / self.scale[index][:, None] if scaled else out


class _Scaled:
    """rows[index] of a _Rows, each divided by its scale (what _Relaxation hands to HiGHS)."""

    def __init__(self, rows: _Rows):
        self.rows = rows

    def __getitem__(self, index):
        return self.rows.dense(index, scaled=True)


class ShapedDesigner:
    """Builds shaped plans of a given (s, w, K) for one beam, move and limits."""

    def __init__(self, beam, start: float, end: float, limits: Limits, s: float = 1.5, w: float = 0.3,
                 per_width: int = 32, gf=None, grid: int = 2500, robust_frequencies=(), table_samples: int = 6001,
                 exchange: bool = True, table: bool = True, residual: ResidualTarget | None = None):
        if not limits:
            raise PlanError("a shaped plan needs at least one limit: add a [limits] table")
        if not (isinstance(per_width, int) and 1 <= per_width <= 100):
            raise PlanError(f"per_width = {per_width!r}: must be a whole number in [1, 100]")
        self.beam, self.start, self.end, self.limits = beam, float(start), float(end), limits
        self.s, self.w, self.per_width, self.grid = float(s), float(w), per_width, grid
        self.robust = np.asarray(robust_frequencies, dtype=float)
        self.step = make_plan(beam, Transfer(T=w, s=s, N="auto", start=0.0, end=1.0), gf=gf)
        names = [n for n, _ in limits.items()]
        self.tables = _tables(self.step, quantities(self.step, names, limits.cart_mass), table_samples)
        self.evaluations = 0
        # exchange=False: HiGHS on every grid row; table=False: the plans' signals by the direct series
        # (today's methods before the issue-15 speed-up, kept as the references of tests and benchmarks)
        self.exchange, self.table, self._warm, self.fallbacks = bool(exchange), bool(table), None, 0
        self.relaxations: dict[str, int] = {}  # how the exchange's relaxations were solved (see _Relaxation)
        self.target, self.residual_shrink = residual, 1.0
        self.last_K = 0  # the number of steps of the last programme built (0: none yet)
        self.fixed_K = None  # the number of steps of every programme (None: natural_K(T))
        self.slope = 0.0  # d log z / d log T near the shortest T (0: not known yet)
        if residual is not None:
            self._set_design(residual.design)

    def _set_design(self, design: BoxModes) -> None:
        """The design samples' gains per unit |A(omega)| and the (sample, mode) pairs that get rows: those
        whose potential residual (|A| = 1) exceeds MODE_SHARE of the tolerance."""
        step = np.abs(flat_output_spectrum(self.step, design.omega.ravel(), STEP_SPECTRUM_SAMPLES))
        step = step.reshape(design.omega.shape)
        self.design = design
        self.design_gain = design.flat * step * abs(self.end - self.start)
        self.design_rows = self.design_gain > MODE_SHARE * self.target.tolerance
        at_stake = float(self.design_gain.max(initial=0.0))
        if self.target.tolerance < TOLERANCE_FLOOR * at_stake:
            raise PlanError(f"robust.tolerance = {self.target.tolerance:g}: must be at least {TOLERANCE_FLOOR:g} of "
                            f"the residual at stake ({at_stake:.3g} m for one step of {self.w:g} s): the programme's "
                            "rows cannot resolve less")

    def _lp(self, T: float, shrink: float = 1.0, extra=(), exchange: bool | None = None):
        """(z, weights) of the linear programme for duration T (z = inf if infeasible); ``extra``:
        more constraint times besides the uniform grid. ``exchange`` (default: the designer's): solve it
        by constraint exchange (:meth:`_solve_exchange`) instead of handing HiGHS every grid row."""
        w = self.w
        if T <= w:
            return math.inf, None
        K = self.natural_K(T) if self.fixed_K is None else self.fixed_K
        if K > MAX_STEPS:
            return math.inf, None
        h = (T - w) / (K - 1)
        self.last_K = K
        shifts = h * np.arange(K)
        tj = np.union1d(np.linspace(0.0, T, self.grid), np.clip(np.asarray(extra, dtype=float), 0.0, T))
        jump = self.end - self.start
        fixed_A, fixed_z, fixed_b, fixed_first = self._residual_rows(shifts)
        n_u = fixed_A.shape[1] - K
        rows = _Rows(K, n_u)
        for name, limit in self.limits.items():
            G = jump * self.tables[name](tj[:, None] - shifts[None, :])  # (grid, K)
            if name == "position":
                lo, hi = limit
                rows.add(G, 1.0, 0.0, hi - self.start)
                rows.add(G, -1.0, 0.0, self.start - lo)
            else:
                rows.add(G, 1.0, -limit * shrink, 0.0)
                rows.add(G, -1.0, -limit * shrink, 0.0)
        rows.add_dense(np.c_[fixed_A, fixed_z], fixed_b)
        rows.finish()
        A_eq = [np.r_[np.ones(K), np.zeros(n_u), 0.0]]
        b_eq = [1.0]
        for om in self.robust:
            A_eq += [np.r_[np.cos(om * shifts), np.zeros(n_u), 0.0], np.r_[np.sin(om * shifts), np.zeros(n_u), 0.0]]
            b_eq += [0.0, 0.0]
        cost = np.r_[np.zeros(K + n_u), 1.0]
        self.evaluations += 1
        A_eq, b_eq = np.array(A_eq), np.array(b_eq)
        bounds = [(None, None)] * K + [(0, None)] * (n_u + 1)
        if self.exchange if exchange is None else exchange:
            must = ~np.isin(tj, np.linspace(0.0, T, self.grid))
            res = self._solve_exchange(cost, rows, A_eq, b_eq, bounds, len(tj), tj / T, must, fixed_first)
        else:
            res = scipy.optimize.linprog(cost, A_ub=rows.dense(), b_ub=rows.b, A_eq=A_eq, b_eq=b_eq, bounds=bounds,
                                         method="highs")
        if res.status != 0:
            return math.inf, None
        return float(res.x[-1]), (shifts, res.x[:K])

    def natural_K(self, T: float) -> int:
        """The number of steps at duration T: spacing h = (T - w) / (K - 1) close to w / per_width."""
        return max(2, math.ceil((T - self.w) * self.per_width / self.w) + 1)

    def _residual_rows(self, shifts) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The tolerance design's rows over the columns (weights, u, z): for each design (sample, mode) pair
        with rows, |g A(omega)| <= u by a polygon, and per sample sum_k u_k plus the potential residual of its
        modes without rows <= z tolerance (the budget scales with z like the limits: z <= 1 is the design, and
        z stays finite where the tolerance cannot be met, so the T search can interpolate it); and which rows
        the first relaxation has (every FIRST_SIDES-th side and the sums: the exchange adds the others that
        bind). Returned as (A over weights and u, the z column, b, first); 0 rows without a target."""
        K = shifts.size
        if self.target is None:
            return np.zeros((0, K)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        pairs = np.argwhere(self.design_rows)
        n_u = len(pairs)
        blocks, rhs = [], []
        budget = self.target.tolerance * self.residual_shrink
        for n, (j, k) in enumerate(pairs):
            om, g = self.design.omega[j, k], self.design_gain[j, k]
            rows, c = polygon_rows(g * np.cos(om * shifts), -g * np.sin(om * shifts), POLYGON_SIDES)
            u = np.zeros((rows.shape[0], n_u))
            u[:, n] = -c
            blocks.append(np.c_[rows, u])
            rhs.append(np.zeros(rows.shape[0]))
        n_polygon = sum(len(r) for r in rhs)
        for j in range(self.design_rows.shape[0]):
            row = np.zeros(K + n_u)
            row[K + np.flatnonzero(pairs[:, 0] == j)] = 1.0
            blocks.append(row[None, :])
            rhs.append([-self.design_gain[j][~self.design_rows[j]].sum()])
        z = np.r_[np.zeros(n_polygon), np.full(len(rhs) - n_u, -budget)]
        first = np.r_[np.tile(np.arange(POLYGON_SIDES) % FIRST_SIDES == 0, n_u), np.ones(len(rhs) - n_u, dtype=bool)]
        return np.vstack(blocks), z, np.concatenate(rhs), first

    def _solve_exchange(self, cost, A_ub: _Rows, A_eq, b_eq, bounds, n_grid, frac, must, fixed_first=()):
        """The linear programme over every row of A_ub, solved on a subset of its rows: every
        ``EXCHANGE_STRIDE``-th grid time, the extra times and the rows that bound the previous
        programme's optimum (``frac``: each grid time / T, to map them across T), then the full grid is
        evaluated (one matrix product) and the worst violated rows of each limit join the subset
        until no row is violated by more than ``EXCHANGE_TOL`` of its scale. A relaxation whose optimum
        satisfies every row is optimal for the full programme: the same z (to the solver's
        tolerance). An infeasible relaxation means the full programme is infeasible; any other
        failure falls back to the full programme. The last rows (the residual's, ``fixed_first``: those
        the first relaxation has) join whenever violated."""
        fixed_first = np.asarray(fixed_first, dtype=bool)
        blocks = (len(A_ub) - fixed_first.size) // n_grid
        n_rows = blocks * n_grid
        base = np.zeros(n_grid, dtype=bool)
        base[::EXCHANGE_STRIDE] = True
        base[[-1]] = True
        base |= must  # the extra times
        rows = np.r_[np.tile(base, blocks), fixed_first]
        b_s = A_ub.b / A_ub.scale  # the rows each of size 1 (better conditioned)
        if self._warm is not None:  # the rows that were active in the previous programme, at the same t / T
            for block, fr in self._warm:
                if block < blocks:
                    rows[block * n_grid + min(int(np.searchsorted(frac, fr)), n_grid - 1)] = True
        solver = _Relaxation(cost, _Scaled(A_ub), b_s, A_eq, b_eq, bounds, self.relaxations)
        for _ in range(50):
            res = solver.solve(rows)
            if res.status == 2:
                return res
            if res.status != 0 and fixed_first.size:  # the residual rows make it numerically hard (a tolerance
                return res  # far below the residuals at stake): no plan here, the full programme would stall too
            if res.status != 0:  # e.g. the iteration limit (a stalling relaxation): the full programme
                break
            slack = A_ub.product(res.x) / A_ub.scale - b_s
            bad = (slack > EXCHANGE_TOL) & ~rows  # (the subset's own rows hold to the solver's tolerance)
            if not bad.any():  # remember the rows that bound the optimum (the next T starts there)
                self._warm = [(int(i // n_grid), float(frac[i % n_grid]))
                              for i in np.flatnonzero(rows[:n_rows] & (slack[:n_rows] > -1e-9))]
                return res
            # per block, the local maxima of the violation and their neighbours
            v = np.where(bad, slack, -np.inf)[:n_rows].reshape(blocks, n_grid)
            left = np.pad(v, ((0, 0), (1, 0)), constant_values=-np.inf)[:, :-1]
            right = np.pad(v, ((0, 0), (0, 1)), constant_values=-np.inf)[:, 1:]
            peak = np.isfinite(v) & (v >= left) & (v >= right)
            peak = peak | np.pad(peak, ((0, 0), (1, 0)))[:, :-1] | np.pad(peak, ((0, 0), (0, 1)))[:, 1:]
            rows[:n_rows] |= peak.ravel()
            rows[n_rows:] |= bad[n_rows:]
        self.fallbacks += 1
        return scipy.optimize.linprog(cost, A_ub=A_ub.dense(), b_ub=A_ub.b, A_eq=A_eq, b_eq=b_eq, bounds=bounds,
                                      method="highs")

    def _near_limit(self, plan: ShapedPlan, names) -> np.ndarray:
        """Times on a grid NEAR_LIMIT_FINER x finer than the programme's where a violated quantity is within
        NEAR_LIMIT of its limit: the other peaks between grid points that would break the next check."""
        t = np.linspace(0.0, plan.T, NEAR_LIMIT_FINER * self.grid)
        qs = quantities(plan, names, self.limits.cart_mass)
        out = []
        for name in names:
            limit = getattr(self.limits, name)
            if isinstance(limit, tuple):
                continue
            out.append(t[np.abs(qs[name].evaluate(plan, t)) > (1 - NEAR_LIMIT) * limit])
        return np.concatenate(out) if out else np.zeros(0)

    def residual_report(self, plan: ShapedPlan) -> ResidualReport | None:
        """The spectrum formula's residual of ``plan`` at every check sample, every mode (None without a
        target): sum_k flat_k |U_w(omega_k)| |p_T - p_0| |A(omega_k)|, the P1 of a shaped plan factored."""
        if self.target is None:
            return None
        box = self.target.check
        if getattr(self, "_check_gain", None) is None:
            step = np.abs(flat_output_spectrum(self.step, box.omega.ravel(), STEP_SPECTRUM_SAMPLES))
            step = step.reshape(box.omega.shape)
            self._check_gain = box.flat * step * abs(self.end - self.start)
        A = np.abs(plan.spectrum_factor(box.omega.ravel())).reshape(box.omega.shape)
        modes = sorted({int(k) for k in np.flatnonzero(self.design_rows.any(axis=0))})
        return ResidualReport(self.target.tolerance, box.samples, (self._check_gain * A).sum(axis=1), modes,
                              len(self.design.samples))

    def _tighten(self, claim: ResidualReport) -> None:
        """A check sample above the tolerance joins the design; if every such sample already has rows (the
        polygon and the unconstrained modes' share were not enough), the residual budget shrinks."""
        have = {tuple(sorted(s.items())) for s in self.design.samples}
        over = [i for i, r in enumerate(claim.residuals) if r > claim.tolerance]
        new = [i for i in over if tuple(sorted(claim.samples[i].items())) not in have]
        if new:
            box, add = self.design, self.target.check.subset(new)
            self._set_design(BoxModes(box.samples + add.samples, np.vstack([box.omega, add.omega]),
                                      np.vstack([box.gain, add.gain]), np.vstack([box.flat, add.flat])))
        else:
            self.residual_shrink *= claim.tolerance / claim.worst * (1 - 1e-3)

    def plan(self, T: float, shrink: float = 1.0, extra=(), solved=None) -> tuple[float, ShapedPlan | None]:
        z, sol = solved if solved is not None else self._lp(T, shrink, extra)
        if sol is None:
            return z, None
        return z, ShapedPlan(self.beam, self.s, self.w, sol[0], sol[1], self.start, self.end, self.step,
                             table=self.table)

    def _shortest(self, hi: float, tol) -> tuple[float, tuple]:
        """(T, (z, weights)): the bracket [lo, hi] of the shortest T with z <= 1, narrowed to tol(hi), with
        the number of steps K chosen with T.

        z(T) falls roughly like a power of T, so the next duration is the root of log z linear in log T
        through the two latest finite values (a secant; bisection before there are two), nudged by a third
        of the resolution to the side that closes the bracket, and kept inside the bracket's middle 80 %.
        Once the bracket is within FREEZE_K of T, K is held (``fixed_K``): z(T) is then continuous (a change
        of K is a jump of z by up to 1 %, which would mislead the secant). (One step more, K + 1, is a finer
        spacing and can be feasible a little below: by less than the resolution, tests/test_fastest.py.)"""
        self.fixed_K = None
        lo = self.w * (1 + 1e-9)
        found = self._lp(hi)
        seen = [(hi, found[0])]
        while found[0] > 1.0:
            lo, hi = hi, 1.5 * hi  # (an infeasible duration is the bracket's lower end)
            if hi > 1e3:
                raise PlanError("no shaped plan up to 1000 s satisfies the limits" + (
                    f" and robust.tolerance = {self.target.tolerance:g} m" if self.target else ""))
            found = self._lp(hi)
            seen.append((hi, found[0]))
        toward_lo = False
        while hi - lo > tol(hi):
            width = hi - lo
            if self.fixed_K is None and width < FREEZE_K * hi and lo > self.w * (1 + 1e-9):
                self.fixed_K = self.natural_K(hi)
                lo, hi, found, seen = self._lower_end(lo, hi, found, max(width, tol(lo)))
                continue
            finite = [(T, z) for T, z in seen if math.isfinite(z) and z > 0]
            if len(finite) >= 2 and finite[-1][0] != finite[-2][0] and finite[-1][1] != finite[-2][1]:
                (Ta, za), (Tb, zb) = finite[-2:]
                self.slope = math.log(zb / za) / math.log(Tb / Ta)  # d log z / d log T
                est = math.exp(math.log(Tb) - math.log(zb) / self.slope)
                T = est - tol(hi) / 3 if toward_lo else est + tol(hi) / 3
                T = min(max(T, lo + 0.1 * width), hi - 0.1 * width)
            else:
                T = 0.5 * (lo + hi)
            got = self._lp(T)
            seen.append((T, got[0]))
            if got[0] <= 1.0:
                hi, found, toward_lo = T, got, True
            else:
                lo, toward_lo = T, False
        if self.fixed_K is None:
            self.fixed_K = self.natural_K(hi)
        return hi, found

    def _lower_end(self, lo: float, hi: float, found, step: float):
        """At the held K: (lo, hi, found, seen) with lo infeasible, stepping lo down by ``step`` from a
        feasible one (found: hi's programme)."""
        seen = [(hi, found[0])]
        while True:
            got = self._lp(lo)
            seen.append((lo, got[0]))
            if got[0] > 1.0:
                return lo, hi, found, seen
            hi, found, lo = lo, got, max(lo - step, self.w * (1 + 1e-9))

    def fastest(self, T_hi: float | None = None, rel_tol: float = 2e-4, abs_tol: float = 1e-4) -> ShapedResult:
        """Shortest T with z <= 1 on the grid (:meth:`_shortest`), then the exact continuous check. Where
        the check finds a violation between grid points, that time joins the constraints and the
        programme is solved again (an exchange step); if that is not enough, T grows by 0.2 %."""
        with np.errstate(over="ignore", invalid="ignore"):
            hi, solved = self._shortest(T_hi or 4.0 * self.w, lambda T: max(rel_tol * T, abs_tol))
            extra: list[float] = []
            shrink, failed_checks = 1.0, 0
            for _ in range(40):
                z, plan = self.plan(hi, shrink, extra, solved)
                solved = None
                if plan is None or z > 1.0:  # (the check's extra rows): T grows by what z's slope says
                    if plan is not None and self.slope < 0:
                        hi *= min(1.02, math.exp(-math.log(z) / self.slope) * (1 + 2e-5))
                    else:
                        hi *= 1.0 + min(0.02, max(0.0005, 0.5 * (z - 1.0)))
                    continue
                report = check(plan, self.limits)
                if report.ok:
                    claim = self.residual_report(plan)
                    if claim is None or claim.worst <= self.target.tolerance:
                        return ShapedResult(plan=plan, T=hi, report=report, lp_value=z, evaluations=self.evaluations,
                                            residual=claim)
                    self._tighten(claim)
                    continue
                failed_checks += 1
                if failed_checks % 6 == 0:  # narrow peaks the grid keeps missing: a finer grid
                    self.grid *= 2
                extra.extend(r.time for r in report.rows if not r.ok)
                extra.extend(self._near_limit(plan, [r.name for r in report.rows if not r.ok]))
                ratio = max((r.peak / r.limit for r in report.rows if not r.ok and not isinstance(r.limit, tuple)),
                            default=1.0)
                shrink /= max(1.0, ratio) * (1 + 1e-4)
        raise PlanError("the shaped plan violates its limits between grid points: increase the grid")


WIDTH_FACTORS = (0.8, 0.9, 1.0, 1.15, 1.3)  # the search's first widths, x default_width
#: the command line's widths, x default_width: T(w) rises steeply below a width that depends on the beam
#: (Problem 2 at s = 1.9: 2.58 s at w = 0.40, 1.254 s at 0.45; the uniform beam of bench_comparison: 2.04 s at
#: 0.45, 1.31 s at 0.53) and slowly above it, so the wider widths guard against landing below it
CLI_WIDTH_FACTORS = (1.15, 1.0, 1.3)  # (the middle first: a width that cannot beat it costs one programme)
TOLERANCE_FLOOR = 1e-6  # the least tolerance / potential residual the programme resolves (HiGHS: 1e-7 rows)
PRUNE_MARGIN = 1e-3  # without refine, a width must be feasible this far below the best T to be searched
GOLDEN_STEPS = 5  # golden-section steps on w around the best first width (0.236^... of the bracket)


def shaped_fastest(beam, start: float, end: float, limits: Limits, s_values=(1.6, 1.75, 1.9),
                   w_values=None, per_width: int = 32, gf=None, robust_frequencies=(), grid: int = 2500,
                   residual: ResidualTarget | None = None, refine: bool = False) -> ShapedResult:
    """The fastest shaped plan within every limit (``plan --fastest --family shaped``).

    The flat output is a superposition of K short Gevrey steps, p(t) = p_0 + (p_T - p_0) sum a_i
    U((t - t_i)/w) with sum a_i = 1, still an exact plan on the nominal beam; the weights come from a
    linear programme, T is bisected and the result checked with the continuous peaks. Each (s, w) is a
    full T search and the result's ``curve`` lists (s, w, K, T) of every design tried. Without
    ``refine`` a width whose programme is infeasible PRUNE_MARGIN below the best T so far is not searched
    further (T = inf in the curve); with it every width is searched, then GOLDEN_STEPS of golden-section
    search on w between the best width's neighbours. The claim: no width tried (nor any between the
    neighbours, if T(w) is unimodal there) gives a shorter T at the same s and spacing w / per_width.

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam.
    start, end : float
        Rest positions before and after the move (m).
    limits : flatbeam.Limits
        At least one limit.
    s_values : sequence of float
        The Gevrey orders of the short steps tried, each in (1, 2).
    w_values : sequence of float, optional
        The step widths w (s) tried for every s (default: ``default_width`` times WIDTH_FACTORS).
    per_width : int
        Steps per width: the spacing of the t_i is w / per_width.
    gf : GeneratingFunctions, optional
        Generating functions of ``beam`` computed before.
    robust_frequencies : sequence of float
        Angular frequencies (rad/s) where the flat output's spectrum is also zeroed (the zeros design of
        :class:`flatbeam.Robust`).
    grid : int
        Points of the linear programme's time grid.
    residual : ResidualTarget, optional
        The tolerance design: the residual bound over a box of beams (``flatbeam.fmu_planner.robust``).
    refine : bool
        Search the width (every width, then golden-section steps) instead of pruning.

    Returns
    -------
    ShapedResult
        ``plan`` (a ShapedPlan), ``T``, the feasibility ``report``, ``active``, ``curve`` and, for the
        tolerance design, ``residual`` (a ResidualReport: the claim over the check grid).

    Raises
    ------
    flatbeam.InputError
        No feasible shaped plan for any (s, w) (a ``PlanError``).
    """
    if gf is None:
        from flatbeam.symbolic.generating import generating_functions

        gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    if w_values is None:
        w0 = default_width(limits, end - start)
        w_values = tuple(round(w0 * f, 4) for f in WIDTH_FACTORS)
    tried: dict[tuple[float, float], ShapedResult | None] = {}
    pruned: list[tuple[float, float, int, float]] = []
    failures: list[str] = []

    def at(s, w, prune=False):
        if (s, w) not in tried:
            best = min((r.T for r in tried.values() if r is not None), default=None)  # a bracket to start from
            try:  # (a step plan whose series does not converge at this width, or no plan up to 1000 s)
                des = ShapedDesigner(beam, start, end, limits, s=s, w=w, per_width=per_width, gf=gf, grid=grid,
                                     robust_frequencies=robust_frequencies, residual=residual)
                if prune and best is not None and des._lp(best * (1 - PRUNE_MARGIN))[0] > 1.0:
                    pruned.append((s, w, des.last_K, math.inf))  # infeasible just below the best: not shorter
                    tried[s, w] = None
                    return math.inf
                tried[s, w] = des.fastest(T_hi=None if best is None else max(1.05 * best, 1.5 * w))
            except PlanError as exc:
                failures.append(str(exc))
                tried[s, w] = None
        return math.inf if tried[s, w] is None else tried[s, w].T

    for s in s_values:
        for w in w_values:
            at(float(s), float(w), prune=not refine)
    if refine:
        _refine_width(at, tried, sorted(float(w) for w in w_values))
    found = {k: r for k, r in tried.items() if r is not None}
    if not found:
        raise PlanError("no shaped plan satisfies the limits for the given s and w" + (f": {failures[-1]}" if failures
                                                                                      else ""))
    best = min(found.values(), key=lambda r: r.T)
    best.curve = sorted([(s, w, r.plan.weights.size, r.T) for (s, w), r in found.items()] + pruned)
    return best


def _refine_width(at, tried, widths) -> None:
    """Golden-section search on w between the neighbours of the best (s, w) tried so far, at its s."""
    s, w = min(tried, key=lambda k: at(*k))
    i = widths.index(w)
    a, b = widths[max(i - 1, 0)], widths[min(i + 1, len(widths) - 1)]
    g = (math.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    for _ in range(GOLDEN_STEPS if b > a else 0):
        if at(s, c) <= at(s, d):
            b, d = d, c
            c = b - g * (b - a)
        else:
            a, c = c, d
            d = a + g * (b - a)


def default_width(limits: Limits, distance: float) -> float:
    """A step width w for the move: 0.56 x the largest single-limit lower bound on the duration
    (D/v, 2 sqrt(D/a), (32 D/j)^(1/3)), rounded to 0.05 s; 0.45 s for Problem 2, the best of the
    widths tried there (0.35 ... 0.65 s at s = 1.6, 1.75, 1.9)."""
    D = abs(distance)
    bounds = [D / limits.velocity if limits.velocity else 0.0,
              2 * math.sqrt(D / limits.acceleration) if limits.acceleration else 0.0,
              (32 * D / limits.jerk) ** (1 / 3) if limits.jerk else 0.0]
    T0 = max(bounds)
    return max(0.05, round(0.56 * T0 * 20) / 20) if T0 > 0 else 0.5


def is_rest_to_rest(transfer: Transfer) -> bool:
    return isinstance(transfer.p0, Constant) and isinstance(transfer.pT, Constant)

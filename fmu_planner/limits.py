"""Drive and beam limits of a plan, checked on the continuous interval [0, T].

Every limited quantity is a series in the derivatives of the flat output p:

    cart position, velocity, acceleration, jerk:  f^(d) = sum_l c_l p^(2l+d),  d = 0..3
    clamp moment   EI(L) w_xx(L, t)        = sum_l M_l p^(2l),  M_l = sum_{j+k=l} Mg_k h_j'(L) - Mh_k g_j'(L)
    clamp shear    (EI w_xx)_x(L, t)       = sum_l V_l p^(2l),  V_l likewise with (EI g_k'')', (EI h_k'')'
    tip deflection w(0, t) - f(t)          = sum_l (h_l'(L) - c_l) p^(2l)
    drive force    M_cart f'' - clamp_shear (the cart's own inertia plus the load the beam puts on it)

(Mg_k = EI g_k''(L), the moment of g_k at the clamp.) The signs are the plant's (plant/model.py):
``clamp_shear`` = (EI w_xx)_x(L), and the cart pushes the beam with -clamp_shear, so the drive
must supply M_cart f'' - clamp_shear (rigid limit: (M_cart + beam + tip mass) f'').

The peak of each quantity over [0, T] is found by sampling and refining every local extremum
with the root of its time derivative (fmu_planner.peaks), i.e. the peak of the continuous signal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import mpmath
import numpy as np

from flatbeam.common.errors import PlanError
from flatbeam.symbolic.beam import load_toml, reject_unknown_keys
from flatbeam.symbolic.generating import GeneratingFunctions

from .peaks import Peaks, continuous_peaks, joint_peaks

LIMIT_KEYS = ("position", "velocity", "acceleration", "jerk", "clamp_moment", "clamp_shear", "tip_deflection",
              "force")
UNITS = {"position": "m", "velocity": "m/s", "acceleration": "m/s^2", "jerk": "m/s^3", "clamp_moment": "N m",
         "clamp_shear": "N", "tip_deflection": "m", "force": "N", "f": "m", "f'": "m/s", "f''": "m/s^2",
         "f'''": "m/s^3"}
CART_KEYS = ("mass",)
ACTIVE_MARGIN = 1e-3  # a limit is active (at its bound) when its margin is at most this share of it


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise PlanError(f"{name} = {value!r}: must be a finite number > 0")
    return float(value)


@dataclass
class Limits:
    """Absolute limits of a plan's drive and beam quantities (None: not limited).

    The fields are the keys of a config's ``[limits]`` table (and ``cart_mass`` its ``[cart] mass``);
    ``Limits.from_mapping(table, cart)`` reads them. :func:`flatbeam.check` compares a plan's
    continuous peaks with them, :func:`flatbeam.fastest` searches the shortest plan within them.

    Parameters
    ----------
    position : (float, float), optional
        [min, max] of the cart position f in m.
    velocity, acceleration, jerk : float, optional
        Bounds on ``|f'|`` (m/s), ``|f''|`` (m/s²) and ``|f^(3)|`` (m/s³).
    clamp_moment : float, optional
        Bound on ``|EI(L) w_xx(L, t)|`` in N m, the bending moment at the clamp.
    clamp_shear : float, optional
        Bound on ``|(EI w_xx)_x(L, t)|`` in N, the shear force at the clamp.
    tip_deflection : float, optional
        Bound on ``|w(0, t) - f(t)|`` in m, the tip relative to the cart.
    force : float, optional
        Bound on the drive force ``|M_cart f'' - clamp_shear|`` in N; needs ``cart_mass``.
    cart_mass : float, optional
        The cart's mass M_cart in kg (only for a ``force`` limit).

    Raises
    ------
    flatbeam.InputError
        A bound that is not a finite number > 0, a position range that is not [min, max] with
        min < max, or a force limit without a cart mass.
    """

    position: tuple[float, float] | None = None
    velocity: float | None = None
    acceleration: float | None = None
    jerk: float | None = None
    clamp_moment: float | None = None
    clamp_shear: float | None = None
    tip_deflection: float | None = None
    force: float | None = None
    cart_mass: float | None = None

    def __post_init__(self):
        for name in LIMIT_KEYS[1:]:
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, _positive(f"limits.{name}", value))
        if self.position is not None:
            pos = self.position
            ok = (isinstance(pos, (list, tuple)) and len(pos) == 2
                  and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in pos)
                  and pos[0] < pos[1])
            if not ok:
                raise PlanError(f"limits.position = {pos!r}: must be [min, max] with finite min < max (m)")
            self.position = (float(pos[0]), float(pos[1]))
        if self.cart_mass is not None:
            self.cart_mass = _positive("cart.mass", self.cart_mass)
        if self.force is not None and self.cart_mass is None:
            raise PlanError(f"limits.force = {self.force!r}: needs the cart's mass ([cart] mass = ... kg)")

    @classmethod
    def from_mapping(cls, table: dict, cart: dict | None = None) -> Limits:
        reject_unknown_keys(table, LIMIT_KEYS, "limits", PlanError)
        cart = cart or {}
        reject_unknown_keys(cart, CART_KEYS, "cart", PlanError)
        return cls(**table, cart_mass=cart.get("mass"))

    def items(self) -> list[tuple[str, float | tuple[float, float]]]:
        return [(name, getattr(self, name)) for name in LIMIT_KEYS if getattr(self, name) is not None]

    def __bool__(self) -> bool:
        return bool(self.items())

    def as_mapping(self) -> dict:
        return {name: (list(v) if isinstance(v, tuple) else v) for name, v in self.items()}


def load_limits(path: str | Path) -> Limits | None:
    """The [limits] (and [cart]) tables of a TOML file; None if there is no [limits] table."""
    return limits_from_tables(load_toml(path))


def limits_from_tables(data: dict) -> Limits | None:
    """The schema of [limits] and [cart] (a config's tables, parsed): None if there is no [limits] table."""
    if "limits" not in data:
        if "cart" in data:
            reject_unknown_keys(data["cart"], CART_KEYS, "cart", PlanError)
        return None
    return Limits.from_mapping(data["limits"], data.get("cart"))


# -- series of the limited quantities -----------------------------------------------------------

def clamp_boundary(gf: GeneratingFunctions):
    """(EI g_k'', (EI g_k'')', EI h_k'', (EI h_k'')') at x = L, k = 0..N, mpmath at gf.working_dps."""
    cached = getattr(gf, "_flatbeam_clamp_values", None)
    if cached is not None:
        return cached
    if getattr(gf, "clamp_values", None) is not None:  # carried to the clamp by the route itself (segmented beams)
        values = gf.clamp_values
    elif gf.closed is not None:  # exact: differentiate the closed forms, evaluate at adaptive precision
        form = gf.closed.form
        beam = gf.beam

        def d_dx(f):
            return f.derivative().scale(form.b)

        def moment(f):
            return d_dx(d_dx(f)).shift(form.p).scale(form.c)

        xiL = form.xi_of_x(Fraction(int(beam.L.p), int(beam.L.q)))
        out = []
        for fam in (gf.closed.g, gf.closed.h):
            mo = [moment(f) for f in fam]
            out.append([m.evaluate_adaptive(xiL, gf.working_dps) for m in mo])
            out.append([d_dx(m).evaluate_adaptive(xiL, gf.working_dps) for m in mo])
        values = (out[0], out[1], out[2], out[3])
    else:  # piecewise Taylor stepping at the working precision (float64 for a float-only callable)
        from flatbeam.symbolic.taylor import PrecisionUnavailable, taylor_generating_functions

        try:
            end = taylor_generating_functions(gf.beam, gf.N, dps=max(gf.working_dps, 20)).end
        except PrecisionUnavailable:
            end = taylor_generating_functions(gf.beam, gf.N).end
        with mpmath.workdps(gf.working_dps):
            conv = [[mpmath.mpf(end[k, row, col]) for k in range(gf.N + 1)] for col in (0, 1) for row in (2, 3)]
        values = tuple(conv)
    gf._flatbeam_clamp_values = values
    return values


def clamp_coefficients(gf: GeneratingFunctions) -> tuple[list, list]:
    """Series coefficients (mpmath) of the clamp moment EI w_xx(L, t) and shear (EI w_xx)_x(L, t)."""
    Mg, Vg, Mh, Vh = clamp_boundary(gf)
    with mpmath.workdps(gf.working_dps):
        M = [mpmath.fsum(Mg[k] * gf.dh_L[l - k] - Mh[k] * gf.dg_L[l - k] for k in range(l + 1))
             for l in range(gf.N + 1)]
        V = [mpmath.fsum(Vg[k] * gf.dh_L[l - k] - Vh[k] * gf.dg_L[l - k] for k in range(l + 1))
             for l in range(gf.N + 1)]
    return M, V


@dataclass
class Quantity:
    """q(t) = sum over terms (b, d) of sum_l b_l p^(2l+d)(t), b_l already scaled by T^(-2l)."""

    name: str
    terms: list[tuple[np.ndarray, int]]
    #: (name, cart_mass, coefficients, T) when :func:`quantities` made it: a plan with a faster route to the
    #: same series (ShapedPlan.quantity_values, a checked table) recognises its own quantities by it
    origin: tuple | None = field(default=None, repr=False, compare=False)

    def evaluate(self, plan, t, extra_derivative: int = 0) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        fast = getattr(plan, "quantity_values", None)
        if fast is not None:
            out = fast(self, t, extra_derivative)
            if out is not None:
                return out
        top = max(2 * (len(b) - 1) + d for b, d in self.terms) + extra_derivative
        P = plan.flat_output(t, top)
        out = np.zeros(t.size)
        for b, d in self.terms:
            k = d + extra_derivative
            out += (b[:, None] * P[k::2][: len(b)]).sum(axis=0) / plan.T**k
        return out


def _scaled(values, T: float, N: int) -> np.ndarray:
    with mpmath.workdps(30):
        T2 = mpmath.mpf(T) ** 2
        return np.array([float(values[l] / T2**l) for l in range(N + 1)])


def quantities(plan, names, cart_mass: float | None = None) -> dict[str, Quantity]:
    """The series of the named quantities for a MotionPlan (or any plan with flat_output, N, T, coefficients);
    ``cart_mass`` (kg) is needed for the drive force only."""
    co = plan.coefficients
    N, T = plan.N, plan.T
    c = _scaled(co.input, T, N)
    out = {}
    need_clamp = any(n in ("clamp_moment", "clamp_shear", "force") for n in names)
    if need_clamp:
        M, V = clamp_coefficients(co.gf)
        moment, shear = _scaled(M, T, N), _scaled(V, T, N)
    for name in names:
        if name in ("position", "f"):
            out[name] = Quantity(name, [(c, 0)])
        elif name in ("velocity", "f'"):
            out[name] = Quantity(name, [(c, 1)])
        elif name in ("acceleration", "f''"):
            out[name] = Quantity(name, [(c, 2)])
        elif name in ("jerk", "f'''"):
            out[name] = Quantity(name, [(c, 3)])
        elif name == "clamp_moment":
            out[name] = Quantity(name, [(moment, 0)])
        elif name == "clamp_shear":
            out[name] = Quantity(name, [(shear, 0)])
        elif name == "tip_deflection":
            out[name] = Quantity(name, [(_scaled(co.tip, T, N) - c, 0)])
        elif name == "force":
            if cart_mass is None:
                raise PlanError("limits.force: needs the cart's mass, a [cart] table with mass = ... (kg)")
            out[name] = Quantity(name, [(cart_mass * c, 2), (-shear, 0)])
        else:
            raise PlanError(f"quantity {name!r}: must be one of {', '.join(LIMIT_KEYS)}")
        out[name].origin = (name, cart_mass if name == "force" else None, co, T)
    return out


def sample_points(plan) -> np.ndarray:
    """Times where the plan's flat output changes fast (a sharp Gevrey step): sampled besides the grid."""
    own = getattr(plan, "sample_points", None)
    if callable(own):
        return own()
    from .gevrey import GevreyStep

    return GevreyStep(1.0, plan.transfer.s).transition_points() * plan.T


def quantity_peaks(plan, quantity: Quantity, samples: int = 4001) -> Peaks:
    return continuous_peaks(lambda t: quantity.evaluate(plan, t), 0.0, plan.T,
                            dfun=lambda t: quantity.evaluate(plan, t, 1), samples=samples,
                            extra=sample_points(plan))


def signal_peaks(plan, samples: int = 4001) -> dict[str, Peaks]:
    """Continuous peaks of f, f', f'', f''' over [0, T]."""
    return peaks_of(plan, quantities(plan, ("f", "f'", "f''", "f'''")), samples)


def _joint_evaluator(plan, qs: list[Quantity]):
    """t, n -> (len(qs), n, t.size): the quantities and their first n - 1 derivatives from ONE
    flat-output call (the arithmetic of Quantity.evaluate, term by term)."""
    def evaluate(t, n):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        top = max(2 * (len(b) - 1) + d for q in qs for b, d in q.terms) + n - 1
        P = plan.flat_output(t, top)
        out = np.zeros((len(qs), n, t.size))
        for i, q in enumerate(qs):
            for e in range(n):
                for b, d in q.terms:
                    k = d + e
                    out[i, e] += (b[:, None] * P[k::2][: len(b)]).sum(axis=0) / plan.T**k
        return out
    return evaluate


def values_of(plan, qs: list[Quantity], t, n: int = 1) -> np.ndarray:
    """(len(qs), n, t.size): the quantities and their first n - 1 time derivatives at t, every one from
    the same flat-output call (the plan's own route, e.g. a ShapedPlan's table, where it has one)."""
    if getattr(plan, "quantity_values", None) is not None:
        return np.array([[q.evaluate(plan, t, e) for e in range(n)] for q in qs])
    return _joint_evaluator(plan, qs)(t, n)


def peaks_of(plan, qs: dict[str, Quantity], samples: int = 4001) -> dict[str, Peaks]:
    """Continuous peaks of several quantities of one plan. A plan evaluated by its series: sampled and
    refined together (fmu_planner.peaks.joint_peaks, one flat-output call per step for all of them); a
    plan with its own evaluation (a ShapedPlan's table): one :func:`quantity_peaks` each."""
    if getattr(plan, "quantity_values", None) is not None or not qs:
        return {name: quantity_peaks(plan, q, samples) for name, q in qs.items()}
    names = list(qs)
    found = joint_peaks(_joint_evaluator(plan, [qs[n] for n in names]), len(names), 0.0, plan.T, samples=samples,
                        extra=sample_points(plan))
    return dict(zip(names, found))


# -- feasibility ---------------------------------------------------------------------------------

@dataclass
class Row:
    name: str
    peak: float  # the peak of |q| (for position: the extreme on the side that is checked)
    time: float
    limit: float | tuple[float, float]
    margin: float  # limit - peak in the quantity's unit (negative: violated)
    ok: bool


@dataclass
class Feasibility:
    rows: list[Row]
    peaks: dict[str, Peaks] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.rows)

    @property
    def violated(self) -> list[str]:
        return [r.name for r in self.rows if not r.ok]

    def relative_margin(self) -> dict[str, float]:
        """margin / limit per limited quantity (position: relative to the stroke)."""
        out = {}
        for r in self.rows:
            scale = (r.limit[1] - r.limit[0]) if isinstance(r.limit, tuple) else r.limit
            out[r.name] = r.margin / scale
        return out

    def active(self, tol: float = 0.01) -> list[str]:
        """The quantities whose relative margin is below tol (the constraints that bind)."""
        return [name for name, m in self.relative_margin().items() if m <= tol]


def check(plan, limits: Limits, samples: int = 4001) -> Feasibility:
    """The continuous peak of every limited quantity of the plan against its limit.

    Each quantity is a series in the flat output's derivatives, sampled on ``samples`` points and
    every local extremum refined with the root of its time derivative: the peak over the continuous
    interval [0, T], not of a grid.

    Parameters
    ----------
    plan : flatbeam.MotionPlan
        The plan (or a shaped or robust plan of ``flatbeam.fmu_planner``).
    limits : flatbeam.Limits
        The limits; quantities without a limit are not evaluated.
    samples : int
        Grid points on [0, T] before the refinement.

    Returns
    -------
    flatbeam.fmu_planner.limits.Feasibility
        One row per limit (peak, its time, the limit, the margin, ok); ``.ok`` is True when every
        limit holds, ``.violated`` names the others.
    """
    names = [name for name, _ in limits.items()]
    qs = quantities(plan, names, limits.cart_mass)
    found = peaks_of(plan, qs, samples)
    rows, peaks = [], {}
    for name, limit in limits.items():
        pk = found[name]
        peaks[name] = pk
        if name == "position":
            lo, hi = limit
            low_margin, high_margin = pk.min - lo, hi - pk.max
            if low_margin < high_margin:
                rows.append(Row(name, pk.min, pk.t_min, limit, low_margin, low_margin >= 0))
            else:
                rows.append(Row(name, pk.max, pk.t_max, limit, high_margin, high_margin >= 0))
        else:
            margin = limit - pk.peak
            rows.append(Row(name, pk.peak, pk.t_peak, limit, margin, margin >= 0))
    return Feasibility(rows, peaks)


def format_peaks(peaks: dict[str, Peaks]) -> str:
    lines = [f"  {'signal':<8}{'max':>13}{'at t [s]':>11}{'min':>13}{'at t [s]':>11}  unit"]
    for name, pk in peaks.items():
        # a space before each number keeps the columns apart even when one needs all 13 places
        lines.append(f"  {name:<8} {pk.max:>12.6g} {pk.t_max:>10.5f} {pk.min:>12.6g} {pk.t_min:>10.5f}  {UNITS[name]}")
    return "\n".join(lines)


def format_table(report: Feasibility) -> str:
    """The feasibility table: peak of the continuous signal, its time, the limit, the margin."""
    lines = [f"  {'quantity':<15}{'peak':>13}{'at t [s]':>11}{'limit':>22}{'margin':>13}{'margin %':>10}  unit"]
    rel = report.relative_margin()
    for r in report.rows:
        limit = f"[{r.limit[0]:.6g}, {r.limit[1]:.6g}]" if isinstance(r.limit, tuple) else f"{r.limit:.6g}"
        mark = "" if r.ok else "  VIOLATED"
        lines.append(f"  {r.name:<15}{r.peak:>13.6g}{r.time:>11.5f}{limit:>22}{r.margin:>13.4g}"
                     f"{100 * rel[r.name]:>9.2f}%  {UNITS[r.name]}{mark}")
    lines.append("  all limits hold" if report.ok else f"  violated: {', '.join(report.violated)}")
    return "\n".join(lines)

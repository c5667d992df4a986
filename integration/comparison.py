"""What a machine builder would otherwise use, against the flat plans: Ruckig and input shapers.

- Ruckig (PyPI ``ruckig``, optional extra ``compare``): the time-optimal jerk-limited trajectory
  within velocity, acceleration and jerk limits (a lower bound on the duration of any trajectory
  within those limits), alone and followed by an input shaper (integration.shapers: ZV, ZVD, ZVDD,
  MZV, EI, 2-hump EI on the beam's first mode, SI over a band). A shaped trajectory is a convex
  combination of shifted copies, so it keeps the limits.
- The residual of any cart motion: max |tip - end position| after its duration T, on a Hermite
  finite-element plant (plant.HermiteBeam, default n = 50) driven from rest (plant.simulate).
- Model error: the same trajectories on plants whose tip mass (or another parameter) is off.

``comparison_figures(out_dir)`` draws the trajectories (f and tip) of Ruckig, Ruckig + ZVD and the
fastest flat plan, and the residual against the tip-mass error, for Problem 2's move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flatbeam.common.checks import positive
from flatbeam.fmu_planner.robust import perturbed
from flatbeam.plant import HermiteBeam, simulate
from flatbeam.plant.simulate import evaluate_cart, initial_state, quintic_coefficients

from . import shapers
from .shapers import Shaper

MASS_FACTORS = (0.90, 0.95, 1.00, 1.05, 1.10)


def _ruckig():
    try:
        import ruckig
    except ImportError as exc:  # an optional extra
        raise ImportError("the comparison needs Ruckig: pip install 'flatbeam[compare]' (PyPI ruckig)") from exc
    return ruckig


class RuckigCart:
    """The time-optimal jerk-limited rest-to-rest move (Ruckig); callable t -> (f, f', f'')."""

    def __init__(self, start: float, end: float, velocity: float, acceleration: float, jerk: float):
        rk = _ruckig()
        otg, inp = rk.Ruckig(1), rk.InputParameter(1)
        inp.current_position, inp.target_position = [float(start)], [float(end)]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [velocity], [acceleration], [jerk]
        self.trajectory = rk.Trajectory(1)
        result = otg.calculate(inp, self.trajectory)
        if result not in (rk.Result.Working, rk.Result.Finished):
            raise RuntimeError(f"Ruckig could not plan the move: {result}")
        self.duration = float(self.trajectory.duration)
        self.start, self.end = float(start), float(end)

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((3, t.size))
        for k, tk in enumerate(np.clip(t, 0.0, self.duration)):
            p, v, a = self.trajectory.at_time(float(tk))
            out[:, k] = p[0], v[0], a[0]
        out[1:, (t <= 0) | (t >= self.duration)] = 0.0
        return out[0], out[1], out[2]


class ShapedCart:
    """A cart motion convolved with an input shaper: sum_i A_i cart(t - t_i).

    ``kind``: a name of integration.shapers.SHAPERS (tuned to ``omega``) or a Shaper (omega unused)."""

    def __init__(self, cart, kind, omega: float | None = None):
        shaper = kind if isinstance(kind, Shaper) else shapers.shaper(kind, omega)
        self.cart, self.kind, self.shaper = cart, shaper.name, shaper
        self.omega = None if omega is None else float(omega)
        self.amplitudes, self.delays = shaper.amplitudes, shaper.times
        self.duration = cart.duration + shaper.duration

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        total = [np.zeros(t.size) for _ in range(3)]
        for a, d in zip(self.amplitudes, self.delays):
            for acc, v in zip(total, self.cart(np.maximum(t - d, 0.0))):
                acc += a * v
        return tuple(total)


class PlanCart:
    """A planner's MotionPlan as t -> (f, f', f'')."""

    def __init__(self, plan):
        self.plan, self.duration = plan, plan.T

    def __call__(self, t):
        s = self.plan.signals(np.atleast_1d(t))
        return s.f, s.f_dot, s.f_ddot


def residual(model, cart, end: float, after: float = 2.0, dt: float = 2e-4) -> float:
    """max |tip - end| for t > T on the plant model, the beam starting at rest at cart(0)."""
    return residuals([model], cart, end, after, dt)[0]


def residual_dense(model, cart, end: float, after: float = 2.0, dt: float = 2e-4) -> float:
    """The same through plant.simulate (every output, a Python loop over the steps): the reference
    that tests/test_comparison.py holds :func:`residuals` against."""
    T = cart.duration
    result = simulate(model, cart, T + after, dt)
    later = result.t > T + 1e-12
    return float(np.max(np.abs(result.tip[later] - end)))


_CART_CHUNK = 256  # times per evaluation of a cart


def cart_on_grid(cart, t: np.ndarray):
    """(f, f', f'') of a cart of this module on the grid t, evaluated only up to (just past) its duration:
    every cart here (RuckigCart, ShapedCart, PlanCart) clamps its time (each shifted copy's, for a
    ShapedCart) to [0, duration], so past the duration (by more than the rounding of the shifts) every
    value is the last one. Evaluated in chunks of _CART_CHUNK times; the values agree with one
    evaluation of the whole grid to the last bit or one rounding of the largest value (a plan's sums
    over its terms are blocked by numpy by array length; tests/test_comparison.py)."""
    T = getattr(cart, "duration", None)
    if not isinstance(cart, (RuckigCart, ShapedCart, PlanCart)) or T is None:
        return evaluate_cart(cart, t, float(t[-1]))
    inside = int(np.searchsorted(t, T * (1 + 1e-9) + 1e-12, side="right"))
    if inside >= t.size - 1:
        return evaluate_cart(cart, t, float(t[-1]))
    times = np.append(t[:inside], t[-1])
    # in chunks: a plan's evaluation holds (derivative orders x steps x times) temporaries, which at
    # full length cost more in page faults than in arithmetic; each time's value is its own
    parts = [evaluate_cart(cart, times[i:i + _CART_CHUNK], float(t[-1])) for i in range(0, times.size, _CART_CHUNK)]
    f, f_t, f_tt = (np.concatenate([p[k] for p in parts]) for k in range(3))
    return tuple(np.concatenate([v[:inside], np.full(t.size - inside, v[-1])]) for v in (f, f_t, f_tt))


_BLOCK = 256  # steps propagated at once: (modes, block) complex arrays that stay in the cache


def step_responses(omega: np.ndarray, dt: float) -> np.ndarray:
    """plant.simulate's G_(k,p) (the response, as omega eta + i eta', to the forcing s^p over one step,
    p = 0..3) without its matrix exponential: G_(k,p) = dt p! i phi_(p+1)(-i omega_k dt) with the
    phi-functions phi_j(z) = sum_m z^m / (m + j)! (for A = omega [[0, 1], [-1, 0]], f(A dt) e_2 =
    (Im f(i x), Re f(i x))). Taylor series for |x| < 4 (terms below 4^m/m!, no cancellation to speak
    of), else the recurrence phi_j = (phi_(j-1) - 1/(j-1)!)/z from e^z (each step divides errors by |z|)."""
    x = np.asarray(omega, dtype=float) * dt
    z = -1j * x
    phi = np.empty((x.size, 5), dtype=complex)  # phi_0 .. phi_4
    small = np.abs(x) < 4.0
    zs = z[small]
    for j in range(5):
        term = np.full(zs.shape, 1.0 / math.factorial(j), dtype=complex)
        total = term.copy()
        for m in range(1, 60):  # 4^60 / 60! < 1e-45
            term = term * zs / (m + j)
            total += term
        phi[small, j] = total
    zl = z[~small]
    phi[~small, 0] = np.exp(zl)
    for j in range(1, 5):
        phi[~small, j] = (phi[~small, j - 1] - 1.0 / math.factorial(j - 1)) / zl
    return 1j * dt * phi[:, 1:] * np.array([1.0, 1.0, 2.0, 6.0])


def tip_series(model, f: np.ndarray, f_t: np.ndarray, f_tt: np.ndarray, step: float, first: int = 0) -> np.ndarray:
    """The tip at t_j = j step, j >= first, of plant.simulate's exact modal propagation from rest at f[0]
    (its quintic Hermite cart, its initial state), vectorised over the steps instead of a Python loop:
    z_(j+k) = R^k (z_j + sum_(i<k) R^-(i+1) load_(j+i)), R = exp(-i omega step), in blocks of _BLOCK
    steps (|R| = 1: the powers are exact rotations, R^-1 = conj R). Before ``first`` only the state is
    carried; a block without load (the cart at rest) is a rotation. Agrees with plant.simulate to
    rounding (tests/test_comparison.py)."""
    q0, q0_t = initial_state(model, None, None, f[0], f_t[0])
    omega, phi = model.modes
    M = model.M
    z = omega * (phi.T @ (M @ (q0 - model.r * f[0]))) + 1j * (phi.T @ (M @ (q0_t - model.r * f_t[0])))
    forcing = step_responses(omega, step) * (phi.T @ model.relative_load)[:, None]  # (modes, 4)
    coef = quintic_coefficients(f[:-1], f_t[:-1], f_tt[:-1], f[1:], f_t[1:], f_tt[1:], step)
    cubic = np.array([2 * coef[2], 6 * coef[3], 12 * coef[4], 20 * coef[5]]) / step**2
    out = model.outputs["tip"]
    modal = out.c @ phi / omega
    n_steps = f.size - 1
    first = min(max(int(first), 0), n_steps)
    powers = np.exp(-1j * np.outer(omega, step * np.arange(1, min(_BLOCK, n_steps) + 1)))  # R^k, k = 1..block
    tip = np.empty(n_steps + 1 - first)
    if first == 0:
        tip[0] = modal @ z.real
    bounds = [*range(0, first, _BLOCK), *range(first, n_steps, _BLOCK), n_steps]
    for start, stop in zip(bounds[:-1], bounds[1:]):
        m = stop - start
        P = powers[:, :m]
        if not cubic[:, start:stop].any():  # no load: a free rotation of every mode
            if stop > first:
                tip[start + 1 - first:stop + 1 - first] = modal @ (P * z[:, None]).real
            z = P[:, -1] * z
            continue
        weighted = P.conj() * (forcing @ cubic[:, start:stop])  # R^-(i+1) load_i
        if stop <= first:  # only the state at the end of the block is needed
            z = P[:, -1] * (z + weighted.sum(axis=1))
            continue
        states = P * (z[:, None] + np.cumsum(weighted, axis=1))
        tip[start + 1 - first:stop + 1 - first] = modal @ states.real
        z = states[:, -1]
    tip += f[first:] * (out.c @ model.r + out.d0) + f_tt[first:] * out.d2  # as plant.simulate adds them
    return tip


def residuals(models, cart, end: float, after: float = 2.0, dt: float = 2e-4) -> list[float]:
    """:func:`residual_dense` of one cart on several plants: the cart is evaluated once (and only up to
    its duration), and each plant's tip comes from :func:`tip_series` (no per-step Python loop)."""
    T = cart.duration
    t_end = positive("t_end", T + after, unit="seconds")
    dt = positive("dt", dt, unit="seconds")
    n_steps = max(1, math.ceil(t_end / dt - 1e-9))  # the grid of plant.simulate
    step = t_end / n_steps
    t = np.linspace(0.0, t_end, n_steps + 1)
    f, f_t, f_tt = cart_on_grid(cart, t)
    first = int(np.searchsorted(t, T + 1e-12, side="right"))  # t[first:] > T + 1e-12
    return [float(np.max(np.abs(tip_series(model, f, f_t, f_tt, step, first) - end))) for model in models]


def first_mode(beam, n: int = 50) -> float:
    return float(HermiteBeam(beam, n).modes[0][0])


@dataclass
class Comparison:
    """Durations and residuals of several trajectories, nominal and under a parameter error."""

    labels: list[str]
    durations: dict[str, float]
    residuals: dict[str, float]
    parameter: str = "m"
    factors: tuple = MASS_FACTORS
    perturbed: dict[str, list[float]] = field(default_factory=dict)  # label -> residual per factor

    def duration_table(self, reference: str | None = None) -> str:
        ref = self.durations.get(reference) if reference else None
        width = max(44, max(len(lab) for lab in self.labels) + 2)
        lines = [f"  {'trajectory':<{width}}{'duration [s]':>13}{'x Ruckig':>10}{'residual after T [m]':>22}"]
        for lab in self.labels:
            ratio = f"{self.durations[lab] / ref:>10.3f}" if ref else f"{'':>10}"
            lines.append(f"  {lab:<{width}}{self.durations[lab]:>13.4f}{ratio}{self.residuals[lab]:>22.2e}")
        return "\n".join(lines)

    def error_table(self) -> str:
        """One row per trajectory: the residual at each parameter factor and the worst of them."""
        width = max(len(lab) for lab in self.labels) + 2
        head = f"  {'trajectory  /  ' + self.parameter + ' factor':<{width}}" + "".join(
            f"{'x ' + format(f, '.2f'):>10}" for f in self.factors) + f"{'worst':>10}"
        lines = [head]
        for lab in self.labels:
            vals = self.perturbed[lab]
            lines.append(f"  {lab:<{width}}" + "".join(f"{v:>10.2e}" for v in vals) + f"{max(vals):>10.2e}")
        return "\n".join(lines)


def compare(beam, end: float, carts: dict, n: int = 50, parameter: str = "m", factors=MASS_FACTORS,
            dt: float = 2e-4, after: float = 2.0) -> Comparison:
    """Residuals of each cart motion on the nominal FE plant and on plants with ``parameter`` scaled."""
    nominal = HermiteBeam(beam, n)
    models = {f: (nominal if f == 1.0 else HermiteBeam(perturbed(beam, **{parameter: f}), n)) for f in factors}
    out = Comparison(labels=list(carts), durations={}, residuals={}, parameter=parameter, factors=tuple(factors))
    plants = [nominal, *(models[f] for f in factors if f != 1.0)]
    for label, cart in carts.items():
        out.durations[label] = cart.duration
        nominal_residual, *others = residuals(plants, cart, end, after, dt)
        out.residuals[label] = nominal_residual
        others = iter(others)
        out.perturbed[label] = [nominal_residual if f == 1.0 else next(others) for f in factors]
    return out


def baseline_carts(beam, start: float, end: float, velocity: float, acceleration: float, jerk: float,
                   n: int = 50, kinds=("ZV", "ZVD"), band: tuple[float, float] | None = None) -> dict:
    """Ruckig, and Ruckig + each shaper of ``kinds`` (integration.shapers) on the first mode of the
    n-element plant; with ``band`` (rad/s) also Ruckig + SI over it."""
    rk = RuckigCart(start, end, velocity, acceleration, jerk)
    omega = first_mode(beam, n)
    out = {"Ruckig (time-optimal, jerk-limited)": rk}
    for kind in kinds:
        out[f"Ruckig + {kind} (mode 1)"] = ShapedCart(rk, kind, omega)
    if band is not None:
        out[f"Ruckig + SI ({band[0]:.4g}..{band[1]:.4g} rad/s)"] = ShapedCart(rk, shapers.si(*band))
    return out


def box_residuals(beam, carts: dict, end: float, samples, n: int = 50, dt: float = 5e-4,
                  after: float = 2.0) -> dict[str, np.ndarray]:
    """Residual of each cart on the FE plant of every sample of a box (factors as fmu_planner.robust.perturbed
    takes them) over ``after`` s after its duration: {label: residuals in the samples' order}."""
    models = [HermiteBeam(perturbed(beam, **sample), n) for sample in samples]
    return {label: np.array(residuals(models, cart, end, after=after, dt=dt)) for label, cart in carts.items()}


def residual_vs_parameter(beam, carts: dict, end: float, parameter: str = "m", factors=None, n: int = 50,
                          dt: float = 2e-4) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    factors = np.linspace(0.85, 1.15, 13) if factors is None else np.asarray(factors, dtype=float)
    comp = compare(beam, end, carts, n=n, parameter=parameter, factors=tuple(float(f) for f in factors), dt=dt)
    return factors, {lab: np.array(v) for lab, v in comp.perturbed.items()}


def fastest_shaped(beam, start: float, end: float, limits, s: float, w: float, cache=None, gf=None):
    """(T, ShapedPlan) of ``ShapedDesigner(beam, start, end, limits, s=s, w=w).fastest()`` (a bisection
    over linear programmes and exact peak checks: most of the comparison's cost), remembered in the
    build cache ``cache`` (default $FLATBEAM_BUILD_CACHE; "off" disables it) by fmu_planner.remembered;
    a hit rebuilds the same plan from its exact shifts and weights (tests/test_comparison.py).
    gf: the beam's generating functions for N = AUTO_N_MAX at 30 digits, if the caller has them
    (what ShapedDesigner computes itself otherwise)."""
    from flatbeam.fmu_planner.planner import Transfer, make_plan
    from flatbeam.fmu_planner.remembered import recall, remember
    from flatbeam.fmu_planner.shaped import ShapedDesigner, ShapedPlan

    symbolic = beam.rho.expr is not None and beam.EI.expr is not None  # a callable profile has no content key
    parts = [beam.describe(), float(start).hex(), float(end).hex(),
             *(f"{name}={value!r}" for name, value in sorted(vars(limits).items())), float(s).hex(), float(w).hex()]
    data = recall("shaped-plan-1", parts, cache) if symbolic else None
    if data is not None:
        try:
            T = float.fromhex(data["T"])
            shifts = np.array([float.fromhex(v) for v in data["shifts"]])
            weights = np.array([float.fromhex(v) for v in data["weights"]])
        except (ValueError, KeyError, TypeError):  # a damaged entry only costs the optimisation
            pass
        else:
            step = make_plan(beam, Transfer(T=w, s=s, N="auto", start=0.0, end=1.0), gf=gf)
            return T, ShapedPlan(beam, s, w, shifts, weights, start, end, step)
    result = ShapedDesigner(beam, start, end, limits, s=s, w=w, gf=gf).fastest()
    if symbolic:
        plan = result.plan
        remember("shaped-plan-1", parts, {"T": float(result.T).hex(), "shifts": [float(v).hex() for v in plan.shifts],
                                          "weights": [float(v).hex() for v in plan.weights]}, cache)
    return result.T, result.plan


def _place(fig, column: list) -> None:
    """The margins fig.tight_layout() gives these figures (0.15 in pad, the top axes' title, the x tick
    labels and label below, 0.2 in between the rows), with only the data-dependent part measured: the y
    tick labels and label left of the axes (one pass; tight_layout lays out every decoration, then the
    draw does it again)."""
    from .plots import left_decoration

    renderer = fig.canvas.get_renderer()
    W, H = fig.get_size_inches()
    pad, top, bottom, gap = 0.15, 0.364, 0.585, 0.198
    left = pad + max(left_decoration(ax, renderer) for ax in column)
    rows_h = (H - top - bottom - (len(column) - 1) * gap) / len(column)
    fig.subplots_adjust(left=left / W, right=1 - pad / W, top=1 - top / H, bottom=bottom / H, hspace=gap / rows_h)


def comparison_figures(out_dir, n: int = 50, gf=None) -> list[Path]:
    """Two PNGs for Problem 2's move within the peaks of the paper's plan (T = 3, s = 1.5):
    f and tip of Ruckig, Ruckig + ZVD and the fastest flat plan; residual against tip-mass error.
    gf: Problem 2's beam's generating functions (N = AUTO_N_MAX, 30 digits), if the caller has them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flatbeam.fmu_planner.limits import Limits, signal_peaks
    from flatbeam.fmu_planner.planner import AUTO_N_MAX, make_plan, problem
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    beam, transfer = problem(2)
    pk = signal_peaks(make_plan(beam, transfer))
    lim = Limits(velocity=pk["f'"].peak, acceleration=pk["f''"].peak, jerk=pk["f'''"].peak)
    start, end = 0.4, 0.0
    base = baseline_carts(beam, start, end, lim.velocity, lim.acceleration, lim.jerk, n)
    if gf is not None and (gf.beam.describe() != beam.describe() or gf.N != AUTO_N_MAX or gf.digits != 30):
        gf = None
    fast_T, fast_plan = fastest_shaped(beam, start, end, lim, s=1.9, w=0.45, gf=gf)
    carts = {"Ruckig": base["Ruckig (time-optimal, jerk-limited)"], "Ruckig + ZVD": base["Ruckig + ZVD (mode 1)"],
             f"fastest flat (shaped, T = {fast_T:.3f} s)": PlanCart(fast_plan)}
    model = HermiteBeam(beam, n)
    paths = []
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)  # 1000 px at 100 dpi, as plots.py
    t = np.linspace(0.0, 3.0, 3001)  # plant.simulate's grid for t_end = 3 s, dt = 1 ms
    for label, cart in carts.items():
        f, f_t, f_tt = cart_on_grid(cart, t)
        ax1.plot(t, f, label=label)
        ax2.plot(t, tip_series(model, f, f_t, f_tt, t[1]) - end, label=label)
    ax1.set_ylabel("cart f [m]")
    ax2.set_ylabel("tip w(0,t) - end [m]")
    ax2.set_xlabel("t [s]")
    ax1.legend(fontsize=9, loc="upper right")
    ax1.set_title("Problem 2 move within the same v, a, j limits (Hermite FE plant)")
    _place(fig, [ax1, ax2])
    paths.append(out_dir / "comparison_trajectories.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    factors, res = residual_vs_parameter(beam, carts, end, "m", np.linspace(0.9, 1.1, 9), n)
    fig, ax = plt.subplots(figsize=(10, 4.5))
    for label, r in res.items():
        ax.semilogy(factors, np.maximum(r, 1e-12), "o-", label=label)
    ax.set_xlabel("plant tip mass / nominal")
    ax.set_ylabel("residual after T [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=9)
    ax.set_title("Residual after the move against tip-mass error (plans for the nominal beam, Hermite FE plant)")
    _place(fig, [ax])
    paths.append(out_dir / "comparison_mass_error.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


# -- robustness of one plan ------------------------------------------------------------------------

def plan_residual(plan, model, after: float = 2.0, dt: float = 1e-3) -> float:
    """Residual of a rest-to-rest plan on a (perhaps perturbed) plant, from rest at f(0)."""
    end = float(plan.signals(np.array([plan.T])).f[0])
    return residual(model, PlanCart(plan), end, after, dt)


def plan_residuals(plan, models, after: float = 2.0, dt: float = 1e-3) -> list[float]:
    """:func:`plan_residual` on several plants, the plan evaluated once."""
    end = float(plan.signals(np.array([plan.T])).f[0])
    return residuals(models, PlanCart(plan), end, after, dt)


def robustness_table(plan, parameters, factors, n: int = 50, dt: float = 1e-3) -> dict[str, np.ndarray]:
    """Residual after T with one plant parameter scaled by each factor: {parameter: residuals}."""
    return {p: np.array(plan_residuals(plan, [HermiteBeam(perturbed(plan.beam, **{p: float(f)}), n) for f in factors],
                                       dt=dt)) for p in parameters}


def robustness_map(plan, P: str, Q: str, p_factors, q_factors, n: int = 50, dt: float = 1e-3) -> np.ndarray:
    """Residual with two parameters scaled: shape (len(p_factors), len(q_factors))."""
    if P == Q:
        from flatbeam.common.errors import InputError

        raise InputError(f"--map {P} {Q}: needs two different parameters")
    models = [HermiteBeam(perturbed(plan.beam, **{P: float(a), Q: float(b)}), n) for a in p_factors for b in q_factors]
    return np.array(plan_residuals(plan, models, dt=dt)).reshape(len(p_factors), len(q_factors))


def robustness_figure(path, factors, table: dict, mapping=None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 2 if mapping is not None else 1
    fig, axes = plt.subplots(1, cols, figsize=(6 * cols, 4.2))
    axes = np.atleast_1d(axes)
    for p, r in table.items():
        axes[0].semilogy(factors, np.maximum(r, 1e-13), "o-", label=p)
    axes[0].set_xlabel("plant parameter / plan's value")
    axes[0].set_ylabel("residual after T [m]")
    axes[0].grid(True, which="both", alpha=0.3)
    axes[0].legend()
    if mapping is not None:
        (P, Q), f, grid = mapping
        im = axes[1].pcolormesh(f, f, np.log10(np.maximum(grid, 1e-13)), shading="nearest")
        axes[1].set_xlabel(f"{Q} factor")
        axes[1].set_ylabel(f"{P} factor")
        fig.colorbar(im, ax=axes[1], label="log10 residual [m]")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

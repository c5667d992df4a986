"""The comparison baselines: Ruckig against its closed form, the shapers' durations, limits and residuals."""

import math

import numpy as np
import pytest

pytest.importorskip("ruckig", reason="Ruckig (optional extra 'compare': pip install ruckig) is not installed")

from flatbeam.fmu_planner.planner import make_plan, problem  # noqa: E402
from flatbeam.integration.comparison import (  # noqa: E402
    PlanCart,
    RuckigCart,
    ShapedCart,
    compare,
    comparison_figures,
    first_mode,
    residual,
)
from flatbeam.plant import HermiteBeam  # noqa: E402

V, A, J = 0.578141, 2.51921, 29.0674


def test_ruckig_duration_is_the_seven_segment_time_optimum():
    """With every limit reached (v/a >= a/j and the distance long enough), the time-optimal
    jerk-limited rest-to-rest move takes D/v + v/a + a/j."""
    D = 0.4
    assert V / A >= A / J and D >= V * (V / A + A / J)
    rk = RuckigCart(0.4, 0.0, V, A, J)
    assert abs(rk.duration - (D / V + V / A + A / J)) < 1e-9
    t = np.linspace(0, rk.duration, 20001)
    f, v, a = rk(t)
    assert abs(f[0] - 0.4) < 1e-12 and abs(f[-1]) < 1e-12
    assert np.abs(v).max() <= V * (1 + 1e-9) and np.abs(a).max() <= A * (1 + 1e-9)
    assert np.abs(np.diff(a) / np.diff(t)).max() <= J * (1 + 1e-6)


def test_shapers_keep_the_limits_and_add_half_and_one_period():
    beam, _ = problem(2)
    rk = RuckigCart(0.4, 0.0, V, A, J)
    omega = first_mode(beam)
    for kind, extra in (("ZV", math.pi / omega), ("ZVD", 2 * math.pi / omega)):
        sc = ShapedCart(rk, kind, omega)
        assert abs(sc.duration - rk.duration - extra) < 1e-12
        t = np.linspace(0, sc.duration + 0.1, 20001)
        f, v, a = sc(t)
        assert np.abs(v).max() <= V * (1 + 1e-9) and np.abs(a).max() <= A * (1 + 1e-9)
        assert abs(f[-1]) < 1e-12 and abs(f[0] - 0.4) < 1e-12


@pytest.mark.slow
def test_residuals_order_and_the_mass_error_table():
    """Ruckig alone rings at the centimetre level, the shapers cancel mode 1 (residual from the higher
    modes only), the flat plan rests at the plant's discretisation level; ZVD is the least sensitive
    of the baselines to tip-mass error, the exact flat plan the most."""
    beam, transfer = problem(2)
    rk = RuckigCart(0.4, 0.0, V, A, J)
    omega = first_mode(beam)
    carts = {"rk": rk, "zv": ShapedCart(rk, "ZV", omega), "zvd": ShapedCart(rk, "ZVD", omega),
             "flat": PlanCart(make_plan(beam, transfer))}
    comp = compare(beam, 0.0, carts, factors=(0.9, 1.0, 1.1), dt=5e-4)
    r = comp.residuals
    assert r["rk"] > 1e-2 and r["zv"] < 1e-5 and r["zvd"] < 1e-5 and r["flat"] < 1e-8
    worst = {k: max(v) for k, v in comp.perturbed.items()}
    assert worst["zvd"] < worst["zv"] < worst["rk"]
    # the simulated residual of the unshaped move agrees with the undamped single-mode estimate
    # |gamma_1 phi_1(0)| |int f'' e^{i omega t} dt| / omega to a few per cent (mode 1 dominates)
    model = HermiteBeam(beam, 50)
    w, phi = model.modes
    gamma = phi[:, 0] @ model.relative_load
    t = np.linspace(0, rk.duration, 200001)
    acc = rk(t)[2]
    y = acc * np.exp(1j * w[0] * t)
    F = np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))  # trapezoid rule
    estimate = abs(gamma * phi[0, 0] * F) / w[0]
    assert abs(residual(model, rk, 0.0, dt=5e-4) / estimate - 1) < 0.05
    assert "worst" in comp.error_table() and "x Ruckig" in comp.duration_table("rk")


@pytest.mark.slow
def test_comparison_figures(tmp_path):
    paths = comparison_figures(tmp_path)
    assert [p.name for p in paths] == ["comparison_trajectories.png", "comparison_mass_error.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


# -- the fast path of the residuals (integration.comparison.residuals) against the dense one ---------------


def _carts(beam, transfer):
    rk = RuckigCart(0.4, 0.0, V, A, J)
    omega = first_mode(beam)
    return {"rk": rk, "zv": ShapedCart(rk, "ZV", omega), "zvd": ShapedCart(rk, "ZVD", omega),
            "flat": PlanCart(make_plan(beam, transfer))}


def test_carts_on_the_grid_evaluated_up_to_their_duration_are_the_same_numbers():
    """cart_on_grid evaluates a cart only up to (just past) its duration, in chunks, and repeats the last
    value: the same numbers as evaluating every grid time at once (plant.simulate's way), bit for bit
    but for a few samples of a plan's f that differ by one rounding (<= 2.2e-16 of max |f|)."""
    from flatbeam.integration.comparison import cart_on_grid
    from flatbeam.plant.simulate import evaluate_cart

    beam, transfer = problem(2)
    for label, cart in _carts(beam, transfer).items():
        for dt in (2e-4, 1e-3):
            n = math.ceil((cart.duration + 2.0) / dt - 1e-9)
            t = np.linspace(0.0, cart.duration + 2.0, n + 1)
            fast, dense = cart_on_grid(cart, t), evaluate_cart(cart, t, float(t[-1]))
            for a, b in zip(fast, dense):
                assert np.max(np.abs(a - b)) <= 2.3e-16 * np.max(np.abs(b)), (label, dt)
                assert np.count_nonzero(a != b) <= 10, (label, dt)
            assert np.array_equal(fast[0][t > cart.duration + 1e-6], dense[0][t > cart.duration + 1e-6])


def test_step_responses_without_the_matrix_exponential_match_mpmath():
    """comparison.step_responses (phi-functions by series / recurrence) against the phi-functions at
    50 digits, and against plant.simulate's batched matrix exponential (whose own error at the high
    modes is ~1e-11: the 50-digit values decide)."""
    import mpmath

    from flatbeam.integration.comparison import step_responses
    from flatbeam.plant.simulate import _step_responses

    dt = 2e-4
    omega = np.array([1e-2, 30.0, 3e3, 1.99e4, 2.01e4, 1e5, 3e7])  # x = omega dt across the switch at 4
    fast = step_responses(omega, dt)
    with mpmath.workdps(50):
        for k, w in enumerate(omega):
            z = -1j * mpmath.mpf(w) * dt
            if abs(z) <= 1:  # phi_j(z) = sum_m z^m / (m + j)!
                phis = [mpmath.nsum(lambda m: z**m / mpmath.factorial(m + j), [0, mpmath.inf]) for j in range(5)]
            else:  # phi_j = (phi_(j-1) - 1/(j-1)!) / z, exact enough at 50 digits
                phis = [mpmath.exp(z)]
                for j in range(1, 5):
                    phis.append((phis[-1] - 1 / mpmath.factorial(j - 1)) / z)
            for p in range(4):
                ref = complex(1j * dt * mpmath.factorial(p) * phis[p + 1])
                assert abs(fast[k, p] - ref) <= 1e-12 * abs(ref), (w, p)
    assert np.max(np.abs(fast - _step_responses(omega, dt)[0]) / np.abs(fast)) < 1e-9  # [0]: the responses G


@pytest.mark.slow
def test_fast_residuals_agree_with_the_dense_simulation():
    """residuals (one cart evaluation, vectorised modal propagation) against plant.simulate's loop on
    the nominal and two perturbed plants: equal to rounding (1e-10 relative, 1e-13 m absolute)."""
    from flatbeam.fmu_planner.robust import perturbed
    from flatbeam.integration.comparison import residual_dense, residuals

    beam, transfer = problem(2)
    models = [HermiteBeam(perturbed(beam, m=f), 50) for f in (0.9, 1.1)] + [HermiteBeam(beam, 50)]
    for label, cart in _carts(beam, transfer).items():
        fast = residuals(models, cart, 0.0, dt=5e-4)
        dense = [residual_dense(m, cart, 0.0, dt=5e-4) for m in models]
        for a, b in zip(fast, dense):
            assert abs(a - b) <= 1e-13 + 1e-10 * b, (label, a, b)


def test_fastest_shaped_plan_is_remembered_bit_for_bit(tmp_path, monkeypatch):
    """fastest_shaped stores the optimiser's T, shifts and weights in the build cache; a second call
    rebuilds the same plan (same signals, bit for bit) without optimising, and another limit misses."""
    from flatbeam.fmu_planner.limits import Limits
    from flatbeam.fmu_planner.planner import Transfer
    from flatbeam.fmu_planner.shaped import ShapedPlan, ShapedResult
    from flatbeam.fmukit.platforms import BuildCache
    from flatbeam.integration import comparison

    calls = []

    class Designer:  # the optimiser's stand-in: three Gevrey steps with uneven weights, no programme
        def __init__(self, beam, start, end, limits, s, w, gf=None):
            calls.append(limits)
            self.args = beam, s, w, start, end

        def fastest(self):
            beam, s, w, start, end = self.args
            step = make_plan(beam, Transfer(T=w, s=s, N="auto", start=0.0, end=1.0))
            plan = ShapedPlan(beam, s, w, [0.0, 0.1, 0.2], [0.3, 0.5, 0.2], start, end, step)
            return ShapedResult(plan=plan, T=plan.T, report=None, lp_value=1.0, evaluations=1)

    monkeypatch.setattr("flatbeam.fmu_planner.shaped.ShapedDesigner", Designer)
    beam, _ = problem(2)
    limits = Limits(velocity=V, acceleration=A, jerk=J)
    cache = BuildCache(tmp_path)
    T1, first = comparison.fastest_shaped(beam, 0.4, 0.0, limits, s=1.9, w=0.45, cache=cache)
    T2, again = comparison.fastest_shaped(beam, 0.4, 0.0, limits, s=1.9, w=0.45, cache=cache)
    assert len(calls) == 1 and T1 == T2 == first.T and isinstance(again, ShapedPlan)
    assert np.array_equal(first.shifts, again.shifts) and np.array_equal(first.weights, again.weights)
    t = np.linspace(0.0, T1, 2001)
    a, b = first.signals(t), again.signals(t)
    assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("f", "f_dot", "f_ddot", "tip"))
    comparison.fastest_shaped(beam, 0.4, 0.0, Limits(velocity=V, acceleration=A, jerk=1.01 * J), s=1.9, w=0.45,
                              cache=cache)
    assert len(calls) == 2


# -- the LP lower bound (integration.lower_bound) ------------------------------------------------------


def test_lower_bound_without_vibration_is_ruckigs_duration():
    """Piecewise-constant jerk on a grid, bisected: the time-optimal jerk-limited duration (Ruckig's
    closed-form seven segments, D/v + v/a + a/j here) to the grid's resolution, and a move that keeps
    the limits and ends at rest at the target."""
    from flatbeam.fmu_planner.limits import Limits
    from flatbeam.integration.lower_bound import lower_bound

    rk = RuckigCart(0.4, 0.0, V, A, J)
    lb = lower_bound(0.4, 0.0, Limits(velocity=V, acceleration=A, jerk=J), intervals=600, rel_tol=2e-4)
    assert rk.duration * (1 - 2e-4) <= lb.T <= rk.duration * (1 + 3 * 1 / 600 + 2e-4), (lb.T, rk.duration)
    t = np.linspace(0.0, lb.T, 6001)
    f, v, a = lb(t)
    assert abs(f[0] - 0.4) < 1e-12 and abs(f[-1]) < 1e-9 and abs(v[-1]) < 1e-9 and abs(a[-1]) < 1e-9
    h = lb.T / 600  # v is held at the nodes: between them it may exceed by h^2 J / 8 (a vertex of a parabola)
    assert np.abs(v).max() <= V + h**2 * J / 8 and np.abs(a).max() <= A * (1 + 1e-9)
    assert np.abs(lb.jerk).max() <= J * (1 + 1e-9)


@pytest.mark.slow
def test_lower_bound_with_a_residual_tolerance_keeps_it_and_is_longer():
    """With the residual rows at the box's corners (mode 1), the bound's own move meets the tolerance
    by the spectrum formula (up to the outer polygon's 1/cos(pi/16)) and takes longer than without."""
    from flatbeam.fmu_planner.limits import Limits
    from flatbeam.fmu_planner.robust import Robust, box_modes
    from flatbeam.integration.lower_bound import lower_bound

    beam, _ = problem(2)
    box = box_modes(beam, Robust({"m": 0.1, "EI": 0.05}).samples(2), count=1)
    limits = Limits(velocity=V, acceleration=A, jerk=J)
    lb = lower_bound(0.4, 0.0, limits, box, 1e-3, modes=1, intervals=400)
    free = lower_bound(0.4, 0.0, limits, intervals=400)
    assert lb.T > 1.3 * free.T
    t = np.linspace(0.0, lb.T, 40001)
    v = lb(t)[1]
    w = np.full(t.size, t[1] - t[0])
    w[[0, -1]] *= 0.5
    spectrum = np.exp(-1j * np.outer(box.omega[:, 0], t)) @ (w * v)
    assert np.all(box.gain[:, 0] * np.abs(spectrum) <= 1e-3 / math.cos(math.pi / 16) * (1 + 1e-6))

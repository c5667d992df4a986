"""--fastest: the returned plan keeps every limit, a 1 % shorter one breaks one; the shaped family."""

import tomllib
from dataclasses import replace

import numpy as np
import pytest

from flatbeam.fmu_planner.fastest import fastest, write_transfer
from flatbeam.fmu_planner.limits import Limits, check, quantities, signal_peaks, values_of
from flatbeam.fmu_planner.planner import AUTO_N_MAX, make_plan, problem
from flatbeam.fmu_planner.shaped import ShapedDesigner
from flatbeam.integration.config import load_config
from flatbeam.symbolic.generating import generating_functions


@pytest.fixture(scope="module")
def setup():
    beam, transfer = problem(2)
    pk = signal_peaks(make_plan(beam, transfer))
    limits = Limits(velocity=pk["f'"].peak, acceleration=pk["f''"].peak, jerk=pk["f'''"].peak)
    return beam, transfer, limits, generating_functions(beam, N=AUTO_N_MAX, digits=30)


def _dense_ok(plan, limits, n=60001):
    """Independent of the peak finder: the limits on a dense grid."""
    t = np.linspace(0, plan.T, n)
    names = [name for name, _ in limits.items()]
    qs = quantities(plan, names)
    values = values_of(plan, [qs[name] for name in names], t)[:, 0]
    return all(np.abs(v).max() <= lim * (1 + 1e-12) for v, (_, lim) in zip(values, limits.items()))


@pytest.mark.slow
def test_fastest_gevrey_plan_keeps_the_limits_and_one_percent_less_breaks_one(setup, tmp_path):
    beam, transfer, limits, gf = setup
    res = fastest(beam, transfer, limits, s_range=(1.8, 1.95), s_step=0.05, gf=gf)
    assert res.report.ok and _dense_ok(res.plan, limits)
    assert res.T < 0.6 * transfer.T and res.active  # much faster than T = 3 with the same peaks
    shorter = make_plan(beam, replace(transfer, T=0.99 * res.T, s=res.s), gf=gf)
    assert not check(shorter, limits).ok
    # the [transfer] table it writes reproduces the plan
    path = write_transfer(tmp_path / "fast.toml", replace(transfer, N="auto"), res)
    with open(path, "rb") as fh:
        assert tomllib.load(fh)["transfer"]["T"] == res.T
    b2, t2 = load_config(path)
    again = make_plan(b2, t2, gf=gf)
    assert again.T == res.T and again.transfer.s == res.s and check(again, limits).ok


@pytest.mark.slow
def test_fastest_cli_prints_T_s_N_and_the_active_constraint(tmp_path, capsys):
    from flatbeam.integration.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text("[transfer]\nT = 2.0\nstart = 0.4\nend = 0\n[limits]\nvelocity = 0.578141\nacceleration = 2.51921\n"
                   "jerk = 29.0674\n")
    out = tmp_path / "t.toml"
    assert main(["plan", "--config", str(cfg), "--fastest", "--s-range", "1.85", "1.9", "--dt", "0.01",
                 "--write-transfer", str(out)]) == 0
    text = capsys.readouterr().out
    assert "fastest (Gevrey step): T = " in text and "active: " in text and "all limits hold" in text
    assert "[transfer]" in out.read_text()
    assert main(["plan", "--problem", "2", "--fastest"]) == 2
    assert "needs a [limits] table" in capsys.readouterr().err


@pytest.mark.slow
def test_fastest_means_the_shorter_family_by_default(tmp_path, capsys):
    """--fastest without --family plans both families and keeps the shorter plan (Problem 2's limits: the shaped
    one), which is what --family shaped alone gives; --family gevrey keeps the Gevrey step."""
    import re

    from flatbeam.integration.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text("[limits]\nvelocity = 0.578141\nacceleration = 2.51921\njerk = 29.0674\n")

    def fastest(*family) -> dict[str, float]:
        assert main(["plan", "--config", str(cfg), "--fastest", "--s-range", "1.85", "1.95", "--dt", "0.01",
                     *family]) == 0
        text = capsys.readouterr().out
        return {m[1]: float(m[2]) for m in re.finditer(r"fastest \((Gevrey step|shaped)[^\n]*?\): T = ([0-9.]+)", text)}

    both = fastest()
    assert set(both) == {"Gevrey step", "shaped"} and both["shaped"] < both["Gevrey step"]
    assert fastest("--family", "shaped") == {"shaped": both["shaped"]}
    assert fastest("--family", "gevrey") == {"Gevrey step": both["Gevrey step"]}


@pytest.fixture(scope="module")
def shaped(setup):
    """The fastest shaped plan of Problem 2 (s = 1.9, w = 0.45) within the paper plan's peaks."""
    beam, transfer, limits, gf = setup
    des = ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf)
    return des, des.fastest(T_hi=1.6)


@pytest.mark.slow
def test_shaped_plan_is_faster_keeps_the_limits_and_its_series_converges(setup, shaped):
    beam, transfer, limits, gf = setup
    des, res = shaped
    plan = res.plan
    assert res.report.ok and _dense_ok(plan, limits)
    assert res.T < 0.45 * transfer.T  # the paper's plan (T = 3) has these very peaks
    # 1 % shorter: the linear programme itself has no solution within the limits
    assert des._lp(0.99 * res.T)[0] > 1.0
    # the series converges: geometric decay of the step plan's terms, and N + 6 terms change f
    # by less than the tolerance
    sizes = des.step.term_sizes
    assert np.all(sizes[2:14] < 0.2 * sizes[1:13]) and sizes[des.step.N + 1] < 1e-12 * sizes[0]
    from flatbeam.fmu_planner.planner import Transfer
    from flatbeam.fmu_planner.shaped import ShapedPlan

    more = make_plan(beam, Transfer(T=0.45, s=1.9, N=des.step.N + 6, start=0.0, end=1.0), gf=gf)

    richer = ShapedPlan(beam, 1.9, 0.45, plan.shifts, plan.weights, 0.4, 0.0, more)  # (tables: 5e-13 << 1e-11)
    t = np.linspace(0, plan.T, 2001)
    assert np.abs(richer.signals(t).f - plan.signals(t).f).max() < 1e-11
    # the weights form a proper move: sum 1, and A(0) = 1
    assert abs(plan.weights.sum() - 1) < 1e-12 and abs(plan.spectrum_factor(0.0)[0] - 1) < 1e-12


@pytest.mark.slow
def test_constraint_exchange_gives_the_full_grid_optimum(shaped, monkeypatch):
    """The linear programme solved by constraint exchange (the default) against HiGHS on every grid
    row (exchange=False), at the duration found: the same z. Both are optimal to HiGHS's tolerances
    (1e-7 on rows of unit size, so z to about K 1e-7 with K = 59 weights); the exchange stops only
    when every grid row holds to 1e-9 of its size."""
    des, res = shaped
    z_exchange, (shifts, weights) = des._lp(res.T)
    z_full, (shifts_full, _) = des._lp(res.T, exchange=False)
    assert abs(z_exchange - z_full) <= 1e-5 * z_full and np.array_equal(shifts, shifts_full)
    # with the HiGHS bindings (highspy) the relaxations kept one model (none fell back to linprog),
    # and no programme of the search needed the full-grid fallback
    assert des.relaxations.get("kept", 0) > 0 and des.relaxations.get("linprog", 0) == 0, des.relaxations
    assert des.fallbacks == 0
    # without them every relaxation is a fresh linprog: the same optimum
    import flatbeam.fmu_planner.shaped as shaped_module

    monkeypatch.setattr(shaped_module, "_BINDINGS", False)
    assert abs(des._lp(res.T)[0] - z_full) <= 1e-5 * z_full
    # the result's own programme had the check's extra times and a shrunk limit: never a smaller z
    assert z_exchange <= res.lp_value + 1e-5 and res.lp_value <= 1.0


@pytest.mark.slow
def test_shaped_plan_table_agrees_with_the_direct_series(setup, shaped):
    """A shaped plan's signals from the step plan's checked table (fmu_planner.superposition) against
    the direct series for every (step, time) pair, at random times (none a table node), for every
    limited quantity and its first derivative (what the peak finder uses) and every signal of
    ShapedPlan.signals. The claim: each step signal Q within RTOL of its largest value, so the sum
    within RTOL |p_T - p_0| sum |a_i| max|Q|; the direct sum carries rounding of that order too,
    hence 2 RTOL."""
    from flatbeam.fmu_planner import shaped as shaped_module
    from flatbeam.fmu_planner.limits import LIMIT_KEYS
    from flatbeam.fmu_planner.shaped import ShapedPlan
    from flatbeam.fmu_planner.superposition import RTOL

    beam, _, _, _ = setup
    des, res = shaped
    plan = res.plan
    direct = ShapedPlan(beam, plan.s, plan.w, plan.shifts, plan.weights, 0.4, 0.0, plan.step_plan, table=False)
    t = np.sort(np.random.default_rng(15).uniform(0.0, plan.T, 700))
    bound = 2 * RTOL * 0.4 * np.abs(plan.weights).sum()
    fast_q, slow_q = quantities(plan, LIMIT_KEYS, 2.0), quantities(direct, LIMIT_KEYS, 2.0)
    tables = shaped_module._STEP_TABLES[plan.step_plan]
    for name in LIMIT_KEYS:
        table = tables.get(("quantity", name, 2.0 if name == "force" else None))
        for e in (0, 1):
            ours = fast_q[name].evaluate(plan, t, e)
            if table is None:
                table = tables[("quantity", name, 2.0 if name == "force" else None)]
            ref = slow_q[name].evaluate(direct, t, e)
            assert np.abs(ours - ref).max() <= bound * table.scale[e], (name, e)
        assert table.error <= RTOL and not table.direct.any()
    ours, ref = plan.signals(t), direct.signals(t)
    table = tables[("signals",)]
    for j, field in enumerate(("f", "f_dot", "f_ddot", "tip", "tip_slope")):
        assert np.abs(getattr(ours, field) - getattr(ref, field)).max() <= bound * table.scale[j], field
    # the flat output p and its first derivatives (robust.flat_output_spectrum uses p')
    fast_p, slow_p = plan.flat_output(t, 3), direct.flat_output(t, 3)
    table = tables[("flat",)]
    for n, (a, b) in enumerate(zip(fast_p, slow_p)):
        assert np.abs(a - b).max() <= bound * table.scale[n] * plan.T**n, n
    # the table is really used (the direct route is another code path), and outside [0, T] the plan holds
    assert fast_q["jerk"].evaluate(direct, t[:3]).shape == (3,) and plan.table and not direct.table
    ends = plan.signals(np.array([-1.0, 0.0, plan.T, plan.T + 1]))
    assert np.allclose(ends.f, [0.4, 0.4, 0.0, 0.0], rtol=0, atol=1e-15) and np.all(np.abs(ends.f_dot) < 1e-15)


@pytest.mark.slow
def test_shaped_plan_rests_on_the_fe_plant_and_beats_ruckig_within_1_3(setup, shaped):
    """The goal: residual <= 1e-8 m on the Hermite FE plant (n = 50) in <= 1.3x Ruckig's duration."""
    ruckig = pytest.importorskip("ruckig", reason="Ruckig (optional extra 'compare') is not installed")
    from flatbeam.integration.comparison import PlanCart, RuckigCart, residual
    from flatbeam.plant import HermiteBeam

    beam, transfer, limits, gf = setup
    _, res = shaped
    rk = RuckigCart(0.4, 0.0, limits.velocity, limits.acceleration, limits.jerk)
    assert ruckig and res.T <= 1.3 * rk.duration
    r50 = residual(HermiteBeam(beam, 50), PlanCart(res.plan), 0.0, dt=1e-3)
    assert r50 <= 1e-8  # the plant's discretisation level (the paper's plan: 4e-10 on this mesh)


@pytest.mark.slow
def test_width_search_returns_the_best_design_it_tried_and_no_shorter_T_there(setup):
    """shaped_fastest with refine: the (s, w, K, T) it returns is the shortest of its curve (every design it
    searched), and at that (s, w) the programme is infeasible on a dense grid of shorter durations, at the
    K it held and at the K each duration would take. (Not claimed: that no other width is shorter. T(w) is
    rugged below about 0.45 s on Problem 2, where a step's series terms are large and the weights cancel
    them at some spacings only: e.g. 1.221 s at w = 0.38 s next to 2.5 s at w = 0.40 s.)"""
    from flatbeam.fmu_planner.shaped import shaped_fastest

    beam, _, limits, gf = setup
    res = shaped_fastest(beam, 0.4, 0.0, limits, s_values=(1.9,), gf=gf, refine=True)
    s, w, K, T = min(res.curve, key=lambda c: c[3])
    assert (s, w, K, T) == (res.plan.s, res.plan.w, res.plan.weights.size, res.T)
    des = ShapedDesigner(beam, 0.4, 0.0, limits, s=s, w=w, gf=gf)
    for t in np.linspace(0.9 * T, T * (1 - 1e-3), 8):
        for held in (None, K):
            des.fixed_K = held
            assert des._lp(t)[0] > 1.0, (t, held)


def test_shaped_plan_round_trips_through_its_mapping(setup):
    """ShapedPlan.to_mapping holds everything besides the beam (floats exact, as hex): the rebuilt plan
    has the same T and the same signals, bit for bit; a mapping of another family is refused."""
    import json

    from flatbeam.fmu_planner.flat_output import PlanError
    from flatbeam.fmu_planner.planner import Transfer
    from flatbeam.fmu_planner.shaped import ShapedPlan

    beam, _, _, gf = setup
    step = make_plan(beam, Transfer(T=0.45, s=1.9, N="auto", start=0.0, end=1.0), gf=gf)
    plan = ShapedPlan(beam, 1.9, 0.45, [0.0, 0.1 / 3, 0.2], [0.3, 0.5 + 1e-13, 0.2 - 1e-13], 0.4, 0.0, step)
    again = ShapedPlan.from_mapping(beam, json.loads(json.dumps(plan.to_mapping())), gf=gf)
    assert again.T == plan.T and again.N == plan.N and np.array_equal(again.weights, plan.weights)
    t = np.linspace(-0.1, plan.T + 0.1, 1001)
    a, b = plan.signals(t), again.signals(t)
    assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("f", "f_dot", "f_ddot", "tip", "tip_slope"))
    with pytest.raises(PlanError, match="family = 'gevrey': must be 'shaped'"):
        ShapedPlan.from_mapping(beam, {**plan.to_mapping(), "family": "gevrey"})


@pytest.mark.slow
def test_pruned_widths_are_not_shorter(setup):
    """Without refine, a width whose programme is infeasible just below the best T is not searched (T = inf
    in the curve): its own full search finds no shorter T (to the T search's resolution)."""
    from flatbeam.fmu_planner.shaped import CLI_WIDTH_FACTORS, default_width, shaped_fastest

    beam, _, limits, gf = setup
    widths = tuple(round(default_width(limits, -0.4) * f, 4) for f in CLI_WIDTH_FACTORS)
    res = shaped_fastest(beam, 0.4, 0.0, limits, s_values=(1.9,), w_values=widths, gf=gf)
    pruned = [c for c in res.curve if c[3] == float("inf")]
    assert len(res.curve) == len(widths) and pruned
    for s, w, K, _ in pruned:
        assert K > 0
        full = ShapedDesigner(beam, 0.4, 0.0, limits, s=s, w=w, gf=gf).fastest()
        assert full.T >= res.T * (1 - 2e-3), (w, full.T, res.T)


def test_a_width_whose_step_series_does_not_converge_is_skipped():
    """A step of 0.36 s at s = 1.9 on a uniform beam: its series does not converge within N <= 30, so
    that width is left out of the search (not an error) and the other one is planned."""
    from flatbeam.fmu_planner.shaped import shaped_fastest
    from flatbeam.symbolic.beam import Beam

    beam = Beam(L="0.6", m="0.2", J="1e-4", rho="0.2", EI="0.5")
    res = shaped_fastest(beam, 0.0, 0.3, Limits(velocity=0.5, acceleration=2.0, jerk=20.0), s_values=(1.9,),
                         w_values=(0.36, 0.5))
    assert [c[1] for c in res.curve] == [0.5] and res.report.ok


def test_shaped_search_claims_the_shortest_T_and_its_active_limits_are_at_their_bound(setup):
    """Issue 24: the T search of one (s, w) design against a dense scan of shorter durations, each with the
    number of steps K the search would use there, one fewer and one more, and the K it held: the programme
    (the limits on a grid, a relaxation of the continuous check) is infeasible at every one of them, so no
    plan of the family is shorter by more than the 0.1 % resolution. The limits it calls active have a
    margin of at most 0.1 % in the exact continuous check."""
    from flatbeam.fmu_planner.limits import ACTIVE_MARGIN

    beam, _, limits, gf = setup
    des = ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.5175, gf=gf)
    res = des.fastest()
    margins = res.report.relative_margin()
    assert res.report.ok and res.active and ACTIVE_MARGIN == 1e-3
    assert all(margins[name] <= 1e-3 for name in res.active) and min(margins.values()) <= 1e-3
    held = des.fixed_K
    assert held == res.plan.weights.size
    for t in np.linspace(0.97 * res.T, (1 - 1e-3) * res.T, 8):
        for K in {des.natural_K(t) - 1, des.natural_K(t), des.natural_K(t) + 1, held}:
            des.fixed_K = K
            assert des._lp(t)[0] > 1.0, (t, K)


def test_gevrey_search_claims_the_shortest_T_over_s(setup):
    """The screened Gevrey search against exact plans: at the s it found and at s on a grid across the
    whole range, every duration 0.1 % to 3 % below its T breaks a limit in the continuous check; its own
    plan holds every limit, the active one within 0.1 %."""
    beam, transfer, limits, gf = setup
    res = fastest(beam, transfer, limits, gf=gf)
    margins = res.report.relative_margin()
    assert res.report.ok and res.active and all(margins[n] <= 1e-3 for n in res.active)
    for s in sorted({res.s, *np.linspace(1.45, 1.95, 6)}):
        for t in np.linspace(0.97 * res.T, (1 - 1e-3) * res.T, 5):
            try:
                plan = make_plan(beam, replace(transfer, T=float(t), s=float(s), N="auto"), gf=gf)
            except Exception:  # no convergent series: no plan at all
                continue
            assert not check(plan, limits).ok, (s, t)


def test_fastest_plan_default_family_is_the_shorter_one(setup):
    """flatbeam.fastest_plan (the command line's --fastest in Python): the default family plans both and keeps
    the shorter (the shaped plan on Problem 2's limits), the same T as each family alone."""
    import flatbeam
    from flatbeam.fmu_planner.fastest import fastest_plan

    beam, transfer, limits, gf = setup
    assert flatbeam.fastest_plan is fastest_plan and "fastest_plan" in flatbeam.__all__
    best = fastest_plan(beam, transfer, limits, gf=gf)
    assert best.family == "shaped" and set(best.results) == {"gevrey", "shaped"}
    assert best.T == best.result.T == min(r.T for r in best.results.values()) < best.results["gevrey"].T
    assert abs(best.plan.T - best.T) < 1e-12
    assert fastest_plan(beam, transfer, limits, "shaped", gf=gf).T == best.T
    assert check(best.plan, limits).ok
    with pytest.raises(flatbeam.InputError, match="family = 'quick': must be one of fastest, gevrey, shaped"):
        fastest_plan(beam, transfer, limits, "quick", gf=gf)

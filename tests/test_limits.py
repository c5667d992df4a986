"""Limits: continuous peaks against dense grids, the beam's series against the FE plant, the CLI table."""

import numpy as np
import pytest

from flatbeam.fmu_planner.flat_output import PlanError
from flatbeam.fmu_planner.limits import (
    LIMIT_KEYS,
    Limits,
    check,
    load_limits,
    quantities,
    quantity_peaks,
    signal_peaks,
    values_of,
)
from flatbeam.fmu_planner.peaks import continuous_peaks, joint_peaks
from flatbeam.fmu_planner.planner import Transfer, make_plan, problem
from flatbeam.integration.cli import main
from flatbeam.plant import HermiteBeam, simulate

CART_MASS = 2.0


@pytest.fixture(scope="module")
def plan2():
    return make_plan(*problem(2))


@pytest.fixture(scope="module")
def short_plan():
    beam, _ = problem(2)
    return make_plan(beam, Transfer(T=1.6, s=1.9, start=0.4, end=0.0))


def _dense_reference(fun, T, n=50001):
    """Max and min of fun by grids alone: a dense uniform grid, then a second dense grid over the
    two cells around each grid extreme (no derivative, no root finding)."""
    t = np.linspace(0.0, T, n)
    values = np.concatenate([fun(c) for c in np.array_split(t, 5)])
    out = []
    for sign in (1, -1):
        v = sign * values
        i = int(np.argmax(v))
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, n - 1)]
        fine = np.linspace(lo, hi, 20001)
        out.append(sign * float(np.max(sign * fun(fine))))
    return out


def test_peak_finder_on_a_known_signal():
    """sin(7t) + 0.3 cos(23t) on [0, 2]: the refined extrema agree with a dense grid to rounding."""
    f = lambda t: np.sin(7 * t) + 0.3 * np.cos(23 * t)  # noqa: E731
    df = lambda t: 7 * np.cos(7 * t) - 6.9 * np.sin(23 * t)  # noqa: E731
    pk = continuous_peaks(f, 0.0, 2.0, dfun=df, samples=101)
    no_derivative = continuous_peaks(f, 0.0, 2.0, samples=101)
    ref_max, ref_min = _dense_reference(f, 2.0)
    for p in (pk, no_derivative):
        assert abs(p.max - ref_max) <= 1e-12 and abs(p.min - ref_min) <= 1e-12
    assert abs(df(np.array([pk.t_max]))[0]) < 1e-9  # a true extremum, not a sample
    # a coarse grid alone would be visibly off
    coarse = f(np.linspace(0, 2, 101))
    assert ref_max - coarse.max() > 1e-6


def test_joint_peak_finder_on_known_signals():
    """joint_peaks refines several signals together (Newton on q' with q''): the same extrema as a
    dense grid, to rounding, and true stationary points."""
    fs = [lambda t: np.sin(7 * t) + 0.3 * np.cos(23 * t), lambda t: np.exp(-t) * np.sin(11 * t)]
    dfs = [lambda t: 7 * np.cos(7 * t) - 6.9 * np.sin(23 * t),
           lambda t: np.exp(-t) * (11 * np.cos(11 * t) - np.sin(11 * t))]
    d2fs = [lambda t: -49 * np.sin(7 * t) - 158.7 * np.cos(23 * t),
            lambda t: np.exp(-t) * (-120 * np.sin(11 * t) - 22 * np.cos(11 * t))]

    def evaluate(t, n):
        return np.array([[f(t) for f in (f0, f1, f2)[:n]] for f0, f1, f2 in zip(fs, dfs, d2fs)])

    found = joint_peaks(evaluate, 2, 0.0, 2.0, samples=101)
    for f, df, pk in zip(fs, dfs, found):
        ref_max, ref_min = _dense_reference(f, 2.0)
        assert abs(pk.max - ref_max) <= 1e-12 and abs(pk.min - ref_min) <= 1e-12
        alone = continuous_peaks(f, 0.0, 2.0, dfun=df, samples=101)
        assert abs(pk.max - alone.max) <= 1e-15 and abs(pk.min - alone.min) <= 1e-15
        assert abs(df(np.array([pk.t_max]))[0]) < 1e-9 and abs(df(np.array([pk.t_min]))[0]) < 1e-9


@pytest.mark.parametrize("which", ["plan2", "short_plan"])
def test_joint_check_agrees_with_the_per_quantity_peaks(which, request):
    """check, every quantity refined together, against the per-quantity Brent refinement (quantity_peaks,
    one quantity at a time): both take the same candidates and converge on the same roots of q', where q is
    stationary, so the peaks agree to the rounding of the series (1e-14 of each signal's peak)."""
    plan = request.getfixturevalue(which)
    limits = Limits(position=(-1, 1), velocity=1, acceleration=1, jerk=1, clamp_moment=1, clamp_shear=1,
                    tip_deflection=1, force=1, cart_mass=CART_MASS)
    fast = check(plan, limits)
    ref = {name: quantity_peaks(plan, q) for name, q in quantities(plan, LIMIT_KEYS, CART_MASS).items()}
    for name in LIMIT_KEYS:
        a, b = fast.peaks[name], ref[name]
        assert abs(a.max - b.max) <= 1e-14 * b.peak and abs(a.min - b.min) <= 1e-14 * b.peak, name
    # values_of (one flat-output call for all quantities) is Quantity.evaluate, term for term
    t = np.linspace(0.0, plan.T, 301)
    together = values_of(plan, [qs_ for qs_ in quantities(plan, LIMIT_KEYS, CART_MASS).values()], t, 2)
    for i, q in enumerate(quantities(plan, LIMIT_KEYS, CART_MASS).values()):
        for e in (0, 1):
            alone = q.evaluate(plan, t, e)
            assert np.abs(together[i, e] - alone).max() <= 1e-15 * np.abs(alone).max(), (q.name, e)
    sp = signal_peaks(plan)
    sp_ref = {name: quantity_peaks(plan, q) for name, q in quantities(plan, tuple(sp)).items()}
    for name in sp:
        assert abs(sp[name].max - sp_ref[name].max) <= 1e-14 * sp_ref[name].peak
        assert abs(sp[name].min - sp_ref[name].min) <= 1e-14 * sp_ref[name].peak


@pytest.mark.slow
@pytest.mark.parametrize("which", ["plan2", "short_plan"])
def test_every_limited_quantity_peak_agrees_with_a_dense_grid(which, request):
    plan = request.getfixturevalue(which)
    names = [n for n in LIMIT_KEYS]
    qs = quantities(plan, names, CART_MASS)
    report = check(plan, Limits(position=(-1, 1), velocity=1, acceleration=1, jerk=1, clamp_moment=1, clamp_shear=1,
                                tip_deflection=1, force=1, cart_mass=CART_MASS))
    for name in names:
        pk = report.peaks[name]
        ref_max, ref_min = _dense_reference(lambda t, q=qs[name]: q.evaluate(plan, t), plan.T)
        scale = max(abs(ref_max), abs(ref_min))
        assert abs(pk.max - ref_max) <= 1e-9 * scale, (name, pk.max, ref_max)
        assert abs(pk.min - ref_min) <= 1e-9 * scale, (name, pk.min, ref_min)
        # a continuous peak is never below a sample of the signal
        assert pk.max >= ref_max - 1e-14 * scale and pk.min <= ref_min + 1e-14 * scale


def test_signal_peaks_of_problem_2(plan2):
    """The peaks of the paper's plan (the limits the issue's comparison uses), against grids of
    plan.signals (the planner's own evaluation, not the limits module's series)."""
    pk = signal_peaks(plan2)
    for name, field in (("f", "f"), ("f'", "f_dot"), ("f''", "f_ddot")):
        ref_max, ref_min = _dense_reference(lambda t, fld=field: getattr(plan2.signals(t), fld), 3.0)
        scale = max(abs(ref_max), abs(ref_min))
        assert abs(pk[name].max - ref_max) <= 1e-9 * scale and abs(pk[name].min - ref_min) <= 1e-9 * scale
    # p - 0.2 is odd about T/2, so f''' is even about T/2 and T/2 is one of its stationary points
    assert abs(pk["f'''"].t_min - 1.5) < 1e-6 or abs(pk["f'''"].t_max - 1.5) < 1e-6


@pytest.mark.parametrize("which", ["plan2", "short_plan"])
def test_beam_series_agree_with_the_finite_element_plant(which, request):
    """Clamp moment, clamp shear, tip deflection and drive force: the series against the FE plant's
    outputs (clamp reactions), an independent discretisation (error O(h^4); shear converges slowest)."""
    plan = request.getfixturevalue(which)
    model = HermiteBeam(plan.beam, 100)
    s = plan.signals
    r = simulate(model, lambda t: (s(t).f, s(t).f_dot, s(t).f_ddot), plan.T, 5e-4)
    qs = quantities(plan, ("clamp_moment", "clamp_shear", "tip_deflection", "force"), CART_MASS)
    fe = {"clamp_moment": r.clamp_moment, "clamp_shear": r.clamp_shear, "tip_deflection": r.tip - r.f,
          "force": CART_MASS * r.f_tt - r.clamp_shear}
    tol = {"clamp_moment": 1e-8, "clamp_shear": 1e-6, "tip_deflection": 1e-8, "force": 1e-6}
    for name, ref in fe.items():
        ours = qs[name].evaluate(plan, r.t)
        assert np.abs(ours - ref).max() <= tol[name] * np.abs(ref).max(), name
    # the drive force's sign: a rigid beam needs (cart + beam + tip mass) f''; the series' force is
    # dominated by that term (beam mass 0.0963 kg + tip 0.402 kg)
    rigid = (CART_MASS + 0.402 + 0.11 * (0.5 + 1.5 * 0.25)) * r.f_tt
    assert np.abs(fe["force"] - rigid).max() < 0.5 * np.abs(rigid).max()


def test_limits_table_parsing_and_errors(tmp_path):
    cfg = tmp_path / "l.toml"
    cfg.write_text("[limits]\nposition = [-0.1, 0.5]\nvelocity = 1\nforce = 3\n[cart]\nmass = 2.5\n")
    lim = load_limits(cfg)
    assert lim.position == (-0.1, 0.5) and lim.velocity == 1.0 and lim.cart_mass == 2.5
    assert load_limits(tmp_path / "l.toml") is not None
    none = tmp_path / "n.toml"
    none.write_text("[transfer]\nT = 2\n")
    assert load_limits(none) is None
    for text, message in (("[limits]\nspeed = 1\n", "unknown key(s) speed"),
                          ("[limits]\nvelocity = -1\n", "limits.velocity = -1"),
                          ("[limits]\nposition = [1, 0]\n", "limits.position = [1, 0]"),
                          ("[limits]\nforce = 3\n", "needs the cart's mass"),
                          ("[limits]\njerk = 1\n[cart]\nmass = 0\n", "cart.mass = 0")):
        cfg.write_text(text)
        with pytest.raises(PlanError, match=message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
            load_limits(cfg)


def test_plan_prints_the_feasibility_table_and_exits_3_on_violation(tmp_path, capsys):
    ok = tmp_path / "ok.toml"
    ok.write_text("[limits]\nvelocity = 0.6\nacceleration = 2.6\njerk = 30\nclamp_moment = 0.7\n")
    assert main(["plan", "--config", str(ok), "--dt", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "continuous peaks" in out and "f'''" in out and "all limits hold" in out and "VIOLATED" not in out
    bad = tmp_path / "bad.toml"
    bad.write_text("[limits]\nvelocity = 0.6\nacceleration = 2.5\n")
    assert main(["plan", "--config", str(bad), "--dt", "0.01"]) == 3
    out = capsys.readouterr().out
    row = [line for line in out.splitlines() if line.strip().startswith("acceleration")][0]
    assert "VIOLATED" in row and "2.51921" in row
    # without limits: the peaks only, exit 0
    assert main(["plan", "--problem", "2", "--dt", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "continuous peaks" in out and "limits:" not in out


@pytest.mark.slow
def test_clamp_coefficients_exact_and_taylor_routes_agree():
    """The clamp moment and shear coefficients from the exact closed forms against the Taylor route
    (the same beam with EI given as a Python callable, so no closed form exists)."""
    from flatbeam.fmu_planner.limits import clamp_coefficients
    from flatbeam.symbolic.beam import Beam
    from flatbeam.symbolic.generating import generating_functions

    exact = clamp_coefficients(generating_functions(Beam.experiment(), N=12))
    taylor = clamp_coefficients(generating_functions(Beam(EI=lambda x: 0.297 * (1 + 3 * x)), N=12))
    for a_list, b_list in zip(exact, taylor):
        for a, b in zip(a_list[1:], b_list[1:]):  # index 0: the rigid beam carries no moment or shear
            assert abs(a - b) <= 1e-14 * abs(a)

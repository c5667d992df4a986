"""The planner: the planned w solves the PDE and boundary conditions, starts and ends where asked."""

import numpy as np
import pytest
import sympy as sp

from flatbeam.fmu_planner.flat_output import Constant, ExponentialPolynomial, PlanError, as_source, t_sym
from flatbeam.fmu_planner.planner import Transfer, make_plan, problem
from flatbeam.integration.config import load_config
from flatbeam.symbolic.beam import x as x_sym


@pytest.fixture(scope="module")
def plans():
    return {k: make_plan(*problem(k)) for k in (1, 2)}


def test_exponential_polynomial_derivatives_match_sympy():
    text = "1 + 10*t**2*exp(-2*t) + 3*sin(2*t) - t**3*cosh(t/2)"
    src = ExponentialPolynomial.parse(text, "start")
    expr = sp.sympify(text, locals={"t": t_sym})
    t = np.array([0.0, 0.3, 1.7, 2.9])
    got = src.derivatives(t, 12)
    for k in range(13):
        want = sp.lambdify(t_sym, sp.diff(expr, t_sym, k), "numpy")(t)
        assert np.allclose(got[k], want, rtol=1e-12, atol=1e-12 * np.abs(want).max()), k


def test_sources():
    assert isinstance(as_source(0.4, "start"), Constant)
    assert isinstance(as_source("0.4", "start"), Constant)
    with pytest.raises(PlanError, match="transfer.start = 'exp\\(t\\*\\*2\\)'.*not linear"):
        as_source("exp(t**2)", "transfer.start")
    with pytest.raises(PlanError, match="transfer.end.*log.*not of the form"):
        as_source("log(1+t)", "transfer.end")
    with pytest.raises(PlanError, match="unknown name 'y'; allowed names: t, pi, E"):
        as_source("t + y", "transfer.end")
    with pytest.raises(PlanError, match="depend on t only"):
        as_source(sp.Symbol("t") + sp.Symbol("y"), "transfer.end")
    with pytest.raises(PlanError, match="is not a valid expression"):
        as_source("1 + (", "transfer.end")
    with pytest.raises(PlanError, match="must be finite"):
        as_source(float("nan"), "transfer.end")
    with pytest.raises(PlanError, match="derivatives\\(t, order\\)"):
        as_source([1, 2], "transfer.end")


class Cubic:
    """A user source via the protocol: q(t) = 0.1 t^3 - 0.2 t."""

    def derivatives(self, t, order):
        t = np.atleast_1d(t)
        rows = [0.1 * t**3 - 0.2 * t, 0.3 * t**2 - 0.2, 0.6 * t, 0.6 + 0 * t]
        return np.array([rows[k] if k < 4 else 0 * t for k in range(order + 1)])


def test_user_source_protocol_matches_expression():
    beam, _ = problem(2)
    a = make_plan(beam, Transfer(start=Cubic(), end=0.0, N=12))
    b = make_plan(beam, Transfer(start="0.1*t**3 - 0.2*t", end=0.0, N=12))
    t = np.linspace(0, 3, 301)
    assert np.allclose(a.signals(t).f, b.signals(t).f, rtol=0, atol=1e-13)


def EI_derivs(beam, x):
    return [np.broadcast_to(sp.lambdify(x_sym, sp.diff(beam.EI.expr, x_sym, k), "numpy")(x), x.shape) for k in range(3)]


@pytest.mark.parametrize("number", [1, 2])
def test_planned_w_solves_pde_and_boundary_conditions(plans, number):
    plan = plans[number]
    beam = plan.beam
    x = np.linspace(0, 0.5, 41)
    t = np.linspace(0.05, 2.95, 37)
    w_tt = plan.profile(x, t, t_derivative=2)
    d = {q: plan.profile(x, t, x_derivative=q) for q in (2, 3, 4)}
    EI, EI1, EI2 = EI_derivs(beam, x)
    rho = beam.rho_at(x)
    pde = rho * w_tt + (EI2 * d[2] + 2 * EI1 * d[3] + EI * d[4])
    scale = np.abs(rho * w_tt).max()
    assert np.abs(pde).max() <= 1e-8 * scale
    m, J = float(beam.m), float(beam.J)
    tip_acc = w_tt[:, 0]
    shear0 = EI1[0] * d[2][:, 0] + EI[0] * d[3][:, 0]
    assert np.abs(m * tip_acc + shear0).max() <= 1e-9 * np.abs(m * tip_acc).max()
    slope_acc = plan.profile([0.0], t, x_derivative=1, t_derivative=2)[:, 0]
    assert np.abs(J * slope_acc - EI[0] * d[2][:, 0]).max() <= 1e-9 * np.abs(J * slope_acc).max()
    sig = plan.signals(t)
    assert np.allclose(plan.profile([0.5], t)[:, 0], sig.f, rtol=0, atol=1e-12 * np.abs(sig.f).max())
    assert np.abs(plan.profile([0.5], t, x_derivative=1)).max() <= 1e-10 * np.abs(sig.f).max()
    assert np.allclose(plan.profile([0.0], t)[:, 0], sig.tip, rtol=0, atol=1e-12)
    assert np.allclose(plan.profile([0.0], t, x_derivative=1)[:, 0], sig.tip_slope, rtol=0, atol=1e-12)


def test_problem2_rest_to_rest(plans):
    plan = plans[2]
    x = np.linspace(0, 0.5, 11)
    z0, zT = plan.start_state(x), plan.end_state(x)
    assert np.allclose(z0["w"], 0.4, atol=1e-14) and np.allclose(z0["w_t"], 0, atol=1e-14)
    assert np.allclose(zT["w"], 0.0, atol=1e-14) and np.allclose(zT["w_t"], 0, atol=1e-14)
    assert z0["tip_velocity"] == pytest.approx(0, abs=1e-14)
    sig = plan.signals(np.array([-1.0, 0.0, 0.2, 2.9, 3.0, 4.0]))
    assert np.allclose(sig.f[:2], 0.4, atol=1e-14) and np.allclose(sig.f[-2:], 0, atol=1e-14)
    assert abs(sig.f[2] - 0.4) < 1e-6 and abs(sig.f[3]) < 1e-6  # holds near the ends, moves well inside


def test_problem1_starts_in_its_non_rest_state(plans):
    """z(0) must equal the state of v0 = W1 L2 p0 - W2 L1 p0 at t = 0, computed here from p0 alone."""
    plan = plans[1]
    x = np.linspace(0, 0.5, 11)
    p0 = plan.transfer.p0.derivatives(np.array([0.0]), 2 * plan.N + 1)[:, 0]
    a = plan.coefficients.profile(x)[: plan.N + 1]
    w0 = (a * p0[0::2][: plan.N + 1, None]).sum(axis=0)
    v0 = (a * p0[1::2][: plan.N + 1, None]).sum(axis=0)
    z0 = plan.start_state(x)
    assert np.allclose(z0["w"], w0, rtol=1e-13, atol=0)
    assert np.allclose(z0["w_t"], v0, rtol=1e-12, atol=1e-14)
    assert np.abs(z0["w_t"]).max() > 0.1  # really a moving state
    zT = plan.end_state(x)
    assert np.abs(zT["w"]).max() < 1e-14 and np.abs(zT["w_t"]).max() < 1e-14


@pytest.mark.parametrize("number", [1, 2])
def test_derivatives_match_finite_differences(plans, number):
    plan = plans[number]
    t = np.linspace(0.1, 2.9, 57)
    h = 1e-4
    sig = plan.signals(t)
    fp, fm = plan.f(t + h), plan.f(t - h)
    assert np.allclose(sig.f_dot, (fp - fm) / (2 * h), rtol=0, atol=1e-6 * np.abs(sig.f_dot).max())
    sp_, sm = plan.signals(t + h), plan.signals(t - h)
    assert np.allclose(sig.f_ddot, (sp_.f_dot - sm.f_dot) / (2 * h), rtol=0, atol=1e-6 * np.abs(sig.f_ddot).max())


@pytest.mark.slow
def test_auto_truncation_and_divergence():
    beam, _ = problem(2)
    plan = make_plan(beam, Transfer(N="auto"))
    assert plan.N < 20 and plan.truncation <= 1e-12
    loose = make_plan(beam, Transfer(N="auto", tol=1e-4))
    assert loose.N < plan.N
    t = np.linspace(0, 3, 301)
    ref = make_plan(beam, Transfer(N=20)).signals(t).f
    assert np.abs(plan.signals(t).f - ref).max() <= 1e-12 * 0.4 * 10
    with pytest.raises(PlanError, match="does not converge.*T = 0.05"):
        make_plan(beam, Transfer(T=0.05, s=1.9, N="auto"))
    with pytest.raises(PlanError, match="transfer.N = 2 leaves (a remainder|terms that do not decrease)"):
        make_plan(beam, Transfer(T=0.3, N=2))


@pytest.mark.parametrize("kwargs, words", [
    (dict(T=0), ["transfer.T = 0", "> 0"]),
    (dict(T=-3), ["transfer.T = -3"]),
    (dict(T=float("inf")), ["transfer.T = inf"]),
    (dict(s=1.0), ["transfer.s = 1.0", "(1, 2)"]),
    (dict(s=2.5), ["transfer.s = 2.5"]),
    (dict(s=float("nan")), ["transfer.s = nan"]),
    (dict(N=-1), ["transfer.N = -1", "auto"]),
    (dict(N="many"), ["transfer.N = 'many'"]),
    (dict(tol=0), ["transfer.tol = 0"]),
    (dict(start="1 + ("), ["transfer.start", "is not a valid expression"]),
])
def test_bad_transfer(kwargs, words):
    with pytest.raises(PlanError) as info:
        Transfer(**kwargs)
    for w in words:
        assert w in str(info.value)


@pytest.mark.slow
def test_config_file(tmp_path):
    cfg = tmp_path / "plan.toml"
    cfg.write_text('[beam]\nm = 0.3\n[transfer]\nT = 4\ns = 1.6\nN = "auto"\nstart = 0\nend = "0.25"\n')
    beam, tr = load_config(cfg)
    assert float(beam.m) == 0.3 and tr.T == 4 and tr.s == 1.6 and tr.rest_to_rest
    plan = make_plan(beam, tr)
    assert plan.signals(np.array([4.0])).f[0] == pytest.approx(0.25, abs=1e-14)
    bad = tmp_path / "bad.toml"
    bad.write_text("[transfer]\nduration = 3\n")
    with pytest.raises(PlanError, match="unknown key.*duration"):
        load_config(bad)


# f, f_dot, f_ddot, tip at t = 0.3, 1.0, 1.5, 2.2 s, from tests/reference_plan.py (50 digits, shares no
# code with the planner); the test recomputes them, so the table documents rather than decides.
PAPER_VALUES = {
    1: [(1.4884358362882333, 1.4393375261867458, 4.516366605544086, 1.4940372940088924),
        (2.22926858818975, -0.633561313678244, -12.731721906594904, 2.352338370752665),
        (1.1455418513387343, -1.1701271733768956, -3.003245284835002, 1.0585656734029485),
        (0.00020405787315658713, -0.007522087878444342, 0.24827535040065316, -1.5529766880515763e-07)],
    2: [(0.4, 0.0, 0.0, 0.4),
        (0.39198683513112464, -0.13525275541655069, -1.7546540113034963, 0.39959363793541836),
        (0.2, -0.17576857391349823, 0.0, 0.2),
        (4.996661839540739e-05, -0.0018183942399058982, 0.059056148577648404, -2.1940307784122654e-08)],
}


@pytest.mark.slow
@pytest.mark.parametrize("number", [1, 2])
def test_paper_problems_match_independent_50_digit_plan(plans, number):
    from reference_plan import plan_reference

    plan = plans[number]
    tr = plan.transfer
    times = [0.3, 1.0, 1.5, 2.2]
    ref = np.array([[float(v) for v in row] for row in
                    plan_reference(plan.beam, tr.T, tr.s, tr.N, tr.start, tr.end, times)])
    assert np.allclose(ref, PAPER_VALUES[number], rtol=1e-12, atol=1e-30)
    sig = plan.signals(np.array(times))
    got = np.column_stack([sig.f, sig.f_dot, sig.f_ddot, sig.tip])
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(got - ref) <= 1e-13 * scale)
    if number == 2:  # the shape of the paper's Figure 2: holds 0.4 near 0, reaches 0 well before 3
        assert plan.f(np.array([0.25]))[0] == pytest.approx(0.4, abs=1e-9)
        assert abs(plan.f(np.array([2.5]))[0]) < 1e-8


@pytest.mark.slow
def test_sharp_step_near_s_one_is_refused_not_planned():
    """For s near 1 the step rises within ~1e-7 T: the size check must see it (regression)."""
    beam, _ = problem(2)
    for s in (1.03, 1.05, 1.1):
        with pytest.raises(PlanError, match=f"s = {s}"):
            make_plan(beam, Transfer(s=s, N=20))


def test_transfer_that_moves_nothing():
    beam, _ = problem(2)
    plan = make_plan(beam, Transfer(start=0, end=0, N="auto"))
    assert plan.N == 0 and np.all(plan.f(np.linspace(-1, 4, 11)) == 0)


def test_a_transfer_cannot_change_after_its_checks():
    # a changed field would be planned without its check and with the flat outputs of the old value
    import dataclasses

    t = Transfer()
    for name, value in (("start", 0.7), ("T", -1.0), ("p0", None)):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(t, name, value)
    moved = dataclasses.replace(t, start=0.7)  # a copy goes through the checks again
    assert (moved.p0.value, t.p0.value) == (0.7, 0.4)
    with pytest.raises(PlanError, match="transfer.T = -1"):
        dataclasses.replace(t, T=-1.0)

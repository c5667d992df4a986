"""Generating functions: exact closed forms, the Taylor route, boundary values, series coefficients."""

from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy as sp
from reference import c_from, rel_digits, taylor_reference

from flatbeam.symbolic.beam import Beam, x
from flatbeam.symbolic.closed_form import closed_forms, monomial_form
from flatbeam.symbolic.generating import generating_functions
from flatbeam.symbolic.sympy_route import nested_integrals, ode_residual
from flatbeam.symbolic.taylor import taylor_generating_functions

EXPERIMENT = Beam.experiment()
SECOND = Beam(rho="1 + x", EI="1 + x + x**2/2")  # EI not of the form c (1 + beta x)^p


@pytest.fixture(scope="module")
def exact20():
    return generating_functions(EXPERIMENT, N=20, digits=30)


@pytest.fixture(scope="module")
def reference20():
    b = EXPERIMENT
    return taylor_reference(b.rho.expr, b.EI.expr, b.L, b.m, b.J, 20)


def boundary(gf):
    return gf.g_L, gf.dg_L, gf.h_L, gf.dh_L


def test_family_detection():
    assert monomial_form(EXPERIMENT).p == 1 and monomial_form(EXPERIMENT).b == 3
    assert monomial_form(Beam(EI="2")).xi0 == 0
    assert monomial_form(Beam(EI="0.5*(1+2*x)**3")).p == 3
    assert monomial_form(Beam(EI="4*(1+x)**(3/2)")).p == Fraction(3, 2)
    assert monomial_form(SECOND) is None
    assert monomial_form(Beam(rho="exp(x)")) is None  # rho must be a polynomial


@pytest.mark.parametrize("beam", [EXPERIMENT, Beam(EI="2", rho="1+x**2"), Beam(EI="0.5*(1+2*x)**3"),
                                  Beam(EI="4*(1+x)**(3/2)", rho="2-x")], ids=["p=1", "const", "p=3", "p=3/2"])
def test_closed_forms_satisfy_ode_and_initial_conditions_exactly(beam):
    cf = closed_forms(beam, 20)
    assert all(g_ok and h_ok for g_ok, h_ok in cf.residuals())


def test_residual_check_can_fail():
    cf = closed_forms(EXPERIMENT, 3)
    cf.g[2] = cf.g[2].scale(Fraction(1000001, 1000000))
    assert cf.residuals()[1] == (False, True)


@pytest.mark.slow
def test_closed_form_matches_plain_sympy_integration():
    """g_k, h_k for k <= 2 by sympy.integrate of the paper's nested integrals (an independent route)."""
    cf = closed_forms(EXPERIMENT, 2)
    b = EXPERIMENT
    g_tip = -b.m * sp.integrate(sp.integrate(x / b.EI.expr, (x, 0, x)), (x, 0, x))
    h_tip = b.J * sp.integrate(sp.integrate(1 / b.EI.expr, (x, 0, x)), (x, 0, x))
    g, h = sp.Integer(1), x
    for k in (1, 2):
        g = nested_integrals(b, k, g, g_tip if k == 1 else 0)
        h = nested_integrals(b, k, h, h_tip if k == 1 else 0)
        for mine, theirs in ((cf.sympy_expr(cf.g[k]), g), (cf.sympy_expr(cf.h[k]), h)):
            for pt in (sp.Rational(1, 7), sp.Rational(1, 2)):
                a, c = sp.N(mine.subs(x, pt), 60), sp.N(theirs.subs(x, pt), 60)
                assert abs(a - c) <= abs(c) * sp.Float("1e-45")


@pytest.mark.slow
def test_boundary_values_agree_with_independent_taylor_reference(exact20, reference20):
    """>= 25 significant digits for k <= 20, and c_l to >= 20 digits."""
    for ref, mine in zip(reference20, boundary(exact20)):
        for k in range(1, 21):
            assert rel_digits(ref[k], mine[k]) >= 25, k
    c_ref = c_from(reference20)
    c = exact20.coefficients().input
    for l in range(21):
        assert rel_digits(c_ref[l], c[l]) >= 20, l


def test_two_precisions_agree(exact20):
    more = generating_functions(EXPERIMENT, N=20, digits=60)
    for a, b in zip(boundary(exact20), boundary(more)):
        for k in range(21):
            assert rel_digits(a[k], b[k]) >= 30


def test_uniform_beam_without_tip_mass_is_analytic():
    """m = J = 0, uniform: g_k = (-rho/EI)^k x^4k/(4k)!, h_k = (-rho/EI)^k x^(4k+1)/(4k+1)!."""
    beam = Beam(L="0.8", m=0, J=0, rho="2", EI="3")
    gf = generating_functions(beam, N=12, digits=30)
    assert gf.methods == ["exact"] * 13
    num = taylor_generating_functions(beam, 12).boundary()
    mpmath.mp.dps = 40
    a = mpmath.mpf(2) / 3
    L = mpmath.mpf("0.8")
    for k in range(13):
        g = (-a) ** k * L ** (4 * k) / mpmath.factorial(4 * k)
        h = (-a) ** k * L ** (4 * k + 1) / mpmath.factorial(4 * k + 1)
        assert rel_digits(gf.g_L[k], g) > 28 and rel_digits(gf.h_L[k], h) > 28
        assert abs(num[0][k] - float(g)) <= 1e-14 * abs(float(g))
        assert abs(num[2][k] - float(h)) <= 1e-14 * abs(float(h))
    mpmath.mp.dps = 15


def test_float64_fallback_relative_accuracy_experiment(exact20):
    num = taylor_generating_functions(EXPERIMENT, 20).boundary()
    for ref, got in zip(boundary(exact20), num):
        for k in range(1, 21):
            assert abs(got[k] - float(ref[k])) <= 1e-13 * abs(float(ref[k])), k


def test_float64_fallback_against_arbitrary_precision_second_beam():
    num = taylor_generating_functions(SECOND, 20).boundary()
    mp = taylor_generating_functions(SECOND, 20, dps=34).boundary()
    for ref, got in zip(mp, num):
        for k in range(1, 21):
            assert abs(got[k] - float(ref[k])) <= 1e-13 * abs(float(ref[k])), k


@pytest.mark.slow
def test_arbitrary_precision_mode_against_independent_reference():
    b = SECOND
    ref = taylor_reference(b.rho.expr, b.EI.expr, b.L, b.m, b.J, 12, dps=50)
    mp = taylor_generating_functions(b, 12, dps=34).boundary()
    for r, got in zip(ref, mp):
        for k in range(1, 13):
            assert rel_digits(r[k], got[k]) >= 30, k


@pytest.mark.slow
def test_auto_method_is_deterministic_and_sympy_only_on_request():
    gf = generating_functions(SECOND, N=6, digits=20)
    assert gf.methods == ["exact"] + ["taylor"] * 6 and gf.taylor_dps is not None  # arbitrary precision
    assert gf.checks["ode_residual_taylor"] < 1e-20 and gf.checks["route_agreement"] < 1e-12
    sy = generating_functions(SECOND, N=1, digits=20, method="sympy")
    assert sy.methods == ["exact", "sympy"]
    g1, h1 = sy.expressions(1)
    pts = [sp.Rational(1, 5), sp.Rational(9, 20)]
    assert ode_residual(SECOND, 1, g1, sp.Integer(1), pts) < 1e-30
    assert ode_residual(SECOND, 1, h1, x, pts) < 1e-30
    # the sympy closed form and the Taylor route are independent: they must agree
    for vals, ref in zip(boundary(sy), boundary(gf)):
        assert rel_digits(vals[1], ref[1]) >= 20
    assert gf.expressions(1) is None
    assert "atan" in gf.latex(1)  # computed by sympy on request, not by a time budget


def test_callable_profiles_match_expressions():
    as_callable = Beam(rho=lambda s: 1 + s, EI=lambda s: 1 + s + s * s / 2)
    a = taylor_generating_functions(as_callable, 20).boundary()
    b = taylor_generating_functions(SECOND, 20).boundary()
    for u, v in zip(a, b):
        assert np.allclose(u[1:], v[1:], rtol=1e-13, atol=0)
    gf = generating_functions(as_callable, N=4, digits=12)
    assert gf.methods[1:] == ["taylor"] * 4 and gf.taylor_dps is not None  # callables in mpmath too
    as_float_callable = Beam(rho=lambda s: np.asarray(1 + s, dtype=float), EI=lambda s: 1 + s + s * s / 2)
    gf = generating_functions(as_float_callable, N=4, digits=12)
    assert gf.taylor_dps is None and gf.digits_guaranteed == 12
    assert generating_functions(as_float_callable, N=4, digits=15).digits_guaranteed == 13
    # a callable that computes in mpmath gives the arbitrary-precision mode too; one in floats cannot
    mp_gf = generating_functions(as_callable, N=4, digits=30)
    assert mp_gf.methods[1:] == ["taylor"] * 4 and mp_gf.taylor_dps is not None
    floats_only = Beam(rho=lambda s: float(1 + s), EI=lambda s: 1 + s + s * s / 2)
    with pytest.raises(ValueError, match="beam.rho.*returns float cannot be evaluated beyond float64"):
        generating_functions(floats_only, N=4, digits=30)


def test_values_inside_the_beam(exact20):
    cf = exact20.closed
    xs = [Fraction(1, 10), Fraction(1, 4), Fraction(2, 5)]
    vals = exact20.values([float(v) for v in xs])
    d2 = exact20.values([float(v) for v in xs], derivative=2)
    for i, xv in enumerate(xs):
        xi = cf.form.xi_of_x(xv)
        for k in (1, 7, 20):
            for fam, col in ((cf.g, 0), (cf.h, 1)):
                ref = float(fam[k].evaluate_adaptive(xi, 20))
                assert abs(vals[k, i, col] - ref) <= 1e-13 * abs(ref)
                ref2 = float(cf.derivative_x(cf.derivative_x(fam[k])).evaluate_adaptive(xi, 20))
                assert abs(d2[k, i, col] - ref2) <= 1e-11 * abs(ref2)


def test_series_coefficients_structure(exact20):
    co = exact20.coefficients()
    assert co.input[0] == 1 and co.tip[0] == 1 and co.tip_slope[0] == 0
    # profile coefficients at the ends reproduce the boundary series
    prof = co.profile([0.0, float(EXPERIMENT.L)])
    for l in range(8):
        assert abs(prof[l, 0] - float(co.tip[l])) <= 1e-12 * abs(float(co.tip[l])) + 1e-300
        assert abs(prof[l, 1] - float(co.input[l])) <= 1e-9 * abs(float(co.input[l]))
    slope = co.profile([0.0, float(EXPERIMENT.L)], derivative=1)
    assert abs(slope[:, 1]).max() < 1e-12  # w_x(L, t) = 0 term by term
    assert np.allclose(slope[:8, 0], co.as_float("tip_slope")[:8], rtol=1e-11, atol=0)


def test_cantilever_frequency_equation():
    """m = J = 0, uniform: sum c_l lambda^l = (1 + cosh z cos z)/2 at lambda = -omega^2 (derived in
    the test docstring of test_uniform_beam...): its roots are the clamped-free frequencies."""
    L, rho, EI = 1, 2, 5
    gf = generating_functions(Beam(L=L, m=0, J=0, rho=rho, EI=EI), N=40, digits=40)
    c = [float(v) for v in gf.coefficients().input]
    lam = np.roots(c[::-1])
    omegas = np.sort(np.sqrt(-lam[np.abs(lam.imag) < 1e-6 * np.abs(lam)].real))[:3]
    z = [mpmath.findroot(lambda s: 1 + mpmath.cosh(s) * mpmath.cos(s), z0) for z0 in (1.9, 4.7, 7.9)]
    want = [float(zz) ** 2 * np.sqrt(EI / rho) / L**2 for zz in z]
    assert np.allclose(omegas, want, rtol=1e-9)


@pytest.mark.parametrize("kwargs, words", [
    (dict(N=-1), ["N = -1", "whole number"]),
    (dict(N=2.5), ["N = 2.5"]),
    (dict(N=10**6), ["N = 1000000", "[0, 200]"]),
    (dict(digits=0), ["digits = 0"]),
    (dict(method="magic"), ["method = 'magic'", "auto, exact"]),
])
def test_bad_arguments(kwargs, words):
    with pytest.raises(ValueError) as info:
        generating_functions(EXPERIMENT, **kwargs)
    for w in words:
        assert w in str(info.value)


def test_exact_method_refuses_other_profiles():
    with pytest.raises(ValueError, match="method = 'exact'.*EI = "):
        generating_functions(SECOND, N=2, method="exact")


def test_numeric_bad_arguments():
    with pytest.raises(ValueError, match="dps = 5"):
        taylor_generating_functions(EXPERIMENT, 3, dps=5)
    gf = taylor_generating_functions(EXPERIMENT, 3)
    with pytest.raises(ValueError, match=r"x must lie in \[0, L\]"):
        gf.values([0.7])


def test_equal_inputs_are_computed_once_per_process_and_equal_a_fresh_computation():
    a = generating_functions(Beam(rho="1 + x", EI="1 + x + x**2/2"), N=5, digits=20)
    b = generating_functions(Beam(rho="1+x", EI="1 + x + 0.5*x**2"), N=5, digits=20)  # the same beam, spelt anew
    assert b is a
    fresh = generating_functions(SECOND, N=5, digits=20, cache=False)
    assert fresh is not a and boundary(fresh) == boundary(a) and fresh.methods == a.methods
    # any other input is its own entry: digits, N, method, the tip mass
    assert generating_functions(SECOND, N=5, digits=21) is not a
    assert generating_functions(SECOND, N=4, digits=20) is not a
    assert generating_functions(SECOND, N=5, digits=20, method="taylor") is not a
    assert generating_functions(Beam(rho="1 + x", EI="1 + x + x**2/2", m="0.3"), N=5, digits=20) is not a
    # a callable profile is never a key: its values are not known from the object
    as_callable = Beam(rho=lambda s: 1 + s, EI="1 + x + x**2/2")
    assert generating_functions(as_callable, N=3, digits=12) is not generating_functions(as_callable, N=3, digits=12)

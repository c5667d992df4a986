"""Truncated power series arithmetic against mpmath.taylor and sympy series."""

import mpmath
import numpy as np
import pytest
import sympy

from flatbeam.symbolic import tps

DPS = 40
K = 14
POINTS = ["0.3", "0.55", "1.7"]  # expansion points, all series at once
SCALE = "0.25"                   # u = (x - x0)/SCALE keeps coefficients O(1)


@pytest.fixture(autouse=True)
def precision():
    with mpmath.workdps(DPS):
        yield


def mp_variable():
    x0 = np.array([mpmath.mpf(p) for p in POINTS], dtype=object)
    return tps.variable(x0, K, mpmath.mpf(SCALE))


def const(c):
    return tps.constant(c, K)[:, None]  # broadcasts against the points


def float_variable():
    return tps.variable(np.array([float(p) for p in POINTS]), K, float(SCALE))


def reference(f):
    """Coefficients of f(x0 + SCALE*u) by mpmath.taylor, (K+1, points)."""
    h = mpmath.mpf(SCALE)
    cols = [mpmath.taylor(f, mpmath.mpf(p), K, chop=False) for p in POINTS]
    return np.array([[c[n] * h ** n for c in cols] for n in range(K + 1)],
                    dtype=object)


def max_rel_error(c, ref):
    """Worst |c - ref| over the orders, relative to max |ref| per point."""
    err = np.abs((c - ref).astype(object)).max(axis=0)
    size = np.abs(ref).max(axis=0)
    return max(float(e / s) for e, s in zip(err, size))


# (name, series expression built from x = variable, mpmath closed form)
CASES = [
    ("mul", lambda x: tps.mul(x, tps.mul(x, x)), lambda t: t ** 3),
    ("reciprocal", lambda x: tps.reciprocal(x), lambda t: 1 / t),
    ("div", lambda x: tps.div(tps.exp(x), x + const(1)),
     lambda t: mpmath.exp(t) / (t + 1)),
    ("power", lambda x: tps.power(x, -mpmath.mpf(1) / 3),
     lambda t: t ** (-mpmath.mpf(1) / 3)),
    ("power_integer", lambda x: tps.power(x - const(2), -3),
     lambda t: (t - 2) ** -3),
    ("exp", lambda x: tps.exp(x), mpmath.exp),
    ("log", lambda x: tps.log(x), mpmath.log),
    ("sin", lambda x: tps.sin_cos(x)[0], mpmath.sin),
    ("cos", lambda x: tps.sin_cos(x)[1], mpmath.cos),
    ("sqrt", lambda x: tps.sqrt(x), mpmath.sqrt),
    ("composition",
     lambda x: tps.exp(tps.mul(tps.sin_cos(x)[0],
                               tps.log(tps.power(tps.sqrt(x), 2.5)))),
     lambda t: mpmath.exp(mpmath.sin(t) * mpmath.log(mpmath.sqrt(t) ** 2.5))),
    ("gevrey_like",  # the shape of the Gevrey step's psi0
     lambda x: tps.exp(-tps.power(tps.mul(x, const(2) - x), -mpmath.mpf(2))),
     lambda t: mpmath.exp(-(t * (2 - t)) ** -2)),
    # h * int_0^u exp(x0 + h u') du' + 1/2: the exp series, constant term 1/2
    ("integrate", lambda x: tps.integrate(tps.exp(x) * float(SCALE), 0.5),
     mpmath.exp),
]


@pytest.mark.parametrize("name,series,func", CASES, ids=[c[0] for c in CASES])
def test_object_mode_40_digits(name, series, func):
    c = series(mp_variable())
    assert c.dtype == object and c.shape == (K + 1, len(POINTS))
    ref = reference(func)
    if name == "integrate":  # the constant term is c0, not the value
        ref[0] = [mpmath.mpf("0.5")] * len(POINTS)
    assert max_rel_error(c, ref) < 1e-37


@pytest.mark.parametrize("name,series,func", CASES, ids=[c[0] for c in CASES])
def test_float64(name, series, func):
    c = series(float_variable())
    assert c.dtype == np.float64 and c.shape == (K + 1, len(POINTS))
    ref = reference(func)
    if name == "integrate":
        ref[0] = [mpmath.mpf("0.5")] * len(POINTS)
    assert max_rel_error(c, ref) < 1e-13


def test_against_sympy_series():
    x = sympy.symbols("x")
    expr = sympy.exp(x) * sympy.cos(x) / (1 + x ** 2) + sympy.sqrt(1 + x)
    poly = sympy.series(expr, x, 0, K + 1).removeO()
    ref = [mpmath.mpf(sympy.Rational(poly.coeff(x, n)).p)
           / sympy.Rational(poly.coeff(x, n)).q for n in range(K + 1)]
    u = tps.variable(mpmath.mpf(0), K)
    one = tps.constant(mpmath.mpf(1), K)
    cos = tps.sin_cos(u)[1]
    got = tps.div(tps.mul(tps.exp(u), cos), one + tps.mul(u, u)) \
        + tps.sqrt(one + u)
    assert max(abs(g - r) for g, r in zip(got, ref)) < 1e-37


def test_derivative_and_to_derivatives():
    x0, h = mpmath.mpf("0.7"), mpmath.mpf("0.5")
    c = tps.exp(tps.mul(tps.variable(x0, K, h), tps.constant(2, K)))  # e^(2x)
    d = tps.to_derivatives(c, h)
    for n in range(K + 1):  # d^n/dx^n e^(2x) = 2^n e^(2x)
        assert abs(d[n] / (2 ** n * mpmath.exp(2 * x0)) - 1) < 1e-37
    dc = tps.derivative(c)  # d/du of e^(2(x0 + h u)) = 2h e^(...)
    assert dc.shape == (K,)
    assert max(abs(a - 2 * h * b) for a, b in zip(dc, c[:-1])) < 1e-35
    df = tps.to_derivatives(tps.exp(tps.variable(0.7, K, 0.5) * 2), 0.5)
    assert np.allclose(df, [2.0 ** n * np.exp(1.4) for n in range(K + 1)],
                       rtol=1e-14)


def test_trailing_dimensions_broadcast():
    x0 = np.linspace(0.5, 2.0, 6).reshape(2, 3)
    x = tps.variable(x0, 8)
    c = tps.log(tps.exp(x))
    assert c.shape == (9, 2, 3)
    assert np.allclose(c, x, atol=1e-14)
    flat = tps.log(tps.exp(tps.variable(x0.ravel(), 8)))
    assert np.allclose(c.reshape(9, -1), flat, rtol=1e-15, atol=0)


def test_variable_and_constant():
    c = tps.variable(1.5, 3, 2.0)
    assert c.dtype == np.float64 and list(c) == [1.5, 2.0, 0.0, 0.0]
    assert tps.variable(mpmath.mpf(1), 3).dtype == object
    assert list(tps.variable(1.0, 0)) == [1.0]
    assert list(tps.constant(3, 2)) == [3.0, 0.0, 0.0]
    for bad in (-1, 2.0, True):
        with pytest.raises(ValueError, match=r"K \(truncation order\) = .*: must be a whole number >= 0"):
            tps.variable(0.0, bad)


def test_mismatched_lengths():
    a, b = tps.variable(1.0, 4), tps.variable(1.0, 5)
    with pytest.raises(ValueError, match="mul: series a and b .* 5 and 6"):
        tps.mul(a, b)
    with pytest.raises(ValueError, match="div: series a and b .* 5 and 6"):
        tps.div(a, b)


@pytest.mark.parametrize("func,arg", [
    (tps.reciprocal, "a"), (tps.log, "a"), (tps.sqrt, "a"),
    (lambda a: tps.power(a, 0.5), "a"), (lambda a: tps.power(a, -2), "a"),
    (lambda b: tps.div(tps.variable(np.ones(2), 3), b), "b"),
])
def test_zero_leading_coefficient(func, arg):
    zero_lead = tps.variable(np.array([1.0, 0.0]), 3)
    with pytest.raises(ValueError, match=rf"{arg}\[0\] must be .*1 offending"):
        func(zero_lead)


@pytest.mark.parametrize("func", [tps.log, tps.sqrt,
                                  lambda a: tps.power(a, 1 / 3)])
def test_negative_leading_coefficient_for_real_results(func):
    with pytest.raises(ValueError, match=r"a\[0\] must be positive"):
        func(tps.variable(-1.0, 3))
    assert np.allclose(tps.power(tps.variable(-2.0, 2), 2), [4.0, -4.0, 1.0])


def test_bad_series_arguments():
    with pytest.raises(ValueError, match="exp: series a .* scalar"):
        tps.exp(1.0)
    with pytest.raises(ValueError, match="exp: series a must hold real"):
        tps.exp(np.array(["x", "y"]))
    with pytest.raises(ValueError, match="power: exponent alpha must be fin"):
        tps.power(tps.variable(1.0, 2), float("inf"))

"""The Gevrey step psi(t; T, s) against an independent mpmath evaluation.

The reference differentiates the closed-form psi0 numerically with
mpmath.taylor at 50 digits and integrates it with mpmath.quad; it shares no
code with the implementation (which uses Taylor-mode arithmetic and
Gauss-Legendre panels in float64).
"""

import functools
import math
import re

import mpmath
import numpy as np
import pytest

from flatbeam.fmu_planner.gevrey import GevreyStep, gevrey_step

DPS = 50
ORDER = 44                # 2N + 4 for N = 20
TOL = 1e-12               # |error| <= TOL * sup_t |psi^(k)|
S_VALUES = (1.2, 1.5, 1.9)
T_VALUES = (0.5, 1.0, 3.0)


def _dyadic(x):
    # multiples of 2^-40: T*tau, T - T*tau and T - 2*T*tau are then exact in
    # float64 for every T above, so one reference in tau serves all T
    return round(x * 2.0 ** 40) / 2.0 ** 40


# Scaled times tau = t/T on [0, 1/2]; sup |psi^(k)| lies near 1/2 for s = 1.2
# and ever closer to the ends as k grows for s = 1.9.  The first two are
# within 1e-4 of the end.
LEFT = np.array([_dyadic(x) for x in (
    1e-5, 5e-5, 1e-3, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.08, 0.12, 0.17,
    0.23, 0.3, 0.36, 0.41, 0.44, 0.46, 0.47, 0.48, 0.485, 0.49, 0.495, 0.5)])
TAU = np.concatenate(([0.0], LEFT, 1.0 - LEFT[-2::-1], [1.0]))


def _g(s):
    """psi0(tau) * exp(4^sigma) for T = 1, at the current mpmath precision."""
    sigma = 1 / (mpmath.mpf(s) - 1)
    return lambda x: mpmath.exp(4 ** sigma - (x * (1 - x)) ** -sigma)


def _integral(s):
    g = _g(s)
    return 2 * mpmath.quad(g, [0, 0.25, 0.4, 0.45, 0.48, 0.49, 0.5])


def _point_reference(g, J, x):
    """psi^(k)(x), k = 0..ORDER, for T = 1 at one interior point x."""
    if x <= 0.5:
        psi = 1 - mpmath.quad(g, [0, x]) / J
    else:
        psi = mpmath.quad(g, [x, 1]) / J
    c = mpmath.taylor(g, x, ORDER - 1, chop=False)  # Taylor coefficients
    return [psi] + [-mpmath.factorial(k) * c[k] / J for k in range(ORDER)]


@functools.cache
def reference(s):
    """(psi^(k)(tau) on TAU for T = 1 as mpf, shape (ORDER+1, len(TAU)); J)."""
    with mpmath.workdps(DPS):
        g, J = _g(s), _integral(s)
        left = np.array([_point_reference(g, J, mpmath.mpf(x)) for x in LEFT],
                        dtype=object).T
    # psi(1 - tau) = 1 - psi(tau), psi^(k)(1 - tau) = (-1)^(k-1) psi^(k)(tau)
    sign = np.array([-1] + [(-1) ** (k - 1) for k in range(1, ORDER + 1)])
    right = sign[:, None] * left[:, -2::-1]
    right[0] += 1
    ends = np.zeros((ORDER + 1, 1), dtype=object)
    start, stop = ends.copy(), ends.copy()
    start[0] = 1
    return np.hstack([start, left, right, stop]), J


def scaled(ref, T):
    """psi^(k)(t; T) = T^-k psi^(k)(t/T; 1)."""
    return ref * np.array([mpmath.mpf(T) ** -k for k in range(ORDER + 1)],
                          dtype=object)[:, None]


def sup(s, T):
    return np.abs(scaled(reference(s)[0], T)).max(axis=1)


def error_ratios(got, ref, norm):
    """max_t |got - ref| / norm for every order k."""
    with mpmath.workdps(DPS):
        err = np.abs(got.astype(object) - ref).max(axis=1)
        return np.array([float(e / n) for e, n in zip(err, norm)])


@pytest.mark.slow
@pytest.mark.parametrize("T", T_VALUES)
@pytest.mark.parametrize("s", S_VALUES)
def test_all_orders_match_mpmath(s, T):
    t = T * TAU
    assert np.array_equal(t / T, TAU)  # the reference's points exactly
    ref = scaled(reference(s)[0], T)
    ratios = error_ratios(gevrey_step(t, T, s, ORDER), ref, sup(s, T))
    assert ratios.max() <= TOL, f"worst order k = {ratios.argmax()}"


@pytest.mark.slow
@pytest.mark.parametrize("s", S_VALUES)
def test_non_dyadic_times(s):
    # t/T and T - t rounded, as for a planner's time grid
    T = 3.0
    t = np.array([2.345678e-4, 0.0456789, 0.7654321, 1.4987654, 1.5012345,
                  2.2345678, 2.9876543, 2.99987654])
    with mpmath.workdps(DPS):
        g, J = _g(s), _integral(s)
        ref = np.array([_point_reference(g, J, mpmath.mpf(x) / 3) for x in t],
                       dtype=object).T
    ratios = error_ratios(gevrey_step(t, T, s, ORDER), scaled(ref, T),
                          sup(s, T))
    assert ratios.max() <= TOL, f"worst order k = {ratios.argmax()}"


@pytest.mark.slow
@pytest.mark.parametrize("s", S_VALUES)
def test_normalising_integral(s):
    with mpmath.workdps(DPS):
        J = reference(s)[1]
        assert abs(GevreyStep(2.0, s).integral / J - 1) < 1e-15


@pytest.mark.parametrize("s", S_VALUES)
def test_end_values_exact(s):
    T = 1.7
    d = gevrey_step([-5.0, 0.0, T, T + 1e-9, 1e300], T, s, ORDER)
    assert np.array_equal(d[0], [1, 1, 0, 0, 0])
    assert not d[1:].any()


@pytest.mark.slow
@pytest.mark.parametrize("s", S_VALUES + (1.03, 1.999))
def test_finite_and_negligible_near_the_ends(s):
    T = 1.0
    gap = np.concatenate(([5e-324], np.logspace(-300, -4, 75)))
    t = np.concatenate((gap, T - gap))  # T - gap rounds to T for tiny gaps
    d = gevrey_step(t, T, s, ORDER)
    assert np.isfinite(d).all()
    assert np.all((d[0] >= 0) & (d[0] <= 1))
    if s in S_VALUES:
        assert np.all(np.abs(d[1:]) <= TOL * sup(s, T)[1:, None])
        assert np.all(np.minimum(d[0], 1 - d[0]) <= TOL)


@pytest.mark.parametrize("s", S_VALUES)
def test_symmetry(s):
    T = 2.5
    t = T * np.arange(2 ** 10 + 1) / 2 ** 10  # T - t exact
    d, m = gevrey_step(t, T, s, ORDER), gevrey_step(T - t, T, s, ORDER)
    sign = np.array([(-1) ** (k - 1) for k in range(ORDER + 1)])[:, None]
    mirrored = sign * m
    mirrored[0] = 1 - m[0]
    norm = np.abs(d).max(axis=1)[:, None]
    assert np.all(np.abs(d - mirrored) <= 1e-13 * norm)


def test_shapes_and_class():
    step = GevreyStep(2.0, 1.5)
    assert step.derivatives(0.3, 5).shape == (6,)
    assert step.derivatives(np.zeros((2, 3)), 4).shape == (5, 2, 3)
    assert step.derivatives([0.1, 1.0], 0).shape == (1, 2)
    t = np.linspace(0, 2.0, 101)
    assert np.array_equal(step.derivatives(t, 10),
                          gevrey_step(t, 2.0, 1.5, 10))
    # any order: the first rows do not depend on how many are asked for
    high = step.derivatives(t, 70)
    assert np.array_equal(high[:11], gevrey_step(t, 2.0, 1.5, 10))
    assert np.isfinite(high).all()


BAD_T = [0, -1.0, math.nan, math.inf, "1", [1.0, 2.0], None]
BAD_S = [1, 2, 0.5, 2.5, math.nan, -math.inf, "1.5"]


@pytest.mark.parametrize("T", BAD_T)
def test_bad_T(T):
    calls = (lambda: gevrey_step(0.1, T, 1.5, 2), lambda: GevreyStep(T, 1.5))
    for call in calls:
        with pytest.raises(ValueError, match=r"T = " + _re(T) + r": must be a finite number > 0"):
            call()


@pytest.mark.parametrize("s", BAD_S)
def test_bad_s(s):
    calls = (lambda: gevrey_step(0.1, 1.0, s, 2), lambda: GevreyStep(1.0, s))
    for call in calls:
        with pytest.raises(ValueError, match=r"s = " + _re(s) + r": must be a finite number in \(1, 2\)"):
            call()


def test_s_too_close_to_one():
    with pytest.raises(ValueError, match=r"s = 1.01 is too close to 1"):
        GevreyStep(1.0, 1.01)


@pytest.mark.parametrize("t", [math.nan, math.inf, [0.1, -math.inf]])
def test_bad_t(t):
    with pytest.raises(ValueError, match=r"t must be finite everywhere, got "
                       r"-?(nan|inf)"):
        gevrey_step(t, 1.0, 1.5, 2)


@pytest.mark.parametrize("order", [-1, 2.5, 3.0, "3", True, None])
def test_bad_order(order):
    with pytest.raises(ValueError, match=r"order = " + _re(order) + r": must be a whole number >= 0"):
        GevreyStep(1.0, 1.5).derivatives(0.1, order)
    with pytest.raises(ValueError, match=r"order = .*: must be"):
        gevrey_step(0.1, 1.0, 1.5, order)


def _re(value):
    return re.escape(repr(value))

"""The shaper baselines (integration.shapers) against their closed forms and defining properties."""

import math

import numpy as np
import pytest
import scipy.optimize

from flatbeam.common.errors import InputError
from flatbeam.integration.shapers import SHAPERS, VTOL, ei, shaper, si, zvd, zvdd

W = 5.94  # rad/s (Problem 2's first mode, any value would do)
R = np.linspace(0.3, 1.7, 140001)  # omega / omega_design


def _band(V, r=R, level=VTOL):
    """The contiguous interval around r = 1 where V <= level (V sampled on r)."""
    ok = V <= level + 1e-12
    i = int(np.argmin(np.abs(r - 1)))
    a = b = i
    while a > 0 and ok[a - 1]:
        a -= 1
    while b < r.size - 1 and ok[b + 1]:
        b += 1
    return r[a], r[b]


def test_every_shaper_is_a_convex_combination_and_zv_family_zeroes_the_design_frequency():
    for name, make in SHAPERS.items():
        s = make(W)
        assert abs(s.amplitudes.sum() - 1) < 1e-15 and np.all(s.amplitudes >= 0) and s.times[0] == 0, name
        assert np.all(np.diff(s.times) > 0)
        v = s.vibration(W)[0]
        assert v == pytest.approx(VTOL, abs=1e-15) if name == "EI" else v < 1e-15, (name, v)
    periods = {"ZV": 0.5, "ZVD": 1.0, "ZVDD": 1.5, "MZV": 2 / 3, "EI": 1.0, "2-hump EI": 1.5}
    for name, p in periods.items():
        assert SHAPERS[name](W).duration == pytest.approx(p * 2 * math.pi / W, rel=1e-15), name


def test_insensitivity_widths_at_five_percent_vibration():
    """ZV, ZVD, ZVDD: V = |cos(pi r / 2)|^n, width 4 asin(0.05^(1/n)) / pi; MZV: V = |sin(pi r)| /
    (3 |sin(pi r / 3)|); EI 0.40 and 2-hump EI 0.72 (Singhose's tables), each of whose humps peaks at
    exactly Vtol (their definition)."""
    for name, n in (("ZV", 1), ("ZVD", 2), ("ZVDD", 3)):
        lo, hi = _band(SHAPERS[name](W).vibration(R * W))
        assert hi - lo == pytest.approx(4 * math.asin(VTOL ** (1 / n)) / math.pi, abs=2e-5), name
        assert np.allclose(SHAPERS[name](W).vibration(R * W), np.abs(np.cos(np.pi * R / 2)) ** n, atol=1e-14)
    mzv = lambda r: abs(math.sin(math.pi * r)) / (3 * abs(math.sin(math.pi * r / 3))) - VTOL  # noqa: E731
    width = scipy.optimize.brentq(mzv, 1.0001, 1.3) - scipy.optimize.brentq(mzv, 0.7, 0.9999)
    lo, hi = _band(SHAPERS["MZV"](W).vibration(R * W))
    assert hi - lo == pytest.approx(width, abs=2e-5)
    for name, literature in (("EI", 0.40), ("2-hump EI", 0.72)):
        V = SHAPERS[name](W).vibration(R * W)
        lo, hi = _band(V)
        assert hi - lo == pytest.approx(literature, abs=0.006), (name, hi - lo)
        inside = (R > lo) & (R < hi)
        humps = np.flatnonzero(inside[1:-1] & (V[1:-1] > V[:-2]) & (V[1:-1] >= V[2:])) + 1
        assert len(humps) == (1 if name == "EI" else 2)
        for i in humps:  # the sampled maximum: Vtol to the grid's resolution
            peak = -scipy.optimize.minimize_scalar(lambda r: -SHAPERS[name](W).vibration(r * W)[0],
                                                   bounds=(R[i - 1], R[i + 1]), method="bounded",
                                                   options={"xatol": 1e-12}).fun
            assert peak == pytest.approx(VTOL, abs=1e-9), name


def test_zvd_derivative_and_zvdd_second_derivative_vanish_at_the_design_frequency():
    """d/domega A = -i sum A_i t_i exp(-i omega t_i): zero for ZVD (and ZVDD, with the second derivative);
    ZV's is not, so V grows linearly there and ZVD's quadratically."""
    def derivative(s, k):
        return abs(np.sum(s.amplitudes * s.times**k * np.exp(-1j * W * s.times)))

    assert derivative(zvd(W), 1) < 1e-15 * zvd(W).duration
    assert derivative(zvdd(W), 1) < 1e-15 * zvdd(W).duration and derivative(zvdd(W), 2) < 1e-14 * zvdd(W).duration**2
    assert derivative(shaper("ZV", W), 1) > 0.1 * shaper("ZV", W).duration
    eps = 1e-3
    for s, order in ((shaper("ZV", W), 1), (zvd(W), 2), (zvdd(W), 3)):
        ratio = s.vibration(W * (1 + 2 * eps))[0] / s.vibration(W * (1 + eps))[0]
        assert ratio == pytest.approx(2**order, rel=1e-2), s.name


@pytest.mark.slow  # about 5 s: the SI design over the band
def test_si_over_the_ei_band_is_no_longer_than_ei_and_keeps_vtol():
    """SI's programme over the band where EI keeps V <= 5 % (from EI's closed form
    V(r) = |(1 + Vtol)/2 cos(pi r) + (1 - Vtol)/2|): a train at most one grid step longer than EI's
    one period, with V <= Vtol over the band (checked between its design frequencies too)."""
    def ei_closed(r):
        return abs((1 + VTOL) / 2 * math.cos(math.pi * r) + (1 - VTOL) / 2) - VTOL

    lo = scipy.optimize.brentq(ei_closed, 0.7, 0.85)
    hi = scipy.optimize.brentq(ei_closed, 1.15, 1.3)
    assert np.allclose(ei(W).vibration(R * W), [ei_closed(r) + VTOL for r in R], atol=1e-14)
    s = si(lo * W, hi * W)
    assert abs(s.amplitudes.sum() - 1) < 1e-12 and np.all(s.amplitudes > 0)
    step = 2 * math.pi / (0.5 * (lo + hi) * W) / 400
    assert s.duration <= ei(W).duration + step + 1e-12
    band = np.linspace(lo, hi, 4001) * W
    assert s.vibration(band).max() <= VTOL * (1 + 1e-3)


def test_bad_shaper_options_are_one_line_errors():
    for call, msg in ((lambda: shaper("ZX", W), r"shaper = 'ZX': must be one of ZV"),
                      (lambda: shaper("ZV", -1.0), r"omega = -1.0: must be a finite frequency > 0"),
                      (lambda: ei(W, vtol=1.5), r"vtol = 1.5: must be a vibration share in \(0, 1\)"),
                      (lambda: si(6.0, 5.0), r"SI band = \[6.0, 5.0\]: must satisfy 0 < low < high")):
        with pytest.raises(InputError, match=msg):
            call()

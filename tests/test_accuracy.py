"""Section 5 of issue 12: every printed digit of a non-polynomial profile is right.

The reference (tests/reference_analytic.py) shares no code with symbolic/taylor.py; it is
itself checked against the exact closed forms, against mpmath.odefun and against a second
step/order setting of its own. The package runs at mpmath's default precision (as the CLI
does), so a conversion outside the working precision would show here.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path

import mpmath
import pytest
from reference_analytic import (
    boundary_values,
    coefficients_from,
    constant,
    cos_series,
    exp_series,
    odefun_values,
    poly_series,
)

from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import generating_functions

pytestmark = pytest.mark.slow  # 60-digit references: about two minutes in all

ROOT = Path(__file__).resolve().parents[1]
L, M_TIP, J_TIP = "0.5", "0.402", "1.9e-4"
PROFILES = {
    "exp": (dict(rho="0.1", EI="0.3*exp(x)"), lambda: (constant("0.1"), "0.3" * exp_series(1))),
    "cos": (dict(rho="0.1*exp(-x)", EI="0.25*(2 + cos(2*x))"),
            lambda: ("0.1" * exp_series(-1), "0.25" * (2 + cos_series(2)))),
}
N = 20


def digits(a, b) -> float:
    with mpmath.workdps(120):
        a, b = mpmath.mpf(a), mpmath.mpf(b)
        if a == b:
            return 99.0
        return float(-mpmath.log10(abs(a - b) / max(abs(a), abs(b))))


@functools.lru_cache(maxsize=None)
def reference(name: str, steps: int = 2, tail: int = 100, at: str = L):
    rho, EI = PROFILES[name][1]()
    return boundary_values(rho, EI, at, M_TIP, J_TIP, N, dps=60, steps=steps, tail=tail)


# -- the reference checks itself --------------------------------------------------------------
@pytest.mark.parametrize("name", PROFILES)
def test_reference_two_settings_agree(name):
    a, b = reference(name), reference(name, steps=1, tail=140)
    for fa, fb in zip(a, b):
        for k in range(N + 1):
            assert digits(fa[k], fb[k]) >= 55, k


@pytest.mark.parametrize("name", PROFILES)
def test_reference_against_odefun(name):
    rho, EI = PROFILES[name][1]()
    ode = odefun_values(rho, EI, L, M_TIP, J_TIP, 2, dps=30)
    ref = reference(name)
    for fo, fr in zip(ode, ref):
        for k in range(3):
            assert digits(fo[k], fr[k]) >= 25, k


def test_reference_against_exact_closed_forms():
    beam = Beam.experiment()
    exact = generating_functions(beam, N=12, digits=50, method="exact")
    rho = "0.11" * poly_series([1, 3])
    EI = "0.297" * poly_series([1, 3])
    ref = boundary_values(rho, EI, L, M_TIP, J_TIP, 12, dps=60, steps=8, tail=80)
    for fe, fr in zip((exact.g_L, exact.dg_L, exact.h_L, exact.dh_L), ref):
        for k in range(13):
            assert digits(fe[k], fr[k]) >= 50, k


# -- the package against it ------------------------------------------------------------------
@pytest.mark.parametrize("name", PROFILES)
@pytest.mark.parametrize("asked", [15, 30])
def test_boundary_values_and_coefficients_deliver_the_digits(name, asked):
    assert mpmath.mp.dps == 15  # the package must not rely on a raised global precision
    gf = generating_functions(Beam(L=L, m=M_TIP, J=J_TIP, **PROFILES[name][0]), N=N, digits=asked)
    assert gf.methods == ["exact"] + ["taylor"] * N
    ref = reference(name)
    for got, want in zip((gf.g_L, gf.dg_L, gf.h_L, gf.dh_L), ref):
        for k in range(N + 1):
            assert digits(got[k], want[k]) >= asked + 1, k
    co = gf.coefficients()
    for got, want in zip((co.input, co.tip, co.tip_slope), coefficients_from(ref)):
        for l in range(N + 1):  # noqa: E741
            assert digits(got[l], want[l]) >= asked + 1, l


@pytest.mark.parametrize("name", PROFILES)
def test_float64_route_relative_accuracy(name):
    """The float64 Taylor series (values on [0, L] for the planner) hold 3e-14 relative (measured >= 13.9
    digits) up to k = 20,
    at x = L and inside the beam."""
    gf = generating_functions(Beam(L=L, m=M_TIP, J=J_TIP, **PROFILES[name][0]), N=N, digits=15)
    for at in ("0.2", L):
        ref = reference(name, at=at)
        vals = gf.values([float(at)], 0)[:, 0, :]
        slopes = gf.values([float(at)], 1)[:, 0, :]
        for k in range(1, N + 1):
            for got, want in ((vals[k, 0], ref[0][k]), (slopes[k, 0], ref[1][k]),
                              (vals[k, 1], ref[2][k]), (slopes[k, 1], ref[3][k])):
                assert digits(got, want) >= 13.5, (at, k)


def test_checks_can_fail():
    """The ODE residual uses the true profiles: a Taylor series built for another beam fails it."""
    from flatbeam.symbolic.taylor import ode_residual, taylor_generating_functions

    beam = Beam(L=L, m=M_TIP, J=J_TIP, **PROFILES["exp"][0])
    other = Beam(L=L, m=M_TIP, J=J_TIP, rho="0.1", EI="0.3*exp(1.001*x)")
    good = taylor_generating_functions(beam, 6, dps=30)
    assert ode_residual(good, beam) < 1e-20
    assert ode_residual(taylor_generating_functions(other, 6, dps=30), beam) > 1e-6


def test_coefficients_output_is_deterministic(tmp_path):
    """Byte-identical output across two runs, one of them under CPU load."""
    cfg = tmp_path / "beam.toml"
    cfg.write_text('[beam]\nrho = "0.1"\nEI = "0.3*exp(x)"\n')
    cmd = [sys.executable, "-m", "flatbeam", "coefficients", "--config", str(cfg), "--json",
           "-N", "12", "--digits", "25"]
    first = subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True).stdout
    burn = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        second = subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True).stdout
    finally:
        for p in burn:
            p.kill()
            p.wait()
    assert first == second
    data = json.loads(first)
    assert data["method"] == ["exact"] + ["taylor"] * 12

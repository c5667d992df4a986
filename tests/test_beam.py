"""Beam description: exact parsing, TOML, and a clear error for every bad input."""

import math

import numpy as np
import pytest
import sympy as sp

from flatbeam.symbolic.beam import Beam, BeamError, x


def test_experiment_is_exact():
    b = Beam.experiment()
    assert b.L == sp.Rational(1, 2) and b.m == sp.Rational(402, 1000) and b.J == sp.Rational(19, 100000)
    assert sp.expand(b.rho.expr - sp.Rational(11, 100) * (1 + 3 * x)) == 0
    assert sp.expand(b.EI.expr - sp.Rational(297, 1000) * (1 + 3 * x)) == 0


def test_decimal_strings_and_floats_are_exact_decimals():
    b = Beam(L="0.5", m=0.1, J="1.9e-4", rho="0.11", EI=0.297)
    assert b.m == sp.Rational(1, 10)  # not the binary float 0.1000000000000000055...
    assert b.rho.expr == sp.Rational(11, 100) and b.EI.expr == sp.Rational(297, 1000)


def test_profile_kinds_agree():
    xs = np.linspace(0, 0.5, 7)
    want = 0.11 * (1 + 3 * xs)
    for rho in ("0.11*(1+3*x)", sp.Rational(11, 100) * (1 + 3 * sp.Symbol("x")), lambda s: 0.11 * (1 + 3 * s),
                lambda s: 0.11 * (1 + 3 * float(s))):
        assert np.allclose(Beam(rho=rho).rho_at(xs), want, rtol=1e-15)


def test_toml(tmp_path):
    path = tmp_path / "beam.toml"
    path.write_text('[beam]\nL = 1.0\nm = 0.5\nJ = 0.0\nrho = "1 + x"\nEI = "2"\n')
    b = Beam.from_toml(path)
    assert b.L == 1 and b.m == sp.Rational(1, 2) and b.J == 0 and b.EI.expr == 2
    partial = tmp_path / "partial.toml"
    partial.write_text("[beam]\nm = 0.3\n")
    assert Beam.from_toml(partial).L == sp.Rational(1, 2)  # missing keys: the experiment's


@pytest.mark.parametrize("kwargs, words", [
    (dict(L=0), ["beam.L", "0", "must be in [0.001, 100] m"]),
    (dict(L=-1.5), ["beam.L", "-1.5", "must be in [0.001, 100] m"]),
    (dict(L="abc"), ["beam.L", "abc", "unknown name 'abc'"]),
    (dict(m=-0.1), ["beam.m", "-0.1", "must be in [0, 10000] kg"]),
    (dict(J=-1e-5), ["beam.J", "must be in [0, 1000] kg m^2"]),
    (dict(m=math.inf), ["beam.m", "inf", "finite"]),
    (dict(J=math.nan), ["beam.J", "nan", "finite"]),
    (dict(m="1/0"), ["beam.m", "division by zero"]),
    (dict(rho="1-3*x"), ["beam.rho", "1-3*x", "strictly positive"]),
    (dict(EI="(x-0.25)**2"), ["beam.EI", "strictly positive"]),  # touches zero inside: exact check
    (dict(EI="x"), ["beam.EI", "strictly positive"]),  # zero at x = 0
    (dict(rho="exp(-10*x) - 0.01"), ["beam.rho", "strictly positive"]),
    (dict(rho=lambda s: 1 - 4 * s), ["beam.rho", "strictly positive"]),
    (dict(EI="sqrt(x - 1)"), ["beam.EI", "finite and real"]),
    (dict(EI="1 + y"), ["beam.EI", "unknown name 'y'", "allowed names: x"]),
    (dict(rho="t*x + 1"), ["beam.rho", "unknown name 't'"]),
    (dict(rho=sp.Symbol("t") + 1), ["beam.rho", "x only", "t"]),
    (dict(rho="1 + (("), ["beam.rho", "is not a valid expression"]),
    (dict(rho=[1, 2]), ["beam.rho", "must be a number"]),
])
def test_bad_input_names_field_value_and_rule(kwargs, words):
    with pytest.raises(BeamError) as info:
        Beam(**kwargs)
    for w in words:
        assert w in str(info.value)


def test_bad_toml(tmp_path):
    with pytest.raises(BeamError, match="does not exist"):
        Beam.from_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam\nL=1")
    with pytest.raises(BeamError, match="not valid TOML"):
        Beam.from_toml(bad)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[beam]\nlength = 1\n")
    with pytest.raises(BeamError, match="unknown key.*length.*allowed: L, m, J, rho, EI"):
        Beam.from_toml(unknown)
    # the one defaults rule: a config without [beam] is the experiment's beam
    empty = tmp_path / "empty.toml"
    empty.write_text("[transfer]\nT = 3\n")
    assert Beam.from_toml(empty).describe() == Beam.experiment().describe()

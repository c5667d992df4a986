"""Segmented beams (issue 25): the description, the config tables and the profile table.

The generating functions of segmented beams are checked in test_segments_generating.py."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp

from flatbeam.integration.config import load_config
from flatbeam.symbolic.beam import Attachment, Beam, BeamError, PiecewiseProfile, Segment, read_profile_table

STEPPED = """[beam]
m = 0.402
J = 1.9e-4
[[beam.segment]]
length = 0.25
rho = "0.11"
EI = "0.297"
[[beam.segment]]
end = 0.5
rho = "0.22"
EI = "0.6"
[[beam.mass]]
at = 0.3
m = 0.05
J = 1e-5
"""


def test_a_plain_beam_is_one_segment_without_attachments():
    b = Beam.experiment()
    assert b.segments == (Segment(0, b.L, "0.11*(1+3*x)", "0.297*(1+3*x)"),)
    assert b.masses == () and b.breakpoints == () and not b.is_segmented
    assert b.rho is b.segments[0].rho and b.rho.expr is not None  # the exact routes see what they saw


def test_stepped_config_with_an_attachment(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(STEPPED)
    beam, _ = load_config(path)
    assert beam.L == sp.Rational(1, 2)  # no L given: where the segments end
    assert [(s.start, s.end) for s in beam.segments] == [(0, sp.Rational(1, 4)), (sp.Rational(1, 4), sp.Rational(1, 2))]
    assert beam.segments[1].EI.expr == sp.Rational(3, 5)
    assert beam.masses == (Attachment(sp.Rational(3, 10), sp.Rational(1, 20), sp.Rational(1, 100000)),)
    assert beam.breakpoints == (0.25, 0.3) and beam.is_segmented
    assert isinstance(beam.rho, PiecewiseProfile) and beam.rho.expr is None
    # the clamp side's value at a boundary (x >= boundary), each segment's own elsewhere
    xs = np.array([0.0, 0.2499, 0.25, 0.3, 0.5])
    assert np.array_equal(beam.rho_at(xs), [0.11, 0.11, 0.22, 0.22, 0.22])
    assert np.array_equal(beam.EI_at(xs), [0.297, 0.297, 0.6, 0.6, 0.6])
    assert np.array_equal(beam.rho(xs), beam.rho_at(xs))
    with mpmath.workdps(40):  # the callable takes mpmath points too
        assert beam.EI.callable(mpmath.mpf("0.1")) == mpmath.mpf("0.297")


def test_segments_in_python_are_the_configs():
    a = Beam(m="0.402", J="1.9e-4",
             segments=[Segment(0, "0.25", "0.11", "0.297"), Segment("0.25", "0.5", "0.22", "0.6")])
    b = Beam(m="0.402", J="1.9e-4", segments=[dict(length=0.25, rho="0.11", EI="0.297"),
                                              dict(length=0.25, rho="0.22", EI="0.6")])
    assert a.segments == b.segments and a.L == b.L


def test_profile_table_is_piecewise_linear(tmp_path):
    xs_t = np.array([0.0, 0.1, 0.25, 0.5])
    rho_t, EI_t = np.array([0.11, 0.2, 0.15, 0.3]), np.array([0.3, 0.45, 0.5, 0.4])
    rows = "\n".join(f"{a},{b},{c}" for a, b, c in zip(xs_t, rho_t, EI_t))
    (tmp_path / "p.csv").write_text("x,rho,EI\n# measured\n" + rows + "\n")
    (tmp_path / "c.toml").write_text('[beam]\ntable = "p.csv"\n')
    beam = Beam.from_toml(tmp_path / "c.toml")
    assert len(beam.segments) == 3 and beam.L == sp.Rational(1, 2)
    assert all(s.rho.is_polynomial and s.EI.is_polynomial for s in beam.segments)  # exact, linear
    xs = np.linspace(0, 0.5, 101)
    assert np.allclose(beam.rho_at(xs), np.interp(xs, xs_t, rho_t), rtol=1e-14, atol=0)
    assert np.allclose(beam.EI_at(xs), np.interp(xs, xs_t, EI_t), rtol=1e-14, atol=0)
    assert read_profile_table(str(tmp_path / "p.csv")) == beam.segments  # an absolute path needs no base


def test_the_segments_own_ranges_apply():
    """A profile is checked on its own segment: 0.3 - x is positive on [0, 0.25] only."""
    b = Beam(segments=[dict(length=0.25, rho="1", EI="0.3 - x"), dict(length=0.25, rho="1", EI="1")])
    assert b.EI_at([0.25])[0] == 1.0
    with pytest.raises(BeamError, match=r"segment\[2\].EI = '0.3 - x': must be strictly positive on \[0.25, 0.5\]"):
        Beam(segments=[dict(length=0.25, rho="1", EI="1"), dict(length=0.25, rho="1", EI="0.3 - x")])
    with pytest.raises(BeamError, match=r"beam.sqrt\(EI/\(rho L\^4\)\)"):
        Beam(segments=[dict(length=0.25, rho="1", EI="1"), dict(length=0.25, rho="1e-6", EI="1e10")])

"""The FD and FE plants of segmented beams (steps, attached masses) against tests/reference_tm.py."""

import numpy as np
import pytest
import sympy as sp

from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam, natural_frequencies
from flatbeam.symbolic.beam import Beam
from tests.reference_tm import UniformChain, frequencies_float


class _Const:
    def __init__(self, value):
        self.value = float(value)

    def __call__(self, xs):
        return np.full(np.shape(xs), self.value)


class _Piece:
    def __init__(self, start, end, rho, EI):
        self.start, self.end, self.rho, self.EI = sp.Rational(start), sp.Rational(end), _Const(rho), _Const(EI)


class _Mass:
    def __init__(self, at, m, J):
        self.at, self.m, self.J = sp.Rational(at), sp.Rational(m), sp.Rational(J)


class _Piecewise:
    def __init__(self, beam, name):
        self.beam, self.name = beam, name

    def __call__(self, xs):
        return self.beam._at(self.name, xs)

    def __repr__(self):
        return f"piecewise {self.name}"


class StandIn:
    """The segmented-beam contract of symbolic/beam.py (branch segments), duck-typed: uniform pieces."""

    def __init__(self, L, m, J, pieces, masses=()):
        self.L, self.m, self.J = sp.Rational(L), sp.Rational(m), sp.Rational(J)
        starts = ["0"] + [end for end, _, _ in pieces[:-1]]
        self.segments = tuple(_Piece(s, e, r, k) for s, (e, r, k) in zip(starts, pieces))
        self.masses = tuple(_Mass(*m) for m in masses)
        cuts = {float(s.start) for s in self.segments[1:]} | {float(a.at) for a in self.masses}
        self.breakpoints = tuple(sorted(cuts))
        self.rho, self.EI = _Piecewise(self, "rho"), _Piecewise(self, "EI")

    def _at(self, name, xs):
        xs = np.asarray(xs, dtype=float)
        out = np.empty_like(xs)
        for seg in self.segments:  # the clamp side wins at a boundary
            inside = xs >= float(seg.start)
            out[inside] = getattr(seg, name).value
        return out

    def rho_at(self, xs):
        return self._at("rho", xs)

    def EI_at(self, xs):
        return self._at("EI", xs)


def chain_of(beam):
    return UniformChain(ends=tuple(str(s.end) for s in beam.segments),
                        rho=tuple(str(s.rho.value) for s in beam.segments),
                        EI=tuple(str(s.EI.value) for s in beam.segments), m=str(beam.m), J=str(beam.J),
                        masses=tuple((str(a.at), str(a.m), str(a.J)) for a in beam.masses))


STEPPED = StandIn("0.5", "0.402", "1.9e-4", [("0.25", "0.11", "0.297"), ("0.5", "0.22", "0.6")])
ATTACHED = StandIn("0.5", "0.402", "1.9e-4", [("0.5", "0.11", "0.297")], masses=[("0.2", "0.05", "1e-5")])
BEAMS = {"stepped": STEPPED, "attached": ATTACHED}


@pytest.fixture(scope="module")
def reference():
    return {name: np.array(frequencies_float(chain_of(beam), 5)) for name, beam in BEAMS.items()}


@pytest.mark.parametrize("name", BEAMS)
def test_finite_elements_converge_at_fourth_order_to_the_transfer_matrices(name, reference):
    errors = [np.abs(natural_frequencies(HermiteBeam(BEAMS[name], n), 5) / reference[name] - 1) for n in (20, 40)]
    orders = np.log2(errors[0] / errors[1])
    assert np.all((orders > 3.8) & (orders < 4.2)), orders
    fine = natural_frequencies(HermiteBeam(BEAMS[name], 400), 5)
    np.testing.assert_allclose(fine, reference[name], rtol=1e-8, atol=0)


@pytest.mark.parametrize("name", BEAMS)
def test_finite_differences_converge_at_second_order_to_the_transfer_matrices(name, reference):
    errors = [np.abs(natural_frequencies(FiniteDifferenceBeam(BEAMS[name], n), 5) / reference[name] - 1)
              for n in (100, 200)]
    orders = np.log2(errors[0] / errors[1])
    assert np.all((orders > 1.9) & (orders < 2.1)), orders


def test_breakpoints_are_nodes_of_the_refined_mesh():
    beam = StandIn("0.5", "0.402", "0", [("0.125", "0.11", "0.297"), ("0.5", "0.22", "0.6")],
                   masses=[("0.3", "0.05", "0")])
    model = FiniteDifferenceBeam(beam, 10)
    assert model.n_intervals == 20  # 0.125 / 0.5 = 1/4 and 0.3 / 0.5 = 3/5: a multiple of 20
    assert model.x[5] == pytest.approx(0.125, abs=1e-15) and model.x[12] == pytest.approx(0.3, abs=1e-15)
    assert model.attachments == [(12, 0.05, 0.0)]


@pytest.mark.parametrize("cls", [FiniteDifferenceBeam, HermiteBeam])
def test_two_equal_segments_and_a_zero_mass_are_the_plain_beam(cls):
    plain = Beam(L="0.5", m="0.402", J="1.9e-4", rho="0.11", EI="0.297")
    split = StandIn("0.5", "0.402", "1.9e-4", [("0.2", "0.11", "0.297"), ("0.5", "0.11", "0.297")],
                    masses=[("0.35", "0", "0")])
    a, b = cls(plain, 40), cls(split, 40)
    for name in ("M", "K"):
        np.testing.assert_allclose(getattr(b, name).toarray(), getattr(a, name).toarray(), rtol=0,
                                   atol=1e-12 * abs(getattr(a, name)).max())
    np.testing.assert_allclose(b.b0, a.b0, rtol=1e-12, atol=1e-12 * abs(a.b0).max())
    np.testing.assert_allclose(b.modes[0], a.modes[0], rtol=1e-12)

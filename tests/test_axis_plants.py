"""The FD and FE plants of segmented beams (steps, attached masses) against tests/reference_tm.py."""

import numpy as np
import pytest

from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam, natural_frequencies
from flatbeam.symbolic.beam import Beam
from tests.reference_tm import UniformChain, frequencies_float


def segmented(L, m, J, pieces, masses=()):
    """A Beam from the [beam] table of uniform pieces (end, rho, EI) and attachments (at, m, J)."""
    return Beam.from_mapping({"L": L, "m": m, "J": J, "segment": [{"end": e, "rho": r, "EI": k} for e, r, k in pieces],
                              "mass": [{"at": a, "m": mm, "J": j} for a, mm, j in masses]})


def chain_of(L, m, J, pieces, masses=()):
    """The same beam for tests/reference_tm.py, from the same strings."""
    return UniformChain(ends=tuple(e for e, _, _ in pieces), rho=tuple(r for _, r, _ in pieces),
                        EI=tuple(k for _, _, k in pieces), m=m, J=J, masses=tuple(masses))


SPECS = {
    "stepped": ("0.5", "0.402", "1.9e-4", [("0.25", "0.11", "0.297"), ("0.5", "0.22", "0.6")]),
    "attached": ("0.5", "0.402", "1.9e-4", [("0.5", "0.11", "0.297")], [("0.2", "0.05", "1e-5")]),
}
BEAMS = {name: segmented(*spec) for name, spec in SPECS.items()}
STEPPED = BEAMS["stepped"]


@pytest.fixture(scope="module")
def reference():
    return {name: np.array(frequencies_float(chain_of(*spec), 5)) for name, spec in SPECS.items()}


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
    beam = segmented("0.5", "0.402", "0", [("0.125", "0.11", "0.297"), ("0.5", "0.22", "0.6")],
                     masses=[("0.3", "0.05", "0")])
    model = FiniteDifferenceBeam(beam, 10)
    assert model.n_intervals == 20  # 0.125 / 0.5 = 1/4 and 0.3 / 0.5 = 3/5: a multiple of 20
    assert model.x[5] == pytest.approx(0.125, abs=1e-15) and model.x[12] == pytest.approx(0.3, abs=1e-15)
    assert model.attachments == [(12, 0.05, 0.0)]


@pytest.mark.parametrize("cls", [FiniteDifferenceBeam, HermiteBeam])
def test_two_equal_segments_and_a_zero_mass_are_the_plain_beam(cls):
    plain = Beam(L="0.5", m="0.402", J="1.9e-4", rho="0.11", EI="0.297")
    split = segmented("0.5", "0.402", "1.9e-4", [("0.2", "0.11", "0.297"), ("0.5", "0.11", "0.297")],
                      masses=[("0.35", "0", "0")])
    a, b = cls(plain, 40), cls(split, 40)
    for name in ("M", "K"):
        np.testing.assert_allclose(getattr(b, name).toarray(), getattr(a, name).toarray(), rtol=0,
                                   atol=1e-12 * abs(getattr(a, name)).max())
    np.testing.assert_allclose(b.b0, a.b0, rtol=1e-12, atol=1e-12 * abs(a.b0).max())
    np.testing.assert_allclose(b.modes[0], a.modes[0], rtol=1e-12)

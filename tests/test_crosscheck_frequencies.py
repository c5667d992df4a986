"""Ties the layers together: with the cart held, f = sum c_l p^(2l) = 0 means the beam's natural
frequencies are the roots of sum c_l lambda^l at lambda = -omega^2 (DESIGN.md). The symbolic layer's
c_l and the plant's eigenvalues are computed by unrelated methods, so agreement checks both."""

import mpmath
import numpy as np
import pytest

from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam, natural_frequencies
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import generating_functions


@pytest.fixture(scope="module")
def series_frequencies():
    beam = Beam.experiment()
    c = generating_functions(beam, N=40, digits=40).coefficients().input
    guesses = natural_frequencies(HermiteBeam(beam, 40), 3)
    with mpmath.workdps(40):
        F = lambda lam: mpmath.fsum(cl * lam**l for l, cl in enumerate(c))  # noqa: E731
        roots = [mpmath.findroot(F, -mpmath.mpf(g) ** 2) for g in guesses]
        return np.array([float(mpmath.sqrt(-r)) for r in roots])


def test_finite_element_plant_frequencies(series_frequencies):
    err = [np.abs(natural_frequencies(HermiteBeam(Beam.experiment(), n), 3) / series_frequencies - 1)
           for n in (80, 160)]
    assert np.all(err[1] < 2e-9)
    assert np.all(err[0] / err[1] > 10)  # fourth order in the mesh: the series is the limit


def test_finite_difference_plant_frequencies_converge_as_h_squared(series_frequencies):
    err = [np.abs(natural_frequencies(FiniteDifferenceBeam(Beam.experiment(), n), 3) / series_frequencies - 1)
           for n in (150, 300)]
    assert np.all(err[0] < 2e-4)
    assert np.all((err[0] / err[1] > 3.6) & (err[0] / err[1] < 4.4))

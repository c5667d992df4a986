"""Quasi-static deflection under a constant cart acceleration a, against the beam-theory solution.

In the cart frame the beam carries the inertial load -rho a and the tip the
force -m a, so the bending moment M = EI u_xx satisfies M'' = -rho a,
M(0) = 0 (J u_xtt(0) = 0) and M'(0) = -m a:

    M(x) = -a (m x + int_0^x rho(s) (x - s) ds),   clamp shear M'(L) = -a (m + int_0^L rho),

and with u(L) = u_x(L) = 0: u(0) = int_0^L s M(s)/EI(s) ds, u_x(0) = -int_0^L M(s)/EI(s) ds.
"""

import numpy as np
import pytest
from scipy.integrate import quad

from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam
from flatbeam.symbolic.beam import Beam

A = 2.5  # m/s^2


def exact(beam, a):
    L, m = float(beam.L), float(beam.m)
    rho = lambda s: float(beam.rho_at(np.array([s]))[0])  # noqa: E731
    EI = lambda s: float(beam.EI_at(np.array([s]))[0])  # noqa: E731
    opts = dict(epsabs=0, epsrel=1e-13, limit=200)
    moment = lambda x: -a * (m * x + quad(lambda s: rho(s) * (x - s), 0, x, **opts)[0])  # noqa: E731
    tip = quad(lambda s: s * moment(s) / EI(s), 0, L, **opts)[0]
    slope = -quad(lambda s: moment(s) / EI(s), 0, L, **opts)[0]
    shear = -a * (m + quad(rho, 0, L, **opts)[0])
    return np.array([tip, slope, shear, moment(L)])


def static_outputs(model, a, f=0.3):
    q = model.static_deflection(a) + model.rest(f)
    return np.array([model.outputs[k](q, f, a) for k in ("tip", "tip_slope", "clamp_shear", "clamp_moment")]) \
        - np.array([f, 0, 0, 0])


UNIFORM = Beam(L="0.5", m="0.402", J="1.9e-4", rho="0.11", EI="0.297")


def test_uniform_beam_closed_form_and_nodal_exact_finite_elements():
    L, m, rho, EI = 0.5, 0.402, 0.11, 0.297
    reference = exact(UNIFORM, A)
    assert reference[0] == pytest.approx(-A / EI * (m * L**3 / 3 + rho * L**4 / 8), rel=1e-12)
    # Hermite cubics hold the exact Green's function of a uniform beam: nodal values are exact
    fe = static_outputs(HermiteBeam(UNIFORM, 8), A)
    np.testing.assert_allclose(fe[[0, 1, 3]], reference[[0, 1, 3]], rtol=1e-12)
    np.testing.assert_allclose(fe[2], reference[2], rtol=1e-9)


@pytest.mark.parametrize("beam", [UNIFORM, Beam.experiment()], ids=["uniform", "experiment"])
def test_finite_differences_converge_at_second_order(beam):
    reference = exact(beam, A)
    errors = np.array([np.abs(static_outputs(FiniteDifferenceBeam(beam, N), A) / reference - 1)
                       for N in (20, 40, 80)])
    orders = np.log2(errors[:-1, :2] / errors[1:, :2])
    assert np.all((orders > 1.9) & (orders < 2.1)), orders
    # the discrete momentum balance integrates rho by the trapezoidal rule: exact for linear rho
    assert np.all(errors[:, 2] < 1e-8)
    if beam is UNIFORM:  # second differences of the quadratic moment are exact
        assert np.all(errors[:, 3] < 1e-9)
    else:
        moment_orders = np.log2(errors[:-1, 3] / errors[1:, 3])
        assert np.all((moment_orders > 1.9) & (moment_orders < 2.1)), moment_orders
    np.testing.assert_allclose(static_outputs(FiniteDifferenceBeam(beam), A), reference, rtol=3e-5)


def test_finite_elements_on_the_experiment_beam():
    beam = Beam.experiment()
    fe, reference = static_outputs(HermiteBeam(beam, 80), A), exact(beam, A)
    np.testing.assert_allclose(fe[[0, 1, 3]], reference[[0, 1, 3]], rtol=1e-9)
    np.testing.assert_allclose(fe[2], reference[2], rtol=1e-7)

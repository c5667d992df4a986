"""Natural frequencies against the characteristic equation of the uniform clamped beam with a tip mass and inertia.

Derivation. With w = W(x) cos(omega t) and a uniform beam, EI W'''' = rho omega^2 W,
beta^4 = rho omega^2 / EI. In y = L - x the clamp W = W_y = 0 at y = 0 keeps

    W = A c(y) + B s(y),   c = cosh(beta y) - cos(beta y),   s = sinh(beta y) - sin(beta y).

At the tip (x = 0, y = L; d/dx = -d/dy) the boundary conditions
m w_tt + (EI w_xx)_x = 0 and J w_xtt - EI w_xx = 0 become

    -m omega^2 W - EI W_yyy = 0,     J omega^2 W_y - EI W_yy = 0,

and a non-zero (A, B) needs the 2x2 determinant of these rows to vanish. With
m = J = 0 it reduces to the classical -2 EI^2 beta^5 (1 + cos(beta L) cosh(beta L)).
"""

import mpmath as mp
import numpy as np
import pytest

from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam, natural_frequencies
from flatbeam.symbolic.beam import Beam


def characteristic(beta, L, m, J, rho, EI):
    b = mp.mpf(beta)
    omega2 = EI * b**4 / rho
    ch, sh, co, si = mp.cosh(b * L), mp.sinh(b * L), mp.cos(b * L), mp.sin(b * L)
    c, c1, c2, c3 = ch - co, b * (sh + si), b**2 * (ch + co), b**3 * (sh - si)
    s, s1, s2, s3 = sh - si, b * (ch - co), b**2 * (sh + si), b**3 * (ch + co)
    shear_row = (-m * omega2 * c - EI * c3, -m * omega2 * s - EI * s3)
    moment_row = (J * omega2 * c1 - EI * c2, J * omega2 * s1 - EI * s2)
    return (shear_row[0] * moment_row[1] - shear_row[1] * moment_row[0]) / ch**2


def analytic_frequencies(L, m, J, rho, EI, count):
    """The lowest omegas from sign changes of the characteristic function on a fine beta grid, polished by mpmath."""
    mp.mp.dps = 40
    args = [mp.mpf(v) for v in (L, m, J, rho, EI)]
    grid = np.linspace(0.05, 40.0, 4000) / L
    values = [characteristic(b, *args) for b in grid]
    roots = []
    for lo, hi, v_lo, v_hi in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if v_lo * v_hi < 0:
            roots.append(mp.findroot(lambda b: characteristic(b, *args), (lo, hi), solver="anderson"))
            if len(roots) == count:
                break
    return np.array([float(mp.sqrt(args[4] / args[3]) * r**2) for r in roots])


def test_characteristic_equation_reduces_to_the_classical_cantilever():
    omega = analytic_frequencies(1, 0, 0, 1, 1, 3)
    beta_L = np.array([1.8751040687119611, 4.6940911329741745, 7.8547574382376126])
    np.testing.assert_allclose(omega, beta_L**2, rtol=1e-14)


def test_characteristic_equation_heavy_tip_mass_is_a_spring_mass_system():
    # a tip mass much heavier than the beam: omega_1^2 ~ (3 EI / L^3) / (m + 33/140 rho L)
    L, m, rho, EI = 0.5, 20.0, 0.11, 0.297
    omega = analytic_frequencies(L, m, 0, rho, EI, 1)[0]
    assert omega**2 == pytest.approx(3 * EI / L**3 / (m + 33 / 140 * rho * L), rel=1e-5)


UNIFORM = dict(L="0.5", m="0.402", J="1.9e-4", rho="0.11", EI="0.297")


@pytest.fixture(scope="module")
def uniform_exact():
    return analytic_frequencies(*(float(UNIFORM[k]) for k in ("L", "m", "J", "rho", "EI")), 3)


def test_finite_element_frequencies_match_the_characteristic_equation(uniform_exact):
    beam = Beam(**UNIFORM)
    errors = [np.abs(natural_frequencies(HermiteBeam(beam, N), 3) / uniform_exact - 1) for N in (10, 20)]
    orders = np.log2(errors[0] / errors[1])
    assert np.all((orders > 3.9) & (orders < 4.1)), orders
    np.testing.assert_allclose(natural_frequencies(HermiteBeam(beam, 150), 3), uniform_exact, rtol=1e-9)


def test_finite_difference_frequencies_match_at_second_order(uniform_exact):
    beam = Beam(**UNIFORM)
    coarse, fine = (natural_frequencies(FiniteDifferenceBeam(beam, N), 3) for N in (75, 150))
    err_coarse, err_fine = np.abs(coarse / uniform_exact - 1), np.abs(fine / uniform_exact - 1)
    np.testing.assert_allclose(fine, uniform_exact, rtol=5e-4)
    orders = np.log2(err_coarse / err_fine)
    assert np.all((orders > 1.95) & (orders < 2.05)), orders


def test_experiment_frequencies_agree_between_the_models():
    beam = Beam.experiment()
    fe = natural_frequencies(HermiteBeam(beam, 150), 3)
    np.testing.assert_allclose(fe, [5.94235165790, 88.7263373857, 197.797792620], rtol=1e-10)
    fd = natural_frequencies(FiniteDifferenceBeam(beam), 3)  # the paper's mesh, h = 1/300
    np.testing.assert_allclose(fd, fe, rtol=2.5e-4)


def test_count_is_validated():
    model = FiniteDifferenceBeam(Beam.experiment(), 10)
    for bad in (0, 12, 2.5, True):
        with pytest.raises(ValueError, match="count"):
            natural_frequencies(model, bad)

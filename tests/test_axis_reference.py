"""tests/reference_tm.py (the transfer-matrix reference of segmented beams) against analytic limits.

The tip-mass frequency equation. With J = 0, y = L - x and the clamp at y = 0, W = A c + B s with
c = cosh(beta y) - cos(beta y), s = sinh(beta y) - sin(beta y). At the tip (y = L) W_yy = 0 and
m omega^2 W + EI W_yyy = 0; with mu = m omega^2 / (EI beta^3) = m beta / rho the determinant of

    [[ch + co,                 sh + si              ],
     [mu (ch - co) + sh - si,  mu (sh - si) + ch + co]]     (arguments beta L)

is (ch + co)^2 - (sh^2 - si^2) + mu [(ch + co)(sh - si) - (sh + si)(ch - co)]
 = 2 [1 + cos cosh + (m / (rho L)) beta L (cos sinh - sin cosh)].
"""

import mpmath as mp
import pytest

from tests.reference_tm import UniformChain, determinant, natural_frequencies


@pytest.fixture(autouse=True)
def _forty_digits():
    """40 digits inside this module's tests only: a global mp.dps would leak into the next module of the
    same worker (tests/test_accuracy.py checks that the package does not rely on a raised precision)."""
    with mp.workdps(40):
        yield


def tip_mass_equation_roots(ratio, count):
    """beta L of 1 + cos cosh + ratio * z (cos sinh - sin cosh) = 0, bracketed on a fine grid."""
    def f(z):
        return 1 + mp.cos(z) * mp.cosh(z) + ratio * z * (mp.cos(z) * mp.sinh(z) - mp.sin(z) * mp.cosh(z))

    def scaled(z):
        return f(z) / mp.cosh(z)

    roots, grid = [], [mp.mpf(k) / 100 for k in range(1, 5000)]
    for lo, hi in zip(grid[:-1], grid[1:]):
        if scaled(lo) * scaled(hi) < 0:
            roots.append(mp.findroot(f, (lo, hi), solver="anderson"))
            if len(roots) == count:
                return roots
    raise AssertionError("not enough roots")


def test_uniform_cantilever_without_tip_mass_has_the_classical_beta_L():
    chain = UniformChain(ends=(1,), rho=(1,), EI=(1,))
    omega = natural_frequencies(chain, 2)
    beta_L = [mp.sqrt(w) for w in omega]  # rho = EI = L = 1: omega = (beta L)^2
    assert abs(beta_L[0] - mp.mpf("1.875104068711961166445308241")) < 1e-25
    assert abs(beta_L[1] - mp.mpf("4.694091132974174576436391778")) < 1e-25


@pytest.mark.parametrize("ratio", [0.2, 1.0, 7.3])
def test_tip_mass_gives_the_classical_frequency_equation(ratio):
    L, rho, EI = mp.mpf("0.5"), mp.mpf("0.11"), mp.mpf("0.297")
    chain = UniformChain(ends=(L,), rho=(rho,), EI=(EI,), m=ratio * rho * L)
    omega = natural_frequencies(chain, 5)
    expected = [(z / L) ** 2 * mp.sqrt(EI / rho) for z in tip_mass_equation_roots(ratio, 5)]
    for got, want in zip(omega, expected):
        assert abs(got / want - 1) < 1e-25


def test_two_equal_segments_and_a_zero_attachment_are_the_plain_beam():
    plain = UniformChain(ends=(0.5,), rho=(0.11,), EI=(0.297,), m=0.402, J=1.9e-4)
    split = UniformChain(ends=(0.2, 0.5), rho=(0.11, 0.11), EI=(0.297, 0.297), m=0.402, J=1.9e-4,
                         masses=((0.35, 0, 0),))
    for a, b in zip(natural_frequencies(plain, 5), natural_frequencies(split, 5)):
        assert abs(a / b - 1) < 1e-30


def test_the_propagator_is_the_exponential_of_the_ode():
    """The Krylov-Duncan propagator against mpmath's expm of W'''' = beta^4 W on a stepped beam with a mass:
    the determinant at an arbitrary omega, computed by both."""
    chain = UniformChain(ends=("0.25", "0.5"), rho=("0.11", "0.22"), EI=("0.297", "0.6"), m="0.3", J="1e-4",
                         masses=(("0.1", "0.05", "2e-5"),))
    omega = mp.mpf(37)
    with mp.workdps(40):
        def through(state, length, rho, EI):
            A = mp.matrix([[0, 1, 0, 0], [0, 0, 1 / EI, 0], [0, 0, 0, 1], [rho * omega**2, 0, 0, 0]])
            return mp.expm(A * length) * state  # state (W, W', M, Q): W'' = M / EI, Q' = rho omega^2 W

        cols = []
        for w0, t0 in ((1, 0), (0, 1)):
            s = mp.matrix([w0, t0, -mp.mpf("1e-4") * omega**2 * t0, mp.mpf("0.3") * omega**2 * w0])
            s = through(s, mp.mpf("0.1"), mp.mpf("0.11"), mp.mpf("0.297"))
            s[3] += mp.mpf("0.05") * omega**2 * s[0]
            s[2] -= mp.mpf("2e-5") * omega**2 * s[1]
            s = through(s, mp.mpf("0.15"), mp.mpf("0.11"), mp.mpf("0.297"))
            s = through(s, mp.mpf("0.25"), mp.mpf("0.22"), mp.mpf("0.6"))
            cols.append(s)
        expected = cols[0][0] * cols[1][1] - cols[0][1] * cols[1][0]
        assert abs(determinant(chain, omega) / expected - 1) < 1e-30


def test_heavy_attached_mass_is_a_spring_mass_system():
    # a heavy point mass at a on a light beam: omega^2 -> 3 EI / ((L - a)^3 m_a) (the overhang is light)
    L, a, EI, m_a = 0.5, 0.2, 0.297, 200.0
    chain = UniformChain(ends=(L,), rho=(0.11,), EI=(EI,), masses=((a, m_a, 0),))
    omega = natural_frequencies(chain, 1)[0]
    assert float(omega**2) == pytest.approx(3 * EI / ((L - a) ** 3 * m_a), rel=1e-3)

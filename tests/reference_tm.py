r"""Independent reference: natural frequencies of a beam of uniform segments by transfer matrices in mpmath.

Shares no code with flatbeam (it reads plain numbers only). Coordinates as in flatbeam: x = 0 at the tip,
x = L at the clamp. The beam is a chain of uniform segments (rho_i, EI_i on [a_i, a_{i+1}]) with a tip
mass and inertia (m, J) at x = 0 and point masses/inertias (m_a, J_a) at interior points.

Derivation. With w = W(x) cos(omega t), rho w_tt + (EI w_xx)_xx = 0 gives on a uniform segment
W'''' = beta^4 W, beta^4 = rho omega^2 / EI. Its exact propagator over a length l acts on
(W, W'/beta, W''/beta^2, W'''/beta^3) as the circulant matrix of the Krylov-Duncan functions of z = beta l,

    S = (cosh z + cos z)/2,  T = (sinh z + sin z)/2,  U = (cosh z - cos z)/2,  V = (sinh z - sin z)/2,
    [[S, T, U, V], [V, S, T, U], [U, V, S, T], [T, U, V, S]]

(d/dz maps S -> V -> U -> T -> S, so each row is the derivative of the one above). Across segments the
state carried is (W, W', M = EI W'', Q = (EI W'')'), which is continuous at a segment boundary.

Point masses, from the virtual work of the kinetic energy 1/2 m_a w_t(a)^2 + 1/2 J_a w_xt(a)^2 after
integrating EI w'' dw'' by parts on each side of a:

    Q(a+) = Q(a-) + m_a omega^2 W(a),    M(a+) = M(a-) - J_a omega^2 W'(a).

The tip is the case a = 0 with Q(0-) = M(0-) = 0: m w_tt + (EI w_xx)_x = 0 and J w_xtt - EI w_xx = 0.
So the state at the tip is (W0, theta0) -> (W0, theta0, -J omega^2 theta0, m omega^2 W0), propagated to
x = L; the clamp W(L) = W'(L) = 0 leaves a 2 x 2 determinant D(omega) of the two propagated columns
(the 4 x 4 boundary determinant with the two tip rows eliminated). Every entry is an entire function of
omega^2, so D has no poles: its roots are bracketed by sign changes on a grid uniform in the total phase
Phi(omega) = sum_i beta_i l_i (roots of a uniform beam are pi apart in Phi; the grid takes 64 steps per pi)
and refined by mpmath's bisection-secant (anderson) at 40 digits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mpmath as mp

DIGITS = 40
STEPS_PER_PI = 64


@dataclass(frozen=True)
class UniformChain:
    """A beam of uniform segments: ``ends`` (x of each segment's clamp-side end, increasing, last = L),
    ``rho`` and ``EI`` per segment, tip (m, J), and ``masses`` as (at, m_a, J_a) triples."""

    ends: tuple
    rho: tuple
    EI: tuple
    m: float = 0.0
    J: float = 0.0
    masses: tuple = field(default=())

    @property
    def L(self):
        return self.ends[-1]


def _propagator(z):
    S, T = (mp.cosh(z) + mp.cos(z)) / 2, (mp.sinh(z) + mp.sin(z)) / 2
    U, V = (mp.cosh(z) - mp.cos(z)) / 2, (mp.sinh(z) - mp.sin(z)) / 2
    return mp.matrix([[S, T, U, V], [V, S, T, U], [U, V, S, T], [T, U, V, S]])


def _pieces(chain: UniformChain):
    """(length, rho, EI, point mass at the piece's start or None) for the pieces between breakpoints."""
    starts = [mp.mpf(0)] + [mp.mpf(e) for e in chain.ends[:-1]]
    points = sorted((mp.mpf(a), mp.mpf(m), mp.mpf(j)) for a, m, j in chain.masses)
    cuts = sorted({*starts, *(p[0] for p in points), mp.mpf(chain.L)})
    out = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        k = max(i for i, s in enumerate(starts) if s <= lo)
        at_lo = [(m, j) for a, m, j in points if a == lo]
        out.append((hi - lo, mp.mpf(chain.rho[k]), mp.mpf(chain.EI[k]), at_lo))
    return out


def _segment(state, length, rho, EI, omega2):
    """Propagate (W, W', M, Q) over a uniform piece."""
    beta = mp.root(rho * omega2 / EI, 4)
    scaled = mp.matrix([state[0], state[1] / beta, state[2] / (EI * beta**2), state[3] / (EI * beta**3)])
    out = _propagator(beta * length) * scaled
    return [out[0], out[1] * beta, out[2] * EI * beta**2, out[3] * EI * beta**3]


def determinant(chain: UniformChain, omega):
    """D(omega): the clamp's 2 x 2 determinant of the two tip-state columns (zero at a natural frequency)."""
    with mp.workdps(DIGITS):
        omega2 = mp.mpf(omega) ** 2
        columns = []
        for w0, t0 in ((1, 0), (0, 1)):
            state = [mp.mpf(w0), mp.mpf(t0), -mp.mpf(chain.J) * omega2 * t0, mp.mpf(chain.m) * omega2 * w0]
            for length, rho, EI, at in _pieces(chain):
                for m_a, j_a in at:
                    state[3] += m_a * omega2 * state[0]
                    state[2] -= j_a * omega2 * state[1]
                state = _segment(state, length, rho, EI, omega2)
            columns.append(state)
        return columns[0][0] * columns[1][1] - columns[0][1] * columns[1][0]


def _phase_per_sqrt_omega(chain: UniformChain):
    """Phi(omega) / sqrt(omega) = sum_i l_i (rho_i / EI_i)^(1/4)."""
    starts = [0.0] + list(chain.ends[:-1])
    return sum((mp.mpf(e) - mp.mpf(s)) * mp.root(mp.mpf(r) / mp.mpf(k), 4)
               for s, e, r, k in zip(starts, chain.ends, chain.rho, chain.EI))


def natural_frequencies(chain: UniformChain, count: int) -> list:
    """The lowest ``count`` natural angular frequencies (rad/s) as mpmath numbers at DIGITS digits."""
    with mp.workdps(DIGITS):
        c = _phase_per_sqrt_omega(chain)
        roots, k = [], 1
        previous_omega = mp.mpf(0)
        previous = determinant(chain, mp.mpf(10) ** -12)
        while len(roots) < count:
            omega = (k * mp.pi / STEPS_PER_PI / c) ** 2
            value = determinant(chain, omega)
            if value == 0:
                roots.append(omega)
            elif previous * value < 0:
                roots.append(mp.findroot(lambda w: determinant(chain, w), (previous_omega, omega),
                                         solver="anderson"))
            previous_omega, previous, k = omega, value, k + 1
            if k > STEPS_PER_PI * (count + 20) * 4:
                raise RuntimeError("reference_tm: roots not found")  # cannot happen for a physical beam
        return roots


def frequencies_float(chain: UniformChain, count: int) -> list[float]:
    """natural_frequencies rounded to float."""
    return [float(r) for r in natural_frequencies(chain, count)]

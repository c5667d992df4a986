"""What every semi-discrete beam model provides, so that the simulator and the
FMU exporters treat the finite-difference and the finite-element model alike.

A model is the linear second-order system

    M q''(t) + K q(t) = b0 f(t) + b2 f''(t)

in generalized coordinates q (length n), driven by the cart position f(t).
Contract for a subclass (its ``__init__`` sets these attributes):

1. ``M``: the symmetric positive definite (n, n) mass matrix (``scipy.sparse``
   CSR), ``b2``: the f'' input vector (length n).
   The strain energy is given in factored form: curvature-like strains
   kappa = G q + g f at sample points with quadrature weights ``strain_weights``
   (EI times the point's share of [0, L]), U = 1/2 sum_k weights_k kappa_k^2.
   ``G`` (sparse, (n_s, n)) and ``g`` (n_s,) are set by the subclass; then
   ``K = G^T W G`` and ``b0 = -G^T W g`` follow. The factored form keeps the
   low frequencies and the strain energy accurate, where K itself (condition
   number above 1e9) would lose digits.
2. ``r``: the rigid translation, ``q = r f`` is the beam at rest with the cart
   at f (so ``K r = b0``).
3. ``outputs``: a dict with the keys of ``OUTPUT_NAMES``, each a
   ``LinearOutput`` y = c q + d0 f + d2 f''. Signs follow the paper:
   ``clamp_moment`` = EI(L) w_xx(L), ``clamp_shear`` = (EI w_xx)_x(L). The
   force the cart exerts on the beam is -clamp_shear (total momentum balance).
4. ``node_output(i)``: the ``LinearOutput`` of w(x_i) at node x_i = i h.
5. ``coordinates(w, w_x)``: the coordinates q of a profile given by its values
   and slopes at the n_intervals + 1 nodes.

Energy is measured in the cart frame, u = q - r f:

    E = 1/2 u'^T M u' + 1/2 u^T K u,

kinetic (beam, tip mass m and tip inertia J) plus strain. With f'' = 0 no work
is done on the relative motion, so E is conserved while the cart stands still
(where it equals the energy in the ground frame) or moves at constant speed.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import numpy as np
import scipy.linalg
import scipy.sparse

from flatbeam.common.errors import InputError

OUTPUT_NAMES = ("tip", "tip_slope", "clamp_shear", "clamp_moment")
MIN_INTERVALS = 4
#: The finest equal mesh a beam's breakpoints may ask for (a mass at x = 0.123457 m would need 500000 intervals).
MAX_MESH_INTERVALS = 20000


def _exact(value) -> Fraction:
    """A breakpoint as an exact fraction (sympy Rationals print as "p/q", floats at their shortest repr)."""
    return Fraction(str(value))


def breakpoint_positions(beam) -> list:
    """The exact interior breakpoints of a beam: segment boundaries and attachment positions."""
    segments = tuple(beam.segments)
    return [seg.start for seg in segments[1:]] + [mass.at for mass in beam.masses]


def mesh_intervals(beam, requested: int) -> int:
    """The smallest multiple of the breakpoints' common step that is >= ``requested``.

    Both plants use equal intervals h = L/N (the FD scheme is second order only on an equal mesh, and the
    simulator, the FMU and the Modelica export index nodes as x_i = i h); a segment boundary or an attachment
    must sit on a node, so N is rounded up until h divides every breakpoint.
    """
    L = _exact(beam.L)
    step = 1
    for position in breakpoint_positions(beam):
        step = math.lcm(step, (_exact(position) / L).denominator)
        n = -(-requested // step) * step
        if n > MAX_MESH_INTERVALS:
            raise InputError(f"beam breakpoint x = {float(position):.15g}: an equal mesh with a node there and on "
                             f"every other breakpoint needs a multiple of {step} intervals, more than "
                             f"{MAX_MESH_INTERVALS}; round the positions to a coarser grid (e.g. mm)")
    return -(-requested // step) * step


@dataclass(frozen=True)
class LinearOutput:
    """An output y = c @ q + d0 * f + d2 * f''."""

    c: np.ndarray
    d0: float = 0.0
    d2: float = 0.0

    def __call__(self, q, f=0.0, f_dd=0.0):
        """Evaluate for q of shape (n,) or (samples, n)."""
        return np.asarray(q) @ self.c + self.d0 * np.asarray(f) + self.d2 * np.asarray(f_dd)


class BeamModel(ABC):
    """Base of the semi-discrete beam models; see the module docstring for the contract."""

    def __init__(self, beam, n_intervals: int):
        if (isinstance(n_intervals, bool) or not isinstance(n_intervals, numbers.Integral)
                or n_intervals < MIN_INTERVALS):
            raise InputError(f"n_intervals = {n_intervals!r}: must be an integer >= {MIN_INTERVALS}; "
                             "a coarser mesh cannot represent even the first bending mode")
        self.beam = beam
        self.n_intervals = mesh_intervals(beam, int(n_intervals))
        self.L = float(beam.L)
        self.m = float(beam.m)
        self.J = float(beam.J)
        self.h = self.L / self.n_intervals
        self.x = np.linspace(0.0, self.L, self.n_intervals + 1)

    def sample(self, name: str, xs: np.ndarray) -> np.ndarray:
        """rho or EI at xs, checked finite and positive (a callable profile may misbehave)."""
        values = np.asarray(getattr(self.beam, f"{name}_at")(xs), dtype=float)
        bad = ~np.isfinite(values) | (values <= 0)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(f"beam.{name}({float(xs[k]):.6g}) = {float(values[k])!r}: "
                             "must be finite and > 0 on [0, L]")
        return values

    def node_of(self, position) -> int:
        """The node index of a breakpoint (exact: mesh_intervals put it on a node)."""
        return int(_exact(position) / _exact(self.beam.L) * self.n_intervals)

    @property
    def attachments(self) -> list[tuple[int, float, float]]:
        """(node, m, J) of each attached point mass (the tip mass is ``m``, ``J``)."""
        return [(self.node_of(a.at), float(a.m), float(a.J)) for a in self.beam.masses]

    def node_sides(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """rho or EI at the nodes from the tip side and from the clamp side (they differ at a segment boundary)."""
        right = self.sample(name, self.x)
        left = right.copy()
        for seg in tuple(self.beam.segments)[:-1]:
            i = self.node_of(seg.end)
            left[i] = self.sample_profile(getattr(seg, name), name, self.x[i])
        return left, right

    def sample_profile(self, profile, name: str, at: float) -> float:
        value = float(np.asarray(profile(np.array([at])), dtype=float).ravel()[0])
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"beam.{name}({at:.6g}) = {value!r}: must be finite and > 0 on [0, L]")
        return value

    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return self.M.shape[0]

    @cached_property
    def K(self) -> scipy.sparse.csr_matrix:
        return (self.G.T @ scipy.sparse.diags(self.strain_weights) @ self.G).tocsr()

    @cached_property
    def b0(self) -> np.ndarray:
        return -(self.G.T @ (self.strain_weights * self.g))

    @abstractmethod
    def node_output(self, i: int) -> LinearOutput:
        """w(x_i) as a LinearOutput."""

    @abstractmethod
    def coordinates(self, w: np.ndarray, w_x: np.ndarray) -> np.ndarray:
        """q of the profile with values w and slopes w_x at the nodes."""

    def check_node(self, i) -> int:
        if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= i <= self.n_intervals:
            raise InputError(f"node = {i!r}: must be an integer in 0..{self.n_intervals}")
        return int(i)

    def rest(self, f: float) -> np.ndarray:
        """Coordinates of the beam at rest with the cart at f."""
        return self.r * f

    @cached_property
    def relative_load(self) -> np.ndarray:
        """beta in M u'' + K u = beta f'' for u = q - r f (the inertial load of the rigid motion)."""
        return self.b2 - self.M @ self.r

    def static_deflection(self, acceleration: float) -> np.ndarray:
        """Relative deflection u = q - r f under a constant cart acceleration (the quasi-static state).

        Solved through the modes: a direct solve with K loses cond(K) * eps.
        """
        omega, phi = self.modes
        return phi @ ((phi.T @ self.relative_load) / omega**2) * acceleration

    def energy(self, q, q_t, f, f_t):
        """Cart-frame energy (kinetic + strain) for q, q_t of shape (n,) or (samples, n)."""
        u = np.asarray(q) - np.multiply.outer(f, self.r)
        v = np.asarray(q_t) - np.multiply.outer(f_t, self.r)
        strain = (self.G @ u.T).T  # G u = G q + g f, as G r = -g
        return 0.5 * (np.sum((v @ self.M) * v, axis=-1) + np.sum(self.strain_weights * strain**2, axis=-1))

    @cached_property
    def modes(self) -> tuple[np.ndarray, np.ndarray]:
        """(omega, Phi): angular frequencies ascending and M-orthonormal mode shapes (columns).

        The omega are the singular values of W^(1/2) G L^(-T) with M = L L^T:
        their errors are absolute in omega_max, i.e. relative sqrt(cond K) * eps
        (1e-11 for the low modes) instead of cond(K) * eps for an eigensolver
        on K, M directly (1e-6 on the default mesh).
        """
        chol = scipy.linalg.cholesky(self.M.toarray(), lower=True)
        A = np.sqrt(self.strain_weights)[:, None] * self.G.toarray()
        B = scipy.linalg.solve_triangular(chol, A.T, lower=True).T
        _, sigma, vt = scipy.linalg.svd(B, full_matrices=False)
        phi = scipy.linalg.solve_triangular(chol.T, vt[::-1].T, lower=False)
        return sigma[::-1].copy(), phi


def natural_frequencies(beam_model: BeamModel, count: int) -> np.ndarray:
    """The lowest ``count`` natural angular frequencies omega_k (rad/s) of the beam clamped to a fixed cart."""
    if isinstance(count, bool) or not isinstance(count, numbers.Integral) or not 1 <= count <= beam_model.n:
        raise InputError(f"count = {count!r}: must be an integer in 1..{beam_model.n} (the model's coordinates)")
    return beam_model.modes[0][:count].copy()

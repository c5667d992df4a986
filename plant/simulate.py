r"""Reference time integration: exact modal propagation for a piecewise-quintic cart motion.

In cart-frame coordinates u = q - r f the model reads M u'' + K u = beta f''
with beta = b2 - M r. With M-orthonormal modes (omega_k, phi_k) and
u = sum_k eta_k phi_k every mode is an oscillator

    eta_k'' + omega_k^2 eta_k = gamma_k f''(t),    gamma = Phi^T beta.

Between grid times t_j = j dt the cart position is the quintic Hermite
interpolant of (f, f', f'') at both ends, so f'' is a cubic in s = (t - t_j)/dt
and each step is solved exactly: with z_k = omega_k eta_k + i eta_k',

    z_k(t_{j+1}) = exp(-i omega_k dt) z_k(t_j) + gamma_k sum_{p=0}^{3} a_{p,j} G_{k,p},

where f'' = sum_p a_{p,j} s^p on the step and G_{k,p} is the response to the
forcing s^p from rest, dt p! phi_{p+1}(A_k dt) e_2 with the phi-functions of
A_k = omega_k [[0, 1], [-1, 0]] (one batched matrix exponential). There is no
stability limit and no time-discretisation error beyond the interpolation of
f: O(dt^6) in f, O(dt^4) in f'' and, because the interpolation error of f''
has zero mean and first moment on each step, about O(dt^6) in the response of
the resolved modes. The cart-frame energy is 1/2 sum_k |z_k|^2.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg

from flatbeam.common.checks import positive
from flatbeam.common.errors import InputError

from .model import OUTPUT_NAMES, BeamModel

_HERMITE_END = np.array([[10.0, -4.0, 0.5], [-15.0, 7.0, -1.0], [6.0, -3.0, 0.5]])
_BLOCK_VALUES = 1_000_000  # complex modes x steps held at once (16 MB per array)


def _finite_array(name: str, value, shape=None) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: must be an array of numbers, got {type(value).__name__}") from exc
    if shape is not None and array.shape != shape:
        raise InputError(f"{name} has shape {array.shape}: must have shape {shape}")
    if not np.all(np.isfinite(array)):
        where = np.flatnonzero(~np.isfinite(array.ravel()))[0]
        raise InputError(f"{name}[{where}] = {float(array.ravel()[where])!r}: must be finite (no NaN or inf)")
    return array


def quintic_coefficients(f0, d0, a0, f1, d1, a1, dt):
    """Coefficients c_0..c_5 in s = (t - t_0)/dt of the quintic with the given end values of f, f', f''."""
    c0, c1, c2 = f0, d0 * dt, a0 * dt**2 / 2
    rest = np.array([f1 - c0 - c1 - c2, d1 * dt - c1 - 2 * c2, a1 * dt**2 - 2 * c2])
    c3, c4, c5 = np.tensordot(_HERMITE_END, rest, axes=1)
    return np.array([c0, c1, c2, c3, c4, c5])


class CartSamples:
    """Cart motion sampled as f, f', f'' at increasing times t; the quintic Hermite interpolant in between.

    Calling it returns (f, f', f'') at any times inside [t[0], t[-1]].
    """

    def __init__(self, t, f, f_t, f_tt):
        self.t = _finite_array("cart t", t)
        if self.t.ndim != 1 or self.t.size < 2:
            raise InputError(f"cart t has shape {self.t.shape}: must be 1-D with at least 2 samples")
        if not np.all(np.diff(self.t) > 0):
            k = int(np.argmin(np.diff(self.t)))
            raise InputError(f"cart t[{k + 1}] = {self.t[k + 1]!r} after t[{k}] = {self.t[k]!r}: "
                             "times must be strictly increasing")
        shape = self.t.shape
        values = [_finite_array(name, v, shape) for name, v in (("cart f", f), ("cart f_t", f_t), ("cart f_tt", f_tt))]
        self.f, self.f_t, self.f_tt = values
        self._dt = np.diff(self.t)
        self._coef = quintic_coefficients(self.f[:-1], self.f_t[:-1], self.f_tt[:-1],
                                           self.f[1:], self.f_t[1:], self.f_tt[1:], self._dt)

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        span = self.t[-1] - self.t[0]
        if np.any(t < self.t[0] - 1e-12 * span) or np.any(t > self.t[-1] + 1e-12 * span):
            raise InputError(f"cart samples cover [{self.t[0]!r}, {self.t[-1]!r}] s, asked for "
                             f"[{t.min()!r}, {t.max()!r}] s")
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        dt = self._dt[k]
        s = (t - self.t[k]) / dt
        c = self._coef[:, k]
        f = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
        f_t = (c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))) / dt
        f_tt = (2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))) / dt**2
        return f, f_t, f_tt


@dataclass(frozen=True)
class SimulationResult:
    """Time series on the grid t (SI units).

    ``w`` holds the node displacements, shape (len(t), len(x)), if requested."""

    t: np.ndarray
    f: np.ndarray
    f_t: np.ndarray
    f_tt: np.ndarray
    tip: np.ndarray
    tip_slope: np.ndarray
    clamp_shear: np.ndarray
    clamp_moment: np.ndarray
    energy: np.ndarray
    x: np.ndarray
    w: np.ndarray | None
    q_final: np.ndarray
    q_t_final: np.ndarray
    step: float


def evaluate_cart(cart, t: np.ndarray, t_end: float):
    """(f, f', f'') of ``cart`` (CartSamples, checked to cover [0, t_end], or a callable t -> (f, f_t, f_tt))
    at the times ``t``, each a finite array of t's shape; anything else is an InputError."""
    if isinstance(cart, CartSamples):
        tol = 1e-9 * max(t_end, cart.t[-1] - cart.t[0])
        if cart.t[0] > tol:
            raise InputError(f"cart samples start at t = {cart.t[0]!r} s: must start at t = 0")
        if cart.t_end < t_end - tol:
            raise InputError(f"cart samples end at t = {cart.t_end!r} s, before t_end = {t_end!r} s: "
                             "the signal must cover the whole simulated time")
        f, f_t, f_tt = cart(np.clip(t, cart.t[0], cart.t_end))
    elif callable(cart):
        try:
            f, f_t, f_tt = cart(t)
        except (TypeError, ValueError) as exc:
            raise InputError(f"cart = {cart!r}: a callable cart must return (f, f_t, f_tt) "
                             f"for an array of times: {exc}") from exc
    else:
        raise InputError(f"cart = {cart!r}: must be a CartSamples or a callable t -> (f, f_t, f_tt)")
    return tuple(_finite_array(f"cart {name}(t)", np.broadcast_to(v, t.shape), t.shape)
                 for name, v in (("f", f), ("f_t", f_t), ("f_tt", f_tt)))


def node_slopes(values: np.ndarray, spacing: float) -> np.ndarray:
    """First derivative at every sample from the 5-point, 4th-order stencil nearest to it."""
    n = values.size
    starts = np.clip(np.arange(n) - 2, 0, n - 5)
    offsets = np.arange(n) - starts  # position of the sample inside its window, 0..4
    slopes = np.empty(n)
    for position in range(5):
        nodes = np.arange(5) - position
        weights = np.linalg.solve(np.vander(nodes, increasing=True).T, np.eye(5)[1])
        chosen = offsets == position
        windows = starts[chosen, None] + np.arange(5)
        slopes[chosen] = values[windows] @ weights / spacing
    return slopes


_REFINE = 16  # a callable profile is sampled this much finer than the mesh for its slopes


def _profile(model: BeamModel, name: str, profile) -> tuple[np.ndarray, np.ndarray]:
    """Node values and node slopes of a callable w(x) or of an array of node values."""
    x = model.x
    if callable(profile):
        fine_x = np.linspace(0.0, model.L, _REFINE * model.n_intervals + 1)
        try:
            fine = np.broadcast_to(profile(fine_x), fine_x.shape)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{name}: a callable profile must map an array of x in [0, L] to "
                             f"an array of the same shape: {exc}") from exc
        fine = _finite_array(f"{name}(x)", fine, fine_x.shape)
        return fine[::_REFINE], node_slopes(fine, model.h / _REFINE)[::_REFINE]
    values = _finite_array(name, profile, x.shape)
    return values, node_slopes(values, model.h)


def initial_state(model: BeamModel, w0, w0_t, f0: float, f0_t: float):
    """The model coordinates (q0, q0_t) of the start profiles w0, w0_t (None: at rest with the cart f0)."""
    zero = np.zeros(model.n_intervals + 1)
    w, w_x = _profile(model, "w0", w0) if w0 is not None else (np.full_like(zero, f0), zero)
    v, v_x = _profile(model, "w0_t", w0_t) if w0_t is not None else (zero, zero)
    for label, end, cart_value, scale in (("w0(L)", w[-1], f0, np.max(np.abs(w))),
                                          ("w0_t(L)", v[-1], f0_t, np.max(np.abs(v)))):
        if abs(end - cart_value) > 1e-8 * (1.0 + scale):
            which = "f(0)" if label == "w0(L)" else "f_t(0)"
            raise InputError(f"{label} = {float(end)!r} but the cart has {which} = {float(cart_value)!r}: the clamp "
                             f"moves with the cart, so they must agree (a beam at rest needs f_t(0) = 0)")
    return model.coordinates(w, w_x), model.coordinates(v, v_x)


def _step_responses(omega: np.ndarray, dt: float, damping: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact step of every mode over dt in z = omega eta + i eta': z <- alpha z + beta conj(z) + sum_p a_p G_p
    for the forcing f'' = sum_p a_p s^p, s = (t - t_j)/dt; G_{k,p} is the response to s^p from rest.

    A_k = omega_k [[0, 1], [-1, -2 zeta]] on (omega eta, eta'); [exp(A dt), phi_1 e2 .. phi_4 e2] come from one
    batched matrix exponential. Undamped, alpha = exp(-i omega dt) and beta = 0.
    """
    n = omega.size
    H = np.zeros((n, 6, 6))
    H[:, 0, 1], H[:, 1, 0] = omega * dt, -omega * dt
    H[:, 1, 1] = -2.0 * damping * omega * dt
    H[:, 1, 2] = 1.0
    H[:, 2, 3] = H[:, 3, 4] = H[:, 4, 5] = 1.0
    E = scipy.linalg.expm(H)
    phi = E[:, :2, 2:]  # [phi_1 e2, ..., phi_4 e2] of A dt
    G = phi * (dt * np.array([1.0, 1.0, 2.0, 6.0]))
    if damping == 0.0:  # exactly the rotation (the paper's plant, bit for bit as before)
        alpha, beta = np.exp(-1j * omega * dt), np.zeros(n, dtype=complex)
    else:
        a, b, c, d = E[:, 0, 0], E[:, 0, 1], E[:, 1, 0], E[:, 1, 1]
        alpha, beta = 0.5 * ((a + d) + 1j * (c - b)), 0.5 * ((a - d) + 1j * (c + b))
    return G[:, 0, :] + 1j * G[:, 1, :], alpha, beta


def truncation(model: BeamModel, modes: int | None) -> int:
    """The number of modes kept: all of the model's (None) or the lowest ``modes``, checked."""
    if modes is None:
        return model.n
    if isinstance(modes, bool) or not isinstance(modes, numbers.Integral) or not 1 <= modes <= model.n:
        raise InputError(f"modes = {modes!r}: must be an integer in 1..{model.n} (the model's coordinates) or None")
    return int(modes)


def modal_damping(damping) -> float:
    """The modal damping ratio zeta, checked: a finite number in [0, 1]."""
    if isinstance(damping, bool) or not isinstance(damping, numbers.Real) or not 0.0 <= float(damping) <= 1.0:
        raise InputError(f"damping = {damping!r}: must be a modal damping ratio zeta in [0, 1] (0: undamped)")
    return float(damping)


def simulate(model: BeamModel, cart: CartSamples | Callable, t_end: float, dt: float, *,
             w0=None, w0_t=None, nodes: bool = False, modes: int | None = None,
             damping: float = 0.0) -> SimulationResult:
    """Simulate the beam model driven by the cart from t = 0 to t_end: the Python reference plant.

    Each mode is propagated exactly for the quintic Hermite interpolant of the cart's f, f', f''
    between grid points (the module docstring gives the scheme): no stability limit, and no time
    error beyond that interpolation (about O(dt^6) in the resolved modes' response).

    Parameters
    ----------
    model : flatbeam.FiniteDifferenceBeam or flatbeam.HermiteBeam
        The semi-discrete beam.
    cart : flatbeam.plant.simulate.CartSamples or callable
        The cart's motion: samples of f, f', f'' (quintic Hermite in between), or a callable
        t -> (f, f_t, f_tt) on arrays of times.
    t_end : float
        End time in s (> 0).
    dt : float
        The largest step in s; the grid has ceil(t_end/dt) equal steps.
    w0, w0_t : callable or numpy.ndarray, optional
        The initial displacement and velocity, each a callable of x or an array of the
        n_intervals + 1 node values; None is the beam at rest at the cart's initial position.
    nodes : bool
        Also return the node displacements w, shape (len(t), n_intervals + 1).
    modes : int, optional
        None for every mode of the model (the paper's plant); an integer m for the truncated modal
        plant of the plant FMU's modal Model Exchange: the lowest m modes are integrated and the
        others enter quasi-statically (mode-acceleration method), so the outputs keep the static
        response of the whole model. The start state is projected onto the kept modes.
    damping : float
        Modal damping ratio zeta in [0, 1], the same for every mode
        (eta_k'' + 2 zeta omega_k eta_k' + omega_k^2 eta_k = gamma_k f''); 0: undamped.

    Returns
    -------
    flatbeam.plant.simulate.SimulationResult
        Time series on the grid ``t`` in SI units: ``f``, ``f_t``, ``f_tt``, ``tip``, ``tip_slope``,
        ``clamp_moment``, ``clamp_shear``, ``energy`` (and ``w`` with ``nodes=True``).
    """
    if not isinstance(model, BeamModel):
        raise InputError(f"model = {model!r}: must be a BeamModel (FiniteDifferenceBeam or HermiteBeam)")
    t_end = positive("t_end", t_end, unit="seconds")
    dt = positive("dt", dt, unit="seconds")
    n_steps = max(1, math.ceil(t_end / dt - 1e-9))
    step = t_end / n_steps
    t = np.linspace(0.0, t_end, n_steps + 1)
    f, f_t, f_tt = evaluate_cart(cart, t, t_end)
    q0, q0_t = initial_state(model, w0, w0_t, f[0], f_t[0])
    kept, damping = truncation(model, modes), modal_damping(damping)

    omega_all, phi_all = model.modes
    gamma_all = phi_all.T @ model.relative_load
    omega, phi, gamma = omega_all[:kept], phi_all[:, :kept], gamma_all[:kept]
    M = model.M
    z = omega * (phi.T @ (M @ (q0 - model.r * f[0]))) + 1j * (phi.T @ (M @ (q0_t - model.r * f_t[0])))
    responses, rotation, mirror = _step_responses(omega, step, damping)
    forcing = responses * gamma[:, None]  # (modes, 4)
    # the modes left out, quasi-static: u = sum_k phi_k gamma_k / omega_k^2 f'' (none if all are kept)
    static = phi_all[:, kept:] @ (gamma_all[kept:] / omega_all[kept:] ** 2)
    static_energy = 0.5 * np.sum((gamma_all[kept:] / omega_all[kept:]) ** 2)

    # f'' on each step as a cubic in s: the second derivative of the quintic Hermite interpolant
    coef = quintic_coefficients(f[:-1], f_t[:-1], f_tt[:-1], f[1:], f_t[1:], f_tt[1:], step)
    cubic = np.array([2 * coef[2], 6 * coef[3], 12 * coef[4], 20 * coef[5]]) / step**2

    # outputs as rows on (Re z, f, f''); eta = Re z / omega
    rows = {name: model.outputs[name] for name in OUTPUT_NAMES}
    if nodes:
        rows.update({i: model.node_output(i) for i in range(model.n_intervals + 1)})
    modal = np.array([out.c @ phi / omega for out in rows.values()])
    rigid = np.array([out.c @ model.r + out.d0 for out in rows.values()])
    accel = np.array([out.d2 + out.c @ static for out in rows.values()])

    values = np.empty((n_steps + 1, len(rows)))
    energy = np.empty(n_steps + 1)
    values[0], energy[0] = modal @ z.real, 0.5 * np.sum(np.abs(z) ** 2)
    block = max(1, _BLOCK_VALUES // omega.size)
    for start in range(0, n_steps, block):
        stop = min(start + block, n_steps)
        load = forcing @ cubic[:, start:stop]  # (modes, steps)
        states = np.empty_like(load)
        if damping == 0.0:
            rotated = rotation * z  # z_(j+1) = load_j + rotation z_j, every mode at once
            for j in range(stop - start):
                states[:, j] = load[:, j] + rotated
                rotated = rotation * states[:, j]
        else:
            rotated = rotation * z + mirror * z.conj()
            for j in range(stop - start):
                states[:, j] = load[:, j] + rotated
                rotated = rotation * states[:, j] + mirror * states[:, j].conj()
        z = states[:, -1]
        values[start + 1:stop + 1] = states.real.T @ modal.T
        energy[start + 1:stop + 1] = 0.5 * np.sum(np.abs(states) ** 2, axis=0)
    values += np.outer(f, rigid) + np.outer(f_tt, accel)
    energy += static_energy * f_tt**2

    q_final = phi @ (z.real / omega) + model.r * f[-1] + static * f_tt[-1]
    q_t_final = phi @ z.imag + model.r * f_t[-1]
    return SimulationResult(
        t=t, f=f, f_t=f_t, f_tt=f_tt,
        tip=values[:, 0], tip_slope=values[:, 1], clamp_shear=values[:, 2], clamp_moment=values[:, 3],
        energy=energy,
        x=model.x.copy(), w=values[:, 4:] if nodes else None,
        q_final=q_final, q_t_final=q_t_final, step=step)

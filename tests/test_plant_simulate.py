"""The reference simulation: energy, step-size convergence, initial states, input handling and bad input."""

import numpy as np
import pytest

from flatbeam.plant import CartSamples, FiniteDifferenceBeam, HermiteBeam, simulate
from flatbeam.plant.inputs import smoothstep_cart
from flatbeam.symbolic.beam import Beam

EXPERIMENT = Beam.experiment()


@pytest.fixture(scope="module")
def fd():
    return FiniteDifferenceBeam(EXPERIMENT, 40)


@pytest.mark.parametrize("model_class", [FiniteDifferenceBeam, HermiteBeam])
def test_energy_is_conserved_once_the_cart_stops(model_class):
    model = model_class(EXPERIMENT, 30)
    result = simulate(model, smoothstep_cart(0.4, 0.0, 1.0), 3.0, 1e-3)
    moving, held = result.t < 1.0, result.t >= 1.0
    assert result.energy[0] == 0.0
    assert np.ptp(result.energy[moving]) > 1e-3  # the motion pumps energy in and out
    held_energy = result.energy[held]
    assert held_energy[0] > 1e-5
    assert np.ptp(held_energy) < 1e-12 * held_energy[0]
    # the modal energy is the model's kinetic + strain energy of the final state
    assert model.energy(result.q_final, result.q_t_final, result.f[-1], result.f_t[-1]) == \
        pytest.approx(result.energy[-1], rel=1e-10)


def test_step_size_convergence(fd):
    def cart(t):  # not a polynomial: the interpolation between samples is not exact
        return 0.05 * (1 - np.cos(30 * t)), 1.5 * np.sin(30 * t), 45 * np.cos(30 * t)

    reference = simulate(fd, cart, 1.0, 1.25e-3)
    errors = []
    for dt in (0.04, 0.02, 0.01):
        result = simulate(fd, cart, 1.0, dt)
        stride = round(dt / 1.25e-3)
        errors.append(np.abs(result.tip - reference.tip[::stride]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 4.5), orders
    assert errors[-1] < 1e-9


def test_a_beam_at_rest_with_the_cart_held_stays_at_rest(fd):
    result = simulate(fd, lambda t: (np.full_like(t, 0.4), 0 * t, 0 * t), 1.0, 1e-2, nodes=True)
    np.testing.assert_allclose(result.w, 0.4, rtol=0, atol=1e-14)
    np.testing.assert_allclose(result.clamp_shear, 0, atol=1e-9)
    assert np.all(result.energy < 1e-20)


def test_samples_on_the_simulation_grid_reproduce_the_function_input(fd):
    cart = smoothstep_cart(0.0, 0.2, 0.5)
    t = np.linspace(0, 1, 101)
    sampled = simulate(fd, CartSamples(t, *cart(t)), 1.0, 0.01)
    direct = simulate(fd, cart, 1.0, 0.01)
    np.testing.assert_allclose(sampled.tip, direct.tip, rtol=1e-12, atol=1e-18)
    # a coarser sample grid is interpolated (exactly for this degree-7 polynomial up to O(dt^6))
    coarse_t = np.linspace(0, 1, 51)
    coarse = simulate(fd, CartSamples(coarse_t, *cart(coarse_t)), 1.0, 0.01)
    np.testing.assert_allclose(coarse.tip, direct.tip, atol=1e-7)


def test_cart_samples_interpolate_quintics_exactly():
    c = np.array([0.3, -1.0, 2.0, 0.5, -0.7, 0.2])
    poly = np.polynomial.Polynomial(c)
    t = np.array([0.0, 0.3, 1.1, 2.0])
    samples = CartSamples(t, poly(t), poly.deriv()(t), poly.deriv(2)(t))
    tt = np.linspace(0, 2, 37)
    for value, expected in zip(samples(tt), (poly(tt), poly.deriv()(tt), poly.deriv(2)(tt))):
        np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-12)


def static_profile(L, m, rho, EI, a):
    """Cart-frame static deflection of a uniform beam under a cart acceleration a (see test_plant_static)."""
    def u(x):  # int_x^L (s - x) M(s) ds / EI with M(s) = -a (m s + rho s^2 / 2)
        return -a / EI * (m * (L**3 / 3 - x * L**2 / 2 + x**3 / 6) + rho / 2 * (L**4 / 4 - x * L**3 / 3 + x**4 / 12))
    return u


@pytest.mark.parametrize("model_class", [FiniteDifferenceBeam, HermiteBeam])
def test_release_from_a_deflected_profile(model_class):
    # released from its static deflection under a cart acceleration of 1 m/s^2, the beam swings
    # about the straight beam, mostly in the first mode
    beam = Beam(L="0.5", m="0.402", J="1.9e-4", rho="0.11", EI="0.297")
    model = model_class(beam, 40)
    u_static = model.static_deflection(1.0)
    tip0 = model.outputs["tip"](u_static)
    nodes = np.array([model.node_output(i)(u_static) for i in range(model.n_intervals + 1)])
    hold = lambda t: (np.full_like(t, 0.1), 0 * t, 0 * t)  # noqa: E731
    from_array = simulate(model, hold, 1.0, 1e-3, w0=0.1 + nodes)
    assert from_array.tip[0] == pytest.approx(0.1 + tip0, rel=1e-12)
    assert np.max(from_array.tip - 0.1) == pytest.approx(-tip0, rel=0.05)
    assert np.ptp(from_array.energy) < 1e-12 * from_array.energy[0]
    # the exact static deflection as a callable gives the same motion
    exact = static_profile(0.5, 0.402, 0.11, 0.297, 1.0)
    assert exact(0.0) == pytest.approx(tip0, rel=1e-3)
    from_callable = simulate(model, hold, 1.0, 1e-3, w0=lambda xs: 0.1 + exact(xs))
    np.testing.assert_allclose(from_callable.tip, from_array.tip, atol=2e-3 * abs(tip0))


def test_initial_velocity_profile(fd):
    # a uniform velocity of the whole beam with the cart moving at the same speed: rigid motion
    speed = 0.2
    cart = lambda t: (speed * t, speed + 0 * t, 0 * t)  # noqa: E731
    result = simulate(fd, cart, 0.5, 1e-2, w0=lambda x: 0 * x, w0_t=lambda x: speed + 0 * x)
    np.testing.assert_allclose(result.tip, result.f, atol=1e-12)


BAD_CALLS = [
    (dict(dt=0.0), "dt = 0.0"),
    (dict(dt=-1e-3), "dt = -0.001"),
    (dict(dt=float("nan")), "dt = nan"),
    (dict(t_end=float("inf")), "t_end = inf"),
    (dict(cart=CartSamples([0.0, 0.5], [0, 0], [0, 0], [0, 0])), "before t_end = 1.0"),
    (dict(cart=CartSamples([0.2, 1.0], [0, 0], [0, 0], [0, 0])), "must start at t = 0"),
    (dict(cart=lambda t: (0 * t + np.nan, 0 * t, 0 * t)), "cart f\\(t\\)\\[0\\] = nan"),
    (dict(cart="0.4"), "must be a CartSamples or a callable"),
    (dict(w0=np.zeros(3)), "w0 has shape \\(3,\\)"),
    (dict(w0=lambda x: 0.1 + 0 * x), "w0\\(L\\) = 0.1 but the cart has f\\(0\\) = 0.0"),
    (dict(w0=lambda x: np.where(x > 0.2, np.nan, 0.0)), "w0\\(x\\)\\[.*\\] = nan"),
    (dict(w0_t=lambda x: 0 * x + 1.0), "w0_t\\(L\\) = 1.0"),
    (dict(cart=lambda t: (0 * t, 0 * t + 1.0, 0 * t)), "f_t\\(0\\) = 1.0"),
]


@pytest.mark.parametrize("change, message", BAD_CALLS, ids=[m for _, m in BAD_CALLS])
def test_bad_input_is_rejected_with_a_message(fd, change, message):
    call = dict(cart=lambda t: (0 * t, 0 * t, 0 * t), t_end=1.0, dt=1e-2)
    call.update(change)
    with pytest.raises(ValueError, match=message):
        simulate(fd, call.pop("cart"), **call)


@pytest.mark.parametrize("model_class", [FiniteDifferenceBeam, HermiteBeam])
@pytest.mark.parametrize("n_intervals", [3, 0, 10.0, True])
def test_too_coarse_or_non_integer_mesh_is_rejected(model_class, n_intervals):
    with pytest.raises(ValueError, match=f"n_intervals = {n_intervals!r}: must be an integer >= 4"):
        model_class(EXPERIMENT, n_intervals)


def test_bad_cart_samples_are_rejected():
    with pytest.raises(ValueError, match="strictly increasing"):
        CartSamples([0.0, 0.5, 0.5], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="cart f_tt\\[1\\] = nan"):
        CartSamples([0.0, 1.0], [0, 0], [0, 0], [0, np.nan])
    with pytest.raises(ValueError, match="cart f has shape \\(1,\\)"):
        CartSamples([0.0, 1.0], [0], [0, 0], [0, 0])

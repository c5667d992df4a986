"""The finite-difference model: the documented equations, structure, and O(h^2) convergence to the FE reference."""

import numpy as np

from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam, natural_frequencies, simulate
from flatbeam.plant.inputs import smoothstep_cart
from flatbeam.symbolic.beam import Beam

EXPERIMENT = Beam.experiment()


def documented_accelerations(beam, N, q, f):
    """theta'', w_0'' .. w_{N-1}'' written out as in the plant.fd docstring (the C/Modelica form)."""
    L, m, J = float(beam.L), float(beam.m), float(beam.J)
    h = L / N
    x = np.linspace(0, L, N + 1)
    rho, EI = beam.rho_at(x), beam.EI_at(x)
    theta, w = q[0], np.r_[q[1:], f]
    Mo = np.empty(N + 1)
    Mo[0] = 2 * EI[0] * (w[1] - w[0] - h * theta) / h**2
    for i in range(1, N):
        Mo[i] = EI[i] * (w[i - 1] - 2 * w[i] + w[i + 1]) / h**2
    Mo[N] = 2 * EI[N] * (w[N - 1] - f) / h**2
    acc = np.empty(N + 1)
    acc[0] = Mo[0] / J
    acc[1] = -(Mo[1] - Mo[0]) / h / (m + rho[0] * h / 2)
    for i in range(1, N):
        acc[i + 1] = -(Mo[i - 1] - 2 * Mo[i] + Mo[i + 1]) / h / (rho[i] * h)
    shear = (Mo[N] - Mo[N - 1]) / h
    return acc, Mo[N], shear, rho[N] * h / 2


def test_matrices_follow_the_documented_equations():
    N = 12
    model = FiniteDifferenceBeam(EXPERIMENT, N)
    rng = np.random.default_rng(1)
    q, f, f_tt = rng.normal(size=model.n), 0.3, 2.0
    acc, moment, shear, half_cell = documented_accelerations(EXPERIMENT, N, q, f)
    matrix_acc = (model.b0 * f - model.K @ q) / model.M.diagonal()
    np.testing.assert_allclose(matrix_acc, acc, rtol=1e-10, atol=1e-10 * np.abs(acc).max())
    assert np.allclose(model.b2, 0.0)
    np.testing.assert_allclose(model.outputs["clamp_moment"](q, f), moment, rtol=1e-12)
    np.testing.assert_allclose(model.outputs["clamp_shear"](q, f, f_tt), shear - half_cell * f_tt, rtol=1e-12)
    assert model.outputs["tip"](q) == q[1] and model.outputs["tip_slope"](q) == q[0]


def test_structure_diagonal_mass_pentadiagonal_stiffness_rigid_translation():
    model = FiniteDifferenceBeam(EXPERIMENT, 20)
    M, K = model.M.toarray(), model.K.toarray()
    assert np.count_nonzero(M - np.diag(np.diag(M))) == 0
    assert np.allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max())
    rows, cols = np.nonzero(K)
    assert np.abs(rows - cols).max() == 2
    np.testing.assert_allclose(K @ model.r, model.b0, atol=1e-9 * np.abs(K).max())
    assert np.count_nonzero(model.b0) == 2  # only the two nodes next to the clamp see f


def test_zero_tip_inertia_condenses_the_slope():
    beam = Beam(L=1, m="0.1", J=0, rho=1, EI=1)
    model = FiniteDifferenceBeam(beam, 10)
    assert model.n == 10
    q = np.random.default_rng(2).normal(size=model.n)
    np.testing.assert_allclose(model.outputs["tip_slope"](q), (q[1] - q[0]) / model.h, rtol=1e-12)


def relative_errors(result, reference):
    return np.array([np.abs(getattr(result, k) - getattr(reference, k)).max() / np.abs(getattr(reference, k)).max()
                     for k in ("tip", "tip_slope", "clamp_shear", "clamp_moment")])


def test_second_order_convergence_to_the_finite_element_reference():
    cart = smoothstep_cart(0.4, 0.0, 1.0)
    reference = simulate(HermiteBeam(EXPERIMENT, 60), cart, 1.5, 2e-3, nodes=True)
    errors, node_errors = [], []
    for N in (15, 30, 60):
        result = simulate(FiniteDifferenceBeam(EXPERIMENT, N), cart, 1.5, 2e-3, nodes=True)
        errors.append(relative_errors(result, reference))
        node_errors.append(np.abs(result.w[:, :: N // 15] - reference.w[:, ::4]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    node_orders = np.log2(np.array(node_errors[:-1]) / np.array(node_errors[1:]))
    assert np.all((orders > 1.9) & (orders < 2.1)), orders
    assert np.all((node_orders > 1.9) & (node_orders < 2.1)), node_orders
    assert errors[-1].max() < 1e-3


def test_frequencies_converge_at_second_order():
    reference = natural_frequencies(HermiteBeam(EXPERIMENT, 40), 3)
    errors = [np.abs(natural_frequencies(FiniteDifferenceBeam(EXPERIMENT, N), 3) / reference - 1)
              for N in (25, 50, 100)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.95) & (orders < 2.05)), orders

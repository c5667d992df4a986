r"""Second-order finite-difference model of the beam (the paper's validation model).

Mesh: N intervals, h = L/N, nodes x_i = i h (i = 0..N); rho_i = rho(x_i),
EI_i = EI(x_i). Unknowns are the node displacements w_0..w_{N-1} and the tip
slope theta; the clamp gives w_N = f(t) and the ghost node w_{N+1} = w_{N-1}
(central difference of w_x(L) = 0); the tip ghost node is
w_{-1} = w_1 - 2 h theta (central difference of w_x(0) = theta).

Nodal bending moments (M_i ~ EI(x_i) w_xx(x_i)):

    M_0 = 2 EI_0 (w_1 - w_0 - h theta) / h^2
    M_i = EI_i (w_{i-1} - 2 w_i + w_{i+1}) / h^2          i = 1..N-1  (w_N = f)
    M_N = 2 EI_N (w_{N-1} - f) / h^2

Equations of motion:

    J theta''                 =  M_0                                  (tip inertia)
    (m + rho_0 h/2) w_0''     = -(M_1 - M_0) / h                      (tip mass)
    rho_i h w_i''             = -(M_{i-1} - 2 M_i + M_{i+1}) / h      i = 1..N-1

The node-0 equation carries the half cell [0, h/2] of beam mass; that makes it
consistent to O(h^2) with m w_tt(0) + (EI w_xx)_x(0) = 0. The scheme is the
Euler-Lagrange system of the trapezoidal energies

    T = 1/2 J theta'^2 + 1/2 (m + rho_0 h/2) w_0'^2 + 1/2 sum_{i=1}^{N-1} rho_i h w_i'^2
    U = 1/2 h sum_{i=0}^{N} c_i M_i^2 / EI_i,     c_0 = c_N = 1/2, c_i = 1 otherwise,

so M = diag(J, m + rho_0 h/2, rho_1 h, ..., rho_{N-1} h) is diagonal. The
strains of the base class are the curvatures kappa_i = M_i / EI_i = (G q + g f)_i
with weights h c_i EI_i; K = G^T W G is symmetric pentadiagonal, and the cart
enters through f only:

    M q'' + K q = b0 f,    b2 = 0,    q = (theta, w_0, ..., w_{N-1}).

Only the rows i = N-2, N-1 of b0 are non-zero. With J = 0 the tip equation is
the constraint M_0 = 0, theta = (w_1 - w_0)/h is eliminated (static
condensation) and q = (w_0, ..., w_{N-1}).

Outputs (all O(h^2)):

    tip = w_0,  tip_slope = theta,  clamp_moment = M_N,
    clamp_shear = (M_N - M_{N-1}) / h - rho_N h/2 f''.

The shear is the discrete total momentum balance: the half cell [L - h/2, L]
moves with the cart, hence the f'' term.

Segmented beams. The mesh stays equal (the scheme is second order only there) and is refined until
every breakpoint is a node (model.mesh_intervals). At a node on a segment boundary the node mass is
the cell's, h (rho_left + rho_right) / 2, and EI_i is the harmonic mean of the two sides (the
moment is continuous, the curvature jumps: ``node_EI``). An attached mass m_a at node i adds to that
node's mass; an attached rotary inertia J_a gets its own slope coordinate theta_a with one-sided
curvatures on the two half cells, as at the tip (``_split_rows``; M stays diagonal; the plant FMU and the
Modelica export carry the same coordinate). The frequencies converge at second order
(tests/test_axis_plants.py measures it; a central-difference slope for J_a was first order).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse

from flatbeam.common.errors import InputError

from .model import BeamModel, LinearOutput


class FiniteDifferenceBeam(BeamModel):
    """The finite-difference model of the beam: the paper's validation model, and the plant FMU's.

    Node displacements and the tip slope on equal intervals, second-order accurate, with a diagonal
    mass matrix and the stiffness in factored form (curvatures), which keeps the low frequencies and
    the strain energy accurate (the module docstring gives the scheme). It satisfies the
    ``flatbeam.plant.model.BeamModel`` contract: ``M``, ``K``, the input vectors, the outputs
    (tip, tip slope, clamp moment and shear, energy) and ``modes``.

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam; ρ and EI are sampled at the nodes.
    n_intervals : int
        Number of equal intervals, at least 4 (the command line allows up to 2000); the default 150 is
        the paper's h = 1/300 for L = 0.5.
    """

    def __init__(self, beam, n_intervals: int = 150):
        super().__init__(beam, n_intervals)
        N, h = self.n_intervals, self.h
        rho, EI = self.node_rho, self.node_EI

        # curvature kappa = D q + d f on the full coordinates (theta, w_0..w_{N-1}, theta_a...); column of w_i
        # is i + 1, an attached rotary inertia's slope theta_a is a coordinate after them (_split_rows)
        rotary = [(node, J_a) for node, _, J_a in self.attachments if J_a > 0]
        F = N + 1 + len(rotary)
        D = scipy.sparse.lil_matrix((F, F))  # one curvature row per coordinate
        d = np.zeros(F)
        D[0, 0], D[0, 1], D[0, 2] = -2.0 / h, -2.0 / h**2, 2.0 / h**2
        for i in range(1, N):
            D[i, i], D[i, i + 1] = 1.0 / h**2, -2.0 / h**2
            if i + 1 < N:
                D[i, i + 2] = 1.0 / h**2
            else:
                d[i] = 1.0 / h**2
        D[N, N], d[N] = 2.0 / h**2, -2.0 / h**2
        row_EI = np.r_[EI, np.zeros(len(rotary))]  # the EI of each curvature row
        shares = np.r_[0.5, np.ones(N - 1), 0.5, np.full(len(rotary), 0.5)]  # its part of h
        self._split_rows(D, d, row_EI, shares, rotary)
        D = D.tocsr()
        weights = h * shares * row_EI

        point = self.point_masses()
        masses = np.r_[self.J, self.m + rho[0] * h / 2 + point[0], rho[1:N] * h + point[1:N], [J for _, J in rotary]]
        moment = row_EI[:, None] * D.toarray()  # rows: M_i = EI_i kappa_i as functions of q
        moment_f = row_EI * d
        shear = LinearOutput((moment[N] - moment[N - 1]) / h, (moment_f[N] - moment_f[N - 1]) / h,
                             -rho[N] * h / 2)
        outputs = {
            "tip": LinearOutput(np.eye(F)[1]),
            "tip_slope": LinearOutput(np.eye(F)[0]),
            "clamp_shear": shear,
            "clamp_moment": LinearOutput(moment[N], moment_f[N]),
        }

        # theta is condensed when J = 0 (kappa_0 = 0); T maps the kept coordinates to the full ones
        if self.J > 0:
            T = scipy.sparse.identity(F, format="csr")
        else:
            T = scipy.sparse.vstack([-D[0, 1:] / D[0, 0], scipy.sparse.identity(F - 1)]).tocsr()
        self._offset = 1 if self.J > 0 else 0
        self._rotary_nodes = [node for node, _ in rotary]
        self.M = (T.T @ scipy.sparse.diags(masses) @ T).tocsr()
        self.G = (D @ T).tocsr()
        self.g = d
        self.strain_weights = weights
        self.b2 = np.zeros(self.n)
        self.r = np.r_[np.zeros(self._offset), np.ones(N), np.zeros(len(rotary))]
        self.outputs = {name: LinearOutput(T.T @ out.c, out.d0, out.d2) for name, out in outputs.items()}

    def _split_rows(self, D, d, row_EI, shares, rotary) -> None:
        """An attached rotary inertia J_a at node i gets its own slope theta_a (mass J_a, M stays diagonal),
        and the node's curvature splits into the one-sided ones of the half cells, as at the tip:

            kappa_- = 2 (w_{i-1} - w_i + h theta_a) / h^2,   kappa_+ = 2 (w_{i+1} - w_i - h theta_a) / h^2,

        weighted h/2 EI_left and h/2 EI_right; the moment jump EI (kappa_+ - kappa_-) then balances J_a theta_a''."""
        N, h = self.n_intervals, self.h
        left, right = self.node_sides("EI")
        for k, (i, _) in enumerate(rotary):
            col, row = N + 1 + k, N + 1 + k
            D[i, :] = 0
            d[i] = 0.0
            D[i, i], D[i, i + 1], D[i, col] = 2.0 / h**2, -2.0 / h**2, 2.0 / h
            D[row, i + 1], D[row, col] = -2.0 / h**2, -2.0 / h
            if i + 1 < N:
                D[row, i + 2] = 2.0 / h**2
            else:
                d[row] = 2.0 / h**2
            row_EI[i], row_EI[row], shares[i] = left[i], right[i], 0.5

    @cached_property
    def node_rho(self) -> np.ndarray:
        """Mass per length of each node's cell [x_i - h/2, x_i + h/2] (half cells at the ends): the node
        masses are node_rho * h plus the attached point masses (the plant FMU's rho and attachment_m)."""
        left, right = self.node_sides("rho")
        rho = 0.5 * (left + right)
        rho[0], rho[-1] = right[0], left[-1]
        return rho

    @cached_property
    def node_EI(self) -> np.ndarray:
        """EI at the nodes; at a segment boundary the harmonic mean of the two sides: the moment
        M = EI w_xx is continuous there, the second difference sees the mean curvature
        M (1/EI_left + 1/EI_right) / 2, and so the cell's strain energy is h M^2 / (2 EI_harmonic)."""
        left, right = self.node_sides("EI")
        harmonic = 2.0 * left * right / (left + right)
        return np.where(left == right, right, harmonic)

    def point_masses(self) -> np.ndarray:
        """The attached point masses per node (N + 1 values)."""
        masses = np.zeros(self.n_intervals + 1)
        for node, m_a, _ in self.attachments:
            masses[node] += m_a
        return masses

    def nodal_parameters(self, consumer: str, slopes: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(rho, EI) at the nodes with the point masses in rho (node_rho + point mass / h): the whole beam
        as nodal values, the form the Modelica export carries. An attached rotary inertia needs its own
        slope coordinate: a ``consumer`` with them (``slopes``: the Modelica export, the plant FMU) takes it
        off a segment boundary (``rotary_attachments_off_steps``), one without refuses it."""
        if slopes:
            self.rotary_attachments_off_steps(consumer)
        for k, (node, _, J_a) in enumerate(self.attachments, start=1):
            if J_a > 0 and not slopes:
                raise InputError(f"beam.mass[{k}].J = {J_a!r}: {consumer} carries point masses as nodal masses "
                                 "but has no slope coordinate for an attached rotary inertia; allowed: J = 0 "
                                 "(the Python plants FiniteDifferenceBeam and HermiteBeam take J > 0)")
        return self.node_rho + self.point_masses() / self.h, self.node_EI

    @property
    def rotary_attachments(self) -> list[tuple[int, float]]:
        """(node, J) of the attachments with a rotary inertia, the ones with a slope coordinate (in order)."""
        return [(node, J_a) for node, _, J_a in self.attachments if J_a > 0]

    def rotary_attachments_off_steps(self, consumer: str) -> None:
        """Refuse an attached rotary inertia on a segment boundary: ``consumer`` (the plant FMU) carries one EI
        per node, the one-sided curvatures of such a node need the two sides' EI (``_split_rows``)."""
        left, right = self.node_sides("EI")
        for k, (node, _, J_a) in enumerate(self.attachments, start=1):
            if J_a > 0 and left[node] != right[node]:
                raise InputError(f"beam.mass[{k}].J = {J_a!r} at x = {self.x[node]:.6g} m, a segment boundary: "
                                 f"{consumer} carries one EI per node and a rotary inertia there needs both "
                                 "sides'; allowed: J = 0 there, or the attachment off the boundary (e.g. one "
                                 "mesh node away)")

    def node_output(self, i: int) -> LinearOutput:
        i = self.check_node(i)
        if i == self.n_intervals:
            return LinearOutput(np.zeros(self.n), 1.0)
        return LinearOutput(np.eye(self.n)[i + self._offset])

    def coordinates(self, w, w_x) -> np.ndarray:
        w = np.asarray(w, dtype=float)
        w_x = np.asarray(w_x, dtype=float)
        head = [float(w_x[0])] if self._offset else []
        return np.r_[head, w[: self.n_intervals], w_x[self._rotary_nodes]]

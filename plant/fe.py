r"""Hermite-cubic finite-element model of the beam (the high-accuracy reference).

Mesh: N elements [x_e, x_e + h], h = L/N, node dofs (w_i, w_x(x_i)). On an
element, with xi = (x - x_e)/h,

    w = N1 w_e + N2 theta_e + N3 w_{e+1} + N4 theta_{e+1},
    N1 = 1 - 3 xi^2 + 2 xi^3,   N2 = h (xi - 2 xi^2 + xi^3),
    N3 = 3 xi^2 - 2 xi^3,       N4 = h (xi^3 - xi^2).

Element matrices by 6-point Gauss-Legendre quadrature of rho and EI (exact for
polynomial rho of degree <= 5 and EI of degree <= 9):

    M_e = int rho N N^T dx,    K_e = int EI N'' N''^T dx,

the latter in the factored form of the base class: the strains are w_xx at the
Gauss points, weighted by EI times the Gauss weight.

The tip mass and inertia are added to the (w_0, w_0) and (theta_0, theta_0)
entries, an attached mass and inertia at x_a = i h to (w_i, w_i) and (theta_i, theta_i).
A segmented beam has a node on every breakpoint (segment boundaries, attachments: the mesh is
refined to a multiple of their common step, model.mesh_intervals), so each element lies in one
segment and its Gauss points sample that segment's smooth profile; the interface conditions
(w, w_x, EI w_xx, (EI w_xx)_x continuous, the jumps of the point masses) are natural ones of the
weak form. The clamp fixes w_N = f, theta_N = 0; with the assembled matrices
partitioned into free (q) and clamp (c = (w_N, theta_N)) rows,

    M q'' + K q = b0 f + b2 f'',   M = M_qq, K = K_qq,
    b0 = -K_qc e_w,  b2 = -M_qc e_w,  e_w = (1, 0),
    q = (w_0, theta_0, w_1, theta_1, ..., w_{N-1}, theta_{N-1}).

Errors are O(h^4) in displacements and frequencies. The clamp shear and
moment are the clamp reactions R = M_cq q'' + M_cc e_w f'' + K_cq q + K_cc e_w f
(with q'' from the equation of motion): R = (-clamp_shear, clamp_moment),
as virtual work gives R_w = -(EI w_xx)_x(L) and R_theta = EI w_xx(L).
These reactions are far more accurate than EI w'' of the last element (static load,
10 elements: 1e-13 against 3e-4 for the moment, 1e-11 against 1e-2 for the shear).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse

from .model import BeamModel, LinearOutput

_GAUSS_XI, _GAUSS_W = np.polynomial.legendre.leggauss(6)
_GAUSS_XI, _GAUSS_W = 0.5 * (_GAUSS_XI + 1.0), 0.5 * _GAUSS_W


def _shape(xi: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Hermite shape functions and their second x-derivatives at xi, shape (4, len(xi))."""
    values = np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                       3 * xi**2 - 2 * xi**3, h * (xi**3 - xi**2)])
    second = np.array([(12 * xi - 6) / h**2, (6 * xi - 4) / h, (6 - 12 * xi) / h**2, (6 * xi - 2) / h])
    return values, second


class HermiteBeam(BeamModel):
    """The Hermite finite-element model of the beam, one cubic element per interval.

    ρ and EI enter through Gauss quadrature on each element. Its frequencies converge like h^4 against
    the finite differences' h^2, so a flat plan's residual on it is orders of magnitude below the FD
    model's at the same size: the reference plant of the comparisons and sweeps. It satisfies
    the same ``flatbeam.plant.model.BeamModel`` contract as :class:`flatbeam.FiniteDifferenceBeam`.

    Parameters
    ----------
    beam : flatbeam.Beam
        The beam.
    n_intervals : int
        Number of equal elements, at least 4 (the command line allows up to 2000).
    """

    def __init__(self, beam, n_intervals: int = 150):
        super().__init__(beam, n_intervals)
        N, h = self.n_intervals, self.h
        xg = (self.x[:-1, None] + h * _GAUSS_XI[None, :]).ravel()
        rho = self.sample("rho", xg).reshape(N, -1) * (h * _GAUSS_W)
        values, second = _shape(_GAUSS_XI, h)
        Me = np.einsum("eg,ig,jg->eij", rho, values, values)

        dofs = 2 * np.arange(N)[:, None] + np.arange(4)[None, :]
        size = 2 * (N + 1)
        M_full = scipy.sparse.coo_matrix(
            (Me.ravel(), (np.repeat(dofs, 4, axis=1).ravel(), np.tile(dofs, (1, 4)).ravel())),
            shape=(size, size)).tocsr()
        point = np.r_[self.m, self.J, np.zeros(size - 2)]
        for node, m_a, J_a in self.attachments:  # a point mass and inertia on its node's (w, w_x)
            point[2 * node] += m_a
            point[2 * node + 1] += J_a
        M_full = M_full + scipy.sparse.diags(point)
        # strains: w_xx at every Gauss point, row e * n_gauss + g
        n_gauss = len(_GAUSS_XI)
        G_full = scipy.sparse.coo_matrix(
            (np.broadcast_to(second.T[None], (N, n_gauss, 4)).ravel(),
             (np.repeat(np.arange(N * n_gauss), 4), np.repeat(dofs, n_gauss, axis=0).ravel())),
            shape=(N * n_gauss, size)).tocsr()

        free, clamp = slice(0, 2 * N), slice(2 * N, size)
        self.M = M_full[free, free].tocsr()
        self.G = G_full[:, free].tocsr()
        self.g = G_full[:, 2 * N].toarray()[:, 0]
        self.strain_weights = self.sample("EI", xg) * np.tile(h * _GAUSS_W, N)
        self.b2 = -M_full[free, clamp].toarray()[:, 0]
        self.r = np.tile([1.0, 0.0], N)
        K_full = (G_full.T @ scipy.sparse.diags(self.strain_weights) @ G_full).tocsr()

        # reactions: eliminate q'' with the (banded, small) mass matrix
        M_cq = M_full[clamp, free].toarray()
        K_cq = K_full[clamp, free].toarray()
        lu = scipy.linalg.lu_factor(self.M.toarray())
        MinvT_Mqc = scipy.linalg.lu_solve(lu, M_cq.T)  # M^{-1} M_qc (M symmetric)
        R_q = K_cq - MinvT_Mqc.T @ self.K.toarray()
        R_f = K_full[clamp, clamp].toarray()[:, 0] + MinvT_Mqc.T @ self.b0
        R_fdd = M_full[clamp, clamp].toarray()[:, 0] + MinvT_Mqc.T @ self.b2
        unit = np.eye(self.n)
        self.outputs = {
            "tip": LinearOutput(unit[0]),
            "tip_slope": LinearOutput(unit[1]),
            "clamp_shear": LinearOutput(-R_q[0], -R_f[0], -R_fdd[0]),
            "clamp_moment": LinearOutput(R_q[1], R_f[1], R_fdd[1]),
        }

    def node_output(self, i: int) -> LinearOutput:
        i = self.check_node(i)
        if i == self.n_intervals:
            return LinearOutput(np.zeros(self.n), 1.0)
        return LinearOutput(np.eye(self.n)[2 * i])

    def coordinates(self, w, w_x) -> np.ndarray:
        N = self.n_intervals
        return np.column_stack([np.asarray(w, dtype=float)[:N], np.asarray(w_x, dtype=float)[:N]]).ravel()

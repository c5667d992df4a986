"""plant/fmu/band_svd.c, the plant FMU's O(n^2) SVD of its stiffness factor B = W^1/2 G M^-1/2, against
mpmath's SVD at 40 digits of the same double matrix (coarse meshes, every singular value) and against
LAPACK (scipy) on the default and the finest mesh of the benchmarks."""
from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest
import scipy.linalg

from flatbeam.plant import FiniteDifferenceBeam
from flatbeam.symbolic.beam import Beam

SOURCE = Path(__file__).resolve().parent.parent / "plant" / "fmu" / "band_svd.c"

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler (cc)")


@pytest.fixture(scope="module")
def band_svd(tmp_path_factory):
    lib = tmp_path_factory.mktemp("band_svd") / "band_svd.so"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", str(SOURCE),
                    "-o", str(lib), "-lm"], check=True)
    f = ctypes.CDLL(str(lib)).band_svd
    f.restype = ctypes.c_int
    double_p = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [ctypes.c_int, double_p, double_p, double_p]

    def run(B):
        n = B.shape[0]
        b = np.zeros((n, 3))
        for c in range(3):
            b[: n - c, c] = np.diag(B, c)
        sigma, v = np.zeros(n), np.zeros((n, n))
        status = f(n, b.ctypes.data_as(double_p), sigma.ctypes.data_as(double_p), v.ctypes.data_as(double_p))
        return status, sigma, v

    return run


def stiffness_factor(n_intervals: int, **beam) -> np.ndarray:
    """B as plant.c forms it (rotary tip: all coordinates)."""
    model = FiniteDifferenceBeam(Beam(**beam) if beam else Beam.experiment(), n_intervals)
    mass = model.M.diagonal()
    B = np.sqrt(model.strain_weights)[:, None] * model.G.toarray() / np.sqrt(mass)[None, :]
    assert B.shape[0] == B.shape[1] and not np.tril(B, -1).any() and not np.triu(B, 3).any()
    return B


def mp_singular_values(B: np.ndarray) -> np.ndarray:
    with mpmath.workdps(40):
        s = mpmath.svd_r(mpmath.matrix(B.tolist()), compute_uv=False)
        return np.sort(np.array([float(v) for v in s]))


@pytest.mark.parametrize("n_intervals", [10, 25, 60])
def test_singular_values_match_40_digit_mpmath(band_svd, n_intervals):
    B = stiffness_factor(n_intervals)
    status, sigma, v = band_svd(B)
    assert status == 0
    ref = mp_singular_values(B)
    # every singular value, the lowest included, to a few ulps of itself
    assert np.max(np.abs(sigma - ref) / ref) < 2e-13
    assert np.max(np.abs(v @ v.T - np.eye(len(ref)))) < 1e-12
    # v are right singular vectors: |B v_k| = sigma_k and B^T B v_k = sigma_k^2 v_k
    residual = (B.T @ (B @ v.T)) - v.T * sigma**2
    assert np.max(np.abs(residual)) < 1e-13 * sigma[-1] ** 2


@pytest.mark.parametrize("n_intervals", [150, 600])
def test_default_and_fine_meshes_match_lapack(band_svd, n_intervals):
    B = stiffness_factor(n_intervals)
    status, sigma, v = band_svd(B)
    assert status == 0
    ref = scipy.linalg.svdvals(B)[::-1]
    # LAPACK's own errors are eps sigma_max absolute (plant/model.py), so compare in those units
    assert np.max(np.abs(sigma - ref)) < 20 * np.finfo(float).eps * ref[-1]
    assert np.all(np.diff(sigma) > 0)
    assert np.max(np.abs(v @ v.T - np.eye(len(ref)))) < 1e-11


def test_the_pencil_eigenvalues_of_scipy_eigh(band_svd):
    """omega^2 are the eigenvalues of K phi = omega^2 M phi (scipy.linalg.eigh of the pencil); eigh's
    errors are eps |K| absolute, which the comparison allows (relative 1e-12 of the largest)."""
    model = FiniteDifferenceBeam(Beam.experiment(), 150)
    status, sigma, _ = band_svd(stiffness_factor(150))
    assert status == 0
    lam = scipy.linalg.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True)
    assert np.max(np.abs(sigma**2 - lam)) < 1e-12 * lam[-1]


def test_a_repeated_singular_value_fails_the_check(band_svd):
    """Inverse iteration cannot separate equal singular values: band_svd says so (plant.c then
    falls back to the Jacobi SVD) instead of returning a non-orthogonal basis."""
    B = np.eye(8)
    status, _, _ = band_svd(B)
    assert status == -3

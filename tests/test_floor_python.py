"""The Python side of issue 15: gmpy2 rationals give the same exact closed forms as Fraction,
plant.simulate no longer needs scipy.signal, and the CLI runs OpenBLAS on one thread."""
from __future__ import annotations

import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import pytest

import flatbeam.symbolic.closed_form as cf
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import generating_functions

REPO = Path(__file__).resolve().parent.parent


def boundary_values(rational, N):
    saved = cf.Rational
    cf.Rational = rational
    try:
        cf._antiderivative_of_type.cache_clear()
        gf = generating_functions(Beam.experiment(), N=N, digits=30)
        forms = cf.closed_forms(Beam.experiment(), N)
    finally:
        cf.Rational = saved
    return gf, forms


def test_gmpy2_rationals_are_bit_identical_to_fractions():
    gmpy2 = pytest.importorskip("gmpy2", reason="gmpy2 (the `fast` extra) is not installed")
    assert cf.Rational is gmpy2.mpq
    fast, forms_fast = boundary_values(gmpy2.mpq, 12)
    slow, forms_slow = boundary_values(Fraction, 12)
    for a, b in zip((fast.g_L, fast.dg_L, fast.h_L, fast.dh_L), (slow.g_L, slow.dg_L, slow.h_L, slow.dh_L)):
        assert list(a) == list(b)  # mpmath values, compared exactly
    for fam_fast, fam_slow in ((forms_fast.g, forms_slow.g), (forms_fast.h, forms_slow.h)):
        for f, g in zip(fam_fast, fam_slow):
            assert f.terms == g.terms  # the same exact coefficients, term by term
    assert all(type(v) is Fraction for v in forms_slow.g[5].terms.values())  # the baseline ran on Fraction
    assert all(type(v) is gmpy2.mpq for v in forms_fast.g[5].terms.values())
    assert [f.tolist() for f in fast.coefficients().as_float()] == [f.tolist() for f in slow.coefficients().as_float()]


def run_python(code: str, env=None) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO,
                          env=env).stdout.strip()


def test_plant_simulate_does_not_import_scipy_signal():
    assert run_python("import sys, plant.simulate; print('scipy.signal' in sys.modules)") == "False"


def test_the_cli_sets_one_blas_thread_before_numpy_loads():
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    code = ("import sys, integration.cli as c, os; "
            "print(os.environ['OPENBLAS_NUM_THREADS'], 'numpy' in sys.modules)")
    assert run_python(code, env) == "1 True"
    env["OPENBLAS_NUM_THREADS"] = "2"  # an explicit choice is kept
    assert run_python(code, env).split()[0] == "2"

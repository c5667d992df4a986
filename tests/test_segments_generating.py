"""Generating functions of segmented beams (issue 25) against references that share no code with them.

(a) two segments of one profile are the one-segment beam (the exact closed forms of the plain beam);
(b) the roots of sum c_l lambda^l (lambda = -omega^2) are the natural frequencies by transfer matrices
    (tests/reference_tm.py: Krylov-Duncan propagators in mpmath, no flatbeam code);
(c) Problem 2 planned for a stepped, a tabulated and an attached beam comes to rest on the Hermite FE
    plant whose element boundaries are the beam's breakpoints.
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from flatbeam.common.errors import InputError
from flatbeam.fmu_planner.planner import Transfer, make_plan
from flatbeam.fmu_planner.robust import natural_frequencies
from flatbeam.integration.scenario import run_python_plant
from flatbeam.plant import HermiteBeam
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import generating_functions
from tests.reference_tm import UniformChain
from tests.reference_tm import natural_frequencies as tm_frequencies

TIP = dict(m="0.402", J="1.9e-4")
STEPPED = Beam(**TIP, segments=[dict(length="0.25", rho="0.11", EI="0.297"), dict(length="0.25", rho="0.22", EI="0.6")])
ATTACHED = Beam(**TIP, rho="0.2", EI="0.45", masses=[dict(at="0.25", m="0.1", J="2e-4")])
CHAINS = {
    "stepped": UniformChain(ends=("0.25", "0.5"), rho=("0.11", "0.22"), EI=("0.297", "0.6"), m="0.402", J="1.9e-4"),
    "attached": UniformChain(ends=("0.5",), rho=("0.2",), EI=("0.45",), m="0.402", J="1.9e-4",
                             masses=(("0.25", "0.1", "2e-4"),)),
}


def _relative(a, b) -> float:
    with mpmath.workdps(60):
        return max(float(abs(u - v) / abs(v)) for u, v in zip(a, b) if v != 0)


def test_two_segments_of_one_profile_are_the_one_segment_beam():
    one = Beam()  # the experiment: exact closed forms
    two = Beam(segments=[dict(length="0.2", rho="0.11*(1+3*x)", EI="0.297*(1+3*x)"),
                         dict(end="0.5", rho="0.11*(1+3*x)", EI="0.297*(1+3*x)")])
    g1 = generating_functions(one, N=14)
    assert g1.closed is not None  # the plain beam's one closed form per k
    for method in ("auto", "taylor"):  # exact per segment with the state carried across; Taylor stepping
        g2 = generating_functions(two, N=14, method=method)
        assert g2.segment_routes == (["exact", "exact"] if method == "auto" else ["taylor", "taylor"])
        for name in ("g_L", "dg_L", "h_L", "dh_L"):
            assert _relative(getattr(g2, name), getattr(g1, name)) <= 1e-12, (method, name)
        c1, c2 = g1.coefficients(), g2.coefficients()
        for name in ("input", "tip", "tip_slope"):
            assert _relative(getattr(c2, name), getattr(c1, name)) <= 1e-12, (method, name)


def test_an_attachment_on_a_tapered_beam_exact_per_segment_is_taylor_stepping():
    """The jumps enter both routes in their own code: closed forms per piece, Taylor series per segment."""
    beam = Beam(**TIP, masses=[dict(at="0.3", m="0.08", J="3e-4")])  # the experiment's taper
    exact, taylor = (generating_functions(beam, N=8, method=m) for m in ("auto", "taylor"))
    assert exact.segment_routes == ["exact"] and taylor.segment_routes == ["taylor"]
    assert _relative(exact.coefficients().input, taylor.coefficients().input) <= 1e-12
    plain = generating_functions(Beam(**TIP), N=8).coefficients().input
    assert _relative(exact.coefficients().input, plain) > 1e-3  # the attachment counts


def test_a_segment_without_closed_form_takes_taylor_and_the_others_stay_exact():
    """Mixed routes: closed forms on [0, 0.25], Taylor stepping of the transfer basis on [0.25, 0.5] (exp
    profile), against one Taylor run over the whole beam that carries g_k, h_k themselves."""
    from flatbeam.fmu_planner.limits import clamp_coefficients

    beam = Beam(**TIP, segments=[dict(length="0.25", rho="0.11", EI="0.297"),
                                 dict(length="0.25", rho="0.22*exp(x - 0.5)", EI="0.6")],
                masses=[dict(at="0.3", m="0.05", J="1e-5")])
    mixed, taylor = (generating_functions(beam, N=8, method=m) for m in ("auto", "taylor"))
    assert mixed.segment_routes == ["exact", "taylor"] and taylor.segment_routes == ["taylor", "taylor"]
    assert mixed.digits_guaranteed == taylor.digits_guaranteed == 30  # the Taylor pieces run in mpmath too
    assert _relative(mixed.coefficients().input, taylor.coefficients().input) <= 1e-12
    assert _relative(sum(clamp_coefficients(mixed), []), sum(clamp_coefficients(taylor), [])) <= 1e-12
    with pytest.raises(InputError, match="method = 'exact'"):
        generating_functions(beam, N=4, method="exact")


@pytest.mark.parametrize("name, beam", [("stepped", STEPPED), ("attached", ATTACHED)])
@pytest.mark.parametrize("method", ["auto", "taylor"])
def test_series_roots_are_the_transfer_matrix_frequencies(name, beam, method):
    reference = tm_frequencies(CHAINS[name], 5)
    gf = generating_functions(beam, N=20, method=method)
    assert gf.segment_routes == ["exact" if method == "auto" else "taylor"] * len(beam.segments)
    omega = natural_frequencies(beam, 5, N=20, gf=gf)
    with mpmath.workdps(40):
        errors = [float(abs(mpmath.mpf(w) / r - 1)) for w, r in zip(omega, reference)]
    assert max(errors) <= 1e-8, errors
    # the check can fail: without the step or the attachment the frequencies are others
    plain = natural_frequencies(Beam(**TIP, rho="0.11", EI="0.297") if name == "stepped" else
                                Beam(**TIP, rho="0.2", EI="0.45"), 5, N=20)
    assert np.min(np.abs(plain / omega - 1)) > 1e-3


TABLE = "x,rho,EI\n# a measured profile\n0,0.11,0.297\n0.2,0.15,0.4\n0.5,0.22,0.6\n"


@pytest.mark.parametrize("name", ["stepped", "table", "attached"])
def test_problem2_comes_to_rest_on_the_fe_plant(name, tmp_path):
    if name == "table":
        (tmp_path / "p.csv").write_text(TABLE)
        beam = Beam.from_mapping({**TIP, "table": "p.csv"}, base=tmp_path)
    else:
        beam = STEPPED if name == "stepped" else Beam(**TIP, masses=[dict(at="0.25", m="0.05", J="1e-5")])
    plan = make_plan(beam, Transfer())  # Problem 2: 0.4 -> 0 in T = 3 s, s = 1.5
    plant = HermiteBeam(beam, 40)
    assert all(np.min(np.abs(plant.x - b)) < 1e-15 for b in beam.breakpoints)  # element boundaries there
    _, m = run_python_plant(plan, plant)
    assert m.residual <= 1e-8 and abs(m.tip_at_T) <= 1e-8, m

"""Robust plans: perturbed frequencies, spectrum zeros, and the residual reduction they promise."""

import numpy as np
import pytest

from flatbeam.fmu_planner.flat_output import PlanError
from flatbeam.fmu_planner.limits import Limits
from flatbeam.fmu_planner.planner import AUTO_N_MAX, problem
from flatbeam.fmu_planner.robust import Robust, flat_output_spectrum, natural_frequencies, perturbed, robust_frequencies
from flatbeam.fmu_planner.shaped import ShapedDesigner
from flatbeam.integration.comparison import plan_residual
from flatbeam.plant import HermiteBeam
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.generating import generating_functions


@pytest.mark.slow
def test_perturbed_frequencies_agree_with_the_fe_plant():
    """Roots of the perturbed beam's C(-omega^2) (series) against the FE plant's eigenvalues."""
    beam = Beam.experiment()
    for factors in ({}, {"m": 0.9}, {"m": 1.1}, {"EI": 1.05}, {"rho": 0.95}, {"L": 1.02}, {"J": 1.5}):
        b = perturbed(beam, **factors)
        ours = natural_frequencies(b, 2)
        fe = HermiteBeam(b, 100).modes[0][:2]
        assert np.allclose(ours, fe, rtol=1e-7), factors
    # the scaling laws the factors must obey: EI x a (all of it) -> omega x sqrt(a) when m = J = 0
    bare = Beam(m=0, J=0)
    w0 = natural_frequencies(bare, 1)[0]
    assert abs(natural_frequencies(perturbed(bare, EI=1.21), 1)[0] / w0 - 1.1) < 1e-9
    assert abs(natural_frequencies(perturbed(bare, rho=1.21), 1)[0] / w0 - 1 / 1.1) < 1e-9


def test_robust_table_and_errors():
    r = Robust.from_mapping({"m": 0.1, "EI": 0.05, "points": 2})
    assert r.ranges == {"m": 0.1, "EI": 0.05} and r.points == 2
    freqs = robust_frequencies(Beam.experiment(), r)
    assert freqs.size == 4 and np.all(np.diff(freqs) > 0)
    for table, msg in (({"mass": 0.1}, "unknown key"), ({"m": 1.5}, r"robust.m = 1.5"),
                       ({"m": 0.1, "points": 4}, "robust.points = 4"), ({"points": 1}, "names no parameter")):
        with pytest.raises(PlanError, match=msg):
            Robust.from_mapping(table)
    with pytest.raises(PlanError, match="factor for m = -1"):
        perturbed(Beam.experiment(), m=-1)


@pytest.mark.slow
def test_robust_plan_residual_at_the_range_ends_vanishes_and_inside_matches_the_spectrum():
    """A plan whose flat-output spectrum vanishes at the first frequencies of the beams with the tip
    mass x0.95 and x1.05 leaves those plants at rest (the method's promise: the residual of a linear
    plant is the input spectrum at its frequencies), and elsewhere the residual ratio robust / plain
    equals the spectrum ratio |P_robust(omega)| / |P_plain(omega)|."""
    beam, _ = problem(2)
    gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    limits = Limits(velocity=0.578141, acceleration=2.51921, jerk=29.0674)
    spec = Robust({"m": 0.05}, points=2)
    freqs = robust_frequencies(beam, spec)
    T = 2.2
    designer = ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf, robust_frequencies=freqs)
    _, robust = designer.plan(T)
    _, plain = ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf).plan(T)
    # the programme with the spectrum equalities, by constraint exchange, is the full-grid one (on a
    # coarser grid, to keep the full solve short; HiGHS's tolerances, 1e-7 on rows of unit size, bound
    # z to about K 1e-7 with K = 80 weights)
    coarse = ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf, robust_frequencies=freqs, grid=800)
    z_full = coarse._lp(T, exchange=False)[0]
    assert abs(coarse._lp(T)[0] - z_full) <= 1e-5 * z_full and coarse.fallbacks == designer.fallbacks == 0
    try:
        from scipy.optimize._highspy import _core  # noqa: F401
    except ImportError:
        pass
    else:  # scipy's bundled HiGHS bindings kept one model per programme: no relaxation fell back to linprog
        assert designer.relaxations.get("kept", 0) > 0 and "linprog" not in designer.relaxations
    assert np.abs(robust.spectrum_factor(freqs)).max() < 1e-9
    nominal = HermiteBeam(beam, 50)
    assert plan_residual(robust, nominal) < 1e-8
    for f in (0.95, 1.05):  # the range ends
        model = HermiteBeam(perturbed(beam, m=f), 50)
        assert plan_residual(robust, model) < 1e-4 * plan_residual(plain, model)
    for f in (0.85, 1.15):  # outside: the ratio the spectrum predicts
        model = HermiteBeam(perturbed(beam, m=f), 50)
        omega = model.modes[0][0]
        predicted = abs(flat_output_spectrum(robust, omega)[0]) / abs(flat_output_spectrum(plain, omega)[0])
        measured = plan_residual(robust, model) / plan_residual(plain, model)
        assert 0.8 < measured / predicted < 1.25, (f, measured, predicted)


def test_robustness_command_table_map_and_figure(tmp_path, capsys):
    from flatbeam.integration.cli import main

    png = tmp_path / "r.png"
    assert main(["robustness", "--problem", "2", "--parameters", "m", "EI", "--range", "0.05", "--points", "3",
                 "--map", "m", "EI", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("x ")]
    assert len(rows) == 3
    nominal = float(rows[1][2])  # factor 1: the plan's own beam
    assert nominal < 1e-8 and float(rows[0][2]) > 1e3 * nominal and float(rows[2][3]) > 1e3 * nominal
    assert "2-D map" in out and png.read_bytes()[:4] == b"\x89PNG"
    assert main(["robustness", "--range", "2"]) == 2
    assert "--range = 2.0" in capsys.readouterr().err


@pytest.mark.slow
def test_plan_fastest_with_a_robust_table(tmp_path, capsys):
    from flatbeam.integration.cli import main

    cfg = tmp_path / "r.toml"
    cfg.write_text("[transfer]\nstart = 0.4\nend = 0.0\n[limits]\nvelocity = 0.578141\nacceleration = 2.51921\n"
                   "jerk = 29.0674\n[robust]\nm = 0.05\npoints = 2\n")
    assert main(["plan", "--config", str(cfg), "--fastest", "--dt", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "robust: flat-output spectrum zero at omega = 5.8" in out and "all limits hold" in out

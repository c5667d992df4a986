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
    # the HiGHS bindings (highspy) kept one model per programme: no relaxation fell back to linprog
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


# -- the tolerance design: a joint box, corners and an interior grid, each sample's own modes ---------


def test_tolerance_table_errors_are_one_line_name_value_rule():
    r = Robust.from_mapping({"m": 0.1, "EI": 0.05, "tolerance": 1e-3, "grid": 2})
    assert r.tolerance == 1e-3 and r.grid == 2
    assert len(r.samples(2)) == 4 and len(r.samples(3)) == 9  # corners; corners, edges and the centre
    assert {"m": 0.9, "EI": 1.05} in r.samples(2) and {"m": 1.0, "EI": 1.0} in r.samples(3)
    for table, msg in (({"m": 0.1, "tolerance": -1}, r"robust.tolerance = -1: must be a finite residual > 0"),
                       ({"m": 0.1, "tolerance": True}, r"robust.tolerance = True"),
                       ({"m": 0.1, "tolerance": 1e-3, "grid": 9}, r"robust.grid = 9: must be a whole number"),
                       ({"m": 0.1, "tolerance": 1e-3, "points": 2}, r"robust.points = 2: belongs to the zeros"),
                       ({"m": 0.1, "grid": 3}, r"robust.grid = 3: needs robust.tolerance")):
        with pytest.raises(PlanError, match=msg) as err:
            Robust.from_mapping(table)
        assert "\n" not in str(err.value)


def test_box_modes_share_generating_functions_across_EI_and_match_the_direct_ones():
    """EI x a maps omega to omega sqrt(a) with the same gain: the shared route against each beam's own
    generating functions; the design grid is the check grid's every other point."""
    from flatbeam.fmu_planner.robust import box_modes, residual_target, series_modes

    beam = Beam.experiment()
    samples = [{"m": 0.9, "EI": 1.05}, {"m": 0.9, "EI": 0.95}, {"m": 1.1, "EI": 1.0}]
    box = box_modes(beam, samples, count=3)
    for i, sample in enumerate(samples):
        omega, gain = series_modes(perturbed(beam, **sample), 3)
        assert np.allclose(box.omega[i], omega, rtol=1e-10) and np.allclose(box.gain[i], gain, rtol=1e-8)
    target = residual_target(beam, Robust({"m": 0.1, "EI": 0.05}, tolerance=1e-3))
    assert len(target.check.samples) == 25 and len(target.design.samples) == 9
    assert all(s in target.check.samples for s in target.design.samples)


@pytest.mark.slow
def test_spectrum_formula_residual_matches_the_fe_plant_for_flat_and_non_flat_motions():
    """The residual the design bounds (sum over modes of G_k |V(omega_k)|, fmu_planner.robust) against
    the Hermite FE plant's simulation (n = 50, integration.comparison), on perturbed plants: for a plain
    flat plan of the nominal beam (through P1 and C_nom) and for a cart motion that is no flat plan (a
    quintic, through its own velocity spectrum). The FE residual lies between the largest mode's share
    and the sum (to the plant's discretisation)."""
    from flatbeam.fmu_planner.planner import make_plan
    from flatbeam.fmu_planner.robust import box_modes
    from flatbeam.integration.comparison import plan_residuals, residuals

    beam, transfer = problem(2)
    samples = [{"m": 0.9, "EI": 1.05}, {"m": 1.1}, {"J": 1.5, "rho": 0.95}]
    box = box_modes(beam, samples)
    models = [HermiteBeam(perturbed(beam, **s), 50) for s in samples]
    plan = make_plan(beam, transfer)
    fe = np.array(plan_residuals(plan, models))
    spectrum = box.flat_residuals(lambda om: flat_output_spectrum(plan, om.ravel()).reshape(om.shape))
    assert np.allclose(fe, spectrum, rtol=2e-3), (fe, spectrum)

    class Quintic:  # 0.4 m -> 0 in 1.2 s, no flat plan of any beam
        duration = 1.2

        def __call__(self, t):
            s = np.clip(np.atleast_1d(t) / self.duration, 0.0, 1.0)
            f = 0.4 * (1 - (10 * s**3 - 15 * s**4 + 6 * s**5))
            v = -0.4 * 30 * s**2 * (1 - s) ** 2 / self.duration
            a = -0.4 * 60 * s * (1 - s) * (1 - 2 * s) / self.duration**2
            return f, v, a

    t = np.linspace(0.0, 1.2, 40001)

    def velocity_spectrum(om):
        v = Quintic()(t)[1]
        wts = np.full(t.size, t[1] - t[0])
        wts[[0, -1]] *= 0.5
        return (np.exp(-1j * np.outer(om.ravel(), t)) @ (wts * v)).reshape(om.shape)

    fe = np.array(residuals(models, Quintic(), 0.0, dt=2e-4))
    amp = box.gain * np.abs(velocity_spectrum(box.omega))
    assert np.all(fe <= amp.sum(axis=1) * (1 + 1e-3)) and np.all(fe >= amp.max(axis=1) * (1 - 1e-3)), (fe, amp)


@pytest.fixture(scope="module")
def tolerance_plan():
    """Problem 2 within the paper plan's peaks, residual <= 1 mm over tip mass +-10 % with EI +-5 %."""
    from flatbeam.fmu_planner.robust import residual_target

    beam, _ = problem(2)
    gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    limits = Limits(velocity=0.578141, acceleration=2.51921, jerk=29.0674)
    spec = Robust({"m": 0.1, "EI": 0.05}, tolerance=1e-3)
    target = residual_target(beam, spec)
    designer = ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf, residual=target)
    return beam, spec, designer, designer.fastest()


@pytest.mark.slow
def test_tolerance_plan_keeps_its_claim_on_the_fe_plant(tolerance_plan):
    """The claim (spectrum formula <= tolerance at every check sample) holds on the FE plant at the worst
    sample, the box's corners and the nominal beam, and between the check points (random factors)."""
    from flatbeam.integration.comparison import plan_residuals

    beam, spec, designer, res = tolerance_plan
    claim = res.residual
    assert res.report.ok and claim.worst <= spec.tolerance and len(claim.samples) == 25
    assert claim.modes[0] == 0 and 1 <= len(claim.modes) <= 3
    points = [claim.worst_sample, *spec.samples(2), {"m": 1.0, "EI": 1.0}]
    rng = np.random.default_rng(24)
    points += [{"m": float(a), "EI": float(b)} for a, b in zip(rng.uniform(0.9, 1.1, 4), rng.uniform(0.95, 1.05, 4))]
    fe = plan_residuals(res.plan, [HermiteBeam(perturbed(beam, **p), 50) for p in points])
    assert max(fe) <= spec.tolerance * (1 + 1e-3), fe
    assert fe[0] > 0.9 * spec.tolerance  # the tolerance binds: the plan is no longer than it must be
    assert fe[5] < 1e-8  # nominal: exact


@pytest.mark.slow
def test_tolerance_plan_modes_and_the_shorter_duration_fails(tolerance_plan):
    """Modes without rows are those whose potential residual stays below MODE_SHARE of the tolerance;
    1 % shorter, the programme (limits and residual rows) has no solution."""
    from flatbeam.fmu_planner.robust import MODE_SHARE

    _, spec, designer, res = tolerance_plan
    potential = designer.design_gain.max(axis=0)
    for k in range(potential.size):
        assert (k in res.residual.modes) == (potential[k] > MODE_SHARE * spec.tolerance)
    assert designer._lp(0.99 * res.T)[0] > 1.0


@pytest.mark.slow
def test_plan_and_robustness_commands_with_a_tolerance(tmp_path, capsys):
    """plan --fastest prints the claim over the box; robustness checks it on the FE plant at every sample of
    the check grid (both parameters at once) and says whether the tolerance holds."""
    from flatbeam.integration.cli import main

    cfg = tmp_path / "t.toml"
    cfg.write_text("[transfer]\nstart = 0.4\nend = 0.0\n[limits]\nvelocity = 0.578141\nacceleration = 2.51921\n"
                   "jerk = 29.0674\n[robust]\nm = 0.1\nEI = 0.05\ntolerance = 1e-3\n")
    assert main(["plan", "--config", str(cfg), "--fastest", "--dt", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "robust: residual <= 0.001 m over the box (25 samples" in out and "modes with rows: 1" in out
    assert main(["robustness", "--config", str(cfg), "--fastest", "--parameters", "m", "--points", "3"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("joint box (25 samples"))
    assert line.endswith("tolerance 0.001 m holds"), line
    cfg.write_text(cfg.read_text().replace("tolerance = 1e-3", "tolerance = 0"))
    assert main(["plan", "--config", str(cfg), "--fastest"]) == 2
    assert "robust.tolerance = 0: must be a finite residual > 0 (m)" in capsys.readouterr().err


@pytest.mark.slow
def test_residual_gains_are_the_fe_plants_modal_participation():
    """G_k = |T(-omega_k^2)| / (|C'(-omega_k^2)| omega_k^2), the residue of the series transfer function,
    against the FE plant's modes (n = 100): |c_tip phi_k| |phi_k^T load| (tip amplitude per |V|), the first
    four modes of three beams, and the frequencies."""
    from flatbeam.fmu_planner.robust import series_modes

    for factors in ({}, {"m": 1.1, "EI": 0.95}, {"J": 1.5, "rho": 0.9}):
        b = perturbed(Beam.experiment(), **factors)
        omega, gain = series_modes(b, 4)
        model = HermiteBeam(b, 100)
        w, phi = model.modes
        fe = np.abs((model.outputs["tip"].c @ phi[:, :4]) * (phi[:, :4].T @ model.relative_load))
        assert np.allclose(gain, fe, rtol=1e-7) and np.allclose(omega, w[:4], rtol=1e-7), factors


def test_a_tolerance_below_what_the_programme_resolves_is_a_one_line_error():
    """1e-9 m against centimetres at stake: refused at once, naming the floor, instead of HiGHS stalling."""
    from flatbeam.fmu_planner.robust import residual_target

    beam, _ = problem(2)
    gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    target = residual_target(beam, Robust({"m": 0.1, "EI": 0.05}, tolerance=1e-9), nominal_gf=gf)
    limits = Limits(velocity=0.578141, acceleration=2.51921, jerk=29.0674)
    with pytest.raises(PlanError, match=r"robust.tolerance = 1e-09: must be at least 1e-06 of the residual at stake"):
        ShapedDesigner(beam, 0.4, 0.0, limits, s=1.9, w=0.45, gf=gf, residual=target)


def test_long_beam_tolerance_design_protects_the_second_mode():
    """Issue 24: on the long uniform beam (L = 1.2 m, EI = 50, rho = 2, tip 1 kg) the residual under model
    error is the second mode's (55 rad/s). The tolerance design gives rows to every mode whose potential
    residual could exceed MODE_SHARE of the tolerance, here mode 2 as well, and the FE plant (n = 50) at
    EI x 0.95 (and at the box's worst sample) stays within the tolerance; the nominal beam is exact."""
    from flatbeam.fmu_planner.robust import residual_target
    from flatbeam.fmu_planner.shaped import default_width
    from flatbeam.integration.comparison import plan_residuals

    beam = Beam(L="1.2", EI="50", rho="2", m="1", J="0.01")
    limits = Limits(velocity=1.0, acceleration=4.0, jerk=40.0)
    gf = generating_functions(beam, N=AUTO_N_MAX, digits=30)
    spec = Robust({"m": 0.1, "EI": 0.05}, tolerance=2.4e-4)
    target = residual_target(beam, spec, nominal_gf=gf)
    assert 50 < target.check.omega[:, 1].min() < 55 < target.check.omega[:, 1].max() < 60  # mode 2, rad/s
    des = ShapedDesigner(beam, 0.0, 1.0, limits, s=1.9, w=1.15 * default_width(limits, 1.0), gf=gf, residual=target)
    res = des.fastest()
    assert 1 in res.residual.modes and res.report.ok
    points = [{"EI": 0.95}, res.residual.worst_sample, {}]
    fe = plan_residuals(res.plan, [HermiteBeam(perturbed(beam, **p), 50) for p in points], after=3.0)
    assert max(fe[:2]) <= spec.tolerance * (1 + 1e-3) and fe[2] <= 1e-8, fe

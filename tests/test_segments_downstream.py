"""Segmented beams downstream of the generating functions (issue 25): limits against the FE plant, the
robust planner's perturbed beams against transfer matrices, the CLI's route per segment, the report's
beam table and the beam figure."""

from __future__ import annotations

import json

import mpmath
import numpy as np
import pytest

from flatbeam.fmu_planner.limits import quantities
from flatbeam.fmu_planner.planner import Transfer, make_plan
from flatbeam.fmu_planner.robust import natural_frequencies, perturbed
from flatbeam.integration.cli import main
from flatbeam.plant import HermiteBeam, simulate
from flatbeam.symbolic.beam import Beam
from tests.reference_tm import UniformChain
from tests.reference_tm import natural_frequencies as tm_frequencies

TIP = dict(m="0.402", J="1.9e-4")
STEPPED = dict(segments=[dict(length="0.25", rho="0.11", EI="0.297"), dict(length="0.25", rho="0.22", EI="0.6")],
               masses=[dict(at="0.3", m="0.05", J="1e-5")])
CONFIG = """[beam]
m = 0.402
J = 1.9e-4
[[beam.segment]]
length = 0.25
rho = "0.11"
EI = "0.297"
[[beam.segment]]
length = 0.25
rho = "0.22*exp(x - 0.5)"
EI = "0.6"
[[beam.mass]]
at = 0.3
m = 0.05
"""


@pytest.fixture(scope="module")
def stepped_plan():
    return make_plan(Beam(**TIP, **STEPPED), Transfer())


def test_limited_quantities_agree_with_the_fe_plant(stepped_plan):
    """Clamp moment, clamp shear and tip deflection of the series against the FE plant's clamp
    reactions and tip (element boundaries at the step and the attachment; error O(h^4))."""
    plan = stepped_plan
    s = plan.signals
    r = simulate(HermiteBeam(plan.beam, 60), lambda t: (s(t).f, s(t).f_dot, s(t).f_ddot), plan.T, 1e-3)
    qs = quantities(plan, ("clamp_moment", "clamp_shear", "tip_deflection"), 2.0)
    fe = {"clamp_moment": r.clamp_moment, "clamp_shear": r.clamp_shear, "tip_deflection": r.tip - r.f}
    for name, tol in (("clamp_moment", 1e-9), ("clamp_shear", 1e-8), ("tip_deflection", 1e-9)):
        ours = qs[name].evaluate(plan, r.t)
        assert np.abs(ours - fe[name]).max() <= tol * np.abs(fe[name]).max(), name


def test_perturbed_beams_keep_segments_and_attachments():
    """The robust planner's perturbed beam (tip mass +7 %, EI -4 %): its series roots against the
    transfer matrices of the same perturbation written out by hand."""
    beam = perturbed(Beam(**TIP, **STEPPED), m=1.07, EI=0.96)
    assert len(beam.segments) == 2 and len(beam.masses) == 1
    chain = UniformChain(ends=("0.25", "0.5"), rho=("0.11", "0.22"),
                         EI=(mpmath.mpf("0.297") * mpmath.mpf("0.96"), mpmath.mpf("0.6") * mpmath.mpf("0.96")),
                         m=mpmath.mpf("0.402") * mpmath.mpf("1.07"), J="1.9e-4", masses=(("0.3", "0.05", "1e-5"),))
    reference = tm_frequencies(chain, 3)
    omega = natural_frequencies(beam, 3, N=20)
    with mpmath.workdps(40):
        assert max(float(abs(mpmath.mpf(w) / r - 1)) for w, r in zip(omega, reference)) <= 1e-8


def test_plan_and_coefficients_name_the_route_of_each_segment(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text(CONFIG)
    assert main(["plan", "--config", "c.toml"]) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if "x in [" in ln]
    # the exp profile has no closed form: that segment takes Taylor stepping, the constant one stays exact
    assert len(lines) == 2 and lines[0].rstrip().endswith("exact") and lines[1].rstrip().endswith("taylor"), out
    assert "attachment at x = 0.3 m: m = 0.05 kg" in out
    (tmp_path / "e.toml").write_text(CONFIG.replace('"0.22*exp(x - 0.5)"', '"0.22"'))
    assert main(["coefficients", "--config", "e.toml", "-N", "4", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [s["route"] for s in data["segments"]] == ["exact", "exact"]
    assert data["segments"][1] == {"start": "1/4", "end": "1/2", "rho": "11/50", "EI": "3/5", "route": "exact"}
    assert data["masses"] == [{"at": "3/10", "m": "1/20", "J": "0"}]


def test_the_report_table_and_the_beam_figure(tmp_path):
    from flatbeam.integration.plots import plot_beam
    from flatbeam.integration.report import beam_rows

    beam = Beam(**TIP, **STEPPED)
    rows = beam_rows(beam, ["exact", "taylor"])
    names = [r[0] for r in rows]
    assert "segment 2, x ∈ [0.25, 0.5]: EI(x)" in names and ("segment 2, x ∈ [0.25, 0.5]: EI(x)", "3/5 (route: taylor)",
                                                            "N m²") in rows
    assert ("attachment at x = 0.3 m", "m = 0.05 kg, J = 1e-05 kg m²", "") in rows
    assert [r[0] for r in beam_rows(Beam())][-2:] == ["mass per length ρ(x)", "bending stiffness EI(x)"]
    drawn = plot_beam(tmp_path / "beam.png", beam)
    assert drawn == {"segments": 2, "attachments": 1, "rho": (0.11, 0.22), "EI": (0.297, 0.6)}
    assert (tmp_path / "beam.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_robustness_of_a_stepped_beam(tmp_path, monkeypatch, capsys):
    """`robustness` perturbs the stepped beam (segments and attachment kept): at factor 1 the plan rests on
    the FE plant, 10 % off it does not."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "e.toml").write_text(CONFIG.replace('"0.22*exp(x - 0.5)"', '"0.22"'))
    assert main(["robustness", "--config", "e.toml", "--parameters", "m", "EI", "--points", "3", "-n", "20"]) == 0
    rows = {ln.split()[1]: [float(v) for v in ln.split()[2:]] for ln in capsys.readouterr().out.splitlines()
            if ln.strip().startswith("x ")}
    assert max(rows["1.000"]) < 1e-8 and min(rows["0.900"] + rows["1.100"]) > 1e-4, rows

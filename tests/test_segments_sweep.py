"""Sweeps of segmented beams (issue 25): scale factors and attachment masses as sweep parameters, each row
equal to the bare planner on the same beam and the Python FE plant on the case's plant beam."""

from __future__ import annotations

import pytest

from flatbeam.fmu_planner.planner import Transfer, make_plan
from flatbeam.integration.scenario import run_python_plant
from flatbeam.integration.sweep import StudyError, parse_study, run_study
from flatbeam.plant import HermiteBeam
from flatbeam.symbolic.beam import Beam

pytest.importorskip("distributed", reason="flatbeam[sweep] (dask[distributed]) is not installed")
pytest.importorskip("pyarrow", reason="flatbeam[sweep] (pyarrow) is not installed")

BEAM_TABLE = {"m": 0.402, "J": 1.9e-4,
              "segment": [{"length": 0.25, "rho": "0.11", "EI": "0.297"}, {"length": 0.25, "rho": "0.22", "EI": "0.6"}],
              "mass": [{"at": 0.3, "m": 0.05, "J": 1e-5}]}
PLANT = {"kind": "fe", "n": 10, "after": 0.5, "dt": 2e-3}
TRANSFER = {"T": 3.0, "s": 1.5, "start": 0.4, "end": 0.0}


def _beam(EI_scale=1.0, m1=0.05):
    return Beam(m="0.402", J="1.9e-4", segments=[dict(length="0.25", rho="0.11", EI=f"0.297*{EI_scale!r}"),
                                                 dict(length="0.25", rho="0.22", EI=f"0.6*{EI_scale!r}")],
                masses=[dict(at="0.3", m=repr(m1), J="1e-5")])


def test_scale_factors_and_attachment_masses_are_sweep_parameters(tmp_path):
    study = parse_study({"beam": BEAM_TABLE, "transfer": TRANSFER, "plant": PLANT,
                         "sweep": {"beam": {"EI_scale": [0.95, 1.0]}, "plant": {"m1": [0.05, 0.08]}}})
    rows = run_study(study, tmp_path, workers=0, progress=False, figures=False).rows
    assert [r["status"] for r in rows] == ["ok"] * 4
    by = {(r["beam.EI_scale"], r["plant.m1"]): r for r in rows}
    for (scale, m1), row in by.items():
        plan = make_plan(_beam(scale), Transfer(**TRANSFER))  # the plan's beam: the design, nominal attachment
        _, m = run_python_plant(plan, HermiteBeam(_beam(scale, m1), 10), after=0.5, dt=2e-3)
        assert row["residual"] == pytest.approx(m.residual, rel=1e-9, abs=1e-15), (scale, m1)
    # the plant with the plan's attachment rests; 60 % more attached mass leaves vibration
    assert by[(1.0, 0.05)]["residual"] < 1e-6 < by[(1.0, 0.08)]["residual"]


def test_attachment_parameters_exist_only_for_attachments():
    with pytest.raises(StudyError, match="sweep.plant.m2.*unknown key; allowed: L, m, J, EI_scale, rho_scale, m1, J1"):
        parse_study({"beam": BEAM_TABLE, "transfer": TRANSFER, "plant": PLANT, "sweep": {"plant": {"m2": [0.1]}}})


def test_a_design_scale_reaches_the_plant_once(tmp_path):
    """beam.EI_scale perturbs the plan and the plant alike: the plant is the base beam scaled once (it
    was the plan's already scaled beam scaled again, 0.95^2, which left 1.2e-2 m instead of 2.5e-7 m)."""
    study = parse_study({"transfer": TRANSFER, "plant": PLANT, "sweep": {"beam": {"EI_scale": [0.95]}}})
    row = run_study(study, tmp_path, workers=0, progress=False, figures=False).rows[0]
    beam = Beam(EI="0.95*0.297*(1+3*x)")
    _, m = run_python_plant(make_plan(beam, Transfer(**TRANSFER)), HermiteBeam(beam, 10), after=0.5, dt=2e-3)
    assert row["residual"] == pytest.approx(m.residual, rel=1e-6)

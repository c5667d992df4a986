"""`flatbeam plan`: CSV columns over [0, T], a plot, clear errors."""

import csv

import numpy as np
import pytest

from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.cli import main


def test_csv_and_plot(tmp_path, capsys):
    out, png = tmp_path / "p2.csv", tmp_path / "p2.png"
    assert main(["plan", "--problem", "2", "--dt", "0.01", "--csv", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "N = 20" in text and "max|f| = 0.4 m" in text
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "f", "f_dot", "f_ddot", "tip"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (301, 5) and data[0, 0] == 0 and data[-1, 0] == 3.0
    sig = make_plan(*problem(2)).signals(data[:, 0])
    assert np.array_equal(data[:, 1], sig.f) and np.array_equal(data[:, 4], sig.tip)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_config_and_errors(tmp_path, capsys):
    cfg = tmp_path / "t.toml"
    cfg.write_text("[transfer]\nT = 2.5\nend = 0.1\nstart = 0\n")
    out = tmp_path / "t.csv"
    assert main(["plan", "--config", str(cfg), "--csv", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 2502
    assert main(["plan", "--dt", "-1"]) == 2
    assert "--dt = -1.0" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[transfer]\ns = 2.2\n")
    assert main(["plan", "--config", str(bad), "--csv", str(tmp_path / "x.csv")]) == 2
    assert "transfer.s = 2.2" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.fmu
@pytest.mark.slow
def test_export_planner_fmu(tmp_path, capsys):
    from fmpy.validation import validate_fmu

    out = tmp_path / "p2.fmu"
    assert main(["export", "planner-fmu", str(out), "--problem", "2"]) == 0
    assert "FMI 2" in capsys.readouterr().out
    assert validate_fmu(str(out)) == []
    assert main(["export", "planner-fmu", str(tmp_path / "bad.fmu"), "--config", str(tmp_path / "no.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "bad.fmu").exists()


def test_export_modelica(tmp_path, capsys):
    out = tmp_path / "beam.mo"
    assert main(["export", "modelica", str(out), "-n", "12"]) == 0
    text = out.read_text()
    assert "package FlatBeam" in text and "parameter Integer n(min = 4) = 12" in text
    assert main(["export", "modelica", str(tmp_path / "bad.mo"), "-n", "1"]) == 2
    assert "-n = 1" in capsys.readouterr().err and not (tmp_path / "bad.mo").exists()


def test_export_modelica_carries_the_configs_plan_as_the_planned_move(tmp_path, capsys):
    import numpy as np

    from flatbeam.fmu_planner.planner import Transfer, make_plan
    from flatbeam.plant.modelica import modelica_text
    from flatbeam.plant.simulate import CartSamples
    from flatbeam.symbolic.beam import Beam

    config = tmp_path / "c.toml"
    config.write_text("[transfer]\nT = 2.0\nstart = 0.1\nend = 0.3\n")
    assert main(["export", "modelica", str(tmp_path / "b.mo"), "-n", "8", "--config", str(config)]) == 0
    assert "Examples.PlannedMove" in capsys.readouterr().out
    t = np.arange(201) * 0.01  # the plan at the CLI's 10 ms table step
    s = make_plan(Beam(), Transfer(T=2.0, start=0.1, end=0.3)).signals(t)
    expected = modelica_text(Beam(), 8, plan=CartSamples(t, s.f, s.f_dot, s.f_ddot))
    assert (tmp_path / "b.mo").read_text() == expected and "model PlannedMove" in expected
    config.write_text("[transfer]\nstart = \"1 + 10*t**2*exp(-2*t)\"\n")  # not from rest: no planned move
    assert main(["export", "modelica", str(tmp_path / "p1.mo"), "-n", "8", "--config", str(config)]) == 0
    assert "model PlannedMove" not in (tmp_path / "p1.mo").read_text()


@pytest.mark.fmu
@pytest.mark.slow
def test_export_plant_fmu_and_system(tmp_path, capsys):
    import zipfile

    from fmpy.validation import validate_fmu

    assert main(["export", "plant-fmu", str(tmp_path / "plant.fmu"), "-n", "20"]) == 0
    assert validate_fmu(str(tmp_path / "plant.fmu")) == []
    assert main(["export", "system", str(tmp_path / "s.ssp"), "--problem", "2", "-n", "20"]) == 0
    names = zipfile.ZipFile(tmp_path / "s.ssp").namelist()
    assert "SystemStructure.ssd" in names and sum(n.endswith(".fmu") for n in names) == 2
    assert main(["export", "plant-fmu", str(tmp_path / "bad.fmu"), "-n", "2"]) == 2
    assert not (tmp_path / "bad.fmu").exists()


@pytest.mark.fmu
def test_export_modal_plant_fmu(tmp_path, capsys):
    """--model-exchange modal --me-modes M: the FMU's Model Exchange has 2 M states (eta, eta_dot per mode)."""
    from fmpy import read_model_description

    assert main(["export", "plant-fmu", str(tmp_path / "m.fmu"), "-n", "20", "--model-exchange", "modal",
                 "--me-modes", "3"]) == 0
    assert "modal plant of 3 modes" in capsys.readouterr().out
    md = read_model_description(str(tmp_path / "m.fmu"))
    states = sorted(d.variable.derivative.name for d in md.derivatives)  # the states, not der(...)
    assert len(states) == 6 and all(name.startswith("eta") for name in states), states


def test_peak_table_columns_stay_apart_for_wide_numbers():
    """A number that needs all 13 places (-1.97161e+299) once ran into its neighbour."""
    from flatbeam.fmu_planner.limits import format_peaks
    from flatbeam.fmu_planner.peaks import Peaks

    table = format_peaks({"f": Peaks(1.97161e299, 1.6925, -1.97161e299, 1.3075)})
    row = table.splitlines()[1].split()
    assert row == ["f", "1.97161e+299", "1.69250", "-1.97161e+299", "1.30750", "m"]

"""flatbeam calibrate: known parameters back from frequencies of tests/reference_tm.py for a perturbed beam."""

import tomllib

import mpmath as mp
import numpy as np
import pytest

from flatbeam.integration.calibrate import BeamParameters, dump_toml, fit, report
from flatbeam.integration.cli import main
from flatbeam.symbolic.beam import Beam
from tests.reference_tm import UniformChain, frequencies_float

STEPPED = ('[beam]\nm = 0.402\nJ = "1.9e-4"\n'
           '[[beam.segment]]\nlength = 0.25\nrho = "0.11"\nEI = "0.297"\n'
           '[[beam.segment]]\nlength = 0.25\nrho = "0.22"\nEI = "0.6"\n'
           '[transfer]\nT = 3.0\n')


def hz(chain, count):
    return [w / (2 * np.pi) for w in frequencies_float(chain, count)]


def perturbed_stepped(m_factor, EI_factor, masses=()):
    EI = tuple(mp.mpf(EI_factor) * mp.mpf(v) for v in ("0.297", "0.6"))
    return UniformChain(ends=("0.25", "0.5"), rho=("0.11", "0.22"), EI=EI, m=mp.mpf("0.402") * mp.mpf(m_factor),
                        J="1.9e-4", masses=masses)


def test_cli_recovers_tip_mass_and_EI_scale_and_writes_the_config(tmp_path, capsys):
    config = tmp_path / "axis.toml"
    config.write_text(STEPPED)
    measured = hz(perturbed_stepped("1.07", "0.96"), 4)
    argv = ["calibrate", "--config", str(config), "--frequencies", *map(repr, measured), "--fit", "m", "EI_scale"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "warning" not in out and "sensitivity" in out
    assert config.read_text() == STEPPED  # never over the input
    written = tomllib.loads((tmp_path / "axis.calibrated.toml").read_text())
    assert written["transfer"] == {"T": 3.0}  # the other tables as they were
    beam = Beam.from_mapping(written["beam"], base=tmp_path)
    assert float(beam.m) == pytest.approx(0.402 * 1.07, rel=1e-6)
    for seg, EI in zip(beam.segments, (0.297, 0.6)):
        assert float(seg.EI(np.array([float(seg.start)]))[0]) == pytest.approx(0.96 * EI, rel=1e-6)
        assert seg.EI.expr is not None  # still an exact expression: the exact route applies


def test_an_attached_mass_and_EI_scale_are_recovered():
    masses = (("0.1", mp.mpf("0.05") * mp.mpf("1.07"), "0"),)
    table = tomllib.loads(STEPPED + "[[beam.mass]]\nat = 0.1\nm = 0.05\n")["beam"]
    result = fit(BeamParameters(table, None, ["mass1.m", "EI_scale"]),
                 hz(perturbed_stepped("1", "0.96", masses), 4))
    np.testing.assert_allclose(result.values, [0.05 * 1.07, 0.96], rtol=1e-6)
    assert np.abs(result.residuals).max() < 1e-9 and result.rank == 2 and not result.undetermined


def test_more_parameters_than_frequencies_are_named():
    table = tomllib.loads(STEPPED)["beam"]
    result = fit(BeamParameters(table, None, ["m", "J", "EI_scale"]), hz(perturbed_stepped("1.07", "0.96"), 2))
    text = report(result)
    assert result.rank == 2 and len(result.free_directions) == 1
    assert "warning: 3 parameters from 2 frequencies" in text and "free combination" in text
    assert np.abs(result.residuals).max() < 1e-9  # two frequencies can still be matched exactly


def test_a_scale_pair_the_frequencies_cannot_tell_apart_is_named():
    """Without point masses omega scales with sqrt(EI / rho): EI_scale and rho_scale move together."""
    table = {"m": 0, "J": 0, "rho": "0.11*(1+3*x)", "EI": "0.297*(1+3*x)"}
    result = fit(BeamParameters(table, None, ["EI_scale", "rho_scale"]), [1.0, 7.0, 20.0])
    assert result.rank == 1 and result.undetermined == ["EI_scale", "rho_scale"]
    assert result.singular_values[1] < 1e-6 * result.singular_values[0]
    assert np.prod(result.values) == pytest.approx(1.0, rel=1e-6)  # kept (to the sensitivity's accuracy)


def test_dump_toml_round_trips_a_config():
    data = {"beam": {"m": "0.4", "L": 0.5, "segment": [{"length": 0.25, "rho": "1", "EI": "2"}],
                     "mass": [{"at": 0.1, "m": 0.05}]},
            "limits": {"flag": True, "values": [1, 2.5]}, "robust": {"m": 0.1}}
    assert tomllib.loads(dump_toml(data)) == data

"""flatbeam modes: both routes against tests/reference_tm.py, the table and the figure."""

import numpy as np
import pytest

from flatbeam.integration.cli import main
from flatbeam.integration.modes import beam_modes, table
from tests.reference_tm import frequencies_float
from tests.test_axis_plants import SPECS, chain_of, segmented

STEPPED = SPECS["stepped"]


@pytest.fixture(scope="module")
def stepped():
    return beam_modes(segmented(*STEPPED), 5, 400), np.array(frequencies_float(chain_of(*STEPPED), 5))


def test_series_roots_and_fe_plant_match_the_transfer_matrices(stepped):
    modes, reference = stepped
    np.testing.assert_allclose(modes.plant, reference, rtol=1e-8, atol=0)
    np.testing.assert_allclose(modes.series, reference, rtol=1e-8, atol=0)
    np.testing.assert_allclose(modes.relative_difference, modes.plant / modes.series - 1)


def test_with_an_attached_mass_and_inertia_both_routes_match_too():
    spec = SPECS["attached"]
    modes, reference = beam_modes(segmented(*spec), 5, 400), np.array(frequencies_float(chain_of(*spec), 5))
    np.testing.assert_allclose(modes.plant, reference, rtol=1e-8, atol=0)
    np.testing.assert_allclose(modes.series, reference, rtol=1e-8, atol=0)
    np.testing.assert_allclose(modes.relative_difference, modes.plant / modes.series - 1)


def test_mode_shapes_are_the_fe_modes_normalised(stepped):
    modes, _ = stepped
    assert modes.shapes.shape == (5, modes.n_intervals + 1)
    assert np.allclose(np.abs(modes.shapes).max(axis=1), 1.0) and np.all(modes.shapes[:, -1] == 0)
    assert np.all(modes.shapes[:, 0] >= 0)  # the sign: tip deflection up
    assert modes.shapes[0, 0] == 1.0  # mode 1 of a cantilever is largest at the tip
    assert "relative diff" in table(modes) and f"{modes.plant[0] / (2 * np.pi):.10g}" in table(modes)


def test_cli_prints_the_table_and_draws_the_shapes(tmp_path, capsys):
    config = tmp_path / "axis.toml"
    config.write_text('[beam]\nm = 0.402\nJ = "1.9e-4"\n'
                      '[[beam.segment]]\nlength = 0.25\nrho = "0.11"\nEI = "0.297"\n'
                      '[[beam.segment]]\nlength = 0.25\nrho = "0.22"\nEI = "0.6"\n'
                      '[[beam.mass]]\nat = 0.1\nm = 0.05\n')
    png = tmp_path / "modes.png"
    assert main(["modes", "--config", str(config), "--count", "3", "--plot", str(png), "-n", "100"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert [r[0] for r in rows] == ["1", "2", "3"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_series_roots_the_fe_frequencies_stand_alone(monkeypatch):
    from flatbeam.common.errors import PlanError
    from flatbeam.integration import modes as modes_module

    def refuse(*_):
        raise PlanError("found only 2 natural frequencies in the series' range of validity")

    monkeypatch.setattr(modes_module, "series_frequencies", refuse)
    result = beam_modes(segmented(*STEPPED), 3, 40)
    assert np.all(np.isnan(result.series)) and np.all(np.isfinite(result.plant))
    assert "warning: no series roots (found only 2" in table(result)

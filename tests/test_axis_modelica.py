"""The Modelica export of a stepped beam with an attached mass, simulated by the pure-Python modelica
toolchain (tests/test_modelica.py's runner), against the Python FD plant of the same beam."""

import numpy as np
import pytest

from flatbeam.plant import FiniteDifferenceBeam, simulate
from flatbeam.plant.inputs import smoothstep_cart
from flatbeam.plant.modelica import export_modelica
from tests.test_axis_plants import segmented
from tests.test_modelica import END, MOVE, POINTS, START, STOP, TOLERANCES, _simulate, modelica_python  # noqa: F401

pytestmark = [pytest.mark.slow]


def test_stepped_beam_with_a_mass_in_the_modelica_toolchain_is_the_fd_plant(modelica_python, tmp_path):  # noqa: F811
    beam = segmented("0.5", "0.402", "1.9e-4", [("0.25", "0.11", "0.297"), ("0.5", "0.22", "0.6")],
                     masses=[("0.1", "0.05", "0")])
    n = 20
    source = export_modelica(tmp_path / "FlatBeam.mo", beam, n)
    got = _simulate(modelica_python, source, "FlatBeam.Examples.RestToRest", tmp_path / "result.npz", STOP, POINTS)
    reference = simulate(FiniteDifferenceBeam(beam, n), smoothstep_cart(START, END, MOVE), STOP, 1e-3)
    for name in ("tip", "tip_slope", "clamp_moment"):
        want = getattr(reference, name)[::5]  # the reference steps 1 ms, the grid 5 ms
        error = np.abs(got[f"plant.{name}"] - want).max() / np.abs(want).max()
        assert error < TOLERANCES[name], (name, error)

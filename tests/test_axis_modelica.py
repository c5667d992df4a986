"""The Modelica export of a stepped beam with attachments, simulated by the pure-Python modelica toolchain
(tests/test_modelica.py's runner), against the Python FD plant of the same beam: point masses, and point
masses with rotary inertias (their slopes are states, as in plant/fd.py)."""

import numpy as np
import pytest

from flatbeam.plant import FiniteDifferenceBeam, simulate
from flatbeam.plant.inputs import smoothstep_cart
from flatbeam.plant.modelica import export_modelica
from tests.test_axis_plants import segmented
from tests.test_modelica import END, MOVE, POINTS, START, STOP, TOLERANCES, _simulate, modelica_python  # noqa: F401

pytestmark = [pytest.mark.slow]

STEPPED = ("0.5", "0.402", "1.9e-4", [("0.25", "0.11", "0.297"), ("0.5", "0.22", "0.6")])


@pytest.mark.parametrize("masses", [[("0.1", "0.05", "0")], [("0.1", "0.05", "1e-5"), ("0.475", "0.02", "2e-5")]],
                         ids=["point_mass", "with_rotary_inertias"])
def test_stepped_beam_with_attachments_in_the_modelica_toolchain_is_the_fd_plant(modelica_python, tmp_path,  # noqa: F811
                                                                                 masses):
    beam = segmented(*STEPPED, masses=masses)
    n = 20
    source = export_modelica(tmp_path / "FlatBeam.mo", beam, n)
    got = _simulate(modelica_python, source, "FlatBeam.Examples.RestToRest", tmp_path / "result.npz", STOP, POINTS)
    reference = simulate(FiniteDifferenceBeam(beam, n), smoothstep_cart(START, END, MOVE), STOP, 1e-3)
    for name in ("tip", "tip_slope", "clamp_moment", "clamp_shear", "energy"):
        want = getattr(reference, name)[::5]  # the reference steps 1 ms, the grid 5 ms
        error = np.abs(got[f"plant.{name}"] - want).max() / np.abs(want).max()
        assert error < TOLERANCES[name], (name, error)

"""fmpy-driven regression: both problems co-simulated from freshly built FMUs against stored
references (integration/data, regenerated only by `flatbeam regression --update`)."""

import numpy as np
import pytest

from flatbeam.integration.regression import RTOL, compare, fresh_run, read_reference, reference_path, tolerance

pytestmark = [pytest.mark.fmu, pytest.mark.slow]


@pytest.mark.parametrize("number", [1, 2])
def test_fresh_fmus_reproduce_the_stored_trajectories(number, tmp_path):
    stored = read_reference(reference_path(number))
    assert len(stored["t"]) == 501 and stored["t"][-1] == pytest.approx(5.0)
    deviations = compare(fresh_run(number, tmp_path), stored)
    assert set(deviations) >= {"t", "planner.f", "plant.tip", "plant.energy"}
    bad = {k: v for k, v in deviations.items() if v > tolerance(k)}
    assert not bad, f"out of tolerance (relative to max|value|): {bad}"


def test_compare_sees_a_change():
    stored = read_reference(reference_path(2))
    changed = {k: v.copy() for k, v in stored.items()}
    changed["plant.tip"][250] += 1e-6
    assert compare(changed, stored)["plant.tip"] > RTOL
    del changed["plant.energy"]
    assert compare(changed, stored)["plant.energy"] == np.inf

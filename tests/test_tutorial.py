"""The tutorial of the documentation site (docs/tutorial.py) runs and delivers what its page says."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.py"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("flatbeam_tutorial", TUTORIAL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main(tmp_path_factory.mktemp("tutorial"))


def test_the_coefficients_are_exact_and_their_roots_are_the_beams_frequencies(results):
    assert set(results["gf"].methods) == {"exact"}
    assert float(results["c"][0]) == 1.0  # f = p + c_1 p'' + ...: at rest the cart is at p
    np.testing.assert_allclose(results["series_omega"], results["plant_omega"], rtol=1e-6)


def test_the_plan_keeps_its_limits(results):
    report = results["report"]
    assert report.ok and [r.name for r in report.rows] == ["velocity", "acceleration", "jerk"]
    peaks = {r.name: r.peak for r in report.rows}
    assert peaks["velocity"] == pytest.approx(0.578141, rel=1e-5)  # Problem 2's peaks (planning page)
    assert peaks["jerk"] == pytest.approx(29.0674, rel=1e-5)


def test_the_planner_fmu_delivers_the_python_plan_and_the_plant_comes_to_rest(results):
    assert results["fmu_vs_python"] < 1e-12
    assert results["residual"] < 1e-5  # the FD plant's O(h^2) level at n = 150 (3.2e-6 m)


def test_the_sweep_shows_the_nominal_plan_is_exact_only_for_its_model(results):
    rows = results["rows"]
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert [r["plant.m.rel"] for r in rows] == pytest.approx([-0.05, 0.0, 0.05])
    nominal = rows[1]["residual"]
    assert nominal < 1e-6
    assert min(rows[0]["residual"], rows[2]["residual"]) > 1000 * nominal

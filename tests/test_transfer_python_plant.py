"""The paper's plans on the Python reference plants: no residual vibration beyond the plant's own error."""

import pytest

from flatbeam.fmu_planner.planner import MotionPlan, make_plan, problem
from flatbeam.integration.scenario import run_python_plant
from flatbeam.plant import FiniteDifferenceBeam, HermiteBeam


@pytest.fixture(scope="module")
def plan2():
    return make_plan(*problem(2))


def test_problem2_on_the_finite_element_plant_rests_below_1e_8(plan2):
    _, m = run_python_plant(plan2, HermiteBeam(plan2.beam, 40))
    assert m.residual < 1e-8 and abs(m.tip_at_T) < 1e-8 and m.energy_ratio < 1e-12


def test_problem2_residual_on_the_finite_difference_plant_is_second_order_in_the_mesh(plan2):
    res = [run_python_plant(plan2, FiniteDifferenceBeam(plan2.beam, n))[1].residual for n in (150, 300)]
    assert res[0] < 1e-5  # the paper's mesh: a few micrometres
    assert 3.6 < res[0] / res[1] < 4.4


def test_a_wrong_plan_leaves_vibration(plan2):
    """The check can fail: the same transfer with the paper's printed '+' sign in c_l moves the
    plant's tip by millimetres after T."""
    from flatbeam.symbolic.generating import generating_functions

    gf = generating_functions(plan2.beam, N=20, digits=30)
    co = gf.coefficients()
    co.input = [sum(gf.g_L[k] * gf.dh_L[l - k] + gf.h_L[k] * gf.dg_L[l - k] for k in range(l + 1))
                for l in range(21)]
    wrong = MotionPlan(plan2.beam, plan2.transfer, co, 20, 0.0, plan2.term_sizes)
    _, m = run_python_plant(wrong, HermiteBeam(plan2.beam, 40))
    assert m.residual > 1e-4


def test_problem1_starts_from_its_planned_state_and_rests(plan2):
    plan = make_plan(*problem(1))
    _, m = run_python_plant(plan, HermiteBeam(plan.beam, 80))
    assert m.residual < 1e-8

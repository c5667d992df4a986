"""`plan --fastest` with [limits] and a [robust] plan on a stepped beam (issue 25): the command's plan keeps the
limits on a dense grid (not the peak finder) and comes to rest on the Hermite FE plant, elements at the step."""

import numpy as np

from flatbeam.fmu_planner.limits import load_limits, quantities, values_of
from flatbeam.fmu_planner.planner import make_plan
from flatbeam.fmu_planner.robust import perturbed
from flatbeam.integration import plan_limits
from flatbeam.integration.cli import build_parser
from flatbeam.integration.config import load_config
from flatbeam.integration.scenario import run_python_plant
from flatbeam.plant import HermiteBeam

STEPPED = """\
[beam]
m = 0.402
J = 1.9e-4
[[beam.segment]]
length = 0.25
rho = "0.11"
EI = "0.297"
[[beam.segment]]
length = 0.25
rho = "0.22"
EI = "0.6"
[transfer]
T = 2.0
start = 0.4
end = 0
[limits]
velocity = 0.578141
acceleration = 2.51921
jerk = 29.0674
"""
ROBUST = "[robust]\nm = 0.05\npoints = 2\n"


def planned(tmp_path, text, *options):
    """The plan `flatbeam plan --config C --fastest ...` makes (its own parser and plan_limits), and its exit status."""
    config = tmp_path / "c.toml"
    config.write_text(text)
    args = build_parser().parse_args(["plan", "--config", str(config), "--fastest", "--dt", "0.01", *options])
    beam, transfer = load_config(config)
    _, plan = plan_limits.prepare(args, beam, transfer)
    return beam, plan, load_limits(config), plan_limits.report(args, plan)


def within_limits_on_a_dense_grid(plan, limits, samples=40001) -> bool:
    t = np.linspace(0.0, plan.T, samples)
    names = [name for name, _ in limits.items()]
    values = values_of(plan, [quantities(plan, names)[name] for name in names], t)[:, 0]
    return all(np.abs(v).max() <= limit * (1 + 1e-12) for v, (_, limit) in zip(values, limits.items()))


def test_plan_fastest_on_a_stepped_beam_keeps_the_limits_and_comes_to_rest(tmp_path, capsys):
    beam, plan, limits, status = planned(tmp_path, STEPPED, "--family", "gevrey", "--s-range", "1.85", "1.9")
    assert status == 0 and "all limits hold" in capsys.readouterr().out
    assert plan.T < 0.9 * 2.0 and within_limits_on_a_dense_grid(plan, limits)
    _, m = run_python_plant(plan, HermiteBeam(beam, 40), after=1.0)
    assert m.residual <= 1e-8 and abs(m.tip_at_T) <= 1e-8, m


def test_a_robust_plan_on_a_stepped_beam_keeps_the_limits_rests_and_tolerates_its_range(tmp_path, capsys):
    """[robust] m +-5 %: the shaped plan's spectrum is zero at the first frequency of the stepped beam with m x 0.95
    and m x 1.05, so on the FE plant of the beam with m x 1.05 it leaves far less than the config's Gevrey step."""
    beam, plan, limits, status = planned(tmp_path, STEPPED + ROBUST)
    out = capsys.readouterr().out
    assert status == 0 and "robust: flat-output spectrum zero at omega" in out and "all limits hold" in out
    assert within_limits_on_a_dense_grid(plan, limits)
    _, m = run_python_plant(plan, HermiteBeam(beam, 40), after=1.0)
    assert m.residual <= 1e-8 and abs(m.tip_at_T) <= 1e-8, m
    heavier = HermiteBeam(perturbed(beam, m=1.05), 40)
    gevrey = make_plan(beam, load_config(tmp_path / "c.toml")[1])  # the config's T = 2 s Gevrey step, no [robust]
    robust_off = run_python_plant(plan, heavier, after=1.0)[1].residual
    gevrey_off = run_python_plant(gevrey, heavier, after=1.0)[1].residual
    # measured: 3.9e-9 m against 1.5e-2 m (the first mode's zero sits at this beam's frequency)
    assert robust_off < 1e-7 and gevrey_off > 1e-3, (robust_off, gevrey_off)

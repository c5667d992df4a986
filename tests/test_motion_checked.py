"""The planner FMU says what its motion block was checked against (issue 23): the model description's text and
its flatbeam annotation (FMI 2 VendorAnnotations, FMI 3 Annotations, fmpy.validate_fmu clean), read-only
parameters and documentation/index.html carry the limits, the robustness, each design's family and the
verdict with the margin of every limit. The peaks are checked against a dense sampling of each design."""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmi_harness import initialized, slave2  # tests/ is on sys.path (conftest)
from fmpy.validation import validate_fmu

from flatbeam.fmu_planner.fmu.export import motion_ladder
from flatbeam.fmu_planner.limits import load_limits
from flatbeam.fmu_planner.planner import problem
from flatbeam.fmu_planner.robust import load_robust

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

# as tests/test_motion_fmu.py's robust export (the same ladder, remembered across runs)
CONFIG = """[limits]
position = [-0.05, 0.45]
velocity = 0.578141
acceleration = 2.51921
jerk = 29.0674
[robust]
m = 0.1
"""
LIMITED = ("velocity", "acceleration", "jerk")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """FMI 2 and 3 through `export planner-fmu --fastest` (the robust shaped plan)."""
    from flatbeam.integration.cli import main

    folder = tmp_path_factory.mktemp("checked")
    cfg = folder / "c.toml"
    cfg.write_text(CONFIG)
    fmus = {v: folder / f"p{v}.fmu" for v in (2, 3)}
    for v, fmu in fmus.items():
        assert main(["export", "planner-fmu", str(fmu), "--config", str(cfg), "--fastest", "--fmi", str(v),
                     "--platforms", "host"]) == 0
    beam, tr = problem(2)
    limits, robust = load_limits(cfg), load_robust(cfg)
    return fmus, motion_ladder(beam, tr, limits, robust), limits, cfg


def _xml(fmu, name="modelDescription.xml") -> str:
    with zipfile.ZipFile(fmu) as z:
        return z.read(name).decode()


def _annotation(fmu, fmi):
    root = ET.fromstring(_xml(fmu))
    path = "VendorAnnotations/Tool[@name='flatbeam']" if fmi == 2 else "Annotations/Annotation[@type='flatbeam']"
    found = root.find(path + "/MotionBlock")  # FMI 2 allows the tool one element: the rest is inside it
    assert found is not None, path
    return found


def test_both_fmus_validate_with_the_annotation(exported):
    fmus = exported[0]
    for fmi, fmu in fmus.items():
        assert validate_fmu(str(fmu)) == [], fmi
        assert _annotation(fmu, fmi).get("verdict") == "OK"


def _dense_peaks(des) -> dict[str, float]:
    """|f'|, |f''| and |f'''| of the design sampled on 40001 points (f''' by differences of f'')."""
    t = np.linspace(0.0, des.T, 40001)
    sig = des.plan.signals(t)
    return {"velocity": np.abs(sig.f_dot).max(), "acceleration": np.abs(sig.f_ddot).max(),
            "jerk": np.abs(np.diff(sig.f_ddot) / np.diff(t)).max()}


def test_the_annotation_lists_limits_robustness_and_each_design(exported):
    fmus, ladder, limits, _ = exported
    for fmi, fmu in fmus.items():
        tool = _annotation(fmu, fmi)
        assert {e.get("name"): float(e.get("value")) for e in tool.findall("Limit")} == {
            n: getattr(limits, n) for n in LIMITED}
        assert tool.find("Robustness").attrib == {"m": "0.1", "points": "3", "modes": "1"}
        designs = tool.findall("Design")
        assert len(designs) == len(ladder.designs) + 1  # the --fastest plan joins as the scripted move's design
        for des, e in zip(ladder.designs, designs):
            assert e.get("family") == des.family == "shaped" and e.get("verdict") == "OK"
            assert float(e.get("distance")) == des.distance and float(e.get("duration")) == des.T
            sampled = _dense_peaks(des)
            for name in LIMITED:
                peak, m = float(e.get(f"{name}Peak")), float(e.get(f"{name}Margin"))
                # the continuous (refined) peak: at least every sample, and the samples come close to it
                assert sampled[name] <= peak * (1 + 1e-9) and sampled[name] >= peak * (1 - 2e-3), (name, des)
                assert m == pytest.approx(1.0 - peak / getattr(limits, name), rel=1e-12, abs=1e-15) and m >= 0


def test_read_only_parameters_and_documentation(exported, tmp_path):
    fmus, ladder, limits, _ = exported
    inst = slave2(fmus[2], tmp_path)
    vr = inst.vr
    initialized(inst)
    k = len(ladder.designs) + 1
    assert inst.getReal([vr["robust.m"]]) == [0.1]
    assert list(inst.getInteger([vr["robust.points"], vr["robust.modes"]])) == [3, 1]
    assert list(inst.getInteger([vr[f"motion.family[{i + 1}]"] for i in range(k)])) == [1] * k
    tool = _annotation(fmus[2], 2)
    for name in LIMITED:
        got = inst.getReal([vr[f"margin.{name}[{i + 1}]"] for i in range(k)])
        assert got == [float(e.get(f"{name}Margin")) for e in tool.findall("Design")]
    inst.terminate()
    inst.freeInstance()
    md = ET.fromstring(_xml(fmus[2]))
    assert "robust to Robust(ranges={'m': 0.1}" in md.get("description") and f"{k} shaped" in md.get("description")
    html = _xml(fmus[2], "documentation/index.html")
    assert "motion block: robustness" in html and ("{&#x27;m&#x27;: 0.1}" in html or "{'m': 0.1}" in html)
    assert html.count("shaped, T = ") >= len(ladder.designs) and "(margin " in html


@pytest.mark.parametrize("fmi, interface", [(2, "ModelExchange"), (3, "CoSimulation")])
def test_the_robust_fastest_plan_in_me_and_fmi3(exported, fmi, interface):
    """The FMU delivers the plan `plan --fastest` makes with [robust] m = 0.1 (the same options through the same
    planning code) in FMI 2 ME and FMI 3 CS too: f, f', f'', tip within 1e-12 of each signal's largest value
    (FMI 2 CS: tests/test_motion_fmu.py)."""
    from argparse import Namespace

    from fmpy import simulate_fmu

    from flatbeam.integration.export_planner import plan_of

    fmus, _, _, cfg = exported
    beam, tr = problem(2)
    args = Namespace(config=str(cfg), fastest=True, family="fastest", s_range=(1.05, 1.95), write_transfer=None)
    plan = plan_of(args, beam, tr)[0]
    h = 1e-3
    res = simulate_fmu(str(fmus[fmi]), fmi_type=interface, stop_time=plan.T + 0.3, output_interval=h,
                       output=["f", "f_dot", "f_ddot", "tip"], record_events=False)
    sig = plan.signals(res["time"])
    for name in ("f", "f_dot", "f_ddot", "tip"):
        want = getattr(sig, name)
        assert np.abs(res[name] - want).max() <= 1e-12 * np.abs(want).max(), name

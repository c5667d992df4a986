"""Both FMUs under the project's FMI fuzzer (tests/fmi_fuzz.py): random call sequences per variant (FMI 2
Co-Simulation and Model Exchange, FMI 3 Co-Simulation) with a fixed seed (2,000 for the plant; 500 for the
planner, whose every initialization builds its tables: the seed's 500 reach every (state, call) row of the
table that its 2,000 reach, which the first test checks), then the bound rounds
(every bounded parameter and input at, just inside and just outside each declared bound, in every mode that
allows the set, followed by a whole run), in a subprocess so that a crash fails the test instead of the run.

No crash, no OK with a non-finite output, every refusal logged, fmi2Reset accepted in every state,
no departure from the FMI 2.0 state tables or the FMI 3.0 state machine, no corrupted serialized
state accepted (several hundred corruptions per variant: flipped bytes, truncated, extended, zero-filled),
every FMU state the FMU gave loaded again (round trips in every state), values just outside a bound refused
with the old value kept, and values inside either working or refused at the set call (issue 21).
"""
from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path

import pytest

from flatbeam.fmu_planner.fmu import export_planner_fmu
from flatbeam.fmu_planner.planner import problem
from flatbeam.plant.fmu import export_plant_fmu
from flatbeam.symbolic.beam import Beam

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

FUZZER = Path(__file__).with_name("fmi_fuzz.py")
SEED = 2026
SEQUENCES = {"planner": 500, "plant": 2000}  # per model: see the module docstring
VARIANTS = [("planner", "cs"), ("planner", "me"), ("plant", "cs"), ("plant", "me")]
VARIANTS3 = [("planner", "cs"), ("plant", "cs")]
MUST_NOT_HAPPEN = ("non-finite", "silent error", "reset refused")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    return {"planner": export_planner_fmu(folder / "planner.fmu", *problem(1), platforms="host"),
            "plant": export_plant_fmu(folder / "plant.fmu", Beam.experiment(), n_intervals=30, platforms="host")}


@pytest.fixture(scope="module")
def fmus3(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz3")
    return {"planner": export_planner_fmu(folder / "planner.fmu", *problem(1), fmi_version=3, platforms="host"),
            "plant": export_plant_fmu(folder / "plant.fmu", Beam.experiment(), n_intervals=30, fmi_version=3,
                                      platforms="host")}


@functools.lru_cache(maxsize=None)
def _fuzz(fmu: str, interface: str, sequences: int, *options: str) -> dict:
    run = subprocess.run([sys.executable, str(FUZZER), fmu, "--interface", interface, "--sequences",
                          str(sequences), "--seed", str(SEED), *options], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, f"the FMU crashed the process ({run.returncode}):\n{run.stderr[-3000:]}"
    return json.loads(run.stdout.strip().splitlines()[-1])


def _variant(fmus, fmus3, version, model, interface, *options):
    """The fuzzer's result for one variant (run once per file: the tests below read the same run)."""
    return _fuzz(str((fmus if version == 2 else fmus3)[model]), interface, SEQUENCES[model], *options)


def _uncovered(result: dict, version: int) -> list[str]:
    """(state, call) pairs of the table's states and the calls probed that no probe reached. Never probed: FMI 3
    gets in Instantiated (fmi_fuzz.CS3_ALLOWED), and fmi2SetContinuousStates in Instantiated (the fuzzer
    sets the states it just read, and fmi2GetContinuousStates is refused there; garbage states are set in
    every state, unprobed)."""
    probed = {tuple(c.split()[:2]) for c in result["covered"]}
    states = {"instantiated", "init", "terminated"} | {s for s, _ in probed}
    skipped = {("instantiated", "get")} if version == 3 else {("instantiated", "set_states")}
    return sorted(f"{s} {c}" for s in states for c in {c for _, c in probed} if (s, c) not in probed | skipped)


ALL_VARIANTS = [(2, m, i) for m, i in VARIANTS] + [(3, m, i) for m, i in VARIANTS3]


@pytest.mark.parametrize("version, model, interface", ALL_VARIANTS)
def test_random_call_sequences_never_crash_or_return_non_finite_values(fmus, fmus3, version, model, interface):
    result = _variant(fmus, fmus3, version, model, interface)
    counts, n = result["counts"], SEQUENCES[model]
    assert counts["sequences"] == n and counts["calls"] > 15 * n, counts
    assert counts["errors"] > 0.1 * counts["calls"] and counts["probes"] > 5 * n, counts  # both paths
    assert counts["corruptions"] > 0.2 * n, counts
    assert counts["round trips"] > 0.5 * n and counts["bound sets"] > 0.3 * n, counts
    assert counts["bound rounds"] >= 100, counts
    if interface == "cs":
        assert counts["steps"] > 0.5 * n, counts
    # every probed call in every state of the table (Model Exchange: Event and Continuous-Time Mode too)
    assert not _uncovered(result, version), _uncovered(result, version)
    want = {"init", "instantiated", "terminated"} | ({"event", "continuous"} if interface == "me" else {"step"})
    assert {c.split()[0] for c in result["covered"]} >= want, result["covered"]
    grave = {kind: n for kind, n in result["by_kind"].items() if kind in MUST_NOT_HAPPEN}
    assert not grave, (grave, result["violations"])


@pytest.mark.parametrize("version, model, interface", ALL_VARIANTS)
def test_no_departure_from_the_fmi_state_tables_and_no_corrupted_state_accepted(fmus, fmus3, version, model,
                                                                                interface):
    """Every kind of violation but "refused later" (the next test): 0."""
    result = _variant(fmus, fmus3, version, model, interface)
    found = {kind: n for kind, n in result["by_kind"].items() if kind != "refused later"}
    assert not found, (found, [v for v in result["violations"] if not v.startswith("refused later")])


@pytest.mark.parametrize("version, model, interface", ALL_VARIANTS)
def test_every_value_inside_the_declared_ranges_works_or_is_refused_at_once(fmus, fmus3, version, model, interface):
    """Issue 21: a value inside the declared range is either accepted and works through initialization, two
    steps (an evaluation in Model Exchange) and termination, or refused at its set call; never refused later."""
    result = _variant(fmus, fmus3, version, model, interface)
    assert not result["by_kind"].get("refused later"), [v for v in result["violations"] if "refused later" in v]


@pytest.mark.parametrize("model, version", [("planner", 2), ("plant", 2), ("planner", 3), ("plant", 3)])
def test_corrupted_states_are_refused_with_a_message_and_reset_recovers(fmus, fmus3, tmp_path, model, version):
    """100 random corruptions of a valid serialized state: each is refused with an error message;
    the instance then resets and runs exactly as a fresh one."""
    import random

    from fmi_harness import initialized, rejected, slave2, slave3

    fmu = fmus[model] if version == 2 else fmus3[model]
    s = slave2(fmu, tmp_path) if version == 2 else slave3(fmu, tmp_path)
    fmi3 = version == 3
    get_state, serialize, deserialize = ((s.getFMUState, s.serializeFMUState, s.deserializeFMUState) if fmi3 else
                                         (s.getFMUstate, s.serializeFMUstate, s.deSerializeFMUstate))
    get = s.getFloat64 if fmi3 else s.getReal
    outputs = [vr for name, vr in s.vr.items() if name in ("f", "f_dot", "tip", "w_node", "energy")]

    def run():
        initialized(s)
        for n in range(20):
            s.doStep(n * 0.01, 0.01)
        return get(outputs)

    fresh = run()
    state = get_state()
    blob = serialize(state)
    rng = random.Random(11)
    for _ in range(100):
        damaged = bytearray(blob)
        how = rng.choice(["flip", "flip", "truncate", "zero"])
        if how == "flip":
            for _ in range(rng.randint(1, 3)):
                k = rng.randrange(len(damaged))
                damaged[k] ^= 1 + rng.randrange(255)
        elif how == "truncate":
            damaged = damaged[:rng.randrange(len(damaged))]
        else:
            damaged = bytearray(len(damaged))
        assert rejected(s, deserialize, bytes(damaged))
    s.reset()
    assert run() == fresh
    restored = deserialize(blob)  # the undamaged blob is still good
    (s.setFMUState if fmi3 else s.setFMUstate)(restored)
    assert get(outputs) == fresh


@pytest.mark.parametrize("version, interface", [(2, "cs"), (2, "me"), (3, "cs")])
def test_extreme_parameter_values_never_give_ok_with_non_finite_values(fmus, fmus3, version, interface):
    result = _variant(fmus, fmus3, version, "plant", interface, "--extreme-parameters")
    assert not result["by_kind"].get("non-finite"), result["violations"][:3]

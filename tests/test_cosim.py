"""The fmpy master's own reading of modelDescription.xml (integration.cosim.read_description) against
fmpy's full reader, on both FMUs and on a third-party layout (declared types, an FMU without CS)."""

from __future__ import annotations

import zipfile

import pytest
from fmpy import read_model_description

from flatbeam.common.errors import CosimError
from flatbeam.fmu_planner.fmu import export_planner_fmu
from flatbeam.fmu_planner.planner import problem
from flatbeam.integration.cosim import read_description
from flatbeam.plant.fmu import export_plant_fmu
from flatbeam.symbolic.beam import Beam

pytestmark = [pytest.mark.fmu]


def fmpy_unit(v) -> str:
    """FMI 2: a variable's own unit, else its declared type's."""
    return v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cosim")
    return [export_planner_fmu(folder / "planner.fmu", *problem(2), platforms="host"),
            export_plant_fmu(folder / "plant.fmu", Beam.experiment(), n_intervals=20, platforms="host")]


def test_the_description_is_fmpys(fmus):
    for fmu in fmus:
        md, ours = read_model_description(str(fmu)), read_description(fmu)
        assert ours.guid == md.guid and ours.model_identifier == md.coSimulation.modelIdentifier
        assert ours.can_interpolate_inputs == bool(md.coSimulation.canInterpolateInputs)
        assert ours.max_output_derivative_order == int(md.coSimulation.maxOutputDerivativeOrder or 0)
        assert list(ours.variables) == [v.name for v in md.modelVariables]
        for v in md.modelVariables:
            o = ours.variables[v.name]
            assert (o.valueReference, o.type, o.unit) == (v.valueReference, v.type, fmpy_unit(v)), v.name
        assert any(o.unit for o in ours.variables.values())  # the comparison saw units


def test_declared_types_without_co_simulation_and_broken_files(tmp_path):
    xml = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}">
  <ModelExchange modelIdentifier="m"/>
  <UnitDefinitions><Unit name="m"/><Unit name="s"/></UnitDefinitions>
  <TypeDefinitions><SimpleType name="Length"><Real unit="m"/></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="3" causality="output"><Real declaredType="Length"/></ScalarVariable>
    <ScalarVariable name="t" valueReference="4" causality="output"><Real declaredType="Length" unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="n" valueReference="5" causality="parameter" variability="fixed">
      <Integer start="2"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>"""
    fmu = tmp_path / "m.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml)
    md, ours = read_model_description(str(fmu), validate=False), read_description(fmu)
    assert ours.model_identifier is None and ours.guid == md.guid == "{g}"
    assert {n: (v.valueReference, v.type, v.unit) for n, v in ours.variables.items()} == \
        {v.name: (v.valueReference, v.type, fmpy_unit(v)) for v in md.modelVariables} == \
        {"x": (3, "Real", "m"), "t": (4, "Real", "s"), "n": (5, "Integer", "")}
    for bad, words in ((b"not a zip", "not an FMU"), (None, "not an FMU")):
        path = tmp_path / "bad.fmu"
        if bad is None:
            with zipfile.ZipFile(path, "w") as z:
                z.writestr("other.xml", "<a/>")
        else:
            path.write_bytes(bad)
        with pytest.raises(CosimError, match=words):
            read_description(path)
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml.replace('fmiVersion="2.0"', 'fmiVersion="3.0"'))
    with pytest.raises(CosimError, match="runs FMI 2.0 FMUs"):
        read_description(fmu)


def test_a_kept_coupling_reset_between_runs_gives_the_numbers_of_fresh_instances(fmus):
    """The sweep's way (integration.cosim.Coupling, instances kept and fmi2Reset) against cosimulate on
    fresh instances: the same FMI calls, so the same numbers to the last bit, whatever ran before."""
    import numpy as np

    from flatbeam.integration.cosim import Coupling, cosimulate
    from flatbeam.integration.system import CONNECTIONS, RECORD

    planner, plant = fmus
    fresh = cosimulate(planner, plant, 3.5, 1e-3, connections=CONNECTIONS, record=RECORD)
    with Coupling(planner, plant) as coupling:
        other = coupling.run(1.0, 2e-3, connections=CONNECTIONS, record=RECORD, plant_parameters={"m": 0.3})
        again = coupling.run(3.5, 1e-3, connections=CONNECTIONS, record=RECORD)
    assert not np.array_equal(other["plant.tip"], fresh["plant.tip"][:other.t.size])  # a different run between
    assert np.array_equal(again.t, fresh.t) and again.units == fresh.units
    for name in fresh.signals:
        assert np.array_equal(again[name], fresh[name]), name
    with pytest.raises(CosimError, match="not a whole number of steps"):
        cosimulate(planner, plant, 1.0, 0.3, connections=CONNECTIONS, record=RECORD)

"""Generate modelDescription.xml (FMI 2.0 and 3.0) and buildDescription.xml from a ModelTable."""
from __future__ import annotations

import datetime
import xml.etree.ElementTree as ET
from collections.abc import Sequence

from .table import LOG_CATEGORIES, ModelTable, Variable
from .units import UNITS

_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def model_description(table: ModelTable, fmi_version: int = 2, source_files: Sequence[str] = (),
                      generation_time: datetime.datetime | None = None) -> str:
    """modelDescription.xml for ``table``: CoSimulation, plus ModelExchange if enabled.

    ``source_files`` (C files under sources/) go into the FMI 2 <SourceFiles>;
    for FMI 3 they belong in :func:`build_description`.
    """
    if fmi_version not in (2, 3):
        raise ValueError("fmi_version must be 2 or 3")
    when = generation_time or datetime.datetime.now(datetime.timezone.utc)
    root = ET.Element("fmiModelDescription", _attrs(
        fmiVersion=f"{fmi_version}.0",
        modelName=table.model_name,
        **({"guid": table.instantiation_token} if fmi_version == 2
           else {"instantiationToken": table.instantiation_token}),
        description=table.description or None,
        author=table.author or None,
        version=table.version or None,
        copyright=table.copyright or None,
        license=table.license or None,
        generationTool=f"{table.generator} (fmukit)" if table.generator else "fmukit",
        # xs:dateTime, in UTC without fractional seconds
        generationDateAndTime=when.astimezone(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        # "structured" makes x[1] and der(x) legal names
        variableNamingConvention="structured",
    ))
    if fmi_version == 2:
        root.set("numberOfEventIndicators", "0")
        _interfaces_fmi2(root, table, source_files)
    else:
        _interfaces_fmi3(root, table)

    if table.units:
        units = ET.SubElement(root, "UnitDefinitions")
        for name in table.units:
            unit = UNITS[name]
            element = ET.SubElement(units, "Unit", name=name)
            ET.SubElement(element, "BaseUnit", unit.base_attributes())
            for d in unit.display:
                ET.SubElement(element, "DisplayUnit", _attrs(name=d.name, factor=d.factor,
                                                             offset=d.offset or None))
    categories = ET.SubElement(root, "LogCategories")
    for _, name, text in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=text)
    if table.default_experiment is not None:
        e = table.default_experiment
        ET.SubElement(root, "DefaultExperiment", _attrs(
            startTime=e.start_time, stopTime=e.stop_time, tolerance=e.tolerance,
            stepSize=e.step_size))
    if fmi_version == 2 and table.annotation is not None:  # FMI 2: before ModelVariables
        _annotation(ET.SubElement(ET.SubElement(root, "VendorAnnotations"), "Tool", name=table.annotation[0]),
                    table.annotation[1])

    variables = ET.SubElement(root, "ModelVariables")
    declared = declared_variables(table, fmi_version)
    index = {v.vr: i + 1 for i, v in enumerate(declared)}  # FMI 2 refers to variables by 1-based position
    for v in declared:
        if fmi_version == 2:
            _variable_fmi2(variables, v, index)
        else:
            _variable_fmi3(variables, v)
    _model_structure(root, table, fmi_version, index)
    if fmi_version == 3 and table.annotation is not None:  # FMI 3: after ModelStructure
        _annotation(ET.SubElement(ET.SubElement(root, "Annotations"), "Annotation", type=table.annotation[0]),
                    table.annotation[1])

    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def declared_variables(table: ModelTable, fmi_version: int) -> list[Variable]:
    """The variables modelDescription.xml declares: all of them in FMI 3 (which requires exactly one
    independent variable), all but ``time`` in FMI 2, where the independent variable is implicit
    ("name = time, unit = s") when none is declared. The FMI Library (libcosim and many commercial
    importers) logs an error for a declared FMI 2 ``time`` without a start value, which the standard
    forbids it to have."""
    if fmi_version == 3:
        return list(table.variables)
    return [v for v in table.variables if v.causality != "independent"]


def build_description(table: ModelTable, source_files: Sequence[str]) -> str:
    """sources/buildDescription.xml (FMI 3) listing the C files to compile."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=table.model_identifier)
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in source_files:
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(config, "Library", name="m", external="true", description="C math library (-lm)")
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _interfaces_fmi2(root, table, source_files):
    # The C layer uses calloc/free itself and keeps all state in ModelData.
    common = dict(canNotUseMemoryManagementFunctions="true", canGetAndSetFMUstate="true",
                  canSerializeFMUstate="true")
    interfaces = []
    if table.model_exchange:
        interfaces.append(ET.SubElement(root, "ModelExchange", _attrs(
            modelIdentifier=table.model_identifier, completedIntegratorStepNotNeeded=not table.input_events,
            **common)))
    interfaces.append(ET.SubElement(root, "CoSimulation", _attrs(
        modelIdentifier=table.model_identifier,
        canHandleVariableCommunicationStepSize="true",
        canInterpolateInputs="true" if table.max_input_derivative_order > 0 else None,
        maxOutputDerivativeOrder=table.max_output_derivative_order or None,
        **common)))
    for element in interfaces:
        if source_files:
            files = ET.SubElement(element, "SourceFiles")
            for name in source_files:
                ET.SubElement(files, "File", name=name)


def _interfaces_fmi3(root, table):
    common = dict(canGetAndSetFMUState="true", canSerializeFMUState="true")
    if table.model_exchange:
        ET.SubElement(root, "ModelExchange", _attrs(modelIdentifier=table.model_identifier,
                                                    needsCompletedIntegratorStep=table.input_events or None,
                                                    **common))
    ET.SubElement(root, "CoSimulation", _attrs(
        modelIdentifier=table.model_identifier,
        canHandleVariableCommunicationStepSize="true",
        maxOutputDerivativeOrder=table.max_output_derivative_order or None,
        **common))


def _common_attrs(v: Variable) -> dict:
    initial = v.initial
    default = "exact" if v.causality in ("parameter", "input") else "calculated"
    return _attrs(name=v.name, valueReference=v.vr, description=v.description or None,
                  causality=v.causality, variability=v.variability,
                  initial=initial if initial not in (None, default) else None)


def _type_attrs(v: Variable, derivative: int | None) -> dict:
    return _attrs(unit=v.unit, displayUnit=v.display_unit, min=v.min, max=v.max, nominal=v.nominal,
                  start=v.start, derivative=derivative)


def _variable_fmi2(parent, v: Variable, index: dict[int, int]):
    sv = ET.SubElement(parent, "ScalarVariable", _common_attrs(v))
    # FMI 2 refers to the state by its 1-based index in ModelVariables
    derivative = None if v.derivative_of is None else index[v.derivative_of]
    ET.SubElement(sv, v.type, _type_attrs(v, derivative))


def _variable_fmi3(parent, v: Variable):
    ET.SubElement(parent, _FMI3_TYPE[v.type], {**_common_attrs(v), **_type_attrs(v, v.derivative_of)})


def _model_structure(root, table: ModelTable, fmi_version: int, index: dict[int, int]):
    outputs = [v for v in table.variables if v.causality == "output"]
    derivatives = [d for _, d in table.states]
    initial_unknowns = table.initial_unknowns
    structure = ET.SubElement(root, "ModelStructure")

    def refs(vrs):
        return " ".join(str(index[vr] if fmi_version == 2 else vr) for vr in vrs)

    def dependencies(vrs: tuple[int, ...] | None) -> dict:
        # no attribute: depends on every known; an undeclared known (FMI 2's implicit time) cannot be
        # listed, and leaving it out would say the unknown does not depend on it: then no attribute
        if vrs is None or any(vr not in index for vr in vrs):
            return {}
        return {"dependencies": refs(vrs)}

    if fmi_version == 2:
        # FMI 2 lists unknowns by 1-based index in ModelVariables, grouped in containers
        for tag, unknowns, initial in (("Outputs", outputs, False), ("Derivatives", derivatives, False),
                                       ("InitialUnknowns", initial_unknowns, True)):
            if unknowns:
                group = ET.SubElement(structure, tag)
                for v in unknowns:
                    deps = v.initial_dependencies if initial else v.dependencies
                    ET.SubElement(group, "Unknown", index=str(index[v.vr]), **dependencies(deps))
    else:
        for tag, unknowns, initial in (("Output", outputs, False), ("ContinuousStateDerivative", derivatives, False),
                                       ("InitialUnknown", initial_unknowns, True)):
            for v in unknowns:
                deps = v.initial_dependencies if initial else v.dependencies
                ET.SubElement(structure, tag, valueReference=str(v.vr), **dependencies(deps))


def _annotation(parent, element) -> None:
    """ModelTable.annotation's element (tag, {attribute: value}, children), under the tool's element (FMI 2
    allows it one child element)."""
    tag, attributes, children = element
    node = ET.SubElement(parent, tag, {k: str(v) for k, v in attributes.items()})
    for child in children:
        _annotation(node, child)


def _attrs(**values) -> dict[str, str]:
    """XML attributes, dropping None and writing booleans and numbers as FMI literals."""
    out = {}
    for key, value in values.items():
        if value is None:
            continue
        if isinstance(value, bool):
            out[key] = "true" if value else "false"
        elif isinstance(value, float):
            out[key] = repr(value)
        else:
            out[key] = str(value)
    return out

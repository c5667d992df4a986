"""The coupled planner -> plant system as an SSP 1.0 archive (SystemStructure.ssd + both FMUs).

Each component carries its parameter values inline (ssd:ParameterBindings), and
the connections tie the planner's outputs to the plant's inputs, so any SSP tool
(FMPy, libcosim, OMSimulator, ...) can run the system with no flatbeam code.
"""

from __future__ import annotations

import csv
import os
import subprocess
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from fmpy import read_model_description

from flatbeam.common import settings
from flatbeam.common.errors import CosimError, InputError
from flatbeam.common.files import atomic_write

NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"')
TYPES = {"Real": "ssc:Real", "Integer": "ssc:Integer", "Boolean": "ssc:Boolean"}


def _component(name: str, fmu: Path, connectors: list[str], kinds: dict[str, str], params: dict) -> str:
    md = read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    lines = [f'      <ssd:Component name="{name}" source="resources/{fmu.name}" '
             'type="application/x-fmu-sharedlibrary">', "        <ssd:Connectors>"]
    for c in connectors:
        lines.append(f'          <ssd:Connector name={quoteattr(c)} kind="{kinds[c]}"><{TYPES[variables[c].type]}/>'
                     "</ssd:Connector>")
    lines.append("        </ssd:Connectors>")
    if params:
        lines += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                  "            <ssd:ParameterValues>",
                  f'              <ssv:ParameterSet version="1.0" name="{name}_parameters">',
                  "                <ssv:Parameters>"]
        for pname, value in params.items():
            if pname not in variables:
                raise InputError(f"{fmu.name}: no parameter {pname!r}")
            kind = variables[pname].type
            text = repr(float(value)) if kind == "Real" else str(int(value))
            lines.append(f'                  <ssv:Parameter name={quoteattr(pname)}><ssv:{kind} value="{text}"/>'
                         "</ssv:Parameter>")
        lines += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                  "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>",
                  "        </ssd:ParameterBindings>"]
    lines.append("      </ssd:Component>")
    return "\n".join(lines)


def _master_annotation(step: float) -> list[str]:
    """OMSimulator refuses a system whose type it cannot tell ("[NewSystem] internal error"): its
    vendor annotation names a weakly coupled Co-Simulation system with a fixed-step master."""
    return ["    <ssd:Annotations>",
            '      <ssc:Annotation type="org.openmodelica">',
            "        <oms:Annotations>",
            "          <oms:SimulationInformation>",
            f'            <oms:FixedStepMaster description="oms-ma" stepSize="{float(step)!r}" '
            'absoluteTolerance="0.0001" relativeTolerance="0.0001"/>',
            "          </oms:SimulationInformation>",
            "        </oms:Annotations>",
            "      </ssc:Annotation>",
            "    </ssd:Annotations>"]


def _decimal(value: float) -> str:
    """A number as xs:decimal (oms.xsd types its step sizes and tolerances so: no exponent)."""
    return np.format_float_positional(float(value), trim="-")


# OMSimulator's defaults (its command line flags --tolerance, --initialStepSize, --minimumStepSize)
OMS_TOLERANCE, OMS_INITIAL_STEP, OMS_MINIMUM_STEP = 1e-4, 1e-6, 1e-12


def _solver_annotation(step: float, tolerance: float) -> list[str]:
    """OMSimulator's annotation of a strongly coupled system (SystemSC: Model Exchange FMUs integrated together
    by its CVode), as OMSimulator writes it (SystemSC::exportToSSD_SimulationInformation) and its schema oms.xsd
    requires it (every attribute: it reads a missing one as 0). ``tolerance``: CVode's relative tolerance (its
    absolute tolerances are tolerance x each state's nominal); the first and smallest steps are OMSimulator's
    defaults; the largest step is ``step``, which is also how often OMSimulator passes the planner's outputs to
    the plant and records them (it returns from CVode there)."""
    return ["    <ssd:Annotations>",
            '      <ssc:Annotation type="org.openmodelica">',
            "        <oms:Annotations>",
            "          <oms:SimulationInformation>",
            f'            <oms:VariableStepSolver description="cvode" relativeTolerance="{_decimal(tolerance)}" '
            f'minimumStepSize="{_decimal(OMS_MINIMUM_STEP)}" maximumStepSize="{_decimal(step)}" '
            f'initialStepSize="{_decimal(OMS_INITIAL_STEP)}"/>',
            "          </oms:SimulationInformation>",
            "        </oms:Annotations>",
            "      </ssc:Annotation>",
            "    </ssd:Annotations>"]


INTERFACES = ("cs", "me")
MODEL, SYSTEM = "flatbeam", "flatbeam_system"  # the names of the SystemStructureDescription and its system
ME_SYSTEM = "model_exchange"  # interface="me": the strongly coupled subsystem of SYSTEM holding both FMUs
SIGNAL_FILTER = "resources/signalFilter.xml"


def _experiment_annotation(recorded: bool) -> list[str]:
    """OMSimulator's result settings in its vendor annotation of the DefaultExperiment: a result file when
    none is asked for, and the signal filter (SIGNAL_FILTER, when there are outputs to record), so that it
    records those outputs and not every variable of both FMUs. Without the annotation it warns "Wrong/
    deprecated content detected" (it looks for one there)."""
    signal_filter = f' signalFilter="{SIGNAL_FILTER}"' if recorded else ""
    return ["    <ssd:Annotations>",
            '      <ssc:Annotation type="org.openmodelica">',
            "        <oms:Annotations>",
            f'          <oms:SimulationInformation resultFile="{MODEL}_res.csv" loggingInterval="0.0" '
            f'bufferSize="1"{signal_filter}/>',
            "        </oms:Annotations>",
            "      </ssc:Annotation>",
            "    </ssd:Annotations>"]


def signal_filter(outputs: dict[str, list[str]], interface: str = "cs") -> str:
    """OMSimulator's signal filter: the recorded outputs, named as OMSimulator names them
    (model.system.component.variable; model.system.subsystem.component.variable for interface="me")."""
    system = SYSTEM if interface == "cs" else f"{SYSTEM}.{ME_SYSTEM}"
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<oms:SignalFilter xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/'
             'schema/oms.xsd" version="1.0">']
    for component, names in outputs.items():
        for name in names:
            lines.append(f'  <oms:Variable name={quoteattr(f"{MODEL}.{system}.{component}.{name}")} type="Real" '
                         'kind="output"/>')
    return "\n".join(lines + ["</oms:SignalFilter>", ""])


def system_structure(planner: Path, plant: Path, connections: dict[str, str], planner_parameters: dict,
                     plant_parameters: dict, t_end: float, outputs: dict[str, list[str]],
                     step: float = 1e-3, interface: str = "cs", tolerance: float = OMS_TOLERANCE) -> str:
    """The SystemStructure.ssd text (SSP 1.0; ``step``: the communication step the system was made for).

    ``interface``: "cs", both FMUs in Co-Simulation in SYSTEM under OMSimulator's fixed-step master; or "me", both
    in Model Exchange in a strongly coupled subsystem ME_SYSTEM of SYSTEM (_solver_annotation, CVode at the relative
    ``tolerance``), SYSTEM keeping its fixed-step master. The subsystem, not SYSTEM itself, because OMSimulator's
    command line overwrites the tolerance of the root system with its --tolerance (default 1e-4) and keeps a
    subsystem's."""
    if interface not in INTERFACES:
        raise InputError(f"interface = {interface!r}: must be one of {', '.join(map(repr, INTERFACES))}")
    p_conn = list(dict.fromkeys(list(connections) + outputs.get("planner", [])))
    q_conn = list(dict.fromkeys(list(connections.values()) + outputs.get("plant", [])))
    p_kind = {c: "output" for c in p_conn}
    q_kind = {c: ("input" if c in connections.values() else "output") for c in q_conn}
    coupled = [
        "    <ssd:Elements>",
        _component("planner", planner, p_conn, p_kind, planner_parameters),
        _component("plant", plant, q_conn, q_kind, plant_parameters),
        "    </ssd:Elements>",
        "    <ssd:Connections>",
        *[f'      <ssd:Connection startElement="planner" startConnector={quoteattr(a)} '
          f'endElement="plant" endConnector={quoteattr(b)}/>' for a, b in connections.items()],
        "    </ssd:Connections>"]
    if interface == "me":
        inner = "\n".join([f'  <ssd:System name="{ME_SYSTEM}">', *coupled, *_solver_annotation(step, tolerance),
                           "  </ssd:System>"])
        coupled = ["    <ssd:Elements>", *("    " + line for line in inner.split("\n")), "    </ssd:Elements>"]
    body = "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription {NS} version="1.0" name="{MODEL}">',
        f'  <ssd:System name="{SYSTEM}">',
        *coupled,
        *_master_annotation(step),
        "  </ssd:System>",
        f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{float(t_end)!r}">',
        *_experiment_annotation(any(outputs.values())),
        "  </ssd:DefaultExperiment>",
        "</ssd:SystemStructureDescription>",
        ""])
    return body


def export_system(out_path: str | os.PathLike, planner: str | os.PathLike, plant: str | os.PathLike,
                  connections: dict[str, str], planner_parameters: dict | None = None,
                  plant_parameters: dict | None = None, t_end: float = 5.0,
                  outputs: dict[str, list[str]] | None = None, interface: str = "cs",
                  tolerance: float | None = None) -> Path:
    """Write the coupled system planner -> plant as an SSP archive (System Structure and Parameterization).

    FMPy's SSP master, libcosim and OMSimulator run it. Written to a temporary file first: nothing is
    ever half-written.

    Parameters
    ----------
    out_path : str or os.PathLike
        The ``.ssp`` to write.
    planner, plant : str or os.PathLike
        The two FMI 2 FMUs (different file names); they are copied into the archive.
    connections : dict of str to str
        Planner output name -> plant input name.
    planner_parameters, plant_parameters : dict, optional
        Parameter values bound in the archive (e.g. the plant's start state).
    t_end : float
        The default experiment's stop time in s.
    outputs : dict of str to list of str, optional
        ``{"planner": [...], "plant": [...]}``: signals exposed as the system's outputs.
    interface : str
        ``"cs"`` (Co-Simulation, the default) or ``"me"``: both FMUs as Model Exchange in a strongly
        coupled subsystem with OMSimulator's CVode settings; needs FMUs that offer FMI 2 Model Exchange.
    tolerance : float, optional
        Interface ``"me"`` only: the relative tolerance of OMSimulator's CVode; None takes the smallest
        DefaultExperiment tolerance the FMUs declare (OMSimulator reads an FMU's own only when it runs
        that FMU alone), else OMSimulator's default 1e-4.

    Returns
    -------
    pathlib.Path
        The archive's path.
    """
    planner, plant, out = Path(planner), Path(plant), Path(out_path)
    if planner.name == plant.name:
        raise InputError(f"planner and plant FMUs must have different file names, both are {planner.name!r}")
    if interface not in INTERFACES:
        raise InputError(f"interface = {interface!r}: must be one of {', '.join(map(repr, INTERFACES))}")
    if interface == "cs" and tolerance is not None:
        raise InputError(f"tolerance = {tolerance!r}: only for interface = 'me' (a Co-Simulation FMU keeps its own)")
    if interface == "me":
        declared = []
        for fmu in (planner, plant):
            md = read_model_description(str(fmu))
            if md.modelExchange is None or md.fmiVersion != "2.0":
                raise InputError(f"interface = 'me': {fmu.name} offers no FMI 2 Model Exchange")
            if md.defaultExperiment is not None and md.defaultExperiment.tolerance is not None:
                declared.append(float(md.defaultExperiment.tolerance))
        if tolerance is None:
            tolerance = min(declared, default=OMS_TOLERANCE)
        elif not (isinstance(tolerance, (int, float)) and 0.0 < tolerance < 1.0):
            raise InputError(f"tolerance = {tolerance!r}: must be a relative tolerance in (0, 1)")
    ssd = system_structure(planner, plant, connections, planner_parameters or {}, plant_parameters or {},
                           t_end, outputs or {}, interface=interface,
                           **({"tolerance": float(tolerance)} if interface == "me" else {}))

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ssd)
            if any((outputs or {}).values()):
                z.writestr(SIGNAL_FILTER, signal_filter(outputs, interface))
            z.write(planner, f"resources/{planner.name}")
            z.write(plant, f"resources/{plant.name}")

    return atomic_write(out, write)


def _bound_parameters(ssp_path: str | os.PathLike):
    """The components' inline parameter values as one fmpy ParameterSet with 'component.name' keys.

    FMPy's SSP master applies only a ParameterSet handed to it, not the bindings in the .ssd."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    out = ParameterSet(name="bindings")
    for component in find_components(read_ssd(str(ssp_path)).system):
        for binding in component.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    out.parameters.append(Parameter(name=f"{component.name}.{p.name}", type=p.type, value=p.value))
    return out


def simulate_with_fmpy(ssp_path: str | os.PathLike, t_end: float, step: float):
    """Run the archive in FMPy's SSP master; returns its structured array (column 'time' is the
    start of each step, the values are those after it)."""
    from fmpy.ssp.simulation import simulate_ssp

    return simulate_ssp(str(ssp_path), stop_time=t_end, step_size=step, parameter_set=_bound_parameters(ssp_path))


def simulate_with_libcosim(ssp_path: str | os.PathLike, t_end: float, step: float, component: str,
                           names: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Run the archive in libcosim (libcosimpy); returns t and the named outputs of one component."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)  # the FMUs parse cleanly (tests/test_conformance.py); show real errors
    ns = 1_000_000_000
    execution = CosimExecution.from_ssp_file(str(ssp_path), step_size=int(round(step * ns)))
    index = execution.slave_index_from_instance_name(component)
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    n = int(round(t_end / step)) + 2
    observer = CosimObserver.create_time_series(buffer_size=n)
    execution.add_observer(observer)
    for name in names:
        observer.start_time_series(index, vr[name], CosimVariableType.REAL)
    if not execution.simulate_until(target_time=int(round(t_end * ns))):
        raise CosimError(f"libcosim stopped before t = {t_end} s running {ssp_path}")
    out, t = {}, None
    for name in names:
        times, _, values = observer.time_series_real_samples(index, vr[name], from_step=0, sample_count=n)
        t, out[name] = np.array(times) / ns, np.array(values)
    return t, out


def omsimulator_executable() -> Path | None:
    """OMSimulator as tools/build_omsimulator.sh installs it (common.settings.omsimulator_dir()/bin), or
    None where it is not built."""
    exe = settings.omsimulator_dir() / "bin" / "OMSimulator"
    return exe if exe.is_file() and os.access(exe, os.X_OK) else None


def _ssp_step(ssp_path: str | os.PathLike) -> tuple[float, str]:
    """The communication step named by the archive's OMSimulator annotation of its fixed-step master
    (_master_annotation), and the FMUs' interface: "me" if a subsystem is strongly coupled (_solver_annotation),
    else "cs"."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(zipfile.ZipFile(ssp_path).read("SystemStructure.ssd"))
    steps = [float(e.get("stepSize")) for e in root.iter() if e.tag.endswith("}FixedStepMaster") and e.get("stepSize")]
    if not steps:
        raise CosimError(f"{ssp_path}: no oms:FixedStepMaster annotation, so OMSimulator cannot tell its step")
    coupled = any(e.tag.endswith("}VariableStepSolver") for e in root.iter())
    return steps[0], "me" if coupled else "cs"


def simulate_with_omsimulator(ssp_path: str | os.PathLike, t_end: float, step: float, component: str,
                              names: list[str], executable: str | os.PathLike | None = None,
                              timeout: float = 600.0, log: list[str] | None = None
                              ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Run the archive in OMSimulator's command line tool (``OMSimulator system.ssp --stopTime ...``: the
    FMUs in Co-Simulation under its fixed-step master, or, for an archive exported with interface="me", in
    Model Exchange integrated by its CVode at the tolerance the archive names); returns t and the named
    outputs of one component at each communication point (OMSimulator writes a row before and after each
    step: the last row of each time is taken). ``log`` receives OMSimulator's messages.

    OMSimulator takes the step from the archive's annotation, not from its command line, so ``step`` must
    be the one the archive was exported with."""
    exe = Path(executable) if executable else omsimulator_executable()
    if exe is None:
        raise CosimError("OMSimulator is not built: tools/build_omsimulator.sh SOURCES builds it")
    exported, interface = _ssp_step(ssp_path)
    if abs(exported - step) > 1e-12 * step:
        raise CosimError(f"step = {step!r}: OMSimulator uses the archive's step {exported!r}")
    with tempfile.TemporaryDirectory(prefix="flatbeam-oms-") as tmp:
        result = Path(tmp) / "result.csv"
        run = subprocess.run([str(exe), str(Path(ssp_path).resolve()), f"--stopTime={float(t_end)!r}",
                              f"--resultFile={result}", f"--mode={interface}", f"--tempDir={tmp}", "--timeout="
                              f"{int(timeout)}"], cwd=tmp, capture_output=True, text=True, timeout=timeout + 60)
        if log is not None:
            log.extend(line for line in (run.stdout + run.stderr).splitlines() if "working directory" not in line)
        if run.returncode != 0 or not result.is_file() or "error:" in (run.stdout + run.stderr).lower():
            raise CosimError(f"OMSimulator failed on {ssp_path} (exit {run.returncode}): "
                             f"{(run.stdout + run.stderr).strip()[-2000:]}")
        with open(result, newline="") as fh:
            rows = list(csv.reader(fh))
    header = [h.strip() for h in rows[0]]
    data = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
    data = data[np.r_[data[1:, 0] != data[:-1, 0], True]]  # the last row of each time
    # it exits 0 when its solver gives up (logging an error and "Bad return code at time ..."), and writes a last
    # row at the stop time: a result that ends early or skips steps is not a run
    gaps = np.flatnonzero(np.diff(data[:, 0]) > step * (1 + 1e-6))
    if data[-1, 0] < float(t_end) - 1e-9 * max(1.0, abs(float(t_end))) or gaps.size:
        cut = float(data[gaps[0], 0] if gaps.size else data[-1, 0])
        raise CosimError(f"OMSimulator's result on {ssp_path} stops at t = {cut!r}, before t_end = {float(t_end)!r}")
    columns = {}
    for name in ["time"] + [f"{component}.{n}" for n in names]:
        hits = [k for k, h in enumerate(header) if h == name or h.endswith("." + name)]
        if len(hits) != 1:
            raise CosimError(f"OMSimulator's result has {len(hits)} columns named *{name}: {header[:12]}")
        columns[name] = data[:, hits[0]]
    return columns["time"], {n: columns[f"{component}.{n}"] for n in names}

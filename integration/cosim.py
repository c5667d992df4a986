"""A fixed-step co-simulation master on fmpy: the planner FMU drives the plant FMU.

At each communication point t_n the planner's outputs are read and set as the
plant's inputs, with their time derivatives passed as input derivatives when
both sides support them (so the plant can follow the input within the step at
high order), then both FMUs step to t_n + h. Results are plain arrays with
names and units.
"""

from __future__ import annotations

import ctypes
import shutil
import zipfile
from ctypes import memmove
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree

import fmpy
import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Integer, fmi2Real, fmi2ValueReference, fmi2Warning

from flatbeam.common.errors import CosimError


@dataclass(frozen=True)
class Variable:
    name: str
    valueReference: int
    type: str  # "Real", "Integer", "Boolean", "String" or "Enumeration"
    unit: str


@dataclass
class Description:
    """What the master needs of an FMI 2 modelDescription.xml. fmpy's read_model_description builds and
    validates the whole model (41 ms for the plant's 1373 variables, a third of a Problem 2 run); the
    FMUs this master runs were validated when they were built, and FMU2Slave checks the GUID."""

    guid: str
    model_identifier: str | None  # of the Co-Simulation interface; None: not a Co-Simulation FMU
    can_interpolate_inputs: bool
    max_output_derivative_order: int
    variables: dict[str, Variable]


def read_description(path: str | Path) -> Description:
    try:
        with zipfile.ZipFile(path) as archive:
            root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError) as exc:
        raise CosimError(f"{path}: not an FMU with a readable modelDescription.xml ({exc})") from exc
    if root.get("fmiVersion") != "2.0":
        raise CosimError(f"{path}: fmiVersion {root.get('fmiVersion')!r}; this master runs FMI 2.0 FMUs")
    units = {t.get("name"): t[0].get("unit", "") for t in root.iterfind("TypeDefinitions/SimpleType") if len(t)}
    variables = {}
    for v in root.iterfind("ModelVariables/ScalarVariable"):
        kind = v[0]  # <Real>, <Integer>, ... (the one required child)
        unit = kind.get("unit") or units.get(kind.get("declaredType"), "")
        variables[v.get("name")] = Variable(v.get("name"), int(v.get("valueReference")), kind.tag, unit)
    cs = root.find("CoSimulation")
    true = ("true", "1")
    return Description(root.get("guid"), None if cs is None else cs.get("modelIdentifier"),
                       cs is not None and cs.get("canInterpolateInputs") in true,
                       0 if cs is None else int(cs.get("maxOutputDerivativeOrder", "0")), variables)


class Slave:
    """One FMI 2 Co-Simulation instance addressed by variable names."""

    def __init__(self, path: str | Path, instance: str):
        self.path = str(path)
        md = read_description(self.path)
        if md.model_identifier is None:
            raise CosimError(f"{path}: not a Co-Simulation FMU")
        # what loading needs: the description, this platform's binary, the resources (not the sources,
        # the documentation or the other platforms' binaries, most of the archive)
        self._dir = extract(self.path, include=lambda name: name == "modelDescription.xml"
                            or name.startswith((f"binaries/{fmpy.platform}/", "resources/")))
        self.vars = md.variables
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir, modelIdentifier=md.model_identifier,
                             instanceName=instance)
        self.can_interpolate = md.can_interpolate_inputs
        self.max_output_derivative = md.max_output_derivative_order
        self.initialized = False
        self.fmu.instantiate()

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()
        self.initialized = True

    def raw(self, name: str):
        """The FMI function itself (a ctypes function with fmpy's argument types) and a status check:
        fmpy's per-call wrapper (a Python method, a lookup and a logger test) costs as much as a cheap
        FMI call. Raises fmpy's FMICallException on a status above fmi2Warning, as fmpy does."""
        fn = self.fmu._functions[name]

        def check(status: int) -> None:
            if status > fmi2Warning:
                raise FMICallException(function=name, status=status)

        return fn, check

    def vr(self, name: str) -> int:
        if name not in self.vars:
            raise CosimError(f"{self.path}: no variable {name!r}")
        return self.vars[name].valueReference

    def set(self, values: dict[str, float]) -> None:
        reals = {k: v for k, v in values.items() if self.vars.get(k) is None or self.vars[k].type == "Real"}
        ints = {k: v for k, v in values.items() if k not in reals}
        if reals:
            self.fmu.setReal([self.vr(k) for k in reals], [float(v) for v in reals.values()])
        if ints:
            self.fmu.setInteger([self.vr(k) for k in ints], [int(v) for v in ints.values()])

    def get(self, names: list[str]) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr(n) for n in names]))

    def unit(self, name: str) -> str:
        v = self.vars.get(name)
        return v.unit if v is not None else ""

    def close(self) -> None:
        try:
            if self.initialized:  # fmi2Terminate is only allowed after initialization
                self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            shutil.rmtree(self._dir, ignore_errors=True)


class _Buffer:
    """Preallocated ctypes arrays for one repeated FMI call (fmpy's wrappers allocate per call)."""

    def __init__(self, vrs, orders=None):
        vrs = list(vrs)
        self.n = len(vrs)
        self.vr = (fmi2ValueReference * self.n)(*vrs)
        self.value = (fmi2Real * self.n)()
        self.order = (fmi2Integer * self.n)(*(orders or []))


@dataclass
class CosimResult:
    """Recorded signals on the communication grid t; ``units`` per name."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]


def _check_times(t_end: float, step: float) -> int:
    """The number of communication steps of [0, t_end]."""
    if not (np.isfinite(t_end) and t_end > 0):
        raise CosimError(f"t_end = {t_end!r}: must be a finite number > 0 (s)")
    if not (np.isfinite(step) and 0 < step <= t_end):
        raise CosimError(f"step = {step!r}: must be a finite number in (0, t_end = {t_end}] (s)")
    n = int(round(t_end / step))
    if abs(n * step - t_end) > 1e-9 * t_end:
        raise CosimError(f"t_end = {t_end} is not a whole number of steps of {step} s")
    return n


class Coupling:
    """The master: a planner FMU instance driving a plant FMU instance, kept open for several runs.

    :func:`cosimulate` runs it once on fresh instances; a caller that runs many cases on the same
    FMUs (a sweep's worker) keeps one and calls :meth:`run` per case: the instances are reset
    (fmi2Reset) between runs, which gives the numbers of fresh instances.

    Parameters
    ----------
    planner, plant : str or pathlib.Path
        The two FMI 2 Co-Simulation FMU files.
    """

    def __init__(self, planner: str | Path, plant: str | Path):
        self.src = Slave(planner, "planner")
        try:
            self.dst = Slave(plant, "plant")
        except Exception:
            self.src.close()
            raise
        self.used = False  # run since instantiation or the last reset: the next run resets first

    def __enter__(self) -> Coupling:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def reset(self) -> None:
        """fmi2Reset both instances (FMI 2.0 allows it after fmi2Error, not after fmi2Fatal): back to
        Instantiated with the start values, as if freshly instantiated."""
        for s in (self.src, self.dst):
            s.fmu.reset()
            s.initialized = False
        self.used = False

    def recover(self) -> bool:
        """After a failed run: reset now, so the next run starts on clean instances; False if an
        instance refuses (fmi2Fatal or a broken instance: then close it and do not use it again)."""
        try:
            self.reset()
        except Exception:  # noqa: BLE001 - whatever the instance raised, it is not to be used again
            return False
        return True

    def close(self) -> None:
        """Terminate and free both instances and remove their extracted files."""
        try:
            self.dst.close()
        finally:
            self.src.close()

    def run(self, t_end: float, step: float = 1e-3, *, connections: dict[str, str], record: dict[str, list[str]],
            planner_parameters: dict | None = None, plant_parameters: dict | None = None,
            derivative_orders: int = 3) -> CosimResult:
        """One co-simulation from 0 to t_end (the parameters of :func:`cosimulate`)."""
        n = _check_times(t_end, step)
        if self.used:
            self.reset()
        self.used = True
        return _run(self.src, self.dst, t_end, step, n, connections, record, planner_parameters,
                    plant_parameters, derivative_orders)


def cosimulate(planner: str | Path, plant: str | Path, t_end: float, step: float = 1e-3, *,
               connections: dict[str, str], record: dict[str, list[str]],
               planner_parameters: dict | None = None, plant_parameters: dict | None = None,
               derivative_orders: int = 3) -> CosimResult:
    """Co-simulate a planner FMU driving a plant FMU (FMI 2 Co-Simulation, in FMPy) from 0 to t_end.

    A fixed communication step; at each step the planner's outputs (and, where the plant can
    interpolate its inputs, their time derivatives) are set on the plant's inputs before both step.

    Parameters
    ----------
    planner, plant : str or pathlib.Path
        The two FMU files (from :func:`flatbeam.export_planner_fmu` and
        :func:`flatbeam.export_plant_fmu`, or any FMI 2 Co-Simulation FMUs with such variables).
    t_end : float
        End time in s; a whole number of steps.
    step : float
        The communication step in s.
    connections : dict of str to str
        Planner output name -> plant input name, e.g. ``{"f": "f", "f_dot": "f_dot", "f_ddot": "f_ddot"}``.
    record : dict of str to list of str
        ``{"planner": [...], "plant": [...]}``: the output names to record; the result names them
        ``"planner.<name>"`` and ``"plant.<name>"``.
    planner_parameters, plant_parameters : dict, optional
        Values set in initialization mode (e.g. the plant's start state, or the planner's T).
    derivative_orders : int
        Pass up to this many time derivatives of each connected signal (at most what the planner
        declares).

    Returns
    -------
    flatbeam.integration.cosim.CosimResult
        ``.t`` the communication grid and ``result["plant.tip"]`` etc. the recorded signals, with
        ``.units``.

    Raises
    ------
    flatbeam.FlatbeamError
        A bad time or step (``CosimError``), or an FMU that refused a call or returned a non-finite
        value.
    """
    _check_times(t_end, step)  # a bad time is refused before any FMU is loaded
    with Coupling(planner, plant) as coupling:
        return coupling.run(t_end, step, connections=connections, record=record,
                            planner_parameters=planner_parameters, plant_parameters=plant_parameters,
                            derivative_orders=derivative_orders)


def _run(src: Slave, dst: Slave, t_end: float, step: float, n: int, connections, record, planner_parameters,
         plant_parameters, derivative_orders) -> CosimResult:
    """The fixed-step loop on two instantiated slaves (see the module docstring)."""
    orders = min(derivative_orders, src.max_output_derivative) if dst.can_interpolate else 0
    for s, params in ((src, planner_parameters), (dst, plant_parameters)):
        s.fmu.setupExperiment(startTime=0.0, stopTime=t_end)
        s.fmu.enterInitializationMode()
        if params:
            s.set(params)
    src.exit_initialization()
    outs, ins = list(connections), list(connections.values())
    dst.set(dict(zip(ins, src.get(outs))))
    dst.exit_initialization()
    t = np.linspace(0.0, t_end, n + 1)
    rec_src, rec_dst = record.get("planner", []), record.get("plant", [])
    names = [f"planner.{k}" for k in rec_src] + [f"plant.{k}" for k in rec_dst]
    data = np.empty((n + 1, len(names)))
    # One read of the planner serves the connection and the record; all derivative orders
    # travel in one call each way (FMI 2 takes an order per value reference).
    src_read = _Buffer(src.vr(k) for k in outs + rec_src)
    dst_read = _Buffer(dst.vr(k) for k in rec_dst)
    dst_in = _Buffer(dst.vr(k) for k in ins)
    n_out = len(outs)
    src_ders = _Buffer([src.vr(k) for k in outs] * orders, [o for o in range(1, orders + 1) for _ in outs])
    dst_ders = _Buffer([dst.vr(k) for k in ins] * orders, [o for o in range(1, orders + 1) for _ in ins])
    # the FMI functions called directly (Slave.raw); the status of each step's calls is checked
    # as they return, as fmpy does, so a failing call stops the run at its step
    (get_src, check_get_src), (get_dst, check_get_dst) = src.raw("fmi2GetReal"), dst.raw("fmi2GetReal")
    set_dst, check_set_dst = dst.raw("fmi2SetReal")
    (get_ders, check_get_ders), (set_ders, check_set_ders) = (src.raw("fmi2GetRealOutputDerivatives"),
                                                              dst.raw("fmi2SetRealInputDerivatives"))
    (step_src, check_step_src), (step_dst, check_step_dst) = src.raw("fmi2DoStep"), dst.raw("fmi2DoStep")
    c_src, c_dst = src.fmu.component, dst.fmu.component
    n_src_rec = len(rec_src)
    values = src_read.value
    # copies between the buffers as memmove and numpy views (a ctypes slice builds a list)
    src_view, dst_view = (np.ctypeslib.as_array(b.value) if b.n else np.empty(0) for b in (src_read, dst_read))
    in_bytes, ders_bytes = ctypes.sizeof(dst_in.value), ctypes.sizeof(dst_ders.value)
    for i in range(n + 1):
        status = get_src(c_src, src_read.vr, src_read.n, values)
        if status:
            check_get_src(status)
        memmove(dst_in.value, values, in_bytes)  # the connected outputs come first
        status = set_dst(c_dst, dst_in.vr, dst_in.n, dst_in.value)
        if status:
            check_set_dst(status)
        status = get_dst(c_dst, dst_read.vr, dst_read.n, dst_read.value)  # the plant at t_i, inputs of t_i set
        if status:
            check_get_dst(status)
        data[i, :n_src_rec] = src_view[n_out:]
        data[i, n_src_rec:] = dst_view
        if i == n:
            break
        if orders:
            status = get_ders(c_src, src_ders.vr, src_ders.n, src_ders.order, src_ders.value)
            if status:
                check_get_ders(status)
            memmove(dst_ders.value, src_ders.value, ders_bytes)
            status = set_ders(c_dst, dst_ders.vr, dst_ders.n, dst_ders.order, dst_ders.value)
            if status:
                check_set_ders(status)
        status = step_dst(c_dst, t[i], step, 1)
        if status:
            check_step_dst(status)
        status = step_src(c_src, t[i], step, 1)
        if status:
            check_step_src(status)
    units = {name: (src if name.startswith("planner.") else dst).unit(name.split(".", 1)[1]) for name in names}
    return CosimResult(t=t, signals={name: data[:, j] for j, name in enumerate(names)}, units=units)

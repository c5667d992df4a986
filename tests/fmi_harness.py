"""The one FMI test harness: FMU instances driven by hand through fmpy, with their log kept.

Every FMU test (toolkit, planner, plant) makes its instances here, so the rules that keep a
test process alive live in one place:

- fmpy's logger proxy (``fmpy.logging.addLoggerProxy``) forwards every FMI 2 message to ONE
  process-wide Python callback, the one registered last, and fmpy's default callbacks route
  through it too: each callback registered here is kept alive for the whole session
  (``tests/conftest.py`` points the proxy back at fmpy's printer after each test).
- ``instance.log`` collects :class:`LogEntry` (status, category, message) for every message.
- :func:`rejected` is the check of a refused call: an error status AND a logged message;
  :func:`discarded` the same for a recoverable refusal (fmi3Discard: FMI 3 refuses a value so).
"""
from __future__ import annotations

import os
import tempfile
from ctypes import byref
from pathlib import Path
from typing import NamedTuple

import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave
from fmpy.logging import addLoggerProxy

FMI_ERROR = 3  # fmi2Error / fmi3Error
FMI_DISCARD = 2  # fmi2Discard / fmi3Discard

_LOGGERS_KEPT_ALIVE: list = []  # see the module docstring: never freed while the process runs


class LogEntry(NamedTuple):
    status: int
    category: str
    message: str


def value_references(fmu) -> dict[str, int]:
    """Variable name -> value reference, from the FMU's model description."""
    return {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}


def _unzipped(fmu, folder) -> str:
    """``folder`` itself if it already holds the unzipped FMU, else the FMU extracted into a new
    subfolder of it (each instance its own copy)."""
    folder = Path(folder)
    if (folder / "modelDescription.xml").is_file():
        return str(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return extract(fmu, tempfile.mkdtemp(dir=folder, prefix="fmu-"))


def slave2(fmu, folder, *, model: bool = False, guid: str | None = None, name: str = "instance",
           log: list | None = None):
    """An instantiated FMI 2 FMU2Slave (or FMU2Model with ``model=True``), logging on.

    ``folder``: a folder to unzip the FMU in, or one that already holds it unzipped.
    ``.vr`` maps names to value references; ``.log`` collects LogEntry.
    """
    md = read_model_description(fmu)
    cls = FMU2Model if model else FMU2Slave
    identifier = (md.modelExchange if model else md.coSimulation).modelIdentifier
    instance = cls(guid=guid or md.guid, unzipDirectory=_unzipped(fmu, folder), modelIdentifier=identifier,
                   instanceName=name)
    instance.log = [] if log is None else log
    instance.vr = value_references(fmu)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda env, instance_name, status, category, message:
        instance.log.append(LogEntry(status, category.decode(), message.decode())))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))  # formats the printf-style FMI 2 messages
    _LOGGERS_KEPT_ALIVE.append(callbacks)
    try:
        instance.instantiate(callbacks=callbacks, loggingOn=True)
    except Exception:
        instance.freeLibrary()
        raise
    return instance


def slave3(fmu, folder, *, name: str = "instance", log: list | None = None, **options):
    """An instantiated FMI 3 Co-Simulation instance, logging on; ``.vr`` and ``.log`` as slave2."""
    md = read_model_description(fmu)
    instance = FMU3Slave(guid=md.guid, unzipDirectory=_unzipped(fmu, folder),
                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    instance.log = [] if log is None else log
    instance.vr = value_references(fmu)
    instance.instantiate(loggingOn=True, logMessage=lambda env, status, category, message:
                         instance.log.append(LogEntry(status, category.decode(), message.decode())),
                         **options)
    return instance


def set_reals(instance, values: dict[str, float]) -> None:
    """Set real variables by name (setFloat64 for FMI 3, setReal for FMI 2)."""
    setter = instance.setFloat64 if isinstance(instance, FMU3Slave) else instance.setReal
    for name, value in values.items():
        setter([instance.vr[name]], [value])


def initialized(instance, start_time: float = 0.0, **parameters):
    """Enter initialization mode, set ``parameters`` there, and leave it."""
    if isinstance(instance, FMU3Slave):
        instance.enterInitializationMode(startTime=start_time)
    else:
        instance.setupExperiment(startTime=start_time)
        instance.enterInitializationMode()
    set_reals(instance, parameters)
    instance.exitInitializationMode()
    return instance


def rejected(instance, call, *args, status: int = FMI_ERROR) -> str:
    """Call, expect an error status (or ``status``), and return the messages it logged with that status (there
    must be one)."""
    before = len(instance.log)
    with pytest.raises(FMICallException) as e:
        call(*args)
    assert e.value.status == status
    messages = [entry.message for entry in instance.log[before:] if entry.status == status]
    assert messages, "a refusal must come with a log message"
    return "\n".join(messages)


def discarded(instance, call, *args) -> str:
    """:func:`rejected` for fmi3Discard: a refusal that left the instance as it was."""
    return rejected(instance, call, *args, status=FMI_DISCARD)


def checker(name: str) -> str:
    """A third-party tool built by tools/build_checkers.sh (fmuCheck, fmusim); skips the test if it is not built
    (fails instead under FLATBEAM_CHECKERS_REQUIRED=1, which .ci/run sets once it has built them)."""
    from flatbeam.common import settings

    base = settings.checkers_dir()  # where flatbeam.integration.crosscheck finds fmuCheck too
    exe = base / "bin" / name
    if not exe.is_file() and os.environ.get("FLATBEAM_CHECKERS_REQUIRED") == "1":  # .ci/run built them
        pytest.fail(f"{name} is not in {base}/bin although FLATBEAM_CHECKERS_REQUIRED=1")
    if not exe.is_file():
        pytest.skip(f"{name} is not built: run tools/build_checkers.sh SOURCES (sources of FMUComplianceChecker, "
                    f"fmi-library, Reference-FMUs, zlib; see the README) to build it into {base}/bin")
    return str(exe)

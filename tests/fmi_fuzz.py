"""The project's FMI fuzzer: random call sequences against one FMU, checked against the
FMI 2.0 state tables, or for an FMI 3 Co-Simulation FMU against the FMI 3.0 state machine.

    python tests/fmi_fuzz.py FMU --interface cs|me --sequences N --seed S [--extreme-parameters]

The FMI version is the FMU's (its modelDescription.xml); FMI 3 is fuzzed in Co-Simulation only.

Run it in a subprocess (a crash must not take the caller down): it prints one JSON line with
the counts and the first violations found. What counts as a violation:

- ``non-finite``: a get call returned OK with a NaN or an infinity;
- ``state table``: a probe call (valid arguments) was answered against the FMI 2.0 state
  table (FMI 3: CS3_ALLOWED): OK where the table forbids the call, or refused for its state where
  the table allows it; for FMI 3 also an fmi3DoStep that returned OK without completing its step;
- ``corrupted state accepted``: fmi2DeSerializeFMUstate returned OK for a serialized state
  with a changed, missing or extra byte;
- ``silent error``: an error status with no error message while logging was on;
- ``reset refused``: fmi2Reset / fmi3Reset, allowed in every state but Fatal, did not return OK.

FMI 2 sequences also call the Integer and Boolean functions on any value reference, and Model
Exchange functions on a Co-Simulation instance (which must refuse them).

Each violation quotes the calls of its sequence since instantiation (the last 25). With
``--extreme-parameters`` fixed Real parameters are also set to extreme positive values (denormal,
tiny, huge) before and during a sequence.

A crash shows as the process's exit status (faulthandler prints where). The model of the FMU's
state is exact while every call succeeds as the table says. After an error status:

- FMI 2: the FMU may be in its error state or may have undone the call (FMI 2.0 leaves calls outside
  the state chart undefined), so the fuzzer either resets (back to Instantiated) or goes on without
  state-table checks until it does;
- FMI 3: the FMU is in Terminated, whatever the call was. FMI 3.0, 2.3.1 (super state FMU State
  Settable): "If any function called in super state FMUStateSettable returns fmi3Error, the FMU
  enters state Terminated." The model follows, so every later probe checks that rule (no set, step
  or terminate accepted; getters, the FMU state functions and reset accepted), and fmi3SetFMUState of
  a state taken earlier returns the model to the state it was taken in.
"""
from __future__ import annotations

import argparse
import faulthandler
import json
import math
import random
from ctypes import byref, c_double, c_void_p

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

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, 1e-300, -1.0, 1e300, -1e300, 1e-9, 0.1, 0.4, 1.0,
           1.02, 1.03, 1.5, 1.999, 2.0, 3.0, 1e9]
OK, ERROR = 0, 3
MAX_TRACE = 25  # calls quoted with a violation
EXTREME = [5e-324, 1e-310, 1e-300, 1e-200, 1e-30, 1e30, 1e200, 1e300]
BAD_STEPS = [0.0, -1e-3, -0.0, math.nan, math.inf, 1e308]  # communicationStepSize values to refuse
UNKNOWN = "unknown"  # after an error status: the FMU may be in Error state or may have undone the call
#: how flatbeam's FMUs word a refusal for the state they are in (fmukit/c/fmu_core.c, fmu_allowed); a
#: probe refused for another reason (a parameter set earlier makes the outputs non-finite, say) is
#: a correct refusal, not a departure from the table
WRONG_STATE = "must not be called in"

# FMI 2.0 state tables (Co-Simulation 4.2.4, Model Exchange 3.2.3) for the calls the fuzzer probes;
# "set_parameter" sets a tunable parameter (causality parameter, variability tunable)
CS_ALLOWED = {
    "setup": {"instantiated"},
    "enter": {"instantiated"},
    "exit": {"init"},
    "get": {"init", "step", "terminated"},
    "set_parameter": {"instantiated", "init", "step"},
    "set_input": {"instantiated", "init", "step"},
    "set_input_derivative": {"instantiated", "init", "step"},
    "get_output_derivative": {"step", "terminated"},
    "do_step": {"step"},
    "terminate": {"step"},
    "get_state": {"instantiated", "init", "step", "terminated"},
}
ME_ALLOWED = {
    "setup": {"instantiated"},
    "enter": {"instantiated"},
    "exit": {"init"},
    "get": {"init", "event", "continuous", "terminated"},
    "set_parameter": {"instantiated", "init", "event"},
    "set_input": {"instantiated", "init", "event", "continuous"},
    "enter_event": {"event", "continuous"},
    "enter_continuous": {"event"},
    "new_discrete_states": {"event"},
    "completed_integrator_step": {"continuous"},
    "set_states": {"continuous"},
    "get_derivatives": {"event", "continuous", "terminated"},
    "terminate": {"event", "continuous"},
    "get_state": {"instantiated", "init", "event", "continuous", "terminated"},
}
# FMI 3.0 Co-Simulation without event mode (fmi3InstantiateCoSimulation with eventModeUsed = false): the
# common states (standard 2.3: Instantiated, Initialization Mode, super state Initialized, Terminated) and
# Step Mode (4.2). Not probed, because the standard leaves them to the importer or is not explicit:
# fmi3Get* in Instantiated (listed among its "equations and actions" for start values, not among its
# allowed calls) and fmi3Get* in Step Mode after an fmi3Set* without an fmi3DoStep in between (which the
# importer must not do). Empty sets: calls an instance of this kind never accepts.
CS3_ALLOWED = {
    "enter": {"instantiated"},
    "exit": {"init"},
    "get": {"init", "step", "terminated"},
    "set_parameter": {"instantiated", "init", "step"},  # tunable, initial exact
    "set_input": {"instantiated", "init", "step"},
    "get_output_derivative": {"step", "terminated"},
    "do_step": {"step"},
    "terminate": {"step"},  # the super state Initialized: Step Mode here
    "get_state": {"instantiated", "init", "step", "terminated"},  # super state FMU State Setable
    "set_state": {"instantiated", "init", "step", "terminated"},  # likewise: restores the state's mode
    "enter_event": set(),  # eventModeUsed = false: "must not be called"
    "enter_step": set(),  # only from Event Mode
    "get_derivatives": set(),  # Model Exchange only
    "set_time": set(),  # Model Exchange only
}


def _short(args) -> str:
    """The arguments of a call as the trace quotes them (ctypes arrays and handles left out)."""
    parts = [repr(a) if isinstance(a, (int, float, str, list, tuple, type(None))) else type(a).__name__
             for a in args]
    text = ", ".join(parts)
    return text if len(text) <= 80 else text[:77] + "..."


def _real_variables(md, real: str):
    """Value references of the model's real variables (type name ``real``: "Real" in FMI 2, "Float64" in
    FMI 3): all, outputs, (input, start), (tunable parameter, start), fixed parameters."""
    variables = [v for v in md.modelVariables if v.type == real]
    return ([v.valueReference for v in variables],
            [v.valueReference for v in variables if v.causality == "output"],
            [(v.valueReference, float(v.start or 0.0)) for v in variables if v.causality == "input"],
            [(v.valueReference, float(v.start)) for v in variables
             if v.causality == "parameter" and v.start is not None and v.variability == "tunable"],
            [v.valueReference for v in variables if v.causality == "parameter" and v.variability == "fixed"])


class Fuzzer:
    fmi2 = True  # the moves of FMI 2's own functions (its Integer/Boolean calls, ME calls on a CS instance)

    def __init__(self, fmu: str, interface: str, seed: int):
        self.md = md = read_model_description(fmu)
        self.me = interface == "me"
        kind = md.modelExchange if self.me else md.coSimulation
        if kind is None:
            raise SystemExit(f"{fmu}: no {interface.upper()} interface")
        cls = FMU2Model if self.me else FMU2Slave
        self.fmu = cls(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=kind.modelIdentifier)
        self.allowed = ME_ALLOWED if self.me else CS_ALLOWED
        self.rng = random.Random(seed)
        self.reals, self.outputs, self.inputs, self.parameters, self.fixed = _real_variables(md, "Real")
        self.integers = [v.valueReference for v in md.modelVariables if v.type == "Integer"]
        self.set_real = self.fmu.setReal
        self.extreme_parameters = False
        self.n_states = len(md.derivatives)
        self.max_output_order = getattr(kind, "maxOutputDerivativeOrder", 0) or 0
        self.can_interpolate = bool(getattr(kind, "canInterpolateInputs", False))
        self.log: list[tuple[int, str]] = []  # (status, message)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, name, status, category, message: self.log.append((status, message.decode(errors="replace"))))
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))
        self.counts = {"sequences": 0, "calls": 0, "errors": 0, "probes": 0, "corruptions": 0,
                       "steps": 0, "violations": 0}
        self.violations: list[str] = []  # the first 20, with where they happened
        self.by_kind: dict[str, int] = {}

    # ---- bookkeeping -----------------------------------------------------------------

    def violation(self, kind: str, detail: str) -> None:
        del self.log[:-50]  # keep the log short; only the latest messages are quoted
        self.counts["violations"] += 1
        self.by_kind[kind] = self.by_kind.get(kind, 0) + 1
        if len(self.violations) < 20:
            calls = " -> ".join(self.trace[-MAX_TRACE:])
            self.violations.append(f"{kind}: {detail} (sequence {self.counts['sequences']}, state {self.state}; "
                                   f"calls since instantiation: {'... ' if len(self.trace) > MAX_TRACE else ''}"
                                   f"{calls})")

    def call(self, name: str, fn, *args):
        """(status, result) of one FMI call; checks logging of errors and finiteness of gets."""
        self.counts["calls"] += 1
        self.trace.append(f"{name}({_short(args)})")
        before = len(self.log)
        try:
            result = fn(*args)
            status = OK
        except FMICallException as e:
            status, result = e.status, None
        except (ValueError, TypeError, OverflowError):  # fmpy's own argument conversion, not the FMU's
            return None, None
        if status >= ERROR:
            self.counts["errors"] += 1
            if self.logging_on and not any(s >= ERROR for s, _ in self.log[before:]):
                self.violation("silent error", name)
        elif name.startswith("get") and result is not None:
            values = result if isinstance(result, (list, tuple)) else [result]
            bad = [v for v in values if isinstance(v, float) and not math.isfinite(v)]
            if bad:
                self.violation("non-finite", f"{name} returned OK with {bad[:3]}")
        return status, result

    #: the state after an error status: unknown in FMI 2 (see the module's docstring)
    state_after_error = UNKNOWN

    def probe(self, name: str, fn, *args):
        """A call with valid arguments: its status must match the state table (of the state before it)."""
        before, state = len(self.log), self.state
        status, result = self.call(name, fn, *args)
        if status is None or state == UNKNOWN:
            return status, result
        self.counts["probes"] += 1
        allowed = state in self.allowed[name]
        if allowed and status != OK:
            said = next((m for s, m in reversed(self.log[before:]) if s >= ERROR), "")
            if WRONG_STATE in said:  # refused for the state it is in, not for the values it holds
                self.violation("state table", f"{name} refused (status {status}) although allowed: {said!r}")
            self.state = self.state_after_error
        elif not allowed and status == OK:
            self.violation("state table", f"{name} accepted (OK) although not allowed")
            self.state = UNKNOWN
        return status, result

    # ---- values --------------------------------------------------------------------------

    def value(self) -> float:
        return self.rng.choice(SPECIAL) if self.rng.random() < 0.6 else self.rng.uniform(-4.0, 4.0)

    def vr(self) -> int:
        return self.rng.choice(self.reals) if self.rng.random() < 0.9 else self.rng.choice([2**31, 4294967295])

    def time(self) -> float:
        return self.t

    # ---- the moves -------------------------------------------------------------------

    def move(self) -> None:
        f, rng = self.fmu, self.rng
        choice = rng.choices(self.moves, self.weights)[0]
        choice(f, rng)

    def build_moves(self):
        moves = [
            (1, self.m_setup), (1, self.m_enter), (1, self.m_exit), (1, self.m_terminate), (1, self.m_reset),
            (3, self.m_get), (2, self.m_set_parameter), (2, self.m_set_input), (3, self.m_set_garbage),
            (2, self.m_get_state), (2, self.m_corrupted_state), (1, self.m_garbage_state), (1, self.m_logging),
        ]
        if self.fmi2:
            moves.append((1, self.m_other_types))
        if self.extreme_parameters:
            moves.append((2, self.m_extreme_parameter))
        if self.me:
            moves += [(3, self.m_set_time), (2, self.m_enter_event), (2, self.m_enter_continuous),
                      (2, self.m_new_discrete), (2, self.m_completed), (2, self.m_set_states),
                      (3, self.m_derivatives)]
        else:
            moves += [(10, self.m_do_step), (3, self.m_bad_step)]
            if self.fmi2:
                moves.append((1, self.m_model_exchange_call))
            if self.max_output_order:
                moves.append((2, self.m_output_derivative))
            if self.can_interpolate:
                moves.append((2, self.m_input_derivative))
        self.weights = [w for w, _ in moves]
        self.moves = [m for _, m in moves]

    def m_setup(self, f, rng):
        status, _ = self.probe("setup", f.setupExperiment, None, 0.0)
        if status == OK and self.state == "instantiated":
            self.t = 0.0

    def m_enter(self, f, rng):
        status, _ = self.probe("enter", f.enterInitializationMode)
        if status == OK and self.state == "instantiated":
            self.state = "init"

    def m_exit(self, f, rng):
        status, _ = self.probe("exit", f.exitInitializationMode)
        if status == OK and self.state == "init":
            self.state = "event" if self.me else "step"

    def m_terminate(self, f, rng):
        status, _ = self.probe("terminate", f.terminate)
        if status == OK and self.state in self.allowed["terminate"]:
            self.state = "terminated"

    def m_reset(self, f, rng):
        status, _ = self.call("reset", f.reset)
        if status != OK:
            self.violation("reset refused", f"status {status}")
            self.state = UNKNOWN
        else:
            self.state, self.t = "instantiated", 0.0

    def m_get(self, f, rng):
        if self.outputs:
            self.probe("get", f.getReal, [rng.choice(self.outputs)])

    def m_set_parameter(self, f, rng):
        if self.parameters:
            vr, start = rng.choice(self.parameters)
            self.probe("set_parameter", f.setReal, [vr], [start])

    def m_extreme_parameter(self, f, rng):
        """A fixed Real parameter set to an extreme but often legal value (tiny, huge, denormal)."""
        if self.fixed:
            vr = rng.choice(self.fixed)
            status, _ = self.call("set extreme parameter", self.set_real, [vr], [rng.choice(EXTREME)])
            if status is not None and status >= ERROR:
                self.after_error()

    def m_set_input(self, f, rng):
        if self.inputs:
            vr, start = rng.choice(self.inputs)
            self.probe("set_input", f.setReal, [vr], [start])

    def m_set_garbage(self, f, rng):
        n = rng.randint(1, 4)
        status, _ = self.call("set garbage", f.setReal, [self.vr() for _ in range(n)], [self.value() for _ in range(n)])
        if status is not None and status >= ERROR:
            self.after_error()

    def m_other_types(self, f, rng):
        """Integer and Boolean calls on any value reference (mostly Real ones: a type error), with any value."""
        vrs = [rng.choice(self.integers) if self.integers and rng.random() < 0.3 else self.vr()
               for _ in range(rng.randint(1, 3))]
        kind = rng.choice(["get integer", "set integer", "get boolean", "set boolean"])
        call = {"get integer": lambda: f.getInteger(vrs), "set integer": lambda: f.setInteger(vrs, [
                    rng.randint(-5, 5) for _ in vrs]), "get boolean": lambda: f.getBoolean(vrs),
                "set boolean": lambda: f.setBoolean(vrs, [rng.random() < 0.5 for _ in vrs])}[kind]
        status, _ = self.call(kind, call)
        if status is not None and status >= ERROR:
            self.after_error()

    def m_model_exchange_call(self, f, rng):
        """A Model Exchange function on a Co-Simulation instance: refused, never a crash."""
        component = c_void_p(f.component)
        if rng.random() < 0.5:
            status = f.dll.fmi2SetTime(component, c_double(self.value()))
        else:
            status = f.dll.fmi2EnterEventMode(component)
        self.counts["calls"] += 1
        self.trace.append("Model Exchange call")
        if status == OK:
            self.violation("state table", "a Model Exchange function returned OK on a Co-Simulation instance")
        elif status >= ERROR:
            self.counts["errors"] += 1
            self.after_error()

    def m_do_step(self, f, rng):
        h = rng.choice([1e-3, 0.01, 0.05])
        if not (math.isfinite(self.t + h) and self.t + h > self.t):  # after a huge step: h is lost in t
            return self.m_bad_step(f, rng)
        status, _ = self.probe("do_step", f.doStep, self.t, h)
        if status == OK and self.state == "step":
            self.t += h
            self.counts["steps"] += 1

    def m_bad_step(self, f, rng):
        t, h = rng.choice([self.t, self.value()]), rng.choice(BAD_STEPS + [self.value()])
        status, _ = self.call("bad step", f.doStep, t, h)
        if status == OK:  # a step it took after all: the FMU is at t + h now
            self.t = t + h
        elif status is not None and status >= ERROR:
            self.after_error()

    def m_output_derivative(self, f, rng):
        if self.outputs:
            self.probe("get_output_derivative", f.getRealOutputDerivatives, [rng.choice(self.outputs)], [1])

    def m_input_derivative(self, f, rng):
        if self.inputs:
            vr, _ = rng.choice(self.inputs)
            self.probe("set_input_derivative", f.setRealInputDerivatives, [vr], [1], [0.0])

    def m_set_time(self, f, rng):
        if self.state == "continuous" and rng.random() < 0.7:
            self.t += rng.choice([1e-4, 1e-3])
            self.call("set time", f.setTime, self.t)
        else:
            status, _ = self.call("set time garbage", f.setTime, self.value())
            if status is not None and status >= ERROR:
                self.after_error()

    def m_enter_event(self, f, rng):
        status, _ = self.probe("enter_event", f.enterEventMode)
        if status == OK and self.state in self.allowed["enter_event"]:
            self.state = "event"

    def m_enter_continuous(self, f, rng):
        status, _ = self.probe("enter_continuous", f.enterContinuousTimeMode)
        if status == OK and self.state == "event":
            self.state = "continuous"

    def m_new_discrete(self, f, rng):
        self.probe("new_discrete_states", f.newDiscreteStates)

    def m_completed(self, f, rng):
        self.probe("completed_integrator_step", f.completedIntegratorStep)

    def m_set_states(self, f, rng):
        if not self.n_states:
            return
        x = (c_double * self.n_states)()
        status, _ = self.call("get states", f.getContinuousStates, x, self.n_states)
        self.check_finite("get states", status, x)
        if status == OK and rng.random() < 0.7:
            self.probe("set_states", f.setContinuousStates, x, self.n_states)
        else:
            garbage = (c_double * self.n_states)(*[self.value() for _ in range(self.n_states)])
            status, _ = self.call("set states garbage", f.setContinuousStates, garbage, self.n_states)
            if status is not None and status >= ERROR:
                self.after_error()

    def m_derivatives(self, f, rng):
        if self.n_states:
            dx = (c_double * self.n_states)()
            status, _ = self.probe("get_derivatives", f.getDerivatives, dx, self.n_states)
            self.check_finite("get derivatives", status, dx)

    def check_finite(self, name: str, status, values) -> None:
        if status == OK and not all(math.isfinite(v) for v in values):
            self.violation("non-finite", f"{name} returned OK with a non-finite value")

    def m_get_state(self, f, rng):
        status, state = self.probe("get_state", f.getFMUstate)
        if status == OK and state is not None:
            self.states.append(state)
        if self.states and rng.random() < 0.3:
            self.call("free state", f.freeFMUstate, self.states.pop(rng.randrange(len(self.states))))

    def m_corrupted_state(self, f, rng):
        if not self.states:
            return
        status, blob = self.call("serialize", f.serializeFMUstate, rng.choice(self.states))
        if status != OK or not blob:
            return
        blob = bytearray(blob)
        how = rng.choice(["flip", "flip", "flip", "truncate", "extend", "zero"])
        if how == "flip":
            k = rng.randrange(len(blob))
            blob[k] ^= 1 + rng.randrange(255)
        elif how == "truncate":
            blob = blob[:rng.randrange(len(blob))]
        elif how == "extend":
            blob += bytes(rng.randrange(1, 64))
        else:
            blob = bytearray(len(blob))
        self.counts["corruptions"] += 1
        status, state = self.call("deserialize corrupted", f.deSerializeFMUstate, bytes(blob))
        if status == OK:
            self.violation("corrupted state accepted", f"{how} of a {len(blob)}-byte state")
            self.call("free state", f.freeFMUstate, state)  # never set it: that is what would crash

    def m_garbage_state(self, f, rng):
        self.call("deserialize garbage", f.deSerializeFMUstate,
                  bytes(rng.getrandbits(8) for _ in range(rng.choice([0, 8, 64, 256]))))

    def m_logging(self, f, rng):
        on = rng.random() < 0.5
        status, _ = self.call("logging", f.setDebugLogging, on, [])
        if status == OK:
            self.logging_on = on

    def after_error(self) -> None:
        """An error status: FMI 2: the FMU may be in Error state, reset now or go on unchecked; FMI 3: it is
        in Terminated, reset now or go on (checked)."""
        self.state = self.state_after_error
        if self.rng.random() < 0.5:
            self.m_reset(self.fmu, self.rng)

    # ---- sequences ------------------------------------------------------------------------

    def run(self, sequences: int) -> dict:
        self.build_moves()
        for _ in range(sequences):
            self.state, self.t, self.states, self.trace = "instantiated", 0.0, [], []
            self.logging_on = self.rng.random() < 0.7
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=self.logging_on)
            if self.extreme_parameters and self.rng.random() < 0.5:
                self.m_extreme_parameter(self.fmu, self.rng)
            prefix = [self.m_setup, self.m_enter, self.m_exit] if self.rng.random() < 0.7 else []
            for n in range(self.rng.randint(3, 40)):
                if n < len(prefix):
                    prefix[n](self.fmu, self.rng)
                else:
                    self.move()
            for state in self.states:
                self.call("free state", self.fmu.freeFMUstate, state)
            self.fmu.fmi2FreeInstance(self.fmu.component)  # fmpy's freeInstance also unloads the library
            self.counts["sequences"] += 1
        return {"counts": self.counts, "by_kind": self.by_kind, "violations": self.violations}


class Fuzzer3(Fuzzer):
    """FMI 3.0 Co-Simulation (fmpy's FMU3Slave), checked against CS3_ALLOWED; every error status moves the
    model to Terminated (FMI 3.0, 2.3.1)."""

    state_after_error = "terminated"
    fmi2 = False

    def call(self, name: str, fn, *args):
        status, result = super().call(name, fn, *args)
        if status is not None and status >= ERROR:
            self.state = "terminated"
        return status, result

    def move(self) -> None:
        """As in FMI 2, but every refused call ends in Terminated here: leave it often enough (fmi3Reset and a new
        initialization, or fmi3SetFMUState of a state taken earlier) that the sequences still step."""
        f, rng = self.fmu, self.rng
        if self.state != "terminated" or rng.random() >= 0.35:
            super().move()
        elif self.states and rng.random() < 0.3:
            self.m_set_state(f, rng)
        else:  # reset, and most often start a new run as an importer would
            self.m_reset(f, rng)
            if rng.random() < 0.7:
                self.m_enter(f, rng)
                self.m_exit(f, rng)

    def __init__(self, fmu: str, seed: int):
        self.md = md = read_model_description(fmu)
        if md.coSimulation is None:
            raise SystemExit(f"{fmu}: no Co-Simulation interface")
        self.me = False
        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(fmu),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fuzz")
        self.allowed = CS3_ALLOWED
        self.rng = random.Random(seed)
        self.reals, self.outputs, self.inputs, self.parameters, self.fixed = _real_variables(md, "Float64")
        self.set_real = self.fmu.setFloat64
        self.extreme_parameters = False
        self.n_states = len(md.derivatives)
        self.max_output_order = getattr(md.coSimulation, "maxOutputDerivativeOrder", 0) or 0
        self.can_interpolate = False  # FMI 3 has no input derivatives
        self.log = []
        self.log_message = lambda env, status, category, message: self.log.append(
            (status, message.decode(errors="replace")))
        self.counts = {"sequences": 0, "calls": 0, "errors": 0, "probes": 0, "corruptions": 0,
                       "steps": 0, "violations": 0}
        self.violations = []
        self.by_kind = {}
        self.set_since_step = False

    def build_moves(self):
        moves = [
            (1, self.m_enter), (1, self.m_exit), (1, self.m_terminate), (1, self.m_reset),
            (3, self.m_get), (2, self.m_set_parameter), (2, self.m_set_input), (3, self.m_set_garbage),
            (2, self.m_get_state), (2, self.m_corrupted_state), (1, self.m_garbage_state), (1, self.m_logging),
            (10, self.m_do_step), (3, self.m_bad_step), (1, self.m_enter_event), (1, self.m_enter_step),
            (1, self.m_me_only), (2, self.m_set_state),
        ]
        if self.max_output_order:
            moves.append((2, self.m_output_derivative))
        if self.extreme_parameters:
            moves.append((2, self.m_extreme_parameter))
        self.weights = [w for w, _ in moves]
        self.moves = [m for _, m in moves]

    def m_enter(self, f, rng):
        status, _ = self.probe("enter", f.enterInitializationMode, None, 0.0)
        if status == OK and self.state == "instantiated":
            self.state, self.t = "init", 0.0

    def m_exit(self, f, rng):
        status, _ = self.probe("exit", f.exitInitializationMode)
        if status == OK and self.state == "init":
            self.state, self.set_since_step = "step", False

    def m_reset(self, f, rng):
        super().m_reset(f, rng)
        self.set_since_step = False

    def m_get(self, f, rng):
        if not self.outputs:
            return
        if self.state == "instantiated" or (self.state == "step" and self.set_since_step):
            self.call("get", f.getFloat64, [rng.choice(self.outputs)])  # left to the importer: not probed
        else:
            self.probe("get", f.getFloat64, [rng.choice(self.outputs)])

    def m_set_parameter(self, f, rng):
        if self.parameters:
            vr, start = rng.choice(self.parameters)
            status, _ = self.probe("set_parameter", f.setFloat64, [vr], [start])
            self.set_since_step |= status == OK

    def m_set_input(self, f, rng):
        if self.inputs:
            vr, start = rng.choice(self.inputs)
            status, _ = self.probe("set_input", f.setFloat64, [vr], [start])
            self.set_since_step |= status == OK

    def m_set_garbage(self, f, rng):
        n = rng.randint(1, 4)
        status, _ = self.call("set garbage", f.setFloat64, [self.vr() for _ in range(n)],
                              [self.value() for _ in range(n)])
        self.set_since_step |= status == OK
        if status is not None and status >= ERROR:
            self.after_error()

    def m_do_step(self, f, rng):
        h = rng.choice([1e-3, 0.01, 0.05])
        if not (math.isfinite(self.t + h) and self.t + h > self.t):
            return self.m_bad_step(f, rng)
        status, result = self.probe("do_step", f.doStep, self.t, h)
        if status == OK and self.state == "step":
            # (eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime): a full step
            if result[:3] != (False, False, False) or result[3] != self.t + h:
                self.violation("state table", f"doStep({self.t!r}, {h!r}) returned {result}, not a full step")
            self.t = result[3]
            self.counts["steps"] += 1
            self.set_since_step = False

    def m_bad_step(self, f, rng):
        t, h = rng.choice([self.t, self.value()]), rng.choice(BAD_STEPS + [self.value()])
        status, result = self.call("bad step", f.doStep, t, h)
        if status == OK:
            self.t, self.set_since_step = result[3], False
            if not math.isfinite(result[3]):
                self.violation("non-finite", f"doStep({t!r}, {h!r}) returned OK with lastSuccessfulTime {result[3]}")
                self.state = UNKNOWN
        elif status is not None and status >= ERROR:
            self.after_error()

    def m_output_derivative(self, f, rng):
        if self.outputs:
            self.probe("get_output_derivative", f.getOutputDerivatives, [rng.choice(self.outputs)], [1])

    def m_enter_event(self, f, rng):
        self.probe("enter_event", f.enterEventMode)

    def m_enter_step(self, f, rng):
        self.probe("enter_step", f.enterStepMode)

    def m_me_only(self, f, rng):
        if rng.random() < 0.5:
            self.probe("set_time", f.fmi3SetTime, f.component, self.value())
        elif self.n_states:
            dx = (c_double * self.n_states)()
            self.probe("get_derivatives", f.fmi3GetContinuousStateDerivatives, f.component, dx, self.n_states)

    def m_get_state(self, f, rng):
        taken = (self.state, self.t, self.set_since_step)
        status, state = self.probe("get_state", f.getFMUState)
        if status == OK and state is not None:
            self.states.append(state)
            self.taken_in[state.value] = taken if taken[0] != UNKNOWN else None
        if self.states and rng.random() < 0.3:
            self.call("free state", f.freeFMUState, self.states.pop(rng.randrange(len(self.states))))

    def m_set_state(self, f, rng):
        """fmi3SetFMUState of a state taken in this sequence: allowed in every state but Fatal (the super state
        FMU State Settable, Terminated included), and the FMU is then in the state it was taken in."""
        if not self.states:
            return
        state = rng.choice(self.states)
        status, _ = self.probe("set_state", f.setFMUState, state)
        if status == OK:
            taken = self.taken_in.get(state.value)
            if taken is None:
                self.state = UNKNOWN
            else:
                self.state, self.t, self.set_since_step = taken

    def m_corrupted_state(self, f, rng):
        if not self.states:
            return
        status, blob = self.call("serialize", f.serializeFMUState, rng.choice(self.states))
        if status != OK or not blob:
            return
        blob = corrupt(bytearray(blob), rng)
        self.counts["corruptions"] += 1
        status, state = self.call("deserialize corrupted", f.deserializeFMUState, bytes(blob[0]))
        if status == OK:
            self.violation("corrupted state accepted", f"{blob[1]} of a {len(blob[0])}-byte state")
            self.call("free state", f.freeFMUState, state)
        elif status is not None:
            self.after_error()

    def m_garbage_state(self, f, rng):
        status, _ = self.call("deserialize garbage", f.deserializeFMUState,
                              bytes(rng.getrandbits(8) for _ in range(rng.choice([1, 8, 64, 256]))))
        if status is not None and status >= ERROR:
            self.after_error()

    def m_logging(self, f, rng):
        on = rng.random() < 0.5
        status, _ = self.call("logging", f.setDebugLogging, on, [])
        if status == OK:
            self.logging_on = on

    def run(self, sequences: int) -> dict:
        self.build_moves()
        for _ in range(sequences):
            self.state, self.t, self.states, self.set_since_step = "instantiated", 0.0, [], False
            self.trace, self.taken_in = [], {}
            self.logging_on = self.rng.random() < 0.7
            self.fmu.instantiate(loggingOn=self.logging_on, logMessage=self.log_message)
            if self.extreme_parameters and self.rng.random() < 0.5:
                self.m_extreme_parameter(self.fmu, self.rng)
            prefix = [self.m_enter, self.m_exit] if self.rng.random() < 0.7 else []
            for n in range(self.rng.randint(3, 40)):
                if n < len(prefix):
                    prefix[n](self.fmu, self.rng)
                else:
                    self.move()
            for state in self.states:
                self.call("free state", self.fmu.freeFMUState, state)
            self.fmu.fmi3FreeInstance(self.fmu.component)  # freeInstance would unload the library
            self.counts["sequences"] += 1
        return {"counts": self.counts, "by_kind": self.by_kind, "violations": self.violations}


def corrupt(blob: bytearray, rng: random.Random) -> tuple[bytearray, str]:
    """A damaged copy of a serialized state and how it was damaged."""
    how = rng.choice(["flip", "flip", "flip", "truncate", "extend", "zero"])
    if how == "flip":
        k = rng.randrange(len(blob))
        blob[k] ^= 1 + rng.randrange(255)
    elif how == "truncate":
        blob = blob[:rng.randrange(len(blob))]
    elif how == "extend":
        blob += bytes(rng.randrange(1, 64))
    else:
        blob = bytearray(len(blob))
    return blob, how


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu")
    parser.add_argument("--interface", choices=("cs", "me"), default="cs")
    parser.add_argument("--sequences", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--extreme-parameters", action="store_true",
                        help="also set fixed Real parameters to extreme values before initialization")
    args = parser.parse_args(argv)
    faulthandler.enable()
    version = read_model_description(args.fmu).fmiVersion
    if version.startswith("3"):
        if args.interface != "cs":
            raise SystemExit(f"{args.fmu}: FMI 3 is fuzzed in Co-Simulation only")
        fuzzer = Fuzzer3(args.fmu, args.seed)
    else:
        fuzzer = Fuzzer(args.fmu, args.interface, args.seed)
    fuzzer.extreme_parameters = args.extreme_parameters
    print(json.dumps(fuzzer.run(args.sequences)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

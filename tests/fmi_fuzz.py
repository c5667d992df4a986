"""The project's FMI fuzzer: random call sequences against one FMU, checked against the
FMI 2.0 state tables, or for an FMI 3 Co-Simulation FMU against the FMI 3.0 state machine.

    python tests/fmi_fuzz.py FMU --interface cs|me --sequences N --seed S [--extreme-parameters]
                             [--no-bound-rounds]

The FMI version is the FMU's (its modelDescription.xml); FMI 3 is fuzzed in Co-Simulation only. After the
random sequences come the bound rounds (unless --no-bound-rounds): every parameter and input with a finite
declared min or max, set at, just inside and just outside each bound (the next double and a relative 1e-9;
integers: the next integer) in every phase that allows the set (Instantiated, Initialization Mode, and Step /
Event Mode for tunable parameters and inputs) of a fresh instance that then initializes, runs two steps (Model
Exchange: an evaluation in Continuous-Time Mode) and terminates, with an FMU state round trip in every state.

Run it in a subprocess (a crash must not take the caller down): it prints one JSON line with
the counts and the first violations found. What counts as a violation:

- ``non-finite``: a get call returned OK with a NaN or an infinity;
- ``state table``: a probe call (valid arguments) was answered against the FMI 2.0 state
  table (FMI 3: CS3_ALLOWED): OK where the table forbids the call, or refused for its state where
  the table allows it; for FMI 3 also an fmi3DoStep that returned OK without completing its step;
- ``corrupted state accepted``: fmi2DeSerializeFMUstate returned OK for a serialized state
  with a changed, missing or extra byte;
- ``silent error``: a refusal (fmi2Error, fmi3Discard or worse) with no message while logging was on;
- ``reset refused``: fmi2Reset / fmi3Reset, allowed in every state but Fatal, did not return OK;
- ``outside accepted``: a value just outside a declared bound returned OK;
- ``old value lost``: after a refused set the variable no longer reads its old value;
- ``refused later``: a value inside the declared range was accepted by its set call, and a later call of the
  run (initialization, a step, a read) was refused: inside the range a value must work or be refused at once;
- ``terminated by a value`` (FMI 3): a value refused where the set is allowed returned fmi3Error (which
  terminates the instance) instead of fmi3Discard;
- ``own state refused``: an FMU state the FMU itself gave (fmi2GetFMUstate / fmi3GetFMUState) was refused
  by the serialize, deserialize or set that followed;
- ``undeclared value reference answered``: FMI 2 answered value reference 0 (time, which its description
  leaves undeclared) or FMI 3 the dependencies of an undeclared value reference with OK;
- ``probe terminated`` (FMI 3): an optional function this FMU does not provide (directional and adjoint
  derivatives, configuration mode, discrete-state evaluation) returned fmi3Error instead of fmi3Discard.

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
- FMI 3: after fmi3Error the FMU is in Terminated, whatever the call was. FMI 3.0, 2.3.1 (super state FMU
  State Settable): "If any function called in super state FMUStateSettable returns fmi3Error, the FMU
  enters state Terminated." The model follows, so every later probe checks that rule (no set, step
  or terminate accepted; getters, the FMU state functions and reset accepted), and fmi3SetFMUState of
  a state taken earlier returns the model to the state it was taken in. After fmi3Discard ("the FMU is
  in the same state as before the call", 2.2.4) the model stays where it was.

A refused value (outside its range, not finite, refused by the model's check) leaves the instance as it was
in both versions (FMI 2: fmukit's choice, which the bound moves check; FMI 3: fmi3Discard).
"""
from __future__ import annotations

import argparse
import faulthandler
import json
import math
import random
from ctypes import byref, c_double, c_int, c_size_t, c_void_p
from typing import NamedTuple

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
from fmpy.fmi3 import FMU3Slave, fmi3ValueReference
from fmpy.logging import addLoggerProxy

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, 1e-300, -1.0, 1e300, -1e300, 1e-9, 0.1, 0.4, 1.0,
           1.02, 1.03, 1.5, 1.999, 2.0, 3.0, 1e9]
OK, DISCARD, ERROR = 0, 2, 3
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


#: what a run counts ("errors": calls refused with any status but OK and Warning)
COUNTS = {"sequences": 0, "calls": 0, "errors": 0, "probes": 0, "corruptions": 0, "steps": 0, "round trips": 0,
          "bound sets": 0, "bound rounds": 0, "violations": 0}


# ---- declared bounds and FMU state round trips ---------------------------------------------------------------

#: how far inside or outside a bound the fuzzer sets values besides the next double: relative to max(1, |bound|)
NEAR = 1e-9
NUMERIC = ("Real", "Float64", "Integer", "Int32")


class Bounded(NamedTuple):
    """A settable variable (parameter or input with a start value) with at least one finite declared bound."""

    vr: int
    name: str
    integer: bool
    causality: str
    variability: str
    start: float
    min: float
    max: float


def bounded_variables(md) -> list[Bounded]:
    out = []
    for v in md.modelVariables:
        if v.causality not in ("parameter", "input") or v.start is None or v.type not in NUMERIC:
            continue
        lo = -math.inf if v.min is None else float(v.min)
        hi = math.inf if v.max is None else float(v.max)
        if math.isfinite(lo) or math.isfinite(hi):
            out.append(Bounded(v.valueReference, v.name, v.type in ("Integer", "Int32"), v.causality, v.variability,
                               float(v.start), lo, hi))
    return out


def bound_values(b: Bounded) -> list[tuple[str, float]]:
    """(kind, value) at ("at"), just inside ("inside") and just outside ("outside") each finite bound: the next
    double (integers: the next integer) and a relative step NEAR."""
    values = []
    for bound, inward in ((b.min, 1.0), (b.max, -1.0)):
        if not math.isfinite(bound):
            continue
        if b.integer:
            candidates = [("at", bound), ("inside", bound + inward), ("outside", bound - inward)]
        else:
            step = NEAR * max(1.0, abs(bound))
            candidates = [("at", bound), ("inside", math.nextafter(bound, inward * math.inf)),
                          ("inside", bound + inward * step), ("outside", math.nextafter(bound, -inward * math.inf)),
                          ("outside", bound - inward * step)]
        for kind, x in candidates:
            if (kind == "outside") != (b.min <= x <= b.max) and (not b.integer or abs(x) < 2**31):
                values.append((kind, x))
    return values


class BoundsAndStates:
    """What both fuzzers share: sets at, just inside and just outside every declared bound (random moves and
    systematic rounds), and get/serialize/deserialize/set round trips of the FMU state in every state. Needs
    get_value, set_value, state_functions, instantiate, free_instance and round_steps of the version."""

    running = "step"  # the state a set of a tunable parameter or an input is probed in (ME: event)
    rounds = True  # run bound_rounds after the random sequences
    in_round = False

    def refusal_said(self, before: int) -> str:
        """The first refusal message since log entry ``before`` (the reason; later ones say what followed)."""
        return next((m for s, m in self.log[before:] if s >= DISCARD), "")

    def read(self, b: Bounded):
        """b's value, None if fmpy or the FMU refused the get (the FMU's refusal counts as an error status)."""
        before = len(self.log)
        status, values = self.call("get bounded", self.get_value, b)
        if status is not None and status >= ERROR:
            self.state = self.state_after_error
            if self.in_round:
                self.violation("refused later", f"reading {b.name} was refused: {self.refusal_said(before)!r}")
        return values[0] if status == OK and values else None

    def settable_now(self, b: Bounded) -> bool:
        """The state table's answer for a set of b in the fuzzer's current state."""
        if b.causality == "parameter" and b.variability != "tunable":
            return self.state in ("instantiated", "init")
        return self.state in self.allowed["set_input" if b.causality == "input" else "set_parameter"]

    # -- round trips ------------------------------------------------------------------------------------

    def round_trip(self) -> None:
        """getFMUState, serialize, deserialize, setFMUState in the current state: a state the FMU gave must
        come back (and the FMU be where it was)."""
        get_state, serialize, deserialize, set_state, free_state = self.state_functions()
        status, state = self.call("round trip get", get_state)
        if status != OK or state is None:
            return
        self.counts["round trips"] += 1
        before, copy = len(self.log), None
        status, blob = self.call("round trip serialize", serialize, state)
        if status == OK:
            status, copy = self.call("round trip deserialize", deserialize, bytes(blob))
        if status == OK:
            status, _ = self.call("round trip set", set_state, copy)
        for s in (copy, state):
            if s is not None:
                self.call("free state", free_state, s)
        if status != OK:
            self.violation("own state refused", f"in {self.state}: {self.refusal_said(before)!r}")
            if status is not None and status >= ERROR and self.fmi3:
                self.state = "terminated"

    def m_round_trip(self, f, rng):
        if self.state != UNKNOWN:
            self.round_trip()

    # -- random sets at the bounds --------------------------------------------------------------------

    def m_bound_set(self, f, rng):
        """A variable at, just inside or just outside a bound in whatever state: outside is refused with a
        message and the old value kept; a value the model refuses where the set is allowed is fmi3Discard in
        FMI 3 (the instance goes on)."""
        if not self.bounded or self.state == UNKNOWN:
            return
        b = rng.choice(self.bounded)
        kind, x = rng.choice(bound_values(b))
        self.checked_set(b, kind, x)

    def checked_set(self, b: Bounded, kind: str, x: float):
        """The set and its checks; its status (None: fmpy refused the arguments)."""
        allowed, readable = self.settable_now(b), self.state in self.allowed["get"]
        old = self.read(b) if readable else None
        if readable and old is None:
            return None  # the read was refused (an error status: the model follows): the set would test nothing
        before = len(self.log)
        status, _ = self.call(f"set {kind} bound", self.set_value, b, x)
        if status is None:
            return None
        self.counts["bound sets"] += 1
        if status == OK:
            if kind == "outside":
                self.violation("outside accepted", f"{b.name} = {x!r} outside [{b.min!r}, {b.max!r}]")
            elif not allowed:
                self.violation("state table", f"set of {b.name} accepted (OK) although not allowed")
            return status
        if self.logging_on and not self.refusal_said(before):
            self.violation("silent error", f"set of {b.name} = {x!r}")
        if allowed and self.fmi3 and status != DISCARD:
            self.violation("terminated by a value", f"{b.name} = {x!r}: status {status}, not fmi3Discard")
        if old is not None:
            self.old_value_kept(b, x, old)
        if status >= ERROR and not allowed:  # a set the state forbids: as any error (FMI 3: already Terminated)
            self.state = self.state_after_error
        return status  # a refused value leaves the instance as it was (FMI 2: fmukit's choice; FMI 3: fmi3Discard)

    def old_value_kept(self, b: Bounded, x: float, old: float) -> None:
        now = self.read(b)
        if now is not None and now != old:
            self.violation("old value lost", f"{b.name} = {x!r} refused, but it is {now!r}, not {old!r}")

    # -- systematic rounds ------------------------------------------------------------------------------

    def bound_rounds(self) -> None:
        """Every bounded variable at every value of bound_values, set in each phase that allows it (Instantiated,
        Initialization Mode, and the running mode for tunable parameters and inputs) of a fresh instance that then
        initializes and runs (round_steps), with an FMU state round trip in every state it passes. An accepted
        value must work to the end: a value inside the bounds is either accepted and works or refused at once."""
        for b in self.bounded:
            phases = ["instantiated", "init"]
            if b.causality == "input" or b.variability == "tunable":
                phases.append(self.running)
            for kind, x in bound_values(b):
                for phase in phases:
                    self.bound_round(b, kind, x, phase)

    def bound_round(self, b: Bounded, kind: str, x: float, phase: str) -> None:
        self.state, self.t, self.states, self.trace = "instantiated", 0.0, [], []
        self.logging_on = True
        self.instantiate()
        self.counts["bound rounds"] += 1
        self.in_round = True
        accepted, done, refused_before_get = False, False, False
        for name, call, then in self.round_steps():
            if self.state in (UNKNOWN, "terminated"):
                break  # a read refused (said so) or an error status: the round is over
            if not done and self.state == phase:
                done = True
                status = self.checked_set(b, kind, x)
                if status is not None and status >= ERROR and self.fmi3:
                    break  # Terminated: checked_set has said why that is wrong for a value
                accepted = status == OK
                refused_before_get = not accepted and self.state not in self.allowed["get"]
            self.round_trip()
            before = len(self.log)
            status, _ = self.call(name, call)
            if status != OK:
                what = f"{b.name} = {x!r} ({kind} a bound) was accepted" if accepted else "with the start values"
                self.violation("refused later", f"{what}, then {name} was refused: {self.refusal_said(before)!r}")
                break
            self.state = then or self.state
            if refused_before_get and self.state in self.allowed["get"]:
                refused_before_get = False
                self.old_value_kept(b, x, b.start)
        else:
            self.round_trip()
        self.in_round = False
        self.free_instance()


class Fuzzer(BoundsAndStates):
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
        self.bounded = bounded_variables(md)
        self.running = "event" if self.me else "step"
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
        self.counts = dict(COUNTS)
        self.violations: list[str] = []  # the first 20, with where they happened
        self.by_kind: dict[str, int] = {}
        self.covered: set[str] = set()  # "state call ok|refused" of every probe (result())

    # ---- bookkeeping -----------------------------------------------------------------

    def result(self) -> dict:
        """What the run prints: the counts, violations, and ``covered``: every (state, probed call, outcome) seen,
        as "state call ok|refused", so a test can check that the sequences reached every row of the table."""
        return {"counts": self.counts, "by_kind": self.by_kind, "violations": self.violations,
                "covered": sorted(self.covered)}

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
        if status >= DISCARD:
            self.counts["errors"] += 1
            if self.logging_on and not any(s >= DISCARD for s, _ in self.log[before:]):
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
        self.covered.add(f"{state} {name} {'ok' if status == OK else 'refused'}")
        if allowed and status != OK:
            said = self.refusal_said(before)
            if WRONG_STATE in said:  # refused for the state it is in, not for the values it holds
                self.violation("state table", f"{name} refused (status {status}) although allowed: {said!r}")
            if status >= ERROR:  # fmi3Discard: the FMU is where it was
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
            (1, self.m_bound_set), (1, self.m_round_trip),
        ]
        if self.fmi2:
            moves += [(1, self.m_other_types), (1, self.m_time_vr)]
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

    # ---- what BoundsAndStates needs ---------------------------------------------------------------------

    fmi3 = False

    def get_value(self, b: Bounded):
        return self.fmu.getInteger([b.vr]) if b.integer else self.fmu.getReal([b.vr])

    def set_value(self, b: Bounded, x: float):
        return self.fmu.setInteger([b.vr], [int(x)]) if b.integer else self.fmu.setReal([b.vr], [x])

    def state_functions(self):
        f = self.fmu
        return f.getFMUstate, f.serializeFMUstate, f.deSerializeFMUstate, f.setFMUstate, f.freeFMUstate

    def instantiate(self) -> None:
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=self.logging_on)

    def free_instance(self) -> None:
        for state in self.states:
            self.call("free state", self.fmu.freeFMUstate, state)
        self.fmu.fmi2FreeInstance(self.fmu.component)  # fmpy's freeInstance also unloads the library

    def round_steps(self):
        """(name, call, state after it) of a run from Instantiated to Terminated."""
        f = self.fmu
        steps = [("setup", lambda: f.setupExperiment(None, 0.0), None), ("enter", f.enterInitializationMode, "init"),
                 ("exit", f.exitInitializationMode, self.running)]
        if self.me:
            steps += [("new discrete states", f.newDiscreteStates, None),
                      ("enter continuous", f.enterContinuousTimeMode, "continuous"),
                      ("set time", lambda: f.setTime(1e-3), None)]
            if self.n_states:
                steps.append(("get derivatives", lambda: f.getDerivatives((c_double * self.n_states)(),
                                                                          self.n_states), None))
        else:
            steps += [("step", lambda: f.doStep(0.0, 0.01), None), ("step", lambda: f.doStep(0.01, 0.01), None)]
        if self.outputs:
            steps.append(("get outputs", lambda: f.getReal(self.outputs), None))
        return steps + [("terminate", f.terminate, "terminated")]

    def m_time_vr(self, f, rng):
        """Value reference 0 is time, which FMI 2 descriptions leave undeclared: refused like any unknown one."""
        get = rng.random() < 0.5
        status, _ = self.call("time vr", (lambda: f.getReal([0])) if get else (lambda: f.setReal([0], [1.0])))
        if status == OK:
            self.violation("undeclared value reference answered", f"{'get' if get else 'set'} of value reference 0")
        elif status is not None and status >= ERROR:
            self.after_error()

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
            self.instantiate()
            if self.extreme_parameters and self.rng.random() < 0.5:
                self.m_extreme_parameter(self.fmu, self.rng)
            prefix = [self.m_setup, self.m_enter, self.m_exit] if self.rng.random() < 0.7 else []
            for n in range(self.rng.randint(3, 40)):
                if n < len(prefix):
                    prefix[n](self.fmu, self.rng)
                else:
                    self.move()
            self.free_instance()
            self.counts["sequences"] += 1
        if self.rounds:
            self.bound_rounds()
        return self.result()


class Fuzzer3(Fuzzer):
    """FMI 3.0 Co-Simulation (fmpy's FMU3Slave), checked against CS3_ALLOWED; every error status moves the
    model to Terminated (FMI 3.0, 2.3.1)."""

    state_after_error = "terminated"
    fmi2 = False
    fmi3 = True

    def get_value(self, b: Bounded):
        return self.fmu.getInt32([b.vr]) if b.integer else self.fmu.getFloat64([b.vr])

    def set_value(self, b: Bounded, x: float):
        return self.fmu.setInt32([b.vr], [int(x)]) if b.integer else self.fmu.setFloat64([b.vr], [x])

    def state_functions(self):
        f = self.fmu
        return f.getFMUState, f.serializeFMUState, f.deserializeFMUState, f.setFMUState, f.freeFMUState

    def instantiate(self) -> None:
        self.fmu.instantiate(loggingOn=self.logging_on, logMessage=self.log_message)

    def free_instance(self) -> None:
        for state in self.states:
            self.call("free state", self.fmu.freeFMUState, state)
        self.fmu.fmi3FreeInstance(self.fmu.component)  # freeInstance would unload the library

    def round_steps(self):
        f = self.fmu
        steps = [("enter", lambda: f.enterInitializationMode(None, 0.0), "init"),
                 ("exit", f.exitInitializationMode, "step"),
                 ("step", lambda: f.doStep(0.0, 0.01), None), ("step", lambda: f.doStep(0.01, 0.01), None)]
        if self.outputs:
            steps.append(("get outputs", lambda: f.getFloat64(self.outputs), None))
        return steps + [("terminate", f.terminate, "terminated")]

    def m_optional(self, f, rng):
        """An optional function this FMU does not provide, probed in any state: refused with fmi3Discard, so the
        host keeps its instance (an error status would end in Terminated)."""
        c, one = f.component, (c_double * 1)()
        vr = (fmi3ValueReference * 1)(*(self.outputs[:1] or [0]))
        name, call = rng.choice([
            ("directional derivative", lambda: f.fmi3GetDirectionalDerivative(c, vr, 1, vr, 1, one, 1, one, 1)),
            ("adjoint derivative", lambda: f.fmi3GetAdjointDerivative(c, vr, 1, vr, 1, one, 1, one, 1)),
            ("enter configuration mode", lambda: f.fmi3EnterConfigurationMode(c)),
            ("evaluate discrete states", lambda: f.fmi3EvaluateDiscreteStates(c))])
        status, _ = self.call(name, call)
        if status == OK:
            self.violation("state table", f"{name}, which this FMU does not provide, returned OK")
        elif status is not None and status >= ERROR:
            self.violation("probe terminated", f"{name} returned status {status}, not fmi3Discard")

    def m_dependencies(self, f, rng):
        """fmi3GetNumberOfVariableDependencies and fmi3GetVariableDependencies of a declared variable: allowed in
        every state (their contents: tests/test_conformance.py); of an undeclared one: refused."""
        bad = rng.random() < 0.1
        vr = rng.choice([2**31, 4294967295]) if bad else rng.choice(self.declared)
        n = c_size_t()
        status, _ = self.call("number of dependencies", f.fmi3GetNumberOfVariableDependencies, f.component, vr,
                              byref(n))
        if status == OK and not bad:
            k = n.value
            arrays = [(c_size_t * k)(), (fmi3ValueReference * k)(), (c_size_t * k)(), (c_int * k)()]
            status, _ = self.call("dependencies", f.fmi3GetVariableDependencies, f.component, vr, *arrays, k)
        if bad and status == OK:
            self.violation("undeclared value reference answered", f"dependencies of value reference {vr}")
        elif not bad and status != OK and self.state != UNKNOWN:
            self.violation("state table", f"the dependencies of value reference {vr} refused (status {status}): "
                                          f"{self.refusal_said(0)!r}")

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
        self.declared = [v.valueReference for v in md.modelVariables]
        self.bounded = bounded_variables(md)
        self.set_real = self.fmu.setFloat64
        self.extreme_parameters = False
        self.n_states = len(md.derivatives)
        self.max_output_order = getattr(md.coSimulation, "maxOutputDerivativeOrder", 0) or 0
        self.can_interpolate = False  # FMI 3 has no input derivatives
        self.log = []
        self.log_message = lambda env, status, category, message: self.log.append(
            (status, message.decode(errors="replace")))
        self.counts = dict(COUNTS)
        self.violations = []
        self.by_kind = {}
        self.covered = set()
        self.set_since_step = False

    def build_moves(self):
        moves = [
            (1, self.m_enter), (1, self.m_exit), (1, self.m_terminate), (1, self.m_reset),
            (3, self.m_get), (2, self.m_set_parameter), (2, self.m_set_input), (3, self.m_set_garbage),
            (2, self.m_get_state), (2, self.m_corrupted_state), (1, self.m_garbage_state), (1, self.m_logging),
            (10, self.m_do_step), (3, self.m_bad_step), (1, self.m_enter_event), (1, self.m_enter_step),
            (1, self.m_me_only), (2, self.m_set_state), (1, self.m_bound_set), (1, self.m_round_trip),
            (1, self.m_optional), (1, self.m_dependencies),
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
            self.instantiate()
            if self.extreme_parameters and self.rng.random() < 0.5:
                self.m_extreme_parameter(self.fmu, self.rng)
            prefix = [self.m_enter, self.m_exit] if self.rng.random() < 0.7 else []
            for n in range(self.rng.randint(3, 40)):
                if n < len(prefix):
                    prefix[n](self.fmu, self.rng)
                else:
                    self.move()
            self.free_instance()
            self.counts["sequences"] += 1
        if self.rounds:
            self.bound_rounds()
        return self.result()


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
    parser.add_argument("--no-bound-rounds", action="store_true",
                        help="leave out the systematic rounds at the declared bounds after the sequences")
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
    fuzzer.rounds = not args.no_bound_rounds
    print(json.dumps(fuzzer.run(args.sequences)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

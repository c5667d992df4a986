"""The variable table: the one place where an FMU's variables are declared.

modelDescription.xml (FMI 2 and 3) and the C header config.h are both generated
from a :class:`ModelTable`, so names, value references and C identifiers cannot
disagree. Value references are assigned in declaration order, starting with
``time`` = 0; an array-like family ``w[1]..w[n]`` gets consecutive value
references and becomes one C array ``w[n]`` in ``ModelData``.

``time`` (causality independent) is declared in FMI 3, which requires exactly one
independent variable; FMI 2 makes it implicit when none is declared ("name = time,
unit = s"), and the FMI Library (libcosim, many importers) refuses the explicit
declaration, so the FMI 2 description leaves it out (its value reference 0 stays
readable).

Dependencies (ModelStructure): :meth:`ModelTable.depends` declares, for an output
or a state derivative, the knowns it depends on at a communication point / in
Continuous-Time Mode (inputs, continuous states, ``time``), and with
``initial=True`` for an initial unknown the knowns of Initialization Mode (also
the parameters and states with a start value). An unknown without a declaration
depends on every known (the standard's default). A missing dependency misleads an
importer (it may break an algebraic loop that is not there), an extra one only
costs it a little work: declare the union over every regime of the model.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field

from . import units
from .units import time_derivative

TYPES = ("Real", "Integer", "Boolean")
#: Causalities a variable can be declared with; "independent" is only ``time``.
CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")

#: FMI log categories of every FMU: (C enum constant, FMI name, description).
LOG_CATEGORIES = (
    ("LOG_EVENTS", "logEvents", "Mode changes and other events (debug logging)"),
    ("LOG_STATUS_WARNING", "logStatusWarning", "Calls that returned a warning"),
    ("LOG_STATUS_DISCARD", "logStatusDiscard",
     "Calls that were refused and changed nothing (a value outside what the model accepts, a function it does not "
     "provide), with the reason: fmi3Discard in FMI 3, fmi2Error in FMI 2"),
    ("LOG_STATUS_ERROR", "logStatusError", "Calls that returned an error, with the reason"),
)

# The (causality, variability, initial) combinations this toolkit emits: the
# FMI 2/3 tables without constants, structural parameters and initial="approx".
_LEGAL = {
    ("parameter", "fixed", "exact"),
    ("parameter", "tunable", "exact"),
    ("calculatedParameter", "fixed", "calculated"),
    ("input", "discrete", "exact"),
    ("input", "continuous", "exact"),
    ("output", "discrete", "calculated"),
    ("output", "discrete", "exact"),
    ("output", "continuous", "calculated"),
    ("output", "continuous", "exact"),
    ("local", "discrete", "calculated"),
    ("local", "discrete", "exact"),
    ("local", "continuous", "calculated"),
    ("local", "continuous", "exact"),
}

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*\Z")
_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_C_RESERVED = {
    "auto", "bool", "break", "case", "char", "const", "continue", "default", "do", "double",
    "else", "enum", "extern", "false", "float", "for", "goto", "if", "inline", "int", "long",
    "register", "restrict", "return", "short", "signed", "sizeof", "static", "struct",
    "switch", "true", "typedef", "union", "unsigned", "void", "volatile", "while",
}


@dataclass(frozen=True)
class Variable:
    """One scalar FMI variable; a family member has ``index`` set."""

    name: str
    vr: int
    causality: str
    variability: str
    type: str = "Real"
    start: float | int | bool | None = None
    min: float | int | None = None
    max: float | int | None = None
    unit: str | None = None
    description: str = ""
    field: str = ""  # member of ModelData
    index: int | None = None  # 0-based position in the family's C array
    derivative_of: int | None = None  # value reference of the state
    display_unit: str | None = None  # one of the unit's display units (fmukit.units), e.g. mm for m
    #: FMI ``nominal``: the size of the value; a state's is its fmi2GetNominalsOfContinuousStates, whence
    #: an importer's absolute tolerance (relative tolerance times nominal)
    nominal: float | None = None
    #: value references of the knowns this output or derivative depends on (None: all knowns)
    dependencies: tuple[int, ...] | None = None
    #: the same in Initialization Mode, for an initial unknown
    initial_dependencies: tuple[int, ...] | None = None

    @property
    def initial(self) -> str | None:
        """FMI ``initial``: a start value makes it "exact", otherwise "calculated"."""
        if self.causality == "independent":
            return None
        return "exact" if self.start is not None else "calculated"


@dataclass(frozen=True)
class InternalField:
    """A C-only member of ModelData (work arrays, precomputed constants).

    Part of the FMU state like every variable, so it must hold values, not
    pointers.
    """

    name: str
    ctype: str = "double"
    shape: tuple[int, ...] = ()
    description: str = ""
    #: a pure function of the parameters, keyed on them by the model (the keys are caches too): fmi2Reset and
    #: fmi3Reset keep it, so a reset followed by the same set-up does not compute it again
    cache: bool = False


@dataclass(frozen=True)
class DefaultExperiment:
    start_time: float = 0.0
    stop_time: float | None = None
    tolerance: float | None = None
    step_size: float | None = None


@dataclass
class ModelTable:
    """Variables and capabilities of one FMU.

    ``max_output_derivative_order`` > 0 requires ``model_output_derivative`` in
    the model and enables fmi2GetRealOutputDerivatives/fmi3GetOutputDerivatives;
    ``max_input_derivative_order`` > 0 sets canInterpolateInputs (FMI 2) and
    gives each continuous Real input ``u`` a C member ``u_ders``. ``input_events``: in Model
    Exchange a changed Real input asks for an event at the next completed integrator step, which
    reports the continuous states as changed, so the importer restarts its integrator there (for
    a stiff model whose inputs a master samples between steps). ``time_events``: in Model Exchange
    the model's ``model_event`` runs at every event and sets the next time event.
    """

    model_identifier: str
    description: str = ""
    model_name: str | None = None
    author: str = ""
    version: str = ""
    copyright: str = ""
    license: str = ""
    model_exchange: bool = True
    max_output_derivative_order: int = 0
    max_input_derivative_order: int = 0
    input_events: bool = False
    time_events: bool = False
    #: (tool name, element): FMI 2 VendorAnnotations/Tool, FMI 3 Annotations/Annotation; element = (tag,
    #: {attribute: value}, child elements)
    annotation: tuple | None = None
    default_experiment: DefaultExperiment | None = None
    #: who made the FMU, e.g. "mytool 1.2": the generationTool is "mytool 1.2 (fmukit)", and the FMU's
    #: documentation names it
    generator: str = ""
    variables: list[Variable] = field(default_factory=list, init=False)
    internals: list[InternalField] = field(default_factory=list, init=False)
    _field_sizes: dict[str, int | None] = field(default_factory=dict, init=False, repr=False)
    #: lookups kept beside the variable list and checked against it on use (see __getitem__, _state_vrs)
    _positions: dict[str, int] = field(default_factory=dict, init=False, repr=False, compare=False)
    _states_for: tuple[int, frozenset[int]] | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        if not _C_IDENTIFIER.match(self.model_identifier):
            raise ValueError(f"model identifier {self.model_identifier!r} is not a C identifier")
        if self.max_output_derivative_order < 0 or self.max_input_derivative_order < 0:
            raise ValueError("derivative orders must be >= 0")
        if self.model_name is None:
            self.model_name = self.model_identifier
        self._add_elements("time", [("time", None, None)], causality="independent",
                           variability="continuous", unit="s", description="Simulation time")

    # ---- declaring variables -------------------------------------------------

    def add(self, name: str, causality: str, *, type: str = "Real", variability: str | None = None,
            start=None, min=None, max=None, unit: str | None = None, description: str = "",
            size: int | None = None, display_unit: str | None = None,
            nominal: float | None = None) -> Variable | list[Variable]:
        """Add a scalar, or with ``size=n`` the family ``name[1]..name[n]``.

        ``start`` may be a sequence of length ``n`` for a family. Returns the
        Variable, or the list of family members.
        """
        if not _NAME.match(name):
            raise ValueError(f"variable name {name!r} must be an identifier (dots allowed)")
        if causality not in CAUSALITIES:
            raise ValueError(f"{name}: causality must be one of {CAUSALITIES}")
        if variability is None:
            variability = _default_variability(causality, type)
        if size is None:
            elements = [(name, None, start)]
        else:
            if not isinstance(size, int) or size < 1:
                raise ValueError(f"{name}: size must be a positive integer")
            starts = list(start) if isinstance(start, Sequence) else [start] * size
            if len(starts) != size:
                raise ValueError(f"{name}: {len(starts)} start values for size {size}")
            elements = [(f"{name}[{i + 1}]", i, s) for i, s in enumerate(starts)]
        added = self._add_elements(name.replace(".", "_"), elements, causality=causality,
                                   variability=variability, type=type, min=min, max=max,
                                   unit=unit, description=description, display_unit=display_unit,
                                   nominal=nominal)
        return added if size is not None else added[0]

    def parameter(self, name: str, start, *, tunable: bool = False, **kw):
        """A parameter; fixed unless ``tunable`` (settable between steps)."""
        return self.add(name, "parameter", start=start,
                        variability="tunable" if tunable else "fixed", **kw)

    def calculated_parameter(self, name: str, **kw):
        """A fixed value computed by model_initialize from the parameters."""
        return self.add(name, "calculatedParameter", **kw)

    def input(self, name: str, start, **kw):
        return self.add(name, "input", start=start, **kw)

    def output(self, name: str, *, dependencies: Sequence[str] | None = None, **kw):
        """An output; ``dependencies``: the knowns it depends on (see :meth:`depends`)."""
        added = self.add(name, "output", **kw)
        members = added if isinstance(added, list) else [added]
        if dependencies is not None:
            members = [self.depends(v.name, dependencies) for v in members]
        return members if isinstance(added, list) else members[0]

    def local(self, name: str, **kw):
        return self.add(name, "local", **kw)

    def state(self, name: str, start=None, *, causality: str = "local", unit: str | None = None,
              derivative_unit: str | None = None, description: str = "", size: int | None = None,
              **kw):
        """A continuous state (or family of states) and its derivative ``der(name)``.

        The derivative lives in the C member ``der_<name>``. Returns the pair
        (state, derivative), each a Variable or a list for a family.
        """
        states = self.add(name, causality, start=start, unit=unit, description=description,
                          size=size, **kw)
        members = states if size is not None else [states]
        elements = [(f"der({v.name})", v.index, None) for v in members]
        if derivative_unit is None and unit is not None:
            derivative_unit = time_derivative(unit)
        ders = self._add_elements("der_" + members[0].field, elements, causality="local",
                                  variability="continuous", unit=derivative_unit,
                                  description=f"Time derivative of {name}",
                                  derivative_of=[v.vr for v in members])
        return states, (ders if size is not None else ders[0])

    def internal(self, name: str, *, ctype: str = "double", shape: int | tuple[int, ...] = (),
                 description: str = "", cache: bool = False) -> InternalField:
        """A C-only ModelData member, e.g. ``internal("K", shape=(n, n))``. ``cache=True``: a value the
        model computes from parameters and checks against its own keys before use (see InternalField)."""
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        if any(not isinstance(d, int) or d < 1 for d in shape):
            raise ValueError(f"{name}: shape must hold positive integers")
        self._claim_field(name)
        self._field_sizes[name] = None
        internal = InternalField(name, ctype, shape, description, bool(cache))
        self.internals.append(internal)
        return internal

    def depends(self, name: str, on: Sequence[str], *, initial: bool = False) -> Variable:
        """Declare that the output or state derivative ``name`` depends on the knowns ``on`` (names)
        and on no other; ``initial=True``: the dependencies of an initial unknown in Initialization
        Mode. A later call for the same unknown replaces the earlier one. Returns the updated Variable.
        """
        unknown = self[name]
        if isinstance(on, str):
            raise ValueError(f"{name}: dependencies must be a list of variable names, not the string {on!r}")
        state_vrs = self._state_vrs()
        if initial:
            if not self._is_initial_unknown(unknown, state_vrs):
                raise ValueError(f"{name}: only an initial unknown (a calculated output, calculated parameter, "
                                 "state or derivative) has initial dependencies")
        elif unknown.causality != "output" and unknown.derivative_of is None:
            raise ValueError(f"{name}: only outputs and state derivatives have dependencies "
                             f"(it is {unknown.causality})")
        vrs = set()
        for known_name in on:
            try:
                known = self[known_name]
            except KeyError:
                raise ValueError(f"{name}: dependency {known_name!r} is not a declared variable") from None
            is_state = known.vr in state_vrs
            if initial:
                allowed = (known.causality in ("input", "independent", "parameter")
                           or (is_state and known.initial == "exact"))
                what = "an input, the time, a parameter or a state with a start value"
            else:
                allowed = known.causality in ("input", "independent") or is_state
                what = "an input, the time or a continuous state"
            if not allowed:
                raise ValueError(f"{name}: dependency {known_name!r} ({known.causality}) is not a known: "
                                 f"must be {what}")
            if known.vr == unknown.vr:
                raise ValueError(f"{name}: cannot depend on itself")
            vrs.add(known.vr)
        key = "initial_dependencies" if initial else "dependencies"
        updated = dataclasses.replace(unknown, **{key: tuple(sorted(vrs))})
        self.variables[unknown.vr] = updated
        return updated

    # ---- reading the table ---------------------------------------------------

    def __getitem__(self, name: str) -> Variable:
        # by a name -> position index (a plant table has thousands of variables and is looked up tens of
        # thousands of times per build); rebuilt whenever it does not match the list
        i = self._positions.get(name)
        if i is None or i >= len(self.variables) or self.variables[i].name != name:
            self._positions = {v.name: k for k, v in enumerate(self.variables)}
            i = self._positions.get(name)
            if i is None:
                raise KeyError(name)
        return self.variables[i]

    def vr(self, name: str) -> int:
        return self[name].vr

    @property
    def states(self) -> list[tuple[Variable, Variable]]:
        """(state, derivative) pairs in the order of the ME state vector."""
        return [(self.variables[d.derivative_of], d) for d in self.variables
                if d.derivative_of is not None]

    @property
    def fields(self) -> list[tuple[str, list[Variable]]]:
        """ModelData members backed by variables, with their elements, in VR order."""
        groups: dict[str, list[Variable]] = {}
        for v in self.variables:
            groups.setdefault(v.field, []).append(v)
        return list(groups.items())

    def family_size(self, field_name: str) -> int | None:
        return self._field_sizes[field_name]

    def has_input_derivatives(self, v: Variable) -> bool:
        return (self.max_input_derivative_order > 0 and v.causality == "input"
                and v.type == "Real" and v.variability == "continuous")

    @property
    def initial_unknowns(self) -> list[Variable]:
        """ModelStructure's initial unknowns, by value reference: calculated outputs and calculated
        parameters, and states or derivatives without a start value."""
        state_vrs = self._state_vrs()
        return [v for v in self.variables if self._is_initial_unknown(v, state_vrs)]

    def _state_vrs(self) -> frozenset[int]:
        """The states' value references (declared with their derivatives, never changed afterwards: kept
        while no variable is added; depends() runs once per unknown of a table of thousands)."""
        if self._states_for is None or self._states_for[0] != len(self.variables):
            self._states_for = (len(self.variables), frozenset(
                d.derivative_of for d in self.variables if d.derivative_of is not None))
        return self._states_for[1]

    @staticmethod
    def _is_initial_unknown(v: Variable, state_vrs: frozenset[int]) -> bool:
        if v.initial != "calculated":
            return False
        return v.causality in ("output", "calculatedParameter") or v.vr in state_vrs or v.derivative_of is not None

    @property
    def units(self) -> list[str]:
        return sorted({v.unit for v in self.variables if v.unit})

    @property
    def instantiation_token(self) -> str:
        """A GUID derived from the whole table.

        The same table always gives the same token and any change gives a new
        one, so a binary or serialized FMU state that does not belong to this
        description is rejected at instantiation or deserialization.
        """
        key = repr((self.model_identifier, self.variables, self.internals, self.model_exchange,
                    self.max_output_derivative_order, self.max_input_derivative_order, self.input_events,
                    self.time_events))
        return "{" + str(uuid.UUID(hashlib.sha256(key.encode()).hexdigest()[:32])) + "}"

    # ---- internals -----------------------------------------------------------

    def _claim_field(self, name: str) -> None:
        if not _C_IDENTIFIER.match(name) or name in _C_RESERVED:
            raise ValueError(f"{name!r} cannot be a C member name")
        if name in self._field_sizes:
            raise ValueError(f"the C member {name!r} is already taken")

    def _add_elements(self, field_name, elements, *, causality, variability, type="Real",
                      min=None, max=None, unit=None, description="", derivative_of=None, display_unit=None,
                      nominal=None):
        self._claim_field(field_name)
        if unit is not None:
            units.unit(unit)  # every unit has base units (and so a <BaseUnit>) by construction
        try:
            units.check_display_unit(unit, display_unit)
        except ValueError as e:
            raise ValueError(f"{field_name}: {e}") from None
        if type not in TYPES:
            raise ValueError(f"{field_name}: type must be one of {TYPES}")
        if type != "Real" and variability == "continuous":
            raise ValueError(f"{field_name}: {type} variables cannot be continuous")
        if type == "Boolean" and (min is not None or max is not None):
            raise ValueError(f"{field_name}: Boolean variables have no min/max")
        if type != "Real" and unit is not None:
            raise ValueError(f"{field_name}: only Real variables have units")
        if min is not None and max is not None and not min <= max:
            raise ValueError(f"{field_name}: min {min} > max {max}")
        if nominal is not None and (type != "Real" or not (math.isfinite(nominal) and nominal > 0)):
            raise ValueError(f"{field_name}: nominal {nominal!r} must be a finite number > 0 of a Real variable")
        names = [name for name, _, _ in elements]
        taken = {v.name for v in self.variables}.intersection(names)
        if taken:
            raise ValueError(f"variable {sorted(taken)[0]!r} is already declared")
        added = []
        for i, (name, index, start) in enumerate(elements):
            start = _check_value(name, type, start, min, max)
            v = Variable(name=name, vr=len(self.variables), causality=causality,
                         variability=variability, type=type, start=start, min=min, max=max,
                         unit=unit, description=description, field=field_name, index=index,
                         derivative_of=None if derivative_of is None else derivative_of[i],
                         display_unit=display_unit, nominal=None if nominal is None else float(nominal))
            if causality != "independent" and (causality, variability, v.initial) not in _LEGAL:
                hint = " (parameters and inputs need a start value)" if start is None else ""
                raise ValueError(f"{name}: causality={causality!r}, variability={variability!r}, "
                                 f"initial={v.initial!r} is not allowed{hint}")
            self.variables.append(v)
            added.append(v)
        self._field_sizes[field_name] = None if elements[0][1] is None else len(elements)
        return added


def _default_variability(causality: str, type: str) -> str:
    if causality in ("parameter", "calculatedParameter"):
        return "fixed"
    return "continuous" if type == "Real" else "discrete"


def _check_value(name, type, value, lo, hi):
    """Normalize a start value to the Python type of its FMI type and check it."""
    if value is None:
        return None
    if type == "Boolean":
        if not isinstance(value, bool):
            raise ValueError(f"{name}: Boolean start value must be True or False")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: start value {value!r} is not a number")
    if type == "Integer":
        if value != int(value):
            raise ValueError(f"{name}: Integer start value {value!r} is not an integer")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{name}: start value must be finite")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ValueError(f"{name}: start value {value} is outside [{lo}, {hi}]")
    return value

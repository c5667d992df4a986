"""Argument checks shared by every layer (after scipy.integrate._ivp.common).

Each check returns the value converted (float or int) or raises
:class:`~common.errors.InputError` with a one-line message naming the
parameter, the value and the rule.
"""
from __future__ import annotations

import math
import numbers
from fractions import Fraction

from .errors import InputError

#: The one limit on series terms (N) and generating-function orders (k):
#: past it the exact route takes minutes and float64 values underflow anyway.
MAX_TERMS = 200

#: Physically sensible ranges (low, high, unit) of the model's numbers, checked before any work:
#: a lab beam is millimetres to metres long; beyond these the float64 plan, its peaks and the plant
#: over- or underflow (m = 1e300, L = 1e-300), or an exact 1e400 computes for minutes. rho and EI
#: are checked at every point of [0, L]; start and end on [0, T].
RANGES = {
    "beam.L": (1e-3, 1e2, "m"),
    "beam.m": (0.0, 1e4, "kg"),
    "beam.J": (0.0, 1e3, "kg m^2"),
    "beam.rho": (1e-6, 1e5, "kg/m"),
    "beam.EI": (1e-6, 1e10, "N m^2"),
    # the beam's frequency scale, at every x: its modes are multiples of it (a 1 mm steel wire at
    # 1e14 rad/s overflows the plant's float64 matrices)
    "beam.sqrt(EI/(rho L^4))": (1e-3, 1e6, "rad/s"),
    "transfer.T": (1e-2, 1e3, "s"),
    "transfer.start": (-1e3, 1e3, "m"),
    "transfer.end": (-1e3, 1e3, "m"),
}


def range_rule(name: str) -> str:
    """The rule of RANGES[name] as the messages state it."""
    low, high, unit = RANGES[name]
    return f"must be in [{low:g}, {high:g}] {unit}"


def physical(name: str, value, error: type[InputError] = InputError, shown=None) -> float:
    """``value`` as a float within RANGES[name], compared exactly (an exact 1e400 is refused, not
    rounded to inf); ``shown`` is what the message quotes (default ``value``)."""
    low, high, _ = RANGES[name]
    try:
        exact = None if isinstance(value, bool) else Fraction(value)
    except (TypeError, ValueError, OverflowError, ArithmeticError):  # inf, nan, not a number
        exact = None
    if exact is None or not Fraction(repr(low)) <= exact <= Fraction(repr(high)):  # 0.001 as a decimal
        _fail(name, value if shown is None else shown, range_rule(name), error)
    return float(exact)


def _fail(name: str, value, rule: str, error: type[InputError]):
    raise error(f"{name} = {value!r}: {rule}")


def _real(name: str, value, rule: str, error: type[InputError]) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        _fail(name, value, rule, error)
    number = float(value)
    if not math.isfinite(number):
        _fail(name, value, rule, error)
    return number


def finite(name: str, value, error: type[InputError] = InputError, rule: str = "must be a finite number") -> float:
    """``value`` as a float; it must be a finite real number (``rule``: the message's words for it)."""
    return _real(name, value, rule, error)


def positive(name: str, value, error: type[InputError] = InputError, unit: str = "") -> float:
    """``value`` as a float; it must be a finite number > 0."""
    rule = "must be a finite number > 0" + (f" ({unit})" if unit else "")
    number = _real(name, value, rule, error)
    if number <= 0:
        _fail(name, value, rule, error)
    return number


def in_range(name: str, value, low: float, high: float, error: type[InputError] = InputError,
             *, open_low: bool = False, open_high: bool = False) -> float:
    """``value`` as a float in [low, high] (``open_low``/``open_high`` exclude the ends)."""
    rule = f"must be a finite number in {'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
    number = _real(name, value, rule, error)
    if number < low or number > high or (open_low and number == low) or (open_high and number == high):
        _fail(name, value, rule, error)
    return number


def whole_number(name: str, value, low: int, high: int | None = None,
                 error: type[InputError] = InputError, rule: str | None = None) -> int:
    """``value`` as an int in [low, high] (``high=None``: no upper bound); bools and floats are refused
    (``rule``: the message's words for it, default "must be a whole number in [low, high]")."""
    if rule is None:
        rule = f"must be a whole number in [{low}, {high}]" if high is not None else f"must be a whole number >= {low}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        _fail(name, value, rule, error)
    if value < low or (high is not None and value > high):
        _fail(name, value, rule, error)
    return int(value)


def terms(name: str, value, error: type[InputError] = InputError) -> int:
    """A number of series terms or an order k: a whole number in [0, MAX_TERMS]."""
    return whole_number(name, value, 0, MAX_TERMS, error=error)

"""Beam description: L, m, J, rho(x), EI(x), validated once, exact where possible.

A profile (rho or EI) may be a number, a string such as ``"0.11*(1+3*x)"``, a
sympy expression in ``x``, or a Python callable (a tabulated or measured
profile). Strings are parsed by the safe expression language of
``symbolic.expressions`` (never evaluated as Python). Numbers and decimal
strings are kept as exact rationals: ``"0.11"``
is 11/100, and a Python float is taken at its shortest decimal representation
(``0.11`` -> 11/100), because the closed-form generating functions are computed
in exact rational arithmetic.
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

import numpy as np
import sympy as sp

from flatbeam.common.checks import RANGES, physical, range_rule
from flatbeam.common.errors import BeamError

from .expressions import check_analytic, parse_expression, parse_number

x = sp.Symbol("x", real=True)

BEAM_KEYS = ("L", "m", "J", "rho", "EI", "segment", "mass", "table")


def _field_error(field: str, value: Any, allowed: str) -> BeamError:
    return BeamError(f"beam.{field} = {value!r}: {allowed}")


def exact_number(value: Any, field: str) -> sp.Expr:
    """An exact number from an int, float, Fraction, decimal string or sympy number.

    Strings go through the safe expression language (symbolic.expressions): "0.11" is 11/100,
    "1/3" and "2*pi" are allowed, anything that is not a constant expression is refused."""
    if isinstance(value, bool):
        raise _field_error(field, value, "must be a number (int, float, decimal string)")
    if isinstance(value, float):
        if not math.isfinite(value):
            raise _field_error(field, value, "must be a finite number")
        return sp.Rational(repr(value))
    if isinstance(value, (int, Fraction)):
        return sp.Rational(value)
    if isinstance(value, str):
        expr = parse_number(value, f"beam.{field}", BeamError)
    elif isinstance(value, sp.Basic):
        expr = sp.nsimplify(value, rational=True) if value.is_Float else value
    else:
        raise _field_error(field, value, "must be a number (int, float, decimal string)")
    if not (expr.is_number and expr.is_real and expr.is_finite):
        raise _field_error(field, value, "must be a finite real number")
    return sp.Rational(expr) if expr.is_Rational else expr


def _in_range(name: str, value: sp.Expr, raw: Any) -> sp.Expr:
    """L, m, J within common.checks.RANGES, compared exactly (an irrational one to 30 digits)."""
    exact = value if value.is_Rational else sp.Rational(str(sp.N(value, 30)))
    physical(f"beam.{name}", exact, BeamError, shown=raw)
    return value


class Profile:
    """One coefficient profile: an exact sympy expression in the global x, or a callable.

    ``field`` names it in messages (``beam.<field>``), ``kind`` ("rho" or "EI") is the range of
    ``common.checks.RANGES`` that applies (``segment[2].EI`` is of kind "EI")."""

    def __init__(self, value: Any, field: str, kind: str | None = None):
        self.field = field
        self.kind = kind or field.rsplit(".", 1)[-1]
        self.expr: sp.Expr | None = None
        self.callable: Callable | None = None
        self._mp_func: Callable | None = None
        if callable(value) and not isinstance(value, sp.Basic):
            self.callable = value
            self._numeric = self._wrap_callable(value)
            return
        if isinstance(value, (int, float, Fraction)) and not isinstance(value, bool):
            expr = exact_number(value, field)
        elif isinstance(value, str):
            expr = self._parse(value)
        elif isinstance(value, sp.Basic):
            expr = value.xreplace({s: x for s in value.free_symbols if s.name == "x"})
            expr = sp.nsimplify(expr, rational=True) if expr.has(sp.Float) else expr
            check_analytic(expr, f"beam.{field}", BeamError)
        else:
            raise _field_error(field, value, "must be a number, a string in x, a sympy expression or a callable")
        others = {s for s in expr.free_symbols if s != x}
        if others:
            names = ", ".join(sorted(s.name for s in others))
            raise _field_error(field, str(value), f"may depend on x only, found {names}")
        self.expr = expr
        self._numeric = sp.lambdify(x, self.expr, modules="numpy")

    def _parse(self, text: str) -> sp.Expr:
        """The safe expression language: an ast walk, never eval/sympify (symbolic.expressions)."""
        return parse_expression(text, x, f"beam.{self.field}", BeamError)

    def _wrap_callable(self, func: Callable) -> Callable:
        def evaluate(xs):
            xs = np.asarray(xs, dtype=float)
            try:
                out = np.asarray(func(xs), dtype=float)
                if out.shape != xs.shape:
                    out = np.broadcast_to(out, xs.shape).copy()
            except (TypeError, ValueError):
                out = np.array([float(func(float(v))) for v in xs.ravel()]).reshape(xs.shape)
            return out

        return evaluate

    @property
    def is_polynomial(self) -> bool:
        return self.expr is not None and self.expr.is_polynomial(x)

    def poly(self) -> sp.Poly:
        return sp.Poly(self.expr, x, domain="QQ")

    def mp(self, value):
        """The value at one point in mpmath (the callable's own value for a callable profile)."""
        if self.expr is None:
            return self.callable(value)
        if self._mp_func is None:
            self._mp_func = sp.lambdify(x, self.expr, modules="mpmath")
        return self._mp_func(value)

    def __call__(self, xs) -> np.ndarray:
        """Float64 values on an array of x."""
        xs = np.asarray(xs, dtype=float)
        return np.broadcast_to(np.asarray(self._numeric(xs), dtype=float), xs.shape).copy()

    def __eq__(self, other) -> bool:
        if not isinstance(other, Profile):
            return NotImplemented
        if self.expr is not None or other.expr is not None:
            return self.expr == other.expr
        return self.callable is other.callable

    def __hash__(self) -> int:
        return hash(self.expr) if self.expr is not None else id(self.callable)

    def __repr__(self) -> str:
        return str(self.expr) if self.expr is not None else f"<callable {getattr(self.callable, '__name__', '?')}>"


class PiecewiseProfile(Profile):
    """The profile of a segmented beam: segment i's profile on [start_i, end_i), the last one up to L.

    At a boundary it takes the clamp-side segment's value (x >= boundary). Numeric only (``expr`` is
    None): the routes that need exact profiles work per segment (``Beam.segments``)."""

    def __init__(self, segments: tuple["Segment", ...], kind: str):
        self.field = self.kind = kind
        self.expr = None
        self.pieces = tuple(getattr(s, kind) for s in segments)
        self.bounds = tuple((s.start, s.end) for s in segments)
        self._starts = np.array([float(s.start) for s in segments])
        self.callable = self._evaluate
        self._numeric = self._evaluate
        self._mp_func = None

    def _index(self, xs: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self._starts, xs, side="right") - 1, 0, len(self.pieces) - 1)

    def _evaluate(self, xs):
        if np.ndim(xs) == 0 and not isinstance(xs, np.ndarray):  # one point, possibly an mpmath number
            return self.pieces[int(self._index(np.array([float(xs)]))[0])].mp(xs)
        xs = np.asarray(xs, dtype=float)
        index = self._index(xs)
        out = np.empty(xs.shape)
        for i in np.unique(index):
            out[index == i] = self.pieces[i](xs[index == i])
        return out

    def __call__(self, xs) -> np.ndarray:
        return self._evaluate(np.asarray(xs, dtype=float))

    def __eq__(self, other) -> bool:
        if not isinstance(other, PiecewiseProfile):
            return NotImplemented
        return self.pieces == other.pieces and self.bounds == other.bounds

    def __hash__(self) -> int:
        return hash((self.pieces, self.bounds))

    def __repr__(self) -> str:
        return " | ".join(f"{p} on [{a}, {b}]" for p, (a, b) in zip(self.pieces, self.bounds))


def _rational(value: Any, field: str) -> sp.Rational:
    """An exact rational position (a boundary or an attachment point)."""
    exact = exact_number(value, field)
    if not exact.is_Rational:
        raise _field_error(field, value, "must be a rational number (a decimal such as 0.25 or a fraction such as 1/3)")
    return exact


def _num(value: sp.Rational) -> str:
    """An exact position as a message shows it: a decimal when it is one (9/20 is 0.45), else p/q."""
    q = int(value.q)
    while q % 2 == 0:
        q //= 2
    while q % 5 == 0:
        q //= 5
    return f"{float(value):.15g}" if q == 1 else str(value)


def _position_error(field: str, value: sp.Rational, allowed: str) -> BeamError:
    """A computed position (an exact rational) in a message: as a decimal where it is one."""
    return BeamError(f"beam.{field} = {_num(value)}: {allowed}")


def _grid(a: sp.Rational, b: sp.Rational, points: int = 2001) -> np.ndarray:
    """Check points on [a, b]."""
    return np.linspace(float(a), float(b), points)


#: check points of one segment's profiles (a profile table has up to MAX_TABLE_ROWS segments)
SEGMENT_POINTS = 257


@dataclass(frozen=True)
class Segment:
    """One piece of a beam: ρ and EI on [start, end], analytic there, expressions in the GLOBAL x.

    ``x`` is the beam's coordinate (0 at the tip, L at the clamp) in every segment, so a profile
    reads the same in a segment as it would for the whole beam. The profiles are checked on the
    segment only (strictly positive, no pole, within RANGES): a profile may be out of range
    outside its own segment.

    Parameters
    ----------
    start, end : str, int, float or sympy.Rational
        The segment's ends in m, exact rationals with 0 <= start < end.
    rho, EI : str, number, sympy expression, callable or Profile
        Mass per length (kg/m) and bending stiffness (N m²) on the segment, as for :class:`Beam`.
    label : str
        How messages name the segment (``"segment[2]"``: ``beam.segment[2].EI = ...``); not compared.
    """

    start: Any
    end: Any
    rho: Any
    EI: Any
    label: str = field(default="segment", compare=False, repr=False)

    def __post_init__(self):
        prefix = f"{self.label}." if self.label else ""
        start = _rational(self.start, f"{prefix}start")
        end = _rational(self.end, f"{prefix}end")
        if start < 0:
            raise _field_error(f"{prefix}start", self.start, "must be >= 0 (x = 0 is the tip)")
        if end <= start:
            raise _field_error(f"{prefix}end", self.end, f"must be > start = {_num(start)} (a segment of zero or "
                               "negative length)")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        whole = "[0, L] = " if not self.label else ""  # the one segment of a plain beam
        domain = f"{whole}[{_num(start)}, {_num(end)}]"
        points = 2001 if not self.label else SEGMENT_POINTS
        for kind in ("rho", "EI"):
            raw = getattr(self, kind)
            profile = raw if isinstance(raw, Profile) else Profile(raw, f"{prefix}{kind}", kind)
            _check_positive(profile, raw, start, end, domain, points)  # on this segment, also for a Profile
            _check_poles(profile, raw, start, end, domain)
            _check_magnitude(profile, raw, start, end, domain, points)
            object.__setattr__(self, kind, profile)

    @property
    def length(self) -> sp.Rational:
        return self.end - self.start


def _check_poles(profile: Profile, raw: Any, a, b, domain: str) -> None:
    """A rational profile has no pole in [a, b] (exactly, Sturm): a grid can step over one."""
    if profile.expr is None or profile.is_polynomial or not profile.expr.is_rational_function(x):
        return
    den = sp.Poly(sp.fraction(sp.together(profile.expr))[1], x, domain="QQ")
    if den.count_roots(a, b) > 0:
        (p, _), _ = den.intervals(inf=a, sup=b, eps=sp.Rational(1, 10**6))[0]
        raise _field_error(profile.field, str(raw), f"has a pole at x = {float(p):.6g} in {domain}; "
                           f"it must be finite on {domain}")


def _check_magnitude(profile: Profile, raw: Any, a, b, domain: str, points: int) -> None:
    """Values within RANGES on a grid of [a, b] (checked before any work: 1e400 would overflow)."""
    low, high, _ = RANGES[f"beam.{profile.kind}"]
    xs = _grid(a, b, points)
    with np.errstate(all="ignore"):
        try:
            vals = profile(xs)
        except OverflowError:  # an exact number beyond float64 (1e400)
            vals = None
    rule = f"values on {domain.split(' = ')[0]} {range_rule('beam.' + profile.kind)}"
    if vals is None:
        raise _field_error(profile.field, str(raw), f"{rule} (a value beyond the float64 range)")
    bad = ~((vals >= low) & (vals <= high))
    if bad.any():
        i = int(np.argmax(bad))
        raise _field_error(profile.field, str(raw), f"{rule} (value {vals[i]:.3g} at x = {xs[i]:.4g})")


def _check_positive(profile: Profile, raw: Any, a, b, domain: str, points: int) -> None:
    """Strictly positive on [a, b]: exactly (Sturm) for polynomials, on a dense grid otherwise."""
    if profile.is_polynomial:
        poly = profile.poly()
        if poly.eval(a) <= 0 or poly.count_roots(a, b) > 0:
            raise _field_error(profile.field, str(raw), f"must be strictly positive on {domain}")
        return
    xs = _grid(a, b, points)
    with np.errstate(all="ignore"):
        try:
            vals = profile(xs)
        except Exception as exc:  # a user callable may raise anything
            raise _field_error(profile.field, raw, f"could not be evaluated on {domain}: {exc}") from exc
    if not np.all(np.isfinite(vals)):
        raise _field_error(profile.field, str(raw), f"must be finite and real on {domain}")
    if vals.min() <= 0:
        where = xs[np.argmin(vals)]
        raise _field_error(profile.field, str(raw),
                           f"must be strictly positive on {domain} (value {vals.min():.3g} at x = {where:.4g})")


@dataclass(frozen=True)
class Attachment:
    """A point mass m and rotary inertia J fixed to the beam at x = at (a sensor, a cable carrier).

    The tip mass is not an attachment: it is ``Beam.m``, ``Beam.J`` (the case at = 0).

    Parameters
    ----------
    at : str, int, float or sympy.Rational
        Position in m, an exact rational with 0 < at < L (checked by :class:`Beam`).
    m : str, int, float or sympy number
        Mass in kg (>= 0, the range of ``beam.m``).
    J : str, int, float or sympy number
        Rotary inertia in kg m² (>= 0, the range of ``beam.J``).
    label : str
        How messages name it (``"mass[1]"``); not compared.
    """

    at: Any
    m: Any = 0
    J: Any = 0
    label: str = field(default="mass", compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "at", _rational(self.at, f"{self.label}.at"))
        for key in ("m", "J"):
            raw = getattr(self, key)
            value = exact_number(raw, f"{self.label}.{key}")
            low, high, _ = RANGES[f"beam.{key}"]
            exact = value if value.is_Rational else sp.Rational(str(sp.N(value, 30)))
            if not sp.Rational(repr(low)) <= exact <= sp.Rational(repr(high)):
                raise _field_error(f"{self.label}.{key}", raw, range_rule(f"beam.{key}"))
            object.__setattr__(self, key, value)


SEGMENT_KEYS = ("length", "end", "rho", "EI")
MASS_KEYS = ("at", "m", "J")
#: rows of a profile table: each pair of rows is a segment, and each segment costs its own checks
MAX_TABLE_ROWS = 1000

_EXPERIMENT_RHO = "0.11*(1+3*x)"
_EXPERIMENT_EI = "0.297*(1+3*x)"


def _segment_from_mapping(item: Mapping, i: int, start: sp.Rational) -> Segment:
    label = f"segment[{i}]"
    unknown = sorted(set(item) - set(SEGMENT_KEYS))
    if unknown:
        raise BeamError(f"beam.{label} has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(SEGMENT_KEYS)}")
    if ("length" in item) == ("end" in item):
        raise BeamError(f"beam.{label}: give exactly one of length and end (it has "
                        f"{'both' if 'length' in item else 'neither'})")
    for key in ("rho", "EI"):
        if key not in item:
            raise BeamError(f"beam.{label}: missing key {key!r}; a segment needs length (or end), rho and EI")
    if "length" in item:
        length = _rational(item["length"], f"{label}.length")
        if length <= 0:
            raise _field_error(f"{label}.length", item["length"], "must be > 0 (a segment of zero length)")
        end = start + length
    else:
        end = _rational(item["end"], f"{label}.end")
        if end <= start:
            raise _field_error(f"{label}.end", item["end"], f"must be > {_num(start)}, where the previous segment ends "
                               "(segments overlap or have zero length)")
    return Segment(start, end, item["rho"], item["EI"], label=label)


def _segments(items: Any, L: sp.Rational | None) -> tuple[Segment, ...]:
    """A contiguous cover of [0, L] from the tip (L None: wherever the last segment ends)."""
    if isinstance(items, (str, bytes, Mapping)) or not isinstance(items, Sequence):
        raise _field_error("segment", items, "must be a list of segments ([[beam.segment]] tables)")
    if not items:
        raise BeamError("beam.segment: an empty list; give at least one [[beam.segment]]")
    out, pos = [], sp.Integer(0)
    for i, item in enumerate(items, 1):
        if isinstance(item, Segment):
            seg = item
        elif isinstance(item, Mapping):
            seg = _segment_from_mapping(item, i, pos)
        else:
            raise _field_error(f"segment[{i}]", item, "must be a table with length (or end), rho and EI")
        if seg.start != pos:
            what = ("overlaps the previous one" if seg.start < pos
                    else f"leaves a gap from {_num(pos)} to {_num(seg.start)}")
            raise _position_error(f"segment[{i}].start", seg.start,
                                  f"must be {_num(pos)}, where the previous segment ends (segment {i} {what})")
        if L is not None and seg.end > L:
            raise _position_error(f"segment[{i}].end", seg.end, f"beyond the clamp at beam.L = {_num(L)} "
                               "(the segments are longer than the beam)")
        out.append(seg)
        pos = seg.end
    if L is not None and pos != L:
        raise _position_error(f"segment[{len(out)}].end", pos, f"the segments must cover [0, L] = [0, {_num(L)}] "
                           f"(missing from {_num(pos)} to {_num(L)})")
    return tuple(out)


def _attachments(items: Any, L: sp.Rational) -> tuple[Attachment, ...]:
    """Attachments inside (0, L), one per point, sorted from the tip."""
    if isinstance(items, (str, bytes, Mapping)) or not isinstance(items, Sequence):
        raise _field_error("mass", items, "must be a list of attachments ([[beam.mass]] tables)")
    out = []
    for i, item in enumerate(items, 1):
        label = f"mass[{i}]"
        if isinstance(item, Mapping):
            unknown = sorted(set(item) - set(MASS_KEYS))
            if unknown:
                raise BeamError(f"beam.{label} has unknown key(s) {', '.join(unknown)}; "
                                f"allowed: {', '.join(MASS_KEYS)}")
            if "at" not in item:
                raise BeamError(f"beam.{label}: missing key 'at' (the attachment's position in m)")
            item = Attachment(label=label, **item)
        elif not isinstance(item, Attachment):
            raise _field_error(label, item, "must be a table with at, m and J")
        if not 0 < item.at < L:
            raise _position_error(f"{label}.at", item.at, f"must be inside the beam, in (0, L) = (0, {_num(L)}) "
                               "(the tip mass is beam.m, beam.J; the clamp carries no mass)")
        out.append(item)
    positions = [a.at for a in out]
    if len(set(positions)) != len(positions):
        dup = next(p for p in positions if positions.count(p) > 1)
        raise _position_error("mass.at", dup, "two attachments at one point; give one with their summed m and J")
    return tuple(sorted(out, key=lambda a: a.at))


@dataclass(frozen=True, eq=False)
class Beam:
    """A validated non-uniform beam with a tip mass (m, J) at x = 0, clamped to the cart at x = L.

    Every number is read exactly (``"0.11"`` is 11/100) and checked against its physical range before
    any work (docs: Commands, config files and errors); ρ and EI must be analytic, strictly positive
    and finite on [0, L] -- or on each segment of a segmented beam, whose profiles may jump at the
    segment boundaries. The defaults are the paper's experiment (``Beam.experiment()``). Immutable:
    a beam is a value.

    Parameters
    ----------
    L : str, int, float or sympy.Rational
        Length in m, a rational number (a decimal or a fraction such as ``"1/3"``).
    m : str, int, float or sympy number
        Tip mass at x = 0 in kg.
    J : str, int, float or sympy number
        Tip rotary inertia at x = 0 in kg m².
    rho : str, number, sympy expression or callable, optional
        Mass per length ρ(x) in kg/m: an expression in ``x`` (a string is parsed by the safe
        expression language of ``flatbeam.symbolic.expressions``, never evaluated as Python), a
        constant, or a callable of an array of x (then only the numeric routes apply). None: the
        experiment's ``0.11*(1+3*x)``. Not with ``segments``.
    EI : str, number, sympy expression or callable, optional
        Bending stiffness EI(x) in N m², given as ``rho`` is (None: ``0.297*(1+3*x)``).
    segments : sequence of Segment or of mappings, optional
        The beam in pieces from the tip: each a :class:`Segment` or a mapping with ``length`` (or
        ``end``), ``rho`` and ``EI`` (expressions in the global x). They must cover [0, L] without
        gap or overlap. None: one segment [0, L] with ``rho`` and ``EI``.
    masses : sequence of Attachment or of mappings, optional
        Point masses and rotary inertias inside the beam (mappings with ``at``, ``m``, ``J``).

    Raises
    ------
    flatbeam.InputError
        A value out of range, a profile that is not positive or has a pole on [0, L] (or its
        segment), segments that overlap or leave a gap, an attachment outside (0, L), or an
        expression the parser refuses.
    """

    L: sp.Rational
    m: sp.Rational
    J: sp.Rational
    rho: Profile
    EI: Profile
    segments: tuple[Segment, ...]
    masses: tuple[Attachment, ...]

    def __init__(self, L: Any = "0.5", m: Any = "0.402", J: Any = "1.9e-4", rho: Any = None, EI: Any = None,
                 segments: Sequence | None = None, masses: Sequence = ()):
        L_, m_, J_ = (_in_range(name, exact_number(raw, name), raw) for name, raw in (("L", L), ("m", m), ("J", J)))
        if not L_.is_Rational:  # the exact routes (Sturm, closed forms) integrate up to x = L in QQ
            raise _field_error("L", L, "must be a rational number (a decimal such as 0.5 or a fraction such as 1/3)")
        object.__setattr__(self, "L", L_)
        object.__setattr__(self, "m", m_)
        object.__setattr__(self, "J", J_)
        if segments is None:
            whole = Segment(0, L_, _EXPERIMENT_RHO if rho is None else rho, _EXPERIMENT_EI if EI is None else EI,
                            label="")
            segs = (whole,)
        else:
            if rho is not None or EI is not None:
                raise BeamError("beam.rho, beam.EI and beam.segment: give the profiles for the whole beam or per "
                                "segment, not both")
            segs = _segments(segments, L_)
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "masses", _attachments(masses, L_))
        for kind in ("rho", "EI"):
            profile = getattr(segs[0], kind) if len(segs) == 1 else PiecewiseProfile(segs, kind)
            object.__setattr__(self, kind, profile)
        self._check_frequency_scale()

    def _check_frequency_scale(self) -> None:
        """sqrt(EI/(rho L^4)) within RANGES at every x of a grid: each of rho, EI in range can still
        make a beam whose modes overflow float64 (a 1 mm beam of EI 1e10 and rho 1e-6)."""
        name = "beam.sqrt(EI/(rho L^4))"
        low, high, _ = RANGES[name]
        for seg in self.segments:  # each segment's own values, the tip side of a jump included
            xs = _grid(seg.start, seg.end, 2001 if len(self.segments) == 1 else SEGMENT_POINTS)
            with np.errstate(all="ignore"):
                scale = np.sqrt(seg.EI(xs) / (seg.rho(xs) * float(self.L) ** 4))
            bad = ~((scale >= low) & (scale <= high))
            if bad.any():
                i = int(np.argmax(bad))
                raise BeamError(f"{name} = {scale[i]:.3g} at x = {xs[i]:.4g} (rho = {seg.rho}, EI = {seg.EI}, "
                                f"L = {self.L}): {range_rule(name)}, the beam's frequency scale")

    # numeric access used by the plant and the planner
    def rho_at(self, xs) -> np.ndarray:
        """ρ at float xs; at a segment boundary the clamp-side segment's value (x >= boundary)."""
        return self.rho(xs)

    def EI_at(self, xs) -> np.ndarray:
        """EI at float xs; at a segment boundary the clamp-side segment's value (x >= boundary)."""
        return self.EI(xs)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Interior segment boundaries and attachment positions, sorted, in (0, L) (floats)."""
        points = {s.start for s in self.segments[1:]} | {a.at for a in self.masses}
        return tuple(float(p) for p in sorted(points))

    @property
    def is_segmented(self) -> bool:
        """More than one segment, or any attachment."""
        return len(self.segments) > 1 or bool(self.masses)

    def scaled(self, *, L: Any = 1, m: Any = 1, J: Any = 1, rho: Any = 1, EI: Any = 1,
               attached: Sequence | None = None) -> "Beam":
        """This beam with L, m, J multiplied and ρ, EI scaled by the given factors (1 = unchanged).

        Factors are read exactly (a float at its shortest decimal). A segmented beam's boundaries and
        attachment points move with L (each profile keeps its expression in x); ``attached`` gives the
        attachments' new (m, J) values in kg and kg m², one pair per attachment from the tip (None:
        unchanged)."""
        f = {name: exact_number(v, f"scale of {name}") for name, v in (("L", L), ("m", m), ("J", J), ("rho", rho),
                                                                          ("EI", EI))}

        def profile(p: Profile, factor):
            if factor == 1:
                return p.expr if p.expr is not None else p.callable
            if p.expr is not None:
                return factor * p.expr
            return lambda xs, _p=p, _f=float(factor): _f * _p(xs)

        common = dict(L=self.L * f["L"], m=self.m * f["m"], J=self.J * f["J"])
        if not self.is_segmented:
            return Beam(**common, rho=profile(self.rho, f["rho"]), EI=profile(self.EI, f["EI"]))
        segments = [Segment(s.start * f["L"], s.end * f["L"], profile(s.rho, f["rho"]), profile(s.EI, f["EI"]),
                            label=s.label) for s in self.segments]
        pairs = [(a.m, a.J) for a in self.masses] if attached is None else list(attached)
        if len(pairs) != len(self.masses):
            raise BeamError(f"attached: {len(pairs)} (m, J) pair(s) for {len(self.masses)} attachment(s)")
        masses = [Attachment(a.at * f["L"], mj[0], mj[1], label=a.label) for a, mj in zip(self.masses, pairs)]
        return Beam(**common, segments=segments, masses=masses)

    @classmethod
    def experiment(cls) -> "Beam":
        """The paper's experimental beam (Section 5)."""
        return cls()

    @classmethod
    def from_mapping(cls, table: Mapping, base: str | Path | None = None) -> "Beam":
        """From a ``[beam]`` table: keys L, m, J, rho, EI, or ``segment`` (a list of tables with
        length or end, rho, EI) or ``table`` (a CSV file of x, rho, EI, relative to ``base``, the
        config file's folder; default the working folder), and ``mass`` (a list of tables with at,
        m, J). A missing key takes the experiment's value; with segments or a table, a missing L is
        where they end."""
        reject_unknown_keys(table, BEAM_KEYS, "beam", BeamError)
        kwargs = {k: v for k, v in table.items() if k in ("L", "m", "J", "rho", "EI")}
        segments = table.get("segment")
        if "table" in table:
            if segments is not None or "rho" in table or "EI" in table:
                raise BeamError(f"beam.table = {table['table']!r}: the profiles come from the table; give no "
                                "rho, EI or [[beam.segment]] beside it")
            segments = read_profile_table(table["table"], base)
            if "L" in kwargs and _rational(kwargs["L"], "L") != segments[-1].end:
                raise _table_error(table["table"], "", f"its last x = {_num(segments[-1].end)} must be beam.L = "
                                   f"{kwargs['L']!r} (the table spans the beam from the tip to the clamp)")
        if segments is not None:
            L = _in_range("L", _rational(kwargs["L"], "L"), kwargs["L"]) if "L" in kwargs else None
            segments = _segments(segments, L)
            kwargs.setdefault("L", segments[-1].end)
        return cls(segments=segments, masses=table.get("mass", ()), **kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Beam":
        """From the ``[beam]`` table of a TOML file; a missing table or key takes the experiment's value
        (the one defaults rule: see flatbeam.load_config); a profile table's path is
        relative to the file's folder. Only [beam] is checked here; ``flatbeam.read_config`` checks
        the whole file."""
        return cls.from_mapping(load_toml(path).get("beam", {}), base=Path(path).parent)

    def describe(self) -> str:
        if not self.is_segmented:
            return f"L={self.L}, m={self.m}, J={self.J}, rho(x)={self.rho}, EI(x)={self.EI}"
        parts = [f"L={self.L}, m={self.m}, J={self.J}"]
        parts += [f"segment [{s.start}, {s.end}]: rho(x)={s.rho}, EI(x)={s.EI}" for s in self.segments]
        parts += [f"mass at {a.at}: m={a.m}, J={a.J}" for a in self.masses]
        return "; ".join(parts)


def _table_error(shown: Any, where: str, rule: str) -> BeamError:
    return BeamError(f"beam.table = {shown!r}{where}: {rule}")


def _table_number(cell: str, shown: Any, where: str, name: str) -> sp.Rational:
    try:
        value = Fraction(cell.strip())
    except (ValueError, ZeroDivisionError):
        raise _table_error(shown, where, f"{name} = {cell.strip()!r} is not a finite decimal number") from None
    return sp.Rational(value.numerator, value.denominator)


def _table_rows(text: str, shown: Any) -> list[tuple[int, list[str]]]:
    """(line number, cells) of the data rows: blank lines and # comments skipped, an optional
    header x, rho, EI."""
    rows = []
    for number, cells in enumerate(csv.reader(io.StringIO(text)), 1):
        if not cells or not "".join(cells).strip() or cells[0].lstrip().startswith("#"):
            continue
        if not rows and [c.strip() for c in cells] == ["x", "rho", "EI"]:
            rows.append((number, None))  # the header: dropped below
            continue
        if len(cells) != 3:
            raise _table_error(shown, f" line {number}", f"{len(cells)} columns; each row must be x, rho, EI")
        rows.append((number, cells))
    return [(n, c) for n, c in rows if c is not None]


def read_profile_table(name: Any, base: str | Path | None = None) -> tuple[Segment, ...]:
    """The segments of a tabulated profile: a CSV file of x, rho, EI (an optional header row
    ``x,rho,EI``, # comments), x strictly increasing from 0 (the tip); piecewise linear between the
    samples, so each pair of rows is a segment with linear (exact) rho and EI.

    Parameters
    ----------
    name : str
        The file, relative to ``base`` unless absolute.
    base : str or pathlib.Path, optional
        The folder of the config file that names it (default the working folder).

    Returns
    -------
    tuple of Segment
        One per interval between samples.
    """
    if not isinstance(name, str) or not name:
        raise _field_error("table", name, "must be the name of a CSV file of x, rho, EI")
    path = Path(name) if Path(name).is_absolute() or base is None else Path(base) / name
    try:
        text = _read_config(path)
    except (FileNotFoundError, IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        why = {FileNotFoundError: "does not exist", IsADirectoryError: "is a folder, not a CSV file",
               PermissionError: "cannot be read (permission denied)", UnicodeDecodeError: "is not UTF-8 text"}
        raise _table_error(name, "", f"the file {str(path)!r} {why[type(exc)]}") from exc
    except BeamError as exc:
        raise _table_error(name, "", str(exc)) from exc
    rows = _table_rows(text, name)
    if len(rows) < 2:
        raise _table_error(name, "", f"{len(rows)} data row(s); a profile table needs at least two rows of x, rho, EI")
    if len(rows) > MAX_TABLE_ROWS:
        raise _table_error(name, "", f"{len(rows)} data rows; at most {MAX_TABLE_ROWS}")
    samples = []
    for number, cells in rows:
        where = f" line {number}"
        xv, *vals = (_table_number(c, name, where, key) for c, key in zip(cells, ("x", "rho", "EI")))
        for key, v in zip(("rho", "EI"), vals):
            low, high, _ = RANGES[f"beam.{key}"]
            if not sp.Rational(repr(low)) <= v <= sp.Rational(repr(high)):
                raise _table_error(name, where, f"{key} = {cells[1 if key == 'rho' else 2].strip()} "
                                   f"{range_rule('beam.' + key)}")
        if samples and xv <= samples[-1][0]:
            raise _table_error(name, where, f"x = {cells[0].strip()} after x = {_num(samples[-1][0])}; x must be "
                               "strictly increasing")
        if not samples and xv != 0:
            raise _table_error(name, where, f"first x = {cells[0].strip()}; the table starts at the tip, x = 0")
        samples.append((xv, *vals))
    segments = []
    for i, ((x0, r0, e0), (x1, r1, e1)) in enumerate(zip(samples, samples[1:]), 1):
        rho = r0 + (r1 - r0) / (x1 - x0) * (x - x0)
        EI = e0 + (e1 - e0) / (x1 - x0) * (x - x0)
        segments.append(Segment(x0, x1, sp.expand(rho), sp.expand(EI), label=f"table[{i}]"))
    return tuple(segments)


def reject_unknown_keys(table: dict, allowed: tuple[str, ...], section: str, error: type[Exception]) -> None:
    """A config table may hold only the allowed keys: a typo is an error, not a silent default."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise error(f"[{section}] has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}")


#: A config is a few lines; anything longer is not one (a config of /dev/zero never ends).
MAX_CONFIG_BYTES = 1 << 20


def _read_config(path: Path) -> str:
    """The text of a config file: a regular file of at most MAX_CONFIG_BYTES, UTF-8 without a BOM
    (TOML forbids one; tomllib would report it as "Invalid statement")."""
    if path.is_dir():
        raise IsADirectoryError(path)
    if path.exists() and not path.is_file():  # a device or a pipe: reading it may never end
        raise BeamError(f"config file {str(path)!r} is not a regular file")
    with path.open("rb") as fh:
        data = fh.read(MAX_CONFIG_BYTES + 1)
    if len(data) > MAX_CONFIG_BYTES:
        raise BeamError(f"config file {str(path)!r} is larger than {MAX_CONFIG_BYTES // 1024} KiB: not a config")
    if data.startswith(b"\xef\xbb\xbf"):
        raise BeamError(f"config file {str(path)!r} starts with a UTF-8 byte-order mark (BOM), which TOML does "
                        "not allow: save it as UTF-8 without BOM")
    return data.decode("utf-8")


def load_toml(path: str | Path, tables: tuple[str, ...] | None = None, arrays: tuple[str, ...] = ()) -> dict:
    """A config file's tables; its shape is checked as strictly as its values: a key outside any
    table or a table not in ``tables`` is an error naming it and the allowed names.

    The list of a config's tables belongs to the layer that knows them all
    (``flatbeam.integration.config.CONFIG_TABLES``); without ``tables`` every top-level key must be
    a table or an array of tables, whatever its name (a reader of one table checks only its own). With
    ``tables``, only the names in ``arrays`` may be arrays of tables (``[[name]]``), checked by their reader."""
    path = Path(path)
    try:
        text = _read_config(path)
    except FileNotFoundError as exc:
        raise BeamError(f"config file {str(path)!r} does not exist") from exc
    except IsADirectoryError as exc:
        raise BeamError(f"config file {str(path)!r} is a folder, not a TOML file") from exc
    except PermissionError as exc:
        raise BeamError(f"config file {str(path)!r} cannot be read (permission denied)") from exc
    except UnicodeDecodeError as exc:
        raise BeamError(f"config file {str(path)!r} is not UTF-8 text") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise BeamError(f"config file {str(path)!r} is not valid TOML: {exc}") from exc
    allowed = ", ".join(f"[{t}]" for t in tables) if tables is not None else "any"
    for key, value in data.items():
        is_array = isinstance(value, list) and all(isinstance(v, dict) for v in value)
        if is_array and (tables is None or (key in arrays and key in tables)):
            continue
        if not isinstance(value, dict):
            raise BeamError(f"config file {str(path)!r}: key {key!r} is outside any table; "
                            f"allowed tables: {allowed}")
        if tables is not None and key not in tables:
            raise BeamError(f"config file {str(path)!r}: unknown table [{key}]; allowed tables: {allowed}")
    return data

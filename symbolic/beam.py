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

import math
import tomllib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

import numpy as np
import sympy as sp

from flatbeam.common.checks import RANGES, physical, range_rule
from flatbeam.common.errors import BeamError

from .expressions import check_analytic, parse_expression, parse_number

x = sp.Symbol("x", real=True)

BEAM_KEYS = ("L", "m", "J", "rho", "EI")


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
    """One coefficient profile on [0, L]: an exact sympy expression in x, or a callable."""

    def __init__(self, value: Any, field: str):
        self.field = field
        self.expr: sp.Expr | None = None
        self.callable: Callable | None = None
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

    def __call__(self, xs) -> np.ndarray:
        """Float64 values on an array of x."""
        xs = np.asarray(xs, dtype=float)
        return np.broadcast_to(np.asarray(self._numeric(xs), dtype=float), xs.shape).copy()

    def __repr__(self) -> str:
        return str(self.expr) if self.expr is not None else f"<callable {getattr(self.callable, '__name__', '?')}>"


@dataclass(frozen=True, eq=False)
class Beam:
    """A validated non-uniform beam with a tip mass (m, J) at x = 0, clamped to the cart at x = L.

    Every number is read exactly (``"0.11"`` is 11/100) and checked against its physical range before
    any work (docs: Commands, config files and errors); ρ and EI must be analytic, strictly positive
    and finite on [0, L], which the generating functions assume. The defaults are the paper's experiment
    (``Beam.experiment()``). Immutable: a beam is a value.

    Parameters
    ----------
    L : str, int, float or sympy.Rational
        Length in m, a rational number (a decimal or a fraction such as ``"1/3"``).
    m : str, int, float or sympy number
        Tip mass at x = 0 in kg.
    J : str, int, float or sympy number
        Tip rotary inertia at x = 0 in kg m².
    rho : str, number, sympy expression or callable
        Mass per length ρ(x) in kg/m: an expression in ``x`` (a string is parsed by the safe
        expression language of ``flatbeam.symbolic.expressions``, never evaluated as Python), a
        constant, or a callable of an array of x (then only the numeric routes apply).
    EI : str, number, sympy expression or callable
        Bending stiffness EI(x) in N m², given as ``rho`` is.

    Raises
    ------
    flatbeam.InputError
        A value out of range, a profile that is not positive or has a pole on [0, L], or an
        expression the parser refuses.
    """

    L: sp.Rational
    m: sp.Rational
    J: sp.Rational
    rho: Profile
    EI: Profile

    def __init__(self, L: Any = "0.5", m: Any = "0.402", J: Any = "1.9e-4",
                 rho: Any = "0.11*(1+3*x)", EI: Any = "0.297*(1+3*x)"):
        L_, m_, J_ = (_in_range(name, exact_number(raw, name), raw) for name, raw in (("L", L), ("m", m), ("J", J)))
        if not L_.is_Rational:  # the exact routes (Sturm, closed forms) integrate up to x = L in QQ
            raise _field_error("L", L, "must be a rational number (a decimal such as 0.5 or a fraction such as 1/3)")
        object.__setattr__(self, "L", L_)
        object.__setattr__(self, "m", m_)
        object.__setattr__(self, "J", J_)
        for name, raw in (("rho", rho), ("EI", EI)):
            profile = Profile(raw, name)
            self._check_positive(profile, raw)
            self._check_poles(profile, raw)
            self._check_magnitude(profile, raw)
            object.__setattr__(self, name, profile)
        self._check_frequency_scale()

    def _check_frequency_scale(self) -> None:
        """sqrt(EI/(rho L^4)) within RANGES at every x of a grid: each of rho, EI in range can still
        make a beam whose modes overflow float64 (a 1 mm beam of EI 1e10 and rho 1e-6)."""
        name = "beam.sqrt(EI/(rho L^4))"
        low, high, _ = RANGES[name]
        xs = np.linspace(0.0, float(self.L), 2001)
        with np.errstate(all="ignore"):
            scale = np.sqrt(self.EI(xs) / (self.rho(xs) * float(self.L) ** 4))
        bad = ~((scale >= low) & (scale <= high))
        if bad.any():
            i = int(np.argmax(bad))
            raise BeamError(f"{name} = {scale[i]:.3g} at x = {xs[i]:.4g} (rho = {self.rho}, EI = {self.EI}, "
                            f"L = {self.L}): {range_rule(name)}, the beam's frequency scale")

    def _check_poles(self, profile: Profile, raw: Any) -> None:
        """A rational profile has no pole in [0, L] (exactly, Sturm): a grid can step over one."""
        if profile.expr is None or profile.is_polynomial or not profile.expr.is_rational_function(x):
            return
        den = sp.Poly(sp.fraction(sp.together(profile.expr))[1], x, domain="QQ")
        if den.count_roots(0, self.L) > 0:
            (a, _), _ = den.intervals(inf=0, sup=self.L, eps=sp.Rational(1, 10**6))[0]
            raise _field_error(profile.field, str(raw), f"has a pole at x = {float(a):.6g} in [0, L] = [0, {self.L}]; "
                               "it must be finite on [0, L]")

    def _check_magnitude(self, profile: Profile, raw: Any) -> None:
        """Values within RANGES on a grid of [0, L] (checked before any work: 1e400 would overflow)."""
        low, high, _ = RANGES[f"beam.{profile.field}"]
        xs = np.linspace(0.0, float(self.L), 2001)
        with np.errstate(all="ignore"):
            try:
                vals = profile(xs)
            except OverflowError:  # an exact number beyond float64 (1e400)
                vals = None
        rule = f"values on [0, L] {range_rule('beam.' + profile.field)}"
        if vals is None:
            raise _field_error(profile.field, str(raw), f"{rule} (a value beyond the float64 range)")
        bad = ~((vals >= low) & (vals <= high))
        if bad.any():
            i = int(np.argmax(bad))
            raise _field_error(profile.field, str(raw), f"{rule} (value {vals[i]:.3g} at x = {xs[i]:.4g})")

    def _check_positive(self, profile: Profile, raw: Any) -> None:
        """Strictly positive on [0, L]: exactly (Sturm) for polynomials, on a dense grid otherwise."""
        L = self.L
        if profile.is_polynomial:
            poly = profile.poly()
            if poly.eval(0) <= 0 or poly.count_roots(0, L) > 0:
                raise _field_error(profile.field, str(raw), f"must be strictly positive on [0, L] = [0, {L}]")
            return
        xs = np.linspace(0.0, float(L), 2001)
        with np.errstate(all="ignore"):
            try:
                vals = profile(xs)
            except Exception as exc:  # a user callable may raise anything
                raise _field_error(profile.field, raw, f"could not be evaluated on [0, {L}]: {exc}") from exc
        if not np.all(np.isfinite(vals)):
            raise _field_error(profile.field, str(raw), f"must be finite and real on [0, L] = [0, {L}]")
        if vals.min() <= 0:
            where = xs[np.argmin(vals)]
            raise _field_error(profile.field, str(raw),
                               f"must be strictly positive on [0, L] = [0, {L}] "
                               f"(value {vals.min():.3g} at x = {where:.4g})")

    # numeric access used by the plant and the planner
    def rho_at(self, xs) -> np.ndarray:
        return self.rho(xs)

    def EI_at(self, xs) -> np.ndarray:
        return self.EI(xs)

    @classmethod
    def experiment(cls) -> "Beam":
        """The paper's experimental beam (Section 5)."""
        return cls()

    @classmethod
    def from_mapping(cls, table: dict) -> "Beam":
        """From a dict with keys L, m, J, rho, EI; a missing key takes the experiment's value."""
        reject_unknown_keys(table, BEAM_KEYS, "beam", BeamError)
        return cls(**table)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Beam":
        """From the ``[beam]`` table of a TOML file; a missing table or key takes the experiment's value
        (the one defaults rule: see fmu_planner.planner.load_config)."""
        return cls.from_mapping(load_toml(path).get("beam", {}))

    def describe(self) -> str:
        return f"L={self.L}, m={self.m}, J={self.J}, rho(x)={self.rho}, EI(x)={self.EI}"


def reject_unknown_keys(table: dict, allowed: tuple[str, ...], section: str, error: type[Exception]) -> None:
    """A config table may hold only the allowed keys: a typo is an error, not a silent default."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise error(f"[{section}] has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}")


#: The top-level tables a flatbeam config may hold. [beam] and [transfer] are read here and by
#: the planner; [limits], [cart], [robust] and [sweep] belong to the drive-limit, robust-planning
#: and sweep modules, the array of tables [[moves]] to the planner FMU's schedule (accepted here, checked
#: by them).
CONFIG_TABLES = ("beam", "transfer", "limits", "cart", "robust", "sweep", "moves")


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


def load_toml(path: str | Path, tables: tuple[str, ...] = CONFIG_TABLES) -> dict:
    """A config file's tables; its shape is checked as strictly as its values: a key outside any
    table or a table not in ``tables`` is an error naming it and the allowed names."""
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
    allowed = ", ".join(f"[{t}]" for t in tables)
    for key, value in data.items():
        if key == "moves" and key in tables and isinstance(value, list):  # [[moves]]: an array of tables
            continue
        if not isinstance(value, dict):
            raise BeamError(f"config file {str(path)!r}: key {key!r} is outside any table; "
                            f"allowed tables: {allowed}")
        if key not in tables:
            raise BeamError(f"config file {str(path)!r}: unknown table [{key}]; allowed tables: {allowed}")
    return data

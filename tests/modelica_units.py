"""Dimensional check of flattened Modelica models, run by the `modelica` toolchain's Python (>= 3.12).

The toolchain carries each variable's ``unit`` but checks none of them. Here every equation and every
parameter binding of a flat model is given a dimension from the units of the variables in it, and both
sides must agree. Numbers are dimensionless factors that fit any sum (``v = 0``, ``1 - s``); a Real
without a unit is unknown and fits anything (its equations are not checked through it); Integers and
Booleans are counts. Writes JSON: per model its problems, the unit of every variable and the Reals
without one.

    python modelica_units.py OUT.json [--msl DIR] SOURCE MODEL [MODEL ...]

A model named ``plain:NAME`` is flattened without the library.
"""
from __future__ import annotations

import json
import re
import sys
from fractions import Fraction
from pathlib import Path

from modelica import ir
from modelica.lang import unparse_expr
from modelica.sim import flatten

sys.path.insert(0, str(Path(__file__).resolve().parent))
from modelica_run import program  # noqa: E402 -- beside this script, run as a file

BASE = ("kg", "m", "s", "A", "K", "mol", "cd")
# symbol -> exponents of (kg, m, s, A, K, mol, cd); rad is a ratio of lengths, dimensionless
SYMBOLS = {"1": (), "rad": (), "kg": (1,), "m": (0, 1), "s": (0, 0, 1), "A": (0, 0, 0, 1), "K": (0, 0, 0, 0, 1),
           "Hz": (0, 0, -1), "N": (1, 1, -2), "J": (1, 2, -2), "W": (1, 2, -3), "Pa": (1, -1, -2)}
LITERAL, UNKNOWN = "literal", "unknown"  # a number; a Real without a unit
DIMENSIONLESS = (Fraction(0),) * len(BASE)
TRANSPARENT = {"noEvent", "smooth", "pre", "abs", "homotopy", "min", "max"}
DIMENSIONLESS_FUNCTIONS = {"sin", "cos", "tan", "asin", "acos", "atan", "exp", "log", "log10", "sinh", "cosh", "tanh"}


class UnitError(ValueError):
    pass


def _vector(exponents) -> tuple:
    padded = list(exponents) + [0] * (len(BASE) - len(exponents))
    return tuple(Fraction(e) for e in padded)


def _factors(text: str, sign: int) -> tuple:
    total = DIMENSIONLESS
    for factor in text.strip("()").split("."):
        match = re.fullmatch(r"([A-Za-z]+|1)([+-]?\d+)?", factor)
        if match is None or match.group(1) not in SYMBOLS:
            raise UnitError(f"unit factor {factor!r} is not one this check knows")
        power = sign * int(match.group(2) or 1)
        total = tuple(a + power * b for a, b in zip(total, _vector(SYMBOLS[match.group(1)])))
    return total


def parse_unit(text: str) -> tuple:
    """A Modelica unit string ("m/s2", "kg.m2", "N.m") as exponents of the base units."""
    numerator, _, denominator = text.partition("/")
    total = _factors(numerator, 1)
    return total if not denominator else tuple(a + b for a, b in zip(total, _factors(denominator, -1)))


def show(dimension) -> str:
    if dimension in (LITERAL, UNKNOWN):
        return dimension
    return ".".join(f"{b}{e}" if e != 1 else b for b, e in zip(BASE, dimension) if e) or "1"


class Checker:
    """Dimensions of expressions over the variables of one flat model."""

    def __init__(self, flat):
        self.units = {v.name: self._declared(v) for v in flat.variables}
        self.problems: list[str] = []

    @staticmethod
    def _declared(variable):
        if variable.base_type != "Real":
            return DIMENSIONLESS
        return parse_unit(variable.unit) if variable.unit else UNKNOWN

    def same(self, a, b, where: str):
        """The common dimension of a sum, or a problem."""
        if a in (LITERAL, UNKNOWN):
            return b if a == LITERAL or b != LITERAL else a
        if b in (LITERAL, UNKNOWN) or a == b:
            return a
        self.problems.append(f"{where}: {show(a)} against {show(b)}")
        return UNKNOWN

    def dimension(self, node):  # noqa: C901, PLR0911 -- one case per node type
        match node:
            case ir.RealLiteral() | ir.IntLiteral():
                return LITERAL
            case ir.BoolLiteral() | ir.StringLiteral():
                return DIMENSIONLESS
            case ir.Ref():
                if node.name == "time":
                    return _vector((0, 0, 1))
                return self.units.get(node.name, UNKNOWN)
            case ir.Unary(operand=operand):
                return self.dimension(operand) if node.op != "not" else DIMENSIONLESS
            case ir.Binary():
                return self._binary(node)
            case ir.IfExpr(condition=condition, then=then, otherwise=otherwise):
                self.dimension(condition)
                return self.same(self.dimension(then), self.dimension(otherwise), unparse_expr(node)[:80])
            case ir.Call():
                return self._call(node)
        return UNKNOWN

    def _binary(self, node):
        a, b = self.dimension(node.lhs), self.dimension(node.rhs)
        if node.op in ("+", "-", "<", "<=", ">", ">=", "==", "<>"):
            common = self.same(a, b, unparse_expr(node)[:120])
            return common if node.op in ("+", "-") else DIMENSIONLESS
        if node.op in ("and", "or"):
            return DIMENSIONLESS
        if node.op == "^":
            return self._power(a, node.rhs)
        if UNKNOWN in (a, b):
            return UNKNOWN
        if a == LITERAL and b == LITERAL:
            return LITERAL
        a, b = (DIMENSIONLESS if d == LITERAL else d for d in (a, b))
        sign = 1 if node.op in ("*", ".*") else -1
        return tuple(x + sign * y for x, y in zip(a, b))

    def _power(self, base, exponent):
        value = _constant(exponent)
        if base in (LITERAL, UNKNOWN):
            return base
        if value is None:
            self.problems.append(f"^ {unparse_expr(exponent)}: the exponent of a {show(base)} is not a number")
            return UNKNOWN
        return tuple(value * e for e in base)

    def _call(self, node):
        args = [self.dimension(a) for a in node.args]
        name = node.name.rsplit(".", 1)[-1]
        if name == "der":
            per_second = _vector((0, 0, 1))
            return args[0] if args[0] in (LITERAL, UNKNOWN) else tuple(a - b for a, b in zip(args[0], per_second))
        if name == "sqrt":
            return args[0] if args[0] in (LITERAL, UNKNOWN) else tuple(e / 2 for e in args[0])
        if name in DIMENSIONLESS_FUNCTIONS:
            self.same(args[0], DIMENSIONLESS, f"the argument of {node.name}")
            return DIMENSIONLESS
        if name in TRANSPARENT:
            result = args[-1]
            for other in args[:-1] if name in ("min", "max") else ():
                result = self.same(other, result, f"{node.name}(...)")
            return result
        return UNKNOWN

    def equation(self, lhs, rhs, where: str):
        self.same(self.dimension(lhs), self.dimension(rhs), where)


def _constant(node) -> Fraction | None:
    match node:
        case ir.IntLiteral(value=value) | ir.RealLiteral(value=value):
            return Fraction(value).limit_denominator(1000)
        case ir.Unary(op="-", operand=operand):
            inner = _constant(operand)
            return None if inner is None else -inner
    return None


def check(flat) -> dict:
    """The problems of one flat model and the units of its variables."""
    checker = Checker(flat)
    for equation in (*flat.equations, *flat.initial_equations):
        checker.equation(equation.lhs, equation.rhs, f"{unparse_expr(equation.lhs)[:60]} = ...")
    for variable in flat.variables:
        for role in ("binding", "start"):
            value = getattr(variable, role)
            if value is not None and variable.base_type == "Real":
                checker.equation(ir.Ref(tuple(variable.name.split("."))), value, f"{variable.name} {role}")
    unitless = [name for name, unit in checker.units.items() if unit == UNKNOWN]
    return {"problems": checker.problems, "units": {v.name: v.unit for v in flat.variables}, "unitless": unitless}


def main() -> int:
    out, *rest = sys.argv[1:]
    msl = None
    if rest[:1] == ["--msl"]:
        msl, rest = Path(rest[1]), rest[2:]
    source, *models = rest
    report = {}
    for model in models:
        plain = model.startswith("plain:")
        name = model.removeprefix("plain:")
        try:
            report[model] = check(flatten(program(Path(source), None if plain else msl), name))
        except Exception as error:  # noqa: BLE001 -- a model that does not flatten is reported, not fatal
            report[model] = {"error": f"{type(error).__name__}: {error}".splitlines()[0]}
    Path(out).write_text(json.dumps(report, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

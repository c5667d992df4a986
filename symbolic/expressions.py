"""A small, safe expression language for profiles rho(x), EI(x) and flat outputs q(t).

A user's string is data. It is parsed by Python's own parser into a syntax tree
(``ast.parse(text, mode="eval")`` only builds the tree; it runs nothing) and the
tree is walked here, node by node, against a whitelist; sympy objects are built
directly from the allowed nodes. Nothing is ever passed to ``eval``,
``sympify`` or ``parse_expr``.

The grammar (everything else is refused with a one-line error):

- numbers: ``3``, ``0.11``, ``.5``, ``1.9e-4`` -- read exactly as decimals
  (``0.11`` is 11/100), never through a float;
- the one free symbol: ``x`` for profiles, ``t`` for flat outputs;
- the constants ``pi`` and ``E``;
- ``+ - * / **``, unary ``+``/``-`` and parentheses;
- calls of the analytic functions in :data:`FUNCTIONS` with one argument each.

Non-analytic functions (``Abs``, ``sign``, ``Heaviside``, ``Piecewise``,
``Min``, ``Max``, ``floor``, ...) are refused: the generating functions and their
Taylor route assume profiles analytic on [0, L].

Guards, so that a hostile string is refused in well under a second:

- at most :data:`MAX_LENGTH` characters, :data:`MAX_NODES` syntax-tree nodes and
  nesting depth :data:`MAX_DEPTH`;
- an exponent must be a constant of magnitude at most :data:`MAX_EXPONENT` when
  its base depends on the symbol (``x**x`` is refused; ``2**x`` is allowed);
- no exact number (literal or computed, e.g. ``9**9**9``) may need more than
  :data:`MAX_NUMBER_BITS` bits; decimal exponents are limited to
  +-:data:`MAX_DECIMAL_EXPONENT`.
"""

from __future__ import annotations

import ast
import re
from fractions import Fraction

import sympy as sp

from flatbeam.common.errors import InputError

MAX_LENGTH = 1000
MAX_NODES = 300
MAX_DEPTH = 40
MAX_EXPONENT = 100
MAX_NUMBER_BITS = 8192
MAX_DECIMAL_EXPONENT = 1000

# analytic wherever they are finite and real (poles and branch points are caught
# by the profile's own checks on [0, L])
FUNCTIONS = {
    "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt,
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan,
    "sinh": sp.sinh, "cosh": sp.cosh, "tanh": sp.tanh,
    "asin": sp.asin, "acos": sp.acos, "atan": sp.atan,
    "asinh": sp.asinh, "acosh": sp.acosh, "atanh": sp.atanh,
    "erf": sp.erf,
}
CONSTANTS = {"pi": sp.pi, "E": sp.E}
NON_ANALYTIC = ("Abs", "abs", "sign", "sgn", "Heaviside", "heaviside", "Piecewise", "piecewise", "Min", "Max",
                "min", "max", "floor", "ceiling", "ceil", "frac", "round", "re", "im", "arg", "conjugate",
                "DiracDelta", "Mod", "mod", "trunc")

_DECIMAL = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_REFUSED_OPS = {ast.BitXor: "^ (write powers as **)", ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@",
                ast.BitAnd: "&", ast.BitOr: "|", ast.LShift: "<<", ast.RShift: ">>", ast.Invert: "~",
                ast.Not: "not"}


class ExpressionError(InputError):
    """A string that is not an allowed expression (the message names the field and the rule)."""


def allowed_summary(symbol: str) -> str:
    return (f"numbers, {symbol}, pi, E, + - * / **, parentheses and the functions "
            f"{', '.join(FUNCTIONS)}")


class _Builder:
    def __init__(self, text: str, symbol: sp.Symbol, field: str, error: type[Exception], domain: str):
        self.text = text
        self.symbol = symbol
        self.field = field
        self.error = error
        self.domain = domain

    def fail(self, rule: str) -> Exception:
        shown = self.text if len(self.text) <= 80 else self.text[:60] + f"... ({len(self.text)} characters)"
        return self.error(f"{self.field} = {shown!r}: {rule}")

    def refuse(self, what: str) -> Exception:
        return self.fail(f"{what} is not allowed; allowed: {allowed_summary(self.symbol.name)}")

    # -- numbers ------------------------------------------------------------------------------
    def check_size(self, value: sp.Expr) -> sp.Expr:
        if isinstance(value, sp.Rational) and value.p.bit_length() + value.q.bit_length() > MAX_NUMBER_BITS:
            raise self.fail(f"a number in it exceeds {MAX_NUMBER_BITS} bits")
        return value

    def literal(self, node: ast.Constant) -> sp.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.refuse(f"the literal {value!r}" if not isinstance(value, str) else "a string literal")
        source = ast.get_source_segment(self.text, node) or ""
        if not _DECIMAL.match(source):
            raise self.refuse(f"the number literal {source!r} (write plain decimals such as 0.11 or 1.9e-4)")
        exponent = source.lower().partition("e")[2]
        if exponent and abs(int(exponent)) > MAX_DECIMAL_EXPONENT:
            raise self.fail(f"the exponent of {source!r} exceeds +-{MAX_DECIMAL_EXPONENT}")
        return self.check_size(sp.Rational(Fraction(source)))

    # -- the walk -----------------------------------------------------------------------------
    def build(self, node: ast.AST, depth: int) -> sp.Expr:
        if depth > MAX_DEPTH:
            raise self.fail(f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, ast.Constant):
            return self.literal(node)
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return self.check_size(-self.build(node.operand, depth + 1))
            if isinstance(node.op, ast.UAdd):
                return self.build(node.operand, depth + 1)
            raise self.refuse(f"the operator {_REFUSED_OPS.get(type(node.op), type(node.op).__name__)}")
        if isinstance(node, ast.BinOp):
            op = type(node.op)
            if op not in _BINARY:
                raise self.refuse(f"the operator {_REFUSED_OPS.get(op, op.__name__)}")
            left = self.build(node.left, depth + 1)
            right = self.build(node.right, depth + 1)
            return self.binary(op, left, right)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        kind = {ast.Attribute: "attribute access", ast.Subscript: "indexing", ast.Lambda: "lambda",
                ast.ListComp: "a comprehension", ast.SetComp: "a comprehension", ast.DictComp: "a comprehension",
                ast.GeneratorExp: "a comprehension", ast.Compare: "a comparison", ast.BoolOp: "and/or",
                ast.IfExp: "if/else", ast.NamedExpr: "assignment (:=)", ast.JoinedStr: "an f-string",
                ast.Starred: "unpacking (*)", ast.Tuple: "a tuple", ast.List: "a list", ast.Dict: "a dict",
                ast.Set: "a set", ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield"}
        raise self.refuse(kind.get(type(node), type(node).__name__))

    def name(self, ident: str) -> sp.Expr:
        if ident == self.symbol.name:
            return self.symbol
        if ident in CONSTANTS:
            return CONSTANTS[ident]
        if ident in FUNCTIONS:
            raise self.fail(f"{ident} is a function: call it as {ident}(...)")
        if ident in NON_ANALYTIC:
            raise self.fail(f"{ident} is not analytic; the expression must be analytic {self.domain} "
                            f"(allowed functions: {', '.join(FUNCTIONS)})")
        raise self.fail(f"unknown name {ident!r}; allowed names: {self.symbol.name}, pi, E, "
                        f"{', '.join(FUNCTIONS)}")

    def call(self, node: ast.Call, depth: int) -> sp.Expr:
        if not isinstance(node.func, ast.Name):
            raise self.refuse("calling anything but a named function")
        ident = node.func.id
        if ident not in FUNCTIONS:
            if ident in NON_ANALYTIC:
                raise self.fail(f"{ident} is not analytic; the expression must be analytic {self.domain} "
                                f"(allowed functions: {', '.join(FUNCTIONS)})")
            raise self.fail(f"unknown function {ident!r}; allowed functions: {', '.join(FUNCTIONS)}")
        if node.keywords or len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
            raise self.fail(f"{ident} takes exactly one argument")
        arg = self.build(node.args[0], depth + 1)
        return FUNCTIONS[ident](arg)

    def binary(self, op, left: sp.Expr, right: sp.Expr) -> sp.Expr:
        if op is ast.Add:
            return self.check_size(left + right)
        if op is ast.Sub:
            return self.check_size(left - right)
        if op is ast.Mult:
            return self.check_size(left * right)
        if op is ast.Div:
            if right == 0:
                raise self.fail("division by zero")
            return self.check_size(left / right)
        return self.power(left, right)

    def power(self, base: sp.Expr, exponent: sp.Expr) -> sp.Expr:
        if exponent.has(self.symbol):
            if base.has(self.symbol):
                raise self.fail(f"{self.symbol.name} may appear in an exponent only over a constant base")
            return base ** exponent
        if not exponent.is_number:
            raise self.fail("an exponent must be a number")
        if isinstance(exponent, sp.Rational):
            if abs(exponent) > MAX_EXPONENT and base.has(self.symbol):
                raise self.fail(f"exponent {exponent} exceeds {MAX_EXPONENT} in magnitude")
            if isinstance(base, sp.Rational):
                if base == 0 and exponent < 0:
                    raise self.fail("division by zero (0 to a negative power)")
                bits = (base.p.bit_length() + base.q.bit_length()) * abs(exponent)
                if bits > MAX_NUMBER_BITS:
                    raise self.fail(f"a number in it exceeds {MAX_NUMBER_BITS} bits")
                if exponent.q > MAX_EXPONENT:
                    raise self.fail(f"the root {exponent} has a denominator above {MAX_EXPONENT}")
            elif abs(exponent) > MAX_EXPONENT:
                raise self.fail(f"exponent {exponent} exceeds {MAX_EXPONENT} in magnitude")
        else:  # an irrational constant exponent such as pi or sqrt(2)
            if base.has(self.symbol):
                return base ** exponent
            if abs(float(sp.N(exponent, 15))) > MAX_EXPONENT:
                raise self.fail(f"exponent {exponent} exceeds {MAX_EXPONENT} in magnitude")
        return self.check_size(base ** exponent)


def parse_expression(text: str, symbol: sp.Symbol, field: str, error: type[Exception] = ExpressionError,
                     domain: str | None = None) -> sp.Expr:
    """The sympy expression a string denotes in the language above, or ``error`` (one line).

    symbol: the one free symbol allowed (``x`` for profiles, ``t`` for flat outputs).
    field: named in every message, e.g. ``"beam.rho"``.
    domain: how the analyticity rule reads in messages (default "on [0, L]" for x, "in t" otherwise).
    """
    if domain is None:
        domain = "on [0, L]" if symbol.name == "x" else f"in {symbol.name}"
    builder = _Builder(text if isinstance(text, str) else repr(text), symbol, field, error, domain)
    if not isinstance(text, str):
        raise builder.fail("must be a string")
    if len(text) > MAX_LENGTH:
        raise builder.fail(f"longer than {MAX_LENGTH} characters")
    stripped = text.strip()
    if not stripped:
        raise builder.fail("is empty")
    builder.text = stripped
    try:
        tree = ast.parse(stripped, mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        detail = exc.msg if isinstance(exc, SyntaxError) else type(exc).__name__
        raise builder.fail(f"is not a valid expression ({detail}); allowed: "
                           f"{allowed_summary(symbol.name)}") from None
    count = sum(1 for _ in ast.walk(tree))
    if count > MAX_NODES:
        raise builder.fail(f"has more than {MAX_NODES} syntax elements")
    expr = builder.build(tree.body, 0)
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise builder.fail("is not finite (division by zero or an infinite value)")
    if expr.has(sp.I):
        raise builder.fail("is not real")
    return expr


def check_analytic(expr: sp.Expr, field: str, error: type[Exception] = ExpressionError,
                   domain: str = "on [0, L]") -> sp.Expr:
    """A sympy expression given directly (Python API) may use only the analytic functions above."""
    allowed = set(FUNCTIONS.values())
    for node in sp.preorder_traversal(expr):
        if isinstance(node, (sp.Function, sp.Min, sp.Max, sp.Piecewise)) or (
                isinstance(node, sp.Basic) and not node.args and not node.is_number and not node.is_Symbol):
            if getattr(node, "func", None) not in allowed:
                name = getattr(node.func, "__name__", type(node).__name__)
                raise error(f"{field} = {str(expr)!r}: {name} is not allowed; the expression must be analytic "
                            f"{domain} (allowed functions: {', '.join(FUNCTIONS)})")
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise error(f"{field} = {str(expr)!r}: is not finite")
    return expr


def parse_number(text: str, field: str, error: type[Exception] = ExpressionError) -> sp.Expr:
    """A constant expression (no free symbol): exact rational where possible."""
    placeholder = sp.Dummy("x")
    expr = parse_expression(text, placeholder, field, error)
    if expr.has(placeholder):
        raise error(f"{field} = {text!r}: must be a number")
    return expr

"""The expression language: what it accepts (exactly), what it refuses (fast, one line, nothing run).

The hostile strings go through the parser itself, the Python API (Beam, Transfer) and the
command line (a TOML config for `flatbeam plan`), in rho, EI and start. A canary file that
the string would create if it were ever evaluated as Python must never appear.

"Fast" is asserted as work, not wall-clock time (which a loaded machine inflates): the walk
visits at most MAX_NODES syntax nodes and no number it builds exceeds MAX_NUMBER_BITS, i.e. the
guards refuse before any large work. benchmarks/bench_expressions.py times the refusals.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import sympy as sp

import flatbeam.symbolic.expressions as expressions
from flatbeam.symbolic.expressions import (
    FUNCTIONS,
    MAX_DEPTH,
    MAX_LENGTH,
    MAX_NODES,
    MAX_NUMBER_BITS,
    ExpressionError,
    parse_expression,
    parse_number,
)

X = sp.Symbol("x", real=True)
T = sp.Symbol("t", real=True)
ROOT = Path(__file__).resolve().parents[1]

# each string would create CANARY (or end the process, or hang) if it were evaluated as Python
HOSTILE = [
    '__import__("sys").exit(7)',
    "__import__('os').system('touch CANARY')",
    "open('CANARY', 'w').write('1')",
    "().__class__.__base__.__subclasses__()",
    "x.__class__.__mro__",
    "(lambda: open('CANARY', 'w'))()",
    "[open('CANARY', 'w') for _ in (1,)]",
    "exec(\"open('CANARY', 'w')\")",
    "eval('open(\"CANARY\", \"w\")')",
    "getattr(x, '__class__')",
    "import os",
    "__builtins__",
    "x if open('CANARY', 'w') else x",
    "(y := open('CANARY', 'w'))",
    "f\"{open('CANARY', 'w')}\"",
    "sympify('open(\"CANARY\", \"w\")')",
    "Symbol('y') + x",
    "x[0]",
    "9**9**9",
    "10**10**10 + x",
    "x**(10**9)",
    "(1 + x)**100000",
    "1e999999 * x",
    "1 + " * 250_000 + "x",  # a 1 MB string
    "sin(" * (MAX_DEPTH + 5) + "x" + ")" * (MAX_DEPTH + 5),
    "Abs(x - 0.25) + 0.1",
    "Piecewise((1, x < 0.2), (2, True))",
    "Heaviside(x - 0.1) + 1",
    "Max(x, 0.1)",
    "floor(10*x) + 1",
    "sign(x - 0.1) + 2",
    "breakpoint()",
    "x ^ 2",
    "'0.1'",
]


def _hostile(text: str, canary: Path, symbol: str) -> str:
    out = text.replace("CANARY", str(canary))
    return out.replace("x", symbol) if symbol != "x" else out


class Work:
    """The work of the parser: syntax nodes visited and the largest number built (in bits)."""

    def __init__(self):
        self.nodes = 0
        self.bits = 0

    def bounded(self) -> bool:
        return self.nodes <= MAX_NODES and self.bits <= MAX_NUMBER_BITS


def _bits(value) -> int:
    return value.p.bit_length() + value.q.bit_length() if isinstance(value, sp.Rational) else 0


@pytest.fixture
def work(monkeypatch) -> Work:
    """Counts the walk's nodes and records the size of every number it builds."""
    counted = Work()
    build, binary = expressions._Builder.build, expressions._Builder.binary

    def counting_build(self, node, depth):
        counted.nodes += 1
        return build(self, node, depth)

    def sizing_binary(self, op, left, right):
        out = binary(self, op, left, right)
        counted.bits = max(counted.bits, _bits(out))
        return out

    monkeypatch.setattr(expressions._Builder, "build", counting_build)
    monkeypatch.setattr(expressions._Builder, "binary", sizing_binary)
    return counted


def _raised(fn):
    try:
        fn()
    except Exception as exc:  # noqa: BLE001 - the test inspects what was raised
        return exc
    return None


@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
@pytest.mark.parametrize("symbol", ["x", "t"])
def test_parser_refuses_hostile(text, symbol, tmp_path, work):
    canary = tmp_path / "canary"
    s = _hostile(text, canary, symbol)
    exc = _raised(lambda: parse_expression(s, sp.Symbol(symbol, real=True), "beam.rho"))
    assert isinstance(exc, ExpressionError), exc
    msg = str(exc)
    assert "\n" not in msg and msg.startswith("beam.rho = ") and len(msg) < 400
    assert work.bounded(), (work.nodes, work.bits)
    assert not canary.exists()


@pytest.mark.parametrize("field", ["rho", "EI"])
@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
def test_api_beam_refuses_hostile(text, field, tmp_path, work):
    from flatbeam.symbolic.beam import Beam, BeamError

    canary = tmp_path / "canary"
    exc = _raised(lambda: Beam(**{field: _hostile(text, canary, "x")}))
    assert isinstance(exc, BeamError), repr(exc)
    assert "\n" not in str(exc) and f"beam.{field}" in str(exc)
    assert work.bounded(), (work.nodes, work.bits)
    assert not canary.exists()


@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
def test_api_transfer_refuses_hostile(text, tmp_path, work):
    from flatbeam.fmu_planner.planner import PlanError, Transfer

    canary = tmp_path / "canary"
    exc = _raised(lambda: Transfer(start=_hostile(text, canary, "t")))
    assert isinstance(exc, PlanError), repr(exc)
    assert "\n" not in str(exc) and "transfer.start" in str(exc)
    assert work.bounded(), (work.nodes, work.bits)
    assert not canary.exists()


def _toml_config(path: Path, table: str, key: str, value: str) -> None:
    # JSON string escapes are valid TOML basic-string escapes
    path.write_text(f"[{table}]\n{key} = {json.dumps(value)}\n")


@pytest.mark.parametrize("where", [("beam", "rho", "x"), ("beam", "EI", "x"), ("transfer", "start", "t")],
                         ids=["rho", "EI", "start"])
@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
def test_cli_refuses_hostile(text, where, tmp_path, capsys, work, monkeypatch):
    from flatbeam.integration.cli import main

    table, key, symbol = where
    canary = tmp_path / "canary"
    cfg = tmp_path / "hostile.toml"
    _toml_config(cfg, table, key, _hostile(text, canary, symbol))
    out_csv = tmp_path / "plan.csv"
    from flatbeam.fmu_planner import planner

    def no_plan(*args, **kwargs):  # the refusal comes before any plan is made
        raise AssertionError("make_plan ran for a hostile string")

    monkeypatch.setattr(planner, "make_plan", no_plan)
    code = main(["plan", "--config", str(cfg), "--csv", str(out_csv)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"{table}.{key}" in lines[0] and "Traceback" not in err
    assert work.bounded(), (work.nodes, work.bits)
    assert not canary.exists() and not out_csv.exists()


def test_cli_process_exit_status_is_two_not_the_strings(tmp_path):
    """The original report: EI = '__import__("sys").exit(7)' made `flatbeam plan` exit 7."""
    canary = tmp_path / "canary"
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[beam]\nEI = "__import__(\\"sys\\").exit(7)"\n'
                   f'rho = "__import__(\'os\').system(\'touch {canary}\')"\n')
    proc = subprocess.run([sys.executable, "-m", "flatbeam", "plan", "--config", str(cfg)],
                          check=False, capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert not canary.exists()


# -- what it accepts ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    ("0.11*(1+3*x)", sp.Rational(11, 100) * (1 + 3 * X)),
    ("0.297 * (1 + 3*x)", sp.Rational(297, 1000) * (1 + 3 * X)),
    ("1.9e-4", sp.Rational(19, 100000)),
    (".5*x", X / 2),
    ("0.3*exp(x)", sp.Rational(3, 10) * sp.exp(X)),
    ("2*(1 + x)**-2", 2 / (1 + X) ** 2),
    ("-x + 3", 3 - X),
    ("+x", X),
    ("x**(1/2) + 1", sp.sqrt(X) + 1),
    ("2**x", 2**X),
    ("E**x", sp.exp(X)),
    ("pi*x", sp.pi * X),
    ("sqrt(2)*cosh(x)", sp.sqrt(2) * sp.cosh(X)),
    ("1/(2 + sin(x))", 1 / (2 + sp.sin(X))),
    ("0.25*(2 + cos(2*x))", sp.Rational(1, 4) * (2 + sp.cos(2 * X))),
    ("atan(x) + tanh(x) + log(1 + x) + erf(x)", sp.atan(X) + sp.tanh(X) + sp.log(1 + X) + sp.erf(X)),
    ("9**9", sp.Integer(9**9)),
    ("((((x))))", X),
])
def test_accepts_exactly(text, expected):
    got = parse_expression(text, X, "beam.rho")
    assert sp.simplify(got - expected) == 0
    assert not got.has(sp.Float)  # decimals are exact rationals, never floats


def test_decimals_are_exact_not_floats():
    # 0.1 + 0.2 is not 0.30000000000000004 here
    assert parse_number("0.1 + 0.2", "beam.m") == sp.Rational(3, 10)
    assert parse_number("1e-30", "beam.J") == sp.Rational(1, 10**30)
    with pytest.raises(ExpressionError, match="must be a number"):
        parse_number("x + 1", "beam.m")


def test_every_listed_function_is_callable_and_analytic_ones_only():
    for name in FUNCTIONS:
        parse_expression(f"{name}(x/4 + 1/2)", X, "beam.rho")
    with pytest.raises(ExpressionError, match=r"must be analytic on \[0, L\]"):
        parse_expression("Abs(x - 0.25) + 0.1", X, "beam.rho")
    with pytest.raises(ExpressionError, match="must be analytic in t"):
        parse_expression("Heaviside(t - 1)", T, "transfer.start")


def test_only_the_one_symbol():
    with pytest.raises(ExpressionError, match="unknown name 'y'"):
        parse_expression("x + y", X, "beam.rho")
    with pytest.raises(ExpressionError, match="unknown name 'x'"):
        parse_expression("x + t", T, "transfer.start")


@pytest.mark.parametrize("text, rule", [
    ("", "is empty"),
    ("   ", "is empty"),
    ("1 +", "is not a valid expression"),
    ("x" * (MAX_LENGTH + 1), f"longer than {MAX_LENGTH}"),
    ("1/0", "division by zero"),
    ("1/(x - x)", "division by zero"),
    ("0**-1", "division by zero"),
    ("sqrt(-1)", "is not real"),
    ("log(0)", "is not finite"),
    ("x**x", "constant base"),
    ("x**101", "exceeds 100"),
    ("exp", "is a function"),
    ("sin(x, 1)", "exactly one argument"),
    ("nan", "unknown name 'nan'"),
    ("inf", "unknown name 'inf'"),
    ("0x1f", "number literal"),
    ("1_000", "number literal"),
    ("2j", "literal"),
    ("True", "literal"),
    ("x // 2", "operator //"),
    ("x % 2", "operator %"),
    ("x < 1", "comparison"),
    ("x and 1", "and/or"),
    ("(1, 2)", "a tuple"),
])
def test_refusal_rules(text, rule):
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, X, "beam.EI")
    assert rule in str(info.value) and "beam.EI" in str(info.value)


def test_non_string_is_refused():
    with pytest.raises(ExpressionError, match="must be a string"):
        parse_expression(3, X, "beam.rho")  # type: ignore[arg-type]


def test_no_code_path_evaluates_user_strings():
    """Nothing in the package calls eval, exec, compile, sympify, parse_expr or sympy.S (all of which
    evaluate or parse-and-run a string); found by walking every module's syntax tree."""
    import ast

    builtins = {"eval", "exec", "compile"}  # as bare names (re.compile, Poly.eval are fine)
    sympy_parsers = {"sympify", "parse_expr", "S"}  # under any name or module
    hits = []
    for folder in ("common", "fmukit", "symbolic", "fmu_planner", "plant", "integration"):
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Call):
                    f = node.func
                    bare = isinstance(f, ast.Name) and f.id in builtins | sympy_parsers
                    attr = isinstance(f, ast.Attribute) and f.attr in sympy_parsers
                    if bare or attr:
                        name = f.id if isinstance(f, ast.Name) else f.attr
                        hits.append(f"{path.relative_to(ROOT)}:{node.lineno}: {name}(...)")
    assert not hits, "\n".join(hits)

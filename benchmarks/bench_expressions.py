"""How long the expression language takes to refuse a hostile string (the tests assert the work
bound instead: nodes visited, bits built), and the refusals of issue 26 that used to compute for
minutes: the slowest of each set, CPU time (a loaded machine does not inflate it).

    python benchmarks/bench_expressions.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import sympy as sp
from _timing import cpu_timed  # benchmarks/ is on sys.path when run as a script

from flatbeam.common.errors import FlatbeamError
from flatbeam.fmu_planner.planner import Transfer
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.expressions import parse_expression

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_expressions import HOSTILE  # noqa: E402  (the tests' list, one source)

SLOW_BEFORE = {  # issue 26: each took 23 s to over 400 s before the checks that now refuse it
    "L = 1e400": lambda: Beam(L="1e400"),
    "EI = 1e400": lambda: Beam(EI="1e400"),
    "EI pole at 0.2501": lambda: Beam(EI="1/(x-0.2501)**2"),
    "start (1+t)**300": lambda: Transfer.from_mapping({"start": "(1+t)**100*(1+t)**100*(1+t)**100"}),
    "T = 1e308": lambda: Transfer.from_mapping({"T": 1e308}),
}


def refused(fn) -> None:
    try:
        fn()
    except FlatbeamError:
        return
    raise AssertionError("not refused")


def main() -> None:
    x = sp.Symbol("x", real=True)
    worst = max(cpu_timed(lambda s=s: refused(lambda: parse_expression(s, x, "beam.rho")), 3)[0] for s in HOSTILE)
    print(f"hostile strings ({len(HOSTILE)}): slowest refusal {worst * 1e3:.1f} ms CPU")
    for name, fn in SLOW_BEFORE.items():
        print(f"{name:<22} refused in {cpu_timed(lambda fn=fn: refused(fn), 3)[0] * 1e3:.1f} ms CPU")


if __name__ == "__main__":
    main()

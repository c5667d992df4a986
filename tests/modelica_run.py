"""Run by the `modelica` toolchain's Python (>= 3.12): flatten a model of a .mo file, with a library
folder or none, and simulate it or report why it cannot be.

    python modelica_run.py SOURCE MODEL OUT [--msl DIR] [--stop S --tolerance TOL --points N] [--flatten-only]

OUT gets every variable on the grid (an .npz), or with --flatten-only the variables' names. A failure of
the toolchain is one line on stderr, "<ErrorClass>: message", and exit status 3.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from modelica.lang import parse
from modelica.sim import causalize, flatten, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from msl_loader import load_package  # noqa: E402 -- beside this script, run as a file


def program(source: Path, msl: Path | None) -> list:
    """The parsed source, and the library as one nested package when a folder is given."""
    parsed = [parse(source.read_text(encoding="utf-8"), str(source))]
    return parsed if msl is None else [*parsed, load_package(msl)]


def run(args) -> None:
    flat = flatten(program(Path(args.source), args.msl and Path(args.msl)), args.model)
    if args.flatten_only:
        Path(args.out).write_text("\n".join(v.name for v in flat.variables), encoding="utf-8")
        return
    system = causalize(flat)
    grid = np.linspace(0.0, args.stop, args.points)
    result = simulate(system, stop=args.stop, tolerance=args.tolerance, times=grid)
    # the grid times are among the reported samples, so interpolating at them returns them exactly
    np.savez(args.out, **{name: np.interp(grid, result.time, result[name]) for name in result.names})


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("source")
    parser.add_argument("model")
    parser.add_argument("out")
    parser.add_argument("--msl")
    parser.add_argument("--stop", type=float, default=1.0)
    parser.add_argument("--tolerance", type=float, default=1e-8)
    parser.add_argument("--points", type=int, default=101)
    parser.add_argument("--flatten-only", action="store_true")
    args = parser.parse_args()
    try:
        run(args)
    except Exception as error:  # noqa: BLE001 -- every refusal of the toolchain is the answer asked for
        print(f"{type(error).__name__}: {error}".splitlines()[0], file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())

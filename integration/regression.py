"""Regression references: the paper's problems co-simulated from freshly built FMUs.

The stored CSVs (integration/data/regression_problem{1,2}.csv, package data, every 10 ms) change only
through ``flatbeam regression --update``, which reports what changed; the tests
and ``flatbeam regression`` compare a fresh run against them.
"""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path

import numpy as np

from flatbeam.common.errors import FlatbeamError
from flatbeam.fmu_planner.planner import make_plan, problem

from .plots import write_csv
from .system import build_system, run_system

DATA = Path(__file__).with_name("data")  # shipped with the package
EVERY = 10  # keep every 10th 1 ms sample
# tolerance per column, relative to the column's largest magnitude: the runs are deterministic,
# so this only absorbs compiler, libm and eigen-solver rounding differences; the clamp shear is a
# third difference over h and magnifies rounding ~160 times (plant/fmu/export.py)
RTOL = 1e-9
RTOL_COLUMN = {"plant.clamp_shear": 1e-7}


def tolerance(name: str) -> float:
    return RTOL_COLUMN.get(name, RTOL)


def reference_path(number: int) -> Path:
    return DATA / f"regression_problem{number}.csv"


def fresh_run(number: int, workdir: str | Path) -> dict[str, np.ndarray]:
    plan = make_plan(*problem(number))
    fmus = build_system(plan, workdir, name=f"problem{number}")
    result, _ = run_system(plan, fmus)
    columns = {"t": result.t}
    columns.update(result.signals)
    return {k: v[::EVERY] for k, v in columns.items()}


class RegressionError(FlatbeamError):
    """A reference run is missing or unreadable, or a run compared nothing."""


def read_reference(path: Path) -> dict[str, np.ndarray]:
    """The stored columns; a missing, empty or malformed file is a RegressionError naming it."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise RegressionError(f"reference run {str(path)!r} does not exist (installed without its package data? "
                              "`flatbeam regression --update` writes it)") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise RegressionError(f"reference run {str(path)!r} cannot be read: {exc}") from None
    if len(rows) < 2 or not rows[0]:
        raise RegressionError(f"reference run {str(path)!r} holds no data rows")
    header = rows[0]
    if len(set(header)) != len(header) or "t" not in header:
        raise RegressionError(f"reference run {str(path)!r}: malformed header {header[:6]}")
    try:
        data = np.array(rows[1:], dtype=float)
    except ValueError:
        raise RegressionError(f"reference run {str(path)!r}: rows are not numbers of {len(header)} columns") from None
    if data.ndim != 2 or data.shape[1] != len(header) or not np.all(np.isfinite(data)):
        raise RegressionError(f"reference run {str(path)!r}: rows are not finite numbers of {len(header)} columns")
    return {name: data[:, j] for j, name in enumerate(header)}


def compare(fresh: dict[str, np.ndarray], stored: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest deviation per column relative to the column's largest magnitude (inf: shape/name mismatch)."""
    out = {}
    for name in sorted(set(fresh) | set(stored)):
        a, b = fresh.get(name), stored.get(name)
        if a is None or b is None or a.shape != b.shape:
            out[name] = float("inf")
            continue
        scale = max(np.abs(b).max(), 1e-300)
        out[name] = float(np.abs(a - b).max() / scale)
    return out


def run(update: bool = False, data: Path | None = None) -> int:
    """Compare (or with ``update``, rewrite) both references; prints per column.

    Returns 1 if a column is out of tolerance. A reference that is missing, unreadable or has no
    columns in common with the fresh run raises RegressionError (exit 2): a run that compared
    nothing never passes. The references are checked before the (minute-long) fresh runs."""
    folder = DATA if data is None else Path(data)
    paths = {n: folder / reference_path(n).name for n in (1, 2)}
    stored = {} if update else {n: read_reference(p) for n, p in paths.items()}
    failed = False
    compared = 0
    if update:
        folder.mkdir(parents=True, exist_ok=True)  # the package's own data folder
    with tempfile.TemporaryDirectory() as work:
        for number in (1, 2):
            path = paths[number]
            print(f"problem {number}: co-simulating fresh FMUs ...", flush=True)
            fresh = fresh_run(number, work)
            ref = stored.get(number)
            if ref is None and update and path.exists():
                try:
                    ref = read_reference(path)
                except RegressionError as exc:
                    print(f"  (old reference unreadable: {exc})")
            dev = compare(fresh, ref) if ref is not None else {}
            print(f"problem {number}: {path}")
            for name, d in dev.items():
                flag = "" if d <= tolerance(name) else ("  CHANGED" if update else "  OUT OF TOLERANCE")
                print(f"  {name:<22} max deviation {d:.2e} of max|value| (tolerance {tolerance(name):.0e}){flag}")
                failed |= not d <= tolerance(name)
            common = set(fresh) & set(ref or {}) - {"t"}
            compared += len(common)
            if not update and not common:
                raise RegressionError(f"problem {number}: the reference {str(path)!r} has no column in common "
                                      "with the fresh run: nothing was compared")
            if update:
                write_csv(path, fresh)
                print(f"  wrote {path}" + ("" if dev else " (new)"))
    if not update:
        print(f"compared {compared} columns: {'FAILED' if failed else 'all within tolerance'}")
    return 1 if failed and not update else 0

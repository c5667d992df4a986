"""Regression references: the paper's problems co-simulated from freshly built FMUs.

The stored CSVs (integration/data/regression_problem{1,2}.csv, package data, every 10 ms) change only
through ``flatbeam regression --update``, which reports what changed; the tests
and ``flatbeam regression`` compare a fresh run against them.
"""

from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

from flatbeam.common.errors import EXIT_CHECK_FAILED, EXIT_OK, FlatbeamError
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


def check_updatable(folder: Path) -> None:
    """--update rewrites the package's own references only in a source tree (an editable install):
    in an installed package they live in site-packages, which no command should rewrite."""
    root = folder.parent.parent  # the package root holds pyproject.toml in a source tree only
    if not (root / "pyproject.toml").is_file():
        raise RegressionError(f"--update: the references in {str(folder)!r} belong to an installed package, "
                              "not a source tree; run it from a checkout (pip install -e)")


def run(update: bool = False, data: Path | None = None) -> int:
    """Compare (or with ``update``, rewrite) both references; prints per column, progress on stderr.

    Returns EXIT_CHECK_FAILED (3) if a column is out of tolerance. A reference that is missing,
    unreadable or has no columns in common with the fresh run raises RegressionError (exit 2): a run
    that compared nothing never passes. The references are checked before the (minute-long) fresh
    runs, and ``update`` writes only after both runs succeeded."""
    folder = DATA if data is None else Path(data)
    if update and data is None:
        check_updatable(folder)
    paths = {n: folder / reference_path(n).name for n in (1, 2)}
    stored = {} if update else {n: read_reference(p) for n, p in paths.items()}
    fresh = {}
    with tempfile.TemporaryDirectory() as work:
        for number in (1, 2):
            print(f"problem {number}: co-simulating fresh FMUs ...", file=sys.stderr, flush=True)
            fresh[number] = fresh_run(number, work)
    failed, compared = False, 0
    for number in (1, 2):
        ref = stored.get(number) if not update else _old_reference(paths[number])
        failed |= _report(number, paths[number], fresh[number], ref, update)
        common = set(fresh[number]) & set(ref or {}) - {"t"}
        compared += len(common)
        if not update and not common:
            raise RegressionError(f"problem {number}: the reference {str(paths[number])!r} has no column in "
                                  "common with the fresh run: nothing was compared")
    if update:
        folder.mkdir(parents=True, exist_ok=True)
        for number in (1, 2):
            write_csv(paths[number], fresh[number])
            print(f"  wrote {paths[number]}")
        return EXIT_OK
    print(f"compared {compared} columns: {'FAILED' if failed else 'all within tolerance'}")
    return EXIT_CHECK_FAILED if failed else EXIT_OK


def _old_reference(path: Path) -> dict[str, np.ndarray] | None:
    """The reference --update replaces, to report what changed (None if there is none)."""
    if not path.exists():
        return None
    try:
        return read_reference(path)
    except RegressionError as exc:
        print(f"  (old reference unreadable: {exc})")
        return None


def _report(number: int, path: Path, fresh: dict, ref: dict | None, update: bool) -> bool:
    """Print the deviation per column; True if one is out of tolerance."""
    dev = compare(fresh, ref) if ref is not None else {}
    print(f"problem {number}: {path}" + (" (new)" if update and ref is None else ""))
    failed = False
    for name, d in dev.items():
        flag = "" if d <= tolerance(name) else ("  CHANGED" if update else "  OUT OF TOLERANCE")
        print(f"  {name:<22} max deviation {d:.2e} of max|value| (tolerance {tolerance(name):.0e}){flag}")
        failed |= not d <= tolerance(name)
    return failed

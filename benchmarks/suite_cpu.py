"""Where the test suite's time goes: CPU seconds per test file, and the wall time two workers would need.

    python benchmarks/suite_cpu.py [--cold] [--workers N] [--log PREFIX] [-- PYTEST ARGS]
    python benchmarks/suite_cpu.py --summarize PREFIX [--workers N]

Runs pytest (one process per file's worth of work, as ``-n N --dist loadfile`` does; default: the
pyproject's addopts) with ``$FLATBEAM_TEST_CPU_LOG`` set: tests/conftest.py then writes each test's CPU
seconds (its process and the children it waited for: zig, the fuzzer, Dask workers), setup and teardown
included, to PREFIX.<worker>. The table sums them per file, largest first. CPU, not wall: on a shared
machine the wall time of a run says more about the neighbours than about the suite.

``--cold``: an empty build cache (a fresh ``$FLATBEAM_BUILD_CACHE``), as on a fresh CI machine; zig's own
cache stays as it is. The closing lines give the total CPU and the makespan of the files scheduled
largest-first on N workers: about the wall time of ``-n N --dist loadfile`` on an idle machine with N cores
(a little less where a test's children use the other core: zig's parallel jobs, Dask workers); the budget of
the 120 s suite is about 2 x 110 CPU-s.
"""

from __future__ import annotations

import argparse
import collections
import heapq
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def per_file(prefix: str) -> dict[str, float]:
    """CPU seconds per test file from the logs PREFIX.<worker>."""
    folder, stem = Path(prefix).parent, Path(prefix).name
    files: dict[str, float] = collections.defaultdict(float)
    for log in folder.glob(f"{stem}.*"):
        for line in log.read_text().splitlines():
            row = json.loads(line)
            files[row["test"].split("::")[0]] += row["cpu"]
    return dict(files)


def makespan(costs: list[float], workers: int) -> float:
    """The largest worker's sum when each file goes to the least loaded worker, largest file first."""
    loads = [0.0] * max(1, workers)
    for cost in sorted(costs, reverse=True):
        heapq.heapreplace(loads, loads[0] + cost)
    return max(loads)


def report(files: dict[str, float], workers: int) -> None:
    total = sum(files.values())
    print(f"{'file':<44}{'CPU s':>9}{'share':>8}")
    for name, cpu in sorted(files.items(), key=lambda kv: -kv[1]):
        print(f"{name:<44}{cpu:9.1f}{cpu / total:8.1%}")
    print(f"{'total':<44}{total:9.1f}")
    print(f"makespan on {workers} workers (largest file first): {makespan(list(files.values()), workers):.1f} CPU-s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cold", action="store_true", help="an empty build cache ($FLATBEAM_BUILD_CACHE)")
    parser.add_argument("--workers", type=int, default=2, help="workers of the makespan estimate (default 2)")
    parser.add_argument("--log", help="PREFIX of the per-worker logs (default: a temporary folder)")
    parser.add_argument("--summarize", metavar="PREFIX", help="only print the table of existing logs")
    parser.add_argument("pytest_args", nargs="*", help="passed to pytest (after --)")
    args = parser.parse_args(argv)
    if args.summarize:
        report(per_file(args.summarize), args.workers)
        return 0
    with tempfile.TemporaryDirectory(prefix="suite-cpu-") as tmp:
        prefix = args.log or str(Path(tmp) / "cpu")
        env = dict(os.environ, FLATBEAM_TEST_CPU_LOG=prefix)
        if args.cold:
            env["FLATBEAM_BUILD_CACHE"] = str(Path(tmp) / "build-cache")
        c0, t0 = os.times(), time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args.pytest_args],
                              cwd=REPO, env=env, capture_output=True, text=True)
        c1 = os.times()
        lines = [line for line in done.stdout.splitlines() if line.strip()]
        if done.returncode:  # what failed, as pytest's -ra summary says it
            print("\n".join(line for line in lines if line.startswith(("FAILED", "ERROR"))))
        report(per_file(prefix), args.workers)
        cpu = c1.children_user + c1.children_system - c0.children_user - c0.children_system
        print(f"pytest: {lines[-1].strip('= ') if lines else f'exit {done.returncode}'}; CPU {cpu:.1f} s, "
              f"wall {time.perf_counter() - t0:.1f} s at load {os.getloadavg()[0]:.1f}")
        return done.returncode


if __name__ == "__main__":
    raise SystemExit(main())

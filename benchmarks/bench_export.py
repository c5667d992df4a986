"""FMU export time and size: host-only vs every platform, cold and warm compiler and build caches.

Prints, for the planner FMU (Problem 2) and the plant FMU (n = 150), FMI 2 and 3:
- build time (from the plan or the model, which are made once beforehand: the planning is not the
  build's cost) with the host-only build (x86_64-linux) and with every platform of the standard, each
  with an empty flatbeam build cache (compilers' own caches warm) and with a warm one (a rebuild of
  an unchanged FMU);
- the ratio all-platforms / host-only, and warm / cold;
- the FMU sizes;
- with --cold-zig, the first build on a fresh machine: zig's global cache emptied as well (it then
  compiles the C runtimes of every target once: about 1.5 minutes here).

    python benchmarks/bench_export.py [--repeat 3] [--cold-zig]
"""
from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from flatbeam.fmu_planner.fmu.export import build_planner_fmu, export_planner_fmu  # noqa: E402
from flatbeam.fmu_planner.planner import make_plan, problem  # noqa: E402
from flatbeam.plant import FiniteDifferenceBeam  # noqa: E402
from flatbeam.plant.fmu.export import build_plant_fmu  # noqa: E402


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure, best taken (default 3)")
    parser.add_argument("--cold-zig", action="store_true", help="also time a build with zig's cache emptied")
    args = parser.parse_args(argv)
    beam, transfer = problem(2)
    work = Path(tempfile.mkdtemp(prefix="bench-export-"))
    t0 = time.perf_counter()
    plan = make_plan(beam, transfer)
    model = FiniteDifferenceBeam(beam, 150)
    print(f"(planning Problem 2 and meshing the plant, not timed below: {time.perf_counter() - t0:.2f} s)")
    try:
        exporters = {
            "planner": lambda out, fmi, platforms: build_planner_fmu(plan, out, fmi, platforms=platforms),
            "plant": lambda out, fmi, platforms: build_plant_fmu(model, out, fmi, platforms=platforms, f0=0.4),
        }
        print(f"{'FMU':<10}{'FMI':>4}{'platforms':>11}{'cold cache s':>14}{'warm cache s':>14}{'warm/cold':>11}"
              f"{'size kB':>10}")
        for name, export in exporters.items():
            for fmi in (2, 3):
                row = {}
                for platforms in ("host", "all"):
                    colds, warms = [], []
                    for r in range(args.repeat):
                        cache = work / f"cache-{name}-{fmi}-{platforms}-{r}"
                        os.environ["FLATBEAM_BUILD_CACHE"] = str(cache)
                        out = work / f"{name}{fmi}-{platforms}.fmu"
                        colds.append(timed(lambda: export(out, fmi, platforms)))
                        warms.append(timed(lambda: export(out, fmi, platforms)))
                    size = out.stat().st_size / 1024
                    row[platforms] = (min(colds), min(warms))
                    print(f"{name:<10}{fmi:>4}{platforms:>11}{min(colds):>14.3f}{min(warms):>14.3f}"
                          f"{min(warms) / min(colds):>11.2f}{size:>10.1f}")
                print(f"{'':<10}{'':>4}{'all/host':>11}{row['all'][0] / row['host'][0]:>14.2f}"
                      f"{row['all'][1] / row['host'][1]:>14.2f}")
        if args.cold_zig:
            zig_cache = work / "zig-cache"
            os.environ["ZIG_GLOBAL_CACHE_DIR"] = str(zig_cache)
            os.environ["FLATBEAM_BUILD_CACHE"] = str(work / "cache-cold-zig")
            t = timed(lambda: export_planner_fmu(work / "cold.fmu", beam, transfer, 2, platforms="all"))
            print(f"fresh machine (empty zig cache), planner FMI 2, all platforms: {t:.1f} s; "
                  f"zig cache {sum(p.stat().st_size for p in zig_cache.rglob('*') if p.is_file()) / 2**20:.0f} MiB")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: flatbeam sweep's throughput on 1 and 2 dask workers and its overhead per case.

For each plant (the Python reference plant and the planner + plant FMUs) one study is timed:

- bare:      every case through run_case in a plain in-process loop (the work itself, no engine);
- engine 0:  the engine in-process (batches, Parquet parts, restart keys, progress), no dask;
- dask 1, 2: the engine on a LocalCluster of 1 and 2 worker processes, started and warmed up
             (imports) before timing: the steady state, what every further study on the cluster sees;
- study 2:   ``run_study(workers=2)`` as ``flatbeam sweep`` runs it, starting its own cluster: the
             wall time a user sees, cluster start, worker imports and shutdown included.

Columns: overhead = (workers x wall - summed case wall time on the workers) / summed case time, the
share of the workers' time not spent in cases (scheduling, shipping, waiting for the last batch);
worker CPU = the workers' process CPU time outside the cases / case CPU time (getrusage of each
worker before and after; the event loop, deserialising, the heartbeat); client CPU = this process's
CPU time (client, scheduler and nannies of a LocalCluster live here) / case CPU time. The two CPU
ratios do not depend on other users' load; the wall-time figures do.
Scaling = (1-worker wall) / (2-worker wall) / 2: 1.0 is linear; "CPU-based" replaces the walls by
the cases each worker completes per CPU second (its case CPU per case and its CPU outside cases),
i.e. the scaling when each worker had its core, which on a shared machine the wall time cannot show;
"with the client" also charges the client process's CPU to the two cores (as on this machine; on a
cluster the client runs elsewhere).
Goals (issue 14): overhead <= 5 % for studies of >= 1000 cases, scaling >= 0.9.
The machine is shared: the 1-minute load average is printed on every line; medians of --repeat runs.

--allocator: the per-case cost of FD cases in a plain process and in a dask worker, with glibc's
default allocator thresholds and dask's MALLOC_TRIM_THRESHOLD_=65536, and with the thresholds the
sweep sets (integration.allocator.tune_allocator): wall, CPU, system time and page faults per case.

--side-by-side: the same FD cases on the one worker of a 1-worker cluster and on both workers of a
2-worker cluster at once (alternating, --repeat rounds): the case CPU of two workers side by side
against one, the part of the scaling that other users' load cannot fake in either direction as
much as wall time does.

Run: python benchmarks/bench_sweep.py [--cases 1000] [--fmu-cases 400] [--repeat 1]
                                      [--allocator | --side-by-side]
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

# numpy (imported by the project, below) reads this once: one BLAS thread, as on the dask workers
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def load() -> float:
    return os.getloadavg()[0]


def make_study(cases: int, kind: str):
    from flatbeam.integration.sweep import parse_study

    per = max(1, round(cases ** 0.5))
    other = max(1, cases // per)
    return parse_study({
        "transfer": {"T": 3.0, "s": 1.5, "start": 0.4, "end": 0.0},
        "plant": {"kind": kind, "n": 20, "after": 1.0, "dt": 1e-3},
        "sweep": {"transfer": {"T": {"linspace": [2.0, 3.0, per]}},
                  "plant": {"m": {"linspace": [-0.1, 0.1, other], "relative": True}}},
    })


def bare(study, tune: bool = True):
    """The cases alone: run_case in a loop, context built beforehand, after a warm-up of 4 cases.
    Returns (wall s, CPU s, cases, system s, page faults) for the timed loop."""
    from flatbeam.integration.allocator import tune_allocator
    from flatbeam.integration.sweep.cases import run_case
    from flatbeam.integration.sweep.engine import build_context, code_version, row_key

    if tune:
        tune_allocator()  # as run_batch does in the engine and on every worker
    version = code_version()
    warm = make_study(4, study.plant.kinds[0])
    context = build_context(warm, warm.case_values(), version, None)
    for i, case in enumerate(warm.case_values()):
        run_case(context, i, case, {k: "warm" for k in warm.plant.kinds})
    cases = study.case_values()
    context = build_context(study, cases, version, None)
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    start, cpu = time.perf_counter(), time.process_time()
    for i, case in enumerate(cases):
        rows = run_case(context, i, case, {k: row_key(study, case, k, version) for k in study.plant.kinds})
        assert all(r["status"] == "ok" for r in rows), rows[0]["status"]
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    return wall, cpu, len(cases), r1.ru_stime - r0.ru_stime, r1.ru_minflt - r0.ru_minflt


def _usage():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _warm_imports():
    """What any fresh Python process pays once: importing the project and its dependencies."""
    import importlib

    for module in ("flatbeam.integration.sweep.cases", "flatbeam.integration.cosim", "flatbeam.plant.fmu"):
        importlib.import_module(module)


def engine(study, workers, client=None):
    """One timed run_study; a dict of its figures (see the module docstring)."""
    from flatbeam.integration.sweep import run_study

    before = client.run(_usage) if client is not None else None
    c0, l0 = time.process_time(), load()
    with tempfile.TemporaryDirectory() as out:
        r = run_study(study, out, workers=workers, client=client, progress=False, figures=False)
    client_cpu = time.process_time() - c0 - r.setup_cpu_seconds
    assert r.failed == 0 and r.computed == study.n_cases
    case_wall = sum(x["wall_time"] for x in r.rows)
    case_cpu = sum(x["cpu_time"] for x in r.rows)
    k = max(workers, 1)
    wall = r.seconds - r.setup_seconds  # the context is built once per study on the client: reported apart
    out = {"wall": wall, "total": r.seconds, "setup": r.setup_seconds, "cluster": r.cluster_seconds,
           "batches": r.batches, "case_wall": case_wall, "case_cpu": case_cpu,
           "overhead": (k * wall - case_wall) / case_wall, "cores": case_cpu / (k * wall),
           "load": (l0 + load()) / 2}
    if client is not None:
        after = client.run(_usage)
        worker_cpu = sum(after[w] - before[w] for w in after)
        out["worker_cpu"] = (worker_cpu - case_cpu) / case_cpu
        out["client_cpu"] = client_cpu / case_cpu
        out["work_per_cpu"] = case_cpu / worker_cpu  # the share of the workers' CPU spent in cases
    else:
        out["worker_cpu"] = (client_cpu - case_cpu) / case_cpu  # in-process: the engine's own CPU
        out["client_cpu"] = float("nan")
        out["work_per_cpu"] = case_cpu / client_cpu
    return out


def median_of(runs: list[dict]) -> dict:
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


def cluster(workers):
    """A LocalCluster as the engine starts its own (integration.sweep.engine.local_cluster) and its client."""
    import dask
    from distributed import Client

    from flatbeam.integration.sweep.engine import QUIET_CLUSTER, local_cluster

    c = local_cluster(workers)
    with dask.config.set(QUIET_CLUSTER):
        return c, Client(c)


def run_plant(kind: str, n: int, repeat: int) -> None:
    study = make_study(n, kind)
    n_cases = study.n_cases
    bares = []
    for _ in range(repeat):
        l0 = load()
        wall, cpu, _, sys_t, faults = bare(study)
        bares.append({"wall": wall, "cpu": cpu, "sys": sys_t, "faults": faults, "load": (l0 + load()) / 2})
    b = median_of(bares)
    print(f"\nplant {kind}: {n_cases} cases; bare loop {1e3 * b['wall'] / n_cases:.1f} ms/case wall, "
          f"{1e3 * b['cpu'] / n_cases:.1f} ms/case CPU ({1e3 * b['sys'] / n_cases:.1f} ms system, "
          f"{b['faults'] / n_cases:.0f} page faults), load {b['load']:.1f}; medians of {repeat}", flush=True)
    print(f"  {'run':<10}{'wall s':>8}{'cases/s':>9}{'ms/case':>9}{'CPU ms':>8}{'overhead':>10}{'worker CPU':>11}"
          f"{'client CPU':>11}{'cores':>7}{'batches':>8}{'load':>6}")
    print(f"  {'bare':<10}{b['wall']:>8.2f}{n_cases / b['wall']:>9.1f}{1e3 * b['wall'] / n_cases:>9.1f}"
          f"{1e3 * b['cpu'] / n_cases:>8.1f}{'':>10}{'':>11}{'':>11}{b['cpu'] / b['wall']:>7.2f}{'':>8}"
          f"{b['load']:>6.1f}", flush=True)
    results = {}
    for workers in (0, 1, 2):
        runs, warm = [], []
        for _ in range(repeat):
            if workers == 0:
                runs.append(engine(study, 0))
                continue
            c, client = cluster(workers)
            try:
                t0 = time.perf_counter()
                client.run(_warm_imports)
                warm.append(time.perf_counter() - t0)
                runs.append(engine(study, workers, client))
            finally:
                client.close()
                c.close()
        m = results[workers] = median_of(runs)
        name = "engine 0" if workers == 0 else f"dask {workers}"
        print(f"  {name:<10}{m['wall']:>8.2f}{n_cases / m['wall']:>9.1f}{1e3 * m['case_wall'] / n_cases:>9.1f}"
              f"{1e3 * m['case_cpu'] / n_cases:>8.1f}{m['overhead']:>10.1%}{m['worker_cpu']:>11.1%}"
              f"{m['client_cpu']:>11.1%}{m['cores']:>7.2f}{m['batches']:>8.0f}{m['load']:>6.1f}"
              + (f"   (warm-up imports {statistics.median(warm):.1f} s, outside the timed window)" if warm else ""),
              flush=True)
    user = median_of([engine(study, 2) for _ in range(repeat)])
    print(f"  {'study 2':<10}{user['total']:>8.2f}{n_cases / user['total']:>9.1f}"
          f"{1e3 * user['case_wall'] / n_cases:>9.1f}{1e3 * user['case_cpu'] / n_cases:>8.1f}"
          f"{'':>10}{'':>11}{'':>11}{'':>7}{user['batches']:>8.0f}{user['load']:>6.1f}"
          f"   (what a user waits for: context {user['setup']:.1f} s + cluster start {user['cluster']:.1f} s"
          f" + cases, imports and shutdown)")
    one, two = results[1], results[2]
    wall_scaling = one["wall"] / two["wall"] / 2
    # CPU-based: the cases each worker completes per CPU second, 1 vs 2 workers, and how much of that
    # per-case CPU grew when two workers ran side by side (shared caches, memory bandwidth)
    cpu_scaling = (two["work_per_cpu"] / one["work_per_cpu"]) * (one["case_cpu"] / two["case_cpu"])
    # on this 2-core machine the client process (client, scheduler, nannies) shares the two cores with
    # the two workers; with one worker it has the second core to itself
    two_cores = cpu_scaling / (1 + two["client_cpu"] * two["work_per_cpu"])
    print(f"  throughput 1 -> 2 workers: x{2 * wall_scaling:.2f} ({wall_scaling:.0%} of linear, wall time,"
          f" load {one['load']:.1f} / {two['load']:.1f}); CPU-based {cpu_scaling:.0%} of linear, {two_cores:.0%}"
          f" with the client on the same 2 cores (case CPU {1e3 * one['case_cpu'] / n_cases:.1f} ->"
          f" {1e3 * two['case_cpu'] / n_cases:.1f} ms, workers' CPU in cases {one['work_per_cpu']:.1%} /"
          f" {two['work_per_cpu']:.1%})", flush=True)
    print(f"  context (coefficients, FMU builds) on the client: {one['setup']:.2f} s per study", flush=True)


# -- the allocator check ----------------------------------------------------------------------------
def _probe(tune: bool, n: int) -> dict:
    """Per-case figures of n FD cases in this process (a subprocess or a dask worker)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    wall, cpu, k, sys_t, faults = bare(make_study(n, "fd"), tune=tune)
    return {"wall": 1e3 * wall / k, "cpu": 1e3 * cpu / k, "sys": 1e3 * sys_t / k, "faults": faults / k,
            "trim": os.environ.get("MALLOC_TRIM_THRESHOLD_", "-"), "load": load()}


def allocator(n: int, repeat: int) -> None:
    print(f"FD n = 20, {n} cases per probe, medians of {repeat}: per case (ms) and page faults")
    here = os.path.dirname(os.path.abspath(__file__))
    results: dict = {}
    for _ in range(repeat):
        for tune in (False, True):
            env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
            code = (f"import sys, json; sys.path.insert(0, {here!r}); import bench_sweep as b; "
                    f"print(json.dumps(b._probe({tune}, {n})))")
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
            results.setdefault(("plain process", tune), []).append(json.loads(out.stdout.splitlines()[-1]))
            os.environ.pop("MALLOC_TRIM_THRESHOLD_", None)  # the nanny sets it here too (pre-spawn-environ)
            c, client = cluster(1)
            try:
                probe = client.submit(_probe, tune, n, pure=False).result()
                results.setdefault(("dask worker", tune), []).append(probe)
            finally:
                client.close()
                c.close()
    print(f"  {'where':<15}{'allocator':<28}{'wall':>8}{'CPU':>8}{'system':>8}{'faults':>8}{'load':>6}")
    for (where, tune), runs in results.items():
        m = {k: statistics.median(r[k] for r in runs) for k in ("wall", "cpu", "sys", "faults", "load")}
        what = ("tuned (sweep)" if tune else "glibc default") + f", TRIM_={runs[0]['trim']}"
        print(f"  {where:<15}{what:<28}{m['wall']:>8.1f}{m['cpu']:>8.1f}{m['sys']:>8.1f}{m['faults']:>8.0f}"
              f"{m['load']:>6.1f}")


# -- side by side ------------------------------------------------------------------------------------
def _tuned_probe(n: int) -> dict:
    from flatbeam.integration.sweep.cases import tune_allocator

    tune_allocator()
    return _probe(True, n)


def side_by_side(n: int, repeat: int) -> None:
    """The same n FD cases on each worker of a 1- and a 2-worker cluster at once, alternating: does a
    case cost more CPU when two workers run side by side (shared caches, memory bandwidth)?"""
    print(f"FD n = 20, {n} cases on every worker at once, {repeat} rounds alternating 1 and 2 workers")
    cpu: dict = {1: [], 2: []}
    for _ in range(repeat):
        for k in (1, 2):
            c, client = cluster(k)
            try:
                client.run(_warm_imports)
                futures = [client.submit(_tuned_probe, n, pure=False, workers=[w])
                           for w in client.scheduler_info()["workers"]]
                res = client.gather(futures)
            finally:
                client.close()
                c.close()
            cpu[k] += [r["cpu"] for r in res]
            print(f"  {k} worker(s): " + " | ".join(f"CPU {r['cpu']:.1f} ms/case, wall {r['wall']:.1f} ms/case"
                                                   for r in res) + f", load {res[0]['load']:.1f}", flush=True)
    one, two = statistics.median(cpu[1]), statistics.median(cpu[2])
    print(f"  median case CPU: {one:.1f} ms on 1 worker, {two:.1f} ms on each of 2: ratio {two / one:.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000, help="Python-plant cases (default 1000)")
    parser.add_argument("--fmu-cases", type=int, default=400, help="FMU-plant cases (default 400)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per figure, medians printed (default 1)")
    parser.add_argument("--plants", default="fd,fmu", help="comma-separated: fd, fmu (default both)")
    parser.add_argument("--allocator", action="store_true", help="only the allocator check (FD, 60 cases)")
    parser.add_argument("--side-by-side", action="store_true",
                        help="only the case CPU on 1 worker vs each of 2 workers at once (FD, 60 cases)")
    args = parser.parse_args()
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} (2 cores, shared)", flush=True)
    if args.allocator:
        allocator(60, args.repeat)
    elif args.side_by_side:
        side_by_side(60, args.repeat)
    else:
        for kind in args.plants.split(","):
            run_plant(kind, args.cases if kind == "fd" else args.fmu_cases, args.repeat)
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()

"""Running a study: cases in batches on dask.distributed (or in-process), results per batch, restart.

Per study the client computes, once: the coefficients of every distinct plan beam (SharedSeries),
and for the FMU plant the planner FMU of every distinct (beam, N) and the plant FMU of the mesh
(the plant FMU takes L, m, J, rho, EI as parameters, so one serves every model error). That context
is scattered to every worker once; a batch then carries only its cases' values (a few hundred
bytes a case) and returns its rows. Each finished batch is written at once as one Parquet part
under ``OUT/parts/``; a rerun reads the parts, skips every case whose row key (parameters, plant,
base tables, code version) is already there, and computes only the rest. A worker that dies
mid-batch loses only that batch: the scheduler runs it again on another worker.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from flatbeam.common.errors import InputError
from flatbeam.common.files import atomic_write

from ..progress import Progress
from .cases import (
    ROW_COLUMNS,
    Context,
    SharedSeries,
    beam_key,
    case_transfer,
    make_beam,
    plan_beam_values,
    run_batch,
    series_N,
)
from .study import Study

EXTRA_HINT = "pip install 'flatbeam[sweep]'"
PACKAGES = ("symbolic", "fmu_planner", "plant", "integration", "fmukit", "common")


class MissingExtra(InputError):
    """The sweep needs an optional dependency that is not installed."""


def require_extra():
    """Raise MissingExtra naming the extra if dask, distributed or pyarrow cannot be found."""
    from importlib.util import find_spec

    missing = [module for module in ("dask", "distributed", "pyarrow") if find_spec(module) is None]
    if missing:
        raise MissingExtra(f"needs {', '.join(missing)}: install the optional extra with {EXTRA_HINT}")


_VERSION: list = []


def code_version() -> str:
    """The package version and a hash of every source file of the packages the cases run."""
    if not _VERSION:
        from importlib import metadata

        root = Path(__file__).resolve().parents[2]
        digest = hashlib.sha256()
        for package in PACKAGES:
            folder = root / package
            if not folder.is_dir():
                continue
            for path in sorted(folder.rglob("*")):
                if path.suffix in (".py", ".c", ".h") and "__pycache__" not in path.parts:
                    digest.update(str(path.relative_to(root)).encode())
                    digest.update(path.read_bytes())
        try:
            version = metadata.version("flatbeam")
        except metadata.PackageNotFoundError:
            version = "0"
        _VERSION.append(f"{version}+{digest.hexdigest()[:12]}")
    return _VERSION[0]


def row_key(study: Study, case: dict, kind: str, version: str) -> str:
    base = {"beam": study.beam_table, "transfer": study.transfer_table,
            "limits": study.limits.as_mapping() if study.limits else None,
            "cart_mass": study.limits.cart_mass if study.limits else None,
            "plant": asdict(study.plant) | {"kinds": None}, "kind": kind, "case": case, "code": version}
    return hashlib.sha256(json.dumps(base, sort_keys=True, default=repr).encode()).hexdigest()[:24]


@dataclass
class SweepResult:
    rows: list[dict]
    out: Path | None
    computed: int  # cases computed in this run
    skipped: int  # cases found done in the output folder
    batches: int
    seconds: float
    setup_seconds: float = 0.0  # coefficients and FMUs of the context, on the client
    cluster_seconds: float = 0.0  # starting the own LocalCluster (or connecting to the scheduler)
    setup_cpu_seconds: float = 0.0  # this process's CPU time for the context
    files: dict = field(default_factory=dict)

    @property
    def failed(self) -> int:
        return sum(1 for r in self.rows if r["status"] != "ok")


# -- the shared context --------------------------------------------------------------------------------
def build_context(study: Study, cases: list[dict], version: str, fmu_dir: Path | None) -> Context:
    import numpy as np  # noqa: F401

    from flatbeam.symbolic.generating import generating_functions

    series: dict = {}
    beams: dict = {}
    for case in cases:
        try:
            values = plan_beam_values(study, case)
        except Exception:  # noqa: BLE001, S112 - reported by the case itself
            continue
        key = beam_key(study, values)
        if key in series:
            continue
        try:
            beams[key] = make_beam(study, values)
            series[key] = SharedSeries(generating_functions(beams[key], N=series_N(study), digits=30))
        except Exception as exc:  # noqa: BLE001 - every case of this beam fails with this reason
            series[key] = f"{type(exc).__name__}: {exc}"
    planner_fmus: dict = {}
    plant_fmu = None
    if "fmu" in study.plant.kinds:
        planner_fmus, plant_fmu = _build_fmus(study, cases, series, beams, version, fmu_dir)
    return Context(study, version, series, planner_fmus, plant_fmu)


def _build_fmus(study, cases, series, beams, version, fmu_dir):
    """Planner FMUs per distinct (plan beam, N) and the plant FMU of the mesh, built on the client."""
    import tempfile

    from flatbeam.fmu_planner.fmu import build_planner_fmu
    from flatbeam.fmu_planner.planner import make_plan
    from flatbeam.plant import FiniteDifferenceBeam
    from flatbeam.plant.fmu import build_plant_fmu

    folder = Path(fmu_dir) if fmu_dir else Path(tempfile.mkdtemp(prefix="flatbeam-sweep-fmus-"))
    folder.mkdir(parents=True, exist_ok=True)
    fixed_N = study.transfer_table.get("N", "auto") != "auto"
    wanted: dict = {}  # (beam key, N) -> a plan with that N
    seen: set = set()
    for case in cases:
        try:
            values = plan_beam_values(study, case)
            key = beam_key(study, values)
            if isinstance(series.get(key), str):
                continue
            transfer = case_transfer(study, case)
            ident = (key, transfer.T, transfer.s) if not fixed_N else (key,)
            if ident in seen:
                continue
            seen.add(ident)
            plan = make_plan(beams[key], transfer, gf=series[key])
        except Exception:  # noqa: BLE001, S112 - the case reports its own failure
            continue
        wanted.setdefault((key, plan.N), plan)
    planners = {}
    for (key, N), plan in wanted.items():
        name = hashlib.sha256(repr((key, N, version)).encode()).hexdigest()[:16]
        path = folder / f"planner-{name}.fmu"
        try:
            if not path.exists():
                build_planner_fmu(plan, path)
            planners[(key, N)] = path.read_bytes()
        except Exception as exc:  # noqa: BLE001
            planners[(key, N)] = f"planner FMU: {type(exc).__name__}: {exc}"
    path = folder / f"plant-{study.plant.n}-{version.split('+')[-1]}.fmu"
    try:
        if not path.exists():
            from .cases import base_beam_of

            build_plant_fmu(FiniteDifferenceBeam(base_beam_of(study), study.plant.n), path, dt=study.plant.dt,
                            model_exchange="physical")  # the full plant (CS); the export default is modal
        plant = path.read_bytes()
    except Exception as exc:  # noqa: BLE001
        plant = f"plant FMU: {type(exc).__name__}: {exc}"
    return planners, plant


# -- results on disk ----------------------------------------------------------------------------------
def _table(rows: list[dict]):
    import pyarrow as pa

    columns: list[str] = []
    for r in rows:
        for k in r:
            if k not in columns:
                columns.append(k)
    order = [c for c in ("case", "key", "plant", "status") if c in columns] + \
        [c for c in columns if "." in c] + [c for c in ROW_COLUMNS if c in columns and c not in
                                             ("case", "key", "plant", "status")]
    order += [c for c in columns if c not in order]
    data = {}
    for c in order:
        values = [r.get(c) for r in rows]
        if c == "feasible":
            data[c] = pa.array(values, type=pa.bool_())
        elif c in ("key", "plant", "status", "violated", "code_version"):
            data[c] = pa.array(["" if v is None else str(v) for v in values], type=pa.string())
        elif c in ("case", "N"):
            data[c] = pa.array(values, type=pa.int64())
        else:
            data[c] = pa.array([math.nan if v is None else float(v) for v in values], type=pa.float64())
    return pa.table(data)


def write_part(parts: Path, batch_id: str, rows: list[dict]) -> Path:
    import pyarrow.parquet as pq

    path = parts / f"part-{batch_id}.parquet"
    atomic_write(path, lambda p: pq.write_table(_table(rows), p))
    return path


def read_parts(parts: Path) -> dict[str, dict]:
    """Rows already done, by row key (later parts win)."""
    import pyarrow.parquet as pq

    done: dict[str, dict] = {}
    if not parts.is_dir():
        return done
    for path in sorted(parts.glob("part-*.parquet"), key=lambda p: p.stat().st_mtime):
        try:
            rows = pq.read_table(path).to_pylist()
        except Exception:  # noqa: BLE001, S112 - a torn or foreign file: its cases are computed again
            continue
        for r in rows:
            done[r["key"]] = r
    return done


def write_results(out: Path, rows: list[dict]) -> dict:
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    table = _table(rows)
    files = {"parquet": out / "results.parquet", "csv": out / "results.csv"}
    atomic_write(files["parquet"], lambda p: pq.write_table(table, p))
    atomic_write(files["csv"], lambda p: pcsv.write_csv(table, p))
    return files


# -- the run ---------------------------------------------------------------------------------------------
def default_batch(n_cases: int, workers: int) -> int:
    """The smallest batch of the automatic schedule: about 64 batches' worth per worker."""
    return max(1, min(200, math.ceil(n_cases / (64 * max(workers, 1)))))


def batch_sizes(n_cases: int, workers: int, size: int | None = None) -> list[int]:
    """Cases per batch, in submission order: ``size`` each when given; otherwise guided self-scheduling,
    each batch a quarter of the remaining cases per worker (at most 200, at least default_batch), so
    the first batches are large (few round trips) and the last small (the workers finish together:
    a worker waits at most one small batch for the other). A killed worker loses at most one batch."""
    if size:
        return [size] * (n_cases // size) + ([n_cases % size] if n_cases % size else [])
    w = max(workers, 1)
    low = default_batch(n_cases, w)
    sizes, left = [], n_cases
    while left > 0:
        sizes.append(min(left, max(low, min(200, math.ceil(left / (4 * w))))))
        left -= sizes[-1]
    return sizes


def run_study(study: Study, out: str | Path | None = None, *, scheduler: str | None = None, workers: int = 2,
              client=None, batch: int | None = None, progress: bool | Progress = True, on_batch=None,
              figures: bool = True) -> SweepResult:
    """Run every case of ``study`` not yet done in ``out``; return all rows (in case order).

    workers = 0 runs in-process without dask (the serial reference); otherwise cases go to
    ``client``, to the dask scheduler at ``scheduler``, or to a new LocalCluster of ``workers``
    processes. on_batch(done_batches, rows) is called after each batch is written (for tests).
    """
    start = time.perf_counter()
    version = code_version()
    out = Path(out) if out is not None else None
    parts = out / "parts" if out else None
    if parts:
        parts.mkdir(parents=True, exist_ok=True)
    cases = study.case_values()
    kinds = study.plant.kinds
    keys = [{kind: row_key(study, case, kind, version) for kind in kinds} for case in cases]
    done = read_parts(parts) if parts else {}
    # a case is done when every row is there; a row lost to a crashed worker is tried again
    def finished(k):
        r = done.get(k)
        return r is not None and not r["status"].startswith("failed: worker")  # crashed or other version
    pending = [i for i, ks in enumerate(keys) if not all(finished(k) for k in ks.values())]
    skipped = len(cases) - len(pending)
    n_workers = workers if client is None and scheduler is None else _count_workers(client)
    batches, j = [], 0
    for size in batch_sizes(len(pending), n_workers, batch or study.batch):
        batches.append([(i, cases[i], keys[i]) for i in pending[j:j + size]])
        j += size
    new_rows: list[dict] = []
    prog = progress if isinstance(progress, Progress) else Progress("sweep", enabled=progress)
    prog.cases(len(pending), skipped)
    setup = cluster = setup_cpu = 0.0
    if batches:
        t0, c0 = time.perf_counter(), time.process_time()
        context = build_context(study, [cases[i] for i in pending], version, out / "fmus" if out else None)
        setup, setup_cpu = time.perf_counter() - t0, time.process_time() - c0

        def finish(n_done, batch_items, rows):
            if parts:
                write_part(parts, _batch_id(batch_items, version), rows)
            new_rows.extend(rows)
            prog.count(len(batch_items), sum(1 for r in rows if r["status"] != "ok"))
            if on_batch:
                on_batch(n_done, rows)

        if workers == 0 and client is None and scheduler is None:
            for n, items in enumerate(batches, 1):
                finish(n, items, run_batch(context, items))
        else:
            cluster = _run_dask(context, batches, finish, client, scheduler, workers)
        prog.count(0, 0, final=True)
    by_key = {r["key"]: r for r in done.values()}
    by_key.update({r["key"]: r for r in new_rows})
    rows = [by_key[k] for ks in keys for k in ks.values() if k in by_key]
    rows.sort(key=lambda r: (r["case"], kinds.index(r["plant"]) if r["plant"] in kinds else 0))
    result = SweepResult(rows, out, len(pending), skipped, len(batches), time.perf_counter() - start, setup,
                         cluster, setup_cpu)
    if out:
        result.files = write_results(out, rows)
        if figures:
            from .figures import draw

            result.files.update(draw(study, rows, out))
    return result


def _count_workers(client) -> int:
    """Workers of a given client (2 if unknown: the scheduler address alone does not tell)."""
    if client is None:
        return 2
    try:
        return max(1, len(client.scheduler_info()["workers"]))
    except Exception:  # noqa: BLE001 - only a batch-size hint
        return 2


def _batch_id(items, version: str) -> str:
    first = items[0][0]
    digest = hashlib.sha256(repr([sorted(k.values()) for _, _, k in items]).encode()).hexdigest()[:12]
    return f"{first:07d}-{digest}"


# The own LocalCluster's periodic work, slowed down: idle, with dask's defaults, the client process
# (client, scheduler, nannies) took 6.8 % of a core and each worker 3.3 % (event-loop health ticks
# every 20 ms, system monitor every 0.5 s, memory monitor every 0.1 s, the statistical profiler
# sampling the task's stack every 10 ms); with these 1.3-1.4 % and 0.5-0.6 %. They serve the dashboard and
# diagnostics; the nanny still notices a dead worker at once (process exit, not the monitors) and
# still enforces the memory limit (checked every second instead of 10 times a second).
QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.tick.cycle": "5s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.client.scheduler-info-interval": "10s",
    "distributed.deploy.cluster-repr-interval": "10s",
    "distributed.scheduler.work-stealing-interval": "5s",
    "distributed.scheduler.active-memory-manager.interval": "10s",
}


def local_cluster(workers: int):
    """The LocalCluster ``flatbeam sweep`` starts: ``workers`` processes of one thread, quiet (above).
    A cluster given by --scheduler keeps its own settings."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(QUIET_CLUSTER):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                            silence_logs=40)


def _run_dask(context, batches, finish, client, scheduler, workers) -> float:
    """Run the batches on dask; return the seconds spent starting a cluster or connecting to one."""
    from distributed import Client, as_completed
    from distributed.client import FutureCancelledError

    own_cluster = own_client = None
    t0 = time.perf_counter()
    try:
        if client is None:
            if scheduler:
                client = own_client = Client(scheduler)
            else:
                import dask

                own_cluster = local_cluster(workers)
                with dask.config.set(QUIET_CLUSTER):
                    client = own_client = Client(own_cluster)
        started = time.perf_counter() - t0
        shared = client.scatter(context, broadcast=True, hash=False)
        futures = {}
        for items in batches:
            fut = client.submit(run_batch, shared, items, pure=False, key=f"flatbeam-batch-{_batch_id(items, '')}")
            futures[fut] = items
        for n, fut in enumerate(as_completed(futures), 1):
            items = futures[fut]
            try:
                rows = fut.result()
            except (Exception, FutureCancelledError) as exc:  # noqa: BLE001 - a batch that died every retry
                rows = _crashed_rows(context, items, exc)
            finish(n, items, rows)
        return started
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()


def _crashed_rows(context, items, exc) -> list[dict]:
    reason = " ".join(str(exc).split())[:200]
    rows = []
    for index, case, keys in items:
        for kind, key in keys.items():
            rows.append({"case": index, **case, "key": key, "plant": kind, "code_version": context.code_version,
                         "status": f"failed: worker crashed ({type(exc).__name__}: {reason})"})
    return rows

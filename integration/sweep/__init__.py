"""``flatbeam sweep``: parameter studies and Monte Carlo runs on dask.distributed.

Importing this package imports neither dask nor pyarrow (the optional extra ``flatbeam[sweep]``);
the command says what to install when they are missing.
"""

from __future__ import annotations

import sys

from .study import StudyError, load_study, parse_study

__all__ = ["StudyError", "add_parser", "cmd_sweep", "load_study", "parse_study", "run_study"]


def run_study(study, out=None, *, scheduler=None, workers=2, client=None, batch=None, progress=True,
              on_batch=None, figures=True):
    """Run every case of a parameter study not yet done in ``out``, and return all its rows.

    Each case plans the transfer for its beam and simulates it on the study's plant(s); a failing case
    is a row with its reason, never the end of the study. Finished batches are written at once, so
    rerunning the same call skips what is done (an interrupted study loses at most the batches in
    flight). Imports dask only when it is used (``workers > 0``, a scheduler or a client).

    Parameters
    ----------
    study : flatbeam.integration.sweep.study.Study
        From :func:`flatbeam.load_study`.
    out : str or pathlib.Path, optional
        The results folder (``parts/``, ``results.parquet``, ``results.csv``, figures); None keeps the
        rows in memory only.
    scheduler : str, optional
        The address of an existing dask scheduler, e.g. ``"tcp://host:8786"``.
    workers : int
        Worker processes of a new ``LocalCluster``; 0 runs the cases in this process without dask
        (the serial reference).
    client : distributed.Client, optional
        A dask client to use instead of a scheduler address or a new cluster.
    batch : int, optional
        Cases per batch (default: the study's, else guided sizes from the remaining cases).
    progress : bool or flatbeam.integration.progress.Progress
        Report cases done, failed, cases/s and ETA on stderr (a Progress: on that display, as the
        command line does).
    on_batch : callable, optional
        Called as ``on_batch(done_batches, rows)`` after each batch is written (for tests).
    figures : bool
        Draw the study's figures into ``out``.

    Returns
    -------
    flatbeam.integration.sweep.engine.SweepResult
        ``.rows`` one dict per case and plant (swept values, peaks, ``residual``, ``status``, ...), in
        case order; ``.computed``, ``.skipped``, ``.failed``, ``.files`` and timings.
    """
    from .engine import run_study as run

    return run(study, out, scheduler=scheduler, workers=workers, client=client, batch=batch, progress=progress,
               on_batch=on_batch, figures=figures)


def _workers(text: str) -> int:
    import argparse

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers = {text!r}: must be a whole number >= 0") from None
    if n < 0 or n > 1024:
        raise argparse.ArgumentTypeError(f"--workers = {text!r}: must be a whole number in 0..1024 "
                                         "(0: in-process, no dask)")
    return n


#: dask's address schemes (distributed.comm): anything else fails deep inside dask with a ValueError
SCHEDULER_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def _scheduler(text: str) -> str:
    """--scheduler ADDRESS: SCHEME://HOST[:PORT] with one of dask's schemes, checked before any work."""
    import argparse

    scheme, sep, rest = text.partition("://")
    if not sep:  # dask reads a bare host:port as tcp
        scheme, rest = "tcp", text
    if scheme not in SCHEDULER_SCHEMES or not rest or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f"--scheduler = {text!r}: must be an address SCHEME://HOST:PORT with "
                                         f"SCHEME one of {', '.join(SCHEDULER_SCHEMES)} (e.g. tcp://host:8786)")
    return text


def add_parser(sub) -> None:
    """Register ``flatbeam sweep`` on the CLI's subparsers."""
    p = sub.add_parser("sweep", help="parameter study or Monte Carlo run of plan + plant cases on dask")
    p.add_argument("study", help="study TOML: [beam], [transfer], [plant], [sweep] (optional [limits])")
    p.add_argument("--out", default="sweep-out", help="results folder (default ./sweep-out); rerun to resume")
    p.add_argument("--scheduler", metavar="ADDRESS", type=_scheduler, help="an existing dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--workers", type=_workers, default=2,
                   help="worker processes of the local cluster (default 2; 0 runs in-process without dask)")
    p.add_argument("--batch", type=int, help="cases per batch (default: from the study or automatic)")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args, progress) -> int:
    from .engine import require_extra

    study = load_study(args.study)
    if args.batch is not None and not 1 <= args.batch <= 100_000:
        raise StudyError(f"--batch = {args.batch}: must be a whole number in 1..100000")
    require_extra()
    result = run_study(study, args.out, scheduler=args.scheduler, workers=args.workers, batch=args.batch,
                       progress=progress)
    ok = len(result.rows) - result.failed
    print(f"sweep: {len(result.rows)} rows ({ok} ok, {result.failed} failed) from {result.computed} cases "
          f"computed and {result.skipped} already done, in {result.seconds:.1f} s")
    for name, path in result.files.items():
        print(f"  {name}: {path}")
    if result.failed:
        reasons: dict = {}
        for r in result.rows:
            if r["status"] != "ok":
                reasons[r["status"]] = reasons.get(r["status"], 0) + 1
        for reason, count in sorted(reasons.items(), key=lambda kv: -kv[1])[:5]:
            print(f"  {count} x {reason}", file=sys.stderr)
    return 0

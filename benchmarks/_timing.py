"""Timing helpers shared by the benchmark scripts."""

from __future__ import annotations

import time


def timed(fn, repeat: int, clock=time.perf_counter):
    """(shortest ``clock`` time of ``repeat`` calls of fn(), the last call's result); wall-clock by default."""
    best, result = float("inf"), None
    for _ in range(repeat):
        t0 = clock()
        result = fn()
        best = min(best, clock() - t0)
    return best, result


def best_of(fn, repeat: int) -> float:
    """The shortest of ``repeat`` wall-clock timings of fn() (the least disturbed run)."""
    return timed(fn, repeat)[0]


def cpu_timed(fn, repeat: int):
    """(shortest CPU time of ``repeat`` calls of fn(), the last call's result): what the work costs on a
    machine whose load inflates wall-clock times."""
    return timed(fn, repeat, time.process_time)

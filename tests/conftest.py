"""Test-session settings."""

import os
import sys
from pathlib import Path

# One BLAS thread: the plant's small dense solves run several times slower when OpenBLAS
# spreads them over the machine's two (shared) cores. Must precede the first numpy import.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# FMUs the tests only simulate here carry this machine's binary (zig's x86_64 glibc-2.17 build);
# tests/test_platforms.py builds and checks every platform itself
os.environ.setdefault("FLATBEAM_PLATFORMS", "host")

# the independent references in tests/ (reference.py, reference_plan.py) import as plain modules
sys.path.insert(0, str(Path(__file__).parent))

import pytest  # noqa: E402

#: the costliest files (CPU with a cold build cache: benchmarks/suite_cpu.py --cold), run first. With
#: --dist loadfile a file is one unit of work, so a long file that starts last runs alone at the end;
#: largest first, the small files fill in and both workers finish together (pyproject turns off xdist's
#: own reordering, which is by number of tests, not by cost)
COSTLIEST_FIRST = ("test_motion_fmu.py", "test_platforms.py", "test_fastest.py", "test_fmi_fuzz.py", "test_sweep.py",
                   "test_modelica.py", "test_plant_fmu.py", "test_accuracy.py", "test_plant_me.py", "test_robust.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(COSTLIEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order


_PRINTER: list = []  # fmpy's own printer as a C callback, created once and never freed


@pytest.fixture(autouse=True)
def _fmpy_logger_proxy_restored():
    """fmpy's logger proxy forwards every FMU message to ONE process-wide Python logger, the one
    registered last (fmpy.logging.addLoggerProxy). Tests that register their own would leave it
    pointing at a dead callback, and the next message through fmpy's default callbacks would crash
    the process: after each test, point it back at fmpy's own printer."""
    yield
    from ctypes import byref

    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, printLogMessage
    from fmpy.logging import addLoggerProxy

    if not _PRINTER:
        _PRINTER.append(fmi2CallbackLoggerTYPE(printLogMessage))
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _PRINTER[0]  # the proxy adopts this as its target (and swaps in itself)
    addLoggerProxy(byref(callbacks))


# $FLATBEAM_TEST_CPU_LOG=path: each test's CPU seconds (this process and the children it waited for,
# such as zig) as JSON lines in path.<worker>, setup and teardown included, so module fixtures count for
# the file that builds them. The suite's budget is CPU (two workers share two cores), which --durations
# (wall, and loaded by the neighbours) does not show; benchmarks/suite_cpu.py sums the lines per file.
_CPU_LOG = os.environ.get("FLATBEAM_TEST_CPU_LOG")


def _cpu_now() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


if _CPU_LOG:
    import json

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        start = _cpu_now()
        yield
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        with open(f"{_CPU_LOG}.{worker}", "a") as log:
            log.write(json.dumps({"test": item.nodeid, "cpu": _cpu_now() - start}) + "\n")


@pytest.fixture(autouse=True, scope="session")
def _one_search_of_each_ladder():
    """The motion block's ladder search (fmu_planner.moves.build_ladder) is the costliest computation of the
    suite, and several files need the same ladder. The build cache remembers it for the next process, but
    two xdist workers that ask for it at the same time would both search: here the second waits for the
    first (a lock per ladder) and then reads it from the cache. Same results, no second search."""
    import fcntl
    import hashlib
    import inspect
    import tempfile

    from flatbeam.fmu_planner import moves

    original = moves.build_ladder
    signature = inspect.signature(original)
    folder = Path(tempfile.gettempdir()) / f"flatbeam-test-locks-{os.getuid()}"

    def build_ladder(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        key = repr(sorted((k, repr(v)) for k, v in bound.arguments.items() if k != "gf"))  # gf: only a speed-up
        folder.mkdir(exist_ok=True)
        with open(folder / f"ladder-{hashlib.sha256(key.encode()).hexdigest()[:20]}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the search ends, or with its process
            return original(*args, **kwargs)

    moves.build_ladder = build_ladder
    yield
    moves.build_ladder = original

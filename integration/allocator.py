"""glibc's allocator tuned for processes that allocate and free large numpy arrays over and over.

glibc returns freed memory to the kernel when the free top of the heap exceeds M_TRIM_THRESHOLD and
serves blocks above M_MMAP_THRESHOLD by mmap/munmap, so every such array is a fresh run of page faults.
A sweep worker (dask.distributed's nanny starts it with MALLOC_TRIM_THRESHOLD_=65536, which also freezes
the mmap threshold at 128 kB) and a child forked from a young parent (it inherits malloc's low dynamic
mmap threshold) both pay that on every case or figure; with the two thresholds raised the memory is
reused (benchmarks/bench_sweep.py --allocator measures it).
"""
from __future__ import annotations

from flatbeam.common import settings

MMAP_THRESHOLD = 32 << 20  # the most glibc's dynamic threshold reaches by itself on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
TRIM_THRESHOLD = 256 << 20  # at most this much free memory kept at the heap's top
_TUNED: list = []


def tune_allocator() -> bool:
    """Raise glibc's mmap and trim thresholds in this process (once); False where there is no glibc
    (macOS, Windows, musl) or FLATBEAM_SWEEP_MALLOC=default asks to leave the allocator alone."""
    if _TUNED:
        return _TUNED[0]
    ok = False
    if settings.sweep_malloc() != "default":
        try:
            import ctypes

            libc = ctypes.CDLL("libc.so.6")
            ok = bool(libc.mallopt(-3, MMAP_THRESHOLD)) and bool(libc.mallopt(-1, TRIM_THRESHOLD))  # M_MMAP_, M_TRIM_
        except (OSError, AttributeError):
            ok = False
    _TUNED.append(ok)
    return ok

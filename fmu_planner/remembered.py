"""Results that are pure functions of their inputs and of the planner's code, remembered across runs.

An entry lives in the build cache (fmukit.platforms.BuildCache at common.settings.build_cache_dir(),
$FLATBEAM_BUILD_CACHE; "off" keeps nothing) under a sha256 of its kind, its inputs as exact text
(floats as float.hex), the numpy and scipy versions and the source of every module of common,
symbolic and fmu_planner, so any change to the code that computes it is a miss. Entries are JSON,
written to a temporary name and renamed; an entry that cannot be read or written only costs the
computation again.
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

from flatbeam.common import settings
from flatbeam.common.files import atomic_write

#: the packages whose source is part of every key
CODE = ("common", "fmu_planner", "symbolic")


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for package in CODE:
        for path in sorted((root / package).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\1")
    return h.hexdigest()


def _entry(kind: str, parts, cache) -> Path | None:
    import numpy as np
    import scipy

    from flatbeam.fmukit.platforms import BuildCache

    key = hashlib.sha256("\0".join([kind, *map(str, parts), np.__version__, scipy.__version__,
                                    code_digest()]).encode()).hexdigest()
    return (cache if cache is not None else BuildCache(settings.build_cache_dir())).marker(f"{kind}-{key}.json")


def recall(kind: str, parts, cache=None) -> dict | None:
    """The data remembered for (kind, parts), or None. kind: a short name with a version number, e.g.
    "planner-box-1" (a new number when the meaning of the data changes); cache: a BuildCache (default:
    the user's, $FLATBEAM_BUILD_CACHE)."""
    entry = _entry(kind, parts, cache)
    if entry is None or not entry.is_file():
        return None
    try:
        data = json.loads(entry.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def remember(kind: str, parts, data: dict, cache=None) -> None:
    entry = _entry(kind, parts, cache)
    if entry is None:
        return
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(entry, json.dumps(data))  # removes its part on Ctrl-C too
    except OSError:  # a read-only or full cache: the next run computes it again
        pass

"""Every environment variable flatbeam reads, and where its caches live: this module and no other.

One convention for all of them (the README's table lists each):

- unset or empty (only blanks): the default;
- an on/off variable is on for ``1``, ``true``, ``yes``, ``on`` and off for ``0``, ``false``, ``no``,
  ``off`` (any case); anything else is an error naming the variable and those words;
- a folder variable (``FLATBEAM_BUILD_CACHE``...) is a path; where the folder is optional the off words
  turn it off (the on words ask for the default);
- the caches live under ``$XDG_CACHE_HOME/flatbeam`` (else ``~/.cache/flatbeam``), one folder each.

A bad value raises :class:`~flatbeam.common.errors.InputError` (``NAME = 'value': rule``), which the
command line shows as one line with exit status 2. Every value is read when it is used, so a test or
a long-lived process sees a changed environment. The FMU toolkit (``fmukit``) reads none of them: its
callers pass what they resolve here.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

ON = ("1", "true", "yes", "on")
OFF = ("0", "false", "no", "off")


@dataclass(frozen=True)
class Variable:
    """One environment variable: its name, its default as the user reads it, and what it sets."""

    name: str
    default: str
    meaning: str


#: Every variable the package reads, in the README's order (tests/test_settings.py holds the two in step).
VARIABLES = (
    Variable("FLATBEAM_PLATFORMS", "all", "platforms an exported FMU carries when --platforms is not given"),
    Variable("FLATBEAM_BUILD_CACHE", "<cache>/builds", "compiled FMU binaries and remembered plans; off: none"),
    Variable("FLATBEAM_SOURCE_TREES", "<cache>/sources", "the compilers' source trees; off: a temporary folder"),
    Variable("FLATBEAM_CHECKERS", "<cache>/checkers", "fmuCheck and the FMI checkers of tools/build_checkers.sh"),
    Variable("FLATBEAM_OMSIMULATOR", "<cache>/omsimulator", "OMSimulator as tools/build_omsimulator.sh builds it"),
    Variable("FLATBEAM_PROGRESS_AFTER", "2", "seconds a stage runs before its progress is shown, in [0, 1e6]"),
    Variable("FLATBEAM_DEBUG", "off", "on: an internal error shows its traceback"),
    Variable("FLATBEAM_REPRODUCE_BACKGROUND", "on", "off: reproduce runs its steps one after another"),
    Variable("FLATBEAM_SWEEP_MALLOC", "tuned", "default: leave glibc's allocator alone in sweeps"),
    Variable("XDG_CACHE_HOME", "~/.cache", "the base of the caches (a relative path is ignored)"),
    Variable("OPENBLAS_NUM_THREADS", "1", "BLAS threads of the command line (a value set is kept)"),
)


def _text(name: str) -> str | None:
    """The variable's value without surrounding blanks; None when it is unset or empty."""
    value = os.environ.get(name, "").strip()
    return value or None


def flag(name: str, default: bool) -> bool:
    """An on/off variable: :data:`ON` or :data:`OFF` (any case), ``default`` when unset or empty."""
    value = _text(name)
    if value is None:
        return default
    if value.lower() in ON:
        return True
    if value.lower() in OFF:
        return False
    raise InputError(f"{name} = {value!r}: must be one of {', '.join(ON)} (on) or {', '.join(OFF)} (off)")


def choice(name: str, allowed: tuple[str, ...]) -> str:
    """A variable that names one of ``allowed`` (any case); the first when unset or empty."""
    value = _text(name) or allowed[0]
    if value.lower() not in allowed:
        raise InputError(f"{name} = {value!r}: must be one of {', '.join(allowed)}")
    return value.lower()


def cache_root() -> Path:
    """Where flatbeam's caches live: ``$XDG_CACHE_HOME/flatbeam``, else ``~/.cache/flatbeam``.

    A relative ``XDG_CACHE_HOME`` is ignored, as the XDG base directory specification asks.
    """
    base = _text("XDG_CACHE_HOME")
    root = Path(base) if base and Path(base).is_absolute() else Path.home() / ".cache"
    return root / "flatbeam"


def _folder(name: str, default: str, optional: bool) -> Path | None:
    value = _text(name)
    if value is None or (optional and value.lower() in ON):
        return cache_root() / default
    if optional and value.lower() in OFF:
        return None
    return Path(value).expanduser()


def build_cache_dir() -> Path | None:
    """The build cache (binaries, remembered plans): ``$FLATBEAM_BUILD_CACHE``, else ``<cache>/builds``;
    None when it is off."""
    return _folder("FLATBEAM_BUILD_CACHE", "builds", optional=True)


def source_trees_dir() -> Path | None:
    """The compilers' source trees: ``$FLATBEAM_SOURCE_TREES``, else ``<cache>/sources``; None when off
    (fmukit keeps no tree either when its build cache is off)."""
    return _folder("FLATBEAM_SOURCE_TREES", "sources", optional=True)


def checkers_dir() -> Path:
    """Where tools/build_checkers.sh installs the FMI checkers: ``$FLATBEAM_CHECKERS``, else ``<cache>/checkers``."""
    return _folder("FLATBEAM_CHECKERS", "checkers", optional=False)


def omsimulator_dir() -> Path:
    """Where tools/build_omsimulator.sh installs OMSimulator: ``$FLATBEAM_OMSIMULATOR``, else
    ``<cache>/omsimulator``."""
    return _folder("FLATBEAM_OMSIMULATOR", "omsimulator", optional=False)


def platforms(known: tuple[str, ...] = ()) -> str:
    """The platforms of an exported FMU when the caller names none: ``$FLATBEAM_PLATFORMS`` (names
    separated by commas, each one of ``known`` when given: fmukit.platforms.PLATFORM_NAMES), else "all"."""
    value = _text("FLATBEAM_PLATFORMS") or "all"
    wrong = [name.strip() for name in value.split(",") if known and name.strip() not in known]
    if wrong:
        raise InputError(f"FLATBEAM_PLATFORMS = {value!r}: {wrong[0]!r} is not a platform; must be names "
                         f"separated by commas, each one of {', '.join(known)}")
    return value


def progress_after() -> float:
    """Seconds a stage runs before the command line reports it: ``$FLATBEAM_PROGRESS_AFTER``, default 2."""
    text = _text("FLATBEAM_PROGRESS_AFTER") or "2"
    try:
        after = float(text)
    except ValueError:
        after = math.nan
    if not 0 <= after <= 1e6:  # also nan and inf
        raise InputError(f"FLATBEAM_PROGRESS_AFTER = {text!r}: must be a number of seconds in [0, 1e6]")
    return after


def debug() -> bool:
    """``$FLATBEAM_DEBUG``: an internal error shows its traceback (default off)."""
    return flag("FLATBEAM_DEBUG", False)


def reproduce_background() -> bool:
    """``$FLATBEAM_REPRODUCE_BACKGROUND``: reproduce runs the comparison in a second process (default on)."""
    return flag("FLATBEAM_REPRODUCE_BACKGROUND", True)


def sweep_malloc() -> str:
    """``$FLATBEAM_SWEEP_MALLOC``: "tuned" (the default: raise glibc's thresholds in sweep processes) or
    "default" (leave the allocator alone)."""
    return choice("FLATBEAM_SWEEP_MALLOC", ("tuned", "default"))


def one_blas_thread() -> None:
    """Ask OpenBLAS for one thread unless ``OPENBLAS_NUM_THREADS`` is set: the plant's small dense
    products only lose to thread start-up on more. Works only before numpy is first imported."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

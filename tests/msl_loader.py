"""Load a Modelica library folder (package.mo per package, one class per file) into the `modelica` toolchain.

Run by the toolchain's Python (>= 3.12), not by the suite's. The toolchain parses one file at a time and
drops its ``within`` clause, so each file's class is nested here into the package of its folder: the
library becomes one top-level class, as a Modelica tool would load it.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from modelica.lang import parse


def _only_class(path: Path):
    """The one class a library file defines."""
    classes = parse(path.read_text(encoding="utf-8"), str(path)).classes
    if len(classes) != 1:
        raise ValueError(f"{path}: defines {len(classes)} classes, a library file holds one")
    return classes[0]


def load_package(folder: Path):
    """The package of ``folder`` (its package.mo) with the classes of its files and subfolders nested in it."""
    package = _only_class(folder / "package.mo")
    nested = [load_package(sub) for sub in sorted(folder.iterdir()) if (sub / "package.mo").is_file()]
    nested += [_only_class(file) for file in sorted(folder.glob("*.mo")) if file.name != "package.mo"]
    known = {cls.name for cls in package.classes}
    added = tuple(cls for cls in nested if cls.name not in known)
    return dataclasses.replace(package, classes=package.classes + added)

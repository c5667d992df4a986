"""Who made an exported FMU: flatbeam's name, version, author and license, from its distribution metadata.

The FMU toolkit fills a model description only from its ModelTable; both FMU exports pass this.
"""
from __future__ import annotations

import datetime
from importlib import metadata


def fmu_identity() -> dict[str, str]:
    """``author``, ``version``, ``copyright``, ``license`` and ``generator`` ("flatbeam 0.1.0") of the
    installed flatbeam distribution (pyproject.toml), as ``fmukit.ModelTable`` keywords.

    Returns
    -------
    dict of str to str
        Empty strings (the toolkit then leaves the attribute out) where flatbeam is not installed.
    """
    try:
        m = metadata.metadata("flatbeam")
    except metadata.PackageNotFoundError:
        return {"author": "", "version": "", "copyright": "", "license": "", "generator": "flatbeam unknown"}
    author = m.get("Author") or (m.get("Author-email") or "").split("<")[0].strip().strip('"')
    year = datetime.date.today().year
    return {"author": author, "version": m.get("Version") or "",
            "copyright": f"Copyright (c) {year} {author}" if author else "",
            "license": m.get("License-Expression") or m.get("License") or "",
            "generator": f"flatbeam {m.get('Version') or 'unknown'}"}

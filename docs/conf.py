"""Sphinx configuration of flatbeam's documentation site (see docs/README.md for how to build it).

Why Sphinx: it is the standard of the scientific Python projects flatbeam sits among (NumPy, SciPy,
python-control, FMPy's API docs), autodoc reads the docstrings of the installed package, numpydoc
renders their Parameters/Returns sections, and ``-n`` (nitpicky) turns every unresolved
cross-reference into a warning, which ``-W`` turns into an error. MyST lets the pages stay Markdown,
so the README's reference text moved here unchanged and its links between pages are checked
(``myst.xref_missing``). Nothing in the build touches the network: no intersphinx, no remote images.
"""
from __future__ import annotations

import inspect
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # api_page.py beside this file

import api_page  # noqa: E402
import bench_tables  # noqa: E402

project = "flatbeam"
author = "flatbeam contributors"
copyright = "flatbeam contributors, BSD-3-Clause"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "README.md"]

# MyST: $...$ maths, {{ substitutions }} for the figures that `flatbeam reproduce` makes, anchors for
# every heading down to ### so that pages link to sections (checked: a missing one is a warning)
myst_enable_extensions = ["dollarmath", "substitution", "colon_fence"]
myst_heading_anchors = 3

# numpydoc renders the docstrings' sections; the class pages list no members automatically (the API
# page names every public name itself), and types in the docstrings are plain text, not links
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()
autodoc_typehints = "none"  # the signature shows names and defaults; the types are in the docstring
autodoc_member_order = "bysource"

nitpicky = True


def _plain_signature(app, what, name, obj, options, signature, return_annotation):
    """Signatures with names and defaults only: the types are in the docstrings' Parameters sections
    (a dataclass's string annotations would otherwise show, and fail -n, as unresolved classes)."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    params = [p.replace(annotation=inspect.Parameter.empty) for p in sig.parameters.values()]
    text = str(sig.replace(parameters=params, return_annotation=inspect.Signature.empty))
    return text.replace("=<factory>", "=..."), ""  # a dataclass field's default_factory




def setup(app):
    app.connect("autodoc-process-signature", _plain_signature)

html_theme = "alabaster"
html_static_path: list[str] = []
html_title = "flatbeam"

# The API page is written from flatbeam.__all__ at every build (never typed by hand)
api_page.write(HERE / "api.rst")
# ... and the performance page's sweep tables from the benchmark's own output files (docs/sweep/)
bench_tables.write(HERE / "sweep", HERE / "_generated" / "bench_sweep.md")

# Figures of `flatbeam reproduce`: tools/build_docs.sh copies them into docs/_figures when a reproduce
# output folder is at hand; without them the pages say how to get them (and still build).
FIGURES = HERE / "_figures"
_FIGURE_NAMES = {
    "figure2": ("figure2_inputs.png", "Figure 2: planned cart position f(t) and tip w(0, t), Problems 1 and 2"),
    "figure3": ("figure3_profile.png", "Figure 3: Problem 1's deflection w(x, t) - f(t)"),
    "figure4": ("figure4_tip.png", "Figure 4: planned and co-simulated tips, tracking error"),
    "figure5": ("figure5_derivatives.png", "Figure 5: f and its derivatives with their peaks"),
    "sign_error": ("figure_sign_error.png", "The paper's printed '+' against the corrected '-' on the FE plant"),
    "figure6": ("comparison_trajectories.png", "Figure 6: Ruckig, Ruckig + ZVD and the fastest flat plan"),
    "figure7": ("comparison_mass_error.png", "Figure 7: residual against the plant's tip-mass error"),
}


def _figure(name: str) -> str:
    file, caption = _FIGURE_NAMES[name]
    if (FIGURES / file).is_file():
        return f"![{caption}](/_figures/{file})"
    return (f"*({caption}: not in this build. Run `flatbeam reproduce --out DIR` and build with "
            f"`tools/build_docs.sh --figures DIR` to show `{file}` here.)*")


myst_substitutions = {name: _figure(name) for name in _FIGURE_NAMES}

if os.environ.get("FLATBEAM_DOCS_STRICT_FIGURES") == "1":  # a release build insists on the figures
    missing = [f for f, _ in _FIGURE_NAMES.values() if not (FIGURES / f).is_file()]
    if missing:
        raise RuntimeError(f"figures missing in {FIGURES}: {', '.join(missing)}")

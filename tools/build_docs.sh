#!/usr/bin/env bash
# Build the documentation site into docs/_build/html with warnings as errors, then check every
# internal link of the output (no network: external links are not followed).
#
#   tools/build_docs.sh [--figures DIR] [SPHINX_OPTIONS...]
#
# --figures DIR: a `flatbeam reproduce --out DIR` folder whose figures the pages show (copied into
# docs/_figures; without it, and without $FLATBEAM_REPRODUCE_OUT, the pages say where a figure
# would be). Needs the docs extra: pip install -e '.[docs]' (CI: -c .ci/constraints-docs.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-.venv/bin/python}
FIGURES=${FLATBEAM_REPRODUCE_OUT:-}
if [ "${1:-}" = "--figures" ]; then
    FIGURES=$2
    shift 2
fi
rm -rf docs/_figures
if [ -n "$FIGURES" ]; then
    mkdir -p docs/_figures
    for f in figure3_profile figure4_tip figure5_derivatives figure_sign_error comparison_trajectories \
             comparison_mass_error; do
        if [ -f "$FIGURES/$f.png" ]; then cp "$FIGURES/$f.png" docs/_figures/; fi
    done
fi
# -W: warnings are errors; --keep-going: report all of them; -n: every cross-reference must resolve;
# -E: a fresh environment, so a warning of an unchanged page is not hidden by the cache
"$PYTHON" -m sphinx -W --keep-going -n -E -q -b html docs docs/_build/html "$@"
"$PYTHON" tools/check_doc_links.py docs/_build/html

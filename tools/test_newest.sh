#!/usr/bin/env bash
# Run the test suite against the newest releases of every dependency (no constraints file), in venvs of
# their own (.venv-newest, .venv-newest-modelica), so that a new release that breaks the suite shows up
# here as a failing report instead of in CI, which installs the versions of .ci/constraints*.txt.
#
# usage: tools/test_newest.sh [--update-lock] [PYTEST ARGS...]
#   --update-lock  when the suite passes, write the versions it ran with into .ci/constraints.txt and
#                  .ci/constraints-modelica.txt (commit them: CI then installs those)
# The caches, checkers and MSL subset are found as .ci/run finds them (run that once first on a new machine).
set -euo pipefail
cd "$(dirname "$0")/.."
update=0
if [ "${1:-}" = "--update-lock" ]; then update=1; shift; fi
PIP=(--quiet --disable-pip-version-check)
CACHE_ROOT=${CI_CACHE_DIR:-$HOME/.cache}
export ZIG_GLOBAL_CACHE_DIR="$CACHE_ROOT/zig" FLATBEAM_BUILD_CACHE="$CACHE_ROOT/flatbeam/builds" \
    FLATBEAM_SOURCE_TREES="$CACHE_ROOT/flatbeam/sources" FLATBEAM_CHECKERS="$CACHE_ROOT/flatbeam/checkers"
if [ -d ../shared/third_party/msl-4.1.0-subset ]; then
    FLATBEAM_MSL=$(cd ../shared/third_party/msl-4.1.0-subset && pwd)
    export FLATBEAM_MSL
fi
rm -rf .venv-newest .venv-newest-modelica
python3 -m venv .venv-newest
.venv-newest/bin/pip install "${PIP[@]}" --upgrade pip
.venv-newest/bin/pip install "${PIP[@]}" --upgrade -e '.[test,docs]'
PYENV_VERSION=3.12 python3.12 -m venv .venv-newest-modelica
.venv-newest-modelica/bin/pip install "${PIP[@]}" --upgrade 'modelica[sim]==0.0.205'
export FLATBEAM_MODELICA_VENV="$PWD/.venv-newest-modelica"
lock() {  # the installed versions, in the constraints file's format
    "$1"/bin/pip freeze --exclude-editable --disable-pip-version-check | grep -v '^flatbeam' || true
}
echo "newest versions:"; lock .venv-newest | paste -sd' '
.venv-newest/bin/ruff check .
.venv-newest/bin/python -m pytest -q "$@"
if [ "$update" = 1 ]; then
    { sed -n '1,2p' .ci/constraints.txt; lock .venv-newest; } > .ci/constraints.txt.new
    { sed -n '1p' .ci/constraints-modelica.txt; lock .venv-newest-modelica; } > .ci/constraints-modelica.txt.new
    mv .ci/constraints.txt.new .ci/constraints.txt
    mv .ci/constraints-modelica.txt.new .ci/constraints-modelica.txt
    echo "updated .ci/constraints.txt and .ci/constraints-modelica.txt"
fi

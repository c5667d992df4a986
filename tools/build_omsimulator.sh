#!/usr/bin/env bash
# Build OMSimulator (the SSP and FMI master of OpenModelica) from its public sources into a cache
# outside the repository, for the tests that run the exported system.ssp in it
# (tests/test_omsimulator.py). The PyPI package OMSimulator is a 9 kB source package that downloads
# prebuilt binaries when it is installed, and Debian has no OMSimulator or OpenModelica package, so
# this is the way to have it on a machine that reaches only the package registries.
#
# usage: tools/build_omsimulator.sh SOURCES [CACHE]
#   SOURCES holds OMSimulator/ (OpenModelica/OMSimulator) and OMSimulator-3rdParty/
#   (OpenModelica/OMSimulator-3rdParty, the submodule 3rdParty/ of the first): git repositories
#   (bare or with a work tree) or plain source trees. Of a repository, the newest commit of
#   OMSimulator (first parent from HEAD) whose pinned 3rdParty commit OMSimulator-3rdParty holds is
#   built, with that 3rdParty commit: OMSimulator's CMake names the 3rdParty targets of its own pin
#   (a newer OMSimulator on an older 3rdParty fails to configure). OMS_REF=<commit> overrides it.
#   CACHE defaults to $FLATBEAM_OMSIMULATOR or ${XDG_CACHE_HOME:-~/.cache}/flatbeam/omsimulator; the tool lands in
#   CACHE/bin/OMSimulator. The tests look there too (same variable, same default).
# Needs: bash, git, cmake >= 3.14, make, a C and C++17 compiler (Debian: cmake build-essential git).
# Nothing is downloaded: SUNDIALS, zlib, minizip, fmi4c, xerces, pugixml and the rest are built
# from OMSimulator-3rdParty.
set -euo pipefail
# read the clones only: no automatic gc in them (it would also complain about files a snapshot lacks)
export GIT_CONFIG_COUNT=1 GIT_CONFIG_KEY_0=gc.auto GIT_CONFIG_VALUE_0=0

SOURCES=$(cd "${1:?usage: $0 SOURCES [CACHE]}" && pwd)
CACHE=${2:-${FLATBEAM_OMSIMULATOR:-${XDG_CACHE_HOME:-$HOME/.cache}/flatbeam/omsimulator}}  # as common/settings.py
JOBS=${JOBS:-2}
mkdir -p "$CACHE/build"
CACHE=$(cd "$CACHE" && pwd)
WORK=$CACHE/build

# shellcheck source=tools/sources.sh
. "$(dirname "$0")/sources.sh"
require_sources "$SOURCES" OMSimulator OMSimulator-3rdParty
require_tools git cmake make cc c++

oms_gd=$(git_dir "$SOURCES/OMSimulator")
third_gd=$(git_dir "$SOURCES/OMSimulator-3rdParty")
oms_ref=tree third_ref=tree
if [ -n "$oms_gd" ]; then
    oms_ref=${OMS_REF:-}
    if [ -z "$oms_ref" ]; then
        for c in $(git --git-dir="$oms_gd" rev-list --first-parent -n 2000 HEAD); do
            pin=$(git --git-dir="$oms_gd" ls-tree "$c" 3rdParty | awk '{print $3}')
            if [ -z "$third_gd" ] || git --git-dir="$third_gd" cat-file -e "$pin^{commit}" 2>/dev/null; then
                oms_ref=$c; break
            fi
        done
        [ -n "$oms_ref" ] || { echo "no OMSimulator commit pins a 3rdParty commit that $SOURCES/OMSimulator-3rdParty holds" >&2; exit 2; }
    fi
    pin=$(git --git-dir="$oms_gd" ls-tree "$oms_ref" 3rdParty | awk '{print $3}')
    [ -n "$third_gd" ] && third_ref=$pin
elif [ -n "$third_gd" ]; then
    third_ref=HEAD
fi

if [ -x "$CACHE/bin/OMSimulator" ]; then
    echo "OMSimulator is built: $CACHE/bin/OMSimulator"
    exit 0
fi

echo "== OMSimulator"
if [ -n "$oms_gd" ]; then
    # not testsuite/: its reference results are large files a snapshot may lack, and nothing here runs them
    # (git archive still names a missing one, "error: invalid object ... for 'testsuite/...'", and goes on)
    paths=$(git --git-dir="$oms_gd" ls-tree --name-only "$oms_ref" | grep -v -x -e testsuite -e 3rdParty)
    # shellcheck disable=SC2086
    unpack "$SOURCES/OMSimulator" "$oms_ref" "$WORK/src" $paths
    oms_commit=$(git --git-dir="$oms_gd" rev-parse --short=10 "$oms_ref")
else
    unpack "$SOURCES/OMSimulator" "" "$WORK/src"; oms_commit=tree
fi
unpack "$SOURCES/OMSimulator-3rdParty" "$third_ref" "$WORK/src/3rdParty"
if [ -n "$third_gd" ]; then
    third_commit=$(git --git-dir="$third_gd" rev-parse --short=10 "$third_ref")
else
    third_commit=tree
fi
echo "OMSimulator $oms_commit, OMSimulator-3rdParty $third_commit"
# without .git the version comes from version.txt (CMakeLists.txt reads it if present)
echo "v0.0-0-g$oms_commit" > "$WORK/src/version.txt"
rm -rf "$WORK/build"; mkdir -p "$WORK/build"
(cd "$WORK/build" &&
    cmake -S "$WORK/src" -B . -DCMAKE_BUILD_TYPE=Release -DOMS_ENABLE_TESTSUITE=OFF > cmake.log 2>&1) ||
    { echo "configuring OMSimulator failed; log: $WORK/build/cmake.log" >&2; tail -n 30 "$WORK/build/cmake.log" >&2; exit 3; }
# only the command line tool (linked to the static library): the shared library and the Python
# package would compile OMSimulatorLib a second time
(cd "$WORK/build" && cmake --build . --target OMSimulator -j "$JOBS" > make.log 2>&1) ||
    { echo "building OMSimulator failed; log: $WORK/build/make.log" >&2; grep -n -m 20 -E 'error|Error' "$WORK/build/make.log" >&2; exit 3; }
exe=$WORK/build/src/OMSimulator/OMSimulator
[ -x "$exe" ] || { echo "no OMSimulator executable in $WORK/build/src/OMSimulator" >&2; exit 3; }
mkdir -p "$CACHE/bin" "$CACHE/share/OMSimulator"
cp "$exe" "$CACHE/bin/OMSimulator"
# the schemas it validates an SSP against, where it looks for them (bin/../share/OMSimulator/schema)
rm -rf "$CACHE/share/OMSimulator/schema"
cp -r "$WORK/src/schema" "$CACHE/share/OMSimulator/schema"
echo "$oms_commit $third_commit" > "$CACHE/VERSION"
"$CACHE/bin/OMSimulator" --version

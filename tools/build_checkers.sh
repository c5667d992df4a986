#!/usr/bin/env bash
# Build the third-party FMU checkers the tests run, from their public sources, into a cache
# outside the repository:
#   - fmuCheck: the FMI Compliance Checker (modelica-tools/FMUComplianceChecker) on the FMI Library
#     (modelon-community/fmi-library, tag 2.0.3, which bundles expat, minizip and zlib); FMI 1 and 2.
#   - fmusim: the C simulator of modelica/Reference-FMUs at tag v0.0.39 (the last with the C fmusim);
#     FMI 2 and 3. It links Debian's libxml2, zlib and SUNDIALS CVODE, and minizip from madler/zlib.
#
# usage: tools/build_checkers.sh SOURCES [CACHE]
#   SOURCES holds FMUComplianceChecker/, fmi-library/, Reference-FMUs/ and zlib/: git repositories
#   (bare or with a work tree; the tags above are checked out) or plain source trees.
#   CACHE defaults to $FLATBEAM_CHECKERS or ${XDG_CACHE_HOME:-~/.cache}/flatbeam/checkers; the tools land in CACHE/bin.
#   The tests look there too (same variable, same default).
# Needs: bash, git, cmake, make, a C and C++ compiler, and the Debian packages
#   cmake build-essential libxml2-dev zlib1g-dev libsundials-dev
# Nothing is downloaded: every source comes from SOURCES (the checker's own CMake would clone the
# FMI Library from GitHub; it is pointed at the local copy instead).
set -euo pipefail

SOURCES=$(cd "${1:?usage: $0 SOURCES [CACHE]}" && pwd)
CACHE=${2:-${FLATBEAM_CHECKERS:-${XDG_CACHE_HOME:-$HOME/.cache}/flatbeam/checkers}}  # as common/settings.py
FMIL_TAG=2.0.3
REFERENCE_TAG=v0.0.39
JOBS=${JOBS:-2}
mkdir -p "$CACHE/bin" "$CACHE/build"
CACHE=$(cd "$CACHE" && pwd)
WORK=$CACHE/build

# shellcheck source=tools/sources.sh
. "$(dirname "$0")/sources.sh"
require_sources "$SOURCES" FMUComplianceChecker fmi-library Reference-FMUs zlib
require_tools git cmake make cc c++

# --- the FMI Compliance Checker ------------------------------------------------------------------
if [ ! -x "$CACHE/bin/fmuCheck" ]; then
    echo "== FMUComplianceChecker (FMI Library $FMIL_TAG)"
    unpack "$SOURCES/FMUComplianceChecker" "" "$WORK/fmuchk-src"
    fmil_gd=$(git_dir "$SOURCES/fmi-library")
    if [ -z "$fmil_gd" ]; then  # a plain tree: make it a repository the ExternalProject can clone
        unpack "$SOURCES/fmi-library" "" "$WORK/fmil-repo"
        git -C "$WORK/fmil-repo" init -q
        git -C "$WORK/fmil-repo" add -A
        git -C "$WORK/fmil-repo" -c user.name=build -c user.email=build@localhost commit -qm sources
        git -C "$WORK/fmil-repo" tag -f "$FMIL_TAG"
        fmil_gd=$WORK/fmil-repo/.git
    fi
    sed -i "s|GIT_REPOSITORY \"https://github.com/modelon-community/fmi-library.git\"|GIT_REPOSITORY \"file://$fmil_gd\"|" \
        "$WORK/fmuchk-src/CMakeLists.txt"
    grep -q "file://$fmil_gd" "$WORK/fmuchk-src/CMakeLists.txt" || { echo "could not point the checker at the local FMI Library" >&2; exit 3; }
    rm -rf "$WORK/fmuchk-build"; mkdir -p "$WORK/fmuchk-build"
    # FMIL 2.0.3 predates GCC 10's -fno-common default
    (cd "$WORK/fmuchk-build" &&
        cmake -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_FLAGS="-fcommon -w" \
              -DFMUCHK_INSTALL_PREFIX="$WORK/fmuchk-install" ../fmuchk-src > cmake.log &&
        make -j"$JOBS" > make.log 2>&1 && make install > install.log 2>&1) ||
        { echo "building the compliance checker failed; logs in $WORK/fmuchk-build" >&2; exit 3; }
    exe=$(find "$WORK/fmuchk-install" -type f -name 'fmuCheck.*' | head -n1)
    [ -n "$exe" ] || { echo "no fmuCheck.* installed" >&2; exit 3; }
    cp "$exe" "$CACHE/bin/fmuCheck"
fi

# --- fmusim of the Reference FMUs ----------------------------------------------------------------
if [ ! -x "$CACHE/bin/fmusim" ]; then
    echo "== fmusim (Reference-FMUs $REFERENCE_TAG)"
    unpack "$SOURCES/Reference-FMUs" "$REFERENCE_TAG" "$WORK/reference-src" src/ include/ fmusim/ LICENSE.txt
    unpack "$SOURCES/zlib" "" "$WORK/zlib-src" contrib/minizip
    [ -f /usr/include/cvode/cvode.h ] || { echo "needs libsundials-dev" >&2; exit 2; }
    [ -f /usr/include/libxml2/libxml/parser.h ] || { echo "needs libxml2-dev" >&2; exit 2; }
    R=$WORK/reference-src
    M=$WORK/zlib-src/contrib/minizip
    srcs="$R/src/FMI.c $R/src/FMI1.c $R/src/FMI2.c $R/src/FMI3.c $R/src/structured_variable_name.yy.c
          $R/src/structured_variable_name.tab.c $M/ioapi.c $M/unzip.c"
    for f in "$R"/fmusim/*.c; do srcs="$srcs $f"; done
    # Debian 12 ships SUNDIALS 6.4, whose SUNContext_Create takes a void * communicator where 7.x
    # takes SUN_COMM_NULL; the rest of the CVODE calls fmusim makes are the same in both.
    cc -std=gnu99 -O2 -w -DFMUSIM_VERSION="\"$REFERENCE_TAG\"" -DSUN_COMM_NULL=NULL \
        -I "$R/fmusim" -I "$R/include" -I /usr/include/libxml2 -I "$M" $srcs \
        -o "$CACHE/bin/fmusim" -lsundials_cvode -lsundials_nvecserial -lsundials_sunmatrixdense \
        -lsundials_sunlinsoldense -lxml2 -lz -ldl -lm ||
        { echo "building fmusim failed" >&2; exit 3; }
fi

echo "checkers in $CACHE/bin:"
ls -l "$CACHE/bin"

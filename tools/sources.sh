# Shared by tools/build_checkers.sh and tools/build_omsimulator.sh (sourced, not run): the checks of
# what a build needs and a clean copy of sources from a git repository or a plain tree.

# require_sources SOURCES NAME...: each SOURCES/NAME exists (exit 2 naming the first that does not)
require_sources() {
    local sources=$1 name
    shift
    for name in "$@"; do
        [ -e "$sources/$name" ] || { echo "missing $sources/$name" >&2; exit 2; }
    done
}

# require_tools TOOL...: each is on PATH (exit 2 naming the Debian packages that bring them)
require_tools() {
    local tool
    for tool in "$@"; do
        command -v "$tool" >/dev/null || { echo "needs $tool (apt-get install cmake build-essential git)" >&2; exit 2; }
    done
}

git_dir() {  # the git directory of a repository (bare or not), or nothing for a plain tree
    git -C "$1" rev-parse --absolute-git-dir 2>/dev/null || true
}

# unpack SRC REF DEST [PATH...]: a clean copy of the sources at REF (HEAD if empty) in DEST,
# only the given paths if any (a mirror may lack large files nobody here needs); a plain tree is
# copied whole
unpack() {
    local src=$1 ref=$2 dest=$3 gd
    shift 3
    rm -rf "$dest"; mkdir -p "$dest"
    gd=$(git_dir "$src")
    if [ -n "$gd" ]; then
        git --git-dir="$gd" archive "${ref:-HEAD}" "$@" | tar -x -C "$dest"
    else
        cp -a "$src/." "$dest/"
    fi
}

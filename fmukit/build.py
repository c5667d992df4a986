"""Compile a model against the shared FMI layer for every platform, package the FMU and check it.

What the toolkit guarantees by construction is not re-checked on every build: modelDescription.xml is
generated from a checked :class:`ModelTable`, so it is validated in full with fmpy.validate_fmu once per
variable table (the description without start values and date; the build cache remembers it), and
every build checks only what it cannot guarantee: that the XML parses, that every platform's binary
is in place and that the archive lists what a tool looks for.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Sequence
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

from ..common.errors import FmuBuildError
from ..common.files import atomic_write, output_path
from .codegen import config_header
from .describe import build_description, model_description
from .docs import Documentation, build_notes, host_build_command, icon_png, index_html
from .platforms import CFLAGS as PLATFORM_CFLAGS
from .platforms import BuildCache, build_binaries, resolve_platforms
from .table import ModelTable

C_DIR = Path(__file__).with_name("c")
FMI_HEADER_DIR = Path(fmpy.__file__).with_name("c-code")

#: The shared layer, per FMI version: copied into sources/ of every FMU.
SHARED_FILES = {
    2: ("fmu_model.h", "fmu_core.h", "fmu_core.c", "fmi2_functions.c"),
    3: ("fmu_model.h", "fmu_core.h", "fmu_core.c", "fmi3_functions.c"),
}
FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}

#: -fvisibility=hidden keeps model_* and fmu_* private to each binary, so two
#: FMUs loaded into one process cannot bind to each other's functions; only
#: the FMI functions (marked by the FMI headers) are exported.
#: The flags of a host build by hand (with the local cc, as documentation/build.txt shows); the FMU
#: builds use fmukit.platforms.CFLAGS and add -shared, -fPIC per target.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden")
#: What full validation means: "once" per variable table (default), "always", or "never" (only the
#: build's own checks; for benchmarks of the build itself).
VALIDATE = ("once", "always", "never")

FMI_HEADERS_LICENSE = """\
The FMI header files in this folder (fmi2*.h, fmi3*.h) are copied unchanged
from FMPy, which ships the headers of the FMI standard:

Copyright (C) 2008-2011 MODELISAR consortium,
              2012-2023 Modelica Association Project "FMI"
              All rights reserved.

This file is licensed by the copyright holders under the 2-Clause BSD License
(https://opensource.org/licenses/BSD-2-Clause):

Redistribution and use in source and binary forms, with or without
modification, are permitted provided that the following conditions are met:

- Redistributions of source code must retain the above copyright notice,
 this list of conditions and the following disclaimer.

- Redistributions in binary form must reproduce the above copyright notice,
 this list of conditions and the following disclaimer in the documentation
 and/or other materials provided with the distribution.

THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS
"AS IS" AND ANY EXPRESS OR IMPLIED WARRANTIES, INCLUDING, BUT NOT LIMITED
TO, THE IMPLIED WARRANTIES OF MERCHANTABILITY AND FITNESS FOR A PARTICULAR
PURPOSE ARE DISCLAIMED. IN NO EVENT SHALL THE COPYRIGHT HOLDER OR
CONTRIBUTORS BE LIABLE FOR ANY DIRECT, INDIRECT, INCIDENTAL, SPECIAL,
EXEMPLARY, OR CONSEQUENTIAL DAMAGES (INCLUDING, BUT NOT LIMITED TO,
PROCUREMENT OF SUBSTITUTE GOODS OR SERVICES; LOSS OF USE, DATA, OR PROFITS;
OR BUSINESS INTERRUPTION) HOWEVER CAUSED AND ON ANY THEORY OF LIABILITY,
WHETHER IN CONTRACT, STRICT LIABILITY, OR TORT (INCLUDING NEGLIGENCE OR
OTHERWISE) ARISING IN ANY WAY OUT OF THE USE OF THIS SOFTWARE, EVEN IF
ADVISED OF THE POSSIBILITY OF SUCH DAMAGE.
"""


def build_fmu(table: ModelTable, model_c_files: Sequence[str | os.PathLike], out_path: str | os.PathLike,
              fmi_version: int = 2, *, platforms: str | Sequence[str] = "all", cc: str | None = None,
              cflags: Sequence[str] = PLATFORM_CFLAGS, documentation: Documentation | None = None,
              icon: str = "planner", validate: str = "once", cache: BuildCache | None = None) -> Path:
    """Build, package and check the FMU of ``table`` and return its path.

    ``model_c_files`` are the model's own files: .c files are compiled, .h
    files only copied; all go flat into sources/ next to the generated config.h,
    the shared layer and the FMI headers. ``platforms``: "all" = every platform of the standard;
    "host" = this machine only; or names of fmukit.platforms.TARGETS
    (``cc`` as in fmukit.platforms.build_binaries). The FMU is assembled in a temporary
    folder and only moved to ``out_path`` once it passed its checks, so a failed build leaves
    nothing behind (nor an old FMU changed).
    """
    if fmi_version not in (2, 3):
        raise ValueError("fmi_version must be 2 or 3")
    if validate not in VALIDATE:
        raise ValueError(f"validate = {validate!r}: must be one of {VALIDATE}")
    names = resolve_platforms(platforms, fmi_version)
    model_files = [Path(f) for f in model_c_files]
    _check_model_files(model_files, fmi_version)
    out_path = output_path(out_path)  # fail before compiling, not after
    identifier = table.model_identifier
    cache = cache if cache is not None else BuildCache()  # no cache: compiled afresh

    files: dict[str, bytes] = {f.name: f.read_bytes() for f in model_files}
    files.update({name: (C_DIR / name).read_bytes() for name in SHARED_FILES[fmi_version]})
    files.update({name: (FMI_HEADER_DIR / name).read_bytes() for name in FMI_HEADERS[fmi_version]})
    files["config.h"] = config_header(table).encode()
    c_files = [f.name for f in model_files if f.suffix == ".c"]
    c_files += [n for n in SHARED_FILES[fmi_version] if n.endswith(".c")]

    with tempfile.TemporaryDirectory(prefix=f"{identifier}-") as tmp:
        root = Path(tmp, "fmu")
        sources = root / "sources"
        sources.mkdir(parents=True)
        for name, data in files.items():
            (sources / name).write_bytes(data)
        (sources / "FMI_HEADERS_LICENSE.txt").write_text(FMI_HEADERS_LICENSE)
        compile_from = sources
        if not _all_cached(sources, names, cc, cflags, cache):
            compile_from = source_tree(files, cache) or sources

        build_binaries(compile_from, c_files, root, identifier, names, fmi_version, cc=cc, cflags=cflags,
                       cache=cache)

        if fmi_version == 2:
            xml = model_description(table, 2, source_files=c_files)
        else:
            xml = model_description(table, 3)
            (sources / "buildDescription.xml").write_text(build_description(table, c_files))
        (root / "modelDescription.xml").write_text(xml)
        _documentation(root, table, documentation or Documentation(), fmi_version, names, c_files, icon)

        packed = Path(tmp, identifier + ".fmu")
        with zipfile.ZipFile(packed, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(root).as_posix())
        _check(packed, xml, identifier, fmi_version, names, validate, cache)

        # atomic: readers see the old FMU or the new one
        return atomic_write(out_path, lambda part: shutil.copyfile(packed, part))


#: Trees of compiled sources beyond the most recently used SOURCE_TREES_KEPT are removed by the next build
#: that writes one (none used in the last hour: a concurrent build may be compiling from it).
SOURCE_TREES_KEPT = 200


def _all_cached(sources: Path, names: Sequence[str], cc: str | None, cflags: Sequence[str],
                cache: BuildCache) -> bool:
    """Whether the build cache holds every platform's binary (then nothing is compiled: no source tree is
    needed). The compiler is chosen as fmukit.platforms.build_binaries chooses it; a wrong guess only
    costs a source tree."""
    from .platforms import TARGETS, compiler_identity, zig_available

    if cache.root is None:
        return False
    for name in names:
        target = TARGETS[name]
        use = cc if cc is not None else ("zig" if zig_available() else "cc")
        entry = cache.path(BuildCache.key(target, compiler_identity(use), cflags, sources), target)
        if entry is None or not entry.is_file():
            return False
    return True


def source_tree(files: dict[str, bytes], cache: BuildCache) -> Path | None:
    """A folder holding exactly ``files`` at a path that depends only on their names and contents, or None.

    The compilers' own caches (zig's above all) key a compiled file by its path and its inode as well as
    its content, so sources written afresh into a temporary folder miss them on every build (a full
    compile per target: benchmarks/bench_reproduce.py's cold runs). Compiled from here, an FMU whose binary is not in
    the build cache (an empty or new one) still reuses what the compiler has cached. A tree is written
    once, to a temporary name renamed into place (concurrent builds of the same sources share it), never
    changed, and removed when SOURCE_TREES_KEPT newer ones exist. Any OSError: None (the build compiles from its
    temporary folder, as it would without this)."""
    base = cache.source_trees  # None: the cache or its trees are off
    if base is None:
        return None
    h = hashlib.sha256(b"fmukit source tree 1")
    for name in sorted(files):
        h.update(b"\0" + name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    tree = base / h.hexdigest()[:32]
    try:
        if not tree.is_dir():
            base.mkdir(parents=True, exist_ok=True)
            part = Path(tempfile.mkdtemp(dir=base, prefix=".part-"))
            try:
                for name, data in files.items():
                    (part / name).write_bytes(data)
                os.chmod(part, 0o755)
                os.rename(part, tree)
            except BaseException as exc:  # Ctrl-C too: no hidden .part- folder stays in the cache
                shutil.rmtree(part, ignore_errors=True)
                if not isinstance(exc, OSError) or not tree.is_dir():  # not another build's tree meanwhile
                    raise
        os.utime(tree)  # used now: the last to be pruned
        _prune_source_trees(base, keep=tree)
    except OSError:
        return None
    return tree


def _prune_source_trees(base: Path, keep: Path) -> None:
    import time

    try:
        entries = [(e.stat().st_mtime, e.path) for e in os.scandir(base)
                   if e.is_dir(follow_symlinks=False) and not e.name.startswith(".")]
    except OSError:
        return
    recent = time.time() - 3600
    for mtime, path in sorted(entries, reverse=True)[SOURCE_TREES_KEPT:]:
        if path != str(keep) and mtime < recent:
            shutil.rmtree(path, ignore_errors=True)


def _documentation(root: Path, table: ModelTable, doc: Documentation, fmi_version: int, names: Sequence[str],
                   c_files: Sequence[str], icon: str) -> None:
    folder = "linux64" if fmi_version == 2 else "x86_64-linux"
    command = host_build_command(table.model_identifier, c_files, folder)
    docs = root / "documentation"
    docs.mkdir()
    (docs / "index.html").write_text(index_html(table, doc, fmi_version=fmi_version, platforms=names,
                                                source_files=c_files, build_command=command))
    (docs / "build.txt").write_text(build_notes(table, c_files, fmi_version, command))
    png = icon_png(icon)
    if fmi_version == 2:
        (root / "model.png").write_bytes(png)
    else:
        (root / "terminalsAndIcons").mkdir()
        (root / "terminalsAndIcons" / "icon.png").write_bytes(png)


#: Attributes that change from build to build of one variable table without changing what
#: fmpy.validate_fmu judges (start values are checked against min/max when declared).
_VOLATILE = re.compile(r'\s(?:start|generationDateAndTime|guid|instantiationToken)="[^"]*"')


def _check(packed: Path, xml: str, identifier: str, fmi_version: int, names: Sequence[str], validate: str,
           cache: BuildCache) -> None:
    """What every build checks, plus fmpy.validate_fmu when ``validate`` asks for it."""
    try:
        ET.fromstring(xml.encode())
    except ET.ParseError as e:
        raise FmuBuildError(f"{identifier}: modelDescription.xml does not parse: {e}") from e
    from .platforms import TARGETS

    with zipfile.ZipFile(packed) as zf:
        listed = set(zf.namelist())
    wanted = {"modelDescription.xml", "documentation/index.html"}
    for name in names:
        target = TARGETS[name]
        folder = name if fmi_version == 3 else target.fmi2
        wanted.add(f"binaries/{folder}/{identifier}{target.extension}")
    missing = sorted(wanted - listed)
    if missing:
        raise FmuBuildError(f"{identifier}: the archive lacks {', '.join(missing)}")
    if validate == "never":
        return
    fact = None
    if validate == "once":
        digest = hashlib.sha256(_VOLATILE.sub("", xml).encode()).hexdigest()
        fact = cache.marker(f"validated-{digest}")
        if fact is not None and fact.is_file():
            return
    problems = validate_fmu(str(packed))
    if problems:
        raise FmuBuildError(f"fmpy.validate_fmu found {len(problems)} problem(s) in {identifier}:\n"
                            + "\n".join(problems), problems=problems)
    if fact is not None:
        try:
            fact.parent.mkdir(parents=True, exist_ok=True)
            fact.write_text("fmpy.validate_fmu: no problems\n")
        except OSError:
            pass


def compile_sources(sources: Path, c_files: Sequence[str], binary: Path, *, cc: str = "cc",
                    cflags: Sequence[str] = PLATFORM_CFLAGS) -> None:
    """Compile ``c_files`` (names in ``sources``) into the shared library ``binary`` for this
    machine with the local compiler ``cc`` (no cache; fmukit.platforms builds the FMUs' binaries)."""
    from .platforms import TARGETS, compile_command, host_platform

    target = TARGETS[host_platform()]
    cmd = compile_command(target, cc, sources, c_files, binary, cflags)
    try:
        result = subprocess.run(cmd, capture_output=True, text=True, cwd=sources)
    except FileNotFoundError as e:
        raise FmuBuildError(f"C compiler {cc!r} not found") from e
    if result.returncode != 0:
        output = (result.stdout + result.stderr).strip()
        raise FmuBuildError(f"compiling {binary.stem} failed:\n$ {' '.join(cmd)}\n{output}",
                            compiler_output=output)


def _check_model_files(files: list[Path], fmi_version: int) -> None:
    if not any(f.suffix == ".c" for f in files):
        raise ValueError("model_c_files must contain at least one .c file")
    reserved = {"config.h", *SHARED_FILES[fmi_version], *FMI_HEADERS[fmi_version]}
    seen = set()
    for f in files:
        if f.suffix not in (".c", ".h"):
            raise ValueError(f"{f}: model files must be .c or .h")
        if not f.is_file():
            raise FileNotFoundError(f)
        if f.name in reserved or f.name in seen:
            raise ValueError(f"{f}: the name {f.name!r} is taken in sources/")
        seen.add(f.name)

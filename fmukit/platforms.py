"""Binaries for every desktop platform, cross-compiled with zig's C toolchain, and a build cache.

``ziglang`` (PyPI, the optional extra ``platforms``) carries a Clang-based C compiler with the C
runtimes of every target, so one Linux machine builds each FMU binary:

================  ===========  ===========================  =====================================
FMI 3 folder      FMI 2        zig target                   the binary links only
================  ===========  ===========================  =====================================
x86_64-linux      linux64      x86_64-linux-gnu.2.17        libc, libm (symbol versions <= 2.17)
aarch64-linux     --           aarch64-linux-gnu.2.17       libc, libm (symbol versions <= 2.17)
x86_64-windows    win64        x86_64-windows-gnu           KERNEL32 and the UCRT api-ms-win-crt-*
x86_64-darwin     darwin64 *   x86_64-macos.10.13           libSystem (macOS 10.13 and later)
aarch64-darwin    darwin64 *   aarch64-macos.11.0           libSystem (macOS 11.0 and later)
================  ===========  ===========================  =====================================

FMI 2 names no ARM platform: its ``darwin64`` folder holds a universal (fat) Mach-O made here from
the x86_64 and arm64 builds (:func:`fat_macho`, the layout of Apple's ``lipo``), so the FMU loads on
Intel and Apple-silicon Macs; ``aarch64-linux`` has no FMI 2 folder and is left out there.

A zig target without a version means zig's default, macOS 15.0, so the Mac targets name their
minimum (:data:`MACOS_MIN`). zig 0.17's C runtime reaches down to 10.7 (x86_64) and 11.0 (arm64, the
first release for Apple silicon); x86_64 stops at 10.13, the oldest deployment target Apple's own
toolchain (Xcode 14 and later) still builds for, so nothing older is tested with today's tools.
Below 10.14 zig writes LC_VERSION_MIN_MACOSX, as Apple's ld64 does, instead of LC_BUILD_VERSION.

zig's Mach-O linker writes LC_LOAD_DYLINKER into every image, dylibs too; Apple's ld64 writes it
only into executables (the one image that names its dynamic linker). No flag turns it off, so
:func:`drop_load_dylinker` removes it after linking and re-hashes the ad-hoc code signature of the
arm64 slice over the changed header page.

Every binary is cached by content (:class:`BuildCache`): the key hashes every source file, the
flags, the compiler's identity and the target, so a rebuild of an unchanged FMU costs a file copy.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import struct
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from ..common.errors import FmuBuildError as BuildError
from ..common.errors import InputError
from ..common.files import atomic_write

#: Warnings are errors and only the FMI functions (marked by the FMI headers) are visible, so two
#: FMUs in one process cannot bind to each other's model_* and fmu_* functions.
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden")
#: What is done to a binary after linking, per system (part of the cache key)
POST_LINK = {"darwin": ("drop LC_LOAD_DYLINKER 1",)}


@dataclass(frozen=True)
class Target:
    """One platform an FMU binary is built for."""

    name: str  # FMI 3 platform tuple, the folder under binaries/
    fmi2: str | None  # FMI 2 folder, None where FMI 2 has no name for the platform
    zig: str  # zig's -target
    extension: str
    host_cc: bool = False  # the local cc can build it (the machine's own platform)

    @property
    def system(self) -> str:
        return self.name.split("-", 1)[1]


#: The oldest macOS each Mac binary loads on, written into its LC_VERSION_MIN_MACOSX / LC_BUILD_VERSION.
MACOS_MIN = {"x86_64-darwin": (10, 13), "aarch64-darwin": (11, 0)}

TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("x86_64-linux", "linux64", "x86_64-linux-gnu.2.17", ".so"),
    Target("aarch64-linux", None, "aarch64-linux-gnu.2.17", ".so"),
    Target("x86_64-windows", "win64", "x86_64-windows-gnu", ".dll"),
    Target("x86_64-darwin", "darwin64", "x86_64-macos.{}.{}".format(*MACOS_MIN["x86_64-darwin"]), ".dylib"),
    Target("aarch64-darwin", "darwin64", "aarch64-macos.{}.{}".format(*MACOS_MIN["aarch64-darwin"]), ".dylib"),
)}
ALL = tuple(TARGETS)
#: The FMI 2 folder names, accepted where platforms are chosen
FMI2_ALIASES = {"linux64": ("x86_64-linux",), "win64": ("x86_64-windows",),
                "darwin64": ("x86_64-darwin", "aarch64-darwin")}
#: Every name a platform list may hold (resolve_platforms)
PLATFORM_NAMES = ("all", "host", *ALL, *FMI2_ALIASES)
#: The oldest glibc whose symbol versions the Linux binaries may use (RHEL 7, SLES 12, Ubuntu 14.04).
GLIBC = (2, 17)


def host_platform() -> str:
    """The FMI 3 platform tuple of this machine (the one the host-only build makes)."""
    import platform as _platform

    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(_platform.machine().lower(), _platform.machine().lower())
    system = {"linux": "linux", "win32": "windows", "darwin": "darwin"}.get(sys.platform, sys.platform)
    return f"{machine}-{system}"


def resolve_platforms(platforms: str | Iterable[str] | None, fmi_version: int) -> tuple[str, ...]:
    """The FMI 3 platform names to build: None or "all" = every platform, "host" = this machine's,
    or names from :data:`TARGETS` (comma-separated in a string). FMI 2 drops aarch64-linux (no name)."""
    if platforms is None or platforms == "all":
        names = list(ALL)
    else:
        raw = platforms.split(",") if isinstance(platforms, str) else list(platforms)
        names = []
        for name in (n.strip() for n in raw):
            name = host_platform() if name == "host" else name
            if name == "all":
                names += ALL
            elif name in FMI2_ALIASES:
                names += FMI2_ALIASES[name]
            elif name not in TARGETS:
                raise InputError(f"platform {name!r}: must be 'all', 'host' or one of {', '.join(ALL)} "
                                 f"(or the FMI 2 names {', '.join(FMI2_ALIASES)})")
            else:
                names.append(name)
    names = list(dict.fromkeys(names))
    if fmi_version == 2:
        dropped = [n for n in names if TARGETS[n].fmi2 is None]
        names = [n for n in names if TARGETS[n].fmi2 is not None]
        if not names:
            raise InputError(f"platforms {', '.join(dropped)}: FMI 2 has no folder for them; use FMI 3")
    if not names:
        raise InputError("no platform selected")
    return tuple(names)


# ---- compilers -----------------------------------------------------------------------------------------


def zig_available() -> bool:
    try:
        metadata.version("ziglang")
    except metadata.PackageNotFoundError:
        return False
    return True


@lru_cache(maxsize=None)
def compiler_identity(cc: str) -> str:
    """What the build cache keys a compiler by: zig's package version, or the first line of --version."""
    if cc == "zig":
        return "ziglang " + metadata.version("ziglang")
    path = shutil.which(cc)
    if path is None:
        return f"{cc} (missing)"
    out = subprocess.run([path, "--version"], capture_output=True, text=True)
    return f"{os.path.realpath(path)}: {(out.stdout or out.stderr).splitlines()[0] if out.returncode == 0 else '?'}"


def compile_command(target: Target, cc: str, sources: Path, c_files: Sequence[str], binary: Path,
                    cflags: Sequence[str] = CFLAGS) -> list[str]:
    """The compiler call that builds ``binary`` for ``target`` from ``c_files`` in ``sources``."""
    if cc == "zig":
        head = [sys.executable, "-m", "ziglang", "cc", "-target", target.zig]
    else:
        head = [cc]
    cmd = [*head, *cflags, "-shared", "-I", str(sources), *(str(sources / f) for f in c_files), "-o", str(binary)]
    if target.system == "linux":
        # --no-undefined: a missing model function fails here, not when the FMU is loaded
        cmd += ["-fPIC", "-Wl,--no-undefined", "-lm"]
    if target.system == "darwin":  # the install name, not the temporary path it was linked at
        cmd.append(f"-Wl,-install_name,@rpath/{binary.name}")
    if cc == "zig":
        cmd.append("-s")  # no symbol table or debug info: the binaries are what the user downloads
    return cmd


# ---- the build cache -----------------------------------------------------------------------------------


class BuildCache:
    """Content-addressed store of compiled binaries: key = sha256 of (target, compiler, flags, every source).

    A hit is a file copy. Entries are written to a temporary name and renamed, so concurrent builds
    (several test processes) never see half a binary. ``hits``/``misses`` count this object's lookups.
    ``root`` None: no cache (every build compiles). ``source_trees``: the folder of
    :func:`fmukit.build.source_tree` (None: each build compiles from a temporary folder); the caller
    chooses both, the toolkit reads no setting of its own.
    """

    VERSION = b"fmukit-build-cache 1"

    def __init__(self, root: str | os.PathLike | None = None, source_trees: str | os.PathLike | None = None):
        self.root = Path(root) if root is not None else None
        self.source_trees = Path(source_trees) if source_trees is not None and root is not None else None
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(target: Target, compiler: str, cmd_flags: Sequence[str], sources: Path) -> str:
        h = hashlib.sha256(BuildCache.VERSION)
        for part in (target.name, target.zig, compiler, *cmd_flags, *POST_LINK.get(target.system, ())):
            h.update(b"\0" + part.encode())
        for path in sorted(p for p in sources.iterdir() if p.suffix in (".c", ".h")):
            h.update(b"\1" + path.name.encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
        return h.hexdigest()

    def path(self, key: str, target: Target) -> Path | None:
        return None if self.root is None else self.root / key[:2] / (key + target.extension)

    def get(self, key: str, target: Target, dest: Path) -> bool:
        entry = self.path(key, target)
        if entry is not None and entry.is_file():
            shutil.copyfile(entry, dest)
            self.hits += 1
            return True
        self.misses += 1
        return False

    def put(self, key: str, target: Target, binary: Path) -> None:
        entry = self.path(key, target)
        if entry is None:
            return
        try:
            entry.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(entry, lambda part: shutil.copyfile(binary, part))  # removes its part on Ctrl-C too
        except OSError:  # a read-only or full cache only costs the next build its compile
            pass

    def marker(self, name: str) -> Path | None:
        """A file that records a fact about content (e.g. a model description that validated clean)."""
        return None if self.root is None else self.root / "facts" / name


# ---- building ------------------------------------------------------------------------------------------


def build_binaries(sources: Path, c_files: Sequence[str], out_dir: Path, identifier: str,
                   platforms: Sequence[str], fmi_version: int, *, cc: str | None = None,
                   cflags: Sequence[str] = CFLAGS, cache: BuildCache | None = None, jobs: int = 2) -> list[Path]:
    """Compile the binaries of ``platforms`` into ``out_dir``/binaries/<folder>/ and return their paths.

    ``cc``: None uses zig for every target (the local ``cc`` for the host platform when ziglang is
    missing); "zig" forces zig; any other name is a local compiler, only for the host platform.
    """
    cache = cache if cache is not None else BuildCache()
    host = host_platform()
    jobs_list = []
    for name in platforms:
        target = TARGETS[name]
        use = cc
        if use is None:
            use = "zig" if zig_available() else ("cc" if name == host else None)
        if use is None:
            raise BuildError(f"building for {name} needs zig's C compiler: pip install ziglang, "
                             "or build for the host only (--platforms host)")
        if use == "zig" and not zig_available():
            raise BuildError("cc='zig' needs the ziglang package: pip install ziglang")
        if use != "zig" and name != host:
            raise BuildError(f"the compiler {use!r} only builds for this machine ({host}), not {name}")
        jobs_list.append((target, use))

    def one(job) -> tuple[Target, Path]:
        target, use = job
        key = BuildCache.key(target, compiler_identity(use), cflags, sources)
        with tempfile.TemporaryDirectory(prefix=f"{identifier}-{target.name}-") as tmp:
            binary = Path(tmp, identifier + target.extension)
            if not cache.get(key, target, binary):
                cmd = compile_command(target, use, sources, c_files, binary, cflags)
                try:
                    result = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
                except FileNotFoundError as e:
                    raise BuildError(f"C compiler {cmd[0]!r} not found") from e
                if result.returncode != 0 or not binary.is_file():
                    output = (result.stdout + result.stderr).strip()
                    raise BuildError(f"compiling {identifier} failed for {target.name}:\n$ {' '.join(cmd)}\n{output}",
                                     compiler_output=output)
                if target.system == "darwin":
                    binary.write_bytes(drop_load_dylinker(binary.read_bytes()))
                cache.put(key, target, binary)
            staged = out_dir / ".staged" / target.name / binary.name
            staged.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(binary, staged)
        return target, staged

    with ThreadPoolExecutor(max_workers=max(1, min(jobs, len(jobs_list)))) as pool:
        built = list(pool.map(one, jobs_list))

    placed: list[Path] = []
    darwin = {}
    for target, staged in built:
        if fmi_version == 2 and target.system == "darwin":
            darwin[target.name] = staged
            continue
        folder = target.name if fmi_version == 3 else target.fmi2
        dest = out_dir / "binaries" / folder / staged.name
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(staged, dest)
        placed.append(dest)
    if darwin:  # FMI 2 darwin64: one universal binary of what was built
        dest = out_dir / "binaries" / "darwin64" / (identifier + ".dylib")
        dest.parent.mkdir(parents=True, exist_ok=True)
        slices = [darwin[n] for n in ("x86_64-darwin", "aarch64-darwin") if n in darwin]
        if len(slices) == 1:
            shutil.move(slices[0], dest)
        else:
            dest.write_bytes(fat_macho([p.read_bytes() for p in slices]))
        placed.append(dest)
    shutil.rmtree(out_dir / ".staged", ignore_errors=True)
    return placed


# ---- universal Mach-O ----------------------------------------------------------------------------------

_MH_MAGIC_64 = 0xFEEDFACF
_FAT_MAGIC = 0xCAFEBABE


def fat_macho(slices: Sequence[bytes], align_log2: int = 14) -> bytes:
    """A universal Mach-O of thin 64-bit slices, as ``lipo -create`` writes it.

    Big-endian fat header (magic, count), one fat_arch (cputype, cpusubtype, offset, size, align)
    per slice, each slice at a 2^align_log2 (16 KiB, the arm64 page) boundary.
    """
    step = 1 << align_log2
    archs, offsets = [], []
    offset = step
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack_from("<IiI", data)
        if magic != _MH_MAGIC_64:
            raise ValueError("fat_macho: every slice must be a thin 64-bit little-endian Mach-O")
        archs.append(struct.pack(">iIIII", cputype, cpusubtype & 0x00FFFFFF, offset, len(data), align_log2))
        offsets.append(offset)
        offset = (offset + len(data) + step - 1) // step * step
    out = bytearray(offsets[-1] + len(slices[-1]))
    head = struct.pack(">II", _FAT_MAGIC, len(slices)) + b"".join(archs)
    out[: len(head)] = head
    for off, data in zip(offsets, slices):
        out[off: off + len(data)] = data
    return bytes(out)


# ---- the dylib's load commands -------------------------------------------------------------------------

_MH_DYLIB = 6
_LC_LOAD_DYLINKER = 0xE
_LC_CODE_SIGNATURE = 0x1D
_CS_EMBEDDED_SIGNATURE = 0xFADE0CC0
_CS_CODEDIRECTORY = 0xFADE0C02
_CS_HASHES = {1: hashlib.sha1, 2: hashlib.sha256}


def load_commands(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, cmd, cmdsize) of each load command of a thin 64-bit Mach-O."""
    magic, ncmds = struct.unpack_from("<I12xI", data)
    if magic != _MH_MAGIC_64:
        raise ValueError("not a thin 64-bit little-endian Mach-O")
    commands, offset = [], 32
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, offset)
        commands.append((offset, cmd, size))
        offset += size
    return commands


def drop_load_dylinker(data: bytes) -> bytes:
    """The dylib without LC_LOAD_DYLINKER, its code signature (if any) re-hashed; raises if not valid after."""
    filetype, ncmds, sizeofcmds = struct.unpack_from("<III", data, 12)
    drop = [c for c in load_commands(data) if c[1] == _LC_LOAD_DYLINKER]
    if filetype != _MH_DYLIB or not drop:
        return data
    out = bytearray(data)
    offset, _, size = drop[0]
    end = 32 + sizeofcmds
    out[offset:end] = out[offset + size:end] + bytes(size)  # later commands move up, the gap joins the padding
    struct.pack_into("<II", out, 16, ncmds - 1, sizeofcmds - size)
    _code_directories(out, rehash=True)
    problems = macho_problems(bytes(out))
    if problems:
        raise BuildError("dropping LC_LOAD_DYLINKER left an invalid dylib: " + "; ".join(problems))
    return bytes(out)


def macho_problems(data: bytes) -> list[str]:
    """What is wrong with a thin Mach-O's load command table and code signature hashes (empty: nothing)."""
    _, ncmds, sizeofcmds = struct.unpack_from("<III", data, 12)
    commands = load_commands(data)
    problems = []
    if sum(size for _, _, size in commands) != sizeofcmds:
        problems.append(f"the {ncmds} load commands do not add up to sizeofcmds {sizeofcmds}")
    problems += [f"code page {i} does not match its hash" for i in _code_directories(bytearray(data))]
    return problems


def _code_directories(data: bytearray, rehash: bool = False) -> list[int]:
    """The code pages whose hash in a code directory is wrong; with ``rehash``, they are rewritten first."""
    sig = [struct.unpack_from("<II", data, off + 8) for off, cmd, _ in load_commands(data) if cmd == _LC_CODE_SIGNATURE]
    if not sig:
        return []
    start = sig[0][0]
    magic, _, count = struct.unpack_from(">III", data, start)
    if magic != _CS_EMBEDDED_SIGNATURE:
        raise ValueError("LC_CODE_SIGNATURE does not point at an embedded signature")
    wrong = []
    for i in range(count):
        blob = start + struct.unpack_from(">II", data, start + 12 + 8 * i)[1]
        if struct.unpack_from(">I", data, blob)[0] == _CS_CODEDIRECTORY:
            wrong += _code_pages(data, blob, rehash)
    return wrong


def _code_pages(data: bytearray, cd: int, rehash: bool) -> list[int]:
    hash_offset, _, _, n_code, code_limit, hash_size, hash_type, _, page_log2 = struct.unpack_from(
        ">IIIIIBBBB", data, cd + 16)
    page = 1 << page_log2
    wrong = []
    for i in range(n_code):
        digest = _CS_HASHES[hash_type](data[i * page: min((i + 1) * page, code_limit)]).digest()[:hash_size]
        slot = cd + hash_offset + i * hash_size
        if rehash:
            data[slot: slot + hash_size] = digest
        elif data[slot: slot + hash_size] != digest:
            wrong.append(i)
    return wrong

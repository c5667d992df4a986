"""The Mac binaries: the oldest macOS they load on, read from each slice, and no LC_LOAD_DYLINKER
in a dylib (zig writes one; fmukit.platforms drops it and re-hashes the code signature).

Needs ziglang and LIEF (pip); skips, saying which, without them.
"""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from flatbeam.fmukit import build_fmu
from flatbeam.fmukit.examples.oscillator import MODEL_C, oscillator_table
from flatbeam.fmukit.platforms import (
    MACOS_MIN,
    TARGETS,
    BuildCache,
    Target,
    drop_load_dylinker,
    load_commands,
    macho_problems,
    zig_available,
)

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(not zig_available(), reason="ziglang is not installed")]
MAC = ("x86_64-darwin", "aarch64-darwin")
ARCH = {"x86_64": "x86_64-darwin", "arm64": "aarch64-darwin"}
LIB_C = '__attribute__((visibility("default"))) double f(double x) { return 2 * x; }\n'


def mac_slices(path: Path) -> list:
    """Every slice of a (thin or universal) Mach-O, as LIEF binaries."""
    lief = pytest.importorskip("lief", reason="LIEF (pip install lief) reads the Mach-O load commands")
    lief.logging.disable()
    fat = lief.MachO.parse(str(path))
    assert fat is not None, path
    return [fat.at(i) for i in range(fat.size)]


def minimum_macos(binary) -> tuple[int, int]:
    """The minimum macOS of one slice: LC_BUILD_VERSION's minos, else LC_VERSION_MIN_MACOSX's version."""
    if binary.has_build_version:
        return tuple(binary.build_version.minos[:2])
    assert binary.has_version_min, "the slice names no minimum macOS"
    return tuple(binary.version_min.version[:2])


def arch(binary) -> str:
    return ARCH[str(binary.header.cpu_type).split(".")[-1].lower()]


def commands(binary) -> list[str]:
    return [str(c.command).split(".")[-1] for c in binary.commands]


def zig_dylib(tmp_path: Path, target: str) -> Path:
    """A dylib as zig links it, before fmukit's post-link step."""
    src, out = tmp_path / "f.c", tmp_path / f"{target}.dylib"
    src.write_text(LIB_C)
    subprocess.run([sys.executable, "-m", "ziglang", "cc", "-target", target, "-shared", "-O2", "-s", str(src),
                    "-o", str(out)], check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def mac_fmus(tmp_path_factory) -> dict[int, Path]:
    out = tmp_path_factory.mktemp("mac")
    cache = BuildCache(out / "cache")  # a fresh cache: these binaries are linked now, not reused
    return {fmi: build_fmu(oscillator_table(), [MODEL_C], out / f"osc{fmi}.fmu", fmi, platforms=",".join(MAC),
                           cache=cache) for fmi in (2, 3)}


def fmu_mac_binaries(fmu: Path, tmp_path: Path) -> list[Path]:
    paths = []
    with zipfile.ZipFile(fmu) as zf:
        for name in zf.namelist():
            if name.startswith("binaries/") and name.endswith(".dylib"):
                paths.append(tmp_path / name.replace("/", "_"))
                paths[-1].write_bytes(zf.read(name))
    assert paths, f"{fmu.name} has no macOS binary"
    return paths


def check_mac_binary(path: Path) -> list[str]:
    """What keeps a Mac binary from loading on its platform's minimum macOS as a clean dylib."""
    problems = []
    for binary in mac_slices(path):
        name = arch(binary)
        if minimum_macos(binary) != MACOS_MIN[name]:
            problems.append(f"{path.name} ({name}) needs macOS {minimum_macos(binary)}, not {MACOS_MIN[name]}")
        if "LOAD_DYLINKER" in commands(binary):
            problems.append(f"{path.name} ({name}) carries LC_LOAD_DYLINKER")
    return problems


# ---- the targets ---------------------------------------------------------------------------------------


def test_the_mac_targets_name_their_minimum_macos():
    assert MACOS_MIN == {"x86_64-darwin": (10, 13), "aarch64-darwin": (11, 0)}
    for name in MAC:
        assert TARGETS[name].zig.endswith(".{}.{}".format(*MACOS_MIN[name]))


def test_the_cache_key_changes_with_the_target_version(tmp_path):
    (tmp_path / "a.c").write_text(LIB_C)
    old = Target("aarch64-darwin", "darwin64", "aarch64-macos", ".dylib")
    keys = {BuildCache.key(t, "zig", (), tmp_path) for t in (old, TARGETS["aarch64-darwin"])}
    assert len(keys) == 2  # a binary cached for zig's default 15.0 is not reused


# ---- the built FMUs ------------------------------------------------------------------------------------


@pytest.mark.parametrize("fmi", [2, 3])
def test_every_mac_slice_of_a_built_fmu_loads_on_the_minimum_macos(mac_fmus, fmi, tmp_path):
    binaries = fmu_mac_binaries(mac_fmus[fmi], tmp_path)
    assert sorted(arch(b) for p in binaries for b in mac_slices(p)) == sorted(MAC)
    for path in binaries:
        assert check_mac_binary(path) == [], path.name
        for binary in mac_slices(path):
            assert binary.header.file_type.name == "DYLIB"
            assert "ID_DYLIB" in commands(binary)


def test_the_check_fails_on_zig_defaults(tmp_path):
    """zig's unversioned target needs macOS 15.0 and keeps LC_LOAD_DYLINKER: both are reported."""
    path = zig_dylib(tmp_path, "aarch64-macos")
    assert minimum_macos(mac_slices(path)[0]) == (15, 0)
    assert check_mac_binary(path) == [f"{path.name} (aarch64-darwin) needs macOS (15, 0), not (11, 0)",
                                      f"{path.name} (aarch64-darwin) carries LC_LOAD_DYLINKER"]


# ---- dropping LC_LOAD_DYLINKER -------------------------------------------------------------------------


@pytest.mark.parametrize("target", ["x86_64-macos.10.13", "aarch64-macos.11.0"])
def test_dropping_the_dylinker_keeps_every_other_command_and_a_valid_signature(tmp_path, target):
    linked = zig_dylib(tmp_path, target)
    data = linked.read_bytes()
    assert macho_problems(data) == []  # the check reads zig's own signature as valid
    dropped = tmp_path / "dropped.dylib"
    dropped.write_bytes(drop_load_dylinker(data))
    assert len(dropped.read_bytes()) == len(data) and macho_problems(dropped.read_bytes()) == []
    before, after = mac_slices(linked)[0], mac_slices(dropped)[0]
    kept = [(str(c.command), bytes(c.data)) for c in before.commands if "DYLINKER" not in str(c.command)]
    assert [(str(c.command), bytes(c.data)) for c in after.commands] == kept
    assert len(after.commands) == len(before.commands) - 1
    assert drop_load_dylinker(dropped.read_bytes()) == dropped.read_bytes()  # nothing more to drop


def test_a_wrong_page_hash_is_reported(tmp_path):
    data = bytearray(drop_load_dylinker(zig_dylib(tmp_path, "aarch64-macos.11.0").read_bytes()))
    offset, _, size = load_commands(bytes(data))[-1]
    data[offset + size] ^= 1  # a byte of the header padding, in code page 0
    assert macho_problems(bytes(data)) == ["code page 0 does not match its hash"]


def test_the_build_notes_state_the_range(mac_fmus):
    with zipfile.ZipFile(mac_fmus[2]) as zf:
        notes = zf.read("documentation/build.txt").decode()
    assert "macOS 10.13 and later (x86_64) and 11.0 and later (arm64)" in notes
    assert "-mmacosx-version-min=10.13 (x86_64), -mmacosx-version-min=11.0 (arm64)" in notes

"""Every desktop platform in one FMU: archive layout, import/export tables, runs under Wine and
qemu-user, the build description, documentation, icon and metadata, the build cache, third-party
checkers and cross-check artefacts.

External tools each test needs (it skips, saying which, when one is missing):
- ziglang (pip; the ``test`` extra) for every cross build, LIEF (pip) for the binary tables;
- wine64 and qemu-user plus libc6-arm64-cross (apt) for the runs of the Windows and aarch64 binaries;
- fmuCheck and fmusim, built by ``tools/build_checkers.sh SOURCES`` into ~/.cache/flatbeam/checkers/bin
  (or $FLATBEAM_CHECKERS/bin).
"""
from __future__ import annotations

import html.parser
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi_harness import checker, rejected, slave2
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from test_macos import check_mac_binary

from flatbeam.fmu_planner.fmu import export as planner_export
from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.fmukit import ModelTable, build_fmu
from flatbeam.fmukit.examples.oscillator import MODEL_C, oscillator_table
from flatbeam.fmukit.platforms import TARGETS, BuildCache, fat_macho, resolve_platforms, zig_available
from flatbeam.plant import FiniteDifferenceBeam
from flatbeam.plant.fmu import export as plant_export

pytestmark = pytest.mark.fmu
ROOT = Path(__file__).resolve().parents[1]
needs_zig = pytest.mark.skipif(not zig_available(), reason="ziglang is not installed (pip install ziglang): "
                                                           "no cross builds")
FMI2_FOLDERS = {"linux64", "win64", "darwin64"}
FMI3_FOLDERS = set(TARGETS)
SYSTEM_OF_FOLDER = {"linux64": "linux", "win64": "windows", "darwin64": "darwin",
                    **{name: t.system for name, t in TARGETS.items()}}


@pytest.fixture(scope="module")
def plan2():
    beam, transfer = problem(2)
    return make_plan(beam, transfer)


@pytest.fixture(scope="module")
def exported(tmp_path_factory, plan2):
    """(kind, fmi) -> FMU with every platform of its standard, Problem 2 (the build cache makes a rerun cheap)."""
    if not zig_available():
        pytest.skip("ziglang is not installed (pip install ziglang): no cross builds")
    out = tmp_path_factory.mktemp("platforms")
    model = FiniteDifferenceBeam(plan2.beam, 150)
    fmus = {}
    for fmi in (2, 3):
        fmus["planner", fmi] = planner_export.build_planner_fmu(plan2, out / f"planner{fmi}.fmu", fmi,
                                                                platforms="all")
        fmus["plant", fmi] = plant_export.build_plant_fmu(model, out / f"plant{fmi}.fmu", fmi, platforms="all",
                                                          f0=0.4)
    return fmus


def _binaries(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as zf:
        return {n: zf.read(n) for n in zf.namelist() if n.startswith("binaries/") and not n.endswith("/")}


# ---- choosing platforms ------------------------------------------------------------------------------


def test_platform_names_resolve_and_bad_ones_are_named():
    assert resolve_platforms(None, 3) == tuple(TARGETS)
    assert "aarch64-linux" not in resolve_platforms("all", 2)  # FMI 2 has no name for it
    assert resolve_platforms("x86_64-windows, x86_64-linux", 3) == ("x86_64-windows", "x86_64-linux")
    assert resolve_platforms("win64,darwin64", 2) == ("x86_64-windows", "x86_64-darwin", "aarch64-darwin")
    with pytest.raises(ValueError, match="platform 'win32': must be"):
        resolve_platforms("win32", 3)
    with pytest.raises(ValueError, match="FMI 2 has no folder"):
        resolve_platforms("aarch64-linux", 2)


# ---- archive layout, binaries ------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["planner", "plant"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_archive_carries_every_platform_and_its_documents(exported, kind, fmi):
    fmu = exported[kind, fmi]
    identifier = f"flatbeam_{kind}"
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
    folders = {n.split("/")[1] for n in names if n.startswith("binaries/")}
    assert folders == (FMI2_FOLDERS if fmi == 2 else FMI3_FOLDERS)
    for folder in folders:
        ext = {"linux": ".so", "windows": ".dll", "darwin": ".dylib"}[SYSTEM_OF_FOLDER[folder]]
        assert f"binaries/{folder}/{identifier}{ext}" in names
        assert [n for n in names if n.startswith(f"binaries/{folder}/")] == [f"binaries/{folder}/{identifier}{ext}"]
    assert {"modelDescription.xml", "documentation/index.html", "documentation/build.txt"} <= names
    assert ("model.png" if fmi == 2 else "terminalsAndIcons/icon.png") in names
    assert (fmi == 3) == ("sources/buildDescription.xml" in names)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["planner", "plant"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_every_binary_links_only_its_c_runtime_and_exports_only_fmi(exported, kind, fmi, tmp_path):
    pytest.importorskip("lief", reason="LIEF (pip install lief) reads the import and export tables")
    from flatbeam.fmukit.binaries import check_binary, read_binary

    for name, data in _binaries(exported[kind, fmi]).items():
        path = tmp_path / name.replace("/", "_")
        path.write_bytes(data)
        folder = name.split("/")[1]
        assert check_binary(path, SYSTEM_OF_FOLDER[folder], fmi) == [], name
        slices = read_binary(path)
        if SYSTEM_OF_FOLDER[folder] == "darwin":  # the oldest macOS each slice names, no LC_LOAD_DYLINKER
            assert check_mac_binary(path) == [], name
        if folder == "darwin64":  # FMI 2: one universal binary of both Mac architectures
            assert sorted(s.arch for s in slices) == ["aarch64", "x86_64"]
        else:
            assert [s.arch for s in slices] == ["aarch64" if folder.startswith("aarch64") else "x86_64"], name


def test_check_binary_finds_a_foreign_import(tmp_path):
    """The table check can fail: a binary built with the local gcc against this machine's glibc."""
    pytest.importorskip("lief", reason="LIEF (pip install lief) reads the import and export tables")
    from flatbeam.fmukit.binaries import check_binary

    src = tmp_path / "x.c"
    src.write_text('#include <math.h>\n__attribute__((visibility("default"))) double fmi2Extra(double x)'
                   ' { return hypot(x, 2.0) + exp(x); }\n')
    lib = tmp_path / "x.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", str(src), "-o", str(lib), "-lm"], check=True)
    problems = check_binary(lib, "linux", 2)
    assert any("fmi2Extra" in p for p in problems)  # not an FMI function; and the real ones are missing
    assert any("GLIBC_2.29" in p or "newer than GLIBC_2.17" in p for p in problems)  # exp@GLIBC_2.29


def test_fat_macho_layout_matches_lipo():
    """Header fields as Apple's mach-o/fat.h defines them, slices at 16 KiB boundaries."""
    thin = []
    for cputype in (0x01000007, 0x0100000C):  # x86_64, arm64
        thin.append(struct.pack("<IiI", 0xFEEDFACF, cputype, 3) + bytes(100 + cputype % 7))
    fat = fat_macho(thin)
    magic, count = struct.unpack_from(">II", fat)
    assert (magic, count) == (0xCAFEBABE, 2)
    for i, data in enumerate(thin):
        cputype, _, offset, size, align = struct.unpack_from(">iIIII", fat, 8 + 20 * i)
        assert cputype == struct.unpack_from("<i", data, 4)[0] and align == 14 and offset % 16384 == 0
        assert fat[offset: offset + size] == data


@needs_zig
def test_host_build_is_the_zig_glibc_2_17_binary(tmp_path):
    """The FMUs the other tests load (platforms="host") carry zig's x86_64-linux-gnu.2.17 build."""
    pytest.importorskip("lief", reason="LIEF (pip install lief) reads the import and export tables")
    from flatbeam.fmukit.binaries import read_binary

    fmu = build_fmu(oscillator_table(), [MODEL_C], tmp_path / "osc.fmu", 2, platforms="host")
    lib = tmp_path / "osc.so"
    lib.write_bytes(_binaries(fmu)["binaries/linux64/oscillator.so"])
    versions = {v for _, v in read_binary(lib)[0].imports}
    assert versions and all(v.startswith("GLIBC_") for v in versions)
    assert max(tuple(int(p) for p in v[6:].split(".")[:2]) for v in versions) <= (2, 17)


# ---- the build cache ---------------------------------------------------------------------------------


def test_build_cache_makes_a_rebuild_free_and_keys_on_content(tmp_path):
    cache = BuildCache(tmp_path / "cache")
    first = build_fmu(oscillator_table(), [MODEL_C], tmp_path / "a.fmu", 2, platforms="host", cache=cache)
    assert (cache.hits, cache.misses) == (0, 1)
    again = build_fmu(oscillator_table(), [MODEL_C], tmp_path / "b.fmu", 2, platforms="host", cache=cache)
    assert (cache.hits, cache.misses) == (1, 1)  # no compiler run
    assert _binaries(first) == _binaries(again)
    build_fmu(oscillator_table((1.0, 4.0, 16.0)), [MODEL_C], tmp_path / "c.fmu", 2, platforms="host", cache=cache)
    assert cache.misses == 2  # another start value is another config.h
    build_fmu(oscillator_table(), [MODEL_C], tmp_path / "d.fmu", 2, platforms="host", cache=cache,
              cflags=("-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden"))
    assert cache.misses == 3  # other flags


def test_validation_runs_once_per_variable_table(tmp_path, monkeypatch):
    import flatbeam.fmukit.build as build_module

    calls = []
    real = build_module.validate_fmu
    monkeypatch.setattr(build_module, "validate_fmu", lambda path: calls.append(path) or real(path))
    cache = BuildCache(tmp_path / "cache")
    for k, stiffness in enumerate([(1.0, 4.0, 9.0), (1.0, 4.0, 9.0), (2.0, 4.0, 9.0)]):
        build_fmu(oscillator_table(stiffness), [MODEL_C], tmp_path / f"{k}.fmu", 2, platforms="host", cache=cache)
    assert len(calls) == 1  # start values alone do not change what validate_fmu judges
    build_fmu(oscillator_table(), [MODEL_C], tmp_path / "full.fmu", 2, platforms="host", cache=cache,
              validate="always")
    assert len(calls) == 2


# ---- fmpy.validate_fmu, build description, documents, metadata ---------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["planner", "plant"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_validate_fmu_is_clean_with_every_platform(exported, kind, fmi):
    assert validate_fmu(str(exported[kind, fmi])) == []


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["planner", "plant"])
def test_build_description_alone_rebuilds_the_fmu_on_the_host(exported, kind, tmp_path):
    """Compile what sources/buildDescription.xml lists, with its include folders, and the FMU runs
    the same as with its shipped binary."""
    fmu = exported[kind, 3]
    folder = Path(extract(fmu, tmp_path / "fmu"))
    root = ET.parse(folder / "sources" / "buildDescription.xml").getroot()
    config = root.find("BuildConfiguration")
    assert config.get("modelIdentifier") == f"flatbeam_{kind}"
    files = [f.get("name") for s in config.iter("SourceFileSet") for f in s.iter("SourceFile")]
    includes = [i.get("name") for i in config.iter("IncludeDirectory")] or ["."]
    assert set(files) == {p.name for p in (folder / "sources").glob("*.c")}  # every C file, nothing else
    libs = [f"-l{lib.get('name')}" for lib in config.iter("Library")]
    binary = folder / "binaries" / "x86_64-linux" / f"flatbeam_{kind}.so"
    shipped = binary.read_bytes()
    binary.unlink()
    subprocess.run(["cc", "-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden",
                    *(f"-I{folder / 'sources' / i}" for i in includes), *files, "-o", str(binary), *libs],
                   cwd=folder / "sources", check=True, capture_output=True)
    outputs = ["f", "tip"] if kind == "planner" else ["tip", "energy"]
    rebuilt = simulate_fmu(str(folder), stop_time=1.0, output_interval=0.01, output=outputs, fmi_type="CoSimulation")
    binary.write_bytes(shipped)
    original = simulate_fmu(str(folder), stop_time=1.0, output_interval=0.01, output=outputs, fmi_type="CoSimulation")
    for name in outputs:
        assert np.allclose(rebuilt[name], original[name], rtol=1e-12, atol=1e-15)


@pytest.mark.slow
def test_fmi2_build_notes_command_rebuilds_the_fmu(exported, tmp_path):
    fmu = exported["planner", 2]
    folder = Path(extract(fmu, tmp_path / "fmu"))
    notes = (folder / "documentation" / "build.txt").read_text()
    command = next(line.strip() for line in notes.splitlines() if line.strip().startswith("cc "))
    binary = folder / "binaries" / "linux64" / "flatbeam_planner.so"
    binary.unlink()
    subprocess.run(command.split(), cwd=folder, check=True, capture_output=True)
    r = simulate_fmu(str(folder), stop_time=3.0, output_interval=0.05, output=["f"])
    assert np.allclose(r["f"], make_plan(*problem(2)).signals(r["time"]).f, rtol=0, atol=1e-12)


class _Text(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.text, self.tags = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["planner", "plant"])
@pytest.mark.parametrize("fmi", [2, 3])
def test_documentation_and_icon(exported, kind, fmi, plan2):
    import matplotlib.image

    fmu = exported[kind, fmi]
    md = read_model_description(fmu)
    with zipfile.ZipFile(fmu) as zf:
        page = zf.read("documentation/index.html").decode()
        png = zf.read("model.png" if fmi == 2 else "terminalsAndIcons/icon.png")
    parser = _Text()
    parser.feed(page)
    text = " ".join(parser.text)
    from importlib import metadata

    assert f"flatbeam {metadata.version('flatbeam')}" in text
    assert re.search(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", text)
    for v in md.modelVariables:  # every interface variable is listed with its unit
        if v.causality in ("parameter", "input", "output"):
            family = v.name.split("[")[0]
            assert (v.name in text) or (f"{family}[1.." in text), v.name
    if kind == "planner":
        assert "T (start value)" in text and "3.0 s" in text and "N" in text and "start" in text
        assert repr(plan2.beam) in text
    assert any(tag == "polyline" and len(a["points"].split()) > 100 for tag, a in parser.tags)  # the plot
    image = matplotlib.image.imread(__import__("io").BytesIO(png), format="png")
    assert image.shape[:2] == (128, 128) and image.std() > 0.1


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_metadata_units_and_bounds(exported, fmi):
    for kind in ("planner", "plant"):
        fmu = exported[kind, fmi]
        root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
        from importlib import metadata

        for attr in ("author", "version", "copyright", "license"):
            assert root.get(attr), attr
        assert root.get("generationTool") == f"flatbeam {metadata.version('flatbeam')} (fmukit)"
        units = {u.get("name"): u for u in root.iter("Unit")}
        used = {e.get("unit") for e in root.iter() if e.get("unit")}
        assert used <= set(units)
        for name, u in units.items():
            assert u.find("BaseUnit") is not None and u.find("BaseUnit").attrib, name
        md = read_model_description(fmu)
        tunable = [v for v in md.modelVariables if v.causality == "parameter" and v.variability == "tunable"]
        assert tunable
        for v in tunable:
            assert v.min is not None and v.max is not None, v.name
        display = {v.name: v.displayUnit if hasattr(v, "displayUnit") else None for v in md.modelVariables}
        assert display.get("tip") == "mm" and display.get("tip_slope") == "deg"


def test_base_units_are_dimensionally_right():
    """N = kg m s^-2, J = N m, N.m2 = kg m^3 s^-2: the exponents from their definitions."""
    from flatbeam.fmukit.units import UNITS

    e = {n: UNITS[n].exponents for n in UNITS}
    add = lambda a, b: {k: a[k] + b[k] for k in a}  # noqa: E731
    assert e["N"] == add(add(e["kg"], e["m"]), add(e["1/s"], e["1/s"]))
    assert e["J"] == e["N.m"] == add(e["N"], e["m"])
    assert e["N.m2"] == add(e["N.m"], e["m"])
    assert e["kg.m2"] == add(e["kg"], add(e["m"], e["m"]))
    assert UNITS["rad"].display[0].factor == pytest.approx(180 / math.pi)
    with pytest.raises(ValueError, match="not known"):
        ModelTable("x").output("y", unit="furlong")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["planner", "plant"])
def test_bounds_are_what_the_fmu_accepts(exported, kind, tmp_path):
    """Each tunable parameter: a value just outside [min, max] is refused by the FMU itself; the values
    at the bounds are accepted (the planner's T and s too: their bounds are a box in which the series
    converges for every pair, fmu_planner.fmu.export.parameter_box). They are set in Initialization Mode:
    the planner refuses a change of its scripted move once the move has started (at t_start = 0 here)."""
    fmu = exported[kind, 2]
    md = read_model_description(fmu)
    for v in md.modelVariables:
        if not (v.causality == "parameter" and v.variability == "tunable"):
            continue
        lo, hi = float(v.min), float(v.max)
        outside = [math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)]
        inside = [lo, hi]
        if v.type == "Integer":
            outside, inside = [int(lo) - 1, int(hi) + 1], [int(lo), int(hi)]
        for value in outside + inside:
            inst = slave2(fmu, tmp_path / v.name)
            inst.setupExperiment(startTime=0.0)
            inst.enterInitializationMode()
            setter = inst.setInteger if v.type == "Integer" else inst.setReal
            if value in outside:
                assert f'"{v.name}" = ' in rejected(inst, setter, [v.valueReference], [value])
                inst.exitInitializationMode()
            else:
                setter([v.valueReference], [value])
                inst.exitInitializationMode()
                inst.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
                y = inst.getReal([inst.vr["tip"]])[0]
                assert math.isfinite(y)
            inst.terminate()
            inst.freeInstance()


# ---- runs on other platforms: Wine, qemu-user -------------------------------------------------------

#: A C co-simulation master per FMI version (planner -> plant, Problem 2), cross-compiled per platform
HOSTS = {2: ROOT / "tools" / "cosim_host.c", 3: ROOT / "tools" / "cosim_host3.c"}
N_STEPS, STEP = 5000, 1e-3


def _wine() -> str | None:
    return shutil.which("wine64") or (os.path.exists("/usr/lib/wine/wine64") and "/usr/lib/wine/wine64") or \
        shutil.which("wine")


def _qemu() -> tuple[str, str] | None:
    exe = shutil.which("qemu-aarch64") or shutil.which("qemu-aarch64-static")
    sysroot = "/usr/aarch64-linux-gnu"
    return (exe, sysroot) if exe and os.path.exists(f"{sysroot}/lib/ld-linux-aarch64.so.1") else None


def _zig_cc(target: str, src: Path, out: Path, include: Path, libs=()) -> None:
    subprocess.run([sys.executable, "-m", "ziglang", "cc", "-target", target, "-std=c99", "-O2", "-Wall",
                    "-Wextra", "-Werror", f"-I{include}", str(src), "-o", str(out), *libs],
                   check=True, capture_output=True, cwd=out.parent)


class CosimCase:
    """The unzipped planner and plant FMUs of one FMI version and the C host's run on this machine."""

    def __init__(self, exported, fmi: int, folder: Path):
        self.fmi, self.folder = fmi, folder
        self.dirs = {k: Path(extract(exported[k, fmi], folder / k)) for k in ("planner", "plant")}
        md = {k: read_model_description(exported[k, fmi]) for k in self.dirs}
        self.tokens = {k: md[k].guid for k in md}  # fmpy reads the FMI 3 instantiationToken as guid
        vr = {k: {v.name: v.valueReference for v in md[k].modelVariables} for k in md}
        self.vrs = [str(vr["planner"][n]) for n in ("f", "f_dot", "f_ddot")] + \
                   [str(vr["plant"][n]) for n in ("f", "f_dot", "f_ddot", "tip")]
        exe = folder / "host"
        _zig_cc("x86_64-linux-gnu.2.17", HOSTS[fmi], exe, self.dirs["planner"] / "sources", ["-ldl"])
        self.tip = self.run([str(exe)], "linux64" if fmi == 2 else "x86_64-linux", ".so", "host", str)

    def library(self, kind: str, platform: str, ext: str) -> Path:
        return self.dirs[kind] / "binaries" / platform / f"flatbeam_{kind}{ext}"

    def run(self, command: list[str], platform: str, ext: str, name: str, path=str, env=None) -> np.ndarray:
        """The tip of a run of the host ``command`` on the FMUs' binaries of ``platform``."""
        out = self.folder / f"tip-{name}.bin"
        run = subprocess.run([*command, path(self.library("planner", platform, ext)), self.tokens["planner"],
                              path(self.library("plant", platform, ext)), self.tokens["plant"], str(N_STEPS),
                              repr(STEP), path(out), *self.vrs], capture_output=True, text=True, env=env,
                             timeout=600)
        assert run.returncode == 0, run.stderr[-2000:]
        tip = np.fromfile(out)
        assert len(tip) == N_STEPS + 1
        return tip


@pytest.fixture(scope="module")
def cosim(exported, tmp_path_factory):
    cases = {}

    def case(fmi: int) -> CosimCase:
        if fmi not in cases:
            cases[fmi] = CosimCase(exported, fmi, tmp_path_factory.mktemp(f"cosim{fmi}"))
        return cases[fmi]

    return case


@pytest.mark.slow
def test_c_host_reproduces_the_fmpy_master(cosim, exported):
    """The native C host and integration.cosim (fmpy) run the same FMI 2 protocol: the same tip."""
    from flatbeam.integration.cosim import cosimulate
    from flatbeam.integration.system import CONNECTIONS

    result = cosimulate(exported["planner", 2], exported["plant", 2], N_STEPS * STEP, STEP,
                        connections=CONNECTIONS, record={"plant": ["tip"]})
    tip = cosim(2).tip
    assert np.ptp(tip) > 0.3  # the 0.4 m transfer happened
    assert np.max(np.abs(result["plant.tip"] - tip)) <= 1e-12 * np.max(np.abs(tip))


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_windows_binaries_under_wine_reproduce_the_host_run(cosim, fmi):
    wine = _wine()
    if wine is None:
        pytest.skip("wine64 is not installed (apt-get install wine64): the Windows binaries are not run")
    case = cosim(fmi)
    exe = case.folder / "host.exe"
    _zig_cc("x86_64-windows-gnu", HOSTS[fmi], exe, case.dirs["planner"] / "sources")
    tip = case.run([wine, str(exe)], "win64" if fmi == 2 else "x86_64-windows", ".dll", "wine",
                   lambda p: "Z:" + str(p).replace("/", "\\"), env={**os.environ, "WINEDEBUG": "-all"})
    assert np.max(np.abs(tip - case.tip)) <= 1e-12 * np.max(np.abs(case.tip))


@pytest.mark.slow
def test_aarch64_linux_binaries_under_qemu_reproduce_the_host_run(cosim):
    """FMI 3 only: FMI 2 names no ARM platform, so its FMUs carry no aarch64-linux binary."""
    qemu = _qemu()
    if qemu is None:
        pytest.skip("qemu-user and libc6-arm64-cross are not installed (apt-get install qemu-user "
                    "libc6-arm64-cross): the aarch64 Linux binaries are not run")
    case = cosim(3)
    exe = case.folder / "host-aarch64"
    _zig_cc("aarch64-linux-gnu.2.17", HOSTS[3], exe, case.dirs["planner"] / "sources", ["-ldl"])
    tip = case.run([qemu[0], "-L", qemu[1], str(exe)], "aarch64-linux", ".so", "qemu")
    assert np.max(np.abs(tip - case.tip)) <= 1e-12 * np.max(np.abs(case.tip))


# ---- third-party checkers ----------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["planner", "plant"])
def test_fmi_compliance_checker_reports_nothing(exported, kind, tmp_path):
    exe = checker("fmuCheck")
    # the plant's Model Exchange interface is checked as XML only: the checker simulates ME with
    # explicit Euler, which no undamped beam with eigenfrequencies near 1e5 rad/s survives
    modes = ["-k", "xml", "-k", "cs"] if kind == "plant" else []
    run = subprocess.run([exe, "-l", "3", *modes, "-o", str(tmp_path / "out.csv"), "-t", str(tmp_path),
                          str(exported[kind, 2])], capture_output=True, text=True, timeout=300)
    report = run.stdout + run.stderr
    assert run.returncode == 0, report[-3000:]
    assert re.search(r"FMU reported:\s+0 warning\(s\) and error\(s\)", report), report[-3000:]
    assert re.search(r"Checker reported:\s+0 Warning\(s\)\s+0 Error\(s\)", report), report[-3000:]


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmusim_runs_the_planner_and_matches_the_python_plan(exported, fmi, tmp_path, plan2):
    exe = checker("fmusim")
    out = tmp_path / "out.csv"
    run = subprocess.run([exe, "--interface-type", "cs", "--log-level", "warning", "--output-interval", "0.01",
                          "--stop-time", "4", "--output-file", str(out), str(exported["planner", fmi])],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and not run.stderr.strip(), run.stdout + run.stderr
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data["time"][-1] == pytest.approx(4.0)
    assert np.max(np.abs(data["f"] - plan2.signals(data["time"]).f)) < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmusim_runs_the_plant(exported, fmi, tmp_path):
    exe = checker("fmusim")
    run = subprocess.run([exe, "--interface-type", "cs", "--log-level", "warning", "--stop-time", "0.5",
                          "--output-file", str(tmp_path / "out.csv"), str(exported["plant", fmi])],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and not run.stderr.strip(), run.stdout + run.stderr
    data = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True)
    assert np.all(np.isfinite(data["tip"])) and data["time"][-1] == pytest.approx(0.5)


# ---- cross-check artefacts ---------------------------------------------------------------------------


@pytest.mark.slow
def test_cross_check_tree_validates_and_the_fmus_pass_their_references(exported, plan2, tmp_path):
    from fmpy.cross_check import validate_result
    from fmpy.cross_check.validate_vendor_repo import read_csv
    from fmpy.util import read_ref_opt_file

    from flatbeam.integration.crosscheck import validate, write_cross_check

    model = FiniteDifferenceBeam(plan2.beam, 150)
    folders = write_cross_check(tmp_path / "xc", plan2, planner_fmu=exported["planner", 2],
                                plant_fmu=exported["plant", 2], model=model)
    assert len(folders) == 2 * len(FMI2_FOLDERS)
    count, problems = validate(tmp_path / "xc")
    assert (count, problems) == (len(folders), [])
    for folder in (f for f in folders if f.parts[-4] == "linux64"):  # simulate as a cross-check tool would
        name = folder.name
        opt = read_ref_opt_file(str(folder / f"{name}_ref.opt"))
        ref = read_csv(str(folder / f"{name}_ref.csv"))
        inputs = folder / f"{name}_in.csv"
        result = simulate_fmu(str(folder / f"{name}.fmu"), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                              step_size=opt["StepSize"], output_interval=opt["StepSize"], fmi_type="CoSimulation",
                              input=read_csv(str(inputs)) if inputs.exists() else None,
                              output=list(ref.dtype.names[1:]))
        assert validate_result(result, ref, opt["StartTime"], opt["StopTime"]) is None, name
        assert (folder / "ReadMe.txt").read_text().strip() and (folder / f"{name}_cc.sh").is_file()
        log = folder / f"{name}_cc.log"  # written where the compliance checker is built
        if log.exists():
            assert re.search(r"Checker reported:\s+0 Warning\(s\)\s+0 Error\(s\)", log.read_text()), name
            assert validate_result(read_csv(str(folder / f"{name}_cc.csv")), ref, opt["StartTime"],
                                   opt["StopTime"]) is None, name


@pytest.mark.slow
def test_cli_export_with_platforms_and_cross_check(tmp_path, capsys):
    from flatbeam.integration.cli import main
    from flatbeam.integration.crosscheck import validate

    out = tmp_path / "planner.fmu"
    assert main(["export", "planner-fmu", str(out), "--platforms", "host", "--cross-check", str(tmp_path / "xc")]) == 0
    with zipfile.ZipFile(out) as zf:
        assert {n.split("/")[1] for n in zf.namelist() if n.startswith("binaries/")} == {"linux64"}
    assert validate(tmp_path / "xc") == (1, [])
    capsys.readouterr()
    assert main(["export", "planner-fmu", str(tmp_path / "x.fmu"), "--platforms", "win32"]) == 2
    assert "platform 'win32': must be" in capsys.readouterr().err
    assert main(["export", "planner-fmu", str(tmp_path / "y.fmu"), "--fmi", "3", "--platforms", "host",
                 "--cross-check", str(tmp_path / "xc3")]) == 2
    assert "for FMI 2 FMUs" in capsys.readouterr().err
    assert not (tmp_path / "y.fmu").exists() and not (tmp_path / "xc3").exists()

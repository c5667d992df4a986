"""The layer order of the README, checked on the sources: Python imports and C #includes.

    common  <  fmukit  <  symbolic  <  fmu_planner, plant  <  integration

A package may import only the packages below it (fmu_planner and plant not each other); a C
file may include only system headers, its own folder's headers, the toolkit's headers and the
headers the toolkit generates or ships (config.h, the FMI headers) and, for the planner, its
generated plan header.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: package -> the project packages it may import
ALLOWED = {
    "common": set(),
    "fmukit": {"common"},
    "symbolic": {"common"},
    "fmu_planner": {"common", "fmukit", "symbolic"},
    "plant": {"common", "fmukit", "symbolic"},
    "integration": {"common", "fmukit", "symbolic", "fmu_planner", "plant"},
}
PROJECT = set(ALLOWED)

TOOLKIT_HEADERS = {p.name for p in (ROOT / "fmukit" / "c").glob("*.h")}
GENERATED_HEADERS = {"config.h", "plan_data.h", "motion_data.h"}  # motion_data.h: the planner's ladder
FMI_HEADER = re.compile(r"fmi[23]\w*\.h")


def _python_files(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def _imported_names(path: Path, root: Path = ROOT) -> list[str]:
    """The modules ``path`` imports, relative imports resolved to ``flatbeam.``-qualified names."""
    tree = ast.parse(path.read_text(), filename=str(path))
    module_parts = ("flatbeam",) + path.relative_to(root).with_suffix("").parts  # flatbeam/a/b/__init__
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: climb from the module's own package
                base = module_parts[:len(module_parts) - node.level]
                names = [".".join(base + ((node.module,) if node.module else ()))]
            else:
                names = [node.module or ""]
        else:
            continue
        found += names
    return found


def _imported_packages(path: Path, package: str, root: Path = ROOT) -> set[str]:
    """The project's layers (flatbeam's subpackages) imported by ``path``."""
    parts = [name.split(".") for name in _imported_names(path, root)]
    return {p[1] for p in parts if len(p) > 1 and p[0] == "flatbeam"} & PROJECT - {package}


def test_every_package_is_in_the_table():
    packages = {p.parent.name for p in ROOT.glob("*/__init__.py")}
    assert packages == PROJECT, "a new top-level package needs its place in the layer order"


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_python_imports_point_down(package):
    bad = {}
    for path in _python_files(package):
        above = _imported_packages(path, package) - ALLOWED[package]
        if above:
            bad[str(path.relative_to(ROOT))] = sorted(above)
    assert not bad, f"imports from a layer above or beside: {bad}"


def test_the_import_reader_sees_relative_and_absolute_imports(tmp_path):
    # the checker itself must be able to fail: a planner module importing upwards in three ways
    probe = tmp_path / "fmu_planner" / "sub" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text("from flatbeam.plant import simulate\nfrom ...integration import cli\n"
                     "import flatbeam.fmukit.build\nfrom . import sibling\n")
    assert _imported_packages(probe, "fmu_planner", root=tmp_path) == {"plant", "integration", "fmukit"}


def test_every_import_of_the_project_goes_through_the_flatbeam_namespace():
    # a bare ``import plant`` works from a checkout (its root is on sys.path) but not once installed,
    # and would load a second copy of the module beside flatbeam.plant
    bare = {}
    for path in sorted(ROOT.rglob("*.py")):
        if ".venv" in str(path.relative_to(ROOT)) or "build" in path.relative_to(ROOT).parts:
            continue
        names = [n for n in _imported_names(path) if n.split(".")[0] in PROJECT]
        if names:
            bare[str(path.relative_to(ROOT))] = names
    assert not bare, f"imports of the project outside the flatbeam namespace: {bare}"


def _includes(path: Path) -> list[str]:
    return re.findall(r'^\s*#\s*include\s*"([^"]+)"', path.read_text(), flags=re.M)


def test_c_includes_stay_in_their_folder_or_the_toolkit():
    bad = {}
    for path in sorted(ROOT.glob("*/**/*.[ch]")):
        if ".venv" in path.parts or path.parts[len(ROOT.parts)] not in PROJECT:
            continue
        if path.parent == ROOT / "fmukit" / "c":  # the toolkit's runtime knows no model
            allowed = TOOLKIT_HEADERS | {"config.h"}
        else:
            allowed = {p.name for p in path.parent.glob("*.h")} | TOOLKIT_HEADERS | GENERATED_HEADERS
        wrong = [h for h in _includes(path) if h not in allowed and not FMI_HEADER.fullmatch(h)]
        if wrong:
            bad[str(path.relative_to(ROOT))] = wrong
    assert not bad, f"C files including headers from another layer: {bad}"
    # the FMU model code includes the toolkit's contract, not a copy of it
    for model in ("fmu_planner/fmu/planner.c", "plant/fmu/plant.c"):
        assert "fmu_model.h" in _includes(ROOT / model)
        assert not (ROOT / model).with_name("fmu_model.h").exists()


def test_the_public_api_is_importable_and_documented():
    import flatbeam

    missing = [name for name in flatbeam.__all__ if not (getattr(flatbeam, name).__doc__ or "").strip()]
    assert not missing, f"public names without a docstring: {missing}"
    with pytest.raises(AttributeError, match="no attribute 'plant_table'"):
        flatbeam.plant_table  # noqa: B018  (only the listed names are the API)

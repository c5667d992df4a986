"""Rules read off the package's sources (not tests/, benchmarks/, tools/ or docs/), with Python's own parser:

- ``os.replace`` in one module (common/files.py: every atomic write goes through it);
- ``os.environ`` (and ``os.getenv``/``os.putenv``) in one module (common/settings.py: every setting);
- no private name of another of flatbeam's modules used, by import or as an attribute of an imported
  module (``from flatbeam.plant.simulate import _x``, ``simulate._x``): a leading underscore is private
  to its module, what another module needs is public there;
- no private module or name of a third-party package imported (``scipy.optimize._highspy``).

Each checker is first shown to fail on a small source that breaks its rule.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("common", "fmukit", "symbolic", "fmu_planner", "plant", "integration")


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def package_sources(root: Path = ROOT) -> list[Path]:
    """Every Python file of the installed package: the layers' folders and the root's own modules."""
    files = [p for p in (root / "__init__.py", root / "__main__.py") if p.is_file()]
    for package in PACKAGES:
        files += sorted((root / package).rglob("*.py"))
    return files


def _module_of(path: Path, root: Path) -> tuple[str, ...]:
    """("flatbeam", "plant", "simulate") for plant/simulate.py; a package's __init__ is the package."""
    parts = ("flatbeam",) + path.relative_to(root).with_suffix("").parts
    return parts[:-1] if parts[-1] == "__init__" else parts


def _owner(target: tuple[str, ...] | list[str]) -> str:
    """The module a dotted flatbeam name lives in, up to its first private part (flatbeam.a.b for
    flatbeam.a.b._c.d): a private name of that module is its own business."""
    target = list(target)
    for i, part in enumerate(target):
        if _private(part):
            return ".".join(target[:i])
    return ".".join(target)


def _absolute(node: ast.ImportFrom, path: Path, root: Path) -> list[str]:
    if not node.level:
        return (node.module or "").split(".")
    package = list(_module_of(path, root))
    if path.name != "__init__.py":
        package = package[:-1]
    base = package[:len(package) - (node.level - 1)]
    return base + (node.module.split(".") if node.module else [])


def os_uses(path: Path, attrs: set[str]) -> list[str]:
    """Where ``path`` reaches ``os.<attr>`` for an attr of ``attrs`` (as os.x, or imported from os)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr in attrs and isinstance(node.value, ast.Name)
                and node.value.id == "os"):
            found.append(f"{path.name}:{node.lineno} os.{node.attr}")
        elif isinstance(node, ast.ImportFrom) and node.module == "os" and not node.level:
            found += [f"{path.name}:{node.lineno} from os import {a.name}" for a in node.names if a.name in attrs]
    return found


def private_uses(path: Path, root: Path = ROOT) -> list[str]:
    """Private names ``path`` takes from another flatbeam layer or from a third-party package."""
    tree = ast.parse(path.read_text(), filename=str(path))
    own = ".".join(_module_of(path, root))
    bound: dict[str, list[str]] = {}  # local name -> the flatbeam module (or name) it stands for
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "flatbeam":
                    bound[alias.asname or parts[0]] = parts if alias.asname else ["flatbeam"]
                    if any(map(_private, parts)) and _owner(parts) != own:
                        found.append(f"{path.name}:{node.lineno} import {alias.name}")
                elif any(map(_private, parts)):
                    found.append(f"{path.name}:{node.lineno} import {alias.name} (private module)")
        elif isinstance(node, ast.ImportFrom):
            parts = _absolute(node, path, root)
            if parts == ["__future__"]:
                continue
            for alias in node.names:
                target = parts + [alias.name]
                if parts[0] == "flatbeam":
                    bound[alias.asname or alias.name] = target
                    if any(map(_private, target[1:])) and _owner(target) != own:
                        found.append(f"{path.name}:{node.lineno} from {'.'.join(parts)} import {alias.name}")
                elif any(map(_private, target)):
                    found.append(f"{path.name}:{node.lineno} from {'.'.join(parts)} import {alias.name} "
                                 "(private)")
    for node in ast.walk(tree):  # module._name of a module imported from another layer
        if isinstance(node, ast.Attribute) and _private(node.attr):
            chain = []
            value = node.value
            while isinstance(value, ast.Attribute):
                chain.insert(0, value.attr)
                value = value.value
            if isinstance(value, ast.Name) and value.id in bound:
                target = bound[value.id] + chain
                if target[0] == "flatbeam" and _owner(target) != own:
                    found.append(f"{path.name}:{node.lineno} {'.'.join(target)}.{node.attr}")
    return sorted(found, key=lambda f: int(f.split(" ", 1)[0].split(":")[1]))


# ---- the checkers can fail ----------------------------------------------------------------------------


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    return tmp_path


def test_the_private_reader_sees_every_way_of_reaching_a_private_name(tmp_path):
    root = _tree(tmp_path, {"integration/probe.py": (
        "from flatbeam.plant.simulate import _evaluate_cart, initial_state\n"
        "from ..fmu_planner import limits\n"
        "from ..fmu_planner.limits import _clamp\n"
        "import flatbeam.plant._hidden as hidden\n"
        "from scipy.optimize._highspy import _core\n"
        "import scipy.optimize._highspy\n"
        "from numpy import _private_name\n"
        "from .sweep.cases import _same_package_other_module\n"
        "from flatbeam.integration.probe import _own\n"
        "x = limits._peak(1) + limits.public(2)\n"
        "import flatbeam.plant.simulate as sim\n"
        "y = sim._step(0)\n"
        "from . import plan_limits\n"
        "z = plan_limits._tables(self._x, __name__, sim.__doc__)\n")})
    found = private_uses(root / "integration" / "probe.py", root)
    assert [f.split(" ", 1)[0] for f in found] == [f"probe.py:{n}" for n in (1, 3, 4, 5, 6, 7, 8, 10, 12, 14)], found
    assert "flatbeam.fmu_planner.limits._peak" in found[-3] and "flatbeam.plant.simulate._step" in found[-2]
    assert found[-1].endswith("flatbeam.integration.plan_limits._tables")


def test_the_os_reader_sees_attributes_and_imports(tmp_path):
    root = _tree(tmp_path, {"common/probe.py": "import os\nfrom os import environ, path\nos.environ['A'] = '1'\n"
                                               "os.getenv('B')\nos.replace('a', 'b')\nos.path.join('a')\n"})
    found = os_uses(root / "common" / "probe.py", {"environ", "getenv", "putenv"})
    assert found == ["probe.py:2 from os import environ", "probe.py:3 os.environ", "probe.py:4 os.getenv"]


# ---- the rules on the package ----------------------------------------------------------------------------


@pytest.mark.parametrize("attrs, only", [({"replace"}, "common/files.py"),
                                         ({"environ", "getenv", "putenv"}, "common/settings.py")])
def test_one_module_does_each_job(attrs, only):
    modules = {str(p.relative_to(ROOT)): found for p in package_sources() if (found := os_uses(p, attrs))}
    assert list(modules) == [only], f"os.{'/'.join(sorted(attrs))} outside {only}: {modules}"


def test_no_private_name_crosses_a_package_and_no_private_module_of_a_dependency_is_used():
    bad = {str(p.relative_to(ROOT)): found for p in package_sources() if (found := private_uses(p))}
    assert not bad, f"private names used across packages or from dependencies: {bad}"


def test_the_toolkit_reads_no_setting_and_names_no_project():
    # fmukit receives its cache, platforms and generator from its callers (common/settings.py resolves them)
    for path in sorted((ROOT / "fmukit").rglob("*")):
        if path.suffix in (".py", ".c", ".h"):
            text = path.read_text()
            assert "flatbeam" not in text.lower(), path
            assert "getenv(" not in text, path
            if path.suffix == ".py":
                assert not os_uses(path, {"environ", "getenv", "putenv"}), path

"""Every public name has a numpydoc docstring that names its parameters; the docs' own files are in step.

The docstrings are parsed here with a few lines of our own (no numpydoc needed to run the suite): a
"Parameters" section is a line "Parameters" over a line of dashes, and its entries are the lines at
the section's indentation of the form "name : type" (or "a, b : type", "**options").
"""
from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest

import flatbeam

ROOT = Path(__file__).resolve().parents[1]

SECTION = re.compile(r"^(?P<indent>[ ]*)(?P<title>[A-Z][A-Za-z ]+)\n(?P=indent)-{3,}[ ]*$", re.M)


def sections(doc: str) -> dict[str, list[str]]:
    """Section title -> its lines, from a docstring as ``inspect.getdoc`` gives it (dedented)."""
    found = list(SECTION.finditer(doc))
    out = {}
    for i, match in enumerate(found):
        end = found[i + 1].start() if i + 1 < len(found) else len(doc)
        out[match["title"].strip()] = doc[match.end():end].strip("\n").splitlines()
    return out


def documented_parameters(lines: list[str]) -> set[str]:
    names = set()
    for line in lines:
        if line and not line[0].isspace():
            head = line.split(" : ")[0].strip()
            names.update(n.strip() for n in head.split(","))
    return names


def required_parameters(obj) -> set[str]:
    if isinstance(obj, type) and issubclass(obj, BaseException):
        return {"message"}  # Exception(*args): the one argument flatbeam passes
    names = set()
    for p in inspect.signature(obj).parameters.values():
        if p.kind is p.VAR_POSITIONAL:
            names.add(f"*{p.name}")
        elif p.kind is p.VAR_KEYWORD:
            names.add(f"**{p.name}")
        else:
            names.add(p.name)
    return names


@pytest.mark.parametrize("name", sorted(flatbeam.__all__))
def test_public_names_have_numpydoc_parameters_naming_every_parameter(name):
    obj = getattr(flatbeam, name)
    doc = inspect.getdoc(obj) or ""
    found = sections(doc)
    assert doc.split("\n")[0].strip(), f"{name}: no summary line"
    assert "Parameters" in found, f"{name}: no Parameters section"
    missing = required_parameters(obj) - documented_parameters(found["Parameters"])
    assert not missing, f"{name}: Parameters does not name {sorted(missing)}"
    if not inspect.isclass(obj):
        assert "Returns" in found, f"{name}: no Returns section"


def test_the_checker_reads_numpydoc_sections():
    doc = "Summary.\n\nParameters\n----------\na, b : float\n    Text.\n**options\n    More.\n\nReturns\n-------\nx\n"
    found = sections(doc)
    assert set(found) == {"Parameters", "Returns"}
    assert documented_parameters(found["Parameters"]) == {"a", "b", "**options"}


def test_the_api_page_lists_every_public_name():
    import importlib.util

    spec = importlib.util.spec_from_file_location("api_page", ROOT / "docs" / "api_page.py")
    api_page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(api_page)
    listed = [name for names in api_page.entries().values() for name, _ in names]
    assert sorted(listed) == sorted(flatbeam.__all__)
    text = api_page.text()
    assert all(re.search(rf"^\.\. auto\w+:: {name}$", text, re.M) for name in flatbeam.__all__)


#: The README's two quickstart commands: set up and run the main job; run the tests (what .ci/run runs)
QUICKSTART = ("python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/flatbeam reproduce\n"
              ".venv/bin/python -m pytest -q\n")


def test_the_readme_keeps_the_quickstart_fits_in_200_lines_and_links_what_exists():
    readme = (ROOT / "README.md").read_text()
    assert re.search(r"## Quickstart\n.*?```sh\n(.*?)```", readme, re.S)[1] == QUICKSTART
    assert len(readme.splitlines()) <= 200
    targets = re.findall(r"\]\(((?:docs|tests|tools)/[^)#]+)(?:#[^)]*)?\)", readme)
    assert targets and [t for t in targets if not (ROOT / t).exists()] == []


def test_the_link_check_finds_missing_files_and_anchors_and_follows_no_external_link(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("check_doc_links", ROOT / "tools" / "check_doc_links.py")
    links = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(links)
    (tmp_path / "index.html").write_text(
        '<a href="page.html#here">ok</a><a href="page.html#gone">bad anchor</a><a href="nope.html">bad file</a>'
        '<img src="img/a.png"><a href="https://example.invalid/x">external</a><a href="#top">self</a><p id="top">')
    (tmp_path / "page.html").write_text('<h2 id="here">Here</h2>')
    broken, external = links.broken_links(tmp_path)
    assert external == 1
    assert len(broken) == 3 and all(line.startswith("index.html: ") for line in broken)
    assert any("'gone'" in line for line in broken)
    assert any("nope.html" in line for line in broken) and any("a.png" in line for line in broken)


def test_the_benchmark_tables_come_from_the_benchmark_files():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_tables", ROOT / "docs" / "bench_tables.py")
    tables = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tables)
    blocks = tables.parse((ROOT / "docs" / "sweep" / "bench-run-0805.txt").read_text())
    assert [title.split(":")[0] for title, _ in blocks] == ["plant fd", "plant fmu"]
    runs = [cells for cells in blocks[0][1] if len(cells) > 1]
    assert [cells[0] for cells in runs] == ["bare", "engine 0", "dask 1", "dask 2", "study 2"]
    assert runs[3][1:5] == ["49.40", "20.1", "97.8", "56.9"]  # dask 2: wall s, cases/s, ms/case, CPU ms

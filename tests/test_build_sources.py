"""fmukit.build compiles from content-addressed source trees that outlive a build (the compilers' own
caches, zig's above all, key a file by its path and inode, so sources written afresh miss them)."""

import os
import time
import zipfile
from pathlib import Path

import pytest

import flatbeam.fmukit.build as build
from flatbeam.fmukit import ModelTable
from flatbeam.fmukit.platforms import BuildCache

RAMP_C = r"""
#include "fmu_model.h"
bool model_check(const ModelData *m, char *msg) { (void)m; (void)msg; return true; }
bool model_initialize(ModelData *m, char *msg) { (void)m; (void)msg; return true; }
bool model_do_step(ModelData *m, double h, char *msg) { (void)m; (void)h; (void)msg; return true; }
void model_update_outputs(ModelData *m) { m->y = m->slope * m->time; }
"""


def ramp_table(slope: float = 2.0) -> ModelTable:
    t = ModelTable("ramp", model_exchange=False)
    t.parameter("slope", slope)
    t.output("y")
    return t


@pytest.fixture
def trees(tmp_path):
    return tmp_path / "trees"


def test_a_tree_depends_only_on_names_and_contents_and_is_written_once(tmp_path, trees):
    cache = BuildCache(tmp_path / "cache", source_trees=trees)
    files = {"a.c": b"int a;\n", "a.h": b"#define A 1\n"}
    first = build.source_tree(files, cache)
    assert first is not None and first.parent == trees
    assert {p.name: p.read_bytes() for p in first.iterdir()} == files
    inode = (first / "a.c").stat().st_ino
    again = build.source_tree(dict(reversed(files.items())), cache)
    assert again == first and (first / "a.c").stat().st_ino == inode  # the same files, not rewritten
    assert build.source_tree({**files, "a.c": b"int b;\n"}, cache) != first
    assert build.source_tree({"b.c": b"int a;\n", "a.h": b"#define A 1\n"}, cache) != first  # names count
    assert not [p for p in trees.iterdir() if p.name.startswith(".part-")]


def test_no_tree_when_the_cache_or_the_trees_are_off(tmp_path, trees):
    assert build.source_tree({"a.c": b""}, BuildCache(None, source_trees=trees)) is None  # no cache: no tree
    assert build.source_tree({"a.c": b""}, BuildCache(tmp_path / "cache")) is None
    assert build.source_tree({"a.c": b""}, BuildCache()) is None  # the toolkit's default: neither
    assert not trees.exists()
    assert build.source_tree({"a.c": b""}, BuildCache(tmp_path / "cache", trees)).parent == trees  # can fail


def test_old_trees_beyond_the_limit_are_pruned_recent_ones_kept(tmp_path, trees, monkeypatch):
    cache = BuildCache(tmp_path / "cache", source_trees=trees)
    monkeypatch.setattr(build, "SOURCE_TREES_KEPT", 2)
    made = [build.source_tree({"a.c": f"int v{i};".encode()}, cache) for i in range(4)]
    old = time.time() - 2 * 3600
    for age, tree in enumerate(made[:3]):  # made[0] the oldest
        os.utime(tree, (old - 100 * (3 - age), old - 100 * (3 - age)))
    newest = build.source_tree({"a.c": b"int v4;"}, cache)  # prunes: keeps the 2 newest (made[3], newest)
    left = sorted(p for p in trees.iterdir())
    assert left == sorted([made[3], newest])
    # within the last hour nothing is pruned, whatever the count
    more = [build.source_tree({"a.c": f"int w{i};".encode()}, cache) for i in range(3)]
    assert all(p.is_dir() for p in [*more, made[3], newest])


@pytest.mark.fmu
def test_a_build_compiles_from_the_tree_only_when_a_binary_is_missing(tmp_path, trees, monkeypatch):
    cache = BuildCache(tmp_path / "cache", source_trees=trees)
    model = tmp_path / "ramp.c"
    model.write_text(RAMP_C)
    compiled_from = []
    real = build.build_binaries

    def recording(sources, *args, **kwargs):
        compiled_from.append(Path(sources))
        return real(sources, *args, **kwargs)

    monkeypatch.setattr(build, "build_binaries", recording)
    fmu = build.build_fmu(ramp_table(), [model], tmp_path / "a.fmu", platforms="host", cache=cache)
    assert compiled_from[-1].parent == trees  # nothing cached: compiled from the tree
    tree = compiled_from[-1]
    with zipfile.ZipFile(fmu) as zf:
        shipped = {n[len("sources/"):]: zf.read(n) for n in zf.namelist() if n.startswith("sources/")}
    assert {p.name: p.read_bytes() for p in tree.iterdir()} == {
        n: data for n, data in shipped.items() if n != "FMI_HEADERS_LICENSE.txt"}  # what the FMU ships
    build.build_fmu(ramp_table(), [model], tmp_path / "b.fmu", platforms="host", cache=cache)
    assert compiled_from[-1].parent != trees  # every binary cached: no tree needed
    assert list(trees.iterdir()) == [tree]
    build.build_fmu(ramp_table(3.0), [model], tmp_path / "c.fmu", platforms="host", cache=cache)  # a new start value
    assert compiled_from[-1].parent == trees and compiled_from[-1] != tree

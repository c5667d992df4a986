"""The one settings module (common/settings.py): one on/off convention, one cache root, one README table,
bad values as one-line errors naming the variable (exit 2 on the command line)."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from flatbeam.common import settings
from flatbeam.common.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
NAMES = [v.name for v in settings.VARIABLES]


@pytest.fixture
def clean(monkeypatch, tmp_path):
    """No variable of the table set; HOME a fresh folder (the default cache root follows it)."""
    for name in NAMES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    return tmp_path


@pytest.mark.parametrize("value, expected", [
    ("1", True), ("true", True), ("YES", True), (" On ", True),
    ("0", False), ("False", False), ("no", False), ("OFF", False),
])
def test_every_on_off_variable_takes_the_same_words(clean, monkeypatch, value, expected):
    for name, read in (("FLATBEAM_DEBUG", settings.debug),
                       ("FLATBEAM_REPRODUCE_BACKGROUND", settings.reproduce_background)):
        monkeypatch.setenv(name, value)
        assert read() is expected, (name, value)


def test_unset_or_empty_is_the_default(clean, monkeypatch):
    home = clean / "home" / ".cache" / "flatbeam"
    expected = {settings.debug: False, settings.reproduce_background: True, settings.progress_after: 2.0,
                settings.platforms: "all", settings.sweep_malloc: "tuned",
                settings.build_cache_dir: home / "builds", settings.source_trees_dir: home / "sources",
                settings.checkers_dir: home / "checkers", settings.omsimulator_dir: home / "omsimulator"}
    for read, default in expected.items():
        assert read() == default, read.__name__
    for name in NAMES:
        monkeypatch.setenv(name, "  ")
    for read, default in expected.items():
        assert read() == default, read.__name__


@pytest.mark.parametrize("name, read", [("FLATBEAM_DEBUG", settings.debug),
                                        ("FLATBEAM_REPRODUCE_BACKGROUND", settings.reproduce_background)])
def test_a_word_outside_the_convention_is_an_error_naming_the_variable(clean, monkeypatch, name, read):
    monkeypatch.setenv(name, "maybe")
    with pytest.raises(InputError) as e:
        read()
    assert str(e.value) == (f"{name} = 'maybe': must be one of 1, true, yes, on (on) or 0, false, no, off (off)")


def test_every_cache_is_under_one_root_xdg_first(clean, monkeypatch):
    xdg = clean / "xdg"
    monkeypatch.setenv("XDG_CACHE_HOME", str(xdg))
    assert settings.cache_root() == xdg / "flatbeam"
    folders = [settings.build_cache_dir(), settings.source_trees_dir(), settings.checkers_dir(),
               settings.omsimulator_dir()]
    assert [f.parent for f in folders] == [xdg / "flatbeam"] * 4
    assert len(set(folders)) == 4
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")  # the XDG specification: ignored
    assert settings.cache_root() == clean / "home" / ".cache" / "flatbeam"


def test_a_folder_variable_is_a_path_and_the_optional_ones_turn_off(clean, monkeypatch):
    for name, read in (("FLATBEAM_BUILD_CACHE", settings.build_cache_dir),
                       ("FLATBEAM_SOURCE_TREES", settings.source_trees_dir)):
        monkeypatch.setenv(name, str(clean / "mine"))
        assert read() == clean / "mine"
        for off in ("off", "0", "No", "false"):
            monkeypatch.setenv(name, off)
            assert read() is None, (name, off)
        monkeypatch.setenv(name, "on")
        assert read() is not None and read().parent == clean / "home" / ".cache" / "flatbeam"
    monkeypatch.setenv("FLATBEAM_CHECKERS", "~/tools")  # a required folder: a path, never off
    assert settings.checkers_dir() == clean / "home" / "tools"


@pytest.mark.parametrize("value", ["abc", "-1", "nan", "inf", "2e6"])
def test_progress_after_is_a_number_of_seconds(clean, monkeypatch, value):
    monkeypatch.setenv("FLATBEAM_PROGRESS_AFTER", value)
    with pytest.raises(InputError, match=re.escape(f"FLATBEAM_PROGRESS_AFTER = {value!r}: must be a number")):
        settings.progress_after()
    monkeypatch.setenv("FLATBEAM_PROGRESS_AFTER", "0.5")
    assert settings.progress_after() == 0.5


def test_a_choice_names_its_values(clean, monkeypatch):
    monkeypatch.setenv("FLATBEAM_SWEEP_MALLOC", "Default")
    assert settings.sweep_malloc() == "default"
    monkeypatch.setenv("FLATBEAM_SWEEP_MALLOC", "glibc")
    with pytest.raises(InputError, match="^FLATBEAM_SWEEP_MALLOC = 'glibc': must be one of tuned, default$"):
        settings.sweep_malloc()


def test_the_readme_table_lists_every_variable_with_its_default():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Environment variables", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([A-Z_]+)` \| `([^`]*)` \| (.+) \|$", section, flags=re.M)
    assert [(v.name, v.default, v.meaning) for v in settings.VARIABLES] == rows


def test_the_table_is_every_variable_the_package_reads():
    # every literal name handed to the module's readers is in the table, and every row is read somewhere
    source = (ROOT / "common" / "settings.py").read_text()
    read = set(re.findall(r'(?:_text|flag|choice|_folder|setdefault)\("([A-Z_]+)"', source))
    assert read == set(NAMES)


def test_a_bad_setting_on_the_command_line_is_exit_2_in_one_line(tmp_path):
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "FLATBEAM_DEBUG": "sometimes"}
    out = subprocess.run([sys.executable, "-m", "flatbeam", "coefficients", "-N", "2"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip() == ("flatbeam coefficients: error: FLATBEAM_DEBUG = 'sometimes': must be one of "
                                  "1, true, yes, on (on) or 0, false, no, off (off)")
    assert out.stdout == "" and list(tmp_path.iterdir()) == []


def test_the_command_line_asks_for_one_blas_thread_before_numpy_is_imported(tmp_path):
    # OpenBLAS reads the variable when numpy loads: what counts is its value at numpy's first import
    watch = ("import os, sys\n"
             "seen = []\n"
             "class Watch:\n"
             "    def find_spec(self, name, path=None, target=None):\n"
             "        if name == 'numpy' and not seen:\n"
             "            seen.append(os.environ.get('OPENBLAS_NUM_THREADS'))\n"
             "sys.meta_path.insert(0, Watch())\n"
             "import flatbeam.integration.cli\n"
             "print(seen)\n")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", watch], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "['1']", out.stderr
    out = subprocess.run([sys.executable, "-c", watch], env={**env, "OPENBLAS_NUM_THREADS": "3"},
                         capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "['3']", out.stderr  # the user's choice is kept


def test_platforms_are_checked_against_the_names_the_caller_knows(clean, monkeypatch):
    from flatbeam.fmukit.platforms import PLATFORM_NAMES, resolve_platforms

    monkeypatch.setenv("FLATBEAM_PLATFORMS", " host,linux64 ")
    assert settings.platforms(PLATFORM_NAMES) == "host,linux64"
    assert resolve_platforms(settings.platforms(PLATFORM_NAMES), 3)  # what fmukit accepts
    monkeypatch.setenv("FLATBEAM_PLATFORMS", "host,amiga")
    with pytest.raises(InputError, match=r"^FLATBEAM_PLATFORMS = 'host,amiga': 'amiga' is not a platform; must be"):
        settings.platforms(PLATFORM_NAMES)
    with pytest.raises(InputError, match="^platform 'amiga'"):  # fmukit refuses it too, without the variable
        resolve_platforms("host,amiga", 3)

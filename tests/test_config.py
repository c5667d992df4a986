"""The one config (integration.config): one read of the file per command, each layer's table parsed by
that layer with its own messages, the object immutable."""
from __future__ import annotations

import dataclasses
import tomllib

import pytest

from flatbeam.common.errors import InputError
from flatbeam.fmu_planner.planner import TRANSFER_KEYS, Transfer
from flatbeam.integration import cli
from flatbeam.integration.config import CONFIG_TABLES, STUDY_TABLES, Config, load_config, read_config
from flatbeam.symbolic.beam import Beam, load_toml

LIMITED = ('[beam]\nm = 0.35\n[transfer]\nT = 3\ns = 1.5\nN = 12\nstart = 0.4\nend = 0\n'
           '[limits]\nposition = [-1, 1]\nvelocity = 10\n[cart]\nmass = 2\n')


@pytest.fixture
def parses(monkeypatch):
    """Every TOML text parsed from now on (tomllib.loads is what the one reader calls)."""
    seen, loads = [], tomllib.loads

    def counting(text, **kw):
        seen.append(text)
        return loads(text, **kw)
    monkeypatch.setattr(tomllib, "loads", counting)
    return seen


def test_plan_with_limits_and_plot_reads_the_config_once(tmp_path, parses, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(LIMITED)
    code = cli.main(["plan", "--config", str(cfg), "--plot", str(tmp_path / "p.png")])
    out = capsys.readouterr().out
    assert code == 0 and "position" in out and (tmp_path / "p.png").stat().st_size > 0
    assert parses == [LIMITED]  # before the one config: four reads (plan, limits, robust, the plot's limits)


def test_config_parses_each_layer_once_and_agrees_with_the_layers_own_loaders(tmp_path, parses):
    from flatbeam.fmu_planner.limits import load_limits

    cfg = tmp_path / "c.toml"
    cfg.write_text(LIMITED)
    found = read_config(cfg)
    assert found.beam is found.beam and found.limits is found.limits and len(parses) == 1
    assert found.beam.describe() == Beam.from_toml(cfg).describe() and float(found.beam.m) == 0.35
    given = Transfer(T=3, s=1.5, N=12, start=0.4, end=0)
    assert [getattr(found.transfer, k) for k in TRANSFER_KEYS] == [getattr(given, k) for k in TRANSFER_KEYS]
    assert load_config(cfg)[1].N == 12 and len(parses) == 3  # load_config and load_limits: a read each
    assert found.limits == load_limits(cfg) and found.limits.cart_mass == 2.0 and found.robust is None


def test_config_is_immutable_and_its_tables_read_only(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(LIMITED)
    found = read_config(cfg)
    with pytest.raises(dataclasses.FrozenInstanceError):
        found.source = None
    with pytest.raises(TypeError):
        found.tables["beam"]["m"] = 1.0
    with pytest.raises(TypeError):
        found.tables["limits"]["position"][0] = 5  # an array is a tuple
    copy = found.table("limits")
    copy["velocity"] = 99  # a layer gets its own mutable copy; the config does not change
    assert found.tables["limits"]["velocity"] == 10 and found.limits.velocity == 10.0


def test_the_table_lists_and_their_messages(tmp_path):
    bad = tmp_path / "b.toml"
    bad.write_text("[beams]\nL = 1\n")
    with pytest.raises(InputError) as info:
        read_config(bad)  # the message as it was before the one config
    assert str(info.value).endswith("unknown table [beams]; allowed tables: [beam], [transfer], [limits], [cart], "
                                    "[robust], [sweep], [moves]")
    assert CONFIG_TABLES == ("beam", "transfer", "limits", "cart", "robust", "sweep", "moves")
    moves = tmp_path / "m.toml"
    moves.write_text("[[moves]]\nto = 0.1\n[[moves]]\nto = 0.2\nat = 1.5\n")
    assert read_config(moves).table("moves") == [{"to": 0.1}, {"to": 0.2, "at": 1.5}]  # an array of tables
    assert read_config(moves).table("robust") == {}
    beams = tmp_path / "a.toml"
    beams.write_text("[[beam]]\nL = 1\n")
    with pytest.raises(InputError, match="key 'beam' is outside any table"):
        read_config(beams)  # only [[moves]] is an array
    plant = tmp_path / "s.toml"
    plant.write_text("[plant]\nkind = 'fe'\n")
    with pytest.raises(InputError, match=r"unknown table \[plant\]"):
        read_config(plant)  # a [plant] table belongs to a study file
    assert set(read_config(plant, STUDY_TABLES).tables) == {"plant"}
    assert load_toml(bad) == {"beams": {"L": 1}}  # without a list: any table (each layer checks its own)
    stray = tmp_path / "k.toml"
    stray.write_text("T = 3\n")
    with pytest.raises(InputError, match="key 'T' is outside any table"):
        load_toml(stray)


def test_errors_come_from_the_table_a_command_uses_when_it_uses_it(tmp_path):
    """Parsed on first use: a bad [robust] does not stop `coefficients`, which needs only [beam]."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[beam]\nm = 0.3\n[robust]\nm = -1\n")
    found = read_config(cfg)
    assert float(found.beam.m) == 0.3
    with pytest.raises(InputError, match="robust"):
        found.robust


def test_from_tables_copies_its_input():
    tables = {"transfer": {"T": 2.0}}
    found = Config.from_tables(tables)
    tables["transfer"]["T"] = 5.0
    assert found.transfer.T == 2.0 and found.source is None and found.limits is None

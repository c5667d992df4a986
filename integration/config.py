"""The one config: a TOML file read once into one typed, immutable object.

Each layer declares the schema of its own table and checks it with its own messages
(``Beam.from_mapping`` for [beam], ``Transfer.from_mapping`` for [transfer],
``fmu_planner.limits.limits_from_tables`` for [limits] and [cart], ``fmu_planner.robust.robust_from_tables``
for [robust], ``integration.sweep.parse_study`` for a study's [plant] and [sweep]); this module, in the
layer that may know all of them, owns the list of tables a file may hold and assembles them.

The file is read (and its shape checked: known tables only) when the object is made; each table is
parsed the first time it is asked for, then kept, so a command reports the errors of the tables it
uses in the order it uses them, and a table it does not use costs nothing.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

from flatbeam.fmu_planner.planner import Transfer
from flatbeam.symbolic.beam import Beam, load_toml

if TYPE_CHECKING:  # imported where first used: a command that plans no limits loads no limits code
    from flatbeam.fmu_planner.limits import Limits
    from flatbeam.fmu_planner.robust import Robust
    from flatbeam.integration.sweep.study import Study

#: The top-level tables a flatbeam config may hold: [beam] and [transfer] (the plan), [limits] and [cart]
#: (the drive), [robust] (robust planning), [sweep] (read as part of a study) and the array of tables
#: [[moves]] (the planner FMU's schedule, fmu_planner.moves).
CONFIG_TABLES = ("beam", "transfer", "limits", "cart", "robust", "sweep", "moves")
#: The tables that are arrays of tables ([[name]]) rather than one table.
ARRAY_TABLES = ("moves",)
#: The tables of a parameter study file (``flatbeam sweep``): a config's and the [plant] that runs each case.
STUDY_TABLES = ("beam", "transfer", "limits", "cart", "robust", "plant", "sweep")


def _frozen(value):
    """A read-only view of a parsed TOML value (tables as mappingproxy, arrays as tuples)."""
    if isinstance(value, dict):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    return value


def _thawed(value):
    """A parsed TOML value as tomllib gives it (dicts and lists), for a layer's table parser."""
    if isinstance(value, Mapping):
        return {k: _thawed(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_thawed(v) for v in value]
    return copy.copy(value)


@dataclass(frozen=True)
class Config:
    """A config file read once: its tables as data, and each layer's object made from its table.

    Make it with :func:`flatbeam.read_config` (or :meth:`from_tables` for tables already in memory).
    ``beam``, ``transfer``, ``limits``, ``robust``, ``moves`` and ``study`` are parsed from the tables when first
    asked for, with the checks and messages of the layer that owns the table; a missing table takes the
    defaults rule of :func:`flatbeam.load_config` (the paper's Problem 2).

    Parameters
    ----------
    tables : Mapping
        The file's tables (read-only), as ``flatbeam.symbolic.beam.load_toml`` returns them.
    source : pathlib.Path or None
        The file they came from: a profile table (``beam.table``) is relative to its folder.
    """

    tables: Mapping = field(repr=False)
    source: Path | None = None

    @classmethod
    def from_tables(cls, tables: Mapping, source: str | Path | None = None) -> Config:
        """A Config of tables already parsed (a dict of dicts, as tomllib gives it); they are copied."""
        return cls(_frozen(dict(tables)), Path(source) if source is not None else None)

    def table(self, name: str) -> dict | list:
        """A fresh, mutable copy of one table (empty if the file has none; a list for ``[[moves]]``)."""
        return _thawed(self.tables.get(name, [] if name in ARRAY_TABLES else {}))

    @cached_property
    def beam(self) -> Beam:
        """The ``[beam]`` table's beam (the experiment's where it is missing)."""
        return Beam.from_mapping(self.table("beam"), base=self.source.parent if self.source else None)

    @cached_property
    def transfer(self) -> Transfer:
        """The ``[transfer]`` table's transfer (Problem 2's where it is missing)."""
        return Transfer.from_mapping(self.table("transfer"))

    @property
    def problem(self) -> tuple[Beam, Transfer]:
        """(beam, transfer): what a plan is made of, as :func:`flatbeam.problem` gives it for the paper's."""
        return self.beam, self.transfer

    @cached_property
    def limits(self) -> Limits | None:
        """The ``[limits]`` table with the ``[cart]`` mass; None without a ``[limits]`` table."""
        from flatbeam.fmu_planner.limits import limits_from_tables

        return limits_from_tables({name: self.table(name) for name in ("limits", "cart") if name in self.tables})

    @cached_property
    def robust(self) -> Robust | None:
        """The ``[robust]`` table; None without one."""
        from flatbeam.fmu_planner.robust import robust_from_tables

        return robust_from_tables({"robust": self.table("robust")} if "robust" in self.tables else {})

    @cached_property
    def moves(self) -> tuple:
        """The ``[[moves]]`` schedule (empty without one), its targets checked against ``[limits] position``."""
        from flatbeam.fmu_planner.moves import parse_moves

        if "moves" not in self.tables:
            return ()
        return parse_moves(self.table("moves"), self.limits.position if self.limits is not None else None)

    @cached_property
    def study(self) -> Study:
        """The tables as a parameter study (``[sweep]``, ``[plant]`` and the base case), checked whole."""
        from flatbeam.integration.sweep.study import parse_study  # the sweep layer sits above this module

        return parse_study({name: self.table(name) for name in self.tables}, str(self.source or ""))


def read_config(path: str | Path, tables: tuple[str, ...] = CONFIG_TABLES) -> Config:
    """Read a config file, once: a regular UTF-8 TOML file of at most 1 MiB holding only known tables.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.
    tables : tuple of str, optional
        The tables it may hold (default ``CONFIG_TABLES``; a study file: ``STUDY_TABLES``).

    Returns
    -------
    Config
        Its tables; each layer's object is parsed from them when first used.

    Raises
    ------
    flatbeam.InputError
        The file is unreadable, not TOML, or holds an unknown table (one line naming it and the allowed ones).
    """
    return Config.from_tables(load_toml(path, tables, arrays=ARRAY_TABLES), path)


def load_config(path: str | Path) -> tuple[Beam, Transfer]:
    """The beam and the transfer of a config file's ``[beam]`` and ``[transfer]`` tables.

    The defaults rule: every missing table or key takes the value of the paper's Problem 2 (the
    experiment's beam; T = 3, s = 1.5, N = 20, start = 0.4, end = 0, tol = 1e-12), so ``--problem 2``
    and a config holding the same values (or nothing) give the same plan. N = "auto" is used only
    when asked for. The file's shape is checked first (a regular UTF-8 file of at most 1 MiB, the
    tables of ``CONFIG_TABLES`` and their known keys only), then every value's range.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file. The other tables (``[limits]``, ``[cart]``, ``[robust]``, ``[sweep]``) may be present.

    Returns
    -------
    beam : flatbeam.Beam
        From ``[beam]``.
    transfer : flatbeam.Transfer
        From ``[transfer]``.

    Raises
    ------
    flatbeam.InputError
        The file is unreadable or malformed, or a value is out of range (one line naming it).
    """
    return read_config(path).problem


def once(path: str | Path | None):
    """A function that reads the config at ``path`` on its first call and returns the same Config after
    (None without a path): what ``cli.main`` keeps as ``args.config_once``, so a command reads its
    ``--config`` once, when it first needs it (its other inputs' errors come first, as before)."""
    return functools.cache(lambda: read_config(path) if path else None)


def of_args(args) -> Config | None:
    """The one Config of a command's ``--config`` (read on first use); None without ``--config``."""
    reader = getattr(args, "config_once", None)
    if reader is None:  # a namespace not made by cli.main
        return read_config(args.config) if getattr(args, "config", None) else None
    return reader()

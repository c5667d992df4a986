"""A parameter study read from TOML, as data: the base case, the swept parameters, the cases.

The study file holds the base ``[beam]`` and ``[transfer]`` (the tables of ``flatbeam plan``),
optional ``[limits]`` and ``[robust]``, a ``[plant]`` table (which plant runs each case) and a
``[sweep]`` table::

    [plant]
    kind = "fe"            # "fd", "fe" (Python reference plants), "fmu" (planner + plant FMU), or a list
    n = 50                 # mesh intervals
    after = 2.0            # simulated time after T (s); the residual is measured there
    dt = 1e-3              # time step of the plant / communication step of the FMUs (s)

    [sweep]
    samples = 200          # Monte Carlo draws per grid point (needed iff a parameter is a distribution)
    seed = 1               # seed of the draws
    batch = 25             # cases per batch (default: chosen from the study size and the workers)

    [sweep.transfer]       # parameters of the plan: the plant follows the same beam
    T = { linspace = [1.5, 3.0, 16] }
    [sweep.beam]           # the design: perturbs the plan and the plant alike
    EI_scale = [0.9, 1.0, 1.1]
    [sweep.plant]          # model error: perturbs only the plant, the plan stays nominal
    m = { linspace = [-0.1, 0.1, 21], relative = true }
    J = { normal = [0.0, 0.05], relative = true }

A parameter is a list of values, ``{ linspace = [start, stop, count] }``, or a distribution
``{ uniform = [low, high] }`` / ``{ normal = [mean, std] }``; ``relative = true`` makes the values
fractions of the base value (value = base * (1 + x)). Lists and ranges span a grid (the Cartesian
product, in file order); distributions are drawn ``samples`` times from ``numpy.random.default_rng(seed)``
in file order and the same draws are used at every grid point (common random numbers).
Nothing in the file is evaluated: numbers are numbers, and a profile string goes to the beam's own parser.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flatbeam.common.checks import finite, whole_number
from flatbeam.common.errors import InputError
from flatbeam.fmu_planner.planner import TRANSFER_KEYS, Transfer
from flatbeam.symbolic.beam import BEAM_KEYS, Beam

from ..config import STUDY_TABLES, read_config

PLANT_KINDS = ("fd", "fe", "fmu")
PLANT_KEYS = ("kind", "n", "after", "dt")
SWEEP_KEYS = ("samples", "seed", "batch", "transfer", "beam", "plant")
STUDY_KEYS = STUDY_TABLES  # the tables of a study file (integration.config owns the lists)
#: what each group of [sweep] may vary
GROUP_PARAMETERS = {
    "transfer": ("T", "s", "start", "end"),
    "beam": ("L", "m", "J", "EI_scale", "rho_scale"),
    "plant": ("L", "m", "J", "EI_scale", "rho_scale"),
}
#: the attachments' masses and inertias ([[beam.mass]], counted from the tip) as parameters of the
#: beam and plant groups: m1, J1, m2, J2, ...
def attachment_parameters(beam_table: dict) -> tuple[str, ...]:
    masses = beam_table.get("mass", [])
    count = len(masses) if isinstance(masses, list) else 0
    return tuple(f"{q}{i}" for i in range(1, count + 1) for q in ("m", "J"))


MAX_CASES = 1_000_000
MAX_COUNT = 100_000


class StudyError(InputError):
    """A study file that cannot be run: names the key, the value and what is allowed."""


@dataclass(frozen=True)
class Parameter:
    """One swept parameter: ``group.name``, its grid values or its distribution."""

    group: str
    name: str
    values: tuple[float, ...] | None = None  # grid parameters
    distribution: str | None = None  # "uniform" or "normal"
    arguments: tuple[float, float] | None = None
    relative: bool = False

    @property
    def column(self) -> str:
        return f"{self.group}.{self.name}"


@dataclass(frozen=True)
class PlantSpec:
    kinds: tuple[str, ...] = ("fe",)
    n: int = 50
    after: float = 2.0
    dt: float = 1e-3


@dataclass
class Study:
    beam_table: dict
    transfer_table: dict
    plant: PlantSpec
    parameters: list[Parameter]
    samples: int = 1
    seed: int | None = None
    batch: int | None = None
    limits: Any = None  # fmu_planner.limits.Limits or None
    robust: dict = field(default_factory=dict)
    source: str = ""

    @property
    def monte_carlo(self) -> bool:
        return any(p.distribution for p in self.parameters)

    @property
    def grid_parameters(self) -> list[Parameter]:
        return [p for p in self.parameters if p.values is not None]

    @property
    def random_parameters(self) -> list[Parameter]:
        return [p for p in self.parameters if p.distribution is not None]

    def case_values(self) -> list[dict[str, float]]:
        """The swept values of every case, in a fixed order: grid (file order, last fastest) x samples."""
        grid = self.grid_parameters
        rand = self.random_parameters
        draws = {}
        if rand:
            rng = np.random.default_rng(self.seed)
            for p in rand:
                a, b = p.arguments
                draws[p.column] = rng.uniform(a, b, self.samples) if p.distribution == "uniform" \
                    else rng.normal(a, b, self.samples)
        cases = []
        for point in itertools.product(*(p.values for p in grid)):
            for j in range(self.samples if rand else 1):
                values = {p.column: float(v) for p, v in zip(grid, point)}
                values.update({p.column: float(draws[p.column][j]) for p in rand})
                cases.append(values)
        return cases

    @property
    def n_cases(self) -> int:
        n = math.prod(len(p.values) for p in self.grid_parameters)
        return n * (self.samples if self.monte_carlo else 1)


# -- reading ---------------------------------------------------------------------------------------
def _error(key: str, value: Any, rule: str) -> StudyError:
    return StudyError(f"{key} = {value!r}: {rule}")


def _number(key: str, value: Any, rule: str = "must be a finite number") -> float:
    return finite(key, value, StudyError, rule=rule)


def _whole(key: str, value: Any, lo: int, hi: int) -> int:
    return whole_number(key, value, lo, hi, StudyError, rule=f"must be a whole number in {lo}..{hi}")


def _table(key: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise _error(key, value, "must be a table")
    return value


def _unknown(table: dict, allowed, section: str) -> None:
    unknown = [k for k in table if k not in allowed]
    if unknown:
        raise _error(f"{section}.{unknown[0]}", table[unknown[0]], f"unknown key; allowed: {', '.join(allowed)}")


def _parameter(group: str, name: str, spec: Any) -> Parameter:
    key = f"sweep.{group}.{name}"
    if isinstance(spec, list):
        if not spec or len(spec) > MAX_COUNT:
            raise _error(key, spec, f"a list of values must hold 1..{MAX_COUNT} numbers")
        return Parameter(group, name, values=tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(spec)))
    if not isinstance(spec, dict):
        raise _error(key, spec, "must be a list of numbers or a table with linspace, uniform or normal")
    _unknown(spec, ("linspace", "uniform", "normal", "relative"), key)
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        raise _error(f"{key}.relative", relative, "must be true or false")
    kinds = [k for k in ("linspace", "uniform", "normal") if k in spec]
    if len(kinds) != 1:
        raise _error(key, spec, "must have exactly one of linspace, uniform, normal")
    kind = kinds[0]
    args = spec[kind]
    if kind == "linspace":
        if not isinstance(args, list) or len(args) != 3:
            raise _error(f"{key}.linspace", args, "must be [start, stop, count]")
        start = _number(f"{key}.linspace[0]", args[0])
        stop = _number(f"{key}.linspace[1]", args[1])
        count = _whole(f"{key}.linspace[2]", args[2], 1, MAX_COUNT)
        values = tuple(float(v) for v in np.linspace(start, stop, count))
        return Parameter(group, name, values=values, relative=relative)
    if not isinstance(args, list) or len(args) != 2:
        raise _error(f"{key}.{kind}", args, "must be [low, high]" if kind == "uniform" else "must be [mean, std]")
    a = _number(f"{key}.{kind}[0]", args[0])
    b = _number(f"{key}.{kind}[1]", args[1])
    if kind == "uniform" and not a < b:
        raise _error(f"{key}.uniform", args, "must be [low, high] with low < high")
    if kind == "normal" and not b > 0:
        raise _error(f"{key}.normal[1]", args[1], "the standard deviation must be > 0")
    return Parameter(group, name, distribution=kind, arguments=(a, b), relative=relative)


def _plant(table: dict) -> PlantSpec:
    _unknown(table, PLANT_KEYS, "plant")
    kind = table.get("kind", "fe")
    kinds = kind if isinstance(kind, list) else [kind]
    if not kinds or any(k not in PLANT_KINDS for k in kinds) or len(set(kinds)) != len(kinds):
        raise _error("plant.kind", kind, f"must be one of {', '.join(PLANT_KINDS)} or a list of distinct ones")
    n = _whole("plant.n", table.get("n", 50), 4, 2000)
    after = _number("plant.after", table.get("after", 2.0), "must be a finite number > 0 (s)")
    dt = _number("plant.dt", table.get("dt", 1e-3), "must be a finite number > 0 (s)")
    if not after > 0:
        raise _error("plant.after", after, "must be a finite number > 0 (s)")
    if not 0 < dt <= after:
        raise _error("plant.dt", dt, f"must be a finite number in (0, plant.after = {after}] (s)")
    return PlantSpec(tuple(kinds), n, after, dt)


def _limits(table: dict, cart: dict):
    """[limits] and [cart] as fmu_planner.limits.Limits (its own checks and messages), or None."""
    from flatbeam.fmu_planner.limits import Limits

    if not table:
        if cart:
            raise _error("cart", cart, "only meaningful with a [limits] force limit")
        return None
    return Limits.from_mapping(dict(table), dict(cart))


def parse_study(data: dict, source: str = "") -> Study:
    """A Study from the parsed TOML tables; every rule is checked here, before anything runs."""
    _unknown(data, STUDY_KEYS, "study")
    beam_table = _table("beam", data.get("beam", {}))
    transfer_table = _table("transfer", data.get("transfer", {}))
    _unknown(beam_table, BEAM_KEYS, "beam")
    _unknown(transfer_table, TRANSFER_KEYS, "transfer")
    plant = _plant(_table("plant", data.get("plant", {})))
    sweep = _table("sweep", data.get("sweep", {}))
    _unknown(sweep, SWEEP_KEYS, "sweep")
    parameters = []
    for group, allowed in GROUP_PARAMETERS.items():
        table = _table(f"sweep.{group}", sweep.get(group, {}))
        if group != "transfer":
            allowed = allowed + attachment_parameters(beam_table)
        _unknown(table, allowed, f"sweep.{group}")
        parameters += [_parameter(group, name, spec) for name, spec in table.items()]
    for p in parameters:
        if p.group == "transfer" and p.name in ("start", "end") and p.relative:
            raise _error(f"sweep.transfer.{p.name}.relative", True, "start and end positions are absolute (m)")
    if not parameters:
        raise _error("sweep", sweep, "must vary at least one parameter (sweep.transfer, sweep.beam or sweep.plant)")
    monte_carlo = any(p.distribution for p in parameters)
    if monte_carlo:
        if "samples" not in sweep:
            raise _error("sweep.samples", None,
                         "a distribution needs the number of draws, a whole number in 1..1000000")
        if "seed" not in sweep:
            raise _error("sweep.seed", None, "a distribution needs a seed (a whole number >= 0), so the study repeats")
    elif "samples" in sweep:
        raise _error("sweep.samples", sweep["samples"], "only a study with a distribution draws samples")
    samples = _whole("sweep.samples", sweep.get("samples", 1), 1, MAX_CASES)
    seed = _whole("sweep.seed", sweep["seed"], 0, 2**63 - 1) if "seed" in sweep else None
    batch = _whole("sweep.batch", sweep["batch"], 1, 100_000) if "batch" in sweep else None
    study = Study(beam_table, transfer_table, plant, parameters, samples, seed, batch,
                  limits=_limits(_table("limits", data.get("limits", {})), _table("cart", data.get("cart", {}))),
                  robust=_table("robust", data.get("robust", {})), source=source)
    if study.n_cases > MAX_CASES:
        raise _error("sweep", f"{study.n_cases} cases", f"at most {MAX_CASES} cases per study")
    if "robust" in data:  # an empty [robust] table asks for robust plans too
        try:
            import flatbeam.fmu_planner.robust  # noqa: F401  (issue 13)
        except ImportError:
            raise _error("robust", study.robust, "robust plans are not available in this version of flatbeam; "
                         "remove the [robust] table") from None
        raise _error("robust", study.robust, "robust plans are not yet wired into sweeps; remove the [robust] table")
    # the base case must itself be valid: fail now, not in every case
    base_beam(study)
    base_transfer(study)
    return study


def load_study(path: str | Path) -> Study:
    """Read and check a parameter study: a TOML file of [beam], [transfer], [plant], [sweep] and the
    optional [limits] and [cart] tables (docs: Parameter studies).

    A study file is data, nothing in it is evaluated; every key, range and distribution is checked
    here, before anything runs.

    Parameters
    ----------
    path : str or pathlib.Path
        The study file.

    Returns
    -------
    flatbeam.integration.sweep.study.Study
        The checked study, for :func:`flatbeam.run_study`.

    Raises
    ------
    flatbeam.InputError
        A bad file, one line naming the key, the value and the rule (a ``StudyError``).
    """
    return read_config(path, STUDY_TABLES).study  # a study also has a [plant] table


def base_beam(study: Study) -> Beam:
    """The study's [beam]; a profile table's path is relative to the study file's folder."""
    return Beam.from_mapping(dict(study.beam_table), base=Path(study.source).parent if study.source else None)


def base_transfer(study: Study) -> Transfer:
    return Transfer.from_mapping(dict(study.transfer_table))

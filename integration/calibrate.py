"""``flatbeam calibrate``: fit beam parameters to measured natural frequencies (a tap test).

Least squares on log-parameters, p_j = p0_j exp(theta_j), of the relative frequency residuals
r_k = omega_k(p) / omega_k,measured - 1 (scipy.optimize.least_squares): relative residuals weigh
every mode alike, log-parameters keep masses and scales positive and make the Jacobian the
dimensionless sensitivity S_kj = d log omega_k / d log p_j. The model frequencies are the Hermite FE
plant's, Richardson-extrapolated from n and 2n elements (O(h^4) errors, so (16 omega_2n - omega_n) / 15;
1e-10 relative at n = 50 on the tests' stepped beams): independent of the generating functions' route.

Parameters (``--fit``): ``m``, ``J`` (tip), ``EI_scale``, ``rho_scale`` (factors on every EI and rho
expression of the beam, segments included; for a profile table, on its columns: the calibrated config
then names a scaled copy written beside it), ``massK.m``, ``massK.J`` (the K-th ``[[beam.mass]]``).
A parameter the data cannot determine is named: the Jacobian's singular values (relative to the
largest, below ``RANK_TOLERANCE`` counts as zero) give the number of combinations the frequencies fix,
and a parameter whose unit vector has more than ``UNDETERMINED_SHARE`` outside the determined
directions is reported. The calibrated config is the input with the fitted values, written atomically
to a new file (never over the input).
"""

from __future__ import annotations

import copy
import math
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flatbeam.common.errors import InputError
from flatbeam.common.files import atomic_write, writable_path
from flatbeam.plant import HermiteBeam, natural_frequencies
from flatbeam.symbolic.beam import Beam
from flatbeam.symbolic.beam import x as X

from .config import Config, of_args

RANK_TOLERANCE = 1e-5
UNDETERMINED_SHARE = 0.1
DEFAULT_INTERVALS = 50
SCALES = ("EI_scale", "rho_scale")
MAX_FREQUENCIES = 10


@dataclass
class Fit:
    """The result: fitted values, their start values, the log-sensitivities S (frequencies x parameters),
    the relative residual per frequency, the singular values of S and the undetermined parameters."""

    names: list[str]
    start: np.ndarray
    values: np.ndarray
    sensitivity: np.ndarray
    residuals: np.ndarray
    measured: np.ndarray
    model: np.ndarray
    singular_values: np.ndarray
    undetermined: list[str]
    rank: int
    free_directions: np.ndarray  # rows: combinations of log-parameters the data leave free


def _check_frequencies(frequencies) -> np.ndarray:
    values = np.asarray(frequencies, dtype=float)
    if not 1 <= values.size <= MAX_FREQUENCIES:
        raise InputError(f"--frequencies: {values.size} given; allowed 1..{MAX_FREQUENCIES} values in Hz "
                         "(the lowest modes, in order)")
    for k, f in enumerate(values, start=1):
        if not (math.isfinite(f) and f > 0):
            raise InputError(f"--frequencies value {k} = {float(f)!r}: must be a finite number of Hz > 0")
    if np.any(np.diff(values) <= 0):
        k = int(np.argmax(np.diff(values) <= 0)) + 2
        raise InputError(f"--frequencies value {k} = {float(values[k - 1])!r}: must be above the one before "
                         "(the lowest modes in increasing order)")
    return values


class BeamParameters:
    """The named parameters of a config's [beam] table: read them, and build the beam with new values."""

    def __init__(self, table: dict, base: Path, names: list[str]):
        self.table, self.base = table, base
        if not names:
            raise InputError("--fit: name at least one parameter (m, J, EI_scale, rho_scale, mass1.m, mass1.J, ...)")
        if len(set(names)) != len(names):
            raise InputError(f"--fit = {' '.join(names)}: a parameter is named twice")
        self.names = names
        self.nominal = Beam.from_mapping(table, base=base)
        self.start = np.array([self._start(name) for name in names])

    def _start(self, name: str) -> float:
        masses = list(self.table.get("mass", ()))
        allowed = "m, J, EI_scale, rho_scale" + (f", mass1.m .. mass{len(masses)}.J" if masses else
                                                 " (the config has no [[beam.mass]] for massK.m, massK.J)")
        if name in ("m", "J"):
            value = float(getattr(self.nominal, name))
        elif name in SCALES:
            value = 1.0
        else:
            match = re.fullmatch(r"mass([1-9][0-9]*)\.(m|J)", name)
            if not match or int(match[1]) > len(masses):
                raise InputError(f"--fit {name}: not a parameter of this beam; allowed: {allowed}")
            value = float(getattr(self.nominal.masses[int(match[1]) - 1], match[2]))
        if not value > 0:
            raise InputError(f"--fit {name}: its value in the config is {value!r}; a fit on log-parameters needs a "
                             "value > 0 to start from (give a guess in the config)")
        return value

    def scales(self, values) -> dict[str, float]:
        """The rho and EI factors among ``values`` (1 where not fitted)."""
        fitted = dict(zip(self.names, values))
        return {key: float(fitted.get(f"{key}_scale", 1.0)) for key in ("rho", "EI")}

    def table_rows(self, values) -> list[tuple[float, float, float]]:
        """A profile table's samples (x, rho, EI) with the scales of ``values``: the table is piecewise
        linear, so the segments' values at their ends are its rows."""
        factor = self.scales(values)
        ends = [seg.start for seg in self.nominal.segments] + [self.nominal.segments[-1].end]
        pieces = list(self.nominal.segments) + [self.nominal.segments[-1]]
        return [(float(x), factor["rho"] * float(seg.rho.expr.subs(X, x)), factor["EI"] * float(seg.EI.expr.subs(X, x)))
                for x, seg in zip(ends, pieces)]

    def mapping(self, values) -> dict:
        """The [beam] table with the parameters set to ``values`` (a profile table as segments when scaled)."""
        table = copy.deepcopy(self.table)
        if "table" in table and self.scales(values) != {"rho": 1.0, "EI": 1.0}:
            rows = self.table_rows(values)
            del table["table"]
            table["segment"] = [{"end": repr(b[0]), "rho": f"{a[1]!r} + ({b[1]!r} - {a[1]!r})*(x - {a[0]!r})/"
                                 f"({b[0]!r} - {a[0]!r})", "EI": f"{a[2]!r} + ({b[2]!r} - {a[2]!r})*(x - {a[0]!r})/"
                                 f"({b[0]!r} - {a[0]!r})"} for a, b in zip(rows[:-1], rows[1:])]
        kept = [(n, v) for n, v in zip(self.names, values) if not ("table" in self.table and n in SCALES)]
        for name, value in kept:  # a table's scales are in its segments above (or 1)
            text = repr(float(value))
            if name in ("m", "J"):
                table[name] = text
            elif name in SCALES:
                key = name.split("_")[0]  # every profile of the beam: each segment's, or the one of [beam]
                for holder in table["segment"] if "segment" in table else [table]:
                    holder[key] = f"{text}*({holder.get(key, _DEFAULTS[key])})"
            else:
                k, attr = name[4:].split(".")
                table["mass"][int(k) - 1][attr] = text
        return table

    def beam(self, values) -> Beam:
        return Beam.from_mapping(self.mapping(values), base=self.base)


_DEFAULTS = {"EI": "0.297*(1+3*x)", "rho": "0.11*(1+3*x)"}  # Beam's defaults (the experiment)


def model_frequencies(beam: Beam, count: int, n_intervals: int = DEFAULT_INTERVALS) -> np.ndarray:
    """omega_1..omega_count (rad/s) of the FE plant, Richardson-extrapolated from n and 2n elements."""
    coarse = natural_frequencies(HermiteBeam(beam, n_intervals), count)
    fine = natural_frequencies(HermiteBeam(beam, 2 * n_intervals), count)
    return (16 * fine - coarse) / 15


def _directions(S: np.ndarray) -> tuple[np.ndarray, int, np.ndarray]:
    """(singular values, rank, right singular vectors as rows) of the sensitivity matrix."""
    _, sigma, vt = np.linalg.svd(S, full_matrices=True)
    rank = int(np.sum(sigma > RANK_TOLERANCE * sigma[0])) if sigma.size and sigma[0] > 0 else 0
    return sigma, rank, vt


def fit(parameters: BeamParameters, frequencies_hz, n_intervals: int = DEFAULT_INTERVALS, progress=None) -> Fit:
    """Least squares of the named parameters to the measured frequencies (Hz), from the config's values.

    The sensitivity at the start fixes the directions the data determine; the fit moves only along them
    (a free direction would let the solver drift to values the beam refuses), and the sensitivity at the
    result is the one reported."""
    from scipy.optimize import least_squares

    from flatbeam.common.errors import FlatbeamError

    measured = 2 * math.pi * _check_frequencies(frequencies_hz)
    count, say = len(measured), progress or (lambda _: None)

    def values(theta):
        return parameters.start * np.exp(theta)

    def residuals(theta):
        at = ", ".join(f"{n} = {v:.6g}" for n, v in zip(parameters.names, values(theta)))
        say(f"FE frequencies at {at}")
        try:
            beam = parameters.beam(values(theta))
        except FlatbeamError as exc:
            raise InputError(f"--fit: the fit reached {at}, where the beam is refused ({exc}); check that the "
                             "frequencies belong to this beam, or fit fewer parameters") from None
        return model_frequencies(beam, count, n_intervals) / measured - 1

    def sensitivity(theta):
        # central differences with a step of 1e-4 in log p: truncation ~1e-8, and the FE frequencies' own
        # rounding (~1e-11 relative) over the step ~1e-7, well below RANK_TOLERANCE
        step, columns = 1e-4, []
        for j in range(len(theta)):
            e = np.zeros(len(theta))
            e[j] = step
            columns.append((np.log1p(residuals(theta + e)) - np.log1p(residuals(theta - e))) / (2 * step))
        return np.column_stack(columns)

    _, rank, vt = _directions(sensitivity(np.zeros(len(parameters.names))))
    basis = vt[:rank]  # the fit's coordinates z: theta = basis^T z
    result = least_squares(lambda z: residuals(basis.T @ z), np.zeros(rank), method="trf", jac="3-point",
                           diff_step=1e-4, xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=200)
    theta = basis.T @ result.x
    S = sensitivity(theta)
    sigma, rank, vt = _directions(S)
    share = 1 - np.sum(vt[:rank] ** 2, axis=0)  # of each parameter's unit vector outside the determined space
    undetermined = [n for n, s in zip(parameters.names, share) if s > UNDETERMINED_SHARE]
    fun = result.fun
    return Fit(names=parameters.names, start=parameters.start, values=values(theta), sensitivity=S,
               residuals=fun, measured=measured, model=measured * (1 + fun), singular_values=sigma,
               undetermined=undetermined, rank=rank, free_directions=vt[rank:])


def report(result: Fit) -> str:
    lines = [f"{'parameter':>10}  {'start':>13}  {'fitted':>15}  {'change':>9}  sensitivity d log f_k / d log p"]
    for j, name in enumerate(result.names):
        change = result.values[j] / result.start[j] - 1
        sens = " ".join(f"{v:+.3f}" for v in result.sensitivity[:, j])
        lines.append(f"{name:>10}  {result.start[j]:>13.6g}  {result.values[j]:>15.10g}  {change:>+9.3%}  {sens}")
    lines.append(f"{'mode':>10}  {'measured (Hz)':>14}  {'model (Hz)':>14}  {'residual':>10}")
    for k, (f, g, r) in enumerate(zip(result.measured, result.model, result.residuals), start=1):
        lines.append(f"{k:>10}  {f / (2 * math.pi):>14.8g}  {g / (2 * math.pi):>14.8g}  {r:>+10.2e}")
    lines.append("singular values of the sensitivity: " + ", ".join(f"{s:.3g}" for s in result.singular_values))
    if len(result.names) > len(result.measured):
        lines.append(f"warning: {len(result.names)} parameters from {len(result.measured)} frequencies: "
                     "more unknowns than data")
    if result.undetermined:
        lines.append(f"warning: {len(result.measured)} frequencies determine {result.rank} combination(s) of the "
                     f"{len(result.names)} parameters; not determined by the data: {', '.join(result.undetermined)} "
                     "(the fit keeps the config's values along the free combinations below: measure more modes "
                     "or fit fewer parameters)")
        for row in result.free_directions:
            terms = " ".join(f"{v:+.3f} log {n}" for v, n in zip(row, result.names) if abs(v) > 1e-3)
            lines.append(f"  free combination (the frequencies do not change along it): {terms}")
    return "\n".join(lines)


# -- the calibrated config: the input's tables with the [beam] values replaced ----------------------
def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise InputError(f"config value {value!r}: cannot be written back (a TOML date or inline table)")


def dump_toml(data: dict) -> str:
    """A config's tables as TOML: top-level tables with scalar/array keys, sub-tables, arrays of tables."""
    out = []

    def table(name: str, body: dict, header: str) -> None:
        out.append(header)
        for key, value in body.items():
            if not isinstance(value, dict) and not (isinstance(value, list) and value and isinstance(value[0], dict)):
                out.append(f"{key} = {_toml_value(value)}")
        for key, value in body.items():
            if isinstance(value, dict):
                table(f"{name}.{key}", value, f"\n[{name}.{key}]")
            elif isinstance(value, list) and value and isinstance(value[0], dict):
                for item in value:
                    table(f"{name}.{key}", item, f"\n[[{name}.{key}]]")

    for name, body in data.items():
        table(name, body, f"[{name}]" if not out else f"\n[{name}]")
    return "\n".join(out) + "\n"


def calibrated_config(found: Config, out: Path, beam_table: dict, table_name: str | None = None) -> str:
    """The input config's text with ``beam_table`` as [beam]; ``table_name``: a new profile table beside
    ``out`` (a scaled one), else the input's table, its path rewritten relative to ``out``."""
    config, data = found.source, {name: found.table(name) for name in found.tables}
    beam_table = copy.deepcopy(beam_table)
    if table_name is not None:
        beam_table["table"] = table_name
    elif "table" in beam_table:  # the CSV path is relative to the config: keep it pointing at the same file
        csv = (config.parent / beam_table["table"]).resolve()
        beam_table["table"] = os.path.relpath(csv, out.absolute().parent)
    data["beam"] = beam_table
    return dump_toml(data)


def default_out(config: Path) -> Path:
    return config.with_name(config.stem + ".calibrated.toml")


def cmd_calibrate(args, progress) -> int:
    if not 4 <= args.n <= 1000:
        raise InputError(f"-n = {args.n}: the coarser FE mesh must have 4 to 1000 elements")
    config = Path(args.config)
    out = Path(args.out) if args.out else default_out(config)
    if config.exists() and out.exists() and out.resolve() == config.resolve():
        raise InputError(f"--out = {str(out)!r}: is the input config; the calibrated config goes to a new file")
    writable_path(out, "--out")
    found = of_args(args)  # the one read of --config
    table = found.table("beam")
    parameters = BeamParameters(table, config.parent, list(args.fit))
    result = fit(parameters, args.frequencies, args.n, progress=progress)
    progress.close()
    print(report(result))
    values, csv_path = result.values, None
    if "table" in table and parameters.scales(values) != {"rho": 1.0, "EI": 1.0}:
        csv_path = scaled_table_path(config, table["table"], out)
        rows = parameters.table_rows(values)
        values = [1.0 if n in SCALES else v for n, v in zip(parameters.names, values)]  # the scales are in the CSV
    text = calibrated_config(found, out, parameters.mapping(values), csv_path.name if csv_path else None)
    if csv_path is not None:
        csv_text = "x,rho,EI\n" + "".join(f"{x!r},{r!r},{e!r}\n" for x, r, e in rows)
        atomic_write(csv_path, lambda tmp: Path(tmp).write_text(csv_text, encoding="utf-8"))
        print(f"wrote {csv_path} (the profile table with the fitted scales)")
    Beam.from_mapping(tomllib.loads(text).get("beam", {}), base=out.absolute().parent)  # it reads back
    atomic_write(out, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    print(f"wrote {out}")
    return 0


def scaled_table_path(config: Path, table_name: str, out: Path) -> Path:
    """Where a scaled profile table goes: beside ``out``, named after it, never over the input's table."""
    path = out.with_name(out.name.removesuffix(".toml") + ".profile.csv")
    source = (config.parent / table_name).resolve()
    if path.resolve() == source:
        raise InputError(f"--out = {str(out)!r}: its profile table {path.name} would replace the input's "
                         f"{table_name}; choose another --out")
    writable_path(path, "--out's profile table")
    return path


def add_parser(sub) -> None:
    """``flatbeam calibrate``: registered by integration/cli.py."""
    import argparse
    import textwrap

    p = sub.add_parser("calibrate", formatter_class=argparse.RawDescriptionHelpFormatter,
                       help="fit beam parameters (tip mass, scales, attached masses) to measured natural frequencies",
                       description=textwrap.fill(
                           "Least squares of the named beam parameters to measured natural frequencies "
                                   "(the lowest modes, Hz); prints the fit with each parameter's sensitivity and "
                                   "the residual per frequency, warns where the data cannot determine a parameter, "
                                   "and writes the calibrated config.", 100),
                       epilog="examples:\n  flatbeam calibrate --config axis.toml --frequencies 2.31 17.9 51.2 "
                              "--fit m EI_scale\n  flatbeam calibrate --config axis.toml --frequencies 2.3 18 "
                              "--fit mass1.m --out fitted.toml")
    p.add_argument("--config", metavar="FILE", required=True, help="TOML file with the [beam] table to calibrate")
    p.add_argument("--frequencies", type=float, nargs="+", required=True, metavar="F",
                   help="measured natural frequencies in Hz, the lowest modes in increasing order")
    p.add_argument("--fit", nargs="+", required=True, metavar="NAME",
                   help="parameters to fit: m, J, EI_scale, rho_scale, mass1.m, mass1.J, ...")
    p.add_argument("--out", metavar="FILE", help="the calibrated config to write (default: CONFIG's name with "
                                                 ".calibrated.toml; never the input)")
    p.add_argument("-n", type=int, default=DEFAULT_INTERVALS, metavar="N",
                   help=f"FE elements of the coarser of the two meshes, 4..1000 (default {DEFAULT_INTERVALS})")
    p.set_defaults(func=cmd_calibrate)

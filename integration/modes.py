"""``flatbeam modes``: the beam's natural frequencies by two independent routes, and its mode shapes.

The generating-function route: the roots of C(-omega^2) = sum_l c_l (-omega^2)^l, the characteristic
function of the series (the roots the robust planner uses, fmu_planner.robust.natural_frequencies);
the plant route: the Hermite finite-element plant on a fine mesh (plant.fe, errors O(h^4)). Their
relative difference is the check a user sees: both routes must agree before a plan is trusted.
The mode shapes are the FE plant's, normalised to a unit tip deflection magnitude (max |w| = 1 if
the tip is a node of the mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flatbeam.common.errors import FlatbeamError, InputError
from flatbeam.fmu_planner.robust import natural_frequencies as series_frequencies
from flatbeam.plant import HermiteBeam
from flatbeam.symbolic.beam import Beam

from .config import of_args

MAX_COUNT = 10
DEFAULT_COUNT = 5
DEFAULT_INTERVALS = 400  # FE: relative error ~1e-10 on the fifth mode of the experiment's beam
DEFAULT_TERMS = 30


@dataclass
class Modes:
    """Natural angular frequencies (rad/s) by both routes and the FE mode shapes w_k(x) at the nodes x."""

    series: np.ndarray
    plant: np.ndarray
    x: np.ndarray
    shapes: np.ndarray  # (count, len(x))
    n_intervals: int
    terms: int
    series_error: str | None = None  # why the series route gave no roots (then ``series`` is NaN)

    @property
    def relative_difference(self) -> np.ndarray:
        return self.plant / self.series - 1


def check_count(count) -> int:
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_COUNT:
        raise InputError(f"--count = {count!r}: must be an integer in 1..{MAX_COUNT}")
    return count


def beam_modes(beam: Beam, count: int = DEFAULT_COUNT, n_intervals: int = DEFAULT_INTERVALS,
               terms: int = DEFAULT_TERMS, progress=None) -> Modes:
    """The lowest ``count`` modes of ``beam`` clamped to a fixed cart, by the series and by the FE plant."""
    count = check_count(count)
    say = progress or (lambda _: None)
    say(f"finite-element plant ({n_intervals} elements)")
    model = HermiteBeam(beam, n_intervals)
    omega, phi = model.modes  # first: a mesh the beam cannot have fails before the series' work
    say(f"characteristic function of the generating functions (N = {terms})")
    try:
        series, series_error = series_frequencies(beam, count, terms), None
    except FlatbeamError as exc:  # the FE route still answers; the table says why the series did not
        series, series_error = np.full(count, np.nan), str(exc)
    w = np.vstack([phi[0::2, :count], np.zeros((1, count))]).T  # w at nodes 0..N (the clamp: 0 relative)
    scale = np.abs(w).max(axis=1, keepdims=True)
    sign = np.where(w[:, :1] < 0, -1.0, 1.0)
    return Modes(series=np.asarray(series), plant=omega[:count].copy(), x=model.x.copy(), shapes=sign * w / scale,
                 n_intervals=model.n_intervals, terms=terms, series_error=series_error)


def table(modes: Modes) -> str:
    """The frequencies side by side, in Hz, with their relative difference."""
    lines = [f"{'mode':>4}  {'series (Hz)':>16}  {'FE plant (Hz)':>16}  {'relative diff':>13}"]
    for k, (a, b, d) in enumerate(zip(modes.series, modes.plant, modes.relative_difference), start=1):
        lines.append(f"{k:>4}  {a / (2 * math.pi):>16.10g}  {b / (2 * math.pi):>16.10g}  {d:>13.2e}")
    lines.append(f"series: roots of C(-omega^2), N = {modes.terms}; FE plant: {modes.n_intervals} Hermite elements")
    if modes.series_error:
        lines.append(f"warning: no series roots ({modes.series_error}); the FE plant's frequencies stand alone")
    return "\n".join(lines)


def plot_modes(path, modes: Modes, beam: Beam) -> None:
    """The mode shapes along x (tip at x = 0), segment boundaries dashed, attachments marked."""
    from .plots import figure

    with figure(path, "Mode shapes of the beam clamped to a fixed cart") as (_, axes):
        ax = axes[0][0]
        for k, w in enumerate(modes.shapes, start=1):
            ax.plot(modes.x, w, label=f"mode {k}: {modes.plant[k - 1] / (2 * math.pi):.4g} Hz")
        for i, seg in enumerate(tuple(beam.segments)[1:]):
            ax.axvline(float(seg.start), color="0.5", ls="--", lw=1, label="segment boundary" if i == 0 else None)
        for a in beam.masses:
            ax.plot([float(a.at)], [0.0], "ks", ms=7, label=f"mass {float(a.m):g} kg at x = {float(a.at):g} m")
        ax.plot([0.0], [0.0], "k^", ms=8, label=f"tip mass {float(beam.m):g} kg")
        ax.set_xlabel("x (m): 0 = tip, L = clamp")
        ax.set_ylabel("w / max |w|")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))


def cmd_modes(args, progress) -> int:
    from flatbeam.common.files import writable_path

    png = writable_path(args.plot, "--plot") if args.plot else None
    if not 4 <= args.n <= 2000:
        raise InputError(f"-n = {args.n}: the FE mesh must have 4 to 2000 elements")
    beam = of_args(args).beam if args.config else Beam.experiment()
    modes = beam_modes(beam, args.count, args.n, progress=progress)
    progress.close()
    print(table(modes))
    worst = float(np.abs(modes.relative_difference).max())
    if worst > 1e-6:  # NaN (no series roots) is not > 1e-6: the table said so
        print(f"warning: the routes differ by up to {worst:.1e}: refine the mesh (-n) or raise N")
    if png:
        plot_modes(png, modes, beam)
        print(f"wrote {png}")
    return 0


def add_parser(sub) -> None:
    """``flatbeam modes``: registered by integration/cli.py."""
    import argparse
    import textwrap

    p = sub.add_parser("modes", formatter_class=argparse.RawDescriptionHelpFormatter,
                       help="natural frequencies (series roots beside the FE plant's) and mode shapes",
                       description=textwrap.fill(
                           "Natural frequencies of the beam clamped to a fixed cart: the roots of the "
                                   "generating functions' characteristic function beside the Hermite FE plant's, "
                                   "with their relative difference; --plot draws the mode shapes.", 100),
                       epilog="examples:\n  flatbeam modes\n  flatbeam modes --config axis.toml --count 3 "
                              "--plot modes.png")
    p.add_argument("--config", metavar="FILE", help="TOML file with a [beam] table (default: the paper's experiment)")
    p.add_argument("--count", type=int, default=DEFAULT_COUNT, help=f"modes, 1..{MAX_COUNT} (default 5)")
    p.add_argument("--plot", metavar="FILE", help="draw the mode shapes to this PNG (its folder must exist)")
    p.add_argument("-n", type=int, default=DEFAULT_INTERVALS, metavar="N",
                   help=f"FE plant elements, 4..2000 (default {DEFAULT_INTERVALS})")
    p.set_defaults(func=cmd_modes)

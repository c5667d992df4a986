"""CSV output and the figures of `reproduce` and `plan --plot` (matplotlib, no display needed).

One style for every figure (:data:`STYLE`): a title, axis labels with units,
legends outside the axes so they never cover data, and a size that reads at
100 % zoom (figures are 9-11 in wide at 100 dpi, text at 10 pt). Figures are
drawn on a bare :class:`matplotlib.figure.Figure` (no pyplot state) and written
atomically.

The functions that draw a residual (Figure 4, the sign-error figure) compute it
from the curves they are given, max |tip - planned tip| for t > T, and return
the values they drew, so a caller can check them against its own metrics.
"""

from __future__ import annotations

import csv
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from cycler import cycler  # a dependency of matplotlib

from flatbeam.common.files import atomic_write

STYLE = {
    "font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
    "xtick.labelsize": 9, "ytick.labelsize": 9, "figure.titlesize": 12, "figure.titleweight": "bold",
    "lines.linewidth": 1.5, "axes.grid": True, "grid.alpha": 0.3, "legend.framealpha": 0.9,
    "axes.prop_cycle": cycler(color=["#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                                          "#ff7f0e", "#8c564b"]),
}
DPI = 100
WIDTH = 10.0  # inches: 1000 px at 100 % zoom
LOG_FLOOR = 1e-16  # errors below this are drawn at the floor of a log axis (they are rounding)


def write_csv(path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    rows = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])

    def write(tmp: Path):
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            w.writerows([[repr(float(v)) for v in row] for row in rows])

    atomic_write(path, write)


@dataclass
class Margins:
    """Fixed space around and between the axes of a figure, in inches (to the measured decorations:
    the y tick labels and label ``left`` of each column, the legends right of the last column)."""

    top: float = 0.56  # suptitle and the top axes' title
    bottom: float = 0.5  # x tick labels and x label
    hgap: float = 0.34  # between rows: the lower axes' title (upper rows hide their x tick labels)
    wgap: float = 0.2  # between columns, besides the right column's measured y decorations
    pad: float = 0.12  # at the left and right figure edges


@contextmanager
def figure(path, title: str, nrows: int = 1, ncols: int = 1, width: float = WIDTH, height: float | None = None,
           sharex: bool | str = True, mosaic=None, margins: Margins | None = None, **subplot_kw):
    """A styled figure with a grid of axes (or a dict of axes for ``mosaic``); saved as PNG to
    ``path`` when the block ends. The block may set ``fig.explicit_layout`` to a function(fig, renderer)
    that places the axes itself (a mosaic must); a grid is placed by :func:`_place_grid` with ``margins``.
    The margins come from fixed sizes and the measured legends and tick labels in one pass, with no layout
    engine (matplotlib's constrained layout, which this replaced, is the baseline of
    benchmarks/bench_reproduce.py)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(width, height or 2.3 * nrows + 0.9))
        FigureCanvasAgg(fig)
        if mosaic is not None:
            axes = fig.subplot_mosaic(mosaic, **subplot_kw)
        else:
            axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False, **subplot_kw)
        yield fig, axes
        fig.suptitle(title, y=1 - 0.1 / fig.get_size_inches()[1])  # 0.1 in below the top, any height
        place = getattr(fig, "explicit_layout", None)
        if place is None:
            place = lambda f, r: _place_grid(f, r, axes, margins or Margins())  # noqa: E731
        place(fig, fig.canvas.get_renderer())
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=DPI, format="png"))


def left_decoration(ax, renderer) -> float:
    """Inches the y tick labels and y label take left of the axes."""
    box = ax.yaxis.get_tightbbox(renderer)
    return 0.0 if box is None else max(0.0, (ax.bbox.x0 - box.x0) / renderer.dpi)


def _right_decoration(ax, renderer) -> float:
    """Inches the y tick labels and label of a colorbar's axes take right of it."""
    box = ax.yaxis.get_tightbbox(renderer)
    return 0.0 if box is None else max(0.0, (box.x1 - ax.bbox.x1) / renderer.dpi)


def _right_legend(ax, renderer) -> float:
    """Inches a legend placed by :func:`_legend` takes right of the axes (0 if it has none)."""
    legend = ax.get_legend()
    if legend is None:
        return 0.0
    return legend.get_window_extent(renderer).width / renderer.dpi + 0.01 * ax.bbox.width / renderer.dpi


def _place_grid(fig, renderer, axes, m: Margins) -> None:
    """subplots_adjust from fixed margins, the widest y decorations of each column and the widest
    legend right of the last column (measured once: the draw does not lay out again)."""
    nrows, ncols = axes.shape
    W, H = fig.get_size_inches()
    lefts = [max(left_decoration(ax, renderer) for ax in axes[:, j]) for j in range(ncols)]
    right = max(_right_legend(ax, renderer) for ax in axes[:, -1])
    L, R = m.pad + lefts[0], m.pad + right
    gap = m.wgap + max(lefts[1:], default=0.0) + max((_right_legend(ax, renderer) for ax in axes[:, :-1].flat),
                                                     default=0.0)
    axes_w = (W - L - R - (ncols - 1) * gap) / ncols
    axes_h = (H - m.top - m.bottom - (nrows - 1) * m.hgap) / nrows
    fig.subplots_adjust(left=L / W, right=1 - R / W, bottom=m.bottom / H, top=1 - m.top / H,
                        wspace=gap / axes_w if ncols > 1 else 0.2, hspace=m.hgap / axes_h if nrows > 1 else 0.2)


def _legend(ax, **kw) -> None:
    """Legend to the right of the axes, where it cannot hide a curve."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def _mark_T(ax, T: float, label: bool = False) -> None:
    ax.axvline(T, color="0.35", lw=0.9, ls=":", label="t = T (end of the move)" if label else None)


# -- Figure 2 ------------------------------------------------------------------------------------

def plot_plan(path, labelled_signals, title: str = "Figure 2: cart input f(t) and planned tip w(0, t)") -> None:
    """The inputs f and the planned tip positions w(0, t); labelled_signals are (label, Signals)."""
    with figure(path, title, nrows=2) as (fig, axes):
        ax_f, ax_tip = axes[:, 0]
        for label, sig in labelled_signals:
            line, = ax_f.plot(sig.t, sig.f, label=f"{label}: f(t)")
            ax_tip.plot(sig.t, sig.tip, color=line.get_color(), label=f"{label}: w(0, t)")
        ax_f.set_title("cart position f(t) = w(L, t), the planned input")
        ax_f.set_ylabel("f [m]")
        ax_tip.set_title("tip-mass position w(0, t) of the plan")
        ax_tip.set_ylabel("w(0, t) [m]")
        ax_tip.set_xlabel("t [s]")
        for ax in (ax_f, ax_tip):
            _legend(ax)


# -- plan --plot: f and its derivatives --------------------------------------------------------

@dataclass
class PlanCurves:
    """f, f', f'', f''' and the planned tip on a grid t (SI units)."""

    t: np.ndarray
    f: np.ndarray
    f_dot: np.ndarray
    f_ddot: np.ndarray
    f_dddot: np.ndarray
    tip: np.ndarray


def plan_curves(plan, n: int = 4001) -> PlanCurves:
    """The plan's f and derivatives on [0, T]. f''' is d^3/dt^3 w(L, t) of the planned profile
    (w(L, t) = f(t) term by term, so it is the same series differentiated once more)."""
    t = np.linspace(0.0, plan.T, n)
    sig = plan.signals(t)
    L = float(plan.beam.L)
    f3 = plan.profile([L], t, t_derivative=3)[:, 0]
    return PlanCurves(t, sig.f, sig.f_dot, sig.f_ddot, f3, sig.tip)


# (attribute of PlanCurves, axis label, unit, [limits] key)
PLAN_PANELS = (("f", "f", "m", "position"), ("f_dot", "f′", "m/s", "velocity"),
               ("f_ddot", "f″", "m/s²", "acceleration"), ("f_dddot", "f‴", "m/s³", "jerk"),
               ("tip", "w(0, t)", "m", None))


def limit_band(limits, key: str | None) -> tuple[float, float] | None:
    """(lo, hi) for ``key`` from a [limits] table (mapping, or an object with attributes):
    a number b means |signal| <= b, a pair [lo, hi] means lo <= signal <= hi; None if absent."""
    if limits is None or key is None:
        return None
    value = limits.get(key) if hasattr(limits, "get") else getattr(limits, key, None)
    if value is None:
        return None
    if np.ndim(value) == 0:
        b = abs(float(value))
        return -b, b
    lo, hi = (float(v) for v in value)
    return lo, hi


def plot_plan_detail(path, labelled_plans, limits=None, title: str | None = None) -> dict:
    """Stacked panels of f, f', f'', f''' and the planned tip for each (label, MotionPlan).

    limits: optional [limits] table (``fmu_planner.limits.Limits``, or a mapping with its TOML
    keys ``position`` = [min, max], ``velocity``, ``acceleration``, ``jerk``: absolute bounds);
    each given limit is drawn as dashed lines on its panel. Returns what was drawn:
    {"peaks": {label: {attribute: max |value|}}, "limits": {key: (lo, hi)}, "beyond": [keys whose
    limit a curve exceeds, shaded red]}.
    """
    curves = [(label, plan_curves(plan)) for label, plan in labelled_plans]
    peaks = {label: {attr: float(np.max(np.abs(getattr(c, attr)))) for attr, *_ in PLAN_PANELS}
             for label, c in curves}
    drawn_limits, beyond_limits = {}, []
    title = title or "Planned cart motion f(t), its derivatives and the planned tip"
    with figure(path, title, nrows=len(PLAN_PANELS), height=1.75 * len(PLAN_PANELS) + 0.9,
                 margins=Margins(top=0.42, hgap=0.16)) as (fig, axes):
        for ax, (attr, name, unit, key) in zip(axes[:, 0], PLAN_PANELS):
            for label, c in curves:
                ax.plot(c.t, getattr(c, attr), label=f"{label}: max |{name}| = {peaks[label][attr]:.4g} {unit}")
            band = limit_band(limits, key)
            if band is not None:
                drawn_limits[key] = band
                lo, hi = band
                ax.axhline(lo, color="k", ls="--", lw=1.0, label=f"{key} limit")
                ax.axhline(hi, color="k", ls="--", lw=1.0)
                outside = False
                for _, c in curves:
                    y = getattr(c, attr)
                    for bound, beyond in ((hi, y > hi), (lo, y < lo)):
                        if beyond.any():
                            ax.fill_between(c.t, y, bound, where=beyond, color="#d62728", alpha=0.35, lw=0,
                                            label=None if outside else "beyond the limit")
                            outside = True
                if outside:
                    beyond_limits.append(key)
            ax.set_ylabel(f"{name} [{unit}]")
            _legend(ax)
        axes[-1, 0].set_xlabel("t [s]")
    return {"peaks": peaks, "limits": drawn_limits, "beyond": beyond_limits}


# -- Figure 3 ------------------------------------------------------------------------------------

def plot_profile(path, x, t, w, f, T: float, title: str = "Figure 3: the beam's deflection relative to the cart",
                 snapshots: int = 5) -> dict[str, float]:
    """Top left: w(x, t) - f(t) on a diverging colour scale centred on zero; top right: w(x, t)
    (x across, tip at 0 and cart at L; t up). Bottom: the deflection shape w(x, t_i) - f(t_i) at
    ``snapshots`` times from 0 to T and at the largest tip deflections either way.
    Returns {"max_abs": max |w - f| [m], "unit_scale": metres per unit of the colour scale}."""
    import matplotlib

    x, t, w, f = (np.asarray(a, dtype=float) for a in (x, t, w, f))
    rel = w - f[:, None]
    peak = float(np.max(np.abs(rel))) or 1.0
    scale, unit = (1.0, "m") if peak >= 0.1 else (1e-3, "mm") if peak >= 1e-4 else (1e-6, "µm")
    vmax = peak / scale
    with figure(path, title, height=8.2, mosaic=[["d", "w"], ["s", "s"]], height_ratios=[1.5, 1],
                 width_ratios=[1.2, 1]) as (fig, axes):
        ax_d, ax_w, ax_s = axes["d"], axes["w"], axes["s"]
        mesh = ax_d.pcolormesh(x, t, rel / scale, shading="auto", cmap="RdBu_r", vmin=-vmax, vmax=vmax)
        bar_d = fig.colorbar(mesh, ax=ax_d, label=f"w(x, t) − f(t) [{unit}]")
        ax_d.set_title("deflection relative to the cart, w − f (white: none)")
        mesh = ax_w.pcolormesh(x, t, w, shading="auto", cmap="viridis")
        bar_w = fig.colorbar(mesh, ax=ax_w, label="w(x, t) [m]")
        ax_w.set_title("absolute position w(x, t)")
        for ax in (ax_d, ax_w):
            ax.axhline(T, color="k", ls="--", lw=0.9)
            ax.text(0.02, T, "t = T", va="bottom", ha="left", fontsize=9, transform=ax.get_yaxis_transform(),
                    bbox={"facecolor": "white", "alpha": 0.8, "lw": 0, "pad": 1})
            ax.set_xlabel("x [m] (tip mass at 0, cart at L)")
            ax.set_ylabel("t [s]")
            ax.grid(False)
        # snapshot times: evenly spaced over [0, T] plus the extremes of the tip deflection
        during = np.nonzero((t > 0.05 * T) & (t <= T + 1e-12))[0]  # beyond the start, which t = 0 shows
        picks = set(int(np.argmin(np.abs(t - ti))) for ti in np.linspace(0.0, T, snapshots))
        picks |= {int(during[np.argmax(rel[during, 0])]), int(during[np.argmin(rel[during, 0])])}
        chosen = []
        for i in sorted(picks):
            if not chosen or t[i] - t[chosen[-1]] > 0.02 * T:
                chosen.append(i)
        colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.92, len(chosen)))
        for i, colour in zip(chosen, colours):
            ax_s.plot(x, rel[i] / scale, color=colour, label=f"t = {t[i]:.2f} s")
        ax_s.axhline(0.0, color="k", lw=0.8)
        ax_s.set_title("deflection shape w(x, t) − f(t) at times from 0 to T, and where the tip deflects most")
        ax_s.set_xlabel("x [m] (tip mass at 0, cart at L)")
        ax_s.set_ylabel(f"w − f [{unit}]")
        legend = ax_s.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=min(len(chosen), 8),
                             borderaxespad=0.0)

        def place(fig, renderer, m=Margins(hgap=0.75, wgap=0.05)):
            W, H = fig.get_size_inches()
            L = m.pad + max(left_decoration(ax, renderer) for ax in (ax_d, ax_s))
            R = m.pad + _right_decoration(bar_w.ax, renderer)
            gap = m.wgap + _right_decoration(bar_d.ax, renderer) + left_decoration(ax_w, renderer)
            below = legend.get_window_extent(renderer).height / renderer.dpi + m.pad
            # the legend hangs 0.2 of the bottom row's height (1 of 2.5 of the rows' height) below it
            B = (0.08 * (H - m.top - m.hgap) + below) / 1.08
            rows_h = H - m.top - B - m.hgap
            cols_w = W - L - R - gap
            fig.subplots_adjust(left=L / W, right=1 - R / W, bottom=B / H, top=1 - m.top / H,
                                wspace=gap / (cols_w / 2), hspace=m.hgap / (rows_h / 2))

        fig.explicit_layout = place
    return {"max_abs": peak, "unit_scale": scale}


# -- tracking error and residual -----------------------------------------------------------------

def tracking(t, tip, planned, T: float) -> tuple[np.ndarray, float]:
    """|tip - planned| on t and the residual max |tip - planned| for t > T (planned holds the end
    position after T)."""
    err = np.abs(np.asarray(tip, dtype=float) - np.asarray(planned, dtype=float))
    after = np.asarray(t) > T + 1e-12
    return err, float(np.max(err[after])) if after.any() else float("nan")


def _error_panel(ax, T: float, curves, styles=None, short=None) -> dict[str, float]:
    """log |tip - planned| for each (label, t, tip, planned) with its residual after T as a dashed
    horizontal line over t > T, its value written above the line (``short`` names, one text for
    residuals within a factor 2 of each other). Returns {label: residual}."""
    residuals, marks = {}, []
    styles = styles or [{}] * len(curves)
    short = short or [c[0] for c in curves]
    for (label, t, tip, planned), style, name in zip(curves, styles, short):
        err, res = tracking(t, tip, planned, T)
        residuals[label] = res
        line, = ax.plot(t, np.maximum(err, LOG_FLOOR), lw=0.8, alpha=0.85, label=f"{label}: |tip − planned|",
                        **style)
        ax.hlines(res, T, t[-1], colors=line.get_color(), linestyles="--", lw=1.8,
                  label=f"{label}: residual after T")
        marks.append((res, name, line.get_color(), t[-1]))
    marks.sort()
    groups: list[list] = []
    for mark in marks:
        if groups and mark[0] < 2 * groups[-1][0][0]:
            groups[-1].append(mark)
        else:
            groups.append([mark])
    for group in groups:
        res, _, color, t_end = group[-1]
        names = " = ".join(g[1] for g in group)
        ax.text(T + 0.5 * (t_end - T), res * 1.3, f"{names}: {res:.2g} m", color=color, ha="center", va="bottom",
                fontsize=9, fontweight="bold", bbox={"facecolor": "white", "alpha": 0.75, "lw": 0, "pad": 1})
    ax.set_yscale("log")
    _mark_T(ax, T, label=True)
    ax.set_ylabel("|tip − planned tip| [m]")
    return residuals


def _floor_ylim(ax, curves) -> None:
    """Log axis from just below the smallest residual/error that matters to above the largest error."""
    values = np.concatenate([np.abs(np.asarray(tip) - np.asarray(planned)) for _, _, tip, planned in curves])
    values = values[values > LOG_FLOOR]
    if values.size:
        lo = max(LOG_FLOOR, np.percentile(values, 1) / 3)
        ax.set_ylim(lo, values.max() * 30)  # room above the largest residual for its value


# -- Figure 4 ------------------------------------------------------------------------------------

@dataclass
class TipCase:
    """One case of Figure 4: the planned tip and each plant's tip, all on their own grids."""

    name: str
    T: float
    planned: tuple[np.ndarray, np.ndarray]  # (t, planned tip) for the top panel
    plants: list  # (label, t, tip, planned tip on that t)
    short: list | None = None  # short plant names for the residual values written on the panel


PLANT_STYLES = ({"color": "#1f77b4"}, {"color": "#ff7f0e", "ls": (0, (4, 3))}, {"color": "#2ca02c"})


def plot_tip(path, cases: list[TipCase], title: str = "Figure 4: tip position, planned and simulated"
             ) -> dict[str, dict[str, float]]:
    """Top row: planned tip and the co-simulated plant FMU's tip; bottom row: the tracking error
    |tip - planned| of every plant on a log scale with its residual after T. One column per case.
    Returns {case: {plant label: residual}} as drawn."""
    drawn = {}
    with figure(path, title, nrows=2, ncols=len(cases), width=WIDTH if len(cases) == 1 else 12.0,
                 height=6.6, sharex="col") as (fig, axes):
        for j, case in enumerate(cases):
            ax_tip, ax_err = axes[0, j], axes[1, j]
            ax_tip.plot(*case.planned, color="k", lw=2.6, alpha=0.35, label="planned w(0, t)")
            label, t, tip, _ = case.plants[0]
            ax_tip.plot(t, tip, color=PLANT_STYLES[0]["color"], lw=1.1, label=f"{label} (co-simulated)")
            _mark_T(ax_tip, case.T)
            ax_tip.set_title(f"{case.name}: tip w(0, t)")
            ax_tip.set_ylabel("w(0, t) [m]")
            drawn[case.name] = _error_panel(ax_err, case.T, case.plants, PLANT_STYLES, case.short)
            _floor_ylim(ax_err, case.plants)
            ax_err.set_title(f"{case.name}: tracking error and residual after T")
            ax_err.set_xlabel("t [s]")
            if j == len(cases) - 1:
                _legend(ax_tip)
                _legend(ax_err)
    return drawn


# -- the paper's sign error ----------------------------------------------------------------------

def plot_sign_error(path, name: str, T: float, curves, title: str | None = None) -> dict[str, float]:
    """The plant driven by the series with the corrected '−' and with the printed '+'.

    curves: (label, t, f, tip, planned tip) per plan. Top: f(t) of both; bottom: the tracking
    error on a log scale with the residual after T. Returns {label: residual} as drawn."""
    title = title or f"The paper's sign error in c_l ({name}): printed '+' against the corrected '−'"
    with figure(path, title, nrows=2, height=5.8) as (fig, axes):
        ax_f, ax_err = axes[:, 0]
        styles = ({"color": "#1f77b4"}, {"color": "#d62728"})
        for (label, t, f, _, _), style in zip(curves, styles):
            ax_f.plot(t, f, label=label, **style)
        _mark_T(ax_f, T)
        ax_f.set_title("cart input f(t) of each series")
        ax_f.set_ylabel("f [m]")
        errs = [(label, t, tip, planned) for label, t, _, tip, planned in curves]
        drawn = _error_panel(ax_err, T, errs, styles, short=["'−'", "'+'"])
        _floor_ylim(ax_err, errs)
        ax_err.set_title("tip tracking error; the residual after T is the vibration left")
        ax_err.set_xlabel("t [s]")
        _legend(ax_f)
        _legend(ax_err)
    return drawn


# -- the beam (issue 25) -------------------------------------------------------------------------

def plot_beam(path, beam, title: str = "The beam: profiles along x, segments and attachments") -> dict:
    """ρ(x) and EI(x) along the beam, each segment drawn on its own (a step shows as a jump), the
    segment boundaries dotted, the tip mass at x = 0 and every attachment marked with its m and J.
    Returns {"segments": how many, "attachments": how many, "rho": (min, max), "EI": (min, max)}."""
    extremes = {}
    with figure(path, title, nrows=2) as (fig, axes):
        ax_rho, ax_EI = axes[:, 0]
        for ax, name, label in ((ax_rho, "rho", "ρ(x) [kg/m]"), (ax_EI, "EI", "EI(x) [N m²]")):
            values = []
            for i, seg in enumerate(beam.segments):
                xs = np.linspace(float(seg.start), float(seg.end), 200)
                ys = getattr(seg, name)(xs)
                values.append(ys)
                ax.plot(xs, ys, color="C0", label="profile" if i == 0 else None)
            for seg in beam.segments[1:]:
                ax.axvline(float(seg.start), color="0.35", lw=0.9, ls=":",
                           label="segment boundary" if seg is beam.segments[1] else None)
            for j, a in enumerate(beam.masses):
                ax.axvline(float(a.at), color="C1", lw=1.2, ls="--", label="attachment" if j == 0 else None)
            ax.set_ylabel(label)
            values = np.concatenate(values)
            extremes[name] = (float(values.min()), float(values.max()))
        ax_rho.set_title(f"mass per length ρ(x), {len(beam.segments)} segment(s)")
        ax_EI.set_title("bending stiffness EI(x)")
        ax_EI.set_xlabel("x [m] (tip mass at 0, cart at L)")
        notes = [(0.0, f"tip: m = {float(beam.m):.4g} kg, J = {float(beam.J):.3g} kg m²")]
        notes += [(float(a.at), f"m = {float(a.m):.4g} kg, J = {float(a.J):.3g} kg m²") for a in beam.masses]
        for xv, text in notes:
            ax_rho.annotate(text, (xv, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                            textcoords="offset points", va="top", fontsize=8, rotation=0,
                            bbox={"facecolor": "white", "alpha": 0.8, "lw": 0, "pad": 1})
        ax_rho.plot([0.0], [beam.segments[0].rho([0.0])[0]], "s", color="C1", ms=8, label="tip mass")
        ax_rho.set_xlim(-0.02 * float(beam.L), 1.02 * float(beam.L))
        for ax in (ax_rho, ax_EI):
            _legend(ax)
    return {"segments": len(beam.segments), "attachments": len(beam.masses), **extremes}

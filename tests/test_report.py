"""`flatbeam reproduce` writes one self-contained report.html whose figures, table and numbers agree.

One reproduce run of both problems (module fixture) is checked from several sides: the page embeds
every figure as a readable PNG, nothing is loaded from the network, every number in the summary
table has a unit, the residuals drawn in Figure 4 and in the sign-error figure are the summary's,
and the figures' content matches quantities computed here by another route.
"""

import base64
import contextlib
import io
import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from flatbeam.fmu_planner.planner import make_plan, problem
from flatbeam.integration.cli import main
from flatbeam.integration.plots import PlanCurves, limit_band, plan_curves, plot_plan_detail
from flatbeam.integration.report import SUMMARY_COLUMNS
from flatbeam.integration.reproduce import FD_LABEL, FE_LABEL, FMU_LABEL, printed_sign_plan
from flatbeam.symbolic.generating import generating_functions

REPRODUCE = [pytest.mark.fmu, pytest.mark.slow]  # the tests that read one reproduce run (builds four FMUs)


def _marks(test):
    for mark in REPRODUCE:
        test = mark(test)
    return test


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    capture = io.StringIO()
    with contextlib.redirect_stdout(capture):
        assert main(["reproduce", "--out", str(out)]) == 0
    return out, capture.getvalue()


class Page(HTMLParser):
    """The report's images, inline SVGs, links and its summary table (header texts and cell texts)."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.svgs = [], [], 0
        self.headers, self.rows, self._in, self._table, self._text = [], [], None, False, ""

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a)
        elif tag == "a":
            self.links.append(a.get("href", ""))
        elif tag == "svg":
            self.svgs += 1
        elif tag == "table" and a.get("class") == "summary":
            self._table = True
        elif self._table and tag == "tr":
            self.rows.append([])
        elif self._table and tag in ("th", "td"):
            self._in, self._text = tag, ""

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = False
        elif self._table and tag == self._in:
            (self.headers if tag == "th" else self.rows[-1]).append(self._text.strip())
            self._in = None

    def handle_data(self, data):
        if self._in:
            self._text += data


def page(out) -> tuple[str, Page]:
    text = (out / "report.html").read_text(encoding="utf-8")
    parser = Page()
    parser.feed(text)
    return text, parser


@_marks
def test_reproduce_prints_the_report_path_last_and_writes_the_summary(run):
    out, printed = run
    assert printed.strip().splitlines()[-1] == f"report: {(out / 'report.html').resolve()}"
    assert "problem 1" in printed and "problem 2" in printed and "residual after T" in printed
    summary = json.loads((out / "summary.json").read_text())
    p2 = summary["problem 2"]
    assert p2["N"] == 20 and abs(p2["max_abs_f"] - 0.4) < 1e-12
    # the plant FMU and the Python plant on the same mesh agree; both are a few micrometres (O(h^2))
    assert 0.5 < p2["residual_after_T"] / p2["residual_python_plant"] < 2 and p2["residual_after_T"] < 5e-6
    assert (out / "problem2_system.ssp").exists()


@_marks
def test_every_figure_is_embedded_as_a_readable_png_and_nothing_comes_from_the_network(run):
    import matplotlib.image

    out, _ = run
    text, parsed = page(out)
    figures = json.loads((out / "figures.json").read_text())["figures"]
    assert len(figures) >= 5
    assert len(parsed.images) + parsed.svgs == len(figures) == text.count("<figure ")
    for img, entry in zip(parsed.images, figures):
        src = img["src"]
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        pixels = matplotlib.image.imread(io.BytesIO(data), format="png")
        assert pixels.shape[1] >= 900 and pixels.shape[0] >= 400  # readable at 100 %
        assert pixels.std() > 0.05  # not blank
        assert (out / entry["file"]).read_bytes() == data  # the file beside the page is the one shown
        assert entry["caption"] and entry["title"]
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)
    assert "<script" not in text and "<link" not in text


@_marks
def test_summary_table_has_a_unit_for_every_number_and_the_summary_values(run):
    out, _ = run
    _, parsed = page(out)
    summary = json.loads((out / "summary.json").read_text())
    units = [re.fullmatch(r"(.+) \[(.+)\]", h) for h in parsed.headers[1:]]
    assert parsed.headers[0] == "case" and all(units), parsed.headers
    assert [row[0] for row in parsed.rows[1:]] == list(summary)
    columns = {f"{head} [{unit}]": (key, fmt) for key, head, unit, fmt, _ in SUMMARY_COLUMNS}
    checked = 0
    for row in parsed.rows[1:]:
        assert len(row) == len(parsed.headers)
        for cell, header in zip(row[1:], parsed.headers[1:]):
            key, fmt = columns[header]
            if cell == "—":
                assert key not in summary[row[0]]
                continue
            float(cell)  # every cell is a number, with its unit in the header
            assert cell == format(summary[row[0]][key], fmt), (row[0], key)
            checked += 1
    assert checked >= 8 * len(summary)
    text, _ = page(out)
    assert "max |tip − planned end position| for t &gt; T" in text  # the residual is defined on the page


@_marks
def test_residual_panels_show_the_summary_residuals(run):
    out, _ = run
    summary = json.loads((out / "summary.json").read_text())
    drawn = json.loads((out / "figures.json").read_text())["drawn"]
    for case, r in summary.items():
        panel = drawn["figure4"][case]
        assert panel[FMU_LABEL] == pytest.approx(r["residual_after_T"], rel=1e-12)
        assert panel[FD_LABEL] == pytest.approx(r["residual_python_plant"], rel=1e-12)
        assert panel[FE_LABEL] == pytest.approx(r["residual_fe_plant"], rel=1e-12)
        # the gap the figure is there to show: O(h^2) finite differences against O(h^4) elements
        assert r["residual_python_plant"] > 100 * r["residual_fe_plant"]
    sign = drawn["sign_error"]
    assert sign["case"] == "problem 2"
    assert sign["minus"] == pytest.approx(summary["problem 2"]["residual_fe_plant"], rel=1e-12)
    assert sign["plus"] == pytest.approx(summary["problem 2"]["residual_printed_plus_fe"], rel=1e-12)
    assert sign["plus"] > 1e4 * sign["minus"]


@_marks
def test_figure3_shows_the_planned_starting_deflection(run):
    """Problem 1 starts bent: w(0,0) - f(0) from the plan's tip and input series (another route than
    the start profile the figure simulates from)."""
    out, _ = run
    fig3 = json.loads((out / "figures.json").read_text())["drawn"]["figure3"]
    plan = make_plan(*problem(1))
    s = plan.signals(np.array([0.0]))
    start = abs(float(s.tip[0] - s.f[0]))
    assert start > 0.1
    assert fig3["start_deflection"] == pytest.approx(start, rel=1e-9)
    assert fig3["max_abs_deflection"] >= start
    assert fig3["max_abs_deflection_after_T"] < 1e-4 * fig3["max_abs_deflection"]


def test_the_printed_sign_series_differs_from_the_plan_only_in_the_sign():
    plan = make_plan(*problem(2))
    gf = generating_functions(plan.beam, N=20, digits=30)
    wrong = printed_sign_plan(plan, gf)
    g, dg, h, dh = gf.g_L, gf.dg_L, gf.h_L, gf.dh_L
    for l, (c_plus, c_minus) in enumerate(zip(wrong.coefficients.input, plan.coefficients.input)):
        gh = sum(g[k] * dh[l - k] for k in range(l + 1))
        hg = sum(h[k] * dg[l - k] for k in range(l + 1))
        assert float(c_plus) == pytest.approx(float(gh + hg), rel=1e-12, abs=1e-300)
        assert float(c_minus) == pytest.approx(float(gh - hg), rel=1e-9, abs=1e-12 * float(abs(gh) + abs(hg)))
    assert wrong.coefficients.tip == plan.coefficients.tip
    t = np.array([0.0, plan.T])
    assert np.allclose(wrong.signals(t).f, plan.signals(t).f)  # same start and end, different path


def test_plan_curves_third_derivative_against_differences_of_the_second():
    plan = make_plan(*problem(2))
    c: PlanCurves = plan_curves(plan, n=6001)
    fd = np.gradient(c.f_ddot, c.t)
    assert np.max(np.abs(fd - c.f_dddot)[3:-3]) < 1e-4 * np.max(np.abs(c.f_dddot))
    assert np.max(np.abs(np.gradient(c.f_dot, c.t) - c.f_ddot)[3:-3]) < 1e-4 * np.max(np.abs(c.f_ddot))


@pytest.mark.slow
def test_plan_plot_draws_the_stacked_panels_with_limits(tmp_path, capsys):
    import matplotlib.image

    png = tmp_path / "plan.png"
    assert main(["plan", "--problem", "2", "--plot", str(png)]) == 0
    pixels = matplotlib.image.imread(png)
    assert pixels.shape[0] >= 900 and pixels.shape[1] >= 900  # five stacked panels
    plan = make_plan(*problem(2))
    drawn = plot_plan_detail(tmp_path / "limits.png", [("p2", plan)],
                             limits={"velocity": 0.5, "acceleration": 3.0, "jerk": 30.0, "position": [-0.1, 0.5]})
    peaks, summary = drawn["peaks"]["p2"], plan.summary()
    assert peaks["f_dot"] == pytest.approx(summary["max_abs_f_dot"], rel=1e-5)
    assert peaks["f_ddot"] == pytest.approx(summary["max_abs_f_ddot"], rel=1e-5)
    assert peaks["f"] == pytest.approx(0.4, rel=1e-12)
    assert drawn["limits"] == {"position": (-0.1, 0.5), "velocity": (-0.5, 0.5), "acceleration": (-3.0, 3.0),
                               "jerk": (-30.0, 30.0)}
    assert drawn["beyond"] == ["velocity"]  # |f'| = 0.578 m/s > 0.5; the jerk, 29.07 m/s^3, stays below 30
    assert matplotlib.image.imread(tmp_path / "limits.png").shape == pixels.shape


@pytest.mark.slow
def test_plan_plot_with_a_limits_table(tmp_path, capsys):
    """`plan --config --plot` draws the config's [limits]; a violated one still gives the plot (exit 3)."""
    import matplotlib.image

    from flatbeam.fmu_planner.limits import load_limits

    cfg = tmp_path / "lim.toml"
    cfg.write_text("[transfer]\nT = 3.0\ns = 1.5\nstart = 0.4\nend = 0.0\n"
                   "[limits]\nvelocity = 0.5\njerk = 40.0\nposition = [-0.1, 0.5]\n")
    png = tmp_path / "lim.png"
    assert main(["plan", "--config", str(cfg), "--plot", str(png)]) == 3  # |f'| = 0.578 m/s > 0.5 m/s
    assert matplotlib.image.imread(png).shape[1] >= 900
    drawn = plot_plan_detail(tmp_path / "again.png", [("lim", make_plan(*problem(2)))], limits=load_limits(cfg))
    assert drawn["limits"] == {"position": (-0.1, 0.5), "velocity": (-0.5, 0.5), "jerk": (-40.0, 40.0)}
    assert drawn["beyond"] == ["velocity"]


def test_limit_bands_from_a_table_or_an_object():
    class Limits:
        velocity = 2.0
        position = (-0.1, 0.5)

    assert limit_band({"velocity": 0.5}, "velocity") == (-0.5, 0.5)
    assert limit_band({"position": [0.0, 1.0]}, "position") == (0.0, 1.0)
    assert limit_band({"velocity": 0.5}, "jerk") is None and limit_band(None, "jerk") is None
    assert limit_band(Limits(), "velocity") == (-2.0, 2.0) and limit_band(Limits(), "position") == (-0.1, 0.5)
    assert limit_band(Limits(), "acceleration") is None


def test_extra_figures_are_embedded_png_or_inline_svg(tmp_path):
    """The place other modules' figures go (reproduce.run(extra_figures=...), reproduce.more_figures)."""
    from flatbeam.integration.report import FigureEntry, write_report
    from flatbeam.symbolic.beam import Beam

    svg = tmp_path / "extra.svg"
    svg.write_text('<?xml version="1.0"?>\n<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10">'
                   '<rect width="10" height="10"/></svg>')
    png = tmp_path / "extra.png"
    plot_plan_detail(png, [("p2", make_plan(*problem(2)))])
    summary = {"case": {"residual_after_T": 1.5e-6, "N": 20}}
    page_path = write_report(tmp_path / "report.html", beam=Beam.experiment(), frequencies_hz=[1.0, 2.0],
                             gf_methods=["exact"] * 3 + ["taylor"] * 2, plans={}, summary=summary,
                             figures=[FigureEntry("extra.svg", "", "an SVG"), FigureEntry(str(png), "a PNG", "png")],
                             n_intervals=150, fe_elements=80, after=2.0)
    text, parsed = page(tmp_path)
    assert page_path == tmp_path / "report.html"
    assert parsed.svgs == 1 and "<?xml" not in text and len(parsed.images) == 1
    assert base64.b64decode(parsed.images[0]["src"].split(",", 1)[1]) == png.read_bytes()
    assert "k = 0–2: exact" in text and "k = 3–4: piecewise Taylor" in text
    assert parsed.headers == ["case", "residual, plant FMU [m]", "N [terms]"]
    assert parsed.rows[1] == ["case", "1.50e-06", "20"]
    with pytest.raises(ValueError, match="not a PNG or SVG"):
        (tmp_path / "bad.png").write_bytes(b"GIF89a")
        write_report(tmp_path / "r2.html", beam=Beam.experiment(), frequencies_hz=[], gf_methods=["exact"],
                     plans={}, summary=summary, figures=[FigureEntry("bad.png", "", "")], n_intervals=150,
                     fe_elements=80, after=2.0)
    assert not (tmp_path / "r2.html").exists()  # nothing half-written


def test_figure_layout_keeps_legends_labels_and_titles_inside_and_apart(tmp_path):
    """The explicit margins (measured legends and tick labels, no layout engine) leave every decoration
    inside the figure and off the axes and each other, as constrained layout (the baseline of
    benchmarks/bench_reproduce.py) does."""
    from flatbeam.integration import plots

    engine = "explicit"
    t = np.linspace(0.0, 3.0, 301)
    with plots.figure(tmp_path / "f.png", "a suptitle", nrows=3, ncols=2, width=12.0) as (fig, axes):
        for j in range(2):
            for i, ax in enumerate(axes[:, j]):
                y = -12345.6 * np.sin(t) * 10.0**-i
                y = np.abs(y) + 1e-3 if (i, j) == (2, 1) else y
                ax.plot(t, y, label=f"a long legend label, max |f''| = {i}.2 m/s²")
                ax.set_title(f"panel {i}, {j}")
                ax.set_ylabel("f'' [m/s²]")
        axes[-1, 1].set_yscale("log")
        axes[-1, 0].set_xlabel("t [s]")
        plots._legend(axes[0, 1])
        plots._legend(axes[1, 1])
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    boxes = []
    for ax in axes.flat:
        parts = [ax.title, ax.yaxis, ax.xaxis] + ([ax.get_legend()] if ax.get_legend() else [])
        for part in parts:
            box = part.get_tightbbox(renderer) if hasattr(part, "get_tightbbox") else None
            box = box if box is not None else part.get_window_extent(renderer)
            if box.width == 0:
                continue
            assert page.x0 - 0.5 <= box.x0 and box.x1 <= page.x1 + 0.5, (engine, part, box)
            assert page.y0 - 0.5 <= box.y0 and box.y1 <= page.y1 + 0.5, (engine, part, box)
        legend = ax.get_legend()
        if legend is not None:
            assert legend.get_window_extent(renderer).x0 >= ax.bbox.x1  # right of its axes, not on them
        boxes.append(ax.get_tightbbox(renderer))
    title = fig._suptitle.get_window_extent(renderer)
    for i, a in enumerate(boxes):
        assert not a.overlaps(title), engine
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), (engine, a, b)

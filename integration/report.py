"""`report.html`: one self-contained page for `flatbeam reproduce`.

Everything is inside the file: the figures are embedded as base64 PNG (or
inline SVG), the style sheet is inline, and nothing is loaded from the network.
The page shows the beam, the transfer of every case with N and the method used
for each generating function, the summary table (every number with its unit and
a one-line definition) and every figure with a caption that says what to look at.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flatbeam.common.files import atomic_write


@dataclass
class FigureEntry:
    """A figure file (relative to the report's folder, or absolute), its title and caption."""

    file: str
    title: str
    caption: str


# (summary key, column header, unit, format, definition)
SUMMARY_COLUMNS = (
    ("max_abs_f", "max |f|", "m", ".4f", "largest cart excursion |f(t)| of the co-simulated planner FMU"),
    ("tip_at_T", "tip at T", "m", ".2e", "plant FMU tip position w(0, T) at the end of the move"),
    ("residual_after_T", "residual, plant FMU", "m", ".2e",
     "max |tip − planned end position| for t > T, planner FMU driving the plant FMU (fmpy co-simulation)"),
    ("residual_python_plant", "residual, Python FD plant", "m", ".2e",
     "the same, the plan driving the Python finite-difference plant on the plant FMU's mesh"),
    ("residual_fe_plant", "residual, Python FE plant", "m", ".2e",
     "the same on the Hermite finite-element plant (O(h⁴)): what is left of the plan's own error"),
    ("residual_printed_plus_fe", "residual, printed '+' (FE)", "m", ".2e",
     "the same on the FE plant with the paper's printed '+' in c_l (last case only)"),
    ("energy_ratio", "E(T) / E_max", "1", ".1e",
     "plant FMU beam energy in the cart frame (kinetic + strain) at T, over its largest value during the move"),
    ("N", "N", "terms", "d", "highest index l of the series f = Σ c_l p^(2l) kept by the plan"),
    ("wall_time", "wall time", "s", ".2f", "time this case took in this run (FMU builds included)"),
)

METHOD_TEXT = {
    "exact": "exact closed form (P_k(ξ) + Q_k(ξ) log ξ, exact rationals; adaptive-precision evaluation)",
    "sympy": "sympy closed form, evaluated at adaptive precision",
    "taylor": "piecewise Taylor series stepped from x = 0 (at the working precision)",
}

CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; max-width: 1100px; margin: 2em auto;
       padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.25em; margin-top: 1.8em;
     border-bottom: 1px solid #ccc; padding-bottom: 0.2em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.93em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f2; } td.name, th.name { text-align: left; }
figure { margin: 1.5em 0; } figure img, figure svg { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.95em; margin-top: 0.4em; } figcaption b { display: block; margin-bottom: 0.2em; }
table.summary td { white-space: nowrap; } table.defs td:first-child { white-space: nowrap; font-weight: bold; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def _e(value) -> str:
    return html.escape(str(value))


def _number(value, fmt: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "—"
    return format(value, fmt)


def _expr(value) -> str:
    """A profile expression as text, factored when sympy can."""
    try:
        import sympy as sp

        return str(sp.factor(value)) if isinstance(value, sp.Expr) else str(value)
    except Exception:  # a callable profile: its repr is all there is
        return str(value)


def _methods(methods: list[str]) -> list[tuple[str, str]]:
    """Runs of equal methods: [("k = 0–30", text), ...]."""
    runs, start = [], 0
    for k in range(1, len(methods) + 1):
        if k == len(methods) or methods[k] != methods[start]:
            span = f"k = {start}" if k - 1 == start else f"k = {start}–{k - 1}"
            runs.append((span, METHOD_TEXT.get(methods[start], methods[start])))
            start = k
    return runs


def _embed(folder: Path, entry: FigureEntry) -> str:
    path = Path(entry.file) if Path(entry.file).is_absolute() else folder / entry.file
    if path.suffix.lower() == ".svg":
        text = path.read_text()
        return text[text.index("<svg"):] if "<svg" in text else text
    data = path.read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"figure {path}: not a PNG or SVG file")
    return (f'<a href="{_e(entry.file)}"><img alt="{_e(entry.title or path.name)}" '
            f'src="data:image/png;base64,{base64.b64encode(data).decode()}"></a>')


def summary_table(summary: dict) -> str:
    cols = [c for c in SUMMARY_COLUMNS if any(c[0] in r for r in summary.values())]
    head = '<tr><th class="name">case</th>' + "".join(
        f'<th data-unit="{_e(unit)}">{_e(h)} [{_e(unit)}]</th>' for _, h, unit, _, _ in cols) + "</tr>"
    rows = []
    for name, r in summary.items():
        cells = "".join(f"<td>{_number(r[key], fmt)}</td>" if key in r else "<td>—</td>"
                        for key, _, _, fmt, _ in cols)
        rows.append(f'<tr><td class="name">{_e(name)}</td>{cells}</tr>')
    defs = "".join(f'<tr><td class="name">{_e(h)}</td><td class="name">{_e(unit)}</td>'
                   f'<td class="name">{_e(d)}</td></tr>' for _, h, unit, _, d in cols)
    return (f'<table class="summary">{head}{"".join(rows)}</table>'
            '<p>Units: m metres, s seconds, 1 a ratio, terms a count. Definitions:</p>'
            f'<table class="defs"><tr><th class="name">column</th><th class="name">unit</th>'
            f'<th class="name">definition</th></tr>{defs}</table>')


def beam_rows(beam, segment_routes: list[str] | None = None) -> list[tuple[str, str, str]]:
    """(quantity, value, unit) rows of the beam table: L, the tip, the profiles (one row pair per segment of
    a segmented beam, with the route of its generating functions) and the attachments."""
    rows = [("length L", f"{beam.L} = {float(beam.L):g}", "m"), ("tip mass m", f"{beam.m} = {float(beam.m):g}", "kg"),
            ("tip inertia J", f"{beam.J} = {float(beam.J):g}", "kg m²")]
    if len(beam.segments) == 1:
        rows += [("mass per length ρ(x)", _expr(beam.rho), "kg/m"), ("bending stiffness EI(x)", _expr(beam.EI), "N m²")]
    routes = segment_routes or [""] * len(beam.segments)
    for i, (seg, route) in enumerate(zip(beam.segments, routes), 1) if len(beam.segments) > 1 else ():
        where = f"segment {i}, x ∈ [{float(seg.start):g}, {float(seg.end):g}]"
        rows += [(f"{where}: ρ(x)", _expr(seg.rho.expr if seg.rho.expr is not None else seg.rho), "kg/m"),
                 (f"{where}: EI(x)", _expr(seg.EI.expr if seg.EI.expr is not None else seg.EI)
                  + (f" (route: {route})" if route else ""), "N m²")]
    rows += [(f"attachment at x = {float(a.at):g} m", f"m = {float(a.m):g} kg, J = {float(a.J):g} kg m²", "")
             for a in beam.masses]
    return rows


def write_report(path: str | Path, *, beam, frequencies_hz, gf_methods: list[str], plans: dict, summary: dict,
                 figures: list[FigureEntry], n_intervals: int, fe_elements: int, after: float,
                 segment_routes: list[str] | None = None) -> Path:
    """Write the page to ``path`` (atomically) and return its path. Figure files are read
    relative to the page's folder."""
    path = Path(path)
    folder = path.parent
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>flatbeam reproduce</title>"
             f"<style>{CSS}</style></head><body>",
             "<h1>flatbeam: the paper's Section 5, reproduced</h1>",
             "<p>Flatness-based motion planning of a non-uniform cantilever beam with a tip mass on a moving "
             "cart: the planner FMU computes the cart input f(t), the plant FMU (finite differences) simulates the "
             "beam, and fmpy co-simulates the two. The same plans also drive two Python reference plants.</p>"]

    parts.append("<h2>The beam</h2><table>")
    rows = beam_rows(beam, segment_routes)
    rows.append(("natural frequencies (clamped cart)",
                 ", ".join(f"{v:.4g}" for v in np.asarray(frequencies_hz)) + " …", "Hz"))
    for label, value, unit in rows:
        parts.append(f'<tr><td class="name">{_e(label)}</td><td class="name">{_e(value)}</td>'
                     f'<td class="name">{_e(unit)}</td></tr>')
    parts.append("</table><p>x = 0 is the tip mass, x = L the clamp on the cart: w(L, t) = f(t), "
                 f"w<sub>x</sub>(L, t) = 0. Frequencies from the Hermite FE model with {fe_elements} elements.</p>")

    parts.append("<h2>The transfers</h2><table><tr><th class='name'>case</th><th>T [s]</th><th>Gevrey order s</th>"
                 "<th class='name'>start p<sub>0</sub>(t)</th><th class='name'>end p<sub>T</sub>(t)</th>"
                 "<th>N requested</th><th>N used [terms]</th><th>omitted terms [of max |f|]</th></tr>")
    for name, plan in plans.items():
        tr = plan.transfer
        trunc = "—" if not math.isfinite(plan.truncation) else f"{plan.truncation:.1e}"
        parts.append(f"<tr><td class='name'>{_e(name)}</td><td>{tr.T:g}</td><td>{tr.s:g}</td>"
                     f"<td class='name'><code>{_e(tr.start)}</code></td><td class='name'><code>{_e(tr.end)}</code></td>"
                     f"<td>{_e(tr.N)}</td><td>{plan.N}</td><td>{trunc}</td></tr>")
    parts.append("</table><p>The flat output is p(t) = p<sub>0</sub>(t) ψ(t) + p<sub>T</sub>(T − t) ψ(T − t) with "
                 "the Gevrey step ψ of order s; the cart input is f(t) = Σ<sub>l ≤ N</sub> c<sub>l</sub> "
                 "p<sup>(2l)</sup>(t) with c<sub>l</sub> = Σ<sub>j+k=l</sub> g<sub>k</sub>(L) h′<sub>j</sub>(L) − "
                 "h<sub>k</sub>(L) g′<sub>j</sub>(L) (the paper prints '+': see the sign-error figure).</p>")
    parts.append("<p>Generating functions g<sub>k</sub>, h<sub>k</sub>, method per k:</p><ul>"
                 + "".join(f"<li>{_e(span)}: {_e(text)}</li>" for span, text in _methods(gf_methods)) + "</ul>")

    parts.append("<h2>Summary</h2>")
    parts.append(f"<p>Simulated from 0 to T + {after:g} s with 1 ms steps; plant FMU and Python FD plant: "
                 f"{n_intervals} finite-difference intervals; Python FE plant: {fe_elements} Hermite elements.</p>")
    parts.append(summary_table(summary))

    parts.append("<h2>Figures</h2>")
    for i, entry in enumerate(figures):
        title = entry.title or Path(entry.file).stem.replace("_", " ")
        parts.append(f'<figure id="fig{i}">{_embed(folder, entry)}<figcaption><b>{_e(title)}</b>'
                     f"{_e(entry.caption)}</figcaption></figure>")
    parts.append("<p>The PNG files are beside this page; <code>summary.json</code> holds the table, "
                 "<code>figures.json</code> the values each figure drew.</p></body></html>")
    text = "\n".join(parts)
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), name="report")
    return path

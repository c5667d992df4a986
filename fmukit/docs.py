"""What a tool and its user find in the archive besides the binaries: documentation/index.html
(what the FMU does, its variables, the plan or model it carries, a plot of its outputs, how it was
made), build instructions for the sources, and the icon (FMI 2 model.png, FMI 3 terminalsAndIcons/).

Everything here is plain text or a PNG written with zlib, so documenting an FMU costs milliseconds
and no plotting library: the plot is an inline SVG.
"""
from __future__ import annotations

import datetime
import html
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .platforms import MACOS_MIN
from .table import ModelTable


@dataclass
class Documentation:
    """What the exporter knows about the FMU beyond its variable table.

    ``summary``: paragraphs on what the FMU does (plain text, blank-line separated);
    ``carries``: rows (name, value) of what is baked in (the plan, the mesh);
    ``plot``: {output name: (t, values)} of its outputs, e.g. from the Python reference;
    ``notes``: further paragraphs (limits, caveats).
    """

    summary: str = ""
    carries: Sequence[tuple[str, str]] = ()
    plot: Mapping[str, tuple[Sequence[float], Sequence[float]]] = field(default_factory=dict)
    plot_title: str = "Outputs"
    notes: str = ""


def _paragraphs(text: str) -> str:
    return "\n".join(f"<p>{html.escape(' '.join(p.split()))}</p>" for p in text.split("\n\n") if p.strip())


def _num(x) -> str:
    return "" if x is None else (repr(x) if not isinstance(x, float) else f"{x:.10g}")


def variable_rows(table: ModelTable) -> list[tuple[str, ...]]:
    """One row per variable or family (w[1..N] as one row): name, causality, variability, type,
    unit, display unit, min, max, start, description."""
    rows = []
    for name, elements in table.fields:
        v = elements[0]
        label = v.name if table.family_size(name) is None else f"{name}[1..{len(elements)}]"
        if v.name.startswith("der(") and table.family_size(name) is not None:
            label = f"der({v.name[4:].split('[')[0]}[1..{len(elements)}])"
        starts = {e.start for e in elements}
        start = _num(v.start) if len(starts) == 1 else "per element"
        rows.append((label, v.causality, v.variability, v.type, v.unit or "", getattr(v, "display_unit", None) or "",
                     _num(v.min), _num(v.max), start, v.description))
    return rows


def svg_plot(series: Mapping[str, tuple[Sequence[float], Sequence[float]]], units: Mapping[str, str],
             width: int = 720, height: int = 150) -> str:
    """Stacked line plots (one panel per signal) as an inline SVG."""
    panels = []
    for k, (name, (t, y)) in enumerate(series.items()):
        t, y = np.asarray(t, float), np.asarray(y, float)
        top = k * (height + 10)
        lo, hi = float(np.min(y)), float(np.max(y))
        if hi - lo < 1e-300:
            lo, hi = lo - 1.0, hi + 1.0
        x0, x1, y0, y1 = 70, width - 10, top + 10, top + height - 25
        tx = x0 + (t - t[0]) / max(t[-1] - t[0], 1e-300) * (x1 - x0)
        ty = y1 - (y - lo) / (hi - lo) * (y1 - y0)
        step = max(1, len(t) // 800)
        points = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(tx[::step], ty[::step]))
        unit = units.get(name, "")
        panels.append(
            f'<rect x="{x0}" y="{y0}" width="{x1 - x0}" height="{y1 - y0}" fill="none" stroke="#999"/>'
            f'<polyline fill="none" stroke="#1f5fa8" stroke-width="1.5" points="{points}"/>'
            f'<text x="{x0 - 5}" y="{y0 + 10}" text-anchor="end" font-size="10">{hi:.4g}</text>'
            f'<text x="{x0 - 5}" y="{y1}" text-anchor="end" font-size="10">{lo:.4g}</text>'
            f'<text x="{x0 + 5}" y="{y0 + 12}" font-size="12">{html.escape(name)}'
            f'{" [" + html.escape(unit) + "]" if unit else ""}</text>'
            f'<text x="{x0}" y="{y1 + 14}" font-size="10">{t[0]:.4g} s</text>'
            f'<text x="{x1}" y="{y1 + 14}" text-anchor="end" font-size="10">{t[-1]:.4g} s</text>')
    total = len(series) * (height + 10)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{total}" '
            f'viewBox="0 0 {width} {total}" font-family="sans-serif">' + "".join(panels) + "</svg>")


def index_html(table: ModelTable, doc: Documentation, *, fmi_version: int, platforms: Sequence[str],
               source_files: Sequence[str], build_command: str, generated: datetime.datetime | None = None) -> str:
    """documentation/index.html."""
    when = (generated or datetime.datetime.now(datetime.timezone.utc)).strftime("%Y-%m-%d %H:%M UTC")
    esc = html.escape
    units = {v.name: v.unit or "" for v in table.variables}
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(table.model_name)}</title>",
        "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%;"
        "text-align:left;vertical-align:top}code{background:#f4f4f4}</style></head><body>",
        f"<h1>{esc(table.model_name)}</h1>",
        f"<p>{esc(table.description)}</p>",
        _paragraphs(doc.summary),
        "<h2>Interface</h2>",
        f"<p>FMI {fmi_version}.0, Co-Simulation{' and Model Exchange' if table.model_exchange else ''}. "
        f"Binaries for: {esc(', '.join(platforms))}. Sources in <code>sources/</code>.</p>",
    ]
    if doc.carries:
        parts += ["<h2>What this FMU carries</h2>", "<table>"]
        parts += [f"<tr><th>{esc(k)}</th><td>{esc(str(v))}</td></tr>" for k, v in doc.carries]
        parts.append("</table>")
    if doc.plot:
        parts += [f"<h2>{esc(doc.plot_title)}</h2>", svg_plot(doc.plot, units)]
    parts += ["<h2>Variables</h2>", "<table><tr>" + "".join(
        f"<th>{h}</th>" for h in ("name", "causality", "variability", "type", "unit", "display", "min", "max",
                                  "start", "description")) + "</tr>"]
    for row in variable_rows(table):
        if row[1] == "local" and row[0].startswith("der("):
            continue
        parts.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>")
    parts.append("</table>")
    if doc.notes:
        parts += ["<h2>Notes</h2>", _paragraphs(doc.notes)]
    parts += [
        "<h2>Rebuilding from the sources</h2>",
        f"<p>Compile the C files {esc(', '.join(source_files))} of <code>sources/</code> into a shared library "
        f"named <code>{esc(table.model_identifier)}</code> (all headers are in the same folder), e.g.</p>",
        f"<pre>{esc(build_command)}</pre>",
        "<p>See <code>documentation/build.txt</code>"
        + (" and <code>sources/buildDescription.xml</code>" if fmi_version == 3 else "") + ".</p>",
        "<h2>Made by</h2>",
        f"<p>{esc(table.generator or 'fmukit')}, {esc(when)}; {esc(table.copyright or '')} "
        f"License: {esc(table.license or 'see the archive')}.</p>",
        "</body></html>", ""]
    return "\n".join(parts)


def build_notes(table: ModelTable, source_files: Sequence[str], fmi_version: int, build_command: str) -> str:
    """documentation/build.txt: the build information FMI 2 has no file for (FMI 3: buildDescription.xml)."""
    return "\n".join([
        f"How to build {table.model_identifier} from sources/ (FMI {fmi_version}.0)",
        "",
        "Language: C99. Include folder: sources/ (all headers are next to the C files).",
        "Source files to compile (together, into one shared library):",
        *(f"  {name}" for name in source_files),
        "Preprocessor definitions: none. Libraries: the C math library (-lm on Linux).",
        f"Library name: {table.model_identifier} + the platform's extension (.so, .dll, .dylib).",
        "Only the FMI functions may be visible: compile with -fvisibility=hidden (GCC, Clang);",
        "the FMI headers mark the FMI functions for export.",
        _macos_note(),
        "",
        "One command (Linux, from the unzipped FMU):",
        f"  {build_command}",
        "",
    ])


def _macos_note() -> str:
    x86, arm = (".".join(map(str, MACOS_MIN[n])) for n in ("x86_64-darwin", "aarch64-darwin"))
    return (f"The macOS binaries load on macOS {x86} and later (x86_64) and {arm} and later (arm64);\n"
            f"to keep that range, build with -mmacosx-version-min={x86} (x86_64), -mmacosx-version-min={arm} (arm64).")


def host_build_command(identifier: str, source_files: Sequence[str], platform_folder: str) -> str:
    files = " ".join(f"sources/{f}" for f in source_files)
    return (f"cc -std=c99 -O2 -shared -fPIC -fvisibility=hidden -Isources {files} "
            f"-o binaries/{platform_folder}/{identifier}.so -lm")


# ---- the icon ------------------------------------------------------------------------------------------


def _png(rgb: np.ndarray) -> bytes:
    """An 8-bit RGB PNG of the (h, w, 3) uint8 array."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\0" + rgb[i].tobytes() for i in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def icon_png(kind: str = "planner", size: int = 128) -> bytes:
    """A size x size icon: a cart with a vertical beam and a tip mass; the planner's shows a
    planned S-curve beside it, the plant's a deflected beam."""
    y, x = np.mgrid[0:size, 0:size] / size
    img = np.full((size, size, 3), 255, np.uint8)

    def paint(mask, color):
        img[mask] = color

    dark, blue, grey, red = (40, 40, 40), (31, 95, 168), (150, 150, 150), (200, 60, 40)
    paint((y > 0.93), grey)  # rail
    paint((abs(x - 0.42) < 0.2) & (y > 0.76) & (y < 0.88), dark)  # cart
    for cx in (0.3, 0.54):
        paint((x - cx) ** 2 + (y - 0.9) ** 2 < 0.045 ** 2, dark)  # wheels
    bend = 0.12 if kind == "plant" else 0.0
    beam_x = 0.42 + bend * ((0.76 - y) / 0.62) ** 2  # clamped at the cart, free at the top
    paint((abs(x - beam_x) < 0.025) & (y > 0.14) & (y < 0.77), blue)
    tip_x = 0.42 + bend
    paint((x - tip_x) ** 2 + (y - 0.12) ** 2 < 0.07 ** 2, red)  # tip mass
    if kind == "planner":  # a smooth transition curve p(t), top right
        s = np.clip((x - 0.68) / 0.28, 0, 1)
        curve = 0.45 - 0.3 * (3 * s**2 - 2 * s**3)
        paint((x > 0.68) & (x < 0.96) & (abs(y - curve) < 0.018), dark)
    return _png(img)

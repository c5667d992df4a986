"""Markdown tables from the sweep benchmark's own output files (``benchmarks/bench_sweep.py`` runs kept in
docs/sweep/), so the performance page shows the measured numbers without anyone typing them.
conf.py calls :func:`write` at every build; a file this cannot parse is left to the raw listing below
the tables, never guessed at.
"""
from __future__ import annotations

import re
from pathlib import Path

COLUMNS = ["run", "wall s", "cases/s", "ms/case", "CPU ms", "overhead", "worker CPU", "client CPU", "cores",
           "batches", "load"]
PLANT = re.compile(r"^plant (?P<plant>\S+): (?P<what>.*)$")
ROW = re.compile(r"^  (bare|engine \d+|dask \d+|study \d+)  ")  # a run's line; other indented lines are summaries


def parse(text: str) -> list[tuple[str, list[list[str]]]]:
    """[(the 'plant ...' line, rows of cells)] of one benchmark output."""
    blocks, header, rows, title = [], None, [], None
    for line in text.splitlines():
        if PLANT.match(line):
            if title and rows:
                blocks.append((title, rows))
            title, header, rows = line, None, []
        elif title and line.strip().startswith("run ") and all(c in line for c in COLUMNS):
            header = [line.index(c) + len(c) for c in COLUMNS]  # numbers are right-aligned under their names
        elif title and header and (first := ROW.match(line)):
            cells = [first[1]]
            start = first.end(1)
            for end in header[1:]:
                cells.append(line[start:end].strip())
                start = end
            cells.append(line[start:].strip().strip("()"))
            rows.append(cells)
        elif title and header and line.startswith("  ") and line.strip():
            rows.append([line.strip()])  # a summary line (throughput, context)
    if title and rows:
        blocks.append((title, rows))
    return blocks


def markdown(path: Path) -> str:
    loads = [line for line in path.read_text().splitlines() if line.startswith("load average")]
    out = [f"`{path.name}`: " + "; ".join(loads), ""] if loads else []
    for title, rows in parse(path.read_text()):
        out += [f"**{title}** (`{path.name}`)", "", "| " + " | ".join(COLUMNS + ["note"]) + " |",
                "|" + "---|" * (len(COLUMNS) + 1)]
        notes = []
        for cells in rows:
            if len(cells) == 1:
                notes.append(cells[0])
            else:
                out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        out += [""] + [f"- {n}" for n in notes] + [""]
    return "\n".join(out)


def write(folder: Path, out: Path) -> None:
    """All benchmark runs of ``folder`` (bench-run-*.txt) as one Markdown file, rewritten if changed."""
    text = "\n".join(markdown(p) for p in sorted(folder.glob("bench-run-*.txt")))
    if not out.is_file() or out.read_text() != text:
        out.parent.mkdir(exist_ok=True)
        out.write_text(text)

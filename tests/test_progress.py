"""The one progress display (integration/progress.py): stages and counted cases, as the CLI and the sweep
have always printed them."""
from __future__ import annotations

import io
import re
import threading

from flatbeam.integration.progress import Progress


def test_counted_cases_say_resume_rate_and_the_final_line():
    buf = io.StringIO()
    threads = threading.active_count()
    p = Progress("sweep", stream=buf)
    p.cases(5, skipped=3)
    p.count(2, 1)
    p.count(3, 0)  # the last cases: no line (the final one follows)
    p.count(0, 0, final=True)
    assert threading.active_count() == threads  # counting needs no clock thread
    p.close()
    lines = buf.getvalue().splitlines()
    assert lines[0] == "sweep: 3 of 8 cases already done, 5 to run"
    assert re.fullmatch(r"sweep: 5/5 cases done, 1 failed, [0-9.]+ cases/s, elapsed [0-9.]+ s", lines[-1])
    assert len(lines) <= 3


def test_a_disabled_display_says_nothing():
    buf = io.StringIO()
    p = Progress("sweep", stream=buf, enabled=False, after=0.0)
    p.cases(2, skipped=1)
    p("a stage")
    p.count(2, 0, final=True)
    p.close()
    assert buf.getvalue() == ""


def test_a_study_run_reports_on_the_display_it_is_given(tmp_path):
    from flatbeam.integration.sweep import parse_study, run_study

    study = parse_study({"transfer": {"T": 3.0, "s": 1.5, "start": 0.4, "end": 0.0},
                         "plant": {"kind": "fd", "n": 8, "after": 0.5, "dt": 2e-3},
                         "sweep": {"plant": {"m": [0.3, 0.402]}}})
    buf = io.StringIO()
    result = run_study(study, None, workers=0, progress=Progress("sweep", stream=buf), figures=False)
    assert len(result.rows) == 2
    assert re.search(r"^sweep: 2/2 cases done, 0 failed, .* elapsed", buf.getvalue(), re.M)

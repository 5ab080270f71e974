"""The shared progress of long commands (hydrodesign.progress): one-line updates on a stream
that is not a terminal, rate-limited, and none for a short run."""

from __future__ import annotations

import io

from hydrodesign.progress import Progress


def test_progress_writes_one_line_per_update_when_not_a_terminal():
    out = io.StringIO()
    p = Progress(4, "design", interval=0.0, stream=out)
    p.step("first")
    p.fraction(1, 2)(0.5)
    p.update(4, "last")
    p.close()
    lines = out.getvalue().splitlines()
    assert lines == ["design: 1/4 (25 %) first", "design: 2/4 (50 %) 50% of the time span",
                     "design: 4/4 (100 %) last"]


def test_progress_is_quiet_for_a_run_shorter_than_its_interval():
    out = io.StringIO()
    p = Progress(3, "trim", interval=60.0, stream=out)
    for what in ("a", "b", "c"):
        p.step(what)
    p.close()
    assert out.getvalue() == ""

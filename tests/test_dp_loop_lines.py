"""Lines in the ΔP loop (issue 35, item 5; :mod:`hydrodesign.control.line_loop`, the study
``dp_loop_lines``): the loop designed on the plants without line dynamics, closed on the
plants with them, against the loop designed with the lines in its plant set."""

from __future__ import annotations

from hydrodesign.control import line_loop


def test_volume_designed_loop_fails_on_the_lines_where_the_line_aware_one_keeps_its_margin():
    """At the default line length (line 1: 1.6 m, its quarter-wave resonance c/(4L) ≈ 200 Hz,
    the lines as modal:3): the robust ΔP loop designed on the volume plants is unstable on the
    plants with lines, or its modulus margin is below 0.3; the loop designed on the plants with
    lines is stable on them with the modulus margin of its design, 1/max|S| = 0.5 (the NLP
    holds |S| ≤ 2 on its grid; 2 % for the dense grid between)."""
    _, lines = line_loop.line_setup()
    assert lines[0].length == 1.6 and line_loop.modes_for(lines[0], 1.6) == 3
    r = line_loop.length_point({"length": 1.6})
    assert 150.0 < r["f_line_hz"] < 250.0
    assert not r["volume_stable"] or r["volume_margin"] < 0.3, r
    assert r["lines_stable"] and r["lines_margin"] >= 0.49, r


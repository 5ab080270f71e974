"""The report's control-design chapter on the embedded default model.

Facts from outside the chapter: the PDF text (pypdf, an independent reader) shows the chapter
title, the critical proportional ΔP gain of the mid-stroke plant as computed here directly with
:func:`hydrodesign.control.dp_loop.critical_gain`, and the modulus margin of a strategy from
:func:`hydrodesign.control.compare.compare`; and the seed finding (PHYSICS.md §6) that the robust
dynamic ΔP controller beats the best proportional gain, read back from the PDF's numbers.
"""

from __future__ import annotations

import re

import pytest

from hydrodesign.control.compare import compare
from hydrodesign.control.dp_loop import critical_gain
from hydrodesign.control.plant import plant_cases, stroke_positions
from hydrodesign.modelfile import load_model
from hydrodesign.report.chapters.control import N_POSITIONS, TITLE
from hydrodesign.report.markup import number


def _plain(markup: str) -> str:
    """number() markup as it reads in the PDF (no Typst super/sub, minus sign as '−')."""
    return re.sub(r"#super\[(.*?)\]", r"\1", markup).replace("\u2009", " ")


@pytest.mark.xdist_group("default_report")  # conftest.py: the one default-report build
def test_control_chapter_renders():
    """Read from the session's one build of the default report (tests/test_report.py, which
    also bounds its CPU time)."""
    from test_report import DEFAULT_ARGV, cli_report

    system, info = load_model(None)
    text = cli_report(DEFAULT_ARGV).text
    assert TITLE in text
    for sub in ("The ΔP loop", "Tracking"):
        assert sub in text

    dae = info.dae
    x_mid = stroke_positions(dae, N_POSITIONS)[N_POSITIONS // 2]
    kc = critical_gain(plant_cases(dae, [x_mid], valve_scales=(0.8,))[0])
    assert _plain(number(kc * 1e5, 4)) in text            # K_crit in 1/bar, table row

    data = compare(system, n_positions=N_POSITIONS, simulate=False)
    mm = data["strategies"][0]["positions"][N_POSITIONS // 2]["loop_u"]["modulus_margin"]
    assert _plain(number(mm, 4)) in text

    m = re.search(r"reaches ([0-9.]+) Hz, ([0-9.]+) times", text)
    assert m, "robust ΔP loop result missing"
    assert float(m.group(2)) > 1.0                        # robust beats proportional (§6)
    assert "stable on every plant: yes" in text

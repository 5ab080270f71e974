"""The default report reads as a design document (issue 35, item 11), read from the session's
one build of the default report (tests/test_report.py ``cli_report``).

Facts from outside the report code: Merritt's hydraulic natural frequency
ω_h² = (E A₁²/V₁ + E A₂²/V₂)/M from the model's parameters; the quarter-wave resonance c/(4L),
c = √(E/ρ), of the first line; the cushion bound a* (a constant deceleration is the lowest peak
that stops the mass in the cushion length, so no design is below it); the plain cascade's
low-frequency model x/x_ref = (s² + K_v s + K_p)/(s² + (K_v + β)s + K_p),
β = (A/(g_v K) + b)/M (PHYSICS.md §6), whose −3 dB frequency is solved here with brentq; and the
typesetting rules the report promises: symbols typeset (no literal underscore outside monospace
names), one unit per table column (units in the header, never in a value cell), the modal
lines' friction-memory poles summarised in a sentence instead of tabulated.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.optimize import brentq
from test_report import DEFAULT_ARGV, cli_report

from hydrodesign.modelfile import load_model
from hydrodesign.report.chapters.linear import POSITIONS
from hydrodesign.report.markup import esc

pytestmark = pytest.mark.xdist_group("default_report")  # conftest.py: the one build
#: a number as the report prints it, positional or ``1.23 · 10−4``
NUMBER = r"[−-]?[0-9]+(?:\.[0-9]+)?(?: · 10[−-]?[0-9]+)?"


def _float(text: str) -> float:
    mantissa, _, exponent = text.replace("−", "-").partition(" · 10")
    return float(mantissa) * 10.0 ** int(exponent or 0)


def _value(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, pattern
    return _float(m.group(1))


@pytest.fixture(scope="module")
def built():
    """The built report, its summary chapter's text (first numbered chapter) and the model."""
    report = cli_report(DEFAULT_ARGV)
    text = report.text
    start = text.rindex("1 Summary")
    end = text.index("2 System description", start)
    system, info = load_model(None)
    return report, text[start:end], info


def test_summary_is_first_with_the_hydraulic_frequency_of_merritt(built):
    """The first numbered chapter is the summary; its hydraulic natural frequency is Merritt's
    ω_h from the model's parameters (lowest of the analysed positions) within 1 %, and its
    pointer names the section where it is derived."""
    report, summary, info = built
    dae = info.dae
    E, M, A1, A2, V10, V20, s = (dae.parameter_value(f"actuator.{n}") for n in
                                 ("E", "M", "area_1", "area_2", "V_10", "V_20", "stroke"))
    f_h = min(math.sqrt((E * A1 ** 2 / (V10 + A1 * f * s) + E * A2 ** 2 /
                         (V20 + A2 * (1 - f) * s)) / M) / (2 * math.pi) for f in POSITIONS)
    m = re.search(rf"lowest along the stroke ({NUMBER}) Hz .*? Section ([0-9.]+)", summary)
    assert m, summary
    assert _float(m.group(1)) == pytest.approx(f_h, rel=0.01)
    assert f"{m.group(2)} Hydraulic natural frequency" in report.text


def test_summary_numbers_are_the_chapters_numbers(built):
    """Each key number of the summary is the one its chapter states: the valve bandwidth, the
    robust ΔP loop's bandwidth, the first line resonance (= c/(4L) of line 1 within 1 %), the
    cushions' worst peaks against a* (never below the bound); every row points somewhere."""
    report, summary, info = built
    text = report.text
    chapters = text[text.index("2 System description", text.rindex("1 Summary")):]
    f90 = _value(rf"valve bandwidth \(−90° of the spool position per command\) ({NUMBER}) Hz",
                 summary)
    assert f90 == pytest.approx(_value(rf"by 90° \(linearised at mid-stroke, "
                                       rf"control.plant.valve_f90_hz\), is ({NUMBER}) Hz",
                                       chapters), rel=1e-3)
    bw = _value(rf"worst plant\) ({NUMBER}) Hz", summary)
    assert bw == pytest.approx(_value(rf"reaches ({NUMBER}) Hz, [0-9.]+ times", chapters),
                               rel=5e-3)
    line = info.lines[0]
    f_line = math.sqrt(line.E / line.rho) / (4 * line.length)
    assert _value(rf"c/\(4L\) of line 1 ({NUMBER}) Hz", summary) == pytest.approx(f_line,
                                                                                 rel=0.01)
    assert re.search(r"(above|below) the valve[’']s −90° frequency", summary)
    for kind in ("PIH", "CDH"):
        m = re.search(rf"\({kind}\) cushion: worst-case peak deceleration ({NUMBER}) m/s² "
                      rf"({NUMBER}) × the bound a\* = ({NUMBER}) m/s2", summary)
        assert m, (kind, summary)
        peak, ratio, a_star = (_float(g) for g in m.groups())
        assert ratio >= 1.0 and ratio == pytest.approx(peak / a_star, rel=0.01)
        assert f"a* = {m.group(3)} m/s2" in chapters
    rows = len(re.findall(r"(?:Section [0-9.]+|Table [0-9]+)(?= |$)", summary))
    assert rows >= 7  # ω_h, cascade, valve, ΔP loop, line resonance, two cushions


def test_cascade_bandwidth_follows_from_its_low_frequency_model(built):
    """The plain cascade's −3 dB bandwidth (the table's 0.37 Hz) is explained with the numbers
    it follows from: β computed here from the model's M, A, b and the stated g_v and K gives,
    through x/x_ref's low-frequency model, the analysed bandwidth within 5 %."""
    report, _, info = built
    text = report.text
    dae = info.dae
    M, A, b = (dae.parameter_value(f"actuator.{n}") for n in ("M", "area_1", "b"))
    g_v = _value(rf"flow gain gv = ({NUMBER}) m/s per unit command", text)
    K = _value(rf"proportional ΔP gain K = ({NUMBER}) bar−1\)", text) / 1e5
    corner = _value(rf"ω0 = 2π·({NUMBER}) Hz", text)
    beta = (A / (g_v * K) + b) / M
    assert _value(rf"= ({NUMBER}) s−1 between the outer loop", text) == \
        pytest.approx(beta, rel=0.01)
    w0 = 2 * np.pi * corner
    Kp, Kv = w0 ** 2, 1.4 * w0

    def gain_db(w: float) -> float:
        s = 1j * w
        return 20 * np.log10(abs((s ** 2 + Kv * s + Kp) / (s ** 2 + (Kv + beta) * s + Kp)))

    f_3db = brentq(lambda w: gain_db(w) + 3.0103, 1e-3, w0) / (2 * np.pi)
    stated = _value(rf"The plain cascade[’']s position bandwidth of ({NUMBER}) Hz", text)
    assert stated == pytest.approx(f_3db, rel=0.05)
    assert _value(rf"whose −3 dB edge is at ({NUMBER}) Hz", text) == pytest.approx(f_3db,
                                                                                rel=0.01)
    # the table's row of the plain cascade at mid-stroke carries the same bandwidth
    source = (report.workdir / "report.typ").read_text(encoding="utf-8")
    group = source[source.index('#raw("cascade"): cascade ΔP control_'):]
    mid = re.findall(r"\[([^]]*)\]", re.findall(r"\n    \[575\], .*", group)[0])
    assert _float(mid[7]) == pytest.approx(stated, rel=2e-3), mid  # the "x: −3 dB" column


#: columns of units or of sentences (not values): their cells may hold units and numbers
TEXT_COLUMNS = {"unit", "finding", "meaning", "source", "seed", "note", "summary", "effects"}


def _tables(source: str) -> list[tuple[list[str], list[list[str]]]]:
    """(header cells, body rows) of every table in the Typst source."""
    out = []
    for m in re.finditer(r"table\.header\((.*?)\),\n(.*?)\n    table\.hline", source, re.S):
        header = re.findall(r"\[\*(.*?)\](?:, |$)", m.group(1) + ", ")
        rows = [re.findall(r"\[(.*?)\](?=, |,$)", line.strip())
                for line in m.group(2).split("\n")
                if line.startswith("    [") and "table.cell" not in line]
        out.append((header, rows))
    return out


def test_symbols_units_and_mode_tables(built):
    """Outside monospace names no literal underscore is printed (symbols are typeset with
    subscripts), except in the model's own name; every column header carries at most one unit
    and no value cell carries a unit; the modal lines' friction-memory poles are one sentence
    (count and frequency range), not table rows."""
    report, _, info = built
    source = (report.workdir / "report.typ").read_text(encoding="utf-8")
    prose = re.sub(r'#raw\("(?:[^"\\]|\\.)*"\)', "", source)
    prose = re.sub(r'image\("[^"]*"', "", prose).replace(esc(info.name), "")
    raw = re.findall(r".{30}\\_.{20}", prose)
    assert not raw, raw[:5]
    tables = _tables(source)
    assert len(tables) >= 20
    numeric = re.compile(r"[−-]?[0-9]")
    pure = re.compile(r"^[−+-]?[0-9.]+(?: · 10#super\[[−0-9]+\])?"
                      r"(?: ± j[0-9.]+(?: · 10#super\[[−0-9]+\])?)?"
                      r"(?:(?:; | … )[−+-]?[0-9.]+(?: · 10#super\[[−0-9]+\])?)?$")
    for header, rows in tables:
        for h in header:
            assert h.count("\\[") <= 1, header
        values = [i for i, h in enumerate(header)
                  if h.split("*")[0].lower() not in TEXT_COLUMNS]
        for row in rows:
            for c in (row[i].replace("\u2009", " ") for i in values):
                if numeric.match(c):
                    assert pure.match(c), (header, c)
    modal = source[source.index("<tab:lines-modal>") - 12000:source.index("<tab:lines-modal>")]
    modal = modal[modal.rindex("table.header"):]
    rows = [line for line in modal.split("\n") if line.startswith("    [")]
    assert rows and not [r for r in rows if all(".psi_" in s for s in re.findall(
        r'#raw\("([^"]+)"\)', r))]
    m = re.search(rf"Not listed: the ([0-9]+) poles in which only the friction-memory states "
                  rf"psi_k_j take part .*?, at ({NUMBER}) … ({NUMBER}) Hz", report.text)
    assert m and int(m.group(1)) > len(rows) and _float(m.group(2)) < _float(m.group(3))

"""The sim-to-real diagnosis chapter, from a :class:`hydrodesign.diagnosis.core.Diagnosis`.

Contract (the report's :func:`~hydrodesign.report.chapters.diagnosis.sim_to_real_diagnosis`
and ``hydrodesign diagnose --report`` both call it): :func:`diagnosis_chapter` takes a finished
``Diagnosis`` and the report context and returns the chapter's :class:`ChapterContent`; it does
no fitting itself. Sections, in order: the data split and the nominal gap; the ranked regions of
the held-out gap; the candidate effects (gap after refit, shrink, significant); the selected
effects with their fitted parameters; the remaining gap, whether it is explained, and where the
remainder lies.

The gap is the diagnosis's own measure (:mod:`hydrodesign.diagnosis.core`, step 3): the RMS
held-out SIDF residual in units of the measurement noise (≈ 1 for a perfect model); the shrink
of a candidate is 1 − gap_after / nominal_gap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .document import ChapterContent, ReportContext
from .markup import Column, Markup, bullet_list, code, heading, number, paragraph, table

TITLE = "Sim-to-real diagnosis"


def _g(value: float, digits: int = 3) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _position(pos: float | None) -> str:
    return "valve alone" if pos is None else f"{1e3 * pos:.0f}"


def regions_table(regions: Sequence[Any], caption: str, name: str) -> Markup:
    """Ranked regions: signal, band [Hz], amplitude, position [mm], errors, share of Σ r²."""
    rows = [[str(i + 1), code(g.signal), f"{g.f_lo_hz:g}–{g.f_hi_hz:g}", f"{g.amplitude:.3g}",
             _position(g.position_m), f"{g.gain_error_db:+.2f}", f"{g.phase_error_deg:+.1f}",
             f"{100 * g.share:.1f}", str(g.points)] for i, g in enumerate(regions)]
    cols = [Column("Rank", align="right"), Column("Signal"), Column("Band", "Hz"),
            Column("Amplitude", align="right"), Column("Position", "mm", align="right"),
            Column("Gain error", "dB", align="right"),
            Column("Phase error", "deg", align="right"),
            Column("Share", "%", align="right"), Column("Points", align="right")]
    return table(cols, rows, caption, name)


def candidates_table(diagnosis: Any) -> Markup:
    """Every candidate effect tried: held-out gap after its refit, shrink, significance."""
    rows = []
    for c in diagnosis.candidates:
        verdict = ("selected" if c.name in diagnosis.selected
                   else "yes" if c.significant else "no")
        rows.append([code(c.name), str(c.round), _g(c.gap_after), f"{c.shrink:+.2f}",
                     verdict, "yes" if c.converged else "NO"])
    cols = [Column("Candidate"), Column("Round", align="right"),
            Column("Gap after", align="right"), Column("Shrink", align="right"),
            Column("Significant"), Column("Converged")]
    return table(cols, rows, f"Candidate effects, each refitted on the training runs and scored "
                             f"on the held-out runs (nominal gap {_g(diagnosis.nominal_gap)})",
                 "tab:diag-candidates")


def selected_table(diagnosis: Any) -> Markup:
    """The selected effects and their fitted parameters (SI units of the model)."""
    by_name = {c.name: c for c in diagnosis.candidates}
    rows = []
    for name in diagnosis.selected:
        params = getattr(by_name.get(name), "params", {}) or {}
        for k, v in (params.items() or [("–", float("nan"))]):
            rows.append([code(name), code(k), number(v, 4) if math.isfinite(v) else "–"])
    return table([Column("Effect"), Column("Parameter"), Column("Fitted", align="right")],
                 rows, "Selected effects and their fitted parameters (SI units)",
                 "tab:diag-selected")


def diagnosis_chapter(diagnosis: Any, ctx: ReportContext | None = None) -> ChapterContent:
    """The chapter of a finished ``Diagnosis`` (module docstring); ``ctx`` is unused here
    (kept for chapters that write figures)."""
    d = diagnosis
    body: list[str] = []
    body.append(paragraph(Markup(
        f"Campaign {code(d.campaign)}: the nominal model was calibrated on the training runs "
        f"{', '.join(str(code(r)) for r in d.train_runs)} and scored on the held-out runs "
        f"{', '.join(str(code(r)) for r in d.held_runs)}. The gap is the RMS held-out SIDF "
        f"residual in units of the measurement noise (≈ 1 for a perfect model). Nominal gap "
        f"after calibration: {_g(d.nominal_gap)} (training gap "
        f"{_g(getattr(d, 'nominal_train_gap', float('nan')))}).")))
    body.append(heading("Where the gap lies"))
    body.append(paragraph(
        "Held-out residuals grouped by signal, octave band, excitation amplitude and piston "
        "position, ranked by their share of the squared gap."))
    body.append(regions_table(d.regions, "Regions of the nominal held-out gap, largest first",
                              "tab:diag-regions"))
    body.append(heading("Candidate effects"))
    body.append(paragraph(
        "Each candidate of the library is added to the calibrated model, its parameters and the "
        "nominal ones refitted on the training runs, and scored on the held-out runs; "
        "shrink = 1 − gap after / nominal gap. Effects are selected greedily while the best "
        "one is significant."))
    body.append(candidates_table(d))
    body.append(heading("Selected effects"))
    if d.selected:
        body.append(paragraph(Markup(
            f"Selected: {', '.join(str(code(s)) for s in d.selected)}.")))
        body.append(selected_table(d))
    else:
        body.append(paragraph(
            "No candidate was significant: no unmodelled effect is selected; the calibrated "
            "nominal model stands."))
    body.append(heading("Remaining gap"))
    verdict = ("explained: the held-out runs are fitted about as well as the training runs"
               if d.explained else
               "NOT explained: the held-out gap stays well above the training gap, an effect "
               "outside the library remains")
    body.append(paragraph(
        f"Remaining held-out gap {_g(d.remaining_gap)} (training gap of the final model "
        f"{_g(getattr(d, 'final_train_gap', float('nan')))}); {verdict}."))
    remaining = list(getattr(d, "remaining_regions", []) or [])
    if remaining:
        top = remaining[0]
        body.append(bullet_list([
            f"largest remaining region: {top.signal}, {top.f_lo_hz:g}–{top.f_hi_hz:g} Hz, "
            f"amplitude {top.amplitude:.3g}, {_position(top.position_m)}"
            f"{'' if top.position_m is None else ' mm'}: {top.gain_error_db:+.2f} dB, "
            f"{top.phase_error_deg:+.1f} deg, {100 * top.share:.1f} % of the squared gap"]))
        body.append(regions_table(remaining[:6], "Regions of the remaining held-out gap",
                                  "tab:diag-remaining"))
    return ChapterContent(TITLE, "".join(body))

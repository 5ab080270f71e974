"""Diagnosis chapter: the sim-to-real gap of a campaign — where it lies, which unmodelled
effect causes it with its identified parameters, how far the gap shrinks once the effect is
added, region by region (issue 5; :mod:`hydrodesign.diagnosis`).

:func:`diagnosis_content` builds the chapter from a
:class:`~hydrodesign.diagnosis.Diagnosis`; the report's campaign chapter
(:func:`hydrodesign.report.chapters.diagnosis.sim_to_real_diagnosis`) computes or takes the
Diagnosis and calls it; :func:`chapter_of` binds a Diagnosis into a chapter function
``(ctx) -> ChapterContent`` (used by ``hydrodesign diagnose --report``).
"""

from __future__ import annotations

from collections.abc import Callable

from .content import ChapterContent, Figure, ReportContext
from .markup import (
    Column,
    Markup,
    bullet_list,
    code,
    esc,
    figure,
    heading,
    paragraph,
    section_label,
    table,
)

TITLE = "Sim-to-real gap diagnosis"


def _g(x: float) -> str:
    """3 significant digits; an undefined value (NaN) as a dash."""
    return f"{x:.3g}" if x == x else "–"


def _region_rows(regs) -> list[list[object]]:
    rows = []
    for g in regs:
        pos = "–" if g.position_m is None else f"{g.position_m:.3g}"
        band = f"{g.f_lo_hz:g}–{g.f_hi_hz:g}"
        rows.append([code(g.signal), esc(g.kind), band, f"{g.amplitude:.3g}", pos,
                     f"{g.gain_error_db:+.2f}", f"{g.phase_error_deg:+.1f}",
                     f"{100 * g.share:.1f}"])
    return rows


_REGION_COLUMNS = [Column("Signal"), Column("Data"), Column("Band", "Hz"),
                   Column("Amplitude", align="right"), Column("Position", "m", align="right"),
                   Column("Gain error", "dB", align="right"),
                   Column("Phase error", "deg", align="right"),
                   Column("Share of gap²", "%", align="right")]


def diagnosis_content(ctx: ReportContext, d) -> ChapterContent:
    """The chapter for the Diagnosis ``d`` (figures written into ``ctx``'s work directory)."""
    from hydrodesign.diagnosis import LIBRARY
    from hydrodesign.diagnosis.figures import heatmap_figure

    body: list[str] = []
    figures: list[Figure] = []
    sel = d.selected
    verdict = (f"the effect{'s' if len(sel) > 1 else ''} "
               f"{' and '.join(str(code(s)) for s in sel)} "
               f"{'explain' if len(sel) > 1 else 'explains'} the gap"
               if sel else "no candidate effect is significant")
    body.append(paragraph(Markup(
        f"Campaign {code(d.campaign)}. The nominal model was calibrated in two stages (valve "
        f"parameters on the valve-alone training runs, then the actuator parameters on the "
        f"actuator training runs) and scored on held-out data: the SIDF of the held-out "
        f"stepped-sine runs and the large-amplitude run simulated with its measured "
        f"excitation and controller. The gap is one dimensionless number in units of the "
        f"measurement noise (≈ 1 for a perfect model): √(½ g#sub[f]² + ½ g#sub[t]²), g#sub[f] "
        f"the RMS noise-normalised log-complex SIDF error, g#sub[t] the RMS of NRMSE over "
        f"its noise floor. Verdict: {verdict}; the gap goes from {d.nominal_gap:.3g} "
        f"(SIDF {_g(d.nominal_gap_sidf)}, time {_g(d.nominal_gap_time)}) to "
        f"{d.remaining_gap:.3g} (SIDF {_g(d.remaining_gap_sidf)}, time "
        f"{_g(d.remaining_gap_time)}), and the remaining gap is "
        f"{'explained' if d.explained else '*not explained*'}.")))
    ctx.key_finding(
        "sim-to-real gap after the diagnosis (noise units, ≈ 1 for a perfect model)",
        Markup(f"{d.remaining_gap:.3g}"), "", section_label(TITLE), Markup(
            f"verdict: {verdict}; from {d.nominal_gap:.3g} for the calibrated nominal model; "
            f"the remaining gap is {'explained' if d.explained else 'not explained'}"))
    body.append(heading("Where the gap lies", 2))
    body.append(table(_REGION_COLUMNS, _region_rows(d.regions),
                      "Held-out regions of the calibrated nominal model, ranked by their share "
                      "of the squared gap", "tab:diag-regions"))
    import matplotlib.pyplot as plt

    path = ctx.figure_path("diag_heatmap", ".png")
    fig = heatmap_figure(d, str(path))
    if fig is not None:
        plt.close(fig)
        figures.append(Figure(path, Markup(
            "Held-out SIDF residual in noise units per signal, over frequency (octave bands) "
            "× run (amplitude level, piston position): calibrated nominal model"
            + (" (top) and with the selected effects (bottom)" if sel else "")),
            "fig:diag-heat", short="Diagnosis heat maps"))
    body.append(heading("Which effect", 2))
    rows = []
    for c in d.candidates:
        params = ", ".join(f"{k} = {v:.4g}" for k, v in c.params.items())
        rows.append([code(c.name), esc(LIBRARY[c.name].meaning) if c.name in LIBRARY else "",
                     esc(params), f"{c.gap_after:.3g}", f"{c.shrink:+.2f}",
                     _g(c.threshold), "yes" if c.significant else "no"])
    body.append(table([Column("Candidate"), Column("Meaning", width="1fr"),
                       Column("Identified parameters (SI)"),
                       Column("Gap after", align="right"), Column("Shrink", align="right"),
                       Column("Spread", align="right"), Column("Selected")], rows,
                      "Candidate effects refitted on the training data and scored on the "
                      "held-out data (shrink = 1 − gap after / nominal gap; significant when "
                      "the penalised reduction exceeds the spread of the after-model's gap "
                      "across held-out units)", "tab:diag-cands"))
    body.append(heading("How far the gap shrinks, region by region", 2))
    if sel:
        body.append(table(_REGION_COLUMNS, _region_rows(d.remaining_regions),
                          f"Held-out regions with {', '.join(sel)} added (shares of the "
                          f"remaining squared gap)", "tab:diag-remaining"))
    if not d.explained:
        g = d.remaining_regions[0] if d.remaining_regions else None
        where = (f" It lies mostly in {code(g.signal)}, {g.f_lo_hz:g}–{g.f_hi_hz:g} Hz, "
                 f"amplitude {g.amplitude:.3g}: {g.gain_error_db:+.2f} dB, "
                 f"{g.phase_error_deg:+.1f} deg." if g else "")
        body.append(paragraph(Markup(
            "The remaining gap is *unexplained*: no candidate of the library closes it." +
            where)))
    if d.steps_nominal:
        fin = {(r.window, r.signal): r for r in d.steps_final}
        rows = [[code(r.window), code(r.signal), f"{100 * r.nrmse:.1f}",
                 f"{100 * fin[(r.window, r.signal)].nrmse:.1f}"
                 if (r.window, r.signal) in fin else "–"] for r in d.steps_nominal]
        body.append(table([Column("Step run"), Column("Signal"),
                           Column("NRMSE calibrated", "%", align="right"),
                           Column("NRMSE final", "%", align="right")], rows,
                          "Step runs simulated with their controller (reported, not scored: "
                          "the loop's lightly damped oscillation is not reproducible sample "
                          "by sample)", "tab:diag-steps"))
    facts = [f"training runs: {', '.join(d.train_runs)}",
             f"held-out runs: {', '.join(d.held_runs)}",
             f"time-domain windows: {', '.join(d.windows) or 'none'}",
             "calibration: " + ", ".join(f"{k} = {v:.4g}" for k, v in d.calibration.items())]
    body.append(bullet_list([esc(f) for f in facts]))
    for fig in figures:
        body.append(figure(ctx.relative(fig.path), fig.caption, fig.name, short=fig.short))
    return ChapterContent(TITLE, "".join(body), figures)


def chapter_of(d) -> Callable[[ReportContext], ChapterContent]:
    """A chapter function showing the Diagnosis ``d``."""
    def diagnosis(ctx: ReportContext) -> ChapterContent:
        return diagnosis_content(ctx, d)
    return diagnosis

"""The ΔP loop with line dynamics and against the H∞ bound (issue 35, items 5 and 7).

At the model's own line lengths (:mod:`hydrodesign.control.line_loop`) the chapter designs the
robust ΔP loop twice, on the plants with the lines as dead volume and on the plants with the
modal lines, closes both on the plants with the lines and states stability and the modulus
margin (the volume design is the control chapter's, ``ctx.cache["control"]``, where it ran);
and compares the volume design with the full-order H∞ optimum of the same
mixed-sensitivity problem (:func:`hydrodesign.control.hinf.hinf_comparison`, as
``hydrodesign control dp-loop`` prints it). Models without the default's two lines get a
one-line note.
"""

from __future__ import annotations

from ..content import ChapterContent, ReportContext
from ..markup import Column, Markup, code, esc, number, paragraph, ref, table

TITLE = "ΔP loop: lines and the H∞ bound"


def _line_finding(ctx: ReportContext, r: dict) -> None:
    """The summary's line-resonance finding: the first line resonance against the valve's
    −90° frequency (the control chapter's, if it ran) and both designs on the line plants."""
    f90 = ctx.cache.get("control", {}).get("valve_f90_hz")
    side = ""
    if f90 is not None:
        side = (f"{'above' if r['f_line_hz'] > f90 else 'below'} the valve's −90° frequency "
                f"{number(f90)} Hz; ")
    ctx.key_finding(
        "first line resonance c/(4L) of line 1", number(r["f_line_hz"], 3), "Hz",
        "tab:line-loop", Markup(
            f"{side}the ΔP loop designed on the plants without line waves is "
            f"{'stable' if r['volume_stable'] else 'unstable'} on the plants with them "
            f"(modulus margin {number(r['volume_margin'], 2)}); designed with the lines it "
            f"keeps {number(r['lines_margin'], 2)} at {number(r['lines_bw_hz'], 3)} Hz"))


def line_loop_chapter(ctx: ReportContext) -> ChapterContent:
    """Volume-designed against line-aware ΔP loop on the plants with lines; the H∞ bound."""
    from ...control.line_loop import (
        POSITIONS,
        VALVE_SCALES,
        designs_at,
        line_setup,
        modes_for,
        plants,
        row_of,
    )

    try:
        default, lines = line_setup()
        if str(getattr(ctx.info, "path", "")) != str(default.path):
            raise ValueError("the chapter analyses the embedded default model's lines")
        length = lines[0].length
        ctx.note("ΔP loop with lines")
        cached = ctx.cache.get("control", {}).get("dp_design")
        if cached is None:
            v_design, l_design, volume, with_lines = designs_at(length)
        else:   # the control chapter's design: the same problem on the volume plants
            from ...control.dp_loop import robust_dp_loop

            v_design, volume = cached, plants(length, "volume")
            with_lines = plants(length, f"modal:{modes_for(lines[0], length)}")
            l_design = robust_dp_loop(with_lines)
        r = row_of(length, v_design, l_design, with_lines)
        modal = code(f"modal:{r['modes']}")
    except Exception as err:  # noqa: BLE001 - reported in the chapter
        return ChapterContent(TITLE, paragraph(Markup(
            f"The line-loop comparison could not be computed for this model: {esc(err)}.")))
    body = [paragraph(Markup(
        f"The ΔP loop of the control chapter is designed on plants whose lines are dead "
        f"volume. Here the same robust fixed-structure design (|S| ≤ 2, |T| ≤ 2; "
        f"{POSITIONS} piston positions × valve bandwidth "
        f"{' and '.join(f'×{s:g}' for s in VALVE_SCALES)}) is made twice — on the plants with "
        f"the lines as volume, and on the plants with the lines as {modal}"
        f" (the line modes below 1 kHz) — and both controllers are closed on the plants with "
        f"the lines. Line 1 is {number(length)} m long; its quarter-wave resonance "
        f"c/(4L) is {number(r['f_line_hz'], 3)} Hz ({ref('tab:line-loop')}).")),
        table([Column("Design", align="left"), Column("Bandwidth", "Hz", align="right"),
               Column("Stable on the lines", align="left"),
               Column("Modulus margin", "1", align="right")],
              [["on the volume plants", number(r["volume_bw_hz"], 3),
                "yes" if r["volume_stable"] else "no", number(r["volume_margin"], 2)],
               ["with the lines", number(r["lines_bw_hz"], 3),
                "yes" if r["lines_stable"] else "no", number(r["lines_margin"], 2)]],
              caption=Markup(f"The two ΔP-loop designs closed on the plants with "
                             f"{modal} lines (worst plant; modulus "
                             f"margin min |1 + L|)"), name="tab:line-loop"),
        paragraph(Markup(
            f"The volume design {'stays stable' if r['volume_stable'] else 'is unstable'} on "
            f"the plants with lines (modulus margin {number(r['volume_margin'], 2)}); the "
            f"line-aware design keeps "
            f"{number(r['lines_margin'], 2)} at {number(r['lines_bw_hz'], 3)} Hz. The sweep "
            f"over the line length, with the longest length each design stays stable at, is "
            f"the study {code('hydrodesign study dp_loop_lines')}, and "
            f"{code('hydrodesign control dp-loop --lines modal:3')} designs against the plants "
            f"with lines."))]
    _line_finding(ctx, r)
    from ...control.hinf import hinf_comparison
    from ...control.plant import NAMES

    mid = 0.5 * ctx.dae.parameter_value(f"{NAMES.actuator}.stroke")
    nominal = min(volume, key=lambda c: (abs(c.valve_scale - 1.0), abs(c.x - mid)))
    try:
        h = hinf_comparison(nominal, v_design)
    except Exception as err:  # noqa: BLE001 - reported in the chapter
        body.append(paragraph(Markup(f"The H∞ comparison could not be computed: {esc(err)}.")))
        return ChapterContent(TITLE, "".join(body))
    body.append(paragraph(Markup(
        f"*The H∞ bound.* On the plant {esc(nominal.label)} the full-order H∞ optimum of the "
        f"same mixed-sensitivity problem (weights on S, KS and T at the volume design's "
        f"bandwidth) has γ#sub[opt] = {number(h.gamma_hinf, 3)} (order {h.order}, crossover "
        f"{number(h.crossover_hz, 3)} Hz); the fixed-structure controller has "
        f"γ = {number(h.gamma_fixed, 3)} on the same weights. No controller is below "
        f"γ#sub[opt], and the gap is what the low-order structure gives up against the best "
        f"any controller does ({code('hydrodesign control dp-loop')} prints the same).")))
    return ChapterContent(TITLE, "".join(body))


__all__ = ["line_loop_chapter"]

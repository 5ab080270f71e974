"""Valve non-linearities: the seed's Section 2.2.5 findings, from the design studies.

The four studies of the package :mod:`hydrodesign.studies`, ``torque_motor`` (seed Fig. 2.8),
``flapper_nozzle`` (Figs. 2.9, 2.10), ``spool_flow`` (Figs. 2.13–2.16) and ``step_responses``
(Figs. 2.17, 2.18), are run in quick mode (each ``run(out_dir, quick=True)``) into the report's
work directory. They analyse the seed's pilot
valve (:class:`~hydrodesign.components.valve.two_stage.TwoStageValve` defaults, ≈ 5 L/min at
70 bar), not the valve of the reported model; the chapter says so. Per study it shows the
conclusions (sentences the study computes from its numbers) and its key figure; one table
collects the key numbers next to the seed's statements (seed pp. 40–48): the spread of the
normalised step responses per strip of Fig. 2.18, the flow-gain ratio of a 1 % underlap
(Fig. 2.14) and the torque-motor residue after the linear motor (2.26) (Fig. 2.8).

The chapter shows one figure per study and a short table across the studies, not every
number and figure of a study as its own report section does (:mod:`hydrodesign.study`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..content import ChapterContent, Figure, ReportContext
from ..markup import (
    Column,
    Markup,
    bullet_list,
    code,
    esc,
    figure,
    heading,
    number,
    paragraph,
    prose,
    ref,
    table,
)

TITLE = "Valve non-linearities"


@dataclass(frozen=True)
class _Study:
    """A study of seed Section 2.2.5: its script name, a heading, the stem ending of its key
    figure and that figure's caption."""

    name: str
    heading: str
    figure_suffix: str
    caption: str


STUDIES = (
    _Study("torque_motor", "Torque motor (seed Fig. 2.8)", "fig2_8",
           "Torque-motor torque T_t/T_max over the coil current i_ca/i_max and the flapper "
           "deflection x_f/x_f0 (left) and the residue after subtracting the linear motor "
           "(2.26) (right); pilot valve, after seed Fig. 2.8"),
    _Study("flapper_nozzle", "Flapper-nozzle stage (seed Figs. 2.9, 2.10)", "fig2_10",
           "Loaded flapper-nozzle stage: the flow to the spool A_s·dx_s/dt over the flapper "
           "deflection and the nozzle pressure difference (left) and the same minus its linear "
           "part at neutral (right), with outlet restriction; pilot valve, after seed Fig. 2.10"),
    _Study("spool_flow", "Spool flow (seed Figs. 2.13–2.16)", "fig2_14",
           "Spool flow minus the ideal linear part on 10 % scales, 1 % underlap (left) and 1 % "
           "overlap (right) on all lands, no radial clearance; pilot valve, after seed "
           "Fig. 2.14"),
    _Study("step_responses", "Step responses (seed Figs. 2.17, 2.18)", "fig2_18",
           "Normalised spool-flow responses Φ_m/(u·Φ_m,nom) to command steps of 0.1, 1, 10 and "
           "25 %, zero load pressure, the valve's effects switched on one by one (strips top to "
           "bottom); a linear valve gives coinciding curves; pilot valve, after seed Fig. 2.18"),
)

#: the seed's statement on each strip of Fig. 2.18 (seed p. 48), in the strips' order
_STRIP_SEED = ("reference: a linear valve gives coinciding curves",
               "no visible non-linearity",
               "slightly faster, no non-linearity",
               "serious deviations at 25 %",
               "non-linearity of the steady-state gain")
_STRIP_LABELS = ("all linear", "+ nozzle flows", "+ flapper flow forces", "+ torque motor",
                 "+ port geometry")


def _run(ctx: ReportContext, study: _Study) -> tuple[Any, dict] | str:
    """(module, result) of ``study`` run in quick mode into the work directory, or why not."""
    import importlib

    from ...studies import check_result

    out_dir = ctx.figure_path(f"valve-{study.name}", suffix="")
    ctx.note(f"study {study.name} (quick)")
    try:
        module = importlib.import_module(f"hydrodesign.studies.{study.name}")
        result = check_result(module.run(out_dir, True), module.__name__)
    except Exception as err:  # noqa: BLE001 - reported in the chapter, per study
        return f"{type(err).__name__}: {err}"
    return module, result


def _key_figure(ctx: ReportContext, study: _Study, result: Mapping[str, Any]) -> Figure | None:
    """The study's key figure (the one whose stem ends with ``figure_suffix``; else its first)
    as a report figure, or None if it wrote none."""
    figs = [Path(f) for f in result["figures"]]
    if not figs:
        return None
    path = next((f for f in figs if f.stem.endswith(study.figure_suffix)), figs[0])
    caption = study.caption if path.stem.endswith(study.figure_suffix) else path.stem
    return Figure(path, prose(caption), f"fig:valve-{study.name}",
                  short=f"{study.heading}, pilot valve")


def _percent(numbers: Mapping[str, Any], key: str) -> Markup:
    return number(100.0 * float(numbers[key]), 3) if key in numbers else Markup("—")


def _key_table(results: Mapping[str, tuple[Any, dict]]) -> Markup | None:
    """One row per key number, each in % and with the seed's statement: the step-response
    spread per strip, the flow-gain increase of a 1 % underlap (the gain ratio − 1) and the
    torque-motor residue; None if none of those studies ran."""
    rows: list[list[object]] = []
    if "step_responses" in results:
        module, res = results["step_responses"]
        labels = [s[0] for s in getattr(module, "STRIPS", ())] or list(_STRIP_LABELS)
        for s, (lab, seed) in enumerate(zip(labels, _STRIP_SEED, strict=False), start=1):
            rows.append([f"step-response spread, strip {s} ({lab})",
                         _percent(res["numbers"], f"strip{s}_spread"), seed])
    if "spool_flow" in results:
        n = results["spool_flow"][1]["numbers"]
        if "underlap_gain_ratio" in n:
            rows.append(["flow-gain increase at neutral, 1 % underlap against critical "
                         "centre", number(100.0 * (float(n["underlap_gain_ratio"]) - 1.0), 3),
                         "doubled, +100 % (Fig. 2.14)"])
    if "torque_motor" in results:
        n = results["torque_motor"][1]["numbers"]
        for key, what in (("residue_rms_over_torque_rms",
                           "torque-motor residue after (2.26), rms / rms torque"),
                          ("residue_max_step25_region",
                           "torque-motor residue in the range of a 25 % step, max / T_max"),
                          ("residue_max", "torque-motor residue over the used range, "
                                          "max / T_max")):
            if key in n:
                rows.append([prose(what), _percent(n, key),
                             "nearly linear in the used range (p. 40)"])
    if not rows:
        return None
    return table([Column("Quantity", width="1fr"), Column("Value", "%", align="right"),
                  Column("Seed", width="1fr")], rows,
                 caption="Key numbers of the valve non-linearity studies (pilot valve, quick "
                         "mode) against the seed's findings (Section 2.2.5)",
                 name="tab:valve-key-numbers", short="Valve non-linearities: key numbers")


def valve_nonlinearities(ctx: ReportContext) -> ChapterContent:
    """The seed's Section 2.2.5 valve non-linearity findings, reproduced by the four studies
    (quick mode, seed pilot valve): conclusions, key figures and a key-number table."""
    from ...studies import doc_paragraph

    results: dict[str, tuple[Any, dict]] = {}
    errors: dict[str, str] = {}
    for study in STUDIES:
        out = _run(ctx, study)
        if isinstance(out, str):
            errors[study.name] = out
        else:
            results[study.name] = out

    body: list[str] = [paragraph(Markup(
        "The servo-valve's non-linearities are judged as in the seed's Section 2.2.5 by four "
        f"design studies, {', '.join(code(f'studies/{s.name}.py') for s in STUDIES)}, run "
        "here in quick mode (coarser grids). They analyse the seed's pilot valve (the "
        f"{code('TwoStageValve')} defaults, about 5 L/min at 70 bar), not the valve of this "
        "model. The conclusions below are computed by the studies from their numbers; "
        f"{ref('tab:valve-key-numbers')} collects the key numbers next to the seed's "
        "findings." if results else
        "The servo-valve's non-linearities would be judged by four design studies of the "
        "seed's pilot valve, but none of them ran."))]
    table_markup = _key_table(results)
    if table_markup is not None:
        body.append(table_markup)

    figures: list[Figure] = []
    for study in STUDIES:
        body.append(heading(study.heading))
        if study.name in errors:
            body.append(paragraph(Markup(
                f"*The study {code(study.name)} failed:* {esc(errors[study.name])}")))
            continue
        module, result = results[study.name]
        title = doc_paragraph(module.__doc__)[0].rstrip(".")
        fig = _key_figure(ctx, study, result)
        lead = f"Study {code(study.name)}" + (f" ({prose(title)})" if title else "")
        if fig is not None:
            lead += f", key figure {ref(fig.name)}"
        body.append(paragraph(Markup(lead + ". Its conclusions:")))
        body.append(bullet_list(prose(str(c)) for c in result["conclusions"]))
        if fig is not None:
            figures.append(fig)
            body.append(figure(ctx.relative(fig.path), fig.caption, fig.name, short=fig.short))
    return ChapterContent(TITLE, "".join(body), figures)

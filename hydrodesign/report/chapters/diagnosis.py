"""Sim-to-real diagnosis chapter of ``hydrodesign report --campaign`` (after identification).

Needs a campaign: ``ctx.cache["campaign"]``. A diagnosis already computed (e.g. by
``hydrodesign diagnose``) may be passed as ``ctx.cache["diagnosis"]`` (a
:class:`~hydrodesign.diagnosis.Diagnosis`); otherwise it is computed here with
:func:`hydrodesign.diagnosis.diagnose` on the nominal model of the campaign (the same model text
as the identification chapter, ``ctx.cache["campaign_model_text"]`` if given), with the options
``ctx.cache["diagnosis_options"]`` (keyword arguments of ``diagnose``, e.g. ``candidates``,
``f_max``). The chapter body is :func:`hydrodesign.report.diagnosis_chapter.diagnosis_content`.
"""

from __future__ import annotations

from ..content import ChapterContent, ReportContext
from ..diagnosis_chapter import TITLE, diagnosis_content
from ..markup import Markup, paragraph


def sim_to_real_diagnosis(ctx: ReportContext) -> ChapterContent:
    """Where the gap between model and campaign lies, which unmodelled effect explains it."""
    campaign = ctx.cache.get("campaign")
    if campaign is None:
        return ChapterContent(TITLE, paragraph(Markup(
            "No measurement campaign was given, so nothing was diagnosed.")))
    result = ctx.cache.get("diagnosis")
    if result is None:
        from hydrodesign.diagnosis import diagnose

        options = dict(ctx.cache.get("diagnosis_options") or {})
        text = ctx.cache.get("campaign_model_text")
        where = "campaign model" if text else "<model>"
        ctx.notify("diagnosis: calibrating and refitting the candidate effects")
        result = diagnose(campaign, text, where, progress=ctx.notify, **options)
        ctx.cache["diagnosis"] = result
    return diagnosis_content(ctx, result)

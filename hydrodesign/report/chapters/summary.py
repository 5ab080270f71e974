"""Summary: the design's key numbers and findings, each with a pointer to where it is derived.

The chapter is placed first and written last (:func:`~hydrodesign.report.content.written_last`):
it shows the :class:`~hydrodesign.report.content.KeyFinding` records the other chapters hand
in with :meth:`~hydrodesign.report.content.ReportContext.key_finding` while they compute them
(hydraulic natural frequency, valve bandwidth, ΔP-loop and cascade bandwidths and margins,
the cushions against their bound a*, the line-resonance finding, the diagnosis verdict), so
every number here is the one the chapter derives, typeset once.
"""

from __future__ import annotations

from ..content import ChapterContent, ReportContext, written_last
from ..markup import Column, Markup, cell, paragraph, ref, table, unit

TITLE = "Summary"


@written_last
def summary(ctx: ReportContext) -> ChapterContent:
    """The key findings of the chapters as one table, in the order of the chapters."""
    findings = ctx.findings
    if not findings:
        return ChapterContent(TITLE, paragraph(Markup(
            "The chapters of this report derive no key design numbers for this model (it "
            "has none of the hydraulic natural frequency, valve, ΔP loop, lines or cushions "
            "the summary collects); the chapters below describe it.")))
    rows = [[cell(f.quantity), cell(f.value), unit(f.unit),
             cell(f.finding) if f.finding else Markup("–"), ref(f.where)] for f in findings]
    body = paragraph(Markup(
        f"{ref('tab:summary')} collects the key numbers of the design as the chapters below "
        f"compute them; the last column points to the section, table or equation where each "
        f"is derived."))
    body += table([Column("Quantity", width="1fr"), Column("Value", align="right"),
                   Column("Unit"), Column("Finding", width="1.5fr"), Column("Derived in")],
                  rows, caption="Key numbers and findings of the design", name="tab:summary",
                  short="Summary: key numbers and findings")
    return ChapterContent(TITLE, body)


__all__ = ["summary"]

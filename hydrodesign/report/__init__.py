"""The design report: a PDF typeset with Typst from any hydrodesign model.

``build_report(model, out_pdf)`` loads a model file (``None``: the embedded default) and writes
the report; :func:`render_report` does the same for a :class:`~hydrodesign.core.System` in hand.
A report is a list of chapters, each a function ``(ReportContext) -> ChapterContent``
(:data:`Chapter`); :data:`DEFAULT_CHAPTERS` is the standard list (title page, contents, summary,
system description, parameters, linear analysis, valve, lines, control, ΔP loop with lines,
cushioning). Add a chapter by writing such a function in :mod:`hydrodesign.report.chapters` and
appending it to :data:`DEFAULT_CHAPTERS`; a chapter hands its key numbers to the summary with
:meth:`ReportContext.key_finding`.
"""

from .chapters import DEFAULT_CHAPTERS
from .content import Chapter, ChapterContent, Figure, ReportContext, ReportError
from .document import build_report, render_report

__all__ = ["DEFAULT_CHAPTERS", "Chapter", "ChapterContent", "Figure", "ReportContext",
           "ReportError", "build_report", "render_report"]

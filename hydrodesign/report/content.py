"""What a chapter receives and returns: :class:`ReportContext` (the model, the work
directory, shared results, the key findings) and :class:`ChapterContent` (its title, Typst body
and figures); :class:`KeyFinding` for a number a chapter hands to the summary;
:class:`ReportError` for a chapter or a document that cannot be written; :func:`written_last`
for a chapter that is placed early but written from the others' results (the summary)."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..core import Dae, System
from .markup import Markup, label


class ReportError(RuntimeError):
    """A chapter could not be written or the document could not be typeset."""


class ModelInfoLike(Protocol):
    """What the report needs to know about where a model came from (``modelfile.ModelInfo``)."""

    name: str
    path: Any
    sha256: str
    description: str


@dataclass(frozen=True)
class Figure:
    """A figure file a chapter wrote (under the work directory), its caption, its label
    ``name`` and a ``short`` caption for the list of figures."""

    path: Path
    caption: str
    name: str = ""
    short: str | None = None


@dataclass
class ChapterContent:
    """What a chapter returns: its ``title`` (a numbered section unless ``numbered`` is False),
    its Typst body ``markup`` and the ``figures`` it wrote."""

    title: str
    markup: str
    figures: list[Figure] = field(default_factory=list)
    numbered: bool = True


@dataclass(frozen=True)
class KeyFinding:
    """A key number of the design as the chapter deriving it computed it: what it is
    (``quantity``), its ``value`` (typeset number, in ``unit``, pint syntax, "" for none),
    a short ``finding`` (what it means for the design) and ``where``, the label of the
    section or table it comes from (for the summary's pointer)."""

    quantity: Markup | str
    value: Markup | str
    unit: str
    where: str
    finding: Markup | str = ""


ProgressCallback = Callable[[str, int, int], None]
"""``progress(message, done, total)``: called before each step and once at the end."""


@dataclass
class ReportContext:
    """Everything a chapter may use: the model, where to write figures, shared results.

    ``cache`` lets chapters share expensive results (e.g. operating points) by key;
    :meth:`note` reports a sub-step to the progress display; :meth:`key_finding` hands a key
    number to the summary (``findings``, in the order of the chapters).
    """

    system: System
    dae: Dae
    info: ModelInfoLike
    workdir: Path
    date: _dt.datetime
    versions: dict[str, str]
    cache: dict[str, Any] = field(default_factory=dict)
    notify: Callable[[str], None] = lambda message: None
    findings: list[KeyFinding] = field(default_factory=list)

    def figure_path(self, name: str, suffix: str = ".svg") -> Path:
        """A fresh file path for a figure ``name`` inside the work directory."""
        folder = self.workdir / "figures"
        folder.mkdir(parents=True, exist_ok=True)
        return folder / f"{label(name)}{suffix}"

    def relative(self, path: Path) -> str:
        """``path`` relative to the Typst root (for ``image(...)``)."""
        return Path(path).resolve().relative_to(self.workdir.resolve()).as_posix()

    def note(self, message: str) -> None:
        """Report a sub-step (shown by the progress display)."""
        self.notify(message)

    def key_finding(self, quantity: Markup | str, value: Markup | str, unit: str, where: str,
                    finding: Markup | str = "") -> None:
        """Record a key number for the summary (:class:`KeyFinding`)."""
        self.findings.append(KeyFinding(quantity, value, unit, where, finding))


Chapter = Callable[[ReportContext], ChapterContent]
"""A chapter: a function of the report context returning its content."""


def written_last(chapter: Chapter) -> Chapter:
    """Mark ``chapter`` to be written after every other chapter of the report (it reads their
    results, e.g. ``ctx.findings``) while keeping its place in the document."""
    chapter.written_last = True  # type: ignore[attr-defined]
    return chapter


def is_written_last(chapter: Chapter) -> bool:
    """Whether ``chapter`` is marked by :func:`written_last`."""
    return bool(getattr(chapter, "written_last", False))

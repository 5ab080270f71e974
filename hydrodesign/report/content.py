"""What a chapter receives and returns: :class:`ReportContext` (the model, the work
directory, shared results) and :class:`ChapterContent` (its title, Typst body and figures);
:class:`ReportError` for a chapter or a document that cannot be written."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..core import Dae, System
from .markup import label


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


ProgressCallback = Callable[[str, int, int], None]
"""``progress(message, done, total)``: called before each step and once at the end."""


@dataclass
class ReportContext:
    """Everything a chapter may use: the model, where to write figures, shared results.

    ``cache`` lets chapters share expensive results (e.g. operating points) by key;
    :meth:`note` reports a sub-step to the progress display.
    """

    system: System
    dae: Dae
    info: ModelInfoLike
    workdir: Path
    date: _dt.datetime
    versions: dict[str, str]
    cache: dict[str, Any] = field(default_factory=dict)
    notify: Callable[[str], None] = lambda message: None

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


Chapter = Callable[[ReportContext], ChapterContent]
"""A chapter: a function of the report context returning its content."""

"""The report document: chapters assembled into one Typst source and typeset to PDF.

A *chapter* is any callable ``(ReportContext) -> ChapterContent``: it reads the model from the
context, writes its figures into the context's work directory (:meth:`ReportContext.figure_path`)
and returns its title, its Typst body (built with :mod:`hydrodesign.report.markup`, so user text
is escaped) and the figures it made. :func:`render_report` runs the chapters in order, numbers
them as top-level sections (a chapter marked :func:`~hydrodesign.report.content.written_last`,
the summary, is written after the others and keeps its place), prepends the page layout
(``template.typ``) and typesets the whole with Typst (PyPI package ``typst``); the PDF is
written atomically. The figures and the ``.typ`` source live in a temporary directory that is
removed afterwards unless ``workdir`` is given.

To add a chapter, write such a function (see :mod:`hydrodesign.report.chapters`) and append it
to :data:`hydrodesign.report.chapters.DEFAULT_CHAPTERS` or pass your own list as ``chapters``.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import platform
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from ..core import System
from ..io import atomic_path
from .content import (  # noqa: F401 - the chapters' types, also importable from here
    Chapter,
    ChapterContent,
    Figure,
    ModelInfoLike,
    ProgressCallback,
    ReportContext,
    ReportError,
    is_written_last,
)
from .markup import esc, section_label


def package_versions() -> dict[str, str]:
    """Versions of hydrodesign and of the packages its results depend on (for reproduction)."""
    from .. import __version__

    versions = {"hydrodesign": __version__}
    rev = _git_revision(Path(__file__).resolve().parents[2])
    if rev:
        versions["hydrodesign"] += f" (git {rev})"
    for pkg in ("casadi", "numpy", "scipy", "control", "cvxpy", "pint", "dask", "matplotlib",
                "typst"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    versions["python"] = platform.python_version()
    return versions


def _git_revision(folder: Path) -> str:
    """``git describe --always --dirty`` of the source checkout, or '' (no git, no commit)."""
    if not (folder / ".git").exists() or shutil.which("git") is None:
        return ""
    try:
        out = subprocess.run(["git", "-C", str(folder), "describe", "--always", "--dirty"],
                             capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


class _Progress:
    """Progress display: the caller's callback, or a tqdm bar on stderr."""

    def __init__(self, progress: ProgressCallback | None, total: int):
        self.total = total
        self.done = 0
        self.callback = progress
        self.bar = None
        if progress is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=sys.stderr, desc="report", unit="step",
                            leave=False, dynamic_ncols=True)

    def step(self, message: str) -> None:
        if self.callback is not None:
            self.callback(message, self.done, self.total)
        if self.bar is not None:
            self.bar.set_postfix_str(message[:60])

    def note(self, message: str) -> None:
        if self.callback is not None:
            self.callback(message, self.done, self.total)
        if self.bar is not None:
            self.bar.set_postfix_str(message[:60])

    def advance(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)

    def close(self, message: str = "done") -> None:
        if self.callback is not None:
            self.callback(message, self.total, self.total)
        if self.bar is not None:
            self.bar.close()


def _typst_string(text: str) -> str:
    """A Typst string literal."""
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def assemble(contents: Sequence[ChapterContent], title: str, short_title: str) -> str:
    """The complete Typst source: layout preamble, then the chapters as numbered sections."""
    template = resources.files(__package__).joinpath("template.typ").read_text("utf-8")
    parts = [f"#let report-title = {_typst_string(title)}\n",
             f"#let report-short-title = {_typst_string(short_title)}\n", template, "\n"]
    for content in contents:
        if content.numbered:
            parts.append(f"= {esc(content.title)} <{section_label(content.title)}>\n\n")
        parts.append(content.markup)
        parts.append("\n")
    return "".join(parts)


def render_report(system: System, info: ModelInfoLike, out_pdf: str | Path,
                  progress: ProgressCallback | None = None,
                  chapters: Sequence[Chapter] | None = None,
                  workdir: str | Path | None = None,
                  date: _dt.datetime | None = None,
                  cache: dict[str, Any] | None = None) -> Path:
    """Typeset the report of ``system`` (described by ``info``) to ``out_pdf``; return its path.

    ``chapters`` defaults to :data:`~hydrodesign.report.chapters.DEFAULT_CHAPTERS`, followed by
    :data:`~hydrodesign.report.chapters.CAMPAIGN_CHAPTERS` when ``cache`` holds a
    ``"campaign"`` (a measurement campaign to identify against). ``cache`` seeds the context's
    cache. If
    ``workdir`` is given, the Typst source (``report.typ``) and the figures are kept there;
    otherwise they are written to a temporary directory that is removed afterwards.
    """
    from .chapters import CAMPAIGN_CHAPTERS, DEFAULT_CHAPTERS

    cache = dict(cache or {})
    if chapters is None:
        chapters = DEFAULT_CHAPTERS + (CAMPAIGN_CHAPTERS if "campaign" in cache else [])
    chapters = list(chapters)
    out_pdf = Path(out_pdf)
    date = date or _dt.datetime.now(_dt.UTC).replace(microsecond=0)
    bar = _Progress(progress, total=len(chapters) + 2)
    tmp = None
    try:
        bar.step("flattening the model")
        dae = getattr(info, "dae", None) or system.flatten()  # load_model keeps its Dae
        bar.advance()
        if workdir is None:
            tmp = tempfile.TemporaryDirectory(prefix="hydrodesign-report-")
            root = Path(tmp.name)
        else:
            root = Path(workdir)
            root.mkdir(parents=True, exist_ok=True)
        ctx = ReportContext(system=system, dae=dae, info=info, workdir=root, date=date,
                            versions=package_versions(), notify=bar.note, cache=cache)
        written: dict[int, ChapterContent] = {}
        order = ([i for i, c in enumerate(chapters) if not is_written_last(c)]
                 + [i for i, c in enumerate(chapters) if is_written_last(c)])
        for i in order:
            chapter = chapters[i]
            name = getattr(chapter, "__name__", repr(chapter))
            bar.step(f"chapter {name.replace('_', ' ')}")
            try:
                content = chapter(ctx)
            except ReportError:
                raise
            except Exception as err:
                raise ReportError(f"report chapter '{name}' failed: {type(err).__name__}: "
                                  f"{err}") from err
            for fig in content.figures:
                if not Path(fig.path).is_file() or Path(fig.path).stat().st_size == 0:
                    raise ReportError(f"chapter '{name}': figure file {fig.path} is missing "
                                      f"or empty")
            written[i] = content
            bar.advance()
        contents = [written[i] for i in range(len(chapters))]
        bar.step("typesetting with Typst")
        source = assemble(contents, title=f"Design report: {info.name}",
                          short_title=str(info.name))
        main = root / "report.typ"
        main.write_text(source, encoding="utf-8")
        pdf = compile_typst(main, root, date)
        with atomic_path(out_pdf) as target:
            target.write_bytes(pdf)
        bar.advance()
    finally:
        bar.close()
        if tmp is not None:
            tmp.cleanup()
    return out_pdf


def compile_typst(main: Path, root: Path, date: _dt.datetime) -> bytes:
    """Typeset ``main`` with the fonts embedded in the typst package (reproducible output)."""
    import typst

    try:
        pdf = typst.compile(str(main), root=str(root), ignore_system_fonts=True,
                            timestamp=int(date.timestamp()))
    except typst.TypstError as err:
        where = getattr(err, "diagnostic", "") or err
        raise ReportError(f"Typst could not typeset the report: {where}") from err
    if not isinstance(pdf, bytes) or not pdf.startswith(b"%PDF"):
        raise ReportError("Typst returned no PDF")
    return pdf


def build_report(model: str | Path | None, out_pdf: str | Path,
                 progress: ProgressCallback | None = None, *,
                 chapters: Sequence[Chapter] | None = None,
                 workdir: str | Path | None = None,
                 cache: dict[str, Any] | None = None) -> Path:
    """The design report of a model file (``None``: the embedded default model) as a PDF.

    ``progress(message, done, total)`` is called as the chapters are written; without it a tqdm
    bar is shown on stderr. See :func:`render_report` for ``chapters`` and ``workdir``.
    """
    from ..modelfile import load_model

    system, info = load_model(None if model is None else str(model))
    return render_report(system, info, out_pdf, progress=progress, chapters=chapters,
                         workdir=workdir, cache=cache)

"""Design studies: the scripts in the repository's ``studies/`` folder, found, run and reported.

A study is a script ``studies/<name>.py`` with ``NAME``, a module docstring (first line: what it
shows) and ``run(out_dir, quick) -> dict`` that returns ``{"numbers": {name: float},
"conclusions": [str, ...], "figures": [path, ...], "csv": [path, ...]}``; its ``main()`` calls
:func:`study_main`. Sweeps inside a study use :func:`hydrodesign.sweep.sweep` with the default
scheduler, which ``--scheduler``/``--workers`` set (:func:`hydrodesign.sweep.using`).

- :func:`studies_dir`, :func:`list_studies`, :func:`load_study` find the scripts (the folder
  next to the package in a source checkout; an installed copy without it is refused);
- :func:`run_study` runs one and writes its report section ``out_dir/section.typ`` (Typst, built
  with :mod:`hydrodesign.report.markup`, all text escaped: a heading, the docstring's first
  paragraph, the conclusions, the numbers table and the figures), optionally typeset alone to
  ``out_dir/section.pdf`` with the report's page layout (:mod:`hydrodesign.report.document`);
- :func:`study_main` is the command line every script shares (``--out``, ``--quick``,
  ``--scheduler``, ``--workers``, ``--pdf``); ``hydrodesign study NAME`` is the same from the
  ``hydrodesign`` command (:mod:`hydrodesign.commands.study`).
"""

from __future__ import annotations

import argparse
import ast
import datetime as _dt
import importlib.util
import math
import os
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from .errors import InputError
from .io import atomic_write
from .studies import (  # noqa: F401 - the contract, also for the scripts of studies/
    RESULT_KEYS,
    StudyError,
    check_result,
    doc_paragraph,
    write_residue_surfaces,
)

StudyRun = Callable[[Path, bool], dict]

SECTION_FILE = "section.typ"
SECTION_PDF = "section.pdf"
_NAME_OK = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class StudyInfo:
    """A study script: its ``name`` (file stem = ``NAME``), ``path`` and one-line ``summary``."""

    name: str
    path: Path
    summary: str


def studies_dir() -> Path:
    """The ``studies/`` folder of the source checkout this package belongs to.

    Raises InputError when there is none (an installed copy of the package carries no studies).
    """
    folder = Path(__file__).resolve().parents[1] / "studies"
    if not folder.is_dir():
        raise InputError(f"no studies/ folder next to the hydrodesign package ({folder} does "
                         f"not exist): the studies are scripts of the source repository, so "
                         f"run `hydrodesign study` from a checkout (e.g. `pip install -e .` of "
                         f"a clone), or run a script directly with `python studies/NAME.py`")
    return folder


def _summary(path: Path) -> tuple[str, str] | None:
    """(NAME, first docstring line) of a study script without importing it; None if the file
    is not a study (no top-level ``run``)."""
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    except (OSError, SyntaxError, UnicodeDecodeError):
        return None
    has_run = any(isinstance(n, ast.FunctionDef) and n.name == "run" for n in tree.body)
    if not has_run:
        return None
    name = path.stem
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name) and node.targets[0].id == "NAME"
                and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)):
            name = node.value.value
    return name, doc_paragraph(ast.get_docstring(tree))[0]


def list_studies(folder: Path | None = None) -> list[StudyInfo]:
    """Every study in ``folder`` (default :func:`studies_dir`), sorted by name: the ``*.py``
    files not starting with ``_`` that define a top-level ``run`` (found by parsing, not
    importing)."""
    folder = studies_dir() if folder is None else Path(folder)
    out = []
    for path in sorted(folder.glob("*.py")):
        if path.name.startswith("_"):
            continue
        found = _summary(path)
        if found is not None:
            out.append(StudyInfo(path.stem, path, found[1]))
    return out


def load_study(name: str, folder: Path | None = None) -> ModuleType:
    """Import the study script ``name`` (file stem) by path; InputError naming the known
    studies if there is no such study."""
    folder = studies_dir() if folder is None else Path(folder)
    known = {s.name: s for s in list_studies(folder)}
    if not _NAME_OK.match(name) or name not in known:
        names = ", ".join(known) or "none"
        raise InputError(f"study {name!r}: no such study in {folder} (known: {names}; see "
                         f"`hydrodesign study --list`)")
    path = known[name].path
    module_name = f"hydrodesign_study_{name}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - a .py file always has one
        raise InputError(f"{path}: cannot be imported")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # so that its functions pickle (dask sweeps)
    try:
        spec.loader.exec_module(module)
    except Exception:
        sys.modules.pop(module_name, None)
        raise
    if not callable(getattr(module, "run", None)):
        raise StudyError(f"{path}: defines no run(out_dir, quick)")
    return module


# ---- the report section ----------------------------------------------------------------------
_REST_CODE = re.compile(r":[a-z]+:`~?([^`]+)`|``([^`]+)``|`([^`]+)`")


def rest_markup(text: str):
    """A docstring paragraph (reStructuredText) as escaped Typst markup: the inline literals
    and roles (````x````, ``:func:`x```, ```x```) become monospace, everything else prints
    literally."""
    from .report.markup import Markup, code, esc

    def plain(segment: str) -> str:  # esc() trims; keep the spaces around the literals
        lead = " " if segment[:1].isspace() else ""
        tail = " " if segment[-1:].isspace() and segment.strip() else ""
        return lead + esc(segment) + tail

    text = " ".join(text.split())
    parts, last = [], 0
    for m in _REST_CODE.finditer(text):
        parts.append(plain(text[last:m.start()]))
        # ';' ends the embedded expression, so that a following '(' or '[' stays text
        parts.append(code(next(g for g in m.groups() if g is not None)) + ";")
        last = m.end()
    parts.append(plain(text[last:]))
    return Markup("".join(parts))


def _relative(path: Path, root: Path) -> str:
    return Path(os.path.relpath(Path(path).resolve(), root.resolve())).as_posix()


def section_body(name: str, doc: str | None, result: Mapping[str, Any], root: Path,
                 level: int = 3) -> str:
    """Typst markup of a study's results (no heading): the docstring's first paragraph, the
    conclusions, the numbers table and the figures (paths relative to ``root``, where the
    Typst source will live); sub-headings at ``level``."""
    from .report.markup import (
        Column,
        Markup,
        bullet_list,
        code,
        figure,
        heading,
        number,
        paragraph,
        table,
    )

    title, intro = doc_paragraph(doc)
    parts = []
    if intro:
        parts.append(paragraph(rest_markup(intro)))
    tables = [code(Path(p).name) for p in result["csv"]]
    parts.append(paragraph("Study", code(name), "in", Markup(code(f"studies/{name}.py") + ";"),
                           *(["its numbers are also in", *tables] if tables
                             else ["(no CSV written)"])))
    parts.append(heading("Conclusions", level))
    parts.append(bullet_list(str(c) for c in result["conclusions"]))
    parts.append(heading("Numbers", level))

    def shown(value: Any) -> Any:
        v = float(value)
        return number(v, 5) if math.isfinite(v) else number(v)
    rows = [(code(k), shown(v)) for k, v in result["numbers"].items()]
    parts.append(table([Column("quantity"), Column("value", align="right")], rows,
                       caption=f"Numbers of the study {name}" + (f": {title}" if title else ""),
                       name=f"tab:study-{name}-numbers", short=f"Study {name}: numbers"))
    if result["figures"]:
        parts.append(heading("Figures", level))
    for i, fig in enumerate(result["figures"]):
        parts.append(figure(_relative(Path(fig), root),
                            caption=f"Study {name}: {Path(fig).stem.replace('_', ' ')}",
                            name=f"fig:study-{name}-{i + 1}",
                            short=f"Study {name}, figure {i + 1}"))
    return "".join(parts)


def section_markup(name: str, doc: str | None, result: Mapping[str, Any], root: Path,
                   level: int = 2) -> str:
    """The report section of a study: a heading at ``level`` (the docstring's first line, or
    the name) and :func:`section_body` with sub-headings one level lower."""
    from .report.markup import heading, label

    title = doc_paragraph(doc)[0] or name
    head = heading(title, level).rstrip("\n") + f" <{label('sec:study-' + name)}>\n"
    return head + section_body(name, doc, result, root, level + 1)


def write_section(name: str, doc: str | None, result: Mapping[str, Any], out_dir: Path,
                  pdf: bool = False) -> list[Path]:
    """Write ``out_dir/section.typ`` (and with ``pdf`` the section typeset alone,
    ``out_dir/section.pdf``); return the paths written."""
    out_dir = Path(out_dir)
    path = out_dir / SECTION_FILE
    with atomic_write(path) as fh:
        fh.write(section_markup(name, doc, result, out_dir))
    written = [path]
    if pdf:
        written.append(_typeset(name, doc, result, out_dir))
    return written


def _typeset(name: str, doc: str | None, result: Mapping[str, Any], out_dir: Path) -> Path:
    """The section as a one-chapter document with the report's layout, compiled by Typst with
    its root the common folder of the section and its figures."""
    from .io import atomic_path
    from .report.document import ChapterContent, assemble, compile_typst

    figs = [Path(f).resolve() for f in result["figures"]]
    root = Path(os.path.commonpath([out_dir.resolve(), *[f.parent for f in figs]]))
    title = doc_paragraph(doc)[0] or name
    source = assemble([ChapterContent(title, section_body(name, doc, result, root, 2))],
                      title=f"Study {name}", short_title=f"Study {name}")
    main = out_dir / ".section-source.typ"
    try:
        main.write_text(source, encoding="utf-8")
        data = compile_typst(main, root, _dt.datetime.now(_dt.UTC).replace(microsecond=0))
    finally:
        main.unlink(missing_ok=True)
    target = out_dir / SECTION_PDF
    with atomic_path(target) as tmp:
        Path(tmp).write_bytes(data)
    return target


# ---- running ---------------------------------------------------------------------------------
def run_study(study: str | ModuleType, out_dir: Path | None = None, quick: bool = False,
              scheduler: Any = None, workers: int | None = None, pdf: bool = False) -> dict:
    """Run a study (name in ``studies/`` or an imported script) into ``out_dir`` (default
    ``out/studies/NAME``) with sweeps on ``scheduler``/``workers``; write its section. The
    result gets ``"section"``: the paths of the section files."""
    from .sweep import using

    module = load_study(study) if isinstance(study, str) else study
    name = getattr(module, "NAME", None) or Path(getattr(module, "__file__", "study")).stem
    out_dir = Path("out/studies") / name if out_dir is None else Path(out_dir)
    where = getattr(module, "__file__", name)
    with using(scheduler, workers):
        result = check_result(module.run(out_dir, quick), where)
    result["section"] = write_section(name, module.__doc__, result, out_dir, pdf=pdf)
    return result


def print_result(result: Mapping[str, Any], stream=None) -> None:
    """The numbers (aligned) and the conclusions as bullets, on ``stream`` (stdout)."""
    stream = sys.stdout if stream is None else stream
    width = max((len(k) for k in result["numbers"]), default=0) + 2
    for key, value in result["numbers"].items():
        print(f"{key:{width}s} {float(value):.6g}", file=stream)
    print("\n".join(f"- {c}" for c in result["conclusions"]), file=stream)


def add_run_options(ap: argparse.ArgumentParser, default_out: str) -> None:
    """The options of a study run: ``--out``, ``--quick``, ``--scheduler``, ``--workers``,
    ``--pdf`` (shared by :func:`study_main` and ``hydrodesign study``)."""
    ap.add_argument("--out", type=Path, default=None,
                    help=f"output folder (default {default_out})")
    ap.add_argument("--quick", action="store_true", help="coarser grids, for a fast look")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="where sweeps run: a dask scheduler address (tcp://host:port) of an "
                         "existing cluster, 'local' (default: a local dask cluster) or "
                         "'serial' (this process)")
    ap.add_argument("--workers", type=int, default=None, metavar="N",
                    help="worker processes of the local dask cluster (default: one per CPU)")
    ap.add_argument("--pdf", action="store_true",
                    help="also typeset the report section alone to section.pdf")


def study_main(name: str, run: StudyRun, doc: str | None,
               argv: list[str] | None = None) -> dict:
    """Command line of a study script: parse the options of :func:`add_run_options`, run the
    study, write its report section, print its numbers and conclusions."""
    ap = argparse.ArgumentParser(prog=f"studies/{name}.py",
                                 description=(doc or name).strip().splitlines()[0])
    add_run_options(ap, f"out/studies/{name}")
    args = ap.parse_args(argv)
    module = ModuleType(name, doc)
    module.NAME, module.run = name, run
    module.__file__ = f"studies/{name}.py"
    result = run_study(module, args.out, args.quick, args.scheduler, args.workers, args.pdf)
    print_result(result)
    return result



"""The report's valve non-linearity chapter (issue 8) typeset on the embedded default model.

Facts from outside the code: the PDF text (pypdf, an independent reader) must carry the chapter
title, the seed's Section 2.2.5 findings as the studies phrase them (seed p. 48: the torque
motor is the one pilot non-linearity that shows; a 1 % underlap doubles the flow gain, seed
Fig. 2.14) and a reference to the seed's pilot valve; every figure file the chapter hands in
must be a non-empty PNG inside the work directory; without the repository's studies/ folder the
chapter runs the package's studies.
"""

from __future__ import annotations

from pathlib import Path

import pypdf
import pytest

# CPU seconds: the tests share the machine's two cores (tests/conftest.py), so wall time
# would measure the other tests too
from test_report import _cpu

from hydrodesign.modelfile import load_model
from hydrodesign.report.chapters import title_page
from hydrodesign.report.chapters.valve import valve_nonlinearities
from hydrodesign.report.document import render_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _flat(pdf: Path) -> str:
    reader = pypdf.PdfReader(str(pdf))
    return " ".join(" ".join(page.extract_text() for page in reader.pages).split())


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """The title page and the valve chapter, rendered once; the chapter's content kept."""
    tmp = tmp_path_factory.mktemp("valve_report")
    system, info = load_model(None)
    kept = {}

    def chapter(ctx):
        kept["content"] = valve_nonlinearities(ctx)
        kept["workdir"] = ctx.workdir
        return kept["content"]

    chapter.__name__ = "valve_nonlinearities"
    c0 = _cpu()
    out = render_report(system, info, tmp / "valve.pdf", progress=lambda *a: None,
                        chapters=[title_page, chapter], workdir=tmp / "work")
    return out, kept, _cpu() - c0



def test_chapter_title_and_findings(rendered):
    out, kept, cpu_seconds = rendered
    assert out.is_file() and out.read_bytes().startswith(b"%PDF")
    text = _flat(out)
    assert "Valve non-linearities" in text
    # the pilot valve of the seed, not the model's valve, is what the studies analyse
    assert "pilot valve" in text
    # seed p. 48: of the pilot non-linearities only the torque motor shows in the steps
    assert "the one pilot non-linearity that shows" in text
    # seed Fig. 2.14: a 1 % underlap doubles the flow gain at neutral
    assert "doubled" in text
    assert "Key numbers of the valve non-linearity studies" in text
    assert cpu_seconds < 30.0  # the brief's budget for this chapter (plus typesetting)


def test_figures_non_empty(rendered):
    _, kept, _ = rendered
    content = kept["content"]
    assert content.title == "Valve non-linearities"
    assert len(content.figures) == 4  # one key figure per study
    work = Path(kept["workdir"]).resolve()
    for fig in content.figures:
        path = Path(fig.path)
        assert path.resolve().is_relative_to(work)
        data = path.read_bytes()
        assert len(data) > 1000 and data.startswith(PNG_MAGIC)
    names = {Path(f.path).stem.rsplit("_", 1)[-1] for f in content.figures}
    assert {"8", "10", "14", "18"} <= names  # seed Figs. 2.8, 2.10, 2.14, 2.18


def test_without_studies_folder(monkeypatch, tmp_path):
    """An installed copy (no repository studies/ folder) still has the chapter: its four
    studies are modules of the package (:mod:`hydrodesign.studies`), each run once."""
    import importlib

    import hydrodesign.study as study
    from hydrodesign.errors import InputError
    from hydrodesign.report.chapters.valve import STUDIES
    from hydrodesign.report.markup import prose

    def absent():
        raise InputError("no studies/ folder")

    monkeypatch.setattr(study, "studies_dir", absent)
    ran = []
    for s in STUDIES:
        module = importlib.import_module(f"hydrodesign.studies.{s.name}")

        def run(out_dir, quick, name=s.name):
            ran.append((name, quick))
            return {"numbers": {}, "conclusions": [f"{name} concludes"], "figures": [],
                    "csv": []}

        monkeypatch.setattr(module, "run", run)

    class Ctx:
        workdir = tmp_path

        def figure_path(self, name, suffix=".svg"):
            return tmp_path / f"{name}{suffix}"

        def note(self, message):
            pass

    content = valve_nonlinearities(Ctx())
    assert ran == [(s.name, True) for s in STUDIES]
    for s in STUDIES:
        assert prose(f"{s.name} concludes") in content.markup  # symbols typeset
    assert "failed" not in content.markup

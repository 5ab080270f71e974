"""The design report: a PDF typeset by Typst whose text holds what the report promises.

Facts from outside the code: the PDF text (extracted by pypdf, an independent reader) must show
the section titles, the model file's SHA-256 and its parameters in engineering units (1 bar =
10⁵ Pa, 1 L/min = 1/60000 m³/s, 1 mm = 10⁻³ m); user text with Typst markup characters must
print literally; every figure file must be non-empty.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.metadata
import os
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from unittest import mock

import pypdf
import pytest

from hydrodesign.components import Actuator, Tank
from hydrodesign.core import Component, Effect, System, positive
from hydrodesign.report import (
    DEFAULT_CHAPTERS,
    ChapterContent,
    build_report,
    render_report,
)
from hydrodesign.report.display import display
from hydrodesign.report.markup import esc

#: the default report is built once per session; its readers elsewhere join this group
#: (tests/conftest.py)
pytestmark = pytest.mark.xdist_group("default_report")

SECTION_TITLES = ("Contents", "System description", "Components", "Connections",
                  "States, inputs and outputs", "Parameters", "Linear analysis",
                  "Operating points", "Hydraulic natural frequency", "Frequency responses",
                  "Poles and modes")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
NASTY = "valve_1 *bold* #let $x$ @ref <label> [a] `b` ~c // d \\ e"


def _text(pdf: Path) -> str:
    reader = pypdf.PdfReader(str(pdf))
    return "\n".join(page.extract_text() for page in reader.pages)


def _flat(text: str) -> str:
    return " ".join(text.split())


class LinearValve(Component):
    """Toy valve Q = K_q·u − K_c·(p − p_0) with a first-order lag; text: a_b *c* #d $e$ @f <g>."""

    KIND = "toy_valve"
    PARAMETERS = (
        positive("K_q", "m^3/s", 1e-3, "rated flow at u = 1", source="toy: 60 L/min"),
        positive("K_c", "m^3/(s*Pa)", 1e-11, "flow–pressure coefficient " + NASTY,
                 source="assumed_* #"),
        positive("p_0", "Pa", 1e7, "mid pressure", source="half of 200 bar"),
        positive("tau", "s", 2e-3, "valve time constant"),
    )
    EFFECTS = (Effect("lag", True, "first-order valve lag"),)

    def build(self) -> None:
        u = self.input("u", "1", "valve command", nominal=1.0)
        q = self.state("q", "m^3/s", "delivered flow", nominal=1e-3)
        a = self.port("A", "port A")
        b = self.port("B", "port B")
        self.ode(q, (self.par("K_q") * u - q) / self.par("tau"))
        K_c, p0 = self.par("K_c"), self.par("p_0")
        self.residual("A flow", a.q + q - K_c * (a.p - p0))
        self.residual("B flow", b.q - q - K_c * (b.p - p0))
        self.output("q", "m^3/s", "delivered flow", q)


@dataclass
class ToyInfo:
    name: str = "toy_" + NASTY
    path: str = "models/toy #1.toml"
    sha256: str = "ab12" * 16
    description: str = "A toy model: " + NASTY
    operating_point: dict = field(default_factory=dict)


def toy_system() -> System:
    system = System("toy", [LinearValve("valve"), Actuator("actuator"), Tank("tank")],
                    aliases={"x": "actuator.x", "u": "valve.u", "dp": "actuator.dp"},
                    trim_free=["valve.u"])
    system.connect("valve.A", "actuator.A")
    system.connect("valve.B", "actuator.B")
    system.connect("actuator.D", "tank.T")
    return system


def test_display_units_are_engineering_units():
    assert display(2e7, "Pa") == pytest.approx((200.0, "bar"))
    assert display(1e-3, "m^3/s") == pytest.approx((60.0, "L/min"))
    assert display(1.15, "m") == pytest.approx((1150.0, "mm"))
    assert display(1.4e9, "Pa") == pytest.approx((1.4, "GPa"))
    assert display(3.2e-5, "m^2/s") == pytest.approx((32.0, "cSt"))


def test_toy_report_escapes_user_text_and_keeps_the_figures(tmp_path):
    out = tmp_path / "toy.pdf"
    work = tmp_path / "work"
    seen: list[tuple[str, int, int]] = []
    path = render_report(toy_system(), ToyInfo(), out, workdir=work,
                         progress=lambda m, d, t: seen.append((m, d, t)))
    assert path == out and out.read_bytes()[:5] == b"%PDF-"
    assert not list(tmp_path.glob(".toy.pdf.*")), "temporary PDF left behind"
    text = _flat(_text(out))
    for title in SECTION_TITLES:
        assert title in text, title
    assert "ab12" * 16 in text
    # user text with Typst markup characters is printed literally (model name, meaning, source)
    assert _flat("toy_" + NASTY) in text
    assert "assumed_* #" in text
    # parameters in engineering units: K_q = 1e-3 m^3/s = 60 L/min, stroke 1.15 m = 1150 mm
    assert "K_q 60 L/min" in text
    assert "stroke 1150 mm" in text
    figures = sorted((work / "figures").glob("*.svg"))
    assert {f.stem for f in figures} == {"bode_u_x", "bode_u_dp"}
    assert all(f.stat().st_size > 1000 for f in figures)
    # progress: called per step, ending at done == total
    assert seen and seen[-1][1] == seen[-1][2]


def test_a_chapter_is_a_function_of_the_context(tmp_path):
    def extra(ctx):
        return ChapterContent("Extra chapter", esc(f"{len(ctx.dae.states)} states <{NASTY}>"))

    out = tmp_path / "extra.pdf"
    render_report(toy_system(), ToyInfo(), out, progress=lambda *a: None,
                  chapters=[DEFAULT_CHAPTERS[0], extra])
    text = _flat(_text(out))
    assert "1 Extra chapter" in text  # numbered as a top-level section
    assert _flat(f"5 states <{NASTY}>") in text


# ---- the report of the embedded default, built once ------------------------------------------
#: the README's first command (tests/test_readme.py checks that it is this one)
DEFAULT_ARGV = ("report", "--out", "report.pdf")
CHAPTER_TITLES = SECTION_TITLES + ("Summary", "Valve non-linearities", "Transmission lines",
                                   "Control design", "ΔP loop: lines and the H∞ bound",
                                   "Cushioning")
#: what a chapter prints when it could not do its job (hydrodesign/report/chapters/*.py)
PLACEHOLDERS = ("analysis failed", "model failed", "could not be computed", "design failed",
                "No cushion design", "No linear analysis", "No measurement campaign",
                "nothing was diagnosed", "not available", "no studies", "TODO", "placeholder",
                "work in progress")


@dataclass
class CliReport:
    """A report built by the command line: exit code, PDF, its text, the kept work directory
    (Typst source and figures), wall and CPU seconds."""

    code: int | None
    pdf: Path
    text: str
    workdir: Path
    seconds: float
    cpu_seconds: float


_SESSION: list[tempfile.TemporaryDirectory] = []


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the machine is shared, so wall
    time says little)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@functools.cache
def cli_report(argv: tuple[str, ...]) -> CliReport:
    """``hydrodesign ARGV`` (a report command) run once per test session in a fresh folder, the
    report's temporary work directory kept for inspection. Shared by this module and
    tests/test_readme.py (the README's first command), so the default report (≈ 45 s) is built
    once per session."""
    from hydrodesign.cli import main
    from hydrodesign.report import document

    if not _SESSION:
        _SESSION.append(tempfile.TemporaryDirectory(prefix="hydrodesign-test-report-"))
    base = Path(_SESSION[0].name) / f"run{len(list(Path(_SESSION[0].name).iterdir()))}"
    base.mkdir()
    kept: list[Path] = []

    class KeptDirectory:
        """TemporaryDirectory that is not removed (inside the session folder)."""

        def __init__(self, suffix=None, prefix=None, dir=None, **kw):
            self.name = tempfile.mkdtemp(suffix, prefix, dir=base)
            kept.append(Path(self.name))

        def cleanup(self) -> None:
            pass

    t0, c0 = time.perf_counter(), _cpu()
    with contextlib.chdir(base), \
            mock.patch.object(document.tempfile, "TemporaryDirectory", KeptDirectory):
        code = main(list(argv))
    seconds, cpu = time.perf_counter() - t0, _cpu() - c0
    out = argv[argv.index("--out") + 1] if "--out" in argv else "default_report.pdf"
    pdf = base / out
    workdir = next(p for p in kept if (p / "report.typ").is_file())
    return CliReport(code, pdf, _flat(_text(pdf)), workdir, seconds, cpu)


def test_report_of_the_embedded_default():
    """`hydrodesign report --out report.pdf`: every chapter present and numbered in order, the
    title page carries the model's name, SHA-256 and the package versions, no chapter is a
    placeholder, every figure the Typst source shows is a non-empty image; < 120 s of CPU
    (issue 8: "a few minutes")."""
    from hydrodesign import __version__
    from hydrodesign.modelfile import load_model

    _, info = load_model(None)
    built = cli_report(DEFAULT_ARGV)
    assert built.code in (0, None)
    assert built.pdf.read_bytes()[:5] == b"%PDF-"
    text = built.text
    print(f"default report: {built.seconds:.1f} s wall, {built.cpu_seconds:.1f} s CPU")
    assert built.cpu_seconds < 120.0
    for title in CHAPTER_TITLES:
        assert title in text, title
    # numbered top-level sections, in the order of DEFAULT_CHAPTERS (after the contents)
    numbered = ("Summary", "System description", "Parameters", "Linear analysis",
                "Valve non-linearities", "Transmission lines", "Control design",
                "ΔP loop: lines and the H∞ bound", "Cushioning")
    last = 0
    for i, title in enumerate(numbered, start=1):
        at = [m.start() for m in re.finditer(rf"(?<![0-9.]){i} {re.escape(title)}", text)]
        assert len(at) >= 2, f"section {i} {title}: in the contents and as a heading"
        assert at[-1] > last, f"section {i} {title} out of order"
        last = at[-1]
    # title page: model, model-file hash, package versions
    assert info.sha256 in text
    assert info.name in text
    for pkg in ("casadi", "numpy", "scipy", "control", "cvxpy", "pint", "typst"):
        assert importlib.metadata.version(pkg) in text, pkg
    assert __version__ in text
    assert " bar " in text and " mm " in text
    for phrase in PLACEHOLDERS:
        assert phrase not in text, phrase
    # every figure the source shows: a file in the work directory, a non-empty image
    source = (built.workdir / "report.typ").read_text(encoding="utf-8")
    shown = re.findall(r'image\("([^"]+)"', source)
    assert len(shown) >= 8
    for rel in shown:
        data = (built.workdir / rel).read_bytes()
        assert len(data) > 2000, rel
        assert data.startswith(PNG_MAGIC) or (b"<svg" in data[:500] and b"<path" in data), rel


def _small_campaign():
    """Two valve and two actuator stepped-sine runs of example_c: one of each setup for
    training, one held out (diagnosis.split_runs)."""
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "example_c"
    from hydrodesign.identification.campaign import read_campaign

    campaign = read_campaign(shared)
    keep = ("valve_sine_a002", "valve_sine_a010", "act_sine_x057_a015", "act_sine_x057_a050")
    campaign.runs = [r for r in campaign.runs if any(k in r.file for k in keep)]
    return campaign


def _fmt(value: float) -> str:
    return f"{value:.3g}"


def test_report_with_a_campaign_has_identification_then_diagnosis(tmp_path, monkeypatch):
    """`hydrodesign report --campaign`: CAMPAIGN_CHAPTERS are appended to the default ones, the
    identification chapter and then the sim-to-real diagnosis chapter, filled: the ranked
    regions, every candidate with the gap after its refit and its shrink, the selected effects,
    the remaining gap and whether it is explained, as the Diagnosis object says. The default
    chapters are replaced by the title page and contents (the default report is checked
    above); the diagnosis tries two candidates serially below 50 Hz to stay cheap."""
    import hydrodesign.diagnosis as diagnosis_pkg
    from hydrodesign.report import chapters
    from hydrodesign.report.chapters import contents, title_page

    monkeypatch.setattr(chapters, "DEFAULT_CHAPTERS", [title_page, contents])
    seen = []
    real = diagnosis_pkg.diagnose

    def spy(*args, **kwargs):
        seen.append(real(*args, **kwargs))
        return seen[-1]

    monkeypatch.setattr(diagnosis_pkg, "diagnose", spy)
    options = {"candidates": ["leakage", "spool-overlap"], "f_max": 50.0,
               "scheduler": "serial"}
    c0 = time.process_time()
    out = build_report(None, tmp_path / "r.pdf", progress=lambda *a: None,
                       cache={"campaign": _small_campaign(), "diagnosis_options": options})
    print(f"campaign report: {time.process_time() - c0:.1f} s CPU")
    text = _flat(_text(out))
    assert "1 Identification" in text and "2 Sim-to-real gap diagnosis" in text
    assert text.rindex("1 Identification") < text.rindex("2 Sim-to-real gap diagnosis")
    for phrase in PLACEHOLDERS:
        assert phrase not in text, phrase
    assert "Model SIDF (periodic response) against the measured" in text  # frf_check
    (d,) = seen
    for sub in ("Where the gap lies", "Which effect", "How far the gap shrinks", "Gap after",
                "Shrink", "Spread", "Selected", "training runs", "held-out runs"):
        assert sub in text, sub
    assert f"the gap goes from {_fmt(d.nominal_gap)}" in text
    assert f"to {_fmt(d.remaining_gap)}" in text
    assert len(d.candidates) == 2
    for c in d.candidates:
        shrink = re.escape(f"{c.shrink:+.2f}").replace(r"\-", "[-−]").replace(r"\+", r"\+")
        row = rf"{re.escape(_fmt(c.gap_after))} {shrink} \S+ {'yes' if c.significant else 'no'}"
        assert c.name in text and re.search(row, text), (c, row)
    top = d.regions[0]
    assert f"{100 * top.share:.1f}" in text and top.signal in text
    assert ("remaining gap is not explained" in text) == (not d.explained)
    if not d.selected:
        assert "no candidate effect is significant" in text


def test_diagnosis_chapter_shows_a_selected_effect(tmp_path):
    """The chapter of a hand-made Diagnosis with one selected effect: the regions and candidate
    tables carry the given numbers (the remaining region twice: before and after), the selected
    effect's fitted parameter is listed and the verdict says it explains the gap; the summary
    before it repeats the remaining gap and the verdict with a pointer to the chapter."""
    from hydrodesign.diagnosis import CandidateScore, Diagnosis, Region
    from hydrodesign.report.diagnosis_chapter import diagnosis_content

    regions = [Region("dp", 16.0, 32.0, 0.05, 0.575, -3.21, 12.3, 0.625, 7),
               Region("x_m", 4.0, 8.0, 0.02, None, 0.5, -1.2, 0.125, 3)]
    d = Diagnosis(
        campaign="withheld leakage", nominal_gap=12.5, regions=regions,
        candidates=[CandidateScore("leakage", {"actuator.C_li": 3.9e-12}, 2.5, 0.8, True,
                                   True, 1),
                    CandidateScore("spool-overlap", {"valve.d_m1": -1e-5}, 11.0, 0.12, False,
                                   True, 1)],
        selected=["leakage"], remaining_gap=2.5, explained=True,
        train_runs=["runs/a.csv"], held_runs=["runs/b.csv"], calibration={"actuator.E": 1.3e9},
        final_params={"actuator.C_li": 3.9e-12}, remaining_regions=[regions[1]],
        nominal_train_gap=1.1, final_train_gap=1.05)
    from hydrodesign.report.chapters import summary

    out = render_report(toy_system(), ToyInfo(), tmp_path / "d.pdf", progress=lambda *a: None,
                        chapters=[summary, lambda ctx: diagnosis_content(ctx, d)])
    text = _flat(_text(out))
    assert "Sim-to-real gap diagnosis" in text
    # the summary, placed first and written last, carries the verdict and points to the chapter
    head = text[text.index("1 Summary"):text.index("2 Sim-to-real gap diagnosis")]
    assert re.search(r"after the diagnosis .*? 2\.5 – verdict: the effect leakage explains the "
                     r"gap; from 12\.5 .*? Section 2", head), head
    assert re.search(r"dp sidf 16[–-]+32 0\.05 0\.575 [-−]3\.21 \+12\.3 62\.5", text), text
    assert len(re.findall(r"x_m sidf 4[–-]+8 0\.02 [–-] \+0\.50 [-−]1\.2 12\.5", text)) == 2
    assert "actuator.C_li = 3.9e-12" in text
    assert re.search(r"2\.5 \+0\.80 [–-] yes", text) and re.search(r"11 \+0\.12 [–-] no", text)
    assert "the gap goes from 12.5" in text and "to 2.5" in text
    assert "not explained" not in text and "leakage explains the gap" in text

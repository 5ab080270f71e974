"""The design report: a PDF typeset by Typst whose text holds what the report promises.

Facts from outside the code: the PDF text (extracted by pypdf, an independent reader) must show
the section titles, the model file's SHA-256 and its parameters in engineering units (1 bar =
10⁵ Pa, 1 L/min = 1/60000 m³/s, 1 mm = 10⁻³ m); user text with Typst markup characters must
print literally; every figure file must be non-empty.
"""

from __future__ import annotations

import importlib.resources
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

pypdf = pytest.importorskip("pypdf")

from hydrodesign.components import Actuator, Tank  # noqa: E402
from hydrodesign.core import Component, Effect, System, positive  # noqa: E402
from hydrodesign.report import (  # noqa: E402
    DEFAULT_CHAPTERS,
    ChapterContent,
    build_report,
    render_report,
)
from hydrodesign.report.display import display  # noqa: E402
from hydrodesign.report.markup import esc  # noqa: E402

SECTION_TITLES = ("Contents", "System description", "Components", "Connections",
                  "States, inputs and outputs", "Parameters", "Linear analysis",
                  "Operating points", "Hydraulic natural frequency", "Frequency responses",
                  "Poles and modes")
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


def _default_available() -> bool:
    res = importlib.resources.files("hydrodesign").joinpath("data", "default.toml")
    return res.is_file()


@pytest.mark.skipif(not _default_available(), reason="embedded default model not written yet")
def test_report_of_the_embedded_default(tmp_path):
    from hydrodesign.modelfile import load_model

    _, info = load_model(None)
    out = tmp_path / "default.pdf"
    work = tmp_path / "work"
    t0 = time.perf_counter()
    build_report(None, out, progress=lambda *a: None, workdir=work)
    assert time.perf_counter() - t0 < 60.0
    text = _flat(_text(out))
    for title in SECTION_TITLES:
        assert title in text, title
    assert info.sha256 in text
    assert info.name in text
    assert " bar " in text and " mm " in text
    assert "No linear analysis" not in text and "analysis failed" not in text
    figures = list((work / "figures").iterdir())
    assert len(figures) >= 2
    assert all(f.stat().st_size > 0 for f in figures)


def test_report_with_a_campaign_has_the_identification_chapter(tmp_path):
    """`hydrodesign report --campaign`: the identification chapter is added and filled."""
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "example_c"
    if not shared.is_dir():
        pytest.skip(f"shared campaign not found at {shared}")
    from pypdf import PdfReader

    from hydrodesign.identification.campaign import read_campaign
    from hydrodesign.report import build_report

    campaign = read_campaign(shared)
    campaign.runs = ([r for r in campaign.runs if r.setup == "valve"][:2]
                     + [r for r in campaign.runs if r.file.endswith("x057_a050.csv.gz")])
    out = build_report(None, tmp_path / "r.pdf", cache={"campaign": campaign},
                       progress=lambda *a: None)
    text = " ".join(page.extract_text() for page in PdfReader(out).pages)
    assert "Identification" in text
    assert "No measurement campaign" not in text

"""Title page (model identity and software versions, so that the report can be reproduced) and
the table of contents."""

from __future__ import annotations

from ..content import ChapterContent, ReportContext
from ..markup import Markup, code, esc


def title_page(ctx: ReportContext) -> ChapterContent:
    """Model name and description, model-file path and SHA-256, date, software versions."""
    info = ctx.info
    kind = "ODE" if ctx.dae.is_ode else "index-1 DAE"
    dae = ctx.dae
    facts = [
        ("Model", esc(info.name)),
        ("Model file", code(info.path) if info.path else esc("(built in code)")),
        ("SHA-256", code(info.sha256 or "—")),
        ("Equations", esc(f"{kind}: {len(dae.states)} states, {len(dae.algebraics)} algebraic "
                          f"variables, {len(dae.inputs)} inputs, {len(dae.outputs)} outputs, "
                          f"{len(dae.parameters)} parameters")),
        ("Date", esc(ctx.date.strftime("%Y-%m-%d %H:%M UTC"))),
    ]
    versions = dict(ctx.versions)
    soft = [(esc(k), code(v)) for k, v in versions.items()]
    soft.append((esc("Typst compiler"), Markup("#raw(str(sys.version))")))

    def grid(rows: list[tuple[Markup, Markup]]) -> str:
        cells = ",\n    ".join(f"[{k}], [{v}]" for k, v in rows)
        return ("#grid(columns: (auto, 1fr), column-gutter: 1.2em, row-gutter: 0.75em,\n"
                f"    {cells})\n")

    description = esc(info.description) if getattr(info, "description", "") else ""
    markup = (
        "#page(header: none, footer: none)[\n"
        "#v(3.5cm)\n"
        "#align(left)[\n"
        "#text(11pt, tracking: 0.08em)[HYDRODESIGN · DESIGN REPORT]\n"
        "#v(0.6em)\n"
        f"#text(24pt, weight: \"bold\")[{esc(info.name)}]\n"
        "#v(0.3em)\n"
        f"#text(12pt)[{description}]\n"
        "]\n"
        "#v(1.2cm)\n"
        "#line(length: 100%, stroke: 0.5pt)\n"
        "#v(0.4cm)\n"
        f"{grid(facts)}"
        "#v(0.8cm)\n"
        "#text(11pt, weight: \"bold\")[Software]\n"
        "#v(0.3em)\n"
        f"{grid(soft)}"
        "#v(1fr)\n"
        "#set text(9pt, fill: luma(70))\n"
        "Electro-hydraulic servo-system model after G. van Schothorst, _Modelling of Long-Stroke "
        "Hydraulic Servo-Systems for Flight Simulator Motion Control and System Design_, "
        "TU Delft 1997. All quantities are SI inside the model; the tables show engineering "
        "units. The report is reproduced by `hydrodesign report` with the model file of the "
        "SHA-256 above and the software versions listed.\n"
        "]\n"
    )
    return ChapterContent(title="Title page", markup=markup, numbered=False)


def contents(ctx: ReportContext) -> ChapterContent:
    """The table of contents, lists of figures and tables."""
    markup = (
        "#outline(title: [Contents], depth: 2, indent: auto)\n"
        "#v(1.5em)\n"
        "#outline(title: [Figures], target: figure.where(kind: image))\n"
        "#v(1.5em)\n"
        "#outline(title: [Tables], target: figure.where(kind: table))\n"
        "#pagebreak(weak: true)\n"
    )
    return ChapterContent(title="Contents", markup=markup, numbered=False)

"""Parameter table: every parameter's value in an engineering unit, its meaning and its source."""

from __future__ import annotations

from ..content import ChapterContent, ReportContext
from ..display import display
from ..markup import Column, Markup, code, esc, number, paragraph, prose, ref, table, unit


def parameter_table(ctx: ReportContext) -> ChapterContent:
    """All parameters of the flat DAE, grouped by component, in display units (SI inside)."""
    dae = ctx.dae
    rows: list[list] = []
    groups: list[tuple[int, Markup]] = []
    current = None
    for sig, value in zip(dae.parameters, dae.p_values, strict=True):
        comp_name, _, local = sig.name.partition(".")
        comp = dae.components.get(comp_name)
        if comp_name != current:
            kind = comp.KIND if comp is not None else ""
            groups.append((len(rows), Markup(f"{code(comp_name)} ({esc(kind)})")))
            current = comp_name
        shown, shown_unit = display(float(value), sig.unit)
        source = comp.sources.get(local, "") if comp is not None else ""
        rows.append([code(local), number(shown), unit(shown_unit),
                     prose(sig.meaning), prose(source or "–")])
    body = paragraph(Markup(
        f"{ref('tab:parameters')} lists the {len(rows)} parameters of the model. The model "
        f"computes in SI units; the values are shown converted to engineering units (bar, "
        f"L/min, mm, …). The source says where a value comes from: a datasheet, the seed "
        f"thesis, PHYSICS.md, the model file, or an assumption."))
    body += table([Column("Parameter"), Column("Value", align="right"), Column("Unit"),
                   Column("Meaning", width="1.3fr"), Column("Source", width="1fr")], rows,
                  caption="Model parameters, by component", name="tab:parameters",
                  groups=groups)
    return ChapterContent(title="Parameters", markup=body)

"""System description: components, connections, and the states, inputs and outputs of the DAE."""

from __future__ import annotations

from ...core import Signal
from ..content import ChapterContent, ReportContext
from ..markup import (
    Column,
    Markup,
    code,
    esc,
    heading,
    number,
    paragraph,
    prose,
    ref,
    table,
    unit,
)


def _effects(effects: dict[str, bool]) -> Markup:
    """``on: a, b; off: c`` with the effect names in monospace."""
    if not effects:
        return Markup("–")
    on = [code(n) for n, v in effects.items() if v]
    off = [code(n) for n, v in effects.items() if not v]
    parts = []
    if on:
        parts.append("*on:* " + ", ".join(on))
    if off:
        parts.append("*off:* " + ", ".join(off))
    return Markup(" \\ ".join(parts))


def _nodes(hydraulic: list[tuple[str, str]]) -> list[list[str]]:
    """Hydraulic nodes: groups of ports joined by connections (in first-mention order)."""
    parent: dict[str, str] = {}

    def find(a: str) -> str:
        while parent.setdefault(a, a) != a:
            a = parent[a]
        return a

    for a, b in hydraulic:
        parent[find(a)] = find(b)
    groups: dict[str, list[str]] = {}
    for ref_ in parent:
        groups.setdefault(find(ref_), []).append(ref_)
    return list(groups.values())


def _signal_rows(signals: list[Signal], extra: dict[str, object] | None = None) -> list[list]:
    return [[code(s.name), unit(s.unit), prose(s.meaning)] + ([extra[s.name]] if extra else [])
            for s in signals]


def system_description(ctx: ReportContext) -> ChapterContent:
    """Components (kind, summary, effects), connections, aliases and the DAE's variables."""
    system, dae = ctx.system, ctx.dae
    comps = list(system.components.values())
    nodes = _nodes(list(system.hydraulic))
    body: list[str] = []
    intro = (f"The model {esc(ctx.info.name)} is built from {len(comps)} components joined at "
             f"{len(nodes)} hydraulic nodes (equal pressure, flows summing to zero) and "
             f"{len(system.signals)} signal connections. Flattened, it is an "
             f"{'ODE' if dae.is_ode else 'index-1 DAE'} with {len(dae.states)} states"
             + (f" and {len(dae.algebraics)} algebraic variables" if dae.algebraics else "")
             + "; port pressures and flows given explicitly by an equation were eliminated "
             "symbolically.")
    body.append(paragraph(Markup(intro)))
    if getattr(ctx.info, "description", ""):
        body.append(paragraph(esc(ctx.info.description)))

    body.append(heading("Components"))
    body.append(paragraph(Markup(f"{ref('tab:components')} lists the components with the first "
                                 f"line of their documentation and the physical effects that "
                                 f"are switched on or off.")))
    rows = []
    for c in comps:
        d = c.describe()
        rows.append([code(c.name), code(d["kind"]), prose(d["doc"] or "–"),
                     _effects(d["effects"])])
    body.append(table([Column("Name"), Column("Kind"), Column("Summary", width="1fr"),
                       Column("Effects", width="1fr")], rows,
                      caption="Components of the model", name="tab:components"))

    body.append(heading("Connections"))
    conn_rows: list[list] = []
    for i, members in enumerate(nodes, start=1):
        conn_rows.append([f"node {i}", esc("hydraulic"),
                          Markup(", ".join(code(m) for m in members))])
    for a, b in system.signals:
        conn_rows.append(["", esc("signal"), Markup(f"{code(a)} → {code(b)}")])
    body.append(paragraph(Markup(
        f"{ref('tab:connections')} gives the hydraulic nodes (ports at one pressure) and the "
        f"signal connections (an output driving an input).")))
    body.append(table([Column("Node"), Column("Type"), Column("Members", width="1fr")],
                      conn_rows, caption="Hydraulic nodes and signal connections",
                      name="tab:connections"))

    if dae.aliases:
        alias_rows = []
        for short, target in dae.aliases.items():
            s = dae.signal(target)
            alias_rows.append([code(short), code(target), unit(s.unit), prose(s.meaning)])
        body.append(heading("Short names"))
        body.append(table([Column("Alias"), Column("Qualified name"), Column("Unit"),
                           Column("Meaning", width="1fr")], alias_rows,
                          caption="Short names (aliases) of the model's main signals",
                          name="tab:aliases"))

    body.append(heading("States, inputs and outputs"))
    cols = [Column("Name"), Column("Unit"), Column("Meaning", width="1fr")]
    body.append(table(cols, _signal_rows(dae.states),
                      caption=f"States ({len(dae.states)}), SI units", name="tab:states"))
    if dae.algebraics:
        body.append(table(cols, _signal_rows(dae.algebraics),
                          caption=f"Algebraic variables ({len(dae.algebraics)}), SI units",
                          name="tab:algebraics"))
    defaults = {s.name: number(s.start) for s in dae.inputs}
    body.append(table(cols + [Column("Default", align="right")],
                      _signal_rows(dae.inputs, defaults),
                      caption=f"Inputs ({len(dae.inputs)}), SI units; the default is the value "
                              f"used when an analysis does not set the input",
                      name="tab:inputs", short=f"Inputs ({len(dae.inputs)})"))
    body.append(table(cols, _signal_rows(dae.outputs),
                      caption=f"Outputs ({len(dae.outputs)}), SI units", name="tab:outputs"))
    return ChapterContent(title="System description", markup="".join(body))

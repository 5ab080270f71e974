"""Cushioning: the end-of-stroke cushion designs (PHYSICS.md §7, issue 7) for the report.

For the model's actuator at end 2 (the default :class:`~hydrodesign.cushion.CushionSpec`) the
chapter runs the design NLP of :mod:`hydrodesign.cushion.design` for a peg-in-hole (PIH) and a
closing-drain-hole (CDH, :data:`REPORT_HOLES` holes, stated in the text) cushion over the
design scenarios, validates each design and its naive
counterpart (a straight taper between the design's nose and root diameters; equally spaced
equal holes of the same total area) by full non-linear simulation, and shows the geometry, the
deceleration and the cushion pressure against the penetration, and the figures per scenario.
The designs are cached in ``ctx.cache["cushioning"]`` for later chapters.
"""

from __future__ import annotations

import numpy as np

from ...components.cushion import HoleGeometry, PegGeometry, peg_diameter
from ...io import atomic_path
from ..content import ChapterContent, Figure, ReportContext
from ..markup import (
    Column,
    Markup,
    code,
    equation,
    esc,
    figure,
    heading,
    number,
    paragraph,
    ref,
    table,
)
from ..plots import _STYLE, COLOURS

TITLE = "Cushioning"
KINDS = (("pih", "peg-in-hole (PIH)"), ("cdh", "closing drain holes (CDH)"))
#: the report's CDH has 6 holes (its NLP takes ≈ 15 s, ≈ 60 s with 8); the chapter states the
#: command that gives the same design, ``--holes 6`` included
REPORT_HOLES = 6


def report_spec(kind: str):
    """The :class:`~hydrodesign.cushion.CushionSpec` of the chapter's ``kind`` design."""
    from ...cushion import CushionSpec

    return CushionSpec(holes=REPORT_HOLES) if kind == "cdh" else CushionSpec()


def cli_command(kind: str, model_path: str | None = None) -> str:
    """The ``hydrodesign cushion optimise`` command that computes the chapter's ``kind`` design
    (the same :func:`hydrodesign.cushion.optimise` on :func:`report_spec`) and writes its
    design file; ``model_path`` is left out for the embedded default model."""
    spec = report_spec(kind)
    words = ["hydrodesign", "cushion", "optimise"]
    if model_path and not model_path.startswith("<"):
        words.append(model_path)
    words += ["--type", kind, "--end", str(spec.end)]
    if kind == "cdh":
        words += ["--holes", str(spec.holes)]
    return " ".join(words + ["--out", "DESIGN.toml"])


def _runs(ctx: ReportContext) -> dict:
    if "cushioning" in ctx.cache:
        return ctx.cache["cushioning"]
    from ...cushion import optimise

    out: dict = {}
    for kind, _ in KINDS:
        ctx.note(f"cushion design ({kind})")
        try:
            out[kind] = optimise(ctx.system, ctx.dae, kind, report_spec(kind))
        except Exception as err:  # noqa: BLE001 - reported in the chapter
            out[kind] = f"{type(err).__name__}: {err}"
    ctx.cache["cushioning"] = out
    return out


def _geometry_figure(ctx: ReportContext, runs: dict) -> Figure:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(6.3, 4.2), gridspec_kw={"hspace": 0.45})
        pih, cdh = runs.get("pih"), runs.get("cdh")
        ax = axes[0]
        if not isinstance(pih, str) and pih is not None:
            g: PegGeometry = pih.design.geometry
            xi = np.linspace(-g.chamfer, g.length, 600)
            for k, (geo, name) in enumerate(((g, "optimised"), (pih.baseline, "straight taper"))):
                d = np.array([float(peg_diameter(v, geo.diameters, geo.length, geo.chamfer))
                              for v in xi])
                ax.plot(xi * 1e3, (g.bore - d) / 2 * 1e6, color=COLOURS[k],
                        linestyle="-" if k == 0 else "--", label=name)
            ax.set_yscale("log")
            ax.set_ylabel("radial gap [$\\mu$m]")
            ax.set_xlabel("penetration $\\xi$ [mm]")
            ax.set_title("PIH: gap between peg and bore", fontsize=9)
            ax.legend(loc="best", frameon=True, framealpha=0.9, edgecolor="0.8")
        ax = axes[1]
        if not isinstance(cdh, str) and cdh is not None:
            for k, (geo, name, yc) in enumerate(((cdh.design.geometry, "optimised", 1.0),
                                                  (cdh.baseline, "equal holes", 0.0))):
                h: HoleGeometry = geo
                for y, d in zip(h.positions, h.diameters, strict=True):
                    ax.add_patch(plt.Circle((y * 1e3, yc * 12.0), d / 2 * 1e3, fill=False,
                                            color=COLOURS[k]))
                ax.text(h.length * 1e3 + 3, yc * 12.0, name, va="center", fontsize=8)
            ax.set_aspect("equal")
            ax.set_xlim(-5, cdh.design.geometry.length * 1e3 + 45)
            ax.set_ylim(-8, 20)
            ax.set_yticks([])
            ax.set_xlabel("hole centre along the penetration $\\xi$ [mm]")
            ax.set_title("CDH: drain holes (drawn to scale)", fontsize=9)
        path = ctx.figure_path("cushion_geometry")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="svg", bbox_inches="tight", metadata={"Date": None})
        plt.close(fig)
    return Figure(path, Markup("Cushion geometries: the PIH radial gap (D − d(ξ))/2 against "
                               "the penetration, optimised and straight taper; the CDH holes "
                               "of the optimised and the naive design"), "fig:cushion-geometry",
                  short="Cushion geometries")


def _response_figure(ctx: ReportContext, run, kind: str, label_text: str) -> Figure:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ...cushion.plot import plot_responses

    act = ctx.system.components[_actuator(ctx)]
    with plt.rc_context(_STYLE):
        fig = plot_responses(run.validations, run.spec, act.name, act.values["stroke"],
                             run.baseline_validations, COLOURS)
        path = ctx.figure_path(f"cushion_{kind}")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="svg", bbox_inches="tight", metadata={"Date": None})
        plt.close(fig)
    return Figure(path, Markup(f"{esc(label_text)}: deceleration and cushion pressure "
                               f"against the penetration in full-model simulation, per design "
                               f"scenario; solid: optimised, dashed: naive design; dotted: "
                               f"the pressure limit"), f"fig:cushion-{kind}",
                  short=f"Cushion response, {label_text}")


def _actuator(ctx: ReportContext) -> str:
    from ...cushion.model import find_actuator

    return find_actuator(ctx.system).name


def _figures_table(run, kind: str, label_text: str) -> Markup:
    cols = [Column("Scenario", align="left"), Column("Design", align="left"),
            Column("Peak decel.", "m/s^2", align="right"),
            Column("Peak pressure", "bar", align="right"),
            Column("Final speed", "m/s", align="right")]
    rows = []
    groups = [(0, "design scenarios")]
    for v, b in zip(run.validations, run.baseline_validations, strict=True):
        for val, name in ((v, "optimised"), (b, "naive")):
            rows.append([val.scenario.name, name, number(val.peak_deceleration),
                         number(val.peak_pressure / 1e5), number(val.final_speed)])
    groups.append((len(rows), "unseen scenarios (optimised design)"))
    for v in run.unseen:
        rows.append([v.scenario.name, "optimised", number(v.peak_deceleration),
                     number(v.peak_pressure / 1e5), number(v.final_speed)])
    return table(cols, rows, caption=f"Full-model validation of the {label_text} cushion",
                 name=f"tab:cushion-{kind}", groups=groups)


def _tuned_sentence(run) -> Markup:
    """The design's worst case against the tuned baseline's (best straight taper or best
    equal holes) and whether the limits hold."""
    from ...cushion import limits_met

    tuned = run.taper_validations or run.equal_holes_validations
    name = "best straight taper" if run.taper_validations else "best equal-hole design"
    worst = max(v.peak_deceleration for v in run.validations)
    text = ""
    if tuned:
        t_worst = max(v.peak_deceleration for v in tuned)
        t_ok = all(limits_met(v, run.spec) for v in tuned)
        text = (f"Worst-case peak deceleration {number(worst)} m/s#super[2] against the "
                f"{name}'s {number(t_worst)} m/s#super[2] (its parameters optimised on the "
                f"same scenarios and limits; {'within' if t_ok else 'it breaks'} the limits), "
                f"{number(100 * (1 - worst / t_worst), 3)} % lower. ")
    ok = run.limits_met()
    return Markup(text + ("The design keeps the pressure and final-speed limits on the design "
                          "and the unseen scenarios." if ok else
                          "The design breaks a limit on a design or unseen scenario (table)."))


def cushioning(ctx: ReportContext) -> ChapterContent:
    """PIH and CDH cushion designs, their naive counterparts and the validation figures."""
    from ...cushion import CushionSpec
    from ...cushion.design import ideal_deceleration

    body: list[str] = []
    figures: list[Figure] = []
    try:
        _actuator(ctx)
    except Exception as err:  # noqa: BLE001 - no actuator: no chapter content
        body.append(paragraph(Markup(f"No cushion design: {esc(err)}.")))
        return ChapterContent(TITLE, "".join(body))
    spec = CushionSpec()
    body.append(paragraph(Markup(
        f"Safety cushions must stop the actuator from full speed when control fails: the "
        f"valve saturated towards the end, the supply still pushing (PHYSICS.md §7). The "
        f"cushion at end {spec.end} has the length s#sub[c] = {number(spec.length * 1e3)} mm; "
        f"the limits are the peak cushion pressure {number(spec.p_max / 1e5)} bar (the "
        f"cylinder's rated pressure {number(spec.rated_pressure / 1e5)} bar × "
        f"{number(spec.pressure_factor)}, an assumed allowance for the brief cushion peak) "
        f"and the speed {number(spec.v_final)} m/s at the end cap. The ideal stop has the "
        f"constant "
        f"deceleration")))
    body.append(equation("a^* = (v_0^2 - v_f^2) / (2 s_c), quad v(xi) = sqrt(v_0^2 - 2 a^* xi),"
                         " quad A(xi) prop v(xi)", "eq:cushion-ideal"))
    body.append(paragraph(Markup(
        "(turbulent drain, constant pressure). One geometry must serve every design scenario "
        "(load mass 0.75 … 1.25 M, and the heaviest with its weight); the NLP (direct Radau "
        "collocation in the penetration, Ipopt) minimises the largest ratio of peak "
        "deceleration to a#super[\\*] under the pressure and final-speed limits. No design "
        "reaches a#super[\\*] itself: compressibility at entry, the driving force that rises "
        "as the piston slows (the supply-side pressure approaches p#sub[s]) and the mass "
        "range all lift the peak above it.")))
    runs = _runs(ctx)
    if all(isinstance(r, str) for r in runs.values()):
        for kind, label_text in KINDS:
            body.append(paragraph(Markup(f"*{esc(label_text)}:* {esc(runs[kind])}")))
        return ChapterContent(TITLE, "".join(body))
    geo = _geometry_figure(ctx, runs)
    figures.append(geo)
    body.append(paragraph(Markup(f"{ref('fig:cushion-geometry')} shows the geometries.")))
    body.append(figure(ctx.relative(geo.path), geo.caption, geo.name, short=geo.short))
    for kind, label_text in KINDS:
        run = runs[kind]
        body.append(heading(label_text[0].upper() + label_text[1:],
                            name=f"sec:cushion-{kind}"))
        if isinstance(run, str):
            body.append(paragraph(Markup(f"The design failed: {esc(run)}.")))
            continue
        holes = ""
        if kind == "cdh":
            holes = (f" The CDH has {run.spec.holes} drain holes (the command line's default "
                     f"is {CushionSpec().holes}).")
        v0 = abs(run.validations[0].result[f"{_actuator(ctx)}.v"][0])
        a_star = ideal_deceleration(v0, spec)
        gains = [1.0 - v.peak_deceleration / b.peak_deceleration
                 for v, b in zip(run.validations, run.baseline_validations, strict=True)]
        body.append(paragraph(Markup(
            f"NLP {code(run.design.status)} in {number(run.design.seconds, 3)} s. Entry speed "
            f"{number(v0)} m/s, a#super[\\*] = {number(a_star)} m/s#super[2]. Against the naive "
            f"design the peak deceleration is lower by {number(min(gains) * 100, 3)} … "
            f"{number(max(gains) * 100, 3)} % over the design scenarios "
            f"({ref(f'tab:cushion-{kind}')}, {ref(f'fig:cushion-{kind}')}).{holes} The same "
            f"design and its design file come from "
            f"{code(cli_command(kind, str(ctx.info.path)))}.")))
        body.append(paragraph(_tuned_sentence(run)))
        worst = max(v.peak_deceleration for v in run.validations)
        ctx.key_finding(
            f"{label_text} cushion: worst-case peak deceleration", number(worst), "m/s^2",
            f"sec:cushion-{kind}", Markup(
                f"{number(worst / a_star, 3)} × the bound a#super[\\*] = {number(a_star)} "
                f"m/s#super[2] ({ref('eq:cushion-ideal')}) over the design scenarios; limits "
                f"{'kept' if run.limits_met() else 'broken'} on the design and unseen "
                f"scenarios"))
        resp = _response_figure(ctx, run, kind, label_text)
        figures.append(resp)
        body.append(figure(ctx.relative(resp.path), resp.caption, resp.name, short=resp.short))
        body.append(_figures_table(run, kind, label_text))
    return ChapterContent(TITLE, "".join(body), figures)


__all__ = ["cushioning"]

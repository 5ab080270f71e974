"""Transmission lines: the load-pressure response with and without line waves, the line modes
against piston position, and the modal table of the model with modal lines (PHYSICS.md §4,
:mod:`hydrodesign.lines`).

The model's ``[lines]`` (``ctx.info.lines``, inserted into ``ctx.info.base``) are taken three
ways: ``volume`` (no waves, the line volume added to the dead volume), ``modal:4``
(:class:`~hydrodesign.components.line.ModalLine`) and ``exact`` (dissipative four-poles,
frequency domain only, :func:`hydrodesign.lines.exact_frequency_response`). The first line
mode of each line against the piston position comes from the linearised modal model (the mode
in which the line's first-mode states take part most) and from the exact four-pole of the line
ending in its chamber with the piston blocked (the resonance peak of
``line_exact.chamber_terminated``, PHYSICS.md §4).
"""

from __future__ import annotations

import numpy as np

from ..content import ChapterContent, Figure, ReportContext
from ..markup import Column, Markup, code, esc, figure, heading, number, paragraph, ref, table
from ..plots import Curve, bode_figure

TITLE = "Transmission lines"
#: piston positions (fractions of the stroke) of the line-mode figure
POSITIONS = (0.1, 0.3, 0.5, 0.7, 0.9)
MODAL = "modal:4"
F_HZ = np.geomspace(1.0, 3000.0, 1500)


def _chamber_volume(actuator, port: str, x: float) -> float:
    """V₁ = V₁₀ + A₁x or V₂ = V₂₀ + A₂(s − x) of the base actuator (PHYSICS.md §3)."""
    v = actuator.values
    if port == "A":
        return v["V_10"] + v["area_1"] * x
    return v["V_20"] + v["area_2"] * (v["stroke"] - x)


def _exact_first_mode(line, v_c: float) -> float:
    """Frequency [Hz] of the first resonance peak of |P_o/Q_i| of the line closed by the
    chamber ``v_c`` (exact dissipative four-pole), searched between c/(8L) and c/L."""
    from ...components.line_exact import chamber_terminated

    g = line.geometry
    f = np.geomspace(g.c / (8 * g.length), g.c / g.length, 4000)
    p_o, _ = chamber_terminated(g, 2j * np.pi * f, "dissipative", v_c)
    mag = np.abs(p_o)
    peaks = np.nonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:]))[0] + 1
    return float(f[peaks[0]]) if peaks.size else float("nan")


def _first_line_mode(modes, line_name: str):
    """The oscillatory mode in which ``line_name``'s first-mode states take part most."""
    states = (f"{line_name}.pi_1", f"{line_name}.phi_1")
    best = max((m for m in modes if m.is_oscillatory),
               key=lambda m: sum(w for n, w in m.states if n in states), default=None)
    return best


def _is_friction_memory(state: str) -> bool:
    """Whether ``state`` is a friction-memory state ``psi_k_j`` of a modal line."""
    return state.rsplit(".", 1)[-1].startswith("psi_")


def _memory_sentence(memory) -> Markup:
    """One sentence for the friction-memory poles of the modal lines (not tabulated): their
    count, frequency range and damping."""
    if not memory:
        return Markup("")
    f = [m.freq_hz for m in memory]
    zeta = [m.damping for m in memory]
    damping = ("all real (ζ = 1)" if min(zeta) >= 1.0 - 1e-9 else
               f"damping {number(min(zeta), 3)} … {number(max(zeta), 3)}")
    return Markup(
        f"Not listed: the {len(memory)} poles in which only the friction-memory states "
        f"{code('psi_k_j')} take part (the frequency-dependent wall friction of mode k, "
        f"PHYSICS.md §4), at {number(min(f), 3)} … {number(max(f), 3)} Hz, {damping}.")


def transmission_lines(ctx: ReportContext) -> ChapterContent:
    """Bode u → Δp with and without lines, first line modes against position, modal table."""
    from ...core.frequency import bode, modal_table
    from ...core.linearise import linearise
    from ...core.trim import trim
    from ...lines import exact_frequency_response, insert_lines

    info = ctx.info
    lines = list(getattr(info, "lines", []) or [])
    base = getattr(info, "base", None)
    if not lines or base is None:
        return ChapterContent(TITLE, paragraph(Markup(
            "The model states no transmission lines (no [lines] table), so there is no line "
            "analysis.")))
    dae0 = ctx.dae
    names = {a: dae0.canonical(a) for a in ("x", "u", "dp") if a in dae0.aliases}
    if set(names) != {"x", "u", "dp"}:
        return ChapterContent(TITLE, paragraph(Markup(
            "The model lacks one of the short names x, u, dp (a [signals] entry), so the line "
            "analysis cannot choose its input, output and piston position.")))
    x_name, u_name, dp_name = names["x"], names["u"], names["dp"]
    act_name = x_name.split(".", 1)[0]
    actuator = base.components[act_name]
    stroke = actuator.values["stroke"]
    at0 = {k: v for k, v in dict(getattr(info, "operating_point", {}) or {}).items()
           if dae0.canonical(k) not in {x_name, *map(dae0.canonical, dae0.trim_free)}}
    x_mid = 0.5 * stroke
    at_mid = {**at0, x_name: x_mid}
    body: list[str] = []
    figures: list[Figure] = []

    rows = []
    for ln in lines:
        g = ln.geometry
        rows.append([code(ln.name), code(ln.from_), code(ln.to), number(ln.length),
                     number(ln.inner_diameter * 1e3), number(ln.volume * 1e3),
                     number(g.c / (4 * ln.length)), number(g.c / (2 * ln.length)),
                     number(g.dissipation_number, 3), esc(str(ln.representation))])
    body.append(paragraph(Markup(
        f"The model has {len(lines)} transmission line(s) between valve and actuator "
        f"({ref('tab:lines')}). Each is taken three ways: as volume (no waves; the line "
        f"volume added to the chamber dead volume), as {code(MODAL)} (the modal line with its "
        f"end chamber, four modes and a remainder) and as the exact dissipative four-pole "
        f"(frequency domain only). The quarter- and half-wave frequencies c/(4L) and c/(2L), "
        f"c = √(E/ρ), bracket the first line mode: the valve is nearly a flow source and the "
        f"chamber lies between a closed and an open end (PHYSICS.md §4).")))
    body.append(table(
        [Column("Line"), Column("from"), Column("to"), Column("L", "m", align="right"),
         Column("d", "mm", align="right"), Column("volume", "L", align="right"),
         Column("c/(4L)", "Hz", align="right"), Column("c/(2L)", "Hz", align="right"),
         Column(Markup("D#sub[n]"), "1", align="right"), Column("in the model file")], rows,
        caption="Transmission lines of the model", name="tab:lines"))

    # ---- Bode u -> dp at mid-stroke ---------------------------------------------------------
    ctx.note("lines: frequency responses (volume, modal, exact)")
    curves = []
    errors: list[str] = []
    models = {}
    for spec in ("volume", MODAL):
        try:
            dae = insert_lines(base, lines, spec).flatten()
            op = trim(dae, at=at_mid)
            ss = linearise(dae, op, inputs=[u_name], outputs=[dp_name])
            models[spec] = (dae, ss)
            curves.append(Curve(F_HZ, bode(ss, u_name, dp_name, f_hz=F_HZ).h / 1e5,
                                f"lines as {spec}"))
        except Exception as err:  # noqa: BLE001 - reported in the chapter
            errors.append(f"{spec}: {type(err).__name__}: {err}")
    try:
        ex = exact_frequency_response(base, lines, u_name, dp_name, F_HZ, at=at_mid)
        curves.append(Curve(F_HZ, ex.response.h / 1e5, "exact lines (dissipative)"))
    except Exception as err:  # noqa: BLE001 - reported in the chapter
        errors.append(f"exact: {type(err).__name__}: {err}")
    for e in errors:
        body.append(paragraph(Markup(f"*Failed:* {esc(e)}")))
    body.append(heading("Load-pressure response with and without lines"))
    if curves:
        path = ctx.figure_path("lines_bode_u_dp")
        bode_figure(curves, path, magnitude_label="$|dp/u|$ [dB re 1 bar]")
        fig = Figure(path, Markup(
            f"Frequency response from the valve command u ({code(u_name)}) to the load pressure "
            f"dp ({code(dp_name)}) at mid-stroke: lines as volume, as {code(MODAL)} and exact"),
            "fig:lines-bode", short="Bode u → dp with and without line waves")
        figures.append(fig)
        body.append(paragraph(Markup(
            f"{ref('fig:lines-bode')} compares the three. Without waves the response ends in "
            f"the capacitance of the oil columns; with lines it carries a series of lightly "
            f"damped resonances and anti-resonances (seed Summary, PHYSICS.md §4).")))
        body.append(figure(ctx.relative(path), fig.caption, fig.name, short=fig.short))

    # ---- first line modes against position ---------------------------------------------------
    body.append(heading("Line modes against piston position"))
    ctx.note("lines: first line modes along the stroke")
    mode_rows = []
    per_line = {ln.name: {"modal": [], "exact": []} for ln in lines}
    if MODAL in models:
        dae_m, _ = models[MODAL]
        for frac in POSITIONS:
            x = frac * stroke
            try:
                op = trim(dae_m, at={**at0, x_name: x})
                ss = linearise(dae_m, op, inputs=[u_name], outputs=[dp_name])
                modes = modal_table(ss, threshold=0.0).modes
            except Exception as err:  # noqa: BLE001 - reported in the chapter
                body.append(paragraph(Markup(f"*At x = {x:.3g} m the modal model failed:* "
                                             f"{esc(type(err).__name__)}: {esc(err)}")))
                modes = None
            row = [number(x * 1e3)]
            for ln in lines:
                m = _first_line_mode(modes, ln.name) if modes is not None else None
                f_ex = _exact_first_mode(ln, _chamber_volume(actuator, ln.chamber[1], x))
                per_line[ln.name]["modal"].append(m.freq_hz if m else float("nan"))
                per_line[ln.name]["exact"].append(f_ex)
                row += [number(m.freq_hz) if m else "–", number(f_ex),
                        number(m.damping, 3) if m else "–"]
            mode_rows.append(row)
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure as MplFigure

        from ...io import atomic_path

        mfig = MplFigure(figsize=(6.5, 3.5))
        ax = mfig.subplots()
        xs = [1e3 * f * stroke for f in POSITIONS]
        for ln in lines:
            ax.plot(xs, per_line[ln.name]["exact"], "o-", label=f"{ln.name}, exact (blocked)")
            ax.plot(xs, per_line[ln.name]["modal"], "s--", label=f"{ln.name}, {MODAL}")
        ax.set_xlabel("piston position x [mm]")
        ax.set_ylabel("first line mode [Hz]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        mpath = ctx.figure_path("lines_modes_position")
        with atomic_path(mpath) as tmp:
            mfig.savefig(tmp, format="svg")
        mf = Figure(mpath, Markup("First line mode of each line against the piston position: "
                                  "exact four-pole of the line into its chamber with the "
                                  f"piston blocked, and the linearised {code(MODAL)} model"),
                    "fig:lines-modes", short="First line modes against piston position")
        figures.append(mf)
        body.append(paragraph(Markup(
            f"The chamber at the end of a line grows as the piston moves away from it, and the "
            f"line mode moves from the closed-end towards the open-end value "
            f"({ref('fig:lines-modes')}, {ref('tab:lines-modes')}). The exact values hold the "
            f"piston still; the modal ones are modes of the whole linearised model, where the "
            f"piston and the other line take part too.")))
        body.append(figure(ctx.relative(mpath), mf.caption, mf.name, short=mf.short))
        cols = [Column("x", "mm", align="right")]
        for ln in lines:
            cols += [Column(Markup(f"{code(ln.name)} modal"), "Hz", align="right"),
                     Column(Markup(f"{code(ln.name)} exact"), "Hz", align="right"),
                     Column(Markup(f"{code(ln.name)} ζ"), "1", align="right")]
        body.append(table(cols, mode_rows, caption="First line modes against piston position",
                          name="tab:lines-modes"))

        # ---- modal table at mid-stroke ------------------------------------------------------
        body.append(heading("Modes of the model with modal lines"))
        _, ss_mid = models[MODAL]
        rows = []
        memory = []
        for m in modal_table(ss_mid).modes:
            if all(_is_friction_memory(n) for n, _ in m.states):
                memory.append(m)
                continue
            states = ", ".join(f"{code(n)} ({w:.2f})" for n, w in m.states)
            rows.append([number(m.freq_hz), number(m.damping, 3), Markup(states)])
        body.append(paragraph(Markup(
            f"{ref('tab:lines-modal')} lists the poles of the linearised model with "
            f"{code(MODAL)} lines at mid-stroke (states with participation ≥ 10 % of the "
            f"largest; line states: {code('p_0')} mean pressure, {code('pi_k')}/"
            f"{code('phi_k')} mode k (k = N + 1: the exact residual mode), "
            f"{code('pi_rem1')}/{code('phi_rem1')} and "
            f"{code('pi_rem2')}/{code('phi_rem2')} the Gauss-quadrature residual modes of the "
            f"truncated tail, {code('qf_b')} static correction). "
            + _memory_sentence(memory))))
        body.append(table([Column("f", "Hz", align="right"), Column("ζ", "1", align="right"),
                           Column("States (participation)", width="1fr")], rows,
                          caption=f"Poles and modes with {MODAL} lines at mid-stroke",
                          name="tab:lines-modal"))
    return ChapterContent(TITLE, "".join(body), figures)


__all__ = ["transmission_lines"]

"""Linear analysis: trim and linearisation at three piston positions, modes, Bode plots, and the
hydraulic natural frequency ω_h of the formula (PHYSICS.md §3) against the linearisation.

Names come from the model's short names (aliases): ``x`` the piston position (a state of the
actuator component, whose parameter ``stroke`` gives the range 0 … s), ``u`` the valve command
(default: the first trim-free input) and, if present, ``dp`` the load pressure. The positions
are 10 %, 50 % and 90 % of the stroke; every other input and parameter is the model file's
``[operating_point]`` value or its default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..content import ChapterContent, Figure, ReportContext
from ..display import display, display_unit, preferred_unit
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
from ..plots import Curve, bode_figure

#: piston positions as fractions of the stroke (near each end and mid-stroke)
POSITIONS = (0.1, 0.5, 0.9)

TITLE = "Linear analysis"


@dataclass
class _Point:
    """One operating point of the analysis and what was computed there."""

    fraction: float
    x: float
    op: object | None = None
    ss: object | None = None
    modes: object | None = None
    all_modes: object | None = None
    error: str = ""
    extra: dict[str, float] = field(default_factory=dict)

    def label(self, stroke_unit: tuple[float, str]) -> str:
        k, u = stroke_unit
        return f"x = {self.x * k:.0f} {u} ({self.fraction:.0%} of stroke)"


@dataclass
class _Names:
    x: str
    u: str
    dp: str | None
    actuator: str
    stroke: float


def _names(ctx: ReportContext) -> _Names | str:
    """The model names the chapter needs, or why they cannot be found."""
    dae = ctx.dae
    if "x" not in dae.aliases:
        return ("the model defines no short name `x` for the piston position (a [signals] "
                "entry of the model file), so the positions cannot be chosen")
    x = dae.canonical("x")
    kind, _ = dae.kind_of(x)
    if kind != "state":
        return f"the short name x points to {x}, which is a {kind}, not a state"
    if "u" in dae.aliases:
        u = dae.canonical("u")
    elif dae.trim_free:
        u = dae.canonical(dae.trim_free[0])
    else:
        return "the model has no short name u for the valve command and no trim-free input"
    dp = dae.canonical("dp") if "dp" in dae.aliases else None
    actuator = x.split(".", 1)[0]
    comp = dae.components.get(actuator)
    if comp is None or "stroke" not in comp.values:
        return (f"the component {actuator} that owns x has no parameter stroke, so the "
                f"positions along the stroke are not known")
    stroke = dae.parameter_value(f"{actuator}.stroke")
    return _Names(x=x, u=u, dp=dp, actuator=actuator, stroke=stroke)


def _base_at(ctx: ReportContext, names: _Names) -> dict[str, float]:
    """The model file's operating point without the position and the inputs the trim adjusts."""
    dae = ctx.dae
    base = dict(getattr(ctx.info, "operating_point", {}) or {})
    drop = {names.x} | {dae.canonical(f) for f in dae.trim_free}
    return {dae.canonical(k): v for k, v in base.items() if dae.canonical(k) not in drop}


def _analyse(ctx: ReportContext, names: _Names) -> list[_Point]:
    """Trim, linearise and the modal tables at each position (errors kept per position)."""
    from ...core.frequency import modal_table
    from ...core.linearise import linearise
    from ...core.trim import trim

    dae = ctx.dae
    base = _base_at(ctx, names)
    free = None if dae.trim_free else [names.u]
    outputs = [names.x] + ([names.dp] if names.dp else [])
    points = []
    for frac in POSITIONS:
        pt = _Point(frac, frac * names.stroke)
        ctx.note(f"trim and linearise at {frac:.0%} of the stroke")
        try:
            pt.op = trim(dae, at={**base, names.x: pt.x}, free=free)
            pt.ss = linearise(dae, pt.op, inputs=[names.u], outputs=outputs)
            pt.modes = modal_table(pt.ss)
            pt.all_modes = modal_table(pt.ss, threshold=0.0)
        except Exception as err:  # noqa: BLE001 - reported in the chapter, per position
            pt.error = f"{type(err).__name__}: {err}"
        points.append(pt)
    ctx.cache["linear_points"] = points
    return points


def _omega_h_analytic(ctx: ReportContext, names: _Names, pt: _Point
                      ) -> tuple[float, float, float] | None:
    """(ω_h [rad/s], V₁, V₂) at the operating point: ω_h is the actuator's output ``omega_h``
    (its formula, PHYSICS.md §3, evaluated at the trimmed pressures), the volumes
    V_i0 + A_i·(distance); None if the actuator has no such output or parameters."""
    dae = ctx.dae
    a = names.actuator
    comp = dae.components[a]
    needed = ("area_1", "area_2", "V_10", "V_20", "stroke")
    if pt.op is None or "omega_h" not in comp.outputs or any(n not in comp.values
                                                             for n in needed):
        return None
    A1, A2, V10, V20, s = (dae.parameter_value(f"{a}.{n}") for n in needed)
    return pt.op.value(f"{a}.omega_h"), V10 + A1 * pt.x, V20 + A2 * (s - pt.x)


def _hydraulic_mode(pt: _Point, actuator: str):
    """The oscillatory mode in which the actuator's states take part most (the ω_h mode)."""
    best, score = None, -1.0
    for m in pt.all_modes.modes:
        if not m.is_oscillatory:
            continue
        s = sum(w for n, w in m.states if n.startswith(actuator + "."))
        if s > score:
            best, score = m, s
    return best


def _eigenvalue(lam: complex) -> Markup:
    if abs(lam.imag) <= 1e-9 * max(1.0, abs(lam)):
        return number(lam.real)
    return Markup(f"{number(lam.real)} ± j{number(abs(lam.imag))}")


def _mode_table(pt: _Point, label_text: str, name: str) -> str:
    rows = []
    for m in pt.modes.modes:
        states = ", ".join(f"{code(n)} ({w:.2f})" for n, w in m.states)
        rows.append([number(m.freq_hz), number(m.damping, 3), _eigenvalue(m.eigenvalue),
                     Markup(states)])
    return table([Column("f", "Hz", align="right"), Column("ζ", "1", align="right"),
                  Column("λ", "1/s", align="right"),
                  Column("States (participation)", width="1fr")], rows,
                 caption=f"Poles and modes at {label_text}",
                 name=name)


def _frequency_grid(points: list[_Point], actuator: str) -> np.ndarray:
    """0.1 Hz up to the decade above 20× the hydraulic resonance (100 Hz … 10 kHz): the band
    in which the valve dynamics matter for the servo loop, without the kHz pilot modes."""
    modes = [_hydraulic_mode(p, actuator) for p in points if p.all_modes is not None]
    f_h = max((m.freq_hz for m in modes if m is not None), default=50.0)
    top = int(np.clip(math.ceil(math.log10(max(20.0 * f_h, 1.0))), 2, 4))
    return np.logspace(-1, top, 800)


def _bode(ctx: ReportContext, points: list[_Point], names: _Names, output: str,
          stroke_unit: tuple[float, str], markers: dict[float, float]) -> Figure:
    """One Bode figure of u → output at all positions."""
    from ...core.frequency import bode

    dae = ctx.dae
    f = _frequency_grid(points, names.actuator)
    k_out, out_unit = preferred_unit(dae.signal(output).unit)
    in_unit = dae.signal(names.u).unit
    curves = []
    for pt in points:
        if pt.ss is None:
            continue
        fr = bode(pt.ss, names.u, output, f_hz=f)
        curves.append(Curve(fr.f_hz, fr.h * k_out, pt.label(stroke_unit),
                            markers.get(pt.fraction) if output == names.x else None))
    short_out = "dp" if output == names.dp else "x"
    per = f"{out_unit}" if in_unit in ("", "1") else f"{out_unit}/{in_unit}"
    path = ctx.figure_path(f"bode_u_{short_out}")
    bode_figure(curves, path, magnitude_label=f"$|{short_out}/u|$ [dB re 1 {per}]",
                marker_label=("analytic $\\omega_h/2\\pi$ (formula)"
                              if output == names.x and markers else None))
    what = "piston position" if output == names.x else "load pressure"
    caption = (f"Frequency response from the valve command u ({code(names.u)}) to the "
               f"{what} {short_out} ({code(output)}) at the three positions; magnitude in dB re "
               f"1 {esc(per)}")
    if output == names.x and markers:
        caption += (f"; dotted: ω#sub[h]/2π of {ref('eq:omega-h')} at each position (same "
                    f"colour)")
    return Figure(path, Markup(caption), f"fig:bode-{short_out}",
                  short=f"Bode plot u → {short_out} at the three positions")


def linear_analysis(ctx: ReportContext) -> ChapterContent:
    """Trim at 10/50/90 % of the stroke, modes, Bode plots u → x and u → dp, ω_h table."""
    body: list[str] = []
    names = _names(ctx)
    if isinstance(names, str):
        body.append(paragraph(Markup(f"No linear analysis: {esc(names)}.")))
        return ChapterContent(TITLE, "".join(body))
    dae = ctx.dae
    stroke_unit = preferred_unit("m")
    points = _analyse(ctx, names)
    ok = [p for p in points if p.ss is not None]

    body.append(paragraph(Markup(
        f"The model is trimmed (steady state, the piston held by the trim-adjusted command) at "
        f"{len(POSITIONS)} piston positions, near each end and at mid-stroke (10 %, 50 % and "
        f"90 % of the stroke s = {number(names.stroke * stroke_unit[0])} "
        f"{esc(stroke_unit[1])} of {code(names.actuator)}), and linearised there with "
        f"CasADi's exact Jacobians. The "
        f"input is the valve command u ({code(names.u)}); the outputs are the piston position "
        f"x ({code(names.x)})"
        + (f" and the load pressure dp ({code(names.dp)})" if names.dp else "") + ".")))
    base = _base_at(ctx, names)
    if base:
        fixed = ", ".join(f"{code(k)} = {number(display(v, dae.signal(k).unit)[0])} "
                          f"{esc(display(v, dae.signal(k).unit)[1])}" for k, v in base.items())
        body.append(paragraph(Markup(f"Held at the model file's operating point: {fixed}.")))
    for p in points:
        if p.error:
            body.append(paragraph(Markup(
                f"*At {esc(p.label(stroke_unit))} the analysis failed:* {esc(p.error)}")))

    # ---- operating points ---------------------------------------------------------------
    body.append(heading("Operating points"))
    # the trimmed inputs, the load pressure and the chamber pressures (if the actuator has them)
    show = [names.u] + [dae.canonical(n) for n in dae.trim_free if dae.canonical(n) != names.u]
    for n in ([names.dp] if names.dp else []) + [f"{names.actuator}.p_1",
                                                   f"{names.actuator}.p_2"]:
        try:
            dae.kind_of(n)
        except ValueError:
            continue
        if n not in show:
            show.append(n)
    values = {n: [] for n in show}
    for p in ok:
        for n in show:
            v = p.op.value(n)
            if abs(v) < 1e-12 * dae.signal(n).nominal:
                v = 0.0  # round-off of a quantity that is zero by symmetry
            values[n].append(v)
    cols = [Column("Position", stroke_unit[1], align="right")]
    scale = {}
    for n in show:
        factor, shown_unit = display_unit(max((abs(v) for v in values[n]), default=0.0),
                                          dae.signal(n).unit)
        scale[n] = factor
        short = next((a for a, t in dae.aliases.items() if t == n), None)
        cols.append(Column(Markup(code(short or n)), shown_unit, align="right"))
    rows = [[number(p.x * stroke_unit[0])] + [number(values[n][k] * scale[n]) for n in show]
            for k, p in enumerate(ok)]
    body.append(paragraph(Markup(
        f"{ref('tab:operating-points')} gives the trimmed inputs and the main signals at each "
        f"position.")))
    body.append(table(cols, rows, caption="Operating points of the linear analysis",
                      name="tab:operating-points"))

    # ---- hydraulic natural frequency ----------------------------------------------------
    body.append(heading("Hydraulic natural frequency", name="sec:omega-h"))
    analytic = {p.fraction: _omega_h_analytic(ctx, names, p) for p in points}
    markers = {f: v[0] / (2 * math.pi) for f, v in analytic.items() if v is not None}
    if all(v is None for v in analytic.values()):
        body.append(paragraph(Markup(
            f"The actuator {code(names.actuator)} has no output omega\\_h (the analytic "
            f"formula), so ω#sub[h] is taken from the linearisation only.")))
    else:
        body.append(paragraph(Markup(
            "Without leakage and friction, the oil columns in the two chambers are springs on "
            "the moving mass; their stiffness sets the hydraulic natural frequency "
            "(PHYSICS.md §3, after Merritt)")))
        body.append(equation(
            "omega_h^2 = 1/M ((E_1 A_1^2) / (V_1 (x)) + (E_2 A_2^2) / (V_2 (x))), quad "
            "V_1(x) = V_(10) + A_1 x, quad V_2(x) = V_(20) + A_2 (s - x)", "eq:omega-h"))
        body.append(paragraph(Markup(
            "with $E_i$ the bulk modulus in chamber $i$ ($E$, or $E_\"eff\" (p_i)$ with "
            "entrained air), $M$ the moving mass, $A_1$, $A_2$ the piston areas, "
            "$V_(10)$, $V_(20)$ the dead volumes and $s$ the stroke. For $A_1 = A_2 = A$, "
            "$E_1 = E_2 = E$ and $V_1 = V_2 = V_t \\/ 2$ it is "
            "$omega_h = sqrt(4 E A^2 \\/ (V_t M))$, "
            "the lowest value along the stroke. Only the actuator's own volumes enter, so lines "
            "and hoses modelled as separate components lower the linearised value; the "
            "linearised mode (the oscillatory mode in which the actuator states participate "
            f"most) also includes the valve's pressure–flow slope, leakage and friction. "
            f"{ref('tab:omega-h')} compares the two.")))
        rows = []
        lowest: tuple[float, float, float, float] | None = None  # (formula, linearised, ζ, x)
        vol = preferred_unit("m^3")
        for p in points:
            a = analytic[p.fraction]
            mode = _hydraulic_mode(p, names.actuator) if p.ss is not None else None
            f_an = a[0] / (2 * math.pi) if a else float("nan")
            f_lin = mode.freq_hz if mode else float("nan")
            zeta = mode.damping if mode else float("nan")
            diff = 100.0 * (f_lin - f_an) / f_an if a and mode else float("nan")
            if a and (lowest is None or f_an < lowest[0]):
                lowest = (f_an, f_lin, zeta, p.x)
            rows.append([number(p.x * stroke_unit[0]),
                         number(a[1] * vol[0]) if a else "–", number(a[2] * vol[0]) if a else "–",
                         number(f_an), number(f_lin), number(zeta, 3), number(diff, 3)])
        body.append(table(
            [Column("Position", stroke_unit[1], align="right"),
             Column("V₁", vol[1], align="right"), Column("V₂", vol[1], align="right"),
             Column(Markup("ω#sub[h]/2π, formula"), "Hz", align="right"),
             Column(Markup("ω#sub[h]/2π, linearised"), "Hz", align="right"),
             Column(Markup("ζ#sub[h], linearised"), "1", align="right"),
             Column("difference", "%", align="right")], rows,
            caption=Markup(f"Hydraulic natural frequency: {ref('eq:omega-h')} against the "
                           f"linearisation at each position"), name="tab:omega-h",
            short="Hydraulic natural frequency, formula and linearisation"))
        if lowest is not None:
            f_an, f_lin, zeta, x = lowest
            ctx.key_finding(
                Markup("hydraulic natural frequency ω#sub[h]/2π, lowest along the stroke"),
                number(f_an), "Hz", "sec:omega-h", Markup(
                    f"{ref('eq:omega-h')} at x = {number(x * stroke_unit[0])} "
                    f"{esc(stroke_unit[1])}; the linearised mode: {number(f_lin)} Hz, "
                    f"ζ#sub[h] = {number(zeta, 3)}"))

    # ---- Bode plots -----------------------------------------------------------------------
    figures: list[Figure] = []
    if ok:
        body.append(heading("Frequency responses"))
        ctx.note("Bode plots")
        outputs = [names.x] + ([names.dp] if names.dp else [])
        for out in outputs:
            fig = _bode(ctx, ok, names, out, stroke_unit, markers)
            figures.append(fig)
        intro = (f"{ref('fig:bode-x')} shows the response of the piston position to the valve "
                 f"command: an integrator (−20 dB/decade, −90°) up to the hydraulic resonance, "
                 f"then the fall of the mass–spring system and the valve dynamics.")
        if names.dp:
            intro += (f" {ref('fig:bode-dp')} shows the load pressure, which carries the "
                      f"anti-resonance and resonance of the oil columns.")
        body.append(paragraph(Markup(intro)))
        for fig in figures:
            body.append(figure(ctx.relative(fig.path), fig.caption, fig.name, short=fig.short))

    # ---- modes --------------------------------------------------------------------------
    body.append(heading("Poles and modes"))
    body.append(paragraph(Markup(
        "The tables list the poles λ of each linear model, one row per real pole or complex "
        "pair, with the natural frequency $f = |lambda| slash 2 pi$, the damping ratio "
        "$zeta = -op(\"Re\") lambda slash |lambda|$ and the states that take part in the mode: "
        "those whose participation factor $|v_(k i) w_(k i)|$ (right and left eigenvectors, "
        "normalised per mode, independent of the scaling of the states) is at least 10 % of "
        "the largest.")))
    for p in ok:
        body.append(_mode_table(p, p.label(stroke_unit), f"tab:modes-{round(p.fraction * 100)}"))
    return ChapterContent(TITLE, "".join(body), figures)

"""Control design: the strategies of PHYSICS.md §6 compared on the report's model, the critical
gain of proportional ΔP feedback, the robust fixed-structure ΔP loop and one non-linear
tracking run (:mod:`hydrodesign.control`).

- Strategy table: :func:`hydrodesign.control.compare.compare` at :data:`N_POSITIONS` piston
  positions, linear analysis only (``simulate=False``; its tracking simulations of four
  references per strategy would take most of a minute, see ``hydrodesign control compare``).
  Margins are those of the loop broken at the valve command (Skogestad & Postlethwaite §2.4,
  :mod:`hydrodesign.control.loops`); bandwidths are those of x/x_ref. The plain cascade's
  −3 dB bandwidth far below its outer-loop corner is explained by its low-frequency model
  (:func:`cascade_dip`).
- ΔP loop: the critical proportional gain (:func:`~hydrodesign.control.dp_loop.critical_gain`,
  bisection on the exact closed-loop spectral abscissa) and the robust design
  (:func:`~hydrodesign.control.dp_loop.robust_dp_loop`, Ipopt) over the plant set positions ×
  valve bandwidth ±:data:`VALVE_TOLERANCE`, as ``hydrodesign control dp-loop`` does, and the
  valve's −90° frequency (:func:`~hydrodesign.control.plant.valve_f90_hz`).
- Tracking: one reference (:data:`REFERENCE`, a minimum-jerk step, Flash & Hogan 1985) for
  every strategy from mid-stroke, by non-linear simulation of the closed loop
  (:func:`~hydrodesign.control.strategies.track`, valve saturation on).

The results are kept in ``ctx.cache["control"]`` for later chapters; the valve bandwidth, the
ΔP loop's and the cascade's bandwidths and margins go to the summary (``ctx.key_finding``).
"""

from __future__ import annotations

import numpy as np

from ...io import atomic_path
from ..content import ChapterContent, Figure, ReportContext
from ..markup import Column, Markup, code, esc, figure, heading, number, paragraph, ref, table
from ..plots import _STYLE, COLOURS, STYLES

TITLE = "Control design"
#: piston positions across the stroke in the strategy comparison and the ΔP plant set
N_POSITIONS = 3
#: valve-bandwidth tolerance of the ΔP plant set (as ``hydrodesign control dp-loop``)
VALVE_TOLERANCE = 0.2
#: modulus-margin bound of the ΔP design: ‖S‖∞ ≤ MAX_S (dp_loop default)
MAX_S = 2.0
#: the tracking reference: a 100 mm minimum-jerk step in 0.3 s, simulated for 1 s
REFERENCE = (0.1, 0.3)
T_END = 1.0


def _gm(value: float | None) -> Markup:
    """Gain margin: ``None`` means no −180° crossing with |L| < 1, i.e. infinite."""
    return Markup("∞") if value is None else number(value, 3)


def _num(value: float | None, digits: int = 4) -> Markup:
    return number(float("nan") if value is None else value, digits)


def _strategy_table(data: dict) -> tuple[Markup, bool]:
    """The comparison table; also whether the specific-force bandwidths equal the position
    ones everywhere (then they are not repeated)."""
    same = True
    rows, groups = [], []
    for st in data["strategies"]:
        groups.append((len(rows), Markup(f"{code(st['name'])}: {esc(st['description'])}")))
        for p in st["positions"]:
            lu = p["loop_u"]
            for a, b in (("position_bw_3db_hz", "specific_force_bw_3db_hz"),
                         ("position_bw_90deg_hz", "specific_force_bw_90deg_hz")):
                va, vb = p[a], p[b]
                if (va is None) != (vb is None) or (va is not None and
                                                    abs(va - vb) > 1e-3 * abs(va)):
                    same = False
            rows.append([number(p["x"] * 1e3), "yes" if p["stable"] else "NO",
                         _gm(lu["gain_margin"]), _num(lu["phase_margin"], 3),
                         _num(lu["modulus_margin"], 4), _num(lu["peak_S"], 3),
                         _num(lu["crossover_hz"]), _num(p["position_bw_3db_hz"]),
                         _num(p["position_bw_90deg_hz"])])
    cols = [Column("x", "mm", align="right"), Column("stable"),
            Column("GM", "1", align="right"), Column("PM", "deg", align="right"),
            Column("min|1+L|", "1", align="right"), Column("|S| peak", "1", align="right"),
            Column(Markup("f#sub[c]"), "Hz", align="right"),
            Column("x: −3 dB", "Hz", align="right"), Column("x: −90°", "Hz", align="right")]
    return table(cols, rows, caption="Control strategies at piston positions across the stroke: "
                 "margins of the loop broken at the valve command and position bandwidths",
                 name="tab:control-strategies", groups=groups,
                 short="Control strategies: margins and bandwidths"), same


def _mid(data: dict, name: str) -> dict:
    """The strategy ``name``'s analysis at the middle position of the comparison."""
    st = next(s for s in data["strategies"] if s["name"] == name)
    return st["positions"][len(st["positions"]) // 2]


def cascade_dip(dae, strats, names) -> dict:
    """The plain cascade's low-frequency model
    (:func:`~hydrodesign.control.strategies.cascade_dip`: the damper β = (A/(g_v K) + b)/M
    between the outer loop and the load) on the compared cascade at mid-stroke: a dip of depth
    K_v/(K_v + β) at √K_p. Returns β [1/s], K_p, K_v, the dip [dB] and the −3 dB frequency of
    the model [Hz]."""
    from ...control.compare import OUTER_HZ
    from ...control.loops import bandwidth_3db, freq_grid
    from ...control.plant import plant_cases, stroke_positions
    from ...control.strategies import cascade_dip as dip_model
    from ...control.strategies import outer_loop_gains, velocity_gain

    st = next(s for s in strats if s.name == "cascade")
    M, A, b = (dae.parameter_value(f"{names.actuator}.{n}") for n in ("M", "area_1", "b"))
    mid = plant_cases(dae, stroke_positions(dae, 5, names=names)[2:3], names=names)[0]
    g_v = velocity_gain(mid, names)
    K = float(np.asarray(st.dp_loop.D).ravel()[0])
    Kp, Kv = outer_loop_gains(OUTER_HZ)
    w = freq_grid(0.05, 3000.0, 1500)
    beta, T = dip_model(M, A, b, g_v, K, Kp, Kv, w)
    return {"beta": beta, "Kp": Kp, "Kv": Kv, "corner_hz": OUTER_HZ, "g_v": g_v, "K": K,
            "dip_db": 20 * np.log10(Kv / (Kv + beta)),
            "bw_3db_hz": bandwidth_3db(w, T, 1.0) / (2 * np.pi)}


def _cascade_paragraph(dip: dict, data: dict) -> Markup:
    """Why the plain cascade's −3 dB bandwidth lies far below its outer-loop corner."""
    plain, ff = _mid(data, "cascade"), _mid(data, "cascade-ff")
    return paragraph(Markup(
        f"The plain cascade's position bandwidth of {_num(plain['position_bw_3db_hz'], 3)} Hz "
        f"(−3 dB, {ref('tab:control-strategies')}) follows from the strategy, not from the "
        f"analysis: without velocity feedforward the flow A·v that the moving piston draws "
        f"through the valve (flow gain g#sub[v] = {number(dip['g_v'], 3)} m/s per unit "
        f"command) can only come from a ΔP error of the ΔP loop (the compared cascades' "
        f"proportional ΔP gain K = {number(dip['K'] * 1e5, 3)} bar#super[−1]), "
        f"ΔP = ΔP#sub[ref] − v/(g#sub[v] K). "
        f"That is a damper β = (A/(g#sub[v] K) + b)/M = {number(dip['beta'], 3)} s#super[−1] "
        f"between the outer loop (K#sub[p] = ω#sub[0]#super[2], K#sub[v] = 1.4 ω#sub[0], "
        f"ω#sub[0] = 2π·{number(dip['corner_hz'])} Hz) and the load, so that "
        f"x/x#sub[ref] = (s#super[2] + K#sub[v] s + K#sub[p])/(s#super[2] + (K#sub[v] + β) s "
        f"+ K#sub[p]): a dip of depth K#sub[v]/(K#sub[v] + β) = {number(dip['dip_db'], 3)} dB "
        f"at √K#sub[p] whose −3 dB edge is at {number(dip['bw_3db_hz'], 3)} Hz. The response "
        f"recovers above the dip, where the acceleration feedforward M·a#sub[ref]/A acts, so "
        f"its phase lag reaches 90° only at {_num(plain['position_bw_90deg_hz'], 3)} Hz. "
        f"Velocity feedforward u#sub[ff] = v#sub[ref]/g#sub[v] supplies that flow and removes "
        f"the dip: the cascade with it reaches {_num(ff['position_bw_3db_hz'], 3)} Hz "
        f"(−3 dB) and {_num(ff['position_bw_90deg_hz'], 3)} Hz (−90°) at mid-stroke."))


def _dp_figure(ctx: ReportContext, design, cases, names) -> Figure:
    """|L|, ∠L and |S| of the robust and the best proportional ΔP loop for every plant."""
    import casadi as ca
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ...control.dp_loop import plant_frfs
    from ...control.loops import freq_grid

    w = freq_grid(1.0, 3000.0, 1200)
    f = w / (2 * np.pi)
    Pw = plant_frfs(cases, w, names)
    cr, ci = design.structure.frf(design.params, ca.DM(w))
    Cw = np.array(cr).ravel() + 1j * np.array(ci).ravel()
    with plt.rc_context(_STYLE):
        fig, (ax_m, ax_p, ax_s) = plt.subplots(3, 1, sharex=True, figsize=(6.3, 5.6),
                                               gridspec_kw={"hspace": 0.1})
        for k, (C, lab) in enumerate(((design.K_proportional * np.ones_like(Cw),
                                       "best proportional K"), (Cw, "robust C(s)"))):
            for i, P in enumerate(Pw):
                L = C * P
                kw = {"color": COLOURS[k], "linestyle": STYLES[k], "linewidth": 0.9,
                      "label": lab if i == 0 else None}
                ax_m.semilogx(f, 20 * np.log10(np.abs(L)), **kw)
                ph = np.degrees(np.unwrap(np.angle(L)))
                ph -= 360.0 * np.round(ph[0] / 360.0)
                ax_p.semilogx(f, ph, **kw)
                ax_s.semilogx(f, -20 * np.log10(np.abs(1 + L)), **kw)
        ax_s.axhline(20 * np.log10(MAX_S), color="0.3", linestyle=":", linewidth=0.9,
                     label=f"$|S| = {MAX_S:g}$")
        ax_m.axhline(0.0, color="0.3", linewidth=0.6)
        ax_m.set_ylabel("$|L|$ [dB]")
        ax_p.set_ylabel(r"$\angle L$ [deg]")
        ax_s.set_ylabel("$|S|$ [dB]")
        ax_s.set_xlabel("frequency [Hz]")
        for ax in (ax_m, ax_p, ax_s):
            ax.grid(True, which="major", alpha=0.45)
            ax.grid(True, which="minor", alpha=0.15)
            ax.set_xlim(f[0], f[-1])
        ax_m.legend(loc="best", frameon=True, framealpha=0.9, edgecolor="0.8")
        ax_s.legend(loc="lower left", frameon=True, framealpha=0.9, edgecolor="0.8")
        fig.align_ylabels((ax_m, ax_p, ax_s))
        path = ctx.figure_path("control_dp_loop")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="svg", bbox_inches="tight", metadata={"Date": None})
        plt.close(fig)
    return Figure(path, Markup(
        "Loop gain L = C·P and sensitivity S = 1/(1 + L) of the ΔP loop for every plant of the "
        "set (positions × valve bandwidth): best proportional gain and robust fixed-structure "
        "controller"), "fig:control-dp", short="ΔP loop: loop gain and sensitivity")


def _tracking(ctx: ReportContext, system, strats, case, names) -> tuple[list, Figure | None]:
    """Non-linear tracking of :data:`REFERENCE` by every strategy from ``case``."""
    import casadi as ca
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ...control.strategies import track
    from ...control.task import MinimumJerkStep

    ref_ = MinimumJerkStep(*REFERENCE)
    t = np.linspace(0.0, T_END, 1501)
    fns = ref_.functions(case.x)
    tt = ca.SX.sym("t")
    xr = np.array(ca.Function("xr", [tt], [fns["x_ref"](tt)])(t[None, :])).ravel()
    rows, runs = [], []
    for st in strats:
        try:
            out = track(system, st, case, ref_, t, names)
        except Exception as err:  # noqa: BLE001 - an unstable loop may stop the integrator
            rows.append((st.name, None, None, str(err).splitlines()[0][:120]))
            continue
        rows.append((st.name, out["rms_error"], out["max_error"], ""))
        runs.append((st.name, out["result"].t, out["result"][names.x]))
    if not runs:
        return rows, None
    with plt.rc_context(_STYLE):
        fig, (ax_x, ax_e) = plt.subplots(2, 1, sharex=True, figsize=(6.3, 4.4),
                                         gridspec_kw={"height_ratios": (3, 2), "hspace": 0.08})
        ax_x.plot(t, 1e3 * (xr - case.x), color="0.2", linewidth=1.6, label="reference")
        for k, (name, tr, x) in enumerate(runs):
            kw = {"color": COLOURS[k % len(COLOURS)], "linestyle": STYLES[k % len(STYLES)],
                  "linewidth": 1.0}
            ax_x.plot(tr, 1e3 * (x - case.x), label=name, **kw)
            ax_e.plot(tr, 1e3 * (x - np.interp(tr, t, xr)), **kw)
        ax_x.set_ylabel("$x - x_0$ [mm]")
        ax_e.set_ylabel("error $x - x_{ref}$ [mm]")
        ax_e.set_xlabel("time [s]")
        for ax in (ax_x, ax_e):
            ax.grid(True, alpha=0.45)
            ax.set_xlim(t[0], t[-1])
        ax_x.legend(loc="lower right", frameon=True, framealpha=0.9, edgecolor="0.8",
                    fontsize=7)
        fig.align_ylabels((ax_x, ax_e))
        path = ctx.figure_path("control_tracking")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="svg", bbox_inches="tight", metadata={"Date": None})
        plt.close(fig)
    fig_ = Figure(path, Markup(
        f"Non-linear tracking of a {REFERENCE[0] * 1e3:g} mm minimum-jerk step in "
        f"{REFERENCE[1]:g} s from x#sub[0] = {case.x * 1e3:.4g} mm by every strategy (valve "
        f"saturation on): piston travel and position error"),
        "fig:control-tracking", short="Tracking of a minimum-jerk step")
    return rows, fig_


def control_design(ctx: ReportContext) -> ChapterContent:
    """Strategy comparison, critical and robust ΔP loop, tracking (module docstring).

    A model on which the design is numerically impossible (e.g. a valve without dynamics, so
    the ΔP loop has no critical gain) gets one paragraph saying why instead of the analysis.
    """
    try:
        return _control_design(ctx)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as err:
        return ChapterContent(TITLE, paragraph(Markup(
            "The control design could not be computed for this model: "
            + esc(f"{type(err).__name__}: {err}") + ".")))


def _control_design(ctx: ReportContext) -> ChapterContent:
    from ...control.compare import compare, strategies
    from ...control.dp_loop import (
        critical_gain,
        dp_plant,
        loop_stable,
        plant_frfs,
        proportional,
        robust_dp_loop,
    )
    from ...control.loops import freq_grid, loop_metrics
    from ...control.plant import NAMES, plant_cases, stroke_positions

    names = NAMES
    dae = ctx.dae
    missing = [n for n in (*names.inputs, *names.outputs, f"{names.actuator}.M",
                           f"{names.actuator}.area_1", f"{names.actuator}.b",
                           f"{names.actuator}.stroke")
               if not _has(dae, n)]
    if missing:
        return ChapterContent(TITLE, paragraph(Markup(
            "The control design needs the signals and parameters "
            + ", ".join(code(n) for n in missing) + " of the standard valve–actuator model, "
            "which this model does not have, so there is no control design.")))
    body: list[str] = []
    figures: list[Figure] = []

    # ---- strategy comparison ---------------------------------------------------------------
    ctx.note("control: strategy comparison (linear)")
    data = compare(ctx.system, names, n_positions=N_POSITIONS, simulate=False)
    tab, same = _strategy_table(data)
    body.append(paragraph(Markup(
        f"The strategies of PHYSICS.md §6 are designed on the linearised model at mid-stroke "
        f"(the LMI gains over the stroke and ±30 % load) and analysed on the exact linear "
        f"models at {len(data['positions'])} piston positions ({ref('tab:control-strategies')}). "
        f"The margins are those of the loop broken at the valve command: gain margin GM, phase "
        f"margin PM at the highest gain crossover f#sub[c], modulus margin min|1 + L| = "
        f"1/‖S‖#sub[∞] (Skogestad & Postlethwaite §2.4). The bandwidths are those of "
        f"x/x#sub[ref] (−3 dB and −90° phase lag); "
        + ("the specific-force bandwidths of a/a#sub[ref] are the same at every position. "
           if same else "the specific-force bandwidths differ and are in the JSON of "
           f"{code('hydrodesign control compare')}. ")
        + f"The cascades here use the largest proportional ΔP gain with ‖S‖ ≤ 2 and ‖T‖ ≤ 2 "
          f"over the stroke ({code('compare.dp_gain')}). This "
          f"table is linear analysis only; the non-linear tracking of the four standard "
          f"references is left to {code('hydrodesign control compare')} (it would take most of "
          f"a minute), and the report simulates one reference below.")))
    body.append(tab)
    unstable = [st["name"] for st in data["strategies"]
                if not all(p["stable"] for p in st["positions"])]
    body.append(paragraph(Markup(
        ("Unstable at one or more positions (the margins of an unstable loop do not measure "
         "robustness): " + ", ".join(code(n) for n in unstable) + ".") if unstable else
        "Every strategy is stable at every position analysed.")))
    strats, _ = strategies(ctx.system, names)
    dip = cascade_dip(dae, strats, names)
    body.append(_cascade_paragraph(dip, data))

    # ---- ΔP loop -------------------------------------------------------------------------------
    body.append(heading("The ΔP loop", name="sec:dp-loop"))
    ctx.note("control: critical gain and robust ΔP loop (Ipopt)")
    tol = VALVE_TOLERANCE
    cases = plant_cases(dae, stroke_positions(dae, N_POSITIONS, names=names),
                        valve_scales=(1 - tol, 1 + tol), names=names)
    design = robust_dp_loop(cases, max_S=MAX_S, names=names)
    wa = freq_grid(0.05, 5000.0, 1500)
    Pw = plant_frfs(cases, wa, names)
    K0 = design.K_proportional
    rows = []
    k_crit = []
    for c, P, m in zip(cases, Pw, design.metrics, strict=True):
        kc = critical_gain(c, names)
        k_crit.append(kc)
        mp = loop_metrics(K0 * P, wa, loop_stable(c, proportional(K0), names)).as_dict()
        rows.append([number(c.x * 1e3), number(c.valve_scale, 3), number(kc * 1e5, 4),
                     _num(mp["crossover_hz"]), _num(mp["peak_S"], 3),
                     _num(m["crossover_hz"]), _num(m["peak_S"], 3), _gm(m["gain_margin"]),
                     _num(m["phase_margin"], 3), "yes" if m["stable"] else "NO"])
    nstates = dp_plant(cases[0], names).nstates
    body.append(paragraph(Markup(
        f"The ΔP loop u = C(s)(ΔP#sub[ref] − ΔP) is closed around the linearised plant "
        f"ΔP/u ({nstates} states) at {N_POSITIONS} positions with the valve bandwidth "
        f"scaled by {1 - tol:g} and {1 + tol:g} ({len(cases)} plants). Proportional feedback "
        f"C = K loses stability at the critical gain K#sub[crit] (bisection on the spectral "
        f"abscissa of the exact closed loop); the lowest over the set is "
        f"{number(min(k_crit) * 1e5)} bar#super[−1] of valve command. The best proportional "
        f"gain with ‖S‖#sub[∞] ≤ {MAX_S:g} on every plant is K = {number(K0 * 1e5)} "
        f"bar#super[−1], a worst-case ΔP bandwidth (highest gain crossover) of "
        f"{number(design.bandwidth_proportional_hz)} Hz. The robust fixed-structure controller "
        f"(gain, lead/lag, low-pass, notch; bandwidth maximised by Ipopt subject to |S| ≤ "
        f"{MAX_S:g} and |T| ≤ 2 on every plant, {code('control.dp_loop')}) reaches "
        f"{number(design.bandwidth_hz)} Hz, "
        f"{number(design.bandwidth_hz / design.bandwidth_proportional_hz, 3)} times the "
        f"proportional one; closed loop stable on every plant: "
        f"{'yes' if design.stable else 'NO'}; Ipopt: {code(design.status)} "
        f"({ref('tab:control-dp')}, {ref('fig:control-dp')}). This is the thesis's point "
        f"(PHYSICS.md §6): a model-based dynamic ΔP controller passes the valve and line "
        f"dynamics that limit a proportional gain.")))
    body.append(table(
        [Column("x", "mm", align="right"), Column("valve ×", "1", align="right"),
         Column(Markup("K#sub[crit]"), "1/bar", align="right"),
         Column(Markup("K: f#sub[c]"), "Hz", align="right"),
         Column("K: |S| peak", "1", align="right"),
         Column(Markup("C(s): f#sub[c]"), "Hz", align="right"),
         Column("C(s): |S| peak", "1", align="right"), Column("C(s): GM", "1", align="right"),
         Column("C(s): PM", "deg", align="right"), Column("stable")], rows,
        caption=Markup(f"ΔP loop per plant: critical proportional gain, best proportional "
                       f"gain K = {number(K0 * 1e5)} bar#super[−1] and robust controller C(s)"),
        name="tab:control-dp", short="ΔP loop: critical gain, proportional and robust"))
    f90 = _valve_f90(dae, names)
    if f90 is not None:
        body.append(paragraph(Markup(
            f"The valve's bandwidth, the frequency at which its spool position lags the command "
            f"by 90° (linearised at mid-stroke, {code('control.plant.valve_f90_hz')}), is "
            f"{number(f90)} Hz; the plant set scales the valve dynamics by {1 - tol:g} and "
            f"{1 + tol:g} about it.")))
        ctx.key_finding("valve bandwidth (−90° of the spool position per command)",
                        number(f90), "Hz", "sec:dp-loop",
                        Markup(f"the ΔP loop's plant set covers {number((1 - tol) * f90)} … "
                               f"{number((1 + tol) * f90)} Hz"))
    margins = [1.0 / m["peak_S"] for m in design.metrics]
    gms = [m["gain_margin"] for m in design.metrics if m["gain_margin"] is not None]
    pms = [m["phase_margin"] for m in design.metrics if m["phase_margin"] is not None]
    ctx.key_finding(
        "ΔP-loop bandwidth (robust fixed-structure controller, worst plant)",
        number(design.bandwidth_hz, 3), "Hz", "sec:dp-loop", Markup(
            f"{number(design.bandwidth_hz / design.bandwidth_proportional_hz, 3)} × the best "
            f"proportional gain's {number(design.bandwidth_proportional_hz, 3)} Hz; worst "
            f"modulus margin {number(min(margins), 3)}"
            + (f", gain margin {number(min(gms), 3)}" if gms else "")
            + (f", phase margin {number(min(pms), 3)}°" if pms else "")
            + f"; stable on every plant: {'yes' if design.stable else 'NO'}"))
    ff = _mid(data, "cascade-ff")
    ctx.key_finding(
        Markup("position bandwidth of the cascade ΔP control with velocity feedforward "
               "(−3 dB; −90°), mid-stroke"),
        Markup(f"{_num(ff['position_bw_3db_hz'], 3)}; {_num(ff['position_bw_90deg_hz'], 3)}"),
        "Hz", "tab:control-strategies", Markup(
            f"modulus margin {_num(ff['loop_u']['modulus_margin'], 3)}, phase margin "
            f"{_num(ff['loop_u']['phase_margin'], 3)}° at the valve command; the cascade "
            f"without feedforward has {_num(_mid(data, 'cascade')['position_bw_3db_hz'], 3)} "
            f"Hz (−3 dB): the flow the piston draws is a ΔP error, a damper β = "
            f"{number(dip['beta'], 3)} s#super[−1]"))
    prow = []
    for n, v in design.params.items():
        if n.startswith("w_"):
            prow.append([code(n.replace("w_", "f_")), number(v / (2 * np.pi)), "Hz"])
        elif n == "K":
            prow.append([code(n), number(v * 1e5), "1/bar"])
        else:
            prow.append([code(n), number(v, 3), "–"])
    body.append(table([Column("parameter"), Column("value", align="right"), Column("unit")],
                      prow, caption="Parameters of the robust ΔP controller (frequencies "
                      "f = ω/2π)", name="tab:control-dp-params"))
    fig = _dp_figure(ctx, design, cases, names)
    figures.append(fig)
    body.append(figure(ctx.relative(fig.path), fig.caption, fig.name, short=fig.short))

    # ---- tracking ------------------------------------------------------------------------------
    body.append(heading("Tracking"))
    ctx.note("control: non-linear tracking of one step")
    x_mid = stroke_positions(dae, N_POSITIONS, names=names)[N_POSITIONS // 2]
    mid = plant_cases(dae, [x_mid], names=names)[0]
    trk, tfig = _tracking(ctx, ctx.system, strats, mid, names)
    if tfig is not None:
        figures.append(tfig)
        body.append(paragraph(Markup(
            f"{ref('fig:control-tracking')} and {ref('tab:control-tracking')} show the "
            f"non-linear closed loop (the full model with valve saturation) following one "
            f"reference, a {REFERENCE[0] * 1e3:g} mm minimum-jerk step in {REFERENCE[1]:g} s "
            f"(Flash & Hogan 1985) from mid-stroke. Only this reference is simulated, to keep "
            f"the report fast.")))
        body.append(figure(ctx.relative(tfig.path), tfig.caption, tfig.name, short=tfig.short))
    body.append(table(
        [Column("strategy"), Column("RMS error", "mm", align="right"),
         Column("peak error", "mm", align="right"), Column("note", width="1fr")],
        [[code(n), _num(None if r is None else r * 1e3), _num(None if m is None else m * 1e3),
          esc(note)] for n, r, m, note in trk],
        caption="Position error while tracking the minimum-jerk step (non-linear simulation)",
        name="tab:control-tracking", short="Tracking errors"))
    ctx.cache["control"] = {"compare": data, "dp_design": design, "critical_gains": k_crit,
                            "tracking": trk, "valve_f90_hz": f90, "cascade_dip": dip}
    return ChapterContent(TITLE, "".join(body), figures)


def _valve_f90(dae, names) -> float | None:
    """The valve's −90° frequency [Hz] (:func:`~hydrodesign.control.plant.valve_f90_hz`), or
    None for a valve without a spool-position output."""
    from ...control.plant import valve_f90_hz

    if not _has(dae, f"{names.valve}.spool"):
        return None
    return valve_f90_hz(dae, names.valve)


def _has(dae, name: str) -> bool:
    try:
        dae.expr(name)
    except Exception:  # noqa: BLE001 - any failure means the name is not in the model
        return False
    return True


__all__ = ["control_design"]

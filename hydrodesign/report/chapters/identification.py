"""Identification chapter: the grey-box fit of the model to a measurement campaign, the
cross-validation on held-out runs and the reconstructed physical parameters (PHYSICS.md §5).

Needs a campaign: ``ctx.cache["campaign"]`` (a :class:`~hydrodesign.identification.data.Campaign`)
and the model text ``ctx.cache["campaign_model_text"]`` (default: the nominal model of the
campaign's ``[rig]``, :func:`~hydrodesign.identification.rig_model.model_from_campaign`).
A result already computed may be passed as ``ctx.cache["identification"]`` (an
:class:`~hydrodesign.identification.pipeline.Identification`). Without a campaign the
chapter says so and is otherwise empty.
"""

from __future__ import annotations

from ..content import ChapterContent, Figure, ReportContext
from ..markup import Column, Markup, code, esc, figure, paragraph, table

TITLE = "Identification"


def identification(ctx: ReportContext) -> ChapterContent:
    """Fitted parameters with uncertainty, per-run fit residuals, fit plots, NRMSE of the
    cross-validation with overlay plots, the model SIDF's errors per run and signal (periodic
    response),
    reconstruction of E, M and the leakage coefficient."""
    campaign = ctx.cache.get("campaign")
    if campaign is None:
        return ChapterContent(TITLE, paragraph(Markup(
            "No measurement campaign was given, so nothing was identified.")))
    result = ctx.cache.get("identification")
    if result is None:
        from hydrodesign.identification.pipeline import identify

        ctx.notify("identification: fitting and cross-validating")
        ident = identify(campaign, ctx.cache.get("campaign_model_text") or None,
                         where="campaign model")
        ctx.cache["identification"] = ident
    else:
        ident = result
    result = ident.as_dict()
    body: list[str] = []
    figures: list[Figure] = []
    stages = result["fit"]["stages"]
    status = "; ".join(f"{k}: {'converged' if v['converged'] else 'NOT converged'} "
                       f"({code(v['status'])}, {v['iterations']} iterations)"
                       for k, v in stages.items())
    orbit = stages.get("actuator", {}).get("orbit")
    orbit_text = "" if orbit is None else (
        f", the actuator on the model's periodic orbits with the chamber pressures among its "
        f"outputs: {orbit['passes']} passes, each a quasi-linear NLP given the orbits' values "
        f"and slopes, "
        + ("converged" if orbit["converged"] else "NOT converged"))
    body.append(paragraph(Markup(
        f"Campaign {code(campaign.name)}: the physical parameters of the model were fitted to "
        f"the SIDF of the runs {', '.join(str(code(r)) for r in result['fit_runs'])} in the "
        f"frequency domain (log-complex error weighed by the SIDF noise, Ipopt with exact "
        f"CasADi derivatives; valve first, then the actuator{orbit_text}). Solver: {status}. "
        f"Uncertainties are one standard deviation from the Jacobian at the optimum.")))
    rows = [[code(k), f"{result['start'][k]:.5g}", f"{v:.5g}",
             f"{result['uncertainty'][k]:.3g}",
             f"{100 * (v / result['start'][k] - 1):+.1f}"]
            for k, v in result["params"].items()]
    body.append(table([Column("Parameter"), Column("Start", align="right"),
                       Column("Fitted", align="right"), Column("σ", align="right"),
                       Column("Change", "%", align="right")], rows,
                      "Fitted parameters (SI units of the model)", "tab:id-params"))
    rows = [[code(run), f"{r['rms']:.3g}", f"{r['max_db']:.2f}", f"{r['max_deg']:.1f}",
             str(r["points"])] for run, r in result["fit"]["runs"].items()]
    body.append(table([Column("Run"), Column("RMS (weighted)", align="right"),
                       Column("max |error|", "dB", align="right"),
                       Column("max |error|", "deg", align="right"),
                       Column("Points", align="right")], rows,
                      "Fit residuals per run", "tab:id-fit"))
    for label, res in ident.stages:
        path = ctx.figure_path(f"id_fit_{label}", ".png")
        res.plot(str(path))
        figures.append(Figure(path, Markup(f"Measured SIDF (markers, ±1σ) and fitted model "
                                           f"(lines), {esc(label)} stage"),
                              f"fig:id-fit-{label}", short=f"SIDF fit, {label}"))
    val = result.get("validation", {})
    if val:
        signals = list(dict.fromkeys(s for row in val.values() for s in row))
        rows = [[code(run)] + [f"{100 * row[s]:.1f}" if s in row else "–" for s in signals]
                for run, row in val.items()]
        body.append(paragraph(
            "Cross-validation: the fitted non-linear model simulated with each held-out run's "
            "measured excitation and its position controller; NRMSE = ‖y_sim − y‖ / ‖y − ȳ‖."))
        body.append(table([Column("Run")] + [Column(s, "%", align="right") for s in signals],
                          rows, "Cross-validation NRMSE per run and signal", "tab:id-val"))
        for run, v in ident.validations.items():
            if v.measured.excitation != "step":
                continue
            stem = run.rsplit("/", 1)[-1].split(".")[0]
            path = ctx.figure_path(f"id_val_{stem}", ".png")
            v.plot(str(path))
            figures.append(Figure(path, Markup(f"Measured and simulated signals, {code(run)}"),
                                  f"fig:id-val-{stem}", short=f"Validation {stem}"))
    frf = result.get("frf_check", {})
    if frf:
        body.append(paragraph(
            "The fitted model's describing functions from its periodic steady state: for "
            "every segment of every stepped-sine run, fitted or held out, the periodic "
            "orbit of the non-linear model under the segment's sine and the run's "
            "controller (single shooting: Newton on the period map, the monodromy matrix "
            "from the variational equations), "
            "against the measured SIDF; the largest errors up to 100 Hz over the points "
            "whose measured noise allows a check (relative noise ≤ 5 %). This judges the "
            "model where the fit's own describing function is approximate (a saturating "
            "pilot, a large motion), without the ringing that a position loop near its "
            "margin carries from one segment into the next."))
        rows = [[code(run), code(sig), f"{r['max_db']:.2f}",
                 "–" if r["at_db_hz"] is None else f"{r['at_db_hz']:.3g}",
                 f"{r['max_deg']:.1f}",
                 "–" if r["at_deg_hz"] is None else f"{r['at_deg_hz']:.3g}",
                 f"{r['points']} ({r['noisy']}, {r.get('failed', 0)})"]
                for run, rows_ in frf.items() for sig, r in rows_.items()]
        body.append(table([Column("Run"), Column("Signal"),
                           Column("max |error|", "dB", align="right"),
                           Column("at", "Hz", align="right"),
                           Column("max |error|", "deg", align="right"),
                           Column("at", "Hz", align="right"),
                           Column("Points (noisy, no orbit)", align="right")], rows,
                          "Model SIDF (periodic response) against the measured, per run and "
                          "signal",
                          "tab:id-frf"))
    rec = result.get("reconstruction")
    if rec:
        rows = [["ω#sub[h]/2π", "Hz", f"{rec['f_h']:.4g}"],
                ["E#sub[eff] (known A, M, V)", "Pa", f"{rec['E_eff']:.4g}"],
                ["M#sub[eff] (known E, A, V)", "kg", f"{rec['M_eff']:.4g}"],
                ["C#sub[l,eff] (common-mode decay)", "m³/(s Pa)", f"{rec['C_lb_eff']:.3g}"]]
        body.append(table([Column("Quantity"), Column("Unit"), Column("Value", align="right")],
                          [[Markup(r[0]), r[1], r[2]] for r in rows],
                          f"Physical parameters reconstructed at x = {rec['position']:.3g} m",
                          "tab:id-rec"))
    for fig in figures:
        body.append(figure(ctx.relative(fig.path), fig.caption, fig.name, short=fig.short))
    return ChapterContent(TITLE, "".join(body), figures)

"""``hydrodesign identify CAMPAIGN [--model MODEL] [--json FILE] [--out FITTED.toml]``.

Grey-box identification of a campaign (:mod:`hydrodesign.identification.fit`): SIDF of the
stepped-sine runs, then the fit in two stages as the thesis does (PHYSICS.md §5): the valve
parameters on the valve-alone runs, then the actuator parameters (and the valve's flow gain) on
the actuator runs, the valve fixed. Then cross-validation
(:mod:`hydrodesign.identification.validate`) of the fitted non-linear model on the runs not
used for fitting, and the physical reconstruction
(:mod:`hydrodesign.identification.reconstruct`).

Stage one fits the pilot sections, the main-loop gain, the pilot flow gain that fades with the
opening (``valve.r_pg``, ``valve.y_pg``, effect ``pilot_flow_gain`` of the nominal model) and
the pilot-flow limit (``valve.v_m_max``), both through their describing function at the measured
spool amplitude, to every valve-alone run (:mod:`hydrodesign.identification.valve_stage`: the
valve on the small runs first); stage two the flow gain, bulk modulus, mass, friction,
bearing leakage and the spool's radial clearance (``valve.c_rm``) to the actuator runs and to
the rest values of the step runs (chamber pressures and holding command,
:func:`~hydrodesign.identification.fit.static_points`).

Runs used for fitting (default): every valve-alone stepped-sine run, and the actuator
stepped-sine runs at the most frequent piston position except the one with the largest
excitation; every other run
(steps, other positions, the largest amplitudes) is held out for cross-validation. ``--fit-runs``
overrides (file names as in ``campaign.toml``).

JSON: ``params`` (qualified name → SI value), ``uncertainty`` (standard deviations, SI: the
larger of the local and the HAC sandwich's, :mod:`~hydrodesign.identification.uncertainty`,
checked on the cost's profile in the actuator stage, :meth:`~.fit.GreyBoxFit.with_profile`),
``fit`` (per run: weighted RMS residual, largest dB / degree error, points; per stage:
converged, status, ``uncertainty_local``, ``profile``: ρ at θ̂ ∓ 2σ), ``validation`` (per held-
out run and signal: NRMSE), ``cycles`` (per step run that limit-cycles and signal:
``frequency_hz`` and ``amplitude``, [rig, model],
:func:`~hydrodesign.identification.validate.sustained_oscillation`), ``frf_check`` (per
stepped-sine run, fitted or held out, and output: the largest dB and degree errors up to 100 Hz
of the fitted model's describing function, from its periodic steady state at each segment
(:mod:`~hydrodesign.identification.periodic`), against the measured SIDF, and the points
checked, noisy and without an orbit, :func:`~hydrodesign.identification.validate.frf_check`),
``reconstruction``, ``internal_leakage`` (``stated``, ``nominal``, ``identified``: the valve's
leakage with the spool centred and the ports blocked, m³/s,
:func:`~hydrodesign.identification.reconstruct.valve_internal_leakage`).
``--out`` writes the model file with the fitted values (sources say "identified from ...").
A stage that does not converge is reported (``converged = false``, exit status 1).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter
from collections.abc import Callable

from ..cli import count
from ..errors import InputError
from ..io import write_text

#: The most passes of the orbit fit a user may ask for (each is an NLP solve and a periodic
#: orbit per fitted segment; the default fit settles within ten).
MAX_ORBIT_PASSES = 100

VALVE_PARAMETERS = ("valve.f_p1", "valve.zeta_p1", "valve.f_p2", "valve.zeta_p2", "valve.K_i",
                    "valve.v_m_max", "valve.r_pg", "valve.y_pg")
ACTUATOR_PARAMETERS = ("valve.h_m", "actuator.E", "actuator.M", "actuator.b", "actuator.C_lb",
                       "valve.c_rm", "valve.G_m", "actuator.C_li")


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("identify", parents=[parents["common"]],
                              help="grey-box fit of a model to a campaign, cross-validation")
    p.add_argument("campaign", metavar="CAMPAIGN", help="campaign folder or campaign.toml")
    p.add_argument("--model", metavar="MODEL",
                   help="model file to fit (default: the nominal model of the campaign's [rig])")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument("--out", metavar="FITTED.toml", help="write the fitted model file")
    p.add_argument("--fit-runs", nargs="+", metavar="RUN", help="run files used for fitting")
    p.add_argument("--png", metavar="PREFIX", help="write PREFIX_fit.png and one "
                   "PREFIX_<run>.png overlay per validated run")
    p.add_argument("--no-validation", action="store_true", help="skip cross-validation")
    p.add_argument("--orbit-passes", type=count(0, MAX_ORBIT_PASSES), metavar="N", default=None,
                   help="passes of the actuator fit on the model's periodic orbits, at most "
                   "(default 10; 0: the quasi-linear fit alone, without the chamber "
                   "pressures)")
    p.set_defaults(func=cmd_identify)


def default_fit_runs(campaign) -> list[str]:
    """Every valve-alone stepped-sine run (the largest amplitudes carry the pilot-flow limit)
    and the actuator stepped-sine runs at the most frequent piston position except the one
    with the largest excitation (held out with every other run)."""
    def size(r) -> float:
        return max((s.amplitude for s in r.segments), default=r.amplitude or 0.0)

    out: list[str] = []
    for setup in ("valve", "actuator"):
        runs = campaign.runs_of(setup, "stepped-sine")
        if setup == "actuator" and runs:
            pos = Counter(round(r.piston_position or 0.0, 4) for r in runs).most_common(1)[0][0]
            runs = [r for r in runs if round(r.piston_position or 0.0, 4) == pos]
        if setup == "actuator" and len(runs) > 1:
            runs.remove(max(runs, key=size))
        out += [r.file for r in runs]
    return out


def identify(campaign, model_text: str, where: str, fit_runs: list[str] | None = None,
             validation: bool = True, progress: Callable[[str], None] | None = None,
             orbit_passes: int | None = None) -> dict:
    """The whole procedure; returns the JSON-able result and keeps the objects under
    ``"_objects"`` (fits, validations, fitted DAE). ``progress(message)`` is told each step
    (the fits, the cross-validation, each run's model SIDF).

    The actuator stage is fitted on the model's periodic orbits
    (:mod:`~hydrodesign.identification.orbit_fit`: the quasi-linear fit, then passes of its
    correction to the orbits, at most ``orbit_passes``, default ``ORBIT_PASSES``), with the
    chamber pressures p_1, p_2 among its outputs; ``orbit_passes=0``: the quasi-linear fit
    alone, without them (its describing function of the chambers' common mode is off where
    the spool swings through its null region)."""
    def say(message: str) -> None:
        if progress is not None:
            progress(message)

    from ..identification import orbit_fit as of
    from ..identification.fit import GreyBoxFit, fit_points, static_points
    from ..identification.reconstruct import reconstruct
    from ..identification.sidf import estimate_sidf
    from ..identification.validate import cross_validate, frf_check, model_frf
    from ..identification.valve_stage import fit_valve_stage
    from ..modelfile import loads_model

    system, info = loads_model(model_text, where)
    dae = info.dae
    assert dae is not None
    known = {r.file for r in campaign.runs}
    runs = list(fit_runs) if fit_runs else default_fit_runs(campaign)
    for r in runs:
        if r not in known:
            raise InputError(f"--fit-runs: {r!r} is not a run of the campaign "
                             f"({', '.join(sorted(known))})")
    table = estimate_sidf(campaign)
    by_file = {r.file: r for r in campaign.runs}
    stages = []
    current = dae
    params: dict[str, float] = {}
    unc: dict[str, float] = {}
    fit_rows: dict[str, dict] = {}
    orbit: dict[str, dict] = {}
    passes = of.ORBIT_PASSES if orbit_passes is None else int(orbit_passes)
    for label, setup, names in (("valve", "valve", VALVE_PARAMETERS),
                                ("actuator", "actuator", ACTUATOR_PARAMETERS)):
        chosen = [r for r in runs if by_file[r].setup == setup]
        names = [n for n in names if n in current.parameter_names and current.uses(n)]
        if not chosen or not names:
            continue
        on_orbits = setup == "actuator" and passes > 0
        pts = (fit_points(campaign, table, runs=chosen, outputs={setup: of.ORBIT_OUTPUTS},
                          distortion_max=of.ORBIT_DISTORTION_MAX) if on_orbits
               else fit_points(campaign, table, runs=chosen))
        if not pts:
            continue
        say(f"{label} fit: {len(pts)} SIDF points")
        # the rest values of the step runs (chamber pressures, holding command) carry the
        # valve's null leakage and the bearing leakage (module fit, StaticPoint)
        statics = static_points(campaign) if setup == "actuator" else []
        if setup == "valve":
            # the valve first on the small runs, then with the pilot-flow limit over
            # its wide range (identification.valve_stage; from the pre-fit's start only, as
            # this command's example-campaign fits were measured)
            res, _, current = fit_valve_stage(current, pts, names, model_start=False,
                                              bounds_about="start")
        else:
            fit = GreyBoxFit(current, pts, names, statics=statics)
            # on the orbits: the quasi-linear optimum in the NLP the orbit passes correct
            res = fit.solve(correction=fit.no_correction() if on_orbits else None)
            if not on_orbits:
                res = fit.with_profile(res)
            if on_orbits and res.converged:
                say(f"{label} fit: quasi-linear optimum; now on the periodic "
                    f"orbits of {len(chosen)} runs")
                res, log, settled = of.orbit_fit(fit, res, by_file, passes, say)
                orbit[label] = {"passes": len(log), "converged": settled,
                                "step_sigma": [p.step_sigma for p in log],
                                "defect_np": [p.defect for p in log],
                                "no_orbit": [p.no_orbit for p in log]}
        stages.append((label, res))
        params.update(res.params)
        unc.update(res.uncertainty)
        for k, v in res.residuals.items():
            fit_rows[k] = v.as_dict()
        current = current.with_parameters(**res.params)
    if not stages:
        raise InputError(f"{where}: no SIDF points to fit in the runs {runs}")
    out: dict = {
        "campaign": campaign.path or campaign.name, "model": where,
        "fit_runs": runs, "params": params, "uncertainty": unc,
        "start": {k: float(dae.parameter_value(k)) for k in params},
        "fit": {"runs": fit_rows, "stages": {lab: {
            "converged": r.converged, "status": r.status, "iterations": r.iterations,
            "cost": r.cost, "sigma2": r.sigma2, "at_bound": r.at_bound,
            "seconds": r.seconds, "uncertainty_local": r.uncertainty_local,
            "profile": {k: list(v) for k, v in r.profile.items()},
            **({"orbit": orbit[lab]} if lab in orbit else {})}
            for lab, r in stages}},
        "converged": all(r.converged for _, r in stages)
        and all(o["converged"] for o in orbit.values()),
    }
    vals = {}
    if validation:
        held = [r.file for r in campaign.runs if r.file not in runs]
        say(f"cross-validation: simulating {len(held)} held-out runs")
        vals = cross_validate(current, campaign, held)
        out["validation"] = {k: v.nrmse for k, v in vals.items()}
        out["cycles"] = {k: v.cycles_dict() for k, v in vals.items() if v.cycles}
        # every stepped-sine run, fitted or held out: the model's describing function from
        # its periodic steady state per segment against the measured SIDF
        sines = [r for r in campaign.runs if r.excitation == "stepped-sine"]
        out["frf_check"] = {}
        for k, r in enumerate(sines, start=1):
            say(f"model SIDF [{k}/{len(sines)}] {r.file}: periodic orbits of "
                f"{len(r.segments)} segments")
            out["frf_check"][r.file] = frf_check(*model_frf(current, r, campaign.sample_rate))
    out["internal_leakage"] = _internal_leakage(campaign, system, params)
    act = campaign.runs_of("actuator")
    if act and "actuator.E" in current.parameter_names:
        pos = float(act[0].piston_position or 0.5 * current.parameter_value("actuator.stroke"))
        out["reconstruction"] = reconstruct(current, pos, nominal=dae)
    out["_objects"] = {"stages": stages, "validations": vals, "dae": current, "table": table}
    return out


def _internal_leakage(campaign, system, params: dict[str, float]) -> dict | None:
    """The valve's internal leakage as its datasheet states it (spool centred, ports blocked,
    supply to return pressure), of the nominal and of the identified valve, beside the
    campaign's ``valve.internal_leakage`` when it states one [m³/s]; None without a valve
    component named ``valve`` or without the supply facts."""
    from ..identification.reconstruct import valve_internal_leakage

    valve = system.components.get("valve")
    p_s, p_t = (campaign.rig.get(k) for k in ("supply.pressure", "supply.return_pressure"))
    if valve is None or not {"P", "T", "A", "B"} <= set(valve.ports) or \
            not isinstance(p_s, float) or not isinstance(p_t, float):
        return None
    stated = campaign.rig.get("valve.internal_leakage")
    return {"stated": stated if isinstance(stated, float) else None,
            "nominal": valve_internal_leakage(valve, p_s, p_t),
            "identified": valve_internal_leakage(valve, p_s, p_t, params)}


def fitted_model_text(text: str, params: dict[str, float], units: dict[str, str],
                      source: str) -> str:
    """``text`` (a model file) with the parameters ``params`` (qualified names, SI) set to the
    fitted values: the line ``name = ...`` of ``[components.C.parameters]`` is replaced, or
    added under that header."""
    from ..units import format_quantity

    lines = text.splitlines()
    for qname, value in params.items():
        comp, local = qname.split(".", 1)
        entry = (f'{local} = {{ value = "{format_quantity(value, units[qname])}", '
                 f'source = {json.dumps(source)} }}')
        header = f"[components.{comp}.parameters]"
        try:
            h = next(i for i, ln in enumerate(lines) if ln.strip() == header)
        except StopIteration:
            raise InputError(f"--out: the model has no {header} table for {qname}") from None
        end = next((i for i in range(h + 1, len(lines)) if lines[i].lstrip().startswith("[")),
                   len(lines))
        pat = re.compile(rf"^\s*{re.escape(local)}\s*=")
        hit = next((i for i in range(h + 1, end) if pat.match(lines[i])), None)
        if hit is None:
            lines.insert(h + 1, entry)
        else:
            lines[hit] = entry
    return "\n".join(lines) + "\n"


def cmd_identify(args: argparse.Namespace) -> int:
    """``hydrodesign identify``."""
    from ..identification.campaign import read_campaign
    from ..identification.rig_model import model_from_campaign
    from ..modelfile import loads_model

    campaign = read_campaign(args.campaign)
    if args.model:
        try:
            with open(args.model, encoding="utf-8") as fh:
                text = fh.read()
        except OSError as err:
            raise InputError(f"--model {args.model}: cannot read ({err})") from None
        where = args.model
    else:
        text, where = model_from_campaign(campaign), f"nominal model of {args.campaign}"
    result = identify(campaign, text, where, args.fit_runs, not args.no_validation,
                      progress=lambda m: print(f"identify: {m}", file=sys.stderr, flush=True),
                      orbit_passes=args.orbit_passes)
    objs = result.pop("_objects")
    for label, res in objs["stages"]:
        state = "converged" if res.converged else f"DID NOT CONVERGE ({res.status})"
        orbit = result["fit"]["stages"][label].get("orbit")
        on = "" if orbit is None else (
            f"; on the periodic orbits: {orbit['passes']} passes, "
            + ("converged" if orbit["converged"] else "DID NOT CONVERGE"))
        print(f"{label} fit: {state}, {res.iterations} iterations, s² = {res.sigma2:.3g}{on}")
    width = max(len(k) for k in result["params"])
    bounds = {k for _, r in objs["stages"] for k in r.at_bound}
    for k, v in result["params"].items():
        sd = result["uncertainty"][k]
        note = ("  at a bound" if k in bounds else "") + \
            ("  poorly identified (σ > |value|/2)" if not sd < 0.5 * abs(v) else "")
        print(f"  {k:<{width}}  {v:12.6g} ± {sd:.3g}  (start {result['start'][k]:.6g}){note}")
    leak = result.get("internal_leakage")
    if leak:
        stated = ("" if leak["stated"] is None else
                  f"; campaign [rig] valve.internal_leakage {leak['stated'] * 6e4:.3g} L/min")
        print(f"  valve internal leakage (spool centred, ports blocked): identified "
              f"{leak['identified'] * 6e4:.3g} L/min, nominal {leak['nominal'] * 6e4:.3g} "
              f"L/min{stated}")
    for run, row in result.get("validation", {}).items():
        print(f"  validation {run}: " + ", ".join(f"{s} {100 * v:.1f} %"
                                                 for s, v in row.items()))
        for sig, c in result.get("cycles", {}).get(run, {}).items():
            if sig not in ("x_p", "dp"):
                continue
            (f_r, f_m), (a_r, a_m) = c["frequency_hz"], c["amplitude"]
            model = ("none" if f_m is None else f"{f_m:.4g} Hz, amplitude {a_m:.3g}")
            print(f"    limit cycle {sig}: rig {f_r:.4g} Hz, amplitude {a_r:.3g}; model {model}")
    for run, rows in result.get("frf_check", {}).items():
        worst = ", ".join(f"{s} {r['max_db']:.2f} dB / {r['max_deg']:.1f}°"
                          for s, r in rows.items() if r["points"])
        failed = sum(r.get("failed", 0) for r in rows.values())
        note = f" ({failed} points without a periodic orbit)" if failed else ""
        print(f"  model SIDF {run} (periodic response, up to 100 Hz, largest errors): "
              f"{worst}{note}")
    if args.json:
        write_text(args.json, json.dumps(result, indent=2, default=float) + "\n")
        print(f"wrote {args.json}")
    if args.out:
        _, info = loads_model(text, where)
        units = {s.name: s.unit for s in info.dae.parameters}
        fitted = fitted_model_text(text, result["params"], units,
                                   f"identified from {args.campaign} (hydrodesign identify)")
        loads_model(fitted, args.out)  # refuse to write a model that does not load
        write_text(args.out, fitted)
        print(f"wrote {args.out}")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        for label, res in objs["stages"]:
            res.plot(f"{args.png}_{label}_fit.png")
        for run, v in objs["validations"].items():
            stem = run.rsplit("/", 1)[-1].split(".")[0]
            v.plot(f"{args.png}_{stem}.png")
        print(f"wrote {args.png}_*.png")
    return 0 if result["converged"] else 1

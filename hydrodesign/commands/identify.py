"""``hydrodesign identify CAMPAIGN [--model MODEL] [--json FILE] [--out FITTED.toml]``.

Parses the arguments, runs :func:`hydrodesign.identification.identify` (the valve stage, the
actuator stage on the periodic orbits, cross-validation, reconstruction; PHYSICS.md §5) and
prints and writes its :class:`~hydrodesign.identification.pipeline.Identification`.

Runs used for fitting (default, :func:`~hydrodesign.identification.pipeline.default_fit_runs`):
every valve-alone stepped-sine run, and the actuator stepped-sine runs at the most frequent
piston position except the one with the largest excitation; every other run (steps, other
positions, the largest amplitudes) is held out for cross-validation. ``--fit-runs``
overrides (file names as in ``campaign.toml``).

JSON: :meth:`~hydrodesign.identification.pipeline.Identification.as_dict` (``params``,
``uncertainty``: standard deviations, the larger of the local and the HAC sandwich's,
:mod:`~hydrodesign.identification.uncertainty`, checked on the cost's profile in the actuator
stage, :meth:`~hydrodesign.identification.fit.GreyBoxFit.with_profile`; ``start``, ``fit``
with ``uncertainty_local`` and ``profile`` (ρ at θ̂ ∓ 2σ) per stage, ``converged``,
``validation``, ``cycles``, ``frf_check``, ``internal_leakage``, ``reconstruction``).
``--out`` writes the model file with the fitted values (sources say "identified from ...").
A stage that does not converge is reported (``converged = false``, exit status 1).
"""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import InputError
from ..io import write_text
from .shared import count

#: The most passes of the orbit fit a user may ask for (each is an NLP solve and a periodic
#: orbit per fitted segment; the default fit settles within ten).
MAX_ORBIT_PASSES = 100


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


def cmd_identify(args: argparse.Namespace) -> int:
    """``hydrodesign identify``."""
    from ..identification.campaign import read_campaign
    from ..identification.pipeline import identify

    campaign = read_campaign(args.campaign)
    if args.model:
        try:
            with open(args.model, encoding="utf-8") as fh:
                text = fh.read()
        except OSError as err:
            raise InputError(f"--model {args.model}: cannot read ({err})") from None
        where = args.model
    else:
        text, where = None, f"nominal model of {args.campaign}"
    ident = identify(campaign, text, where=where, fit_runs=args.fit_runs,
                     validation=not args.no_validation,
                     progress=lambda m: print(f"identify: {m}", file=sys.stderr, flush=True),
                     orbit_passes=args.orbit_passes)
    result = ident.as_dict()
    _print_summary(ident, result)
    if args.json:
        write_text(args.json, json.dumps(result, indent=2, default=float) + "\n")
        print(f"wrote {args.json}")
    if args.out:
        fitted = ident.fitted_model_text(
            f"identified from {args.campaign} (hydrodesign identify)", args.out)
        write_text(args.out, fitted)
        print(f"wrote {args.out}")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        for label, res in ident.stages:
            res.plot(f"{args.png}_{label}_fit.png")
        for run, v in ident.validations.items():
            stem = run.rsplit("/", 1)[-1].split(".")[0]
            v.plot(f"{args.png}_{stem}.png")
        print(f"wrote {args.png}_*.png")
    return 0 if result["converged"] else 1


def _print_summary(ident, result: dict) -> None:
    """The stages, the parameters with their uncertainty, the internal leakage, the
    cross-validation and the model SIDF's largest errors, on stdout."""
    for label, res in ident.stages:
        state = "converged" if res.converged else f"DID NOT CONVERGE ({res.status})"
        orbit = result["fit"]["stages"][label].get("orbit")
        on = "" if orbit is None else (
            f"; on the periodic orbits: {orbit['passes']} passes, "
            + ("converged" if orbit["converged"] else "DID NOT CONVERGE"))
        print(f"{label} fit: {state}, {res.iterations} iterations, s² = {res.sigma2:.3g}{on}")
    width = max(len(k) for k in result["params"])
    bounds = ident.at_bound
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

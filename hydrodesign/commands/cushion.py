"""``hydrodesign cushion optimise|simulate``: model-based cushion design (PHYSICS.md §7).

- ``cushion optimise [MODEL] --type pih|cdh [--end 1|2] [--holes N] [--json FILE]
  [--out DESIGN.toml]`` — the design NLP (``--holes``: the CDH's number of holes) over the
  failure scenarios, validated by full non-linear simulation on the design and unseen
  scenarios, with the naive design (straight-taper peg or equally spaced equal holes of the
  same total area) as baseline. JSON: ``design`` (geometry, SI; ``holes`` for a CDH),
  ``scenarios`` and ``unseen`` (per scenario ``peak_deceleration`` [m/s²], ``peak_pressure``
  [Pa], ``final_speed`` [m/s], ``entry_speed`` [m/s], ``ideal_deceleration`` a* =
  (v₀² − v_f²)/(2 s_c) [m/s²] and ``ratio_to_ideal``), ``baselines`` (the same for the naive
  design; for a PIH also ``baselines.taper``, the best straight taper, both diameters
  optimised on the same scenarios and limits; for a CDH ``baselines.equal_holes``, the best
  equally spaced equal holes, the diameter optimised; each with ``limits_met``), ``limits``
  (peak pressure [Pa] = the cylinder's rated pressure × a stated factor, its source, final
  speed [m/s], ``met``: every design and unseen scenario within them);
- ``cushion simulate [MODEL] --design DESIGN.toml [--json FILE]`` — the validation figures of a
  design file on the design and unseen scenarios, and ``limits`` as above.

Both write with ``--png FILE`` the deceleration and the cushion pressure against the
penetration of the design scenarios (:func:`hydrodesign.cushion.plot.plot_responses`).
"""

from __future__ import annotations

import argparse
import json

from hydrodesign.errors import InputError
from hydrodesign.io import atomic_write


def register(subparsers, parents) -> None:
    p = subparsers.add_parser("cushion", parents=[parents["common"]],
                              help="design and simulate end-of-stroke cushions")
    sub = p.add_subparsers(dest="cushion_command", metavar="ACTION",
                           parser_class=type(p))
    sub.required = True
    o = sub.add_parser("optimise", aliases=["optimize"],
                       parents=[parents["common"], parents["model"]],
                       help="optimise a PIH or CDH cushion geometry")
    o.add_argument("--type", required=True, choices=["pih", "cdh"])
    o.add_argument("--end", type=int, choices=[1, 2], default=2)
    o.add_argument("--holes", type=int, default=None, metavar="N",
                   help="number of CDH drain holes (default: CushionSpec.holes; the design "
                        "output states it; the NLP takes longer with more)")
    o.add_argument("--json", metavar="FILE", help="write design and validation figures")
    o.add_argument("--out", metavar="DESIGN.toml", help="write the design file")
    o.add_argument("--png", metavar="FILE", help="write deceleration and cushion pressure "
                   "against the penetration (design scenarios; dashed: the naive design)")
    o.set_defaults(func=cmd_optimise)
    s = sub.add_parser("simulate", parents=[parents["common"], parents["model"]],
                       help="validate a cushion design file by full simulation")
    s.add_argument("--design", required=True, metavar="DESIGN.toml")
    s.add_argument("--json", metavar="FILE", help="write the validation figures")
    s.add_argument("--png", metavar="FILE", help="write deceleration and cushion pressure "
                   "against the penetration (design scenarios)")
    s.set_defaults(func=cmd_simulate)


def spec_of(args: argparse.Namespace):
    """The :class:`~hydrodesign.cushion.CushionSpec` of ``cushion optimise``'s options."""
    from hydrodesign.cushion import CushionSpec

    if args.holes is None:
        return CushionSpec(end=args.end)
    if args.type != "cdh":
        raise InputError(f"--holes {args.holes}: only a CDH cushion (--type cdh) has holes")
    if args.holes < 2:
        raise InputError(f"--holes {args.holes}: a CDH needs at least 2 holes")
    return CushionSpec(end=args.end, holes=args.holes)


def _figures(vals) -> list[dict]:
    return [v.as_dict() for v in vals]


def _print(title: str, vals) -> None:
    print(title)
    for v in vals:
        print(f"  {v.scenario.name:22s} peak deceleration {v.peak_deceleration:7.2f} m/s^2 "
              f"({v.peak_deceleration / v.ideal_deceleration:.2f} a*)  peak pressure "
              f"{v.peak_pressure / 1e5:6.1f} bar  final speed {v.final_speed:6.3f} m/s")


def _print_limits(run) -> None:
    """The limits with their source, and a warning on stderr where the design breaks them."""
    import sys

    lim = run.spec.limits()
    print(f"limits: peak pressure {lim['peak_pressure'] / 1e5:.0f} bar "
          f"({lim['pressure_source']}), final speed {lim['final_speed']:g} m/s")
    if not run.limits_met():
        print("warning: the design breaks a limit on a design or unseen scenario (figures "
              "above)", file=sys.stderr)


def cmd_optimise(args: argparse.Namespace) -> int:
    from hydrodesign.cushion import optimise, write_design

    from .shared import Progress, load, wrote

    spec = spec_of(args)
    system, info, dae = load(args)
    bar = Progress(12, "cushion")
    try:
        run = optimise(system, dae, args.type, spec, progress=bar.step)
    finally:
        bar.close()
    if args.type == "cdh":
        print(f"CDH with {spec.holes} holes")
    print(f"NLP: {run.design.status} in {run.design.seconds:.1f} s")
    print("design:", json.dumps(run.design.geometry.describe()))
    _print("validation (design scenarios):", run.validations)
    _print("validation (unseen scenarios):", run.unseen)
    _print("naive baseline:", run.baseline_validations)
    if run.taper is not None:
        _print("best straight taper (tuned baseline):", run.taper_validations)
    if run.equal_holes is not None:
        _print(f"best equal holes (tuned baseline, diameter "
               f"{run.equal_holes.diameters[0] * 1e3:.3g} mm):", run.equal_holes_validations)
    _print_limits(run)
    from hydrodesign.cushion import limits_met

    tuned = {}
    for key, geometry, vals in (("taper", run.taper, run.taper_validations),
                                ("equal_holes", run.equal_holes, run.equal_holes_validations)):
        if geometry is not None:
            tuned[key] = {"design": geometry.describe(), "scenarios": _figures(vals),
                          "limits_met": all(limits_met(v, spec) for v in vals)}
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump({"design": {**run.design.geometry.describe(), "end": args.end,
                                  **({"holes": spec.holes} if args.type == "cdh" else {})},
                       "nlp": {"status": run.design.status, "seconds": run.design.seconds,
                               "pressure_bound": run.p_design},
                       "limits": {**spec.limits(), "met": run.limits_met()},
                       "scenarios": _figures(run.validations), "unseen": _figures(run.unseen),
                       "baselines": {"design": run.baseline.describe(),
                                     "scenarios": _figures(run.baseline_validations),
                                     **tuned}},
                      fh, indent=2)
        wrote(args.json)
    if args.out:
        write_design(args.out, run.design.geometry, args.end)
        wrote(args.out)
    _png(args.png, system, spec, run.validations, run.baseline_validations)
    return 0


def _png(path: str | None, system, spec, validations, baseline=()) -> None:
    if not path:
        return
    from hydrodesign.cushion import find_actuator
    from hydrodesign.cushion.plot import plot_responses

    from .shared import save_png

    act = find_actuator(system)
    save_png(lambda: plot_responses(validations, spec, act.name, act.values["stroke"],
                                     baseline), path)


def cmd_simulate(args: argparse.Namespace) -> int:
    from hydrodesign.cushion import (
        CushionSpec,
        design_scenarios,
        find_actuator,
        read_design,
        unseen_scenarios,
        validate_all,
    )

    from .shared import load, wrote

    geometry, end = read_design(args.design)
    system, info, dae = load(args)
    spec = CushionSpec(end=end, length=geometry.length)
    m = find_actuator(system).values["M"]
    vals = validate_all(system, geometry, spec, design_scenarios(m))
    unseen = validate_all(system, geometry, spec, unseen_scenarios(m))
    _print("design scenarios:", vals)
    _print("unseen scenarios:", unseen)
    from hydrodesign.cushion import limits_met

    met = all(limits_met(v, spec) for v in vals + unseen)
    lim = spec.limits()
    status = "met on every scenario" if met else "broken on a scenario (figures above)"
    print(f"limits: peak pressure {lim['peak_pressure'] / 1e5:.0f} bar "
          f"({lim['pressure_source']}), final speed {lim['final_speed']:g} m/s: {status}")
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump({"design": geometry.describe(), "limits": {**lim, "met": met},
                       "scenarios": _figures(vals), "unseen": _figures(unseen)}, fh, indent=2)
        wrote(args.json)
    _png(args.png, system, spec, vals)
    return 0

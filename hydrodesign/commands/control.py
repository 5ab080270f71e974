"""``hydrodesign control compare|dp-loop|codegen`` — the control strategies of PHYSICS.md §6 on a
model (:mod:`hydrodesign.control`), and the exported C controller."""

from __future__ import annotations

import argparse
import json

from .shared import count, finite

#: The most piston positions a control command analyses (each is a trim and a linearisation).
MAX_POSITIONS = 25


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("control", parents=[parents["common"]],
                              help="control design: compare strategies, robust ΔP loop")
    sub = p.add_subparsers(dest="control_command", metavar="ACTION", parser_class=type(p))
    sub.required = True
    q = sub.add_parser("compare", parents=[parents["common"], parents["model"], parents["lines"]],
                       help="the strategies on one plant: margins, bandwidths, tracking")
    q.add_argument("--json", metavar="FILE", help="write the comparison here")
    q.add_argument("--positions", type=count(1, MAX_POSITIONS), default=5, metavar="N",
                   help="piston positions analysed across the stroke (default 5)")
    q.add_argument("--no-simulation", action="store_true",
                   help="skip the non-linear tracking simulations")
    q.add_argument("--png", metavar="FILE", help="write the tracking responses (position "
                   "error per strategy, one panel per reference)")
    q.set_defaults(func=cmd_compare)
    q = sub.add_parser("dp-loop", parents=[parents["common"], parents["model"], parents["lines"]],
                       help="robust fixed-structure ΔP loop (Ipopt) vs the best proportional gain")
    q.add_argument("--json", metavar="FILE", help="write the design here")
    q.add_argument("--positions", type=count(1, MAX_POSITIONS), default=3, metavar="N",
                   help="piston positions in the plant set (default 3)")
    q.add_argument("--valve-tolerance", type=finite, default=0.2, metavar="FRACTION",
                   help="valve bandwidth ± this fraction in the plant set (default 0.2)")
    q.set_defaults(func=cmd_dp_loop)
    q = sub.add_parser("codegen", parents=[parents["common"], parents["model"], parents["lines"]],
                       help="the cascade controller with velocity observer as C (CasADi), "
                            "compiled with gcc and checked against Python")
    q.add_argument("--out", metavar="DIR", required=True,
                   help="folder for ctrl_step.c/.h, the driver, the executable, "
                        "controller.json and check.csv")
    q.add_argument("--rate", type=finite, default=10_000.0, metavar="HZ",
                   help="sample rate of the Tustin discretisation (default 10000 Hz)")
    q.add_argument("--positions", type=count(1, MAX_POSITIONS), default=3, metavar="N",
                   help="piston positions in the ΔP-loop plant set (default 3)")
    q.add_argument("--no-compile", action="store_true", help="write the C files only")
    q.set_defaults(func=cmd_codegen)


def _write(path: str | None, data: dict) -> None:
    from hydrodesign.io import atomic_write

    from .shared import wrote

    text = json.dumps(data, indent=1, default=float)
    if path:
        with atomic_write(path) as fh:
            fh.write(text)
        wrote(path)


def cmd_compare(args: argparse.Namespace) -> int:
    from hydrodesign.control.compare import compare, plot_responses
    from hydrodesign.errors import InputError
    from hydrodesign.progress import Progress

    from .shared import load, save_png

    if args.png and args.no_simulation:
        raise InputError("--png: the responses are the tracking simulations; drop "
                         "--no-simulation")
    system, _, _ = load(args)
    bar = Progress(1, "control compare")
    responses: list = []
    try:
        data = compare(system, n_positions=args.positions, simulate=not args.no_simulation,
                       progress=lambda what, done, total: bar.update(done, what, total),
                       responses=responses)
    finally:
        bar.close()
    for row in data["strategies"]:
        stable = all(p["stable"] for p in row["positions"])
        bw = min((p["position_bw_3db_hz"] or 0.0) for p in row["positions"])
        print(f"{row['name']:28s} stable at all positions: {str(stable):5s}  "
              f"worst −3 dB position bandwidth {bw:7.2f} Hz")
    _write(args.json, data)
    if args.png:
        save_png(lambda: plot_responses(responses), args.png)
    return 0


def cmd_dp_loop(args: argparse.Namespace) -> int:
    from hydrodesign.control.compare import dp_loop_json
    from hydrodesign.control.dp_loop import robust_dp_loop
    from hydrodesign.control.hinf import hinf_comparison
    from hydrodesign.control.plant import NAMES, plant_cases, stroke_positions
    from hydrodesign.errors import InputError

    from .shared import load

    if not 0 <= args.valve_tolerance < 1:
        raise InputError(f"--valve-tolerance {args.valve_tolerance}: give a fraction in [0, 1)")
    system, _, dae = load(args)
    tol = args.valve_tolerance
    scales = (1 - tol, 1 + tol) if tol > 0 else (1.0,)
    cases = plant_cases(dae, stroke_positions(dae, args.positions), valve_scales=scales)
    design = robust_dp_loop(cases)
    print(f"robust ΔP loop: worst-case bandwidth {design.bandwidth_hz:.1f} Hz "
          f"(best proportional gain {design.K_proportional:.3g} 1/Pa: "
          f"{design.bandwidth_proportional_hz:.1f} Hz), stable: {design.stable}, "
          f"Ipopt: {design.status}")
    # the full-order H∞ optimum of the same mixed-sensitivity problem (control/hinf.py) on the
    # nominal plant nearest mid-stroke: a bound no controller beats, against the fixed structure
    mid = 0.5 * dae.parameter_value(f"{NAMES.actuator}.stroke")
    nominal = min(cases, key=lambda c: (abs(c.valve_scale - 1.0), abs(c.x - mid)))
    h = hinf_comparison(nominal, design)
    print(f"H∞ bound ({nominal.label}): γ_opt = {h.gamma_hinf:.3g} (order {h.order}, "
          f"crossover {h.crossover_hz:.1f} Hz); the fixed-structure controller: γ = "
          f"{h.gamma_fixed:.3g} on the same weights")
    _write(args.json, {**dp_loop_json(design), "hinf": {"case": nominal.label, **h.as_dict()}})
    return 0


def cmd_codegen(args: argparse.Namespace) -> int:
    import numpy as np

    from hydrodesign.control.codegen import (
        as_json,
        build,
        design_export,
        recorded_inputs,
        run_compiled,
        simulate_python,
    )
    from hydrodesign.errors import InputError
    from hydrodesign.io import atomic_write

    from .shared import load, wrote

    if not args.rate > 0:
        raise InputError(f"--rate {args.rate}: give a positive sample rate in Hz")
    system, _, dae = load(args)
    dc = design_export(dae, rate_hz=args.rate, n_positions=args.positions)
    try:
        cc = build(dc, args.out, compile=not args.no_compile)
    except OSError as err:
        raise InputError(f"--out {args.out}: {err}") from err
    _write(f"{args.out}/controller.json", as_json(dc))
    print(f"wrote {cc.source} and {cc.header} ({dc.nstates} states, inputs "
          f"{', '.join(dc.inputs)}; outputs {', '.join(dc.outputs)}; T = {dc.dt:g} s)")
    if cc.executable is None:
        return 0
    U = recorded_inputs(dc)
    y_c, y_py = run_compiled(cc, U), simulate_python(dc, U)
    head = ["k", *dc.inputs, *(f"{o}_c" for o in dc.outputs), *(f"{o}_python" for o in dc.outputs)]
    path = f"{args.out}/check.csv"
    with atomic_write(path) as fh:
        fh.write(",".join(head) + "\n")
        for k in range(U.shape[0]):
            vals = [*U[k], *y_c[k], *y_py[k]]
            fh.write(f"{k}," + ",".join(f"{v:.17g}" for v in vals) + "\n")
    wrote(path)
    dev = np.abs(y_c - y_py).max(axis=0) / np.maximum(np.abs(y_py).max(axis=0), 1e-300)
    print("compiled C vs scipy dlsim, max deviation / range: "
          + ", ".join(f"{o} {d:.2e}" for o, d in zip(dc.outputs, dev, strict=True)))
    return 0

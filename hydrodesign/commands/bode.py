"""``hydrodesign bode [MODEL] --input U --output Y [--at ...] [--fmin F] [--fmax F]
[--points N] [--csv FILE] [--png FILE]``: the frequency response of one input-output pair,
CSV columns ``f_hz,mag_db,phase_deg``; with ``--lines exact[:...]`` of the system with the
exact four-pole lines (:func:`hydrodesign.lines.frequency_response`)."""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import InputError
from .shared import (
    Progress,
    cli_quantity,
    count,
    load,
    name_of_kind,
    save_png,
    trim_problem,
    wrote,
)

#: The frequencies ``bode`` evaluates, Hz: a megahertz is far above every dynamics the models
#: hold (PHYSICS.md §2 drops even the main-spool pressure dynamics, above 2.5 kHz); far beyond
#: it s·I − A overflows and the response is NaN.
FREQUENCY_RANGE_HZ = (1e-6, 1e6)
#: The most frequencies of ``bode --points``.
MAX_BODE_POINTS = 100_000


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("bode",
                              parents=[parents[k] for k in ("common", "model", "at", "lines")],
                              help="frequency response of one input-output pair")
    p.add_argument("--input", required=True, metavar="U", help="input name (alias ok)")
    p.add_argument("--output", required=True, metavar="Y", help="output or any named "
                   "variable (alias ok)")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--fmin", default="0.1 Hz", help="lowest frequency (Hz; default 0.1)")
    p.add_argument("--fmax", default="1000 Hz", help="highest frequency (Hz; default 1000)")
    p.add_argument("--points", type=count(2, MAX_BODE_POINTS), default=500,
                   help=f"number of frequencies (log-spaced; 2..{MAX_BODE_POINTS}, default 500)")
    p.add_argument("--csv", metavar="FILE", help="write f_hz,mag_db,phase_deg")
    p.add_argument("--png", metavar="FILE", help="write a Bode plot")
    p.set_defaults(func=cmd_bode)


def cmd_bode(args: argparse.Namespace) -> int:
    """``hydrodesign bode``."""
    from ..lines import frequency_response

    fmin = cli_quantity(args.fmin, "Hz", "--fmin")
    fmax = cli_quantity(args.fmax, "Hz", "--fmax")
    if not 0 < fmin < fmax:
        raise InputError(f"--fmin {args.fmin} / --fmax {args.fmax}: need 0 < fmin < fmax")
    if not FREQUENCY_RANGE_HZ[0] <= fmin < fmax <= FREQUENCY_RANGE_HZ[1]:
        lo, hi = FREQUENCY_RANGE_HZ
        raise InputError(f"--fmin {args.fmin} / --fmax {args.fmax}: outside {lo:g} Hz to "
                         f"{hi:g} Hz")
    exact = None
    if args.lines is not None:
        from ..lines import parse_representation

        rep = parse_representation(args.lines, "--lines")
        exact = None if rep.time_domain else rep
    f_hz = np.logspace(np.log10(fmin), np.log10(fmax), args.points)
    progress = Progress(3, "bode")
    try:
        if exact is None:
            _, info, dae = load(args)
        else:  # the file's own representations give the names; the cut is built from base
            from ..modelfile import load_model

            _, info = load_model(args.model)
            dae = info.dae
            if not info.lines:
                raise InputError(f"--lines {args.lines}: {info.path} states no [lines] to "
                                 f"represent")
        progress.step("loaded")
        u = name_of_kind(dae, args.input, ("input",), "--input")
        y = name_of_kind(dae, args.output, None, "--output")
        if exact is not None and y.partition(".")[0] in {line.name for line in info.lines}:
            raise InputError(f"--output {args.output}: a variable of a line model; with "
                             f"--lines exact name a valve or actuator variable")
        at, free = trim_problem(args, info, dae)
        progress.step("trim problem")
        fr = frequency_response(info, u, y, f_hz, at=at, free=free, exact=exact)
        progress.step("response")
    finally:
        progress.close()
    bad = np.flatnonzero(~np.isfinite(fr.h))
    if bad.size:
        raise InputError(f"--fmin {args.fmin} / --fmax {args.fmax}: the response is not "
                         f"finite from {fr.f_hz[bad[0]]:.4g} Hz on; give a narrower range")
    k = int(np.argmax(fr.mag_db))
    y_unit, u_unit = dae.signal(y).unit, dae.signal(u).unit
    ref = (f"1 {y_unit}" if y_unit != "1" else "1") + (
        f" per 1 {u_unit}" if u_unit != "1" else " per unit input")
    print(f"{info.name}: {y} / {u} at {fr.f_hz.size} frequencies, {fmin:g}–{fmax:g} Hz "
          f"(dB re {ref}, SI): "
          f"{fr.mag_db[0]:.4g} dB, {fr.phase_deg[0]:.4g}° at {fr.f_hz[0]:g} Hz; "
          f"peak {fr.mag_db[k]:.4g} dB at {fr.f_hz[k]:.4g} Hz")
    if args.csv:
        fr.to_csv(args.csv)
        wrote(args.csv)
    if args.png:
        save_png(lambda: fr.plot(), args.png)
    return 0

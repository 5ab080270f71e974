"""``hydrodesign simulate [MODEL] --input "u=sine(10 Hz, 0.05)" ... --duration "1 s" [--at ...]
[--points N] [--output Y ...] [--csv FILE] [--png FILE]``: the non-linear time simulation.

Input specs: ``NAME=sine(F, A[, offset])``, ``NAME=step(T, V)``, ``NAME=constant(V)``,
``NAME=csv(FILE, column)`` (the file's ``t`` column in s, or its first column, and ``column``
in SI), or ``NAME=V``. Amplitudes and values are in the input's unit. The sine's offset
defaults to, and the step starts from, the input's trimmed value, so the test signal starts
from the operating point; inputs not given are held there.
"""

from __future__ import annotations

import argparse
import csv
import re
from typing import Any

import numpy as np

from ..errors import InputError
from ..units import format_quantity, is_dimensionless, to_si
from .shared import (
    Progress,
    cli_quantity,
    count,
    load,
    name_of_kind,
    operating_point,
    parse_at,
    save_png,
    trim_problem,
    wrote,
)

#: The most output samples of ``simulate --points``.
MAX_SIMULATE_POINTS = 1_000_000


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("simulate",
                              parents=[parents[k] for k in ("common", "model", "at", "lines")],
                              help="non-linear time simulation from the trimmed operating "
                              "point")
    p.add_argument("--input", nargs="+", action="extend", default=[], metavar="SPEC",
                   help="NAME=sine(F, A[, offset]) | step(T, V) | constant(V) | "
                        "csv(FILE, column) | V")
    p.add_argument("--duration", required=True, help="simulated time (s), e.g. \"1 s\"")
    p.add_argument("--points", type=count(2, MAX_SIMULATE_POINTS), default=1001,
                   help=f"number of output samples (2..{MAX_SIMULATE_POINTS}, default 1001)")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--output", nargs="+", action="extend", default=None, metavar="Y",
                   help="signals to write and plot (default: all in CSV; in the plot, the "
                        "driven inputs and the model's [signals])")
    p.add_argument("--x0", nargs="+", action="extend", default=[], metavar="NAME=VALUE",
                   help="initial values of states (units ok), over the trimmed operating "
                        "point or the --from-rest state")
    p.add_argument("--from-rest", action="store_true",
                   help="start at rest instead of the trim: every pressure state at "
                        "--pressures, every other state zero, then the states of the model's "
                        "[operating_point], --at and --x0")
    p.add_argument("--pressures", default=None, metavar="P",
                   help="with --from-rest: the pressure of every pressure state (default "
                        "1 bar, oil at atmospheric pressure)")
    p.add_argument("--csv", metavar="FILE", help="write t and the signals (SI)")
    p.add_argument("--png", metavar="FILE", help="write a plot")
    p.set_defaults(func=cmd_simulate)


_SPEC = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$")


def parse_input_spec(dae, spec: str, held: dict[str, float] | None = None) -> tuple[str, Any]:
    """``NAME=FUNC(args)`` -> (qualified input name, simulate input); see the module docstring.

    ``held`` gives the operating-point value of each input: the default offset of ``sine`` and
    the initial value of ``step``, so that a test signal starts from the trimmed state.
    """
    from ..core.simulate import constant, sampled, sine, step

    name, eq, body = spec.partition("=")
    name = name.strip()
    where = f"--input {spec!r}"
    if not eq or not name or not body.strip():
        raise InputError(f"{where}: expected NAME=sine(F, A[, offset]) | step(T, V) | "
                         f"constant(V) | csv(FILE, column) | V")
    qualified = name_of_kind(dae, name, ("input",), "--input")
    unit = dae.signal(qualified).unit
    base = (held or {}).get(qualified, 0.0)
    m = _SPEC.match(body)
    if not m:
        return qualified, constant(to_si(body, unit, where))
    func, arglist = m.group(1), [a.strip() for a in m.group(2).split(",")]

    def nargs(lo: int, hi: int) -> None:
        if not lo <= len(arglist) <= hi or not all(arglist):
            count = f"{lo}" if lo == hi else f"{lo} or {hi}"
            raise InputError(f"{where}: {func}() takes {count} arguments, got "
                             f"{len(arglist)}")
    value_hint = "" if is_dimensionless(unit) else f" (in {unit})"
    if func == "sine":
        nargs(2, 3)
        f = cli_quantity(arglist[0], "Hz", f"{where}: frequency")
        a = to_si(arglist[1], unit, f"{where}: amplitude{value_hint}")
        off = to_si(arglist[2], unit, f"{where}: offset") if len(arglist) == 3 else base
        if not f > 0:
            raise InputError(f"{where}: the frequency must be positive")
        if a == 0.0:
            raise InputError(f"{where}: the amplitude is 0; give a non-zero amplitude, or "
                             f"constant(V) for a held value")
        return qualified, sine(f, a, off)
    if func == "step":
        nargs(2, 2)
        t = cli_quantity(arglist[0], "s", f"{where}: step time")
        v = to_si(arglist[1], unit, f"{where}: value{value_hint}")
        return qualified, step(t, v, initial=base)
    if func == "constant":
        nargs(1, 1)
        return qualified, constant(to_si(arglist[0], unit, f"{where}: value{value_hint}"))
    if func == "csv":
        nargs(2, 2)
        t, values = _read_csv_column(arglist[0].strip("\"'"), arglist[1].strip("\"'"), where)
        try:
            return qualified, sampled(t, values)
        except ValueError as err:
            raise InputError(f"{where}: {err}") from None
    raise InputError(f"{where}: unknown function {func}(); use sine, step, constant or csv")


def _read_csv_column(path: str, column: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as err:
        raise InputError(f"{where}: cannot read {path} ({err.strerror})") from None
    if len(rows) < 3:
        raise InputError(f"{where}: {path} needs a header and at least two rows")
    # a header may carry its unit, ``name [unit]`` (as simulate --csv writes it)
    header = [re.sub(r"\s*\[[^\]]*\]$", "", h.strip()) for h in rows[0]]
    if column not in header:
        raise InputError(f"{where}: {path} has no column {column!r} (columns: "
                         f"{', '.join(header)})")
    ti = header.index("t") if "t" in header else 0
    ci = header.index(column)
    try:
        data = np.array([[float(r[ti]), float(r[ci])] for r in rows[1:] if r], dtype=float)
    except (ValueError, IndexError):
        raise InputError(f"{where}: {path}: non-numeric or missing values") from None
    if data.size and not np.isfinite(data).all():
        row = int(np.argwhere(~np.isfinite(data))[0][0])
        raise InputError(f"{where}: {path}: line {row + 2}: not a finite number")
    return data[:, 0], data[:, 1]


def cmd_simulate(args: argparse.Namespace) -> int:
    """``hydrodesign simulate``."""
    from ..core.simulate import simulate

    duration = cli_quantity(args.duration, "s", "--duration")
    if not duration > 0:
        raise InputError(f"--duration {args.duration}: must be positive")
    progress = Progress(12, "simulate")
    try:
        _, info, dae = load(args)
        progress.step("loaded")
        names = None if args.output is None else [
            name_of_kind(dae, n, None, "--output") for n in args.output]
        for s in args.input:  # refuse a bad spec before the trim
            parse_input_spec(dae, s)
        dae, x0, held = _initial_state(args, info, dae, progress)
        inputs = {**held, **dict(parse_input_spec(dae, s, held) for s in args.input)}
        t = np.linspace(0.0, duration, args.points)
        res = simulate(dae, t, inputs=inputs, x0=x0, progress=progress.fraction(2, 10),
                       chunks=10)
    finally:
        progress.close()
    if names is not None:
        missing = [n for n in names if n not in res]
        if missing:
            raise InputError(f"--output {missing[0]}: not a simulated signal (states, "
                             f"algebraic variables, inputs and outputs are)")
    shown = args.output or list(dict.fromkeys(
        [*inputs, *(v for v in dae.aliases.values() if v in res)]))[:6] or None
    print(f"{info.name}: simulated {duration:g} s ({args.points} samples)")
    for n in shown or list(res.signals)[:6]:
        unit = res.units.get(dae.canonical(n), "")
        print(f"  {n:<28} final {format_quantity(float(res[n][-1]), unit)}")
    if args.csv:
        res.to_csv(args.csv, args.output)  # the names as the user wrote them (aliases)
        wrote(args.csv)
    if args.png:
        save_png(lambda: res.plot(shown), args.png)
    return 0


def _initial_state(args: argparse.Namespace, info, dae, progress: Progress):
    """(dae, x0, held inputs) of ``simulate``: the trimmed operating point, or with
    ``--from-rest`` every pressure state (unit Pa) at ``--pressures`` and every other state zero,
    overridden by the states of the model's [operating_point] and ``--at`` (its inputs held, its
    parameters set); ``--x0`` overrides states of either."""
    from ..modelfile import resolve_values

    x0_given = resolve_values(dae, parse_at(dae, args.x0, "--x0"), lambda n: f"--x0 {n}",
                              kinds=("state",))
    if args.pressures is not None and not args.from_rest:
        raise InputError(f"--pressures {args.pressures}: only with --from-rest (the trim "
                         f"sets the pressures otherwise)")
    if not args.from_rest:
        op = operating_point(args, info, dae, progress)
        held = {n: float(v) for n, v in zip(dae.input_names, op.u, strict=True)}
        if not x0_given:
            return dae, op, held
        dae = dae.with_parameters(**{s.name: float(v) for s, v in
                                     zip(dae.parameters, op.p, strict=True)})
        return dae, {**dict(zip(dae.state_names, map(float, op.x), strict=True)),
                     **x0_given}, held
    at, _ = trim_problem(args, info, dae)
    kinds = {n: dae.kind_of(n)[0] for n in at}
    dae = dae.with_parameters(**{n: v for n, v in at.items() if kinds[n] == "parameter"})
    pressure = cli_quantity(args.pressures or "1 bar", "Pa", "--pressures")
    x0 = {s.name: pressure if s.unit == "Pa" else 0.0 for s in dae.states}
    x0.update({n: v for n, v in at.items() if kinds[n] == "state"})
    x0.update(x0_given)
    held = {n: float(v) for n, v in zip(dae.input_names, dae.u_default(), strict=True)}
    held.update({n: v for n, v in at.items() if kinds[n] == "input"})
    progress.step("initial state")
    return dae, x0, held

"""``hydrodesign trim [MODEL] --at NAME=VALUE ... [--free INPUT ...] [--json FILE]``: the
steady state at an operating point."""

from __future__ import annotations

import argparse
import json

from ..io import atomic_write
from ..units import format_quantity
from .shared import Progress, load, operating_point, wrote


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("trim", parents=[parents["common"], parents["model"],
                                               parents["at"]],
                              help="steady state at an operating point")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--json", metavar="FILE", help="write the operating point as JSON")
    p.set_defaults(func=cmd_trim)


def cmd_trim(args: argparse.Namespace) -> int:
    """``hydrodesign trim``."""
    progress = Progress(2, "trim")
    try:
        _, info, dae = load(args)
        progress.step("loaded")
        op = operating_point(args, info, dae, progress)
    finally:
        progress.close()
    print(f"operating point of {info.name} (residual {op.residual:.3g}):")
    print("\n".join(_op_table(dae, op)))
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump({"model": info.name, "sha256": info.sha256,
                       "operating_point": op.as_dict()}, fh, indent=2)
        wrote(args.json)
    return 0


def _op_table(dae, op) -> list[str]:
    values = op.as_dict()
    lines = []
    for title, table in (("states", dae.states), ("algebraic", dae.algebraics),
                         ("inputs", dae.inputs), ("outputs", dae.outputs)):
        if table:
            lines.append(f"{title}:")
            lines += [f"  {s.name:<28} {format_quantity(values[s.name], s.unit)}" for s in table]
    return lines

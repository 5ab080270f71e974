"""``hydrodesign info [MODEL] [--json]``: components, states, inputs, outputs, parameters
(SI, with sources) of a model."""

from __future__ import annotations

import argparse
import json

from ..units import format_quantity
from .shared import load


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("info", parents=[parents["common"], parents["model"]],
                              help="components, states, inputs, outputs and parameters of a "
                              "model")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_info)


def cmd_info(args: argparse.Namespace) -> int:
    """``hydrodesign info``."""
    _, info, dae = load(args)
    d = dae.describe()
    d["model"] = {"name": info.name, "path": info.path, "sha256": info.sha256,
                  "description": info.description}
    d["operating_point"] = dict(info.operating_point)
    d["trim_free"] = list(dae.trim_free)
    if args.json:
        print(json.dumps(d, indent=2, ensure_ascii=False))
        return 0
    out = [f"model {info.name} ({info.path}, sha256 {info.sha256[:12]})"]
    if info.description:
        out.append(f"  {info.description}")
    out.append(f"{d['kind']}: {len(d['states'])} states, {len(d['algebraics'])} algebraic, "
               f"{len(d['inputs'])} inputs, {len(d['outputs'])} outputs, "
               f"{len(d['parameters'])} parameters")
    out.append("\ncomponents:")
    for cname, c in d["components"].items():
        on = [k for k, v in c["effects"].items() if v]
        out.append(f"  {cname}: {c['kind']}" + (f"  (effects on: {', '.join(on)})" if on else ""))
    for title, key in (("states", "states"), ("algebraic variables", "algebraics"),
                       ("inputs", "inputs"), ("outputs", "outputs")):
        if d[key]:
            out.append(f"\n{title}:")
            out += [f"  {r['name']:<28} [{r['unit']}]  {r['meaning']}" for r in d[key]]
    if d["aliases"]:
        out.append("\nsignals: " + ", ".join(f"{a} = {t}" for a, t in d["aliases"].items()))
    if dae.trim_free:
        out.append("trim free: " + ", ".join(dae.trim_free))
    if info.operating_point:
        out.append("operating point: " + ", ".join(
            f"{n} = {format_quantity(v, dae.signal(n).unit)}"
            for n, v in info.operating_point.items()))
    out.append("\nparameters (SI):")
    for cname, c in d["components"].items():
        for pname, p in c["parameters"].items():
            out.append(f"  {cname + '.' + pname:<28} {format_quantity(p['value'], p['unit']):<22}"
                       f" {p['meaning']}  [{p['source']}]")
    print("\n".join(out))
    return 0

"""``hydrodesign report [MODEL] [--campaign DIR] [--out FILE.pdf]``: the design report
(:mod:`hydrodesign.report`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from .shared import load, wrote


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("report", parents=[parents[k] for k in ("common", "model", "lines")],
                              help="the design report as PDF")
    p.add_argument("--campaign", metavar="DIR", default=None,
                   help="a measurement campaign: adds the identification chapter")
    p.add_argument("--out", metavar="FILE.pdf", default=None,
                   help="output PDF (default: <model>_report.pdf)")
    p.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    """``hydrodesign report``."""
    try:
        from ..report import build_report
    except ImportError as err:
        raise InputError(f"report: the report module is not available ({err})") from None
    out = args.out or f"{Path(args.model).stem if args.model else 'default'}_report.pdf"
    if not out.lower().endswith(".pdf"):
        raise InputError(f"--out {out}: the report is a PDF; give a file name ending in .pdf")
    from ..progress import Progress

    bar = Progress(1, "report")

    def progress(message: str, done: int, total: int) -> None:
        bar.update(done, message[:60], total=total)

    cache = {}
    if args.campaign:
        from ..identification.campaign import read_campaign

        cache["campaign"] = read_campaign(args.campaign)
    try:
        if args.lines is None:
            path = build_report(args.model, out, progress=progress, cache=cache)
        else:
            from ..report.document import render_report

            system, info, _ = load(args)
            path = render_report(system, info, out, progress=progress, cache=cache)
    finally:
        bar.close()
    wrote(str(path))
    return 0

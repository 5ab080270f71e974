"""``hydrodesign diagnose CAMPAIGN [--model MODEL] [--json FILE] [--report FILE.pdf]
[--workers N] [--scheduler ADDRESS]``: sim-to-real gap diagnosis (:mod:`hydrodesign.diagnosis`).

Calibrates the nominal model (MODEL, else the one built from the campaign's ``[rig]`` facts)
on the training runs in two stages, localises the held-out gap (SIDF and time domain),
refits every candidate effect of the library (in parallel: a local process pool, or the dask
cluster at ``--scheduler``; ``serial`` for a plain loop), selects effects greedily under the
significance rule and writes the JSON of the fixed schema (``--json``) and a PDF with the
diagnosis chapter and its heat maps (``--report``, Typst, written atomically). Progress goes to
stderr.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import InputError
from ..io import atomic_write
from .shared import count, finite


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("diagnose", parents=[parents["common"]],
                              help="sim-to-real gap: where, which unmodelled effect, how much")
    p.add_argument("campaign", metavar="CAMPAIGN", help="campaign folder or campaign.toml")
    p.add_argument("--model", metavar="MODEL",
                   help="nominal model file (default: built from the campaign's [rig] facts)")
    p.add_argument("--json", metavar="FILE", help="write the diagnosis as JSON")
    p.add_argument("--report", metavar="FILE.pdf",
                   help="write a PDF report of the diagnosis (tables, heat maps)")
    p.add_argument("--workers", type=count(1, 256), metavar="N", help="local worker processes")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="dask scheduler address (or 'serial', 'local'; default local)")
    p.add_argument("--candidates", nargs="+", metavar="NAME",
                   help="candidate effects to try (default: the whole library)")
    p.add_argument("--nominal-params", nargs="+", metavar="PARAM",
                   help="nominal parameters to calibrate (default: those of the grey-box fit)")
    p.add_argument("--f-max", type=finite, metavar="HZ", help="highest SIDF frequency used")
    p.set_defaults(func=cmd_diagnose)


def cmd_diagnose(args: argparse.Namespace) -> int:
    """``hydrodesign diagnose``."""
    from ..diagnosis import diagnose
    from ..diagnosis.calibration import DEFAULT_NOMINAL
    from ..identification.campaign import read_campaign

    if args.report and not args.report.lower().endswith(".pdf"):
        raise InputError(f"--report {args.report}: the report is a PDF; give a file name "
                         f"ending in .pdf")
    campaign = read_campaign(args.campaign)
    text, where = None, "<model>"
    if args.model:
        try:
            with open(args.model, encoding="utf-8") as fh:
                text = fh.read()
        except OSError as err:
            raise InputError(f"--model {args.model}: cannot read ({err})") from None
        where = args.model
    d = diagnose(campaign, text, where, candidates=args.candidates,
                 nominal_params=args.nominal_params or DEFAULT_NOMINAL, f_max=args.f_max,
                 scheduler=args.scheduler, workers=args.workers,
                 progress=lambda s: print(s, file=sys.stderr))
    out = d.as_json()
    print(f"nominal gap (held-out, noise units): {d.nominal_gap:.3g} (SIDF "
          f"{d.nominal_gap_sidf:.3g}, time domain {d.nominal_gap_time:.3g})")
    for c in d.candidates:
        flag = "selected" if c.name in d.selected else ""
        print(f"  {c.name:16s} gap {c.gap_after:8.3g}  shrink {c.shrink:+.2f}  spread "
              f"{c.threshold:.3g}  {flag}")
    print(f"selected: {', '.join(d.selected) or 'nothing'}; remaining gap "
          f"{d.remaining_gap:.3g} ({'explained' if d.explained else 'UNEXPLAINED'})")
    if not d.explained and d.remaining_regions:
        g = d.remaining_regions[0]
        print(f"  the remaining gap lies mostly in {g.signal}, {g.f_lo_hz:g}-{g.f_hi_hz:g} Hz, "
              f"amplitude {g.amplitude:g}: {g.gain_error_db:+.2f} dB, "
              f"{g.phase_error_deg:+.1f} deg")
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump(out, fh, indent=2)
        print(f"wrote {args.json}")
    if args.report:
        write_report(d, text, where, args.report, campaign)
        print(f"wrote {args.report}")
    return 0


def write_report(d, model_text: str | None, where: str, path: str, campaign) -> None:
    """The PDF of the diagnosis ``d``: title page, contents and the diagnosis chapter of
    :mod:`hydrodesign.report.diagnosis_chapter`, typeset by the report machinery (atomic)."""
    from ..diagnosis import nominal_model_text
    from ..modelfile import loads_model
    from ..report.chapters import contents, title_page
    from ..report.diagnosis_chapter import chapter_of
    from ..report.document import render_report

    if model_text is None:
        model_text, where = nominal_model_text(campaign), f"nominal model of {campaign.name}"
    system, info = loads_model(model_text, where)

    def progress(message: str, done: int, total: int) -> None:
        print(f"report [{done}/{total}] {message}", file=sys.stderr)

    render_report(system, info, path, progress=progress,
                  chapters=[title_page, contents, chapter_of(d)])

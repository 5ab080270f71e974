"""``hydrodesign sidf`` and ``hydrodesign model from-campaign``: measurement campaigns.

- ``sidf CAMPAIGN --csv FILE [--png FILE] [--harmonics K] [--transients free-mode|none]`` —
  the SIDF of every stepped-sine run (:func:`hydrodesign.identification.sidf.estimate_sidf`;
  by default a lightly damped free oscillation found in a run is removed, ``none`` gives the
  plain Fourier estimate), with progress on stderr (:mod:`hydrodesign.progress`); CSV columns
  ``run,output,frequency_hz,amplitude,gain,phase_deg,distortion``; the runs with a free
  oscillation removed are listed with its frequency; ``--png`` the gain and phase maps
  (:meth:`~hydrodesign.identification.sidf.SidfTable.plot`);
- ``model from-campaign CAMPAIGN --out MODEL.toml`` — the nominal model of the rig from its
  ``[rig]`` facts (:func:`hydrodesign.identification.rig_model.model_from_campaign`).

CAMPAIGN is a campaign folder (or its ``campaign.toml``) in the format of DATA_FORMAT.md.
"""

from __future__ import annotations

import argparse

from ..io import write_text
from .shared import count

#: The most harmonics ``sidf --harmonics`` projects each segment on (the work grows with them).
MAX_HARMONICS = 100


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("sidf", parents=[parents["common"]],
                              help="describing functions of a campaign's stepped-sine runs")
    p.add_argument("campaign", metavar="CAMPAIGN", help="campaign folder or campaign.toml")
    p.add_argument("--csv", required=True, metavar="FILE", help="write the SIDF table here")
    p.add_argument("--png", metavar="FILE", help="amplitude × frequency maps")
    p.add_argument("--harmonics", type=count(1, MAX_HARMONICS), default=5, metavar="K",
                   help=f"harmonics for the distortion (1..{MAX_HARMONICS}, default 5)")
    p.add_argument("--transients", choices=("free-mode", "none"), default="free-mode",
                   help="remove a lightly damped free oscillation of the loop where one is "
                        "found (default), or none: the plain Fourier estimate")
    p.set_defaults(func=cmd_sidf)

    p = subparsers.add_parser("model", parents=[parents["common"]],
                              help="model files from other sources (from-campaign)")
    sub = p.add_subparsers(dest="model_command", metavar="ACTION", parser_class=type(p))
    sub.required = True
    q = sub.add_parser("from-campaign", parents=[parents["common"]],
                       help="the nominal model of a campaign's rig from its [rig] facts")
    q.add_argument("campaign", metavar="CAMPAIGN", help="campaign folder or campaign.toml")
    q.add_argument("--out", required=True, metavar="MODEL.toml", help="model file to write")
    q.set_defaults(func=cmd_model_from_campaign)


def cmd_sidf(args: argparse.Namespace) -> int:
    """``hydrodesign sidf``."""
    from ..identification.campaign import read_campaign
    from ..identification.sidf import estimate_sidf
    from ..progress import Progress

    bar = Progress(1, "sidf")
    try:
        table = estimate_sidf(read_campaign(args.campaign), harmonics=args.harmonics,
                              transients=args.transients,
                              progress=lambda what, done, total: bar.update(done, what, total))
    finally:
        bar.close()
    table.to_csv(args.csv)
    print(f"wrote {args.csv} ({len(table)} points, {len(table.runs)} runs)")
    for run in table.runs:
        free = sorted({(r.frequency_hz, r.free_mode_hz) for r in table.select(run)
                       if r.free_mode_hz == r.free_mode_hz})
        if free:
            lo, hi = min(f for _, f in free), max(f for _, f in free)
            print(f"  {run}: free oscillation at {lo:.3g}–{hi:.3g} Hz removed from "
                  f"{len(free)} of {len({r.frequency_hz for r in table.select(run)})} "
                  f"segments")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        table.plot(args.png)
        print(f"wrote {args.png}")
    return 0


def cmd_model_from_campaign(args: argparse.Namespace) -> int:
    """``hydrodesign model from-campaign``."""
    from ..identification.campaign import read_campaign
    from ..identification.rig_model import model_from_campaign
    from ..modelfile import loads_model

    text = model_from_campaign(read_campaign(args.campaign))
    loads_model(text, args.out)  # refuse to write a model that does not load
    write_text(args.out, text)
    print(f"wrote {args.out}")
    return 0

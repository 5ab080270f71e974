"""``hydrodesign study NAME [--out DIR] [--quick] [--scheduler ADDRESS] [--workers N] [--pdf]``
and ``hydrodesign study --list``: run a design study of the repository's ``studies/`` folder
(:mod:`hydrodesign.study`).

A run writes the study's figures and CSVs into ``--out`` (default ``out/studies/NAME``), its
report section ``section.typ`` (and with ``--pdf`` the section typeset alone, ``section.pdf``),
and prints its numbers and conclusions. Sweeps inside the study run on a local dask cluster, on
the cluster of ``--scheduler ADDRESS``, or in this process with ``--scheduler serial``
(:mod:`hydrodesign.sweep`); the numbers are the same either way.
"""

from __future__ import annotations

import argparse

from ..errors import InputError


def register(subparsers, parents: dict[str, argparse.ArgumentParser]) -> None:
    """Add the ``study`` sub-command."""
    from ..study import add_run_options

    p = subparsers.add_parser("study", parents=[parents["common"]],
                              help="run a design study of studies/ (or --list them)",
                              description=__doc__.split("\n\n")[0].replace("``", ""))
    p.add_argument("name", nargs="?", metavar="NAME", default=None,
                   help="the study (file stem in studies/, see --list)")
    p.add_argument("--list", action="store_true", help="list the studies and exit")
    add_run_options(p, "out/studies/NAME")
    p.set_defaults(func=cmd_study)


def cmd_study(args: argparse.Namespace) -> int:
    """``hydrodesign study``."""
    from ..study import list_studies, print_result, run_study

    if args.list:
        if args.name is not None:
            raise InputError("study: give either NAME or --list, not both")
        studies = list_studies()
        width = max((len(s.name) for s in studies), default=0) + 2
        for s in studies:
            print(f"{s.name:{width}s} {s.summary}")
        return 0
    if args.name is None:
        raise InputError("study: give a study NAME or --list (see `hydrodesign study --help`)")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"study: --workers must be at least 1, not {args.workers}")
    result = run_study(args.name, args.out, args.quick, args.scheduler, args.workers, args.pdf)
    print_result(result)
    for path in result["section"]:
        print(f"wrote {path}")
    return 0

"""Steady-state characteristics of the flapper-nozzle stage — seed Section 2.2.5, Figs. 2.9, 2.10.

The study is :mod:`hydrodesign.studies.flapper_nozzle`, installed with the package (the report
runs it); this script runs it from the repository:
``python studies/flapper_nozzle.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

from pathlib import Path

from hydrodesign.studies import flapper_nozzle as _study
from hydrodesign.studies.flapper_nozzle import *  # noqa: F403 - the study's names, for scripts and tests
from hydrodesign.study import study_main

NAME = _study.NAME
__doc__ = _study.__doc__  # noqa: A001 - the study's full docstring, for its report section


def run(out_dir: Path, quick: bool = False) -> dict:
    """:func:`hydrodesign.studies.flapper_nozzle.run`."""
    return _study.run(out_dir, quick)


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--out DIR`` (default ``out/studies/flapper_nozzle``), ``--quick``."""
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

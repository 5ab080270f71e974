"""Spool flow characteristics of the pilot valve — seed Section 2.2.5, Figs. 2.13–2.16.

The study is :mod:`hydrodesign.studies.spool_flow`, installed with the package (the report
runs it); this script runs it from the repository:
``python studies/spool_flow.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

from pathlib import Path

from hydrodesign.studies import spool_flow as _study
from hydrodesign.studies.spool_flow import *  # noqa: F403 - the study's names, for scripts and tests
from hydrodesign.study import study_main

NAME = _study.NAME
__doc__ = _study.__doc__  # noqa: A001 - the study's full docstring, for its report section


def run(out_dir: Path, quick: bool = False) -> dict:
    """:func:`hydrodesign.studies.spool_flow.run`."""
    return _study.run(out_dir, quick)


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--out DIR`` (default ``out/studies/spool_flow``), ``--quick``."""
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

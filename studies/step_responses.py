"""Step responses of the pilot valve with the effects switched on one by one — seed Section
2.2.5, Figs. 2.17 and 2.18.

The study is :mod:`hydrodesign.studies.step_responses`, installed with the package (the report
runs it); this script runs it from the repository:
``python studies/step_responses.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

from pathlib import Path

from hydrodesign.studies import step_responses as _study
from hydrodesign.studies.step_responses import *  # noqa: F403 - the study's names, for scripts and tests
from hydrodesign.study import study_main

NAME = _study.NAME
__doc__ = _study.__doc__  # noqa: A001 - the study's full docstring, for its report section


def run(out_dir: Path, quick: bool = False) -> dict:
    """:func:`hydrodesign.studies.step_responses.run`."""
    return _study.run(out_dir, quick)


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--out DIR`` (default ``out/studies/step_responses``), ``--quick``."""
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

"""Torque-motor non-linearity of the pilot valve — seed Section 2.2.5, Fig. 2.8.

The study is :mod:`hydrodesign.studies.torque_motor`, installed with the package (the report
runs it); this script runs it from the repository:
``python studies/torque_motor.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

from pathlib import Path

from hydrodesign.studies import torque_motor as _study
from hydrodesign.studies.torque_motor import *  # noqa: F403 - the study's names, for scripts and tests
from hydrodesign.study import study_main

NAME = _study.NAME
__doc__ = _study.__doc__  # noqa: A001 - the study's full docstring, for its report section


def run(out_dir: Path, quick: bool = False) -> dict:
    """:func:`hydrodesign.studies.torque_motor.run`."""
    return _study.run(out_dir, quick)


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--out DIR`` (default ``out/studies/torque_motor``), ``--quick``."""
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

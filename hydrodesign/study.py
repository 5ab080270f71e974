"""The command line every study in ``studies/`` shares: ``--out DIR`` and ``--quick``.

A study is a script with ``NAME``, a module docstring and ``run(out_dir, quick) -> dict`` that
returns ``{"numbers": {...}, "conclusions": [...], "figures": [...], "csv": [...]}``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

StudyRun = Callable[[Path, bool], dict]


def study_main(name: str, run: StudyRun, doc: str | None,
               argv: list[str] | None = None) -> dict:
    """Parse ``--out``/``--quick``, run the study, print its numbers and conclusions."""
    ap = argparse.ArgumentParser(prog=f"studies/{name}.py",
                                 description=(doc or name).strip().splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/studies") / name,
                    help=f"output folder (default out/studies/{name})")
    ap.add_argument("--quick", action="store_true", help="coarser grids, for a fast look")
    args = ap.parse_args(argv)
    result = run(args.out, args.quick)
    width = max((len(k) for k in result["numbers"]), default=0) + 2
    for key, value in result["numbers"].items():
        print(f"{key:{width}s} {value:.6g}")
    print("\n".join(f"- {c}" for c in result["conclusions"]))
    return result

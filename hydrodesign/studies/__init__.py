"""The design studies that ship with the package: the seed's Section 2.2.5 valve
non-linearity studies the report runs (:mod:`.torque_motor`, :mod:`.flapper_nozzle`,
:mod:`.spool_flow`, :mod:`.step_responses`), and the contract every study keeps.

A study is a module with ``NAME``, a docstring (first line: what it shows) and
``run(out_dir, quick) -> dict`` that returns ``{"numbers": {name: float}, "conclusions":
[str, ...], "figures": [path, ...], "csv": [path, ...]}`` (:func:`check_result`). The scripts
of the repository's ``studies/`` folder keep the same contract; :mod:`hydrodesign.study`
finds them, runs them and writes their report sections.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_path, atomic_write

#: the keys of the dict a study's ``run`` returns
RESULT_KEYS = ("numbers", "conclusions", "figures", "csv")


class StudyError(RuntimeError):
    """A study script broke its contract (``run`` missing, or a malformed result)."""


def check_result(result: Any, where: str) -> dict:
    """``result`` of a study's ``run`` if it has the contract's shape; StudyError otherwise."""
    if not isinstance(result, Mapping):
        raise StudyError(f"{where}: run() returned {type(result).__name__}, not a dict")
    missing = [k for k in RESULT_KEYS if k not in result]
    if missing:
        raise StudyError(f"{where}: run() result lacks {', '.join(missing)}")
    if not isinstance(result["numbers"], Mapping):
        raise StudyError(f"{where}: 'numbers' must be a dict of name -> number")
    for key, value in result["numbers"].items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            try:
                float(value)
            except (TypeError, ValueError):
                raise StudyError(f"{where}: number {key!r} is {value!r}, not a number") from None
    for key in ("conclusions", "figures", "csv"):
        if isinstance(result[key], str | bytes) or not isinstance(result[key], Sequence):
            raise StudyError(f"{where}: {key!r} must be a list")
    return dict(result)


def doc_paragraph(doc: str | None) -> tuple[str, str]:
    """(title, first paragraph after it) of a study docstring; the title is its first
    paragraph (the summary line, possibly wrapped), whitespace collapsed."""
    paragraphs = [" ".join(p.split()) for p in (doc or "").strip().split("\n\n")]
    paragraphs = [p for p in paragraphs if p]
    return (paragraphs[0] if paragraphs else "",
            paragraphs[1] if len(paragraphs) > 1 else "")


def write_unit_table(path: Path, rows: Sequence[Mapping[str, Any]],
                     units: Sequence[str]) -> None:
    """A study's table as CSV, written atomically: the rows' keys, then a row of their units,
    then one row per result."""
    keys = list(rows[0])
    if len(units) != len(keys):
        raise ValueError(f"{path}: {len(units)} units for {len(keys)} columns")
    with atomic_write(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        w.writerow(list(units))
        for r in rows:
            w.writerow([r[k] for k in keys])


def write_residue_surfaces(out_dir: Path, name: str, figure: str, axes: Sequence[np.ndarray],
                           full: np.ndarray, linear: np.ndarray, columns: Sequence[str],
                           labels: Sequence[str], suptitle: str) -> tuple[Path, Path]:
    """The two surfaces of a non-linearity study on a 2-D grid (the seed's Figs. 2.8 and 2.11):
    the normalised quantity ``full`` and its residue ``full − linear`` over ``axes`` (two grids
    of the same shape), written as ``<name>.csv`` (``columns``: the two axes, full, linear,
    residue; one row per grid point) and ``<name>_<figure>.png`` (``labels``: the two axes'
    and the quantity's axis labels). Returns the two paths."""
    from matplotlib.figure import Figure

    residue = full - linear
    out_dir.mkdir(parents=True, exist_ok=True)
    table = out_dir / f"{name}.csv"
    with atomic_write(table, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(columns))
        for row in zip(axes[0].ravel(), axes[1].ravel(), full.ravel(), linear.ravel(),
                       residue.ravel(), strict=True):
            w.writerow([f"{val:.6g}" for val in row])
    png = out_dir / f"{name}_{figure}.png"
    fig = Figure(figsize=(11, 4.8))
    for k, (z, title, zlabel) in enumerate((
            (full, "with linear contribution", labels[2]),
            (residue, "linear contribution subtracted", f"residue of {labels[2]}"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.plot_surface(axes[0], axes[1], z, cmap="viridis", linewidth=0.2, edgecolor="k",
                        alpha=0.9)
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_zlabel(zlabel, labelpad=8)
        ax.set_title(title)
        ax.view_init(elev=25, azim=-60)
    fig.suptitle(suptitle)
    fig.subplots_adjust(left=0.02, right=0.95, wspace=0.15)
    with atomic_path(png) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return table, png

"""Heat maps of the held-out gap: per output signal, the noise-normalised SIDF residual
|r| = √((Re r)² + (Im r)²)/√2 (:func:`hydrodesign.diagnosis.gap.weighted_residuals`) over
frequency (octave bands, columns) × excitation amplitude and piston position (one row per
held-out run, labelled by its amplitude level and position), colour on a log scale in noise
units (1 = the measurement noise).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np


def heat_grid(score, levels: Mapping[str, float]) -> dict[str, tuple[list[str], list[float],
                                                                      np.ndarray]]:
    """Per signal: (row labels, octave band lower edges [Hz], RMS |r| per cell (nan: no
    point)) of the SIDF part of ``score`` (a :class:`~hydrodesign.diagnosis.gap.Score`)."""
    from .gap import weighted_residuals

    res = score.sidf if score is not None else None
    if res is None or not res.points:
        return {}
    r = weighted_residuals(res)
    mag = np.sqrt(np.sum(r ** 2, axis=1) / 2.0)
    out = {}
    for sig in dict.fromkeys(p.output for p in res.points):
        idx = [i for i, p in enumerate(res.points) if p.output == sig]
        keys = sorted(dict.fromkeys(
            (res.points[i].setup, res.points[i].position if res.points[i].position is not None
             else -1.0, levels.get(res.points[i].run, 0.0), res.points[i].run) for i in idx))
        bands = sorted({math.floor(math.log2(res.points[i].frequency_hz)) for i in idx})
        grid = np.full((len(keys), len(bands)), np.nan)
        acc: dict[tuple[int, int], list[float]] = {}
        for i in idx:
            p = res.points[i]
            row = next(k for k, key in enumerate(keys) if key[3] == p.run)
            col = bands.index(math.floor(math.log2(p.frequency_hz)))
            acc.setdefault((row, col), []).append(float(mag[i]))
        for (a, b), v in acc.items():
            grid[a, b] = math.sqrt(float(np.mean(np.square(v))))
        labels = [("valve" if setup == "valve" else "act.") + f" a={lvl:.2g}" +
                  ("" if pos < 0 else f" x={pos:.2f}") for setup, pos, lvl, _ in keys]
        out[f"{sig} ({keys[0][0]})" if len({k[0] for k in keys}) == 1 else sig] = \
            (labels, [2.0 ** b for b in bands], grid)
    return out


def heatmap_figure(diagnosis, path: str | None = None, which: str = "both"):
    """The heat maps of ``diagnosis`` (calibrated model on top, final model below when it
    differs; ``which``: ``"nominal"``, ``"final"`` or ``"both"``); written to ``path``
    atomically if given. Returns the matplotlib figure (None without SIDF data)."""
    import matplotlib

    if path:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from hydrodesign.io import atomic_path

    rows = []
    if which in ("nominal", "both"):
        rows.append(("calibrated nominal model", diagnosis.nominal_score))
    if which in ("final", "both") and diagnosis.selected:
        rows.append((f"with {', '.join(diagnosis.selected)}", diagnosis.final_score))
    grids = [(t, heat_grid(s, diagnosis.levels)) for t, s in rows]
    grids = [(t, g) for t, g in grids if g]
    if not grids:
        return None
    sigs = list(grids[0][1])
    vals = np.concatenate([g[k][2][np.isfinite(g[k][2])] for _, g in grids for k in g])
    norm = LogNorm(vmin=max(0.3, float(np.min(vals))), vmax=max(3.0, float(np.max(vals))))
    fig, axes = plt.subplots(len(grids), len(sigs), squeeze=False, layout="constrained",
                             figsize=(3.6 * len(sigs) + 1.2, 2.8 * len(grids) + 0.6))
    im = None
    for i, (title, g) in enumerate(grids):
        for j, sig in enumerate(sigs):
            ax = axes[i, j]
            if sig not in g:
                ax.axis("off")
                continue
            labels, f_lo, grid = g[sig]
            im = ax.imshow(grid, aspect="auto", norm=norm, cmap="magma_r",
                           interpolation="nearest")
            ax.set_xticks(range(len(f_lo)))
            ax.set_xticklabels([f"{f:g}" for f in f_lo], fontsize=6, rotation=90)
            ax.set_yticks(range(len(labels)))
            ax.set_yticklabels(labels, fontsize=6)
            ax.set_title(f"{sig}\n{title}", fontsize=7)
            ax.set_xlabel("octave band from [Hz]", fontsize=7)
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.8, label="held-out |r| [noise units]")
    if path:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=150, format=str(path).rsplit(".", 1)[-1])
    return fig

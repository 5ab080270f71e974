"""Report figures (matplotlib, SVG): styled to match the Typst body (Computer Modern, 9 pt).

Figures are written with the non-interactive Agg backend into the report's work directory;
text in SVGs is converted to paths so that the PDF does not depend on installed fonts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io import atomic_path

_STYLE = {
    "font.family": "serif",
    "font.serif": ["cmr10", "DejaVu Serif"],
    "mathtext.fontset": "cm",
    "axes.formatter.use_mathtext": True,
    "axes.unicode_minus": True,
    "font.size": 9.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.linewidth": 0.6,
    "grid.linewidth": 0.4,
    "lines.linewidth": 1.2,
    "svg.fonttype": "path",
    "svg.hashsalt": "hydrodesign",  # reproducible SVG ids
}

#: line colours of the three operating points (colour-blind safe, Okabe–Ito)
COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9")
#: line styles, so that coinciding curves (symmetric positions) stay visible
STYLES = ("-", "--", "-.", ":")


@dataclass(frozen=True)
class Curve:
    """One frequency response to draw: ``h`` (complex) at ``f_hz``, already in display units."""

    f_hz: np.ndarray
    h: np.ndarray
    label: str
    marker_hz: float | None = None  # e.g. the analytic ω_h/2π, drawn as a dotted line


def bode_figure(curves: Sequence[Curve], path: Path, magnitude_label: str,
                marker_label: str | None = None) -> Path:
    """Magnitude (dB) and phase (deg) against frequency (Hz), one line per curve; SVG at
    ``path`` (written atomically). Returns ``path``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    with plt.rc_context(_STYLE):
        fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(6.3, 4.0),
                                         gridspec_kw={"height_ratios": (3, 2), "hspace": 0.08})
        for k, c in enumerate(curves):
            colour = COLOURS[k % len(COLOURS)]
            mag = 20.0 * np.log10(np.maximum(np.abs(c.h), 1e-300))
            phase = np.degrees(np.unwrap(np.angle(c.h)))
            # anchor the unwrapped phase to (−270°, 90°] at the lowest frequency, so that an
            # integrator starts at −90° and a differentiator at +90°
            phase -= 360.0 * np.ceil((phase[0] - 90.0) / 360.0)
            style = STYLES[k % len(STYLES)]
            ax_m.semilogx(c.f_hz, mag, color=colour, linestyle=style, label=c.label)
            ax_p.semilogx(c.f_hz, phase, color=colour, linestyle=style)
            if c.marker_hz is not None and np.isfinite(c.marker_hz):
                for ax in (ax_m, ax_p):
                    ax.axvline(c.marker_hz, color=colour, linestyle=":", linewidth=0.9)
        ax_m.set_ylabel(magnitude_label)
        ax_p.set_ylabel("phase [deg]")
        ax_p.set_xlabel("frequency [Hz]")
        lo, hi = ax_p.get_ylim()
        step = 180.0 if hi - lo > 540 else 90.0 if hi - lo > 200 else 45.0
        ax_p.set_yticks(np.arange(np.floor(lo / step) * step, hi + 1e-9, step))
        for ax in (ax_m, ax_p):
            ax.grid(True, which="major", alpha=0.45)
            ax.grid(True, which="minor", alpha=0.15)
            ax.set_xlim(curves[0].f_hz[0], curves[0].f_hz[-1])
        handles, labels = ax_m.get_legend_handles_labels()
        if marker_label:
            from matplotlib.lines import Line2D

            handles.append(Line2D([], [], color="0.3", linestyle=":", linewidth=0.9))
            labels.append(marker_label)
        ax_m.legend(handles, labels, loc="best", frameon=True, framealpha=0.9,
                    edgecolor="0.8")
        fig.align_ylabels((ax_m, ax_p))
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="svg", bbox_inches="tight", metadata={"Date": None})
        plt.close(fig)
    return path

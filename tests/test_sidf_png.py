"""``hydrodesign sidf --png``: the describing-function maps as a readable grid, with progress.

Facts from outside the plotting code: the PNG is a real image (PNG signature, decoded by
Pillow) of one panel pair per output on a grid of at most three columns (so its height grows
with the outputs and its width stays bounded); the runs' legend lies below the axes, off the
data (its bounding box does not overlap any axes); with stderr not a terminal the command
writes one-line progress updates there (:mod:`hydrodesign.progress`), the last one at the
total number of steps.
"""

from __future__ import annotations

import functools
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "example_c"
#: one valve run (output x_m) and one actuator run (six outputs), the stepped-sine runs kept
RUNS = ("runs/valve_sine_a002.csv.gz", "runs/act_sine_x057_a050.csv.gz")

needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="shared example campaigns missing")


def _small_campaign(folder: Path) -> Path:
    """example_c's campaign file with only :data:`RUNS`, the run files copied (a campaign
    refuses links out of its folder)."""
    text = (DATA / "campaign.toml").read_text(encoding="utf-8")
    head, *blocks = text.split("[[runs]]")
    kept = [b for b in blocks if re.search(r'file = "([^"]+)"', b).group(1) in RUNS]
    assert len(kept) == len(RUNS)
    (folder / "runs").mkdir(parents=True)
    for run in RUNS:
        shutil.copyfile(DATA / run, folder / run)
    (folder / "campaign.toml").write_text(head + "".join("[[runs]]" + b for b in kept),
                                          encoding="utf-8")
    return folder


@needs_data
def test_sidf_png_is_a_grid_with_the_legend_off_the_data(tmp_path, capsys, monkeypatch):
    import hydrodesign.progress as progress
    from hydrodesign.cli import main
    from hydrodesign.identification.sidf import SidfTable

    # every update printed (the default prints at most one per 10 s, none in the first 10 s)
    monkeypatch.setattr(progress, "Progress", functools.partial(progress.Progress,
                                                                interval=0.0))
    plotted = []
    plot = SidfTable.plot
    monkeypatch.setattr(SidfTable, "plot", lambda self, *a, **kw: plotted.append(self) or
                        plot(self, *a, **kw))
    camp = _small_campaign(tmp_path / "campaign")
    png, csv = tmp_path / "sidf.png", tmp_path / "sidf.csv"
    assert main(["sidf", str(camp), "--csv", str(csv), "--png", str(png),
                 "--transients", "none"]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("sidf: ")]
    assert lines and lines[-1].startswith(f"sidf: {len(RUNS)}/{len(RUNS)} (100 %)"), err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(png) as im:
        width, height = im.size
        pixels = np.asarray(im.convert("L"), dtype=float)
    # the outputs of both runs on at most three columns: the picture stays about as tall as
    # wide instead of one long strip of panels
    (table,) = plotted
    n_out = len(table.outputs)
    assert n_out > 3 and width / height < 2.0 and 1000 < width < 3000
    assert pixels.std() > 20  # drawn, not blank

    fig = plot(table)
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        (legend,) = fig.legends
        box = legend.get_window_extent(renderer)
        axes = fig.axes
        assert len(axes) == 2 * n_out  # |N| over phase per output
        columns = {round(ax.get_position().x0, 3) for ax in axes}
        assert len(columns) == 3
        for ax in axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), ax.get_title()
        assert {t.get_text().split(" ")[0] for t in legend.get_texts()} == \
            {r.rsplit("/", 1)[-1].split(".")[0] for r in RUNS}
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)

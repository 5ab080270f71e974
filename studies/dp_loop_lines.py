"""Lines in the ΔP loop: a loop designed without line dynamics loses stability on the plant
with them once the lines are long enough; a loop designed with the lines keeps its margin.

Build: the default model (three-stage valve, actuator, the two lines of ``[lines]``: 1.6 m to
chamber 1, 0.4 m to chamber 2, 12 mm bore) with both line lengths scaled together, L the
length of line 1 (line 2 = L/4). At each L two plant sets (3 piston positions × valve
bandwidth ±20 %, :func:`hydrodesign.control.plant.plant_cases`, exact CasADi Jacobians):

- *volume*: the lines as dead volume (``--lines volume``, no wave dynamics);
- *lines*: the lines as ``modal:N`` (PHYSICS.md §4, ``components/line.py``) with N the number of
  line modes (2k − 1)c/(4L) below 1 kHz (at least 2): one more than the study
  ``line_modes_needed`` finds enough for 1 dB and 5° against the exact line up to 1 kHz.

The robust fixed-structure ΔP loop (:func:`hydrodesign.control.dp_loop.robust_dp_loop`, the same
NLP as ``hydrodesign control dp-loop``: |S| ≤ 2, |T| ≤ 2 on every plant of the set) is designed
once on the volume set and once on the line set, and both are closed on the line set: closed-loop
stability from the eigenvalues of the exact closed-loop A, and the modulus margin
min_ω |1 + L(jω)| = 1/‖S‖∞ on a dense grid 0.05 Hz … 5 kHz (worst plant).

Decide: the volume plant has no resonance above the hydraulic mode, so its design puts gain
where the line's quarter-wave resonance c/(4L) will be; when that resonance comes down towards
the loop's band the volume design goes unstable. The line-aware design sees the resonance and
trades bandwidth for margin. Measured (full run): the volume design (≈ 47 Hz) stays stable on
the lines up to 0.8 m (c/(4L) = 396 Hz, its modulus margin already down to 0.20) and is
unstable from 1.2 m (264 Hz) on; the line-aware design is stable at every length up to 3.2 m
(99 Hz), with the modulus margin 0.50 of its design up to 1.6 m and 0.34 at 2.4 m (a sharp line
resonance between the NLP's grid frequencies) and 0.48 at 3.2 m, its bandwidth falling from
46 Hz (0.2 m) to 33 Hz (1.6 m) and 12 Hz (3.2 m).

The computation is :func:`hydrodesign.control.line_loop.length_point`.

Run: ``python studies/dp_loop_lines.py [--out DIR] [--quick]`` or
``hydrodesign study dp_loop_lines`` (each length is one or two loop designs; ``--quick``: the
default 1.6 m and 0.4 m).
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from hydrodesign.control.line_loop import length_point
from hydrodesign.io import atomic_path
from hydrodesign.studies import write_unit_table
from hydrodesign.study import study_main

NAME = "dp_loop_lines"
#: line-1 lengths [m] (line 2 at the default ratio 1/4)
LENGTHS = (0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2)
QUICK_LENGTHS = (0.4, 1.6)


def longest(rows: list[dict], key: str) -> dict | None:
    """The row of the longest length up to which every length has ``key`` stable."""
    best = None
    for r in sorted(rows, key=lambda r: r["length_m"]):
        if not r[key]:
            break
        best = r
    return best


def run(out_dir: Path, quick: bool = False) -> dict:
    from hydrodesign.sweep import sweep

    lengths = QUICK_LENGTHS if quick else LENGTHS
    rows = sweep(length_point, [{"length": L} for L in lengths])
    out_dir.mkdir(parents=True, exist_ok=True)
    table = out_dir / "dp_loop_lines.csv"
    write_unit_table(table, rows, ["m", "1", "Hz", "Hz", "1", "1", "Hz", "1", "1"])
    fig = Figure(figsize=(6.3, 3.6))
    ax = fig.add_subplot()
    L = [r["length_m"] for r in rows]
    ax.plot(L, [r["volume_margin"] for r in rows], "o-", label="designed on volume plants")
    ax.plot(L, [r["lines_margin"] for r in rows], "s--", label="designed with the lines")
    for r in rows:
        if not r["volume_stable"]:
            ax.plot(r["length_m"], r["volume_margin"], "x", color="red", markersize=10)
    ax.axhline(0.5, color="0.3", linestyle=":", label="design margin 0.5")
    ax.set_xlabel("line-1 length L [m] (line 2: L/4, 12 mm bore)")
    ax.set_ylabel("modulus margin on the plant with lines")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.45)
    fig.legend(loc="outside right upper", fontsize=8)
    fig_path = out_dir / "dp_loop_lines.png"
    with atomic_path(fig_path) as tmp:
        fig.savefig(tmp, format="png", dpi=150, bbox_inches="tight")
    numbers = {}
    for r in rows:
        tag = f"{r['length_m']:g}m"
        numbers[f"volume_margin_{tag}"] = r["volume_margin"]
        numbers[f"lines_margin_{tag}"] = r["lines_margin"]
        numbers[f"f_line_hz_{tag}"] = r["f_line_hz"]
    conclusions = [
        f"L = {r['length_m']:g} m (first line resonance c/(4L) = {r['f_line_hz']:.0f} Hz, "
        f"modal:{r['modes']}): volume design {r['volume_bw_hz']:.1f} Hz, on the lines "
        f"{'stable' if r['volume_stable'] else 'UNSTABLE'}, modulus margin "
        f"{r['volume_margin']:.2f}; line-aware design {r['lines_bw_hz']:.1f} Hz, "
        f"{'stable' if r['lines_stable'] else 'UNSTABLE'}, margin {r['lines_margin']:.2f}"
        for r in rows]
    for key, what in (("volume_stable", "volume-designed"), ("lines_stable", "line-aware")):
        r = longest(rows, key)
        if r is None:
            conclusions.append(f"the {what} loop is unstable on the lines already at the "
                               f"shortest length, {min(L):g} m")
        else:
            conclusions.append(f"longest length with the {what} loop stable on the lines: "
                               f"{r['length_m']:g} m (first line resonance "
                               f"{r['f_line_hz']:.0f} Hz)")
            numbers[f"longest_stable_{key.split('_')[0]}_m"] = r["length_m"]
    return {"numbers": numbers, "conclusions": conclusions, "figures": [fig_path],
            "csv": [table]}


def main(argv: list[str] | None = None) -> dict:
    return study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

"""Withheld-effect checks of the gap diagnosis: each candidate found on a campaign that hides it.

Campaigns are measured on hydrodesign's own virtual rig (``identification.rig``: the run's
position loop closed around the model, sensor noise) from the nominal model of a rig's facts
(the ``[rig]`` table of ``../shared/data/example_c``) with ordinary parameter error (E −7 %,
M +4 %) and ONE effect of the candidate library switched on at a stated value; plus one clean
campaign (no effect) and one with two effects at once. Each campaign is diagnosed without being
told (``hydrodesign.diagnosis.diagnose``: the campaign and the nominal model only, the whole
library). The check of issue 5: ``selected`` equals the injected effects, the shrink of each
selected effect is at least 0.6, and the clean campaign selects nothing. Every case is measured
on the same campaign structure but the entrained-air case, which adds two runs at a ΔP target
of 80 bar (``study_campaign``): free air lowers the bulk modulus only at low pressure, which
the other runs, the chambers held near 68 and 133 bar by the gravity load, never reach.

The campaign generation and the check are those of ``tests/test_diagnosis_withheld.py``
(loaded from there, one copy); the test runs a few cases on tiny campaigns by default and all
of them as ``slow``. This study runs the full set and reports, per case, what was selected, the
shrinks, the nominal and remaining gap, and a heat map of every candidate's first-round shrink
per case (the diagonal is the injected effect).

Run: ``python studies/diagnosis_withheld.py [--out DIR] [--quick]`` or
``hydrodesign study diagnosis_withheld`` (``--quick``: clean, one effect, the pair).
"""

from __future__ import annotations

import csv
import importlib.util
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hydrodesign.io import atomic_path, atomic_write
from hydrodesign.study import study_main

NAME = "diagnosis_withheld"
ROOT = Path(__file__).resolve().parents[1]


def checks():
    """The test module with the campaign generation and the check (loaded by path)."""
    path = ROOT / "tests" / "test_diagnosis_withheld.py"
    spec = importlib.util.spec_from_file_location("withheld_checks", path)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def run(out_dir: Path, quick: bool = False) -> dict:
    """Every case generated, diagnosed and checked; CSV, heat map, numbers, conclusions."""
    from hydrodesign.diagnosis import LIBRARY

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    w = checks()
    cases = w.QUICK_CASES if quick else w.ALL_CASES
    text = w.nominal_model_text()
    rows, heat = [], np.full((len(cases), len(LIBRARY)), np.nan)
    names = list(LIBRARY)
    for i, case in enumerate(cases):
        d = w.diagnose_case(text, case, w.study_campaign(case))
        problems = w.problems(d, case)
        first = {c.name: c for c in d.candidates if c.round == 1 or not c.significant}
        for c in d.candidates:
            if c.name in names:
                heat[i, names.index(c.name)] = first.get(c.name, c).shrink
        shrinks = {c.name: c.shrink for c in d.candidates if c.significant}
        rows.append({"case": "+".join(case) or "clean", "injected": " ".join(case),
                     "selected": " ".join(d.selected), "nominal_gap": d.nominal_gap,
                     "remaining_gap": d.remaining_gap, "explained": d.explained,
                     "shrinks": " ".join(f"{k}={v:.3f}" for k, v in shrinks.items()),
                     "pass": not problems, "why": "; ".join(problems)})
        print(f"{rows[-1]}", flush=True)
        print("   candidates: " + ", ".join(f"{c.name}:{c.shrink:.2f}{'*' if c.significant else ''}"
                                        f"{c.params}" for c in d.candidates), flush=True)

    csv_path = out_dir / f"{NAME}.csv"
    with atomic_write(csv_path) as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        for r in rows:
            wr.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})

    fig = Figure(figsize=(8.0, 0.45 * len(cases) + 2.0))
    ax = fig.subplots()
    im = ax.imshow(np.clip(heat, -1.0, 1.0), cmap="RdBu", vmin=-1.0, vmax=1.0,
                   aspect="auto")
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(cases)), [r["case"] for r in rows], fontsize=7)
    for i, r in enumerate(rows):
        for n in r["selected"].split():
            ax.text(names.index(n), i, "sel", ha="center", va="center", fontsize=6)
    ax.set_title("first-round shrink 1 − gap_after/nominal_gap per case (clipped to ±1)")
    fig.colorbar(im, ax=ax, fraction=0.03)
    fig.tight_layout()
    fig_path = out_dir / "diagnosis_withheld_heatmap.svg"
    with atomic_path(fig_path) as tmp:
        fig.savefig(tmp, format="svg")

    passed = [r for r in rows if r["pass"]]
    numbers = {"cases": float(len(rows)), "passed": float(len(passed))}
    for r in rows:
        numbers[f"nominal_gap_{r['case']}"] = float(r["nominal_gap"])
        numbers[f"remaining_gap_{r['case']}"] = float(r["remaining_gap"])
    conclusions = [f"{len(passed)} of {len(rows)} withheld-effect cases diagnosed as injected "
                   f"(selected = injected, shrink ≥ 0.6, clean selects nothing)."]
    for r in rows:
        if not r["pass"]:
            conclusions.append(f"{r['case']}: {r['why']} (nominal gap {r['nominal_gap']:.2f}, "
                               f"remaining {r['remaining_gap']:.2f}).")
    return {"numbers": numbers, "conclusions": conclusions, "figures": [fig_path],
            "csv": [csv_path]}


def main(argv: list[str] | None = None) -> None:
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

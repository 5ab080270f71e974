"""How many drain holes a CDH cushion needs: the worst-case ratio of peak deceleration to a*.

Build: the default model's actuator with a closing-drain-hole cushion at end 2
(:class:`~hydrodesign.cushion.CushionSpec`: s_c = 200 mm, the peak-pressure limit the cylinder's
rated pressure × the stated factor, 0.1 m/s at the end cap). For each number of holes n the
design procedure of ``hydrodesign cushion optimise --type cdh --holes n``
(:func:`hydrodesign.cushion.optimise`: the design NLP, the limits checked by full non-linear
simulation) gives the optimised hole pattern and the tuned baseline, n equally spaced equal
holes with their one diameter optimised on the same scenarios and limits.

Figures per n (full-model validation on the design scenarios): the worst ratio of the peak
deceleration to the ideal a* = (v₀² − v_f²)/(2 s_c) of each scenario, for the optimised and
the equal-hole design, the peak pressure against its limit, and whether every design and
unseen scenario met the limits.

Decide: a* is the bound no stop within the cushion can beat; the equal-hole pattern's open
area falls linearly with the penetration where the ideal one falls as √(1 − ξ/s_c)
(PHYSICS.md §7), so it lies above; the gap to a* shrinks with more holes, until the webs
between holes (≥ 2 mm) and the hole-diameter bounds limit it. Few large holes close with a
pressure oscillation of the trapped volume that the design model's mesh does not resolve
(the full model flags it: ``limits met`` false). Measured (quick run, n = 2, 4, 8): the design
NLP finds no feasible point for 2 and 4 holes; with 8 the optimised pattern reaches 1.73 a*
within the limits (478 bar) against 2.54 a* of the best equal holes, and no equal-hole
diameter keeps the 500 bar limit at any of the three counts (884, 677, 517 bar). With 12
holes (one point, :func:`design_point`) the NLP does not converge (no design) while the best
equal holes meet the limits at 1.80 a* (475 bar): the hole-pattern NLP started from the ideal
area's holes is fragile away from 8 holes, which the full sweep shows point by point.

Run: ``python studies/cushion_holes.py [--out DIR] [--quick]`` or
``hydrodesign study cushion_holes`` (each n is one design run of a minute or more; ``--quick``
takes n = 2, 4, 8).
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from hydrodesign.io import atomic_path
from hydrodesign.studies import write_unit_table
from hydrodesign.study import study_main

NAME = "cushion_holes"
HOLES = (2, 3, 4, 6, 8, 10, 12, 14, 16)
QUICK_HOLES = (2, 4, 8)


def design_point(point: dict) -> dict:
    """One n: the design run's worst ratios to a*, peak pressures and the limits (the
    optimised figures NaN where the design NLP finds no feasible point)."""
    from hydrodesign.cushion import (
        CushionSpec,
        best_equal_holes,
        design_scenarios,
        find_actuator,
        limits_met,
        optimise,
        validate_all,
        valve_equivalent,
    )
    from hydrodesign.modelfile import load_model

    system, info = load_model(None)
    spec = CushionSpec(holes=int(point["holes"]))

    def worst(vals) -> float:
        return max(v.peak_deceleration / v.ideal_deceleration for v in vals)

    nan = float("nan")
    try:
        run = optimise(system, info.dae, "cdh", spec)
    except RuntimeError:        # no feasible design: the equal holes alone
        scs = design_scenarios(find_actuator(system).values["M"])
        eq = best_equal_holes(system, spec, scs, valve_equivalent(system, info.dae, spec))
        vals = validate_all(system, eq.geometry, spec, scs)
        return {"holes": spec.holes, "ratio_optimised": nan, "ratio_equal_holes": worst(vals),
                "peak_pressure_bar": nan,
                "peak_pressure_equal_bar": max(v.peak_pressure for v in vals) / 1e5,
                "limit_bar": spec.p_max / 1e5, "limits_met": False,
                "equal_limits_met": all(limits_met(v, spec) for v in vals),
                "equal_hole_diameter_mm": eq.geometry.diameters[0] * 1e3}
    eqv = run.equal_holes_validations
    return {"holes": spec.holes,
            "ratio_optimised": worst(run.validations),
            "ratio_equal_holes": worst(eqv),
            "peak_pressure_bar": max(v.peak_pressure for v in run.validations + run.unseen)
            / 1e5,
            "peak_pressure_equal_bar": max(v.peak_pressure for v in eqv) / 1e5,
            "limit_bar": spec.p_max / 1e5,
            "limits_met": run.limits_met(),
            "equal_limits_met": all(limits_met(v, spec) for v in eqv),
            "equal_hole_diameter_mm": run.equal_holes.diameters[0] * 1e3}


def run(out_dir: Path, quick: bool = False) -> dict:
    from hydrodesign.sweep import sweep

    holes = QUICK_HOLES if quick else HOLES
    rows = sweep(design_point, [{"holes": n} for n in holes])
    out_dir.mkdir(parents=True, exist_ok=True)
    table = out_dir / "cushion_holes.csv"
    write_unit_table(table, rows, ["1", "1", "1", "bar", "bar", "bar", "1", "1", "mm"])
    fig = Figure(figsize=(6.3, 3.6))
    ax = fig.add_subplot()
    n = [r["holes"] for r in rows]
    ax.plot(n, [r["ratio_optimised"] for r in rows], "o-", label="optimised holes")
    ax.plot(n, [r["ratio_equal_holes"] for r in rows], "s--", label="best equal holes")
    bad = [(r["holes"], r[key]) for r in rows
           for key, ok in (("ratio_optimised", "limits_met"), ("ratio_equal_holes",
                                                                "equal_limits_met"))
           if not r[ok] and r[key] == r[key]]
    if bad:
        ax.plot(*zip(*bad, strict=True), "x", color="red", markersize=10,
                label="a limit broken")
    for r in rows:
        if r["ratio_optimised"] != r["ratio_optimised"]:    # NaN: no feasible design
            ax.annotate("no feasible\ndesign", (r["holes"], 1.0), textcoords="offset points",
                        xytext=(0, 8), ha="center", fontsize=7)
    ax.axhline(1.0, color="0.3", linestyle=":", label="ideal a*")
    ax.set_xlabel("number of CDH holes n")
    ax.set_ylabel("worst peak deceleration / a*")
    ax.grid(True, alpha=0.45)
    fig.legend(loc="outside right upper", fontsize=8)
    fig_path = out_dir / "cushion_holes.png"
    with atomic_path(fig_path) as tmp:
        fig.savefig(tmp, format="png", dpi=150, bbox_inches="tight")
    numbers = {}
    for r in rows:
        numbers[f"ratio_optimised_{r['holes']}_holes"] = r["ratio_optimised"]
        numbers[f"ratio_equal_holes_{r['holes']}_holes"] = r["ratio_equal_holes"]
        numbers[f"peak_pressure_bar_{r['holes']}_holes"] = r["peak_pressure_bar"]
    conclusions = [
        f"n = {r['holes']}: optimised {r['ratio_optimised']:.3f} a* (peak pressure "
        f"{r['peak_pressure_bar']:.0f} bar of {r['limit_bar']:.0f}"
        f"{'' if r['limits_met'] else ', a limit broken or no feasible design'}), best equal "
        f"holes {r['ratio_equal_holes']:.3f} a* ({r['peak_pressure_equal_bar']:.0f} bar"
        f"{'' if r['equal_limits_met'] else ', a limit broken'})" for r in rows]
    within = [r for r in rows if r["limits_met"]]
    if within:
        best = min(within, key=lambda r: r["ratio_optimised"])
        conclusions.append(f"lowest worst-case ratio within the limits: "
                           f"{best['ratio_optimised']:.3f} a* with {best['holes']} holes")
    return {"numbers": numbers, "conclusions": conclusions, "figures": [fig_path],
            "csv": [table]}


def main(argv: list[str] | None = None) -> dict:
    return study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

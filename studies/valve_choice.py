"""Valve choice: valve bandwidth and rated flow against the achievable ΔP-loop bandwidth.

Build: the embedded default (``models/simona_actuator.toml``: three-stage valve, 200 L/min at
70 bar, lines as volume) with the valve's dynamics made λ times faster (every valve state
derivative scaled by λ in the linear model, :func:`hydrodesign.control.plant.scale_valve`: the
valve's frequency response is stretched by λ, its flow gain kept) and its rated flow Q_N scaled
by the main-spool port width ``valve.h_m`` (every port flow is proportional to it, seed (2.24)).
The valve bandwidth is reported as its −90° frequency f_v (spool position per command, from the
linearised valve at the trimmed point, times λ). At every grid point, on the plant set "three
piston positions × valve bandwidth λ·(1 ± 20 %)":

- the critical proportional ΔP gain K_c (smallest gain with a closed-loop pole in the right half
  plane, worst position, nominal λ; :func:`hydrodesign.control.dp_loop.critical_gain`);
- the best proportional gain with |S| ≤ 2 and |T| ≤ 2 on every plant of the set, and its
  worst-case ΔP-loop bandwidth (highest gain crossover, Hz);
- the robust fixed-structure dynamic ΔP loop (Ipopt, :func:`~hydrodesign.control.dp_loop.
  robust_dp_loop`) at the same margins, started from the proportional gain with the notch at
  λ·60 … λ·480 Hz in steps of √2 (``--quick``: λ·100, λ·200, λ·400 Hz); the NLP is not convex,
  the best solved, stable start is kept, so its bandwidth is a lower bound of the optimum;
- static sizing numbers: the largest no-load piston speed v_max = Q_N √((P_s − P_T)/Δp_N)/A and
  the largest ΔP slew rate at mid-stroke E(1/V₁ + 1/V₂)·Q_N √((P_s − P_T)/Δp_N).

Decide, from first principles: above the hydraulic resonance ω_h the chambers are a capacitance
between the valve flow and ΔP, so the ΔP loop is L(s) ≈ K·K_q·k_h·G_v(s/λ)/s (K_q the valve flow
gain, k_h = E(1/V₁ + 1/V₂)). Substituting s = λs' shows that K_c ∝ λ/K_q and that the
bandwidth at a fixed modulus margin does not depend on K_q; the error of the approximation is of
order (ω_h/ω_v)², so K_c(2λ)/K_c(λ) − 2 shrinks about fourfold per doubling of λ. Rated flow is
therefore chosen for speed and ΔP slew rate, valve bandwidth for the ΔP loop.

Run: ``python studies/valve_choice.py [--out DIR] [--quick]`` or ``hydrodesign study
valve_choice`` (the grid points run on dask, :mod:`hydrodesign.sweep`).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hydrodesign.io import atomic_path, atomic_write
from hydrodesign.study import study_main
from hydrodesign.sweep import cached, grid_product, sweep

NAME = "valve_choice"
Q_N_LMIN = 200.0        # rated flow of the default's valve at 70 bar (valve.h_m source)
DP_N = 70e5             # rated valve drop [Pa]
MAX_S = MAX_T = 2.0
TOLERANCE = 0.2
#: notch start frequencies of the robust NLP at λ = 1 [Hz], scaled by λ (the NLP is not convex:
#: from 60 to 480 Hz in steps of √2; ``--quick`` uses 100, 200 and 400 Hz only)
NOTCH_STARTS_HZ = tuple(60.0 * 2 ** (k / 2) for k in range(7))
QUICK_STARTS_HZ = (100.0, 200.0, 400.0)
COLUMNS = ("valve_scale", "flow_scale", "f_v_Hz", "Q_N_L_per_min", "K_c_per_bar",
           "K_c_Q_N_bar_L_per_min", "f180_Hz", "K_prop_per_bar", "f_prop_Hz", "f_robust_Hz",
           "robust_status", "robust_stable", "robust_peak_S", "v_max_m_per_s",
           "dp_slew_bar_per_s")


def _model():
    from hydrodesign.modelfile import load_model

    return load_model(None)[1].dae


def critical(cases) -> tuple[float, float]:
    """(K_c [1/Pa], f₁₈₀ [Hz]) of the proportional ΔP loop, worst case over ``cases``: the
    eigenvalue bisection and the frequency of the imaginary-axis crossing."""
    from hydrodesign.control.dp_loop import critical_gain
    from hydrodesign.control.loops import nyquist_critical_gain

    gains = [critical_gain(c) for c in cases]
    k = int(np.argmin(gains))
    f = np.geomspace(1.0, 5000.0, 4000)
    h = cases[k].frf("actuator.dp", 2 * np.pi * f)
    return float(gains[k]), float(nyquist_critical_gain(f, h)[0])


def evaluate(point: dict) -> dict:
    """The numbers of COLUMNS at ``point`` = {valve_scale λ, flow_scale q, optional starts:
    the notch starts at λ = 1 [Hz]}; with ``robust=False`` the NLP is skipped (its columns
    NaN)."""
    from hydrodesign.control.dp_loop import robust_dp_loop
    from hydrodesign.control.plant import plant_cases, stroke_positions, valve_f90_hz

    lam, q = float(point["valve_scale"]), float(point["flow_scale"])
    base = cached(("valve_choice", "dae"), _model)
    f90 = cached(("valve_choice", "f90"), lambda: valve_f90_hz(base))
    dae = base if q == 1.0 else base.with_parameters(
        **{"valve.h_m": q * base.parameter_value("valve.h_m")})
    pos = stroke_positions(dae, 3)
    nominal = plant_cases(dae, pos, valve_scales=(lam,))
    k_c, f180 = critical(nominal)
    row = {"valve_scale": lam, "flow_scale": q, "f_v_Hz": lam * f90,
           "Q_N_L_per_min": q * Q_N_LMIN, "K_c_per_bar": k_c * 1e5,
           "K_c_Q_N_bar_L_per_min": k_c * 1e5 * q * Q_N_LMIN, "f180_Hz": f180}
    if point.get("robust", True):
        cases = plant_cases(dae, pos, valve_scales=(lam * (1 - TOLERANCE), lam * (1 + TOLERANCE)))
        d = robust_dp_loop(cases, max_S=MAX_S, max_T=MAX_T,
                           notch_starts_hz=tuple(lam * f for f in point.get(
                               "starts", NOTCH_STARTS_HZ)))
        row.update(K_prop_per_bar=d.K_proportional * 1e5, f_prop_Hz=d.bandwidth_proportional_hz,
                   f_robust_Hz=d.bandwidth_hz, robust_status=d.status,
                   robust_stable=d.stable,
                   robust_peak_S=max(m["peak_S"] for m in d.metrics))
    else:
        row.update(K_prop_per_bar=np.nan, f_prop_Hz=np.nan, f_robust_Hz=np.nan,
                   robust_status="", robust_stable=False, robust_peak_S=np.nan)
    p = dae.parameter_value
    q_max = q * Q_N_LMIN / 60000.0 * np.sqrt((p("supply.p_s") - p("tank.p_t")) / DP_N)
    x_mid = 0.5 * p("actuator.stroke")
    v1 = p("actuator.V_10") + p("actuator.area_1") * x_mid
    v2 = p("actuator.V_20") + p("actuator.area_2") * (p("actuator.stroke") - x_mid)
    row["v_max_m_per_s"] = q_max / p("actuator.area_1")
    row["dp_slew_bar_per_s"] = p("actuator.E") * (1 / v1 + 1 / v2) * q_max / 1e5
    return row


def grid(quick: bool) -> tuple[list[float], list[float]]:
    """(valve-bandwidth factors λ, rated-flow factors q) of the sweep."""
    if quick:
        return [0.5, 1.0, 2.0], [1.0, 2.0]
    return [0.5, 0.71, 1.0, 1.41, 2.0, 2.83, 4.0], [0.5, 1.0, 2.0]


def _figure(rows: list[dict], path: Path) -> None:
    fig = Figure(figsize=(7.0, 6.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for q in sorted({r["flow_scale"] for r in rows}):
        sel = sorted((r for r in rows if r["flow_scale"] == q), key=lambda r: r["f_v_Hz"])
        fv = [r["f_v_Hz"] for r in sel]
        lab = f"Q_N = {q * Q_N_LMIN:g} L/min"
        ax1.loglog(fv, [r["K_c_Q_N_bar_L_per_min"] for r in sel], "o-", label=lab)
        ax2.loglog(fv, [r["f_robust_Hz"] for r in sel], "o-", label=f"robust, {lab}")
        ax2.loglog(fv, [r["f_prop_Hz"] for r in sel], "s--", label=f"proportional, {lab}")
    ref = max(rows, key=lambda r: r["f_v_Hz"])
    fv = np.array(sorted({r["f_v_Hz"] for r in rows}))
    ax1.loglog(fv, ref["K_c_Q_N_bar_L_per_min"] * fv / ref["f_v_Hz"], "k:", label="∝ f_v")
    ax1.set_ylabel("K_c · Q_N [L/min/bar]")
    ax2.set_ylabel("ΔP-loop bandwidth [Hz]\n(|S| ≤ 2, |T| ≤ 2)")
    ax2.set_xlabel("valve bandwidth f_v (−90°) [Hz]")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="svg")


def run(out_dir: Path, quick: bool = False) -> dict:
    """Sweep λ × q on dask, write the CSV, a figure, numbers and conclusions."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lams, qs = grid(quick)
    starts = QUICK_STARTS_HZ if quick else NOTCH_STARTS_HZ
    points = [{**p, "starts": starts} for p in grid_product(flow_scale=qs, valve_scale=lams)]
    rows = sweep(evaluate, points, desc=NAME)

    csv_path = out_dir / f"{NAME}.csv"
    with atomic_write(csv_path) as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS))
        w.writeheader()
        w.writerows(rows)
    fig_path = out_dir / f"{NAME}.svg"
    _figure(rows, fig_path)

    numbers: dict[str, float] = {}
    for r in rows:
        key = f"lam{r['valve_scale']:g}_Q{r['Q_N_L_per_min']:g}"
        numbers[f"f_v_{key}_Hz"] = r["f_v_Hz"]
        numbers[f"K_c_{key}_per_bar"] = r["K_c_per_bar"]
        numbers[f"f_prop_{key}_Hz"] = r["f_prop_Hz"]
        numbers[f"f_robust_{key}_Hz"] = r["f_robust_Hz"]
    nominal = [r for r in rows if r["flow_scale"] == 1.0]
    nominal.sort(key=lambda r: r["valve_scale"])
    ratios = [b["K_c_per_bar"] / a["K_c_per_bar"] / (b["valve_scale"] / a["valve_scale"])
              for a, b in zip(nominal, nominal[1:], strict=False)]
    by_lam: dict[float, list[dict]] = {}
    for r in rows:
        by_lam.setdefault(r["valve_scale"], []).append(r)

    def spread(key: str) -> float:  # largest relative spread over the rated flows at one λ
        return max((max(r[key] for r in v) - min(r[key] for r in v)) / min(r[key] for r in v)
                   for v in by_lam.values())
    spread_kq = spread("K_c_Q_N_bar_L_per_min")
    prop_spread = spread("f_prop_Hz")
    ref = next(r for r in nominal if r["valve_scale"] == 1.0)
    gain = [r["f_robust_Hz"] / r["f_prop_Hz"] for r in rows]
    ok = all(r["robust_stable"] and r["robust_status"] == "Solve_Succeeded" for r in rows)
    numbers.update(f_v_nominal_Hz=ref["f_v_Hz"], f_prop_nominal_Hz=ref["f_prop_Hz"],
                   f_robust_nominal_Hz=ref["f_robust_Hz"],
                   K_c_linearity_last=ratios[-1] if ratios else np.nan,
                   K_c_Q_N_spread=spread_kq, f_prop_Q_N_spread=prop_spread,
                   robust_over_prop_min=min(gain),
                   v_max_nominal_m_per_s=ref["v_max_m_per_s"],
                   dp_slew_nominal_bar_per_s=ref["dp_slew_bar_per_s"])
    mono = all(all(b["f_robust_Hz"] > a["f_robust_Hz"] for a, b in zip(v, v[1:], strict=False))
               for v in ([r for r in sorted(rows, key=lambda r: r["valve_scale"])
                          if r["flow_scale"] == q] for q in qs))
    per_p = [r["f_prop_Hz"] / r["f_v_Hz"] for r in rows]
    per_r = [r["f_robust_Hz"] / r["f_v_Hz"] for r in rows]
    k_ratio = [r["K_prop_per_bar"] / r["K_c_per_bar"] for r in rows]
    numbers.update(robust_monotone_in_f_v=float(mono))
    conclusions = [
        f"The default valve (f_v = {ref['f_v_Hz']:.0f} Hz, {Q_N_LMIN:g} L/min) allows a ΔP loop "
        f"of {ref['f_prop_Hz']:.1f} Hz with the best proportional gain and "
        f"{ref['f_robust_Hz']:.1f} Hz with the robust dynamic controller (|S| ≤ 2, |T| ≤ 2, "
        f"three positions, valve bandwidth ±{TOLERANCE:.0%}).",
        "The critical proportional gain grows in proportion to the valve bandwidth: "
        "K_c(λ₂)/K_c(λ₁)/(λ₂/λ₁) = " + ", ".join(f"{x:.3f}" for x in ratios)
        + " along the grid, approaching 1 as the valve gets faster than the hydraulic "
        "resonance (the first-principles (ω_h/ω_v)² correction).",
        f"At each valve bandwidth K_c·Q_N is constant within {spread_kq:.1%} over the rated "
        f"flows and the proportional bandwidth does not depend on the rated flow (spread "
        f"{prop_spread:.1%}): rated flow "
        f"sets speed (v_max = {ref['v_max_m_per_s']:.2f} m/s at {Q_N_LMIN:g} L/min) and ΔP slew "
        f"rate ({ref['dp_slew_bar_per_s']:.3g} bar/s), not the small-signal ΔP bandwidth.",
        f"The best proportional gain stays at {min(k_ratio):.2f}–{max(k_ratio):.2f}·K_c, but "
        f"per unit valve bandwidth its loop reaches only f/f_v = {min(per_p):.2f}–"
        f"{max(per_p):.2f} (lower for faster valves: the crossover grows more slowly than the "
        f"gain), the robust loop {min(per_r):.2f}–{max(per_r):.2f}; "
        + ("the robust bandwidth rises with the valve bandwidth at every rated flow."
           if mono else "the robust bandwidth does not rise monotonically everywhere: the NLP "
           "is not convex and its multi-start result is a lower bound (see the CSV)."),
        f"The robust dynamic loop beats the best proportional gain at every grid point by at "
        f"least ×{min(gain):.2f}" + ("" if ok else " (some NLP starts did not solve or some "
                                     "loop is unstable: see robust_status/robust_stable)") + ".",
    ]
    return {"numbers": numbers, "conclusions": conclusions, "figures": [fig_path],
            "csv": [csv_path]}


def main(argv: list[str] | None = None) -> None:
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

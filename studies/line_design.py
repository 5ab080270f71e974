"""Line length and diameter against the first line mode and the ΔP-loop bandwidth margin.

Build: the default model (``models/simona_actuator.toml``) at mid-stroke, zero load, with the
long line ``line_1`` (valve.A → actuator.A) of length L and inner diameter d swept, ``line_2``
as in the file. At each point:

- the first line mode of ``line_1``: the lossless root f₁ = θ₁c/(2πL) of the line with its end
  chamber (tan θ = −(V_c/V_l)θ, output ``line_1.f_1`` of the modal model, PHYSICS.md §4), and
  the damped mode of the linearised model with ``modal:4`` lines (frequency |λ|/2π and
  damping of the mode in which ``line_1``'s first-mode states take part most). With the valve
  nearly a flow source and the chamber between a closed and an open end, f₁ lies between
  c/(4L) and c/(2L), c = √(E/ρ) (PHYSICS.md §4);
- the proportional ΔP loop u = K(Δp_ref − Δp) on the exact-line frequency response u → Δp
  (:func:`hydrodesign.lines.exact_frequency_response`, dissipative four-poles), defined as in
  the study ``line_valve_sweep`` but over every phase crossing (a line resonance can cross
  −180° − k·360° with more gain than the first crossing): critical gain K_c = min 1/|G| over the
  crossings, f₁₈₀ where it occurs, achievable bandwidth f_c (highest crossover below f₁₈₀ of the
  loop at K_c/2, a 6 dB gain margin); the same for the lines as pure volume (``volume``);
- the margin f₁/f_c (f₁ the damped modal frequency): how far the first line mode lies above
  the achievable ΔP bandwidth.

Decide: f₁ falls as 1/L (a wave effect, nearly independent of d); a wider bore adds volume and
lowers the hydraulic stiffness, while a narrow bore adds friction that damps the line modes.
A ΔP loop sees the line once its phase crossover or crossover reach the line resonance.

Run: ``python studies/line_design.py [--out DIR] [--quick]`` or ``hydrodesign study line_design``.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hydrodesign.control.loops import crossings, nyquist_critical_gain
from hydrodesign.io import atomic_path, atomic_write
from hydrodesign.study import study_main

NAME = "line_design"
MODEL = Path(__file__).resolve().parents[1] / "models" / "simona_actuator.toml"
F_HZ = np.geomspace(1.0, 3000.0, 2500)
COLUMNS = ("L_m", "d_mm", "c_over_4L_Hz", "c_over_2L_Hz", "f1_lossless_Hz", "f1_modal_Hz",
           "zeta1_modal", "f180_Hz", "K_c_per_bar", "f_c_Hz", "f180_volume_Hz",
           "K_c_volume_per_bar", "f_c_volume_Hz", "margin_f1_over_fc")






def loop_numbers(f: np.ndarray, h: np.ndarray) -> tuple[float, float, float]:
    """(f₁₈₀ [Hz], K_c [1/Pa], f_c [Hz]) of the proportional loop on the open loop ``h``:
    :func:`critical`, and f_c the highest crossover below f₁₈₀ of the loop at K_c/2."""
    f180, k_c = nyquist_critical_gain(f, h)
    below = f < f180
    found = crossings(f[below], np.log(0.5 * k_c * np.abs(h[below])), 0.0)
    return f180, k_c, (found[-1] if found else float("nan"))


def evaluate(info, length: float, diameter: float) -> dict:
    """The numbers of COLUMNS for ``line_1`` of ``length`` and ``diameter`` [m]."""
    from hydrodesign.core.frequency import bode, modal_table
    from hydrodesign.core.linearise import linearise
    from hydrodesign.core.trim import trim
    from hydrodesign.lines import exact_frequency_response, insert_lines

    lines = [dataclasses.replace(ln, length=length, inner_diameter=diameter)
             if ln.name == "line_1" else ln for ln in info.lines]
    at = dict(info.operating_point)
    dae = insert_lines(info.base, lines, "modal:4").flatten()
    op = trim(dae, at=at)
    ss = linearise(dae, op, inputs=["valve.u"], outputs=["actuator.dp"])
    mode = max((m for m in modal_table(ss, threshold=0.0).modes if m.is_oscillatory),
               key=lambda m: sum(w for n, w in m.states
                                 if n in ("line_1.pi_1", "line_1.phi_1")))
    h_ex = exact_frequency_response(info.base, lines, "valve.u", "actuator.dp", F_HZ,
                                    at=at).response.h
    vol = insert_lines(info.base, lines, "volume").flatten()
    ss_v = linearise(vol, trim(vol, at=at), inputs=["valve.u"], outputs=["actuator.dp"])
    h_v = bode(ss_v, "valve.u", "actuator.dp", f_hz=F_HZ).h
    f180, k_c, f_c = loop_numbers(F_HZ, h_ex)
    f180_v, k_c_v, f_c_v = loop_numbers(F_HZ, h_v)
    c = lines[0].geometry.c
    f1 = op.value("line_1.f_1")
    return {"L_m": length, "d_mm": diameter * 1e3, "c_over_4L_Hz": c / (4 * length),
            "c_over_2L_Hz": c / (2 * length), "f1_lossless_Hz": f1,
            "f1_modal_Hz": mode.freq_hz, "zeta1_modal": mode.damping, "f180_Hz": f180,
            "K_c_per_bar": k_c * 1e5, "f_c_Hz": f_c, "f180_volume_Hz": f180_v,
            "K_c_volume_per_bar": k_c_v * 1e5, "f_c_volume_Hz": f_c_v,
            "margin_f1_over_fc": mode.freq_hz / f_c}


def grid(quick: bool) -> tuple[list[float], list[float]]:
    """(lengths [m], diameters [m]) of the sweep."""
    if quick:
        return [0.8, 1.6, 3.2], [0.012]
    return [0.4, 0.8, 1.6, 2.4, 3.2], [0.008, 0.012, 0.016]


def run(out_dir: Path, quick: bool = False) -> dict:
    """Sweep L × d, write the CSV, a figure, numbers and conclusions."""
    from hydrodesign.modelfile import load_model

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _, info = load_model(MODEL)
    lengths, diameters = grid(quick)
    rows = [evaluate(info, L, d) for d in diameters for L in lengths]

    csv_path = out_dir / f"{NAME}.csv"
    with atomic_write(csv_path) as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS))
        w.writeheader()
        w.writerows(rows)

    fig = Figure(figsize=(7.0, 5.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for d in diameters:
        sel = [r for r in rows if r["d_mm"] == d * 1e3]
        Ls = [r["L_m"] for r in sel]
        ax1.plot(Ls, [r["f1_modal_Hz"] for r in sel], "o-", label=f"f₁, d = {d * 1e3:g} mm")
        ax1.plot(Ls, [r["f_c_Hz"] for r in sel], "s--", label=f"f_c (6 dB GM), d = {d * 1e3:g} mm")
        ax2.plot(Ls, [r["margin_f1_over_fc"] for r in sel], "o-", label=f"d = {d * 1e3:g} mm")
    Lf = np.linspace(min(lengths), max(lengths), 100)
    c = info.lines[0].geometry.c
    ax1.fill_between(Lf, c / (4 * Lf), c / (2 * Lf), color="0.85", label="c/(4L) … c/(2L)")
    ax1.set_yscale("log")
    ax1.set_ylabel("frequency [Hz]")
    ax2.set_ylabel("margin f₁/f_c")
    ax2.set_xlabel("length of line_1 [m]")
    ax1.legend(fontsize=6)
    ax2.legend(fontsize=6)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    fig_path = out_dir / "line_design.svg"
    with atomic_path(fig_path) as tmp:
        fig.savefig(tmp, format="svg")

    numbers: dict[str, float] = {"c_m_per_s": c}
    for r in rows:
        key = f"L{r['L_m']:g}m_d{r['d_mm']:g}mm"
        numbers[f"f1_{key}_Hz"] = r["f1_modal_Hz"]
        numbers[f"f_c_{key}_Hz"] = r["f_c_Hz"]
        numbers[f"margin_{key}"] = r["margin_f1_over_fc"]
    ref = min(rows, key=lambda r: abs(r["L_m"] - 1.6) + abs(r["d_mm"] - 12.0))
    numbers["f_c_volume_ref_Hz"] = ref["f_c_volume_Hz"]
    numbers["K_c_ref_per_bar"] = ref["K_c_per_bar"]
    numbers["K_c_volume_ref_per_bar"] = ref["K_c_volume_per_bar"]
    inside = all(r["c_over_4L_Hz"] < r["f1_lossless_Hz"] < r["c_over_2L_Hz"] for r in rows)
    low = min(r["f1_modal_Hz"] / r["c_over_4L_Hz"] for r in rows)
    worst = min(rows, key=lambda r: r["margin_f1_over_fc"])
    conclusions = [
        ("The first line mode (lossless root) lies between c/(4L) and c/(2L) at every point"
         if inside else "The first line mode (lossless root) leaves c/(4L) … c/(2L) somewhere")
        + f"; the damped modal frequency is at least {low:.3f}·c/(4L) (friction lowers it).",
        f"f₁ falls with length: from {rows[0]['f1_modal_Hz']:.0f} Hz at L = "
        f"{rows[0]['L_m']:g} m to {rows[len(lengths) - 1]['f1_modal_Hz']:.0f} Hz at L = "
        f"{rows[len(lengths) - 1]['L_m']:g} m (d = {rows[0]['d_mm']:g} mm).",
        f"At the model's line (L = {ref['L_m']:g} m, d = {ref['d_mm']:g} mm) the ΔP loop with "
        f"exact lines reaches f_c = {ref['f_c_Hz']:.0f} Hz at 6 dB gain margin (lines as "
        f"volume: {ref['f_c_volume_Hz']:.0f} Hz), K_c = {ref['K_c_per_bar']:.3g}/bar "
        f"(volume: {ref['K_c_volume_per_bar']:.3g}/bar); margin f₁/f_c = "
        f"{ref['margin_f1_over_fc']:.2f}.",
        f"Smallest margin f₁/f_c = {worst['margin_f1_over_fc']:.2f} at L = {worst['L_m']:g} m, "
        f"d = {worst['d_mm']:g} mm.",
    ]
    return {"numbers": numbers, "conclusions": conclusions, "figures": [fig_path],
            "csv": [csv_path]}


def main(argv: list[str] | None = None) -> None:
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

"""ΔP transducer at the valve ports or at the chambers: the u → ΔP response with lines.

Build: the default model (``models/simona_actuator.toml``, ``line_1`` 1.6 m, ``line_2`` 0.4 m,
12 mm bore) at mid-stroke, zero load. Two places for the load-pressure transducer:

- chamber side: Δp = p₁ − p₂ in the cylinder chambers (``actuator.dp``);
- valve side: Δp_v = p_A − p_B at the valve ports, i.e. at the valve ends of the lines.

Both frequency responses from the valve command u are computed with the exact dissipative lines
(:func:`hydrodesign.lines.exact_frequency_response`; the valve-side pressures are the valve port
pressures ``valve.A.p``, ``valve.B.p`` of the cut system, which are the lines' valve-end
pressures, and Δp_v is the difference of the two linear responses at the same operating point)
and with the time-domain model ``modal:4`` (outputs ``line_1.p_valve − line_2.p_valve``).

For a proportional ΔP loop u = K(Δp_ref − Δp_meas) on each (definitions as in the study
``line_valve_sweep``, but over every crossing of −180° − k·360°): critical gain
K_c = min 1/|G(j2πf₁₈₀)| over the crossings, f₁₈₀ where it occurs, and the phase
of each response at the first line mode f₁ of ``line_1`` (the damped modal frequency of the
``modal:4`` model).

Facts used: at low frequency the line is a short capacitance (PHYSICS.md §4), the pressures
along it are nearly equal, and both transducers see the same Δp. The valve end sees the
driving-point impedance P_i/Q_i = (1 + Z_cY_c tanh Γ)/(tanh Γ/Z_c + Y_c) of the line with its
end chamber (``line_exact.chamber_terminated``), whose first zero, lossless θ tan θ = V_l/V_c
with f_a = θc/(2πL), is the series resonance of the line's oil inertance with the chamber
compliance: it lies *below* the first line mode f₁ (the parallel resonance), so the two
transducers part well below f₁, and the valve-side Δp has an anti-resonance between the f_a of
the two lines.

Run: ``python studies/dp_sensor_placement.py [--out DIR] [--quick]`` or
``hydrodesign study dp_sensor_placement``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hydrodesign.control.loops import nyquist_critical_gain
from hydrodesign.io import atomic_path, atomic_write
from hydrodesign.study import study_main

NAME = "dp_sensor_placement"
MODEL = Path(__file__).resolve().parents[1] / "models" / "simona_actuator.toml"






def responses(f: np.ndarray) -> dict:
    """The four FRFs u → Δp (exact/modal × chamber/valve) and the first line mode [Hz]."""
    from hydrodesign.core.frequency import freqresp, modal_table
    from hydrodesign.core.linearise import linearise
    from hydrodesign.core.trim import trim
    from hydrodesign.lines import exact_frequency_response
    from hydrodesign.modelfile import load_model

    _, info = load_model(MODEL)
    at = dict(info.operating_point)

    def exact(out: str) -> np.ndarray:
        return exact_frequency_response(info.base, info.lines, "valve.u", out, f,
                                        at=at).response.h
    ends = {ln.name: ln.from_ for ln in info.lines}
    h = {"exact_chamber": exact("actuator.dp"),
         "exact_valve": exact(f"{ends['line_1']}.p") - exact(f"{ends['line_2']}.p")}
    _, minfo = load_model(MODEL, lines="modal:4")
    dae = minfo.dae
    op = trim(dae, at=at)
    ss = linearise(dae, op, inputs=["valve.u"],
                   outputs=["actuator.dp", "line_1.p_valve", "line_2.p_valve"])
    G = freqresp(*(np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D)), f)
    h["modal_chamber"] = G[0, 0]
    h["modal_valve"] = G[1, 0] - G[2, 0]
    mode = max((m for m in modal_table(ss, threshold=0.0).modes if m.is_oscillatory),
               key=lambda m: sum(w for n, w in m.states
                                 if n in ("line_1.pi_1", "line_1.phi_1")))
    return {"h": h, "f1": mode.freq_hz, "zeta1": mode.damping,
            "c": info.lines[0].geometry.c, "L": max(ln.length for ln in info.lines)}


def run(out_dir: Path, quick: bool = False) -> dict:
    """Both FRFs, the loop numbers of each, CSV and a Bode figure."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    f = np.geomspace(1.0, 2000.0, 1200 if quick else 4000)
    res = responses(f)
    h, f1 = res["h"], res["f1"]

    csv_path = out_dir / f"{NAME}.csv"
    names = list(h)
    with atomic_write(csv_path) as fh:
        w = csv.writer(fh)
        w.writerow(["f_Hz"] + [f"{n}_{q}" for n in names for q in ("dB", "deg")])
        for k in range(f.size):
            w.writerow([f"{f[k]:.6g}"] + [f"{v:.6g}" for n in names
                                          for v in (20 * np.log10(abs(h[n][k])),
                                                    np.degrees(np.angle(h[n][k])))])

    dev = 20 * np.log10(np.abs(h["exact_valve"] / h["exact_chamber"]))
    bad = np.nonzero(np.abs(dev) > 0.5)[0]
    f_agree = float(f[bad[0] - 1]) if bad.size and bad[0] > 0 else float(f[-1] if not bad.size
                                                                          else f[0])
    below = f < f1
    f_dip = float(f[below][np.argmin(dev[below])])
    numbers: dict[str, float] = {"f1_line_1_Hz": f1, "zeta1_line_1": res["zeta1"],
                                 "f_agree_0p5dB_Hz": f_agree, "f_dip_valve_Hz": f_dip,
                                 "dev_at_dip_dB": float(np.min(dev[below]))}
    for n in names:
        f180, k_c = nyquist_critical_gain(f, h[n])
        ph = np.degrees(np.unwrap(np.angle(h[n])))
        numbers[f"f180_{n}_Hz"] = f180
        numbers[f"K_c_{n}_per_bar"] = k_c * 1e5
        numbers[f"phase_at_f1_{n}_deg"] = float(np.interp(np.log(f1), np.log(f), ph))
    ratio = numbers["K_c_exact_valve_per_bar"] / numbers["K_c_exact_chamber_per_bar"]
    numbers["K_c_ratio_valve_over_chamber"] = ratio

    fig = Figure(figsize=(7.0, 5.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    styles = {"exact_chamber": "-", "exact_valve": "-", "modal_chamber": "--",
              "modal_valve": "--"}
    for n in names:
        ax1.semilogx(f, 20 * np.log10(np.abs(h[n]) / 1e5), styles[n], label=n.replace("_", ", "))
        ax2.semilogx(f, np.degrees(np.unwrap(np.angle(h[n]))), styles[n])
    for ax in (ax1, ax2):
        ax.axvline(f1, color="k", lw=0.6, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    ax1.set_ylabel("|Δp/u| [dB re 1 bar]")
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("frequency [Hz]")
    ax1.legend(fontsize=7)
    fig_path = out_dir / "dp_sensor_bode.svg"
    with atomic_path(fig_path) as tmp:
        fig.savefig(tmp, format="svg")

    conclusions = [
        f"The valve-side and chamber-side Δp agree within 0.5 dB from 1 Hz up to "
        f"{f_agree:.0f} Hz only (exact lines); the valve-side response has an anti-resonance "
        f"at {f_dip:.0f} Hz ({numbers['dev_at_dip_dB']:.0f} dB against the chamber side), the "
        f"series resonance of the lines' inertance with the chamber compliance, well below "
        f"the first line mode.",
        f"At the first line mode f₁ = {f1:.0f} Hz (ζ = {res['zeta1']:.3f}) the phase is "
        f"{numbers['phase_at_f1_exact_chamber_deg']:.0f}° at the chambers and "
        f"{numbers['phase_at_f1_exact_valve_deg']:.0f}° at the valve ports.",
        f"Critical proportional ΔP gain: chamber side K_c = "
        f"{numbers['K_c_exact_chamber_per_bar']:.3g}/bar (f₁₈₀ = "
        f"{numbers['f180_exact_chamber_Hz']:.0f} Hz), valve side "
        f"{numbers['K_c_exact_valve_per_bar']:.3g}/bar (f₁₈₀ = "
        f"{numbers['f180_exact_valve_Hz']:.0f} Hz): ratio {ratio:.3g}.",
        f"The modal:4 model gives K_c = {numbers['K_c_modal_chamber_per_bar']:.3g}/bar "
        f"(chamber) and {numbers['K_c_modal_valve_per_bar']:.3g}/bar (valve).",
    ]
    return {"numbers": numbers, "conclusions": conclusions, "figures": [fig_path],
            "csv": [csv_path]}


def main(argv: list[str] | None = None) -> None:
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

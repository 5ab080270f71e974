"""How many line modes are needed: modal:N against the exact line up to a stated frequency.

Build: the long line of the default model (``models/simona_actuator.toml``, ``line_1``:
1.6 m, 12 mm bore, the model's oil) ending in the actuator chamber 1 at mid-stroke
(V_c = V_10 + A_1·x), the piston blocked, fed by a flow source at the valve end: the case of
``line_exact.chamber_terminated`` (PHYSICS.md §4). For N = 1 … 10 the
:class:`~hydrodesign.components.line.ModalLine` with N modes is trimmed and linearised (CasADi
Jacobians) and its frequency responses are compared with the exact dissipative (Bessel)
four-pole:

- chamber side P_o/Q_i (what a ΔP transducer at the cylinder sees);
- valve side P_i/Q_i (the driving-point impedance the valve works into).

Error up to f_max: the largest magnitude error |20·log₁₀|H/H_exact|| [dB] and phase error
|∠(H/H_exact)| [°] over a fine grid 1 Hz … f_max. The stated accuracy is 1 dB and 5°; the
study gives, for each f_max, the smallest N meeting it. The same is done for the whole model's
u → Δp (``actuator.dp``, both lines modal:N) against the exact composition
(:func:`hydrodesign.lines.exact_frequency_response`).

Decide: with the Bessel friction in every mode and the truncated tail kept by residual modes
(``components/line.py``: one exact, two Gauss-quadrature), both the chamber-side response and
the valve-side driving-point impedance (whose sharp anti-resonances need the tail's reactance
and the line friction right) converge once the modes below f_max are represented; the exact
residual mode N + 1 counts, so N = (line modes below f_max) − 1 can do (measured, quick run:
N = 2 up to 1 kHz on both sides, with the modes at 207, 593 and 985 Hz). The system's
Δp = p₁ − p₂ has a near-cancellation (transmission zero) where the small errors of the two
chamber pressures become a large relative error.

Run: ``python studies/line_modes_needed.py [--out DIR] [--quick]`` or
``hydrodesign study line_modes_needed``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hydrodesign.io import atomic_path, atomic_write
from hydrodesign.study import study_main

NAME = "line_modes_needed"
MODEL = Path(__file__).resolve().parents[1] / "models" / "simona_actuator.toml"
#: the stated accuracy: magnitude [dB] and phase [deg]
TOL_DB, TOL_DEG = 1.0, 5.0
F_MAX = (250.0, 500.0, 1000.0, 2000.0)
MODES = tuple(range(1, 11))


def model_setup():
    """(info, line_1 LineSpec, chamber volume V_c at the operating point [m³])."""
    from hydrodesign.modelfile import load_model

    _, info = load_model(MODEL)
    line = next(ln for ln in info.lines if ln.name == "line_1")
    act = info.base.components[line.chamber[0]]
    x = info.operating_point["actuator.x"]
    v_c = act.values["V_10"] + act.values["area_1"] * x
    return info, line, v_c


def frequency_grid(f_max: float) -> np.ndarray:
    """1 Hz … f_max, fine enough for the line resonances (ζ ≈ 0.01–0.03): 0.1 % steps."""
    return np.geomspace(1.0, f_max, int(math.log(f_max) / math.log(1.001)) + 2)


def errors(h: np.ndarray, h_exact: np.ndarray) -> tuple[float, float]:
    """(max |magnitude error| [dB], max |phase error| [deg]) of ``h`` against ``h_exact``."""
    ratio = h / h_exact
    return (float(np.max(np.abs(20.0 * np.log10(np.abs(ratio))))),
            float(np.max(np.abs(np.degrees(np.angle(ratio))))))


def modal_line_frf(line, v_c: float, modes: int, f_hz: np.ndarray):
    """(P_o/Q_i, P_i/Q_i) of a ModalLine with ``modes`` modes ending in the blocked chamber
    ``v_c`` (flow sources at both ports, the chamber-side one at zero flow)."""
    from hydrodesign.components import FlowSource, ModalLine
    from hydrodesign.core import System
    from hydrodesign.core.frequency import freqresp
    from hydrodesign.core.linearise import linearise
    from hydrodesign.core.trim import trim

    ml = ModalLine("line", modes=modes, **line.params())
    s = System("rig", [FlowSource("qa"), ml, FlowSource("qb")])
    s.connect("qa.P", "line.a")
    s.connect("qb.P", "line.b")
    dae = s.flatten()
    op = trim(dae, at={"qa.Q": 0.0, "line.V_c": v_c, "line.p_0": 1e7}, free=["qb.Q"])
    ss = linearise(dae, op, inputs=["qa.Q"], outputs=["line.p_chamber", "line.p_valve"])
    G = freqresp(*(np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D)), f_hz)
    return G[0, 0], G[1, 0]


def needed(errs: dict[int, tuple[float, float]]) -> float:
    """The smallest N whose errors meet TOL_DB and TOL_DEG (nan if none does)."""
    ok = [n for n, (e_db, e_deg) in sorted(errs.items()) if e_db <= TOL_DB and e_deg <= TOL_DEG]
    return float(ok[0]) if ok else float("nan")


def run(out_dir: Path, quick: bool = False) -> dict:
    """Errors of modal:N for each f_max, the smallest N meeting 1 dB/5°, CSV and a figure."""
    from hydrodesign.components.line_exact import chamber_terminated
    from hydrodesign.core.frequency import bode
    from hydrodesign.core.linearise import linearise
    from hydrodesign.core.trim import trim
    from hydrodesign.lines import exact_frequency_response, insert_lines

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    info, line, v_c = model_setup()
    f_maxes = (250.0, 1000.0) if quick else F_MAX
    sys_modes = tuple(range(1, 4)) if quick else MODES
    f = frequency_grid(max(f_maxes))
    s = 2j * np.pi * f
    p_o_ex, p_i_ex = chamber_terminated(line.geometry, s, "dissipative", v_c)
    at = dict(info.operating_point)
    dp_ex = exact_frequency_response(info.base, info.lines, "valve.u", "actuator.dp", f,
                                     at=at).response.h
    rows = []
    err = {"chamber": {}, "valve": {}, "system": {}}
    for n in MODES:
        h_o, h_i = modal_line_frf(line, v_c, n, f)
        h_dp = None
        if n in sys_modes:
            dae = insert_lines(info.base, info.lines, f"modal:{n}").flatten()
            ss = linearise(dae, trim(dae, at=at), inputs=["valve.u"], outputs=["actuator.dp"])
            h_dp = bode(ss, "valve.u", "actuator.dp", f_hz=f).h
        for fm in f_maxes:
            m = f <= fm * (1 + 1e-12)
            pairs = [("chamber", h_o, p_o_ex), ("valve", h_i, p_i_ex)]
            if h_dp is not None:
                pairs.append(("system", h_dp, dp_ex))
            for where, h, hx in pairs:
                e = errors(h[m], hx[m])
                err[where].setdefault(fm, {})[n] = e
                rows.append({"where": where, "f_max_Hz": fm, "N": n, "err_dB": e[0],
                             "err_deg": e[1]})

    csv_path = out_dir / f"{NAME}.csv"
    with atomic_write(csv_path) as fh:
        w = csv.DictWriter(fh, fieldnames=["where", "f_max_Hz", "N", "err_dB", "err_deg"])
        w.writeheader()
        w.writerows(rows)

    numbers: dict[str, float] = {"V_c_L": v_c * 1e3, "line_length_m": line.length,
                                 "c_over_4L_Hz": line.geometry.c / (4 * line.length),
                                 "tol_dB": TOL_DB, "tol_deg": TOL_DEG}
    for where in ("chamber", "valve", "system"):
        for fm in f_maxes:
            numbers[f"N_needed_{where}_{fm:.0f}Hz"] = needed(err[where][fm])
    fm_ref = 1000.0
    for n in (1, 2, 3, 4):
        numbers[f"err_dB_chamber_N{n}_{fm_ref:.0f}Hz"] = err["chamber"][fm_ref][n][0]
    numbers["err_dB_valve_N10_1000Hz"] = err["valve"][fm_ref][10][0]
    n_sys_max = max(sys_modes)
    numbers[f"err_deg_system_N{n_sys_max}_1000Hz"] = err["system"][fm_ref][n_sys_max][1]

    fig = Figure(figsize=(7.0, 5.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for where, style in (("chamber", "-"), ("valve", "--"), ("system", ":")):
        for fm in f_maxes:
            ns = sorted(err[where][fm])
            ax1.semilogy(ns, [err[where][fm][n][0] for n in ns], style, marker="o",
                         label=f"{where}, f_max = {fm:.0f} Hz")
            ax2.semilogy(ns, [err[where][fm][n][1] for n in ns], style, marker="o")
    ax1.axhline(TOL_DB, color="k", lw=0.8)
    ax2.axhline(TOL_DEG, color="k", lw=0.8)
    ax1.set_ylabel("max magnitude error [dB]")
    ax2.set_ylabel("max phase error [deg]")
    ax2.set_xlabel("number of modes N")
    ax1.legend(fontsize=6, ncol=2)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    fig_path = out_dir / "modes_needed.svg"
    with atomic_path(fig_path) as tmp:
        fig.savefig(tmp, format="svg")

    def shown(v: float, n_max: int = max(MODES)) -> str:
        return f"not met for N ≤ {n_max}" if math.isnan(v) else f"N = {v:.0f}"
    conclusions = [
        f"Chamber side (P_o/Q_i, line {line.length:g} m into V_c = {v_c * 1e3:.3g} L): "
        + "; ".join(f"up to {fm:.0f} Hz {shown(numbers[f'N_needed_chamber_{fm:.0f}Hz'])}"
                    for fm in f_maxes) + f" for {TOL_DB:g} dB / {TOL_DEG:g}°.",
        "Valve side (P_i/Q_i, driving point): "
        + "; ".join(f"up to {fm:.0f} Hz {shown(numbers[f'N_needed_valve_{fm:.0f}Hz'])}"
                    for fm in f_maxes)
        + f"; the error up to 1 kHz at N = 10 is {numbers['err_dB_valve_N10_1000Hz']:.2g} dB.",
        "Whole model u → Δp, both lines modal:N against the exact composition: "
        + "; ".join(f"up to {fm:.0f} Hz "
                    f"{shown(numbers[f'N_needed_system_{fm:.0f}Hz'], n_sys_max)}"
                    for fm in f_maxes)
        + f"; phase error up to 1 kHz at N = {n_sys_max}: "
          f"{numbers[f'err_deg_system_N{n_sys_max}_1000Hz']:.2g}°.",
    ]
    return {"numbers": numbers, "conclusions": conclusions, "figures": [fig_path],
            "csv": [csv_path]}


def main(argv: list[str] | None = None) -> None:
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

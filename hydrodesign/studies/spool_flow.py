"""Spool flow characteristics of the pilot valve — seed Section 2.2.5, Figs. 2.13–2.16.

Build: the pilot valve's port flows (2.16)–(2.18), taken as the valve's outputs ``Q_A``, ``Q_B``
(flows out of A and B) with the underlaps ``d_s1..d_s4`` and the radial clearance ``c_rs`` as
parameters. Steady state with a load between A and B: the flow out of A returns into B,
``Q_A + Q_B = 0``, at a given load pressure ΔP_m = P_A − P_B; one Newton solve for P_A per
point. Scalings as the seed: x̄_s = x_s/x_s,max, ΔP̄_m = ΔP_m/(P_s − P_t), Φ̄_m =
Φ_m/Φ_m,nom with Φ_m,nom = C_d h_s x_s,max √((P_s − P_t)/ρ) (``ports.rated_flow``), d̄ and
c̄_r by x_s,max.

Analyse and decide:

- Fig. 2.13, ideal critical centre (d = 0, c_r = 0): the surface Φ̄_m(x̄_s, ΔP̄_m) on full scale
  and its residue after subtracting the linear part on 10 % scale (seed: < 5 % relative);
- Fig. 2.14, 1 % underlap / 1 % overlap on all lands: flow gain doubled / zero inside ±1 %, a
  constant ±1 % offset outside, load dependence nearly unchanged;
- Fig. 2.15, radial clearance 0.5 % with those laps: smoother, gain slightly lower in the
  underlap region, non-zero in the overlap region;
- Fig. 2.16, unequal underlaps (clearance 0.5 %): flow and spool port pressure P_m at zero load.

Run: ``python studies/spool_flow.py [--out DIR] [--quick]`` (the repository's script).
"""

from __future__ import annotations

import csv
from pathlib import Path

import casadi as ca
import numpy as np
from matplotlib.figure import Figure

from ..components.valve.two_stage import TwoStageValve
from ..io import atomic_path, atomic_write

NAME = "spool_flow"
P_S, P_T = 2.01e7, 1e5  # absolute supply and tank pressure [Pa] (models/pilot_valve.toml)


class SpoolBench:
    """Steady spool flow of the pilot valve under a load: solve ``Q_A + Q_B = 0`` for P_A.

    :meth:`flow` takes scaled spool positions, a scaled load pressure and the geometry
    (scaled underlaps of lands 1–4 and clearance) and returns (Φ̄_m, P̄_A) arrays.
    """

    def __init__(self, p_s: float = P_S, p_t: float = P_T):
        self.valve = v = TwoStageValve("valve")
        self.p_s, self.p_t = p_s, p_t
        self.x_max = v.values["x_s_max"]
        self.q_nom = v.rated_flow(p_s - p_t)
        names = [p.name for p in v.PARAMETERS]
        geo = ["d_s1", "d_s2", "d_s3", "d_s4", "c_rs"]
        self.geo = geo
        fixed = [n for n in names if n not in geo]
        x_s = v.states["x_s"].symbol
        pa, pb = v.ports["A"].p, v.ports["B"].p
        qa, qb = v.outputs["Q_A"].expr, v.outputs["Q_B"].expr
        xb, dpb, pab = ca.SX.sym("xb"), ca.SX.sym("dpb"), ca.SX.sym("pab")
        g = ca.SX.sym("g", len(geo))
        dp = p_s - p_t
        subs_from = ca.vertcat(x_s, pa, pb, v.ports["P"].p, v.ports["T"].p,
                               *[v.par(n) for n in fixed], *[v.par(n) for n in geo])
        subs_to = ca.vertcat(xb * self.x_max, p_t + dp * pab, p_t + dp * (pab - dpb), p_s, p_t,
                             ca.DM([v.values[n] for n in fixed]), g * self.x_max)
        qa_s, qb_s = (ca.substitute(e, subs_from, subs_to) / self.q_nom for e in (qa, qb))
        # residual scaled by the flow gain of one open land, so the tolerance is relative
        self.rf = ca.rootfinder("spool_bench", "newton",
                                ca.Function("r", [pab, ca.vertcat(xb, dpb, g)], [qa_s + qb_s]),
                                {"abstol": 1e-13, "max_iter": 80, "error_on_fail": True})
        self.qa = ca.Function("qa", [pab, ca.vertcat(xb, dpb, g)], [qa_s])

    def flow(self, xs: np.ndarray, dp: float, d: tuple[float, float, float, float],
             c_r: float) -> tuple[np.ndarray, np.ndarray]:
        """(Φ̄_m, P̄_A) along ``xs`` at load pressure ``dp`` for laps ``d`` and clearance
        ``c_r`` (all scaled); continuation from the ideal critical-centre pressure."""
        q = np.zeros(xs.size)
        pa = np.zeros(xs.size)
        guess = 0.5 * (1.0 + dp)  # exact for a symmetric valve (equal drops over two lands)
        for k, x in enumerate(xs):
            par = [x, dp, *d, c_r]
            try:
                pa[k] = float(self.rf(guess, par))
            except RuntimeError:
                pa[k] = float(self.rf(0.5 * (1.0 + dp), par))
            q[k] = float(self.qa(pa[k], par))
            guess = pa[k]
        return q, pa


def slope_at_zero(x: np.ndarray, y: np.ndarray) -> float:
    """Central-difference slope of a sampled characteristic at x = 0 (a reading of the
    plotted curve, not a model Jacobian)."""
    k = int(np.argmin(np.abs(x)))
    return float((y[k + 1] - y[k - 1]) / (x[k + 1] - x[k - 1]))


def run(out_dir: Path, quick: bool = False) -> dict:
    """Figs. 2.13–2.16; figures and CSVs into ``out_dir``; numbers and conclusions back."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    bench = SpoolBench()
    zero = (0.0, 0.0, 0.0, 0.0)
    n = 21 if quick else 41
    numbers: dict[str, float] = {}
    rows: list[list[object]] = []  # long-format CSV: figure, case, x, dP, flow, P_A

    def record(fig: str, case: str, xs: np.ndarray, dp: float, q: np.ndarray,
               pa: np.ndarray) -> None:
        rows.extend([fig, case, f"{x:.6g}", f"{dp:.6g}", f"{qq:.6g}", f"{p:.6g}"]
                    for x, qq, p in zip(xs, q, pa, strict=True))

    # Fig. 2.13: ideal critical centre, full scale and 10 % scale
    def surface(xs: np.ndarray, dps: np.ndarray, d, c_r: float, fig: str, case: str):
        q = np.zeros((xs.size, dps.size))
        for j, dp in enumerate(dps):
            q[:, j], pa = bench.flow(xs, float(dp), d, c_r)
            record(fig, case, xs, float(dp), q[:, j], pa)
        return q

    x_full = np.linspace(-1, 1, n)
    dp_full = np.linspace(-0.9, 0.9, n)
    q_full = surface(x_full, dp_full, zero, 0.0, "2.13", "ideal full scale")
    # linear contribution: the flow gain of the ideal valve at zero load (read off ΔP̄ = 0)
    j0 = int(np.argmin(np.abs(dp_full)))
    K_q = float(np.polyfit(x_full, q_full[:, j0], 1)[0])
    x10 = np.linspace(-0.1, 0.1, n)
    dp10 = np.linspace(-0.1, 0.1, n)
    q10 = {"ideal": surface(x10, dp10, zero, 0.0, "2.13", "ideal 10 % scale"),
           "underlap 1 %": surface(x10, dp10, (0.01,) * 4, 0.0, "2.14", "underlap 1 %"),
           "overlap 1 %": surface(x10, dp10, (-0.01,) * 4, 0.0, "2.14", "overlap 1 %")}
    X10, D10 = np.meshgrid(x10, dp10, indexing="ij")
    res10 = {k: q - K_q * X10 for k, q in q10.items()}

    # analytic ideal characteristic Φ̄ = x̄ √(1 − sgn(x̄) ΔP̄): how far the model is from it
    Xf, Df = np.meshgrid(x_full, dp_full, indexing="ij")
    ideal = Xf * np.sqrt(1.0 - np.sign(Xf) * Df)
    numbers["ideal_max_error_vs_analytic"] = float(np.max(np.abs(q_full - ideal)))
    numbers["ideal_flow_gain"] = K_q
    ideal10_rel = np.max(np.abs(res10["ideal"][np.abs(X10) > 1e-9]))
    numbers["ideal_residue_10pct_over_scale"] = float(ideal10_rel / 0.1)
    numbers["ideal_flow_at_zero_x_max"] = float(np.max(np.abs(q_full[np.argmin(np.abs(x_full))])))
    # load dependence at zero load ∝ |x|: ∂Φ̄/∂ΔP̄ at x̄ = ±0.5 and ±1
    dq_ddp = np.gradient(q_full, dp_full, axis=1)[:, j0]
    for xv in (0.5, 1.0):
        k = int(np.argmin(np.abs(x_full - xv)))
        numbers[f"ideal_load_dependence_at_x{xv:g}"] = float(dq_ddp[k])
    # flow gain vanishes at the highest load pressure against the motion
    jmax = int(np.argmax(dp_full))
    numbers["ideal_gain_at_max_opposing_load"] = float(
        np.polyfit(x_full[x_full > 0.05], q_full[x_full > 0.05, jmax], 1)[0])

    # Fig. 2.14: gains and offsets at zero load, load dependence
    xs2 = np.linspace(-0.06, 0.06, 4 * n + 1)
    lines: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for case, d, c_r in (("ideal", zero, 0.0),
                         ("underlap 1 %", (0.01,) * 4, 0.0),
                         ("overlap 1 %", (-0.01,) * 4, 0.0),
                         ("underlap 1 %, clearance 0.5 %", (0.01,) * 4, 0.005),
                         ("overlap 1 %, clearance 0.5 %", (-0.01,) * 4, 0.005)):
        lines[case] = bench.flow(xs2, 0.0, d, c_r)
        record("2.15", case, xs2, 0.0, *lines[case])
    g_ideal = slope_at_zero(xs2, lines["ideal"][0])
    for case, key in (("underlap 1 %", "underlap"), ("overlap 1 %", "overlap"),
                      ("underlap 1 %, clearance 0.5 %", "underlap_clearance"),
                      ("overlap 1 %, clearance 0.5 %", "overlap_clearance")):
        q = lines[case][0]
        numbers[f"{key}_gain_ratio"] = slope_at_zero(xs2, q) / g_ideal
        outside = np.abs(xs2) >= 0.03
        numbers[f"{key}_offset_outside"] = float(np.mean(
            np.sign(xs2[outside]) * (q[outside] - lines["ideal"][0][outside])))
    # load dependence of the laps compared with the ideal valve, at x̄ = 0.05 on the 10 % scale
    k5 = int(np.argmin(np.abs(x10 - 0.05)))
    jz = int(np.argmin(np.abs(dp10)))
    for key, case in (("ideal", "ideal"), ("underlap", "underlap 1 %"),
                      ("overlap", "overlap 1 %")):
        numbers[f"{key}_load_dependence_x0.05"] = float(
            np.gradient(q10[case], dp10, axis=1)[k5, jz])

    # Fig. 2.16: unequal underlaps with clearance 0.5 %, zero load
    configs = {
        "d1=d4=2d2=2d3=1 %": (0.01, 0.005, 0.005, 0.01),
        "2d1=2d4=d2=d3=1 %": (0.005, 0.01, 0.01, 0.005),
        "d1=d3=2d2=2d4=1 %": (0.01, 0.005, 0.01, 0.005),
        "d1=d2=2d3=2d4=1 %": (0.01, 0.01, 0.005, 0.005),
    }
    unequal = {}
    for case, d in configs.items():
        unequal[case] = bench.flow(xs2, 0.0, d, 0.005)
        record("2.16", case, xs2, 0.0, *unequal[case])
    k0 = int(np.argmin(np.abs(xs2)))
    keys = list(configs)
    for i, case in enumerate(keys):
        numbers[f"unequal{i + 1}_offset_at_zero"] = float(unequal[case][0][k0])
        numbers[f"unequal{i + 1}_P_m_at_zero"] = float(unequal[case][1][k0])
    numbers["unequal_left_pair_flow_difference"] = float(np.max(np.abs(
        unequal[keys[0]][0] - unequal[keys[1]][0])))
    numbers["unequal_left_pair_pressure_difference"] = float(np.max(np.abs(
        unequal[keys[0]][1] - unequal[keys[1]][1])))
    numbers["unequal_right_pair_flow_difference"] = float(np.max(np.abs(
        unequal[keys[2]][0] - unequal[keys[3]][0])))
    numbers["unequal_right_pair_pressure_difference"] = float(np.max(np.abs(
        unequal[keys[2]][1] - unequal[keys[3]][1])))
    for key in ("underlap", "overlap"):
        numbers[f"{key}_load_dependence_change"] = (
            numbers[f"{key}_load_dependence_x0.05"] / numbers["ideal_load_dependence_x0.05"]
            - 1.0)

    nb = numbers
    conclusions = [
        f"ideal critical centre: at zero load the flow is linear in x_s (gain "
        f"{nb['ideal_flow_gain']:.3f}), at x_s = 0 it is independent of the load "
        f"(|Φ̄| ≤ {nb['ideal_flow_at_zero_x_max']:.1e}), the load dependence ∂Φ̄/∂ΔP̄ is "
        f"{nb['ideal_load_dependence_at_x0.5']:.3f} at x̄ = 0.5 and "
        f"{nb['ideal_load_dependence_at_x1']:.3f} at x̄ = 1 (∝ |x_s|), and the gain against a "
        f"load of {dp_full[jmax]:.1f} P_s drops to {nb['ideal_gain_at_max_opposing_load']:.2f}; "
        f"the model is within {nb['ideal_max_error_vs_analytic']:.1e} of x̄√(1 − sgn(x̄)ΔP̄)",
        f"on 10 % scales the non-linear residue of the ideal valve is at most "
        f"{100 * nb['ideal_residue_10pct_over_scale']:.1f} % of the scale (seed: < 5 %)",
        f"1 % underlap: flow gain at neutral {nb['underlap_gain_ratio']:.2f}× the ideal "
        f"(seed: doubled); outside the underlap the flow is offset by "
        f"{100 * nb['underlap_offset_outside']:+.2f} % of Φ_m,nom (seed: 1 %)",
        f"1 % overlap: flow gain at neutral {nb['overlap_gain_ratio']:.3f}× the ideal (dead "
        f"band); outside, offset {100 * nb['overlap_offset_outside']:+.2f} % of Φ_m,nom",
        f"load dependence at x̄ = 0.05: {nb['ideal_load_dependence_x0.05']:.4f} ideal, "
        f"{nb['underlap_load_dependence_x0.05']:.4f} underlap, "
        f"{nb['overlap_load_dependence_x0.05']:.4f} overlap, a change of "
        f"{100 * nb['underlap_load_dependence_change']:+.0f} % / "
        f"{100 * nb['overlap_load_dependence_change']:+.0f} % (a shift of |x_s| by the lap) "
        f"against {100 * (nb['underlap_gain_ratio'] - 1):+.0f} % / "
        f"{100 * (nb['overlap_gain_ratio'] - 1):+.0f} % in the flow gain at neutral: "
        + ("the laps act mainly on the flow gain near neutral"
           if max(abs(nb["underlap_load_dependence_change"]),
                  abs(nb["overlap_load_dependence_change"]))
           < 0.5 * min(abs(nb["underlap_gain_ratio"] - 1), abs(nb["overlap_gain_ratio"] - 1))
           else "the laps change the load dependence as much as the flow gain"),
        f"0.5 % radial clearance smooths the characteristic: gain ratio "
        f"{nb['underlap_clearance_gain_ratio']:.2f} (underlap, was "
        f"{nb['underlap_gain_ratio']:.2f}) and {nb['overlap_clearance_gain_ratio']:.2f} "
        f"(overlap, was {nb['overlap_gain_ratio']:.3f})",
        "unequal underlaps: offsets at x_s = 0 of "
        + ", ".join(f"{100 * nb[f'unequal{i + 1}_offset_at_zero']:+.2f} %"
                    for i in range(4))
        + f" of Φ_m,nom; the two symmetric configurations (left) give flows within "
        f"{100 * nb['unequal_left_pair_flow_difference']:.2f} % of each other but port "
        f"pressures P_m differing by up to "
        f"{100 * nb['unequal_left_pair_pressure_difference']:.1f} % of P_s: the pressure is no "
        f"measure of the flow linearity, but it shows the lap configuration; the right pair "
        f"differs in flow by up to {100 * nb['unequal_right_pair_flow_difference']:.2f} % "
        f"(an offset of the asymmetric d1 = d3 configuration) and in P_m by "
        f"{100 * nb['unequal_right_pair_pressure_difference']:.1f} %",
    ]

    csv_curves = out_dir / f"{NAME}_curves.csv"
    with atomic_write(csv_curves, newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["figure", "case", "x_s/x_s_max", "dP_m/Ps", "Phi_m/Phi_nom",
                     "(P_A-P_t)/(Ps-P_t)"])
        wr.writerows(rows)
    csv_numbers = out_dir / f"{NAME}.csv"
    with atomic_write(csv_numbers, newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["quantity", "value"])
        wr.writerows([k, f"{val:.6g}"] for k, val in numbers.items())

    figures = [out_dir / f"{NAME}_fig2_13.png", out_dir / f"{NAME}_fig2_14.png",
               out_dir / f"{NAME}_fig2_15.png", out_dir / f"{NAME}_fig2_16.png"]
    xl, dl = r"spool $x_s/x_{s,max}$ [–]", r"load $\Delta P_m/(P_s-P_t)$ [–]"
    ql = r"flow $\Phi_m/\Phi_{m,nom}$ [–]"

    def surfaces(path: Path, panels, title: str) -> None:
        fig = Figure(figsize=(11, 4.8))
        for k, (X, Y, Z, sub, zl) in enumerate(panels):
            ax = fig.add_subplot(1, len(panels), k + 1, projection="3d")
            ax.plot_surface(X, Y, Z, cmap="viridis", linewidth=0.2, edgecolor="k", alpha=0.9)
            ax.set_xlabel(xl)
            ax.set_ylabel(dl)
            ax.set_zlabel(zl, labelpad=10)
            ax.set_title(sub)
            ax.view_init(elev=25, azim=-60)
        fig.suptitle(title)
        fig.subplots_adjust(left=0.02, right=0.93, wspace=0.2)
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110)

    rl = r"$(\Phi_m - K_q x_s)/\Phi_{m,nom}$ [–]"
    surfaces(figures[0], [(Xf, Df, q_full, "full scale", ql),
                          (X10, D10, res10["ideal"], "linear part subtracted, 10 % scale", rl)],
             r"Fig. 2.13 — ideal critical-centre spool flow ($d_{si} = 0$, $c_{rs} = 0$)")
    surfaces(figures[1], [(X10, D10, res10["underlap 1 %"], "equal underlaps 1 %", rl),
                          (X10, D10, res10["overlap 1 %"], "equal overlaps 1 %", rl)],
             r"Fig. 2.14 — spool flow minus the ideal linear part, $c_{rs} = 0$")

    fig = Figure(figsize=(10, 4.2))
    axs = fig.subplots(1, 2, sharey=True)
    for ax, lap in zip(axs, ("underlap", "overlap"), strict=True):
        ax.plot(xs2, lines["ideal"][0], ":", color="grey", label="critical centre")
        ax.plot(xs2, lines[f"{lap} 1 %"][0], "--", label="no clearance")
        ax.plot(xs2, lines[f"{lap} 1 %, clearance 0.5 %"][0], "-", label="clearance 0.5 %")
        ax.set_title(f"equal {lap}s 1 %")
        ax.set_xlabel(xl)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axs[0].set_ylabel(ql)
    fig.suptitle("Fig. 2.15 — effect of radial spool clearance, zero load pressure")
    fig.tight_layout()
    with atomic_path(figures[2]) as tmp:
        fig.savefig(tmp, format="png", dpi=110)

    fig = Figure(figsize=(10, 7))
    axs = fig.subplots(2, 2, sharex=True)
    for col, pair in enumerate((keys[:2], keys[2:])):
        for case, style in zip(pair, ("-", "--"), strict=True):
            q, pa = unequal[case]
            axs[0, col].plot(xs2, q, style, label=case)
            axs[1, col].plot(xs2, pa, style, label=case)
        axs[1, col].set_xlabel(xl)
        for ax in axs[:, col]:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    axs[0, 0].set_ylabel(ql)
    axs[1, 0].set_ylabel(r"port pressure $(P_m - P_t)/(P_s - P_t)$ [–]")
    fig.suptitle("Fig. 2.16 — unequal underlaps, clearance 0.5 %, zero load pressure")
    fig.tight_layout()
    with atomic_path(figures[3]) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return {"numbers": numbers, "conclusions": conclusions, "figures": figures,
            "csv": [csv_curves, csv_numbers]}

"""Step responses of the pilot valve with the effects switched on one by one — seed Section
2.2.5, Figs. 2.17 and 2.18.

Build: supply (200 bar above a 1 bar tank), the pilot valve (:class:`TwoStageValve`) and its load
ports A and B short-circuited (zero load pressure ΔP_m, seed Fig. 2.17), so that the spool flow
Φ_m = Q_A returns through B. Ball clearance and Coulomb friction stay off (seed: worn valves
only, and removed by dither). The five strips of Fig. 2.18 switch the valve's effects on one by
one:

====  ======================  ========================================================
strip name                    valve effects / geometry
====  ======================  ========================================================
1     all linear              linear torque motor (2.26), linearised nozzle flows, no
                              flapper flow forces, ideal critical-centre spool
2     + nozzle flows          non-linear nozzle flows (2.5)
3     + flapper flow forces   flow forces on the flapper (2.7)–(2.9)
4     + torque motor          non-linear torque motor (2.2)–(2.3)
5     + port geometry         1 % underlap on all lands, radial clearance 0.2 % (seed p. 45)
====  ======================  ========================================================

In strips 1–4 the spool is critical-centred without clearance; then at zero load the port
flow is linear in x_s (``studies/spool_flow.py``), so the strips isolate the pilot's
non-linearities. The axial flow force (2.19) is on throughout; at zero load on that spool it is
linear in x_s as well.

Analyse: from the trimmed rest state (``trim`` at u = 0) ``simulate`` steps of 0.1, 1, 10 and
25 % of full command; the responses Φ_m/(u_step Φ_m,nom), with Φ_m,nom the rated flow at the
full 200 bar (``TwoStageValve.rated_flow``), would coincide for a linear valve. The spread of
the four normalised responses of a strip (largest difference over time) measures its effective
non-linearity; the time to half the final value measures its speed.

Decide (seed p. 48): nozzle-flow non-linearity: none visible; flapper flow forces: slightly
faster, no non-linearity; torque motor: serious deviations at 25 %; port geometry:
non-linearity of the steady-state gain.

Run: ``python studies/step_responses.py [--out DIR] [--quick]`` (the repository's script).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..components.supply import PressureSource, Tank
from ..components.valve.two_stage import TwoStageValve
from ..core import System
from ..core.simulate import simulate, step
from ..core.system import Dae
from ..core.trim import trim
from ..io import atomic_path, atomic_write

NAME = "step_responses"
P_S, P_T = 2.01e7, 1e5  # absolute supply and tank pressure [Pa] (models/pilot_valve.toml)
STEPS = (0.001, 0.01, 0.1, 0.25)
T_END = 0.012  # [s], the time axis of seed Fig. 2.17

LINEAR = {"torque_motor_nonlinear": False, "nozzle_flows_nonlinear": False,
          "flapper_flow_forces": False}
IDEAL = {"c_rs": 0.0, "d_s1": 0.0, "d_s2": 0.0, "d_s3": 0.0, "d_s4": 0.0}
#: the strips of Fig. 2.18: (label, effects, spool geometry)
STRIPS: tuple[tuple[str, dict[str, bool], dict[str, float]], ...] = (
    ("all linear", LINEAR, IDEAL),
    ("+ nozzle flows", {**LINEAR, "nozzle_flows_nonlinear": True}, IDEAL),
    ("+ flapper flow forces", {**LINEAR, "nozzle_flows_nonlinear": True,
                               "flapper_flow_forces": True}, IDEAL),
    ("+ torque motor", {}, IDEAL),
    ("+ port geometry", {}, {"c_rs": 1.0e-6, "d_s1": 5e-6, "d_s2": 5e-6, "d_s3": 5e-6,
                             "d_s4": 5e-6}),
)


def pilot_bench(effects: dict[str, bool] | None = None, **parameters: float
                ) -> tuple[Dae, TwoStageValve]:
    """Supply, tank and the pilot valve with A and B short-circuited (zero load pressure)."""
    valve = TwoStageValve("valve", effects=effects, **parameters)
    system = System("pilot_bench", [PressureSource("supply", p_s=P_S), Tank("tank", p_t=P_T),
                                    valve])
    system.connect("supply.P", "valve.P")
    system.connect("tank.T", "valve.T")
    system.connect("valve.A", "valve.B")
    return system.flatten(), valve


def normalised_steps(dae: Dae, valve: TwoStageValve, t: np.ndarray,
                     signals: tuple[str, ...] = ()) -> dict[float, dict[str, np.ndarray]]:
    """Step responses from the trimmed rest state for every step size in :data:`STEPS`:
    ``phi`` = Φ_m/(u_step Φ_m,nom) and the raw ``signals`` asked for."""
    rest = trim(dae, at={"valve.u": 0.0})
    q_nom = valve.rated_flow(P_S - P_T)
    out = {}
    for a in STEPS:
        res = simulate(dae, t, {"valve.u": step(0.0, a)}, x0=rest)
        out[a] = {"phi": res["valve.Q_A"] / (a * q_nom), **{s: res[s] for s in signals}}
    return out


def half_time(t: np.ndarray, y: np.ndarray) -> float:
    """First time the response reaches half its final value (linear interpolation)."""
    half = 0.5 * y[-1]
    k = int(np.argmax(y >= half))
    return float(t[k - 1] + (half - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def run(out_dir: Path, quick: bool = False) -> dict:
    """Figs. 2.17 and 2.18; figures and CSVs into ``out_dir``; numbers and conclusions back."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = np.linspace(0.0, T_END, 241 if quick else 601)

    strips = []
    for label, effects, geometry in STRIPS:
        dae, valve = pilot_bench(effects, **geometry)
        strips.append((label, normalised_steps(dae, valve, t)))

    numbers: dict[str, float] = {}
    for s, (_, resp) in enumerate(strips, start=1):
        ref = resp[STEPS[0]]["phi"]
        curves = np.array([resp[a]["phi"] for a in STEPS])
        numbers[f"strip{s}_spread"] = float(np.max(curves.max(axis=0) - curves.min(axis=0)))
        numbers[f"strip{s}_final_spread"] = float(np.ptp(curves[:, -1]))
        for a in STEPS[1:]:
            numbers[f"strip{s}_dev_{100 * a:g}pct"] = float(np.max(np.abs(resp[a]["phi"] - ref)))
        numbers[f"strip{s}_t50_1pct_ms"] = 1e3 * half_time(t, resp[0.01]["phi"])
        numbers[f"strip{s}_final_1pct"] = float(resp[0.01]["phi"][-1])

    # Fig. 2.17: all effects of the valve as built (default geometry), 25 % step
    dae, valve = pilot_bench()
    sig = ("valve.x_f", "valve.dP_n", "valve.x_s")
    full = normalised_steps(dae, valve, t, sig)[0.25]
    v = valve.values
    xf = full["valve.x_f"] / v["x_f0"]
    numbers["fig17_x_f_peak_over_x_f0"] = float(np.max(np.abs(xf)))
    numbers["fig17_x_f_peak_time_ms"] = 1e3 * float(t[np.argmax(np.abs(xf))])
    numbers["fig17_x_f_final_over_x_f0"] = float(xf[-1])
    # turning points of the flapper while it is visibly deflected: 1 = a single hump, > 1 =
    # the oscillation of the flapper-armature mode that the seed sees
    dx = np.diff(xf)
    big = np.abs(xf[1:-1]) > 0.02 * numbers["fig17_x_f_peak_over_x_f0"]
    numbers["fig17_x_f_turning_points"] = float(np.sum((dx[:-1] * dx[1:] < 0) & big))
    numbers["fig17_dP_n_peak_over_Ps"] = float(np.max(np.abs(full["valve.dP_n"])) / (P_S - P_T))
    numbers["fig17_x_s_final_over_x_s_max"] = float(full["valve.x_s"][-1] / v["x_s_max"])

    nb = numbers
    lin_spread = nb["strip1_spread"]
    conclusions = [
        f"all linear: spread of the normalised responses {100 * lin_spread:.2f} % (the "
        f"reference: a linear valve gives coinciding curves)",
        f"+ nozzle-flow non-linearity: spread {100 * nb['strip2_spread']:.2f} %, "
        + ("no visible non-linearity in the input-output behaviour"
           if nb["strip2_spread"] < 0.02 else "a visible non-linearity"),
        f"+ flapper flow forces: spread {100 * nb['strip3_spread']:.2f} %, time to half "
        f"flow at 1 % {nb['strip3_t50_1pct_ms']:.3f} ms against "
        f"{nb['strip2_t50_1pct_ms']:.3f} ms without: "
        + ("slightly faster" if nb["strip3_t50_1pct_ms"] < nb["strip2_t50_1pct_ms"]
           else "not faster")
        + (", no non-linearity" if nb["strip3_spread"] < 0.02 else ", and non-linear"),
        f"+ torque-motor non-linearity: spread {100 * nb['strip4_spread']:.1f} %, the 25 % "
        f"step deviates by {100 * nb['strip4_dev_25pct']:.1f} % from the 0.1 % step (10 %: "
        f"{100 * nb['strip4_dev_10pct']:.1f} %): "
        + (f"{nb['strip4_spread'] / max(nb['strip3_spread'], 1e-12):.0f}× the spread of "
           f"strip 3, the one pilot non-linearity that shows, and it grows with the step"
           if nb["strip4_dev_25pct"] > 3 * max(nb["strip3_dev_25pct"], 0.005)
           and nb["strip4_dev_25pct"] > nb["strip4_dev_10pct"]
           else "no larger than the others"),
        f"+ port geometry (1 % underlap, 0.2 % clearance): steady-state normalised flow "
        f"{nb['strip5_final_1pct']:.2f} at 1 % against {nb['strip4_final_1pct']:.2f} without, "
        f"final-value spread {100 * nb['strip5_final_spread']:.0f} %: a non-linearity of the "
        f"steady-state gain",
        f"Fig. 2.17 (25 % step, all effects): the flapper jumps to "
        f"{nb['fig17_x_f_peak_over_x_f0']:.2f} x_f0 at {nb['fig17_x_f_peak_time_ms']:.2f} ms "
        f"(into the non-linear region of the torque motor, Fig. 2.8) and returns to "
        f"{nb['fig17_x_f_final_over_x_f0']:.3f} x_f0 with "
        f"{nb['fig17_x_f_turning_points']:.0f} turning point(s) ("
        + ("oscillatory, as the seed's" if nb["fig17_x_f_turning_points"] > 1
           else "a single hump: not oscillatory, unlike the seed's flapper")
        + f"); ΔP_n stays within {100 * nb['fig17_dP_n_peak_over_Ps']:.1f} % of P_s (the "
        f"linear middle of Fig. 2.10); the spool settles at "
        f"{nb['fig17_x_s_final_over_x_s_max']:.3f} x_s,max",
    ]

    csv_steps = out_dir / f"{NAME}_fig2_18.csv"
    with atomic_write(csv_steps, newline="") as fh:
        wr = csv.writer(fh)
        head = ["t_s"] + [f"strip{s}_{100 * a:g}pct" for s in range(1, len(strips) + 1)
                          for a in STEPS]
        wr.writerow(head)
        cols = [t] + [resp[a]["phi"] for _, resp in strips for a in STEPS]
        for row in np.column_stack(cols):
            wr.writerow([f"{val:.7g}" for val in row])
    csv_17 = out_dir / f"{NAME}_fig2_17.csv"
    with atomic_write(csv_17, newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["t_s", "x_f/x_f0", "dP_n/Ps", "x_s/x_s_max", "Phi_m/(u Phi_nom)"])
        for row in np.column_stack([t, xf, full["valve.dP_n"] / (P_S - P_T),
                                    full["valve.x_s"] / v["x_s_max"], full["phi"]]):
            wr.writerow([f"{val:.7g}" for val in row])
    csv_numbers = out_dir / f"{NAME}.csv"
    with atomic_write(csv_numbers, newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["quantity", "value"])
        wr.writerows([k, f"{val:.6g}"] for k, val in numbers.items())

    figures = [out_dir / f"{NAME}_fig2_17.png", out_dir / f"{NAME}_fig2_18.png"]
    fig = Figure(figsize=(10, 4.2))
    ax1, ax2 = fig.subplots(1, 2, sharex=True)
    ms = 1e3 * t
    ax1.plot(ms, xf, label=r"flapper $x_f/x_{f0}$")
    ax1.plot(ms, full["valve.dP_n"] / (P_S - P_T), "--",
             label=r"nozzle pressure difference $\Delta P_n/(P_s-P_t)$")
    ax2.plot(ms, full["valve.x_s"] / v["x_s_max"], label=r"spool $x_s/x_{s,max}$")
    ax2.plot(ms, full["phi"] * 0.25, "--", label=r"spool flow $\Phi_m/\Phi_{m,nom}$")
    ax1.set_ylabel("scaled response [–]")
    for ax in (ax1, ax2):
        ax.set_xlabel("time [ms]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 2.17 — 25 % step, all effects (no ball clearance, no Coulomb "
                 "friction), zero load pressure")
    fig.tight_layout()
    with atomic_path(figures[0]) as tmp:
        fig.savefig(tmp, format="png", dpi=110)

    fig = Figure(figsize=(8, 11))
    axs = fig.subplots(len(strips), 1, sharex=True)
    for ax, (label, resp), s in zip(axs, strips, range(1, len(strips) + 1), strict=True):
        for a, style in zip(STEPS, ("-", "--", "-.", ":"), strict=True):
            ax.plot(ms, resp[a]["phi"], style, label=f"{100 * a:g} %")
        ax.set_ylabel(r"$\Phi_m/(u\,\Phi_{m,nom})$ [–]")
        ax.set_title(f"{label}: spread {100 * numbers[f'strip{s}_spread']:.1f} %",
                     fontsize=10)
        ax.grid(True, alpha=0.3)
    axs[0].legend(title="step size", fontsize=8, ncol=4, loc="lower right")
    axs[-1].set_xlabel("time [ms]")
    fig.suptitle("Fig. 2.18 — normalised spool-flow step responses, effects added one by one")
    fig.tight_layout()
    with atomic_path(figures[1]) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return {"numbers": numbers, "conclusions": conclusions, "figures": figures,
            "csv": [csv_steps, csv_17, csv_numbers]}

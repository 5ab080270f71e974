"""Torque of the nozzle flow forces on the flapper — seed Section 2.2.5, Fig. 2.11.

Build: the seed's small pilot valve (:class:`TwoStageValve` defaults, models/pilot_valve.toml's
200 bar supply) and its flow-force torque (2.7)–(2.9),
:func:`~hydrodesign.components.valve.two_stage.flapper_flow_torque`, as a CasADi function of the
flapper deflection x_f and the nozzle pressure difference ΔP_n, the two nozzle pressures
P_n1,2 = P̄ ± ΔP_n/2 about their neutral value P̄ (P̄ − P_n3 the neutral nozzle drop,
:func:`~hydrodesign.components.valve.two_stage.neutral_nozzle_drop`).

Analyse: the surface T_ff(x_f, ΔP_n)/T_max over |x_f| ≤ x_f0, |ΔP_n| ≤ P_s − P_t, and the
residue after subtracting its linearisation at the neutral point (exact CasADi derivatives),
T_max = T_ff(0, P_s − P_t). Algebra of (2.9) with FR_i = 1 + k²(x_f0 ± x_f)², k = 4C_d/D_n:
T_ff/(l_f A_n) = 2k²x_f0 x_f (2P̄ − 2P_n3) + (1 + k²x_f0²)ΔP_n + k²x_f²ΔP_n, so the residue is
exactly l_f A_n k² x_f² ΔP_n: zero on both axes, at most (4C_d x_f0/D_n)² of T_max.

Decide: the flow-force torque is linear in either input when the other is zero and nearly
linear everywhere (seed p. 42: "can be considered to be linear").

Run: ``python studies/flapper_flow_force.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from hydrodesign.components.valve.two_stage import (
    TwoStageValve,
    flapper_flow_torque,
    neutral_nozzle_drop,
)
from hydrodesign.studies import write_residue_surfaces
from hydrodesign.study import study_main

NAME = "flapper_flow_force"
P_S, P_T = 2.01e7, 1e5  # absolute supply and tank pressure [Pa] (models/pilot_valve.toml)


def torque_function(valve: TwoStageValve) -> tuple[ca.Function, ca.Function]:
    """(T_ff(x_f, ΔP_n), its linearisation at the neutral point) [N m], parameters substituted.

    T_ff depends on the nozzle pressures only through their drops to the outlet, P_ni − P_n3:
    P_n1,2 − P_n3 = Δ ± ΔP_n/2 with Δ the neutral nozzle drop."""
    x, dp = ca.SX.sym("x_f"), ca.SX.sym("dP_n")
    drop = valve.numeric(neutral_nozzle_drop(valve, P_S, P_T))
    t = valve.numeric(flapper_flow_torque(valve, x, drop + dp / 2, drop - dp / 2, 0.0))
    z = ca.vertcat(x, dp)
    at0 = ca.Function("at0", [z], [t, ca.gradient(t, z)])
    t0, g0 = at0(ca.DM.zeros(2))
    return ca.Function("T_ff", [x, dp], [t]), ca.Function("T_ff_lin", [x, dp],
                                                          [t0 + ca.dot(g0, z)])


def run(out_dir: Path, quick: bool = False) -> dict:
    """Fig. 2.11: flow-force torque surface and its non-linear residue; figure and CSV."""
    out_dir = Path(out_dir)
    n = 21 if quick else 41
    valve = TwoStageValve("valve")
    T, T_lin = torque_function(valve)
    v = valve.values
    x_f0, dp_max = v["x_f0"], P_S - P_T
    T_max = float(T(0.0, dp_max))
    xb, pb = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")
    T_map, L_map = T.map(xb.size), T_lin.map(xb.size)
    Tt = np.array(T_map(x_f0 * xb.ravel(), dp_max * pb.ravel())).reshape(xb.shape) / T_max
    Tl = np.array(L_map(x_f0 * xb.ravel(), dp_max * pb.ravel())).reshape(xb.shape) / T_max
    residue = Tt - Tl
    k2 = (4.0 * v["C_d"] / v["D_n"]) ** 2
    closed = (v["l_f"] * np.pi * v["D_n"] ** 2 / 4 * k2 * (x_f0 * xb) ** 2 * dp_max * pb
              / T_max)
    axes = (np.abs(xb) < 1e-12) | (np.abs(pb) < 1e-12)
    numbers = {
        "T_max_Nm": T_max, "x_f0_m": x_f0, "dP_max_Pa": dp_max,
        "residue_max": float(np.max(np.abs(residue))),
        "residue_bound": float(k2 * x_f0 ** 2 / (1 + k2 * x_f0 ** 2)),
        "residue_on_axes_max": float(np.max(np.abs(residue[axes]))),
        "residue_minus_closed_form_max": float(np.max(np.abs(residue - closed))),
    }
    conclusions = [
        f"on both axes (x_f = 0 or ΔP_n = 0) the torque is linear in the other input: residue "
        f"{numbers['residue_on_axes_max']:.1e} of T_max",
        f"elsewhere the residue is l_f A_n (4C_d/D_n)² x_f² ΔP_n (the algebra of (2.9), "
        f"matched to {numbers['residue_minus_closed_form_max']:.1e}), at most "
        f"{100 * numbers['residue_max']:.1f} % of T_max in the corners: the flow-force torque "
        f"can be considered linear (seed p. 42)",
        f"the torque at the full pressure difference, T_max = {T_max:.3g} N m, is the plain "
        f"pressure force l_f A_n ΔP_n raised {100 * k2 * x_f0 ** 2:.1f} % by the jet force "
        f"ratio FR = 1 + (4C_d x_f0/D_n)² (2.8)",
    ]
    table, png = write_residue_surfaces(
        out_dir, NAME, "fig2_11", (xb, pb), Tt, Tl,
        ("x_f/x_f0", "dP_n/(P_s-P_t)", "T_ff/T_max", "T_ff_lin/T_max", "residue"),
        (r"flapper $x_f/x_{f0}$ [–]", r"$\Delta P_n/(P_s - P_t)$ [–]", r"$T_{ff}/T_{max}$ [–]"),
        "Fig. 2.11 — torque of the nozzle flow forces on the flapper (2.9)")
    figures = [png]
    return {"numbers": numbers, "conclusions": conclusions, "figures": figures,
            "csv": [table]}


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--out DIR`` (default ``out/studies/flapper_flow_force``), ``--quick``."""
    study_main(NAME, run, __doc__, argv)


if __name__ == "__main__":
    main()

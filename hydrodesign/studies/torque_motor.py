"""Torque-motor non-linearity of the pilot valve — seed Section 2.2.5, Fig. 2.8.

Build: the seed's small pilot valve (:class:`TwoStageValve` defaults) and its torque motor
(2.2)–(2.3) as a CasADi function of the coil current ``i_ca`` and the flapper deflection
``x_f``; the linearised motor (2.26) is the same function of a valve with the effect
``torque_motor_nonlinear`` switched off.

Analyse: the surface T_t(i_ca, x_f)/T_max over the used range |i_ca| ≤ i_max = K_ca,
|x_f| ≤ x_f0, and the residue (T_t − T_t,lin)/T_max, with T_max = T_t(i_max, 0).

Decide: the armature tip travels only l_a/l_f·x_f0/g of the air gap, so the motor is nearly
linear in the used range (seed p. 40) and may be replaced by (2.26) in small-signal work; the
residue grows with |x_f|, so it is the large steps that feel it (Fig. 2.18).

Run: ``python studies/torque_motor.py [--out DIR] [--quick]`` (the repository's script).
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from ..components.valve.two_stage import (
    TwoStageValve,
    torque_motor,
    torque_motor_gains,
)
from ..core import Component
from . import write_residue_surfaces

NAME = "torque_motor"


def torque_function(valve: Component) -> ca.Function:
    """T_t(i_ca, x_f) [N m] of ``valve``'s torque motor (2.2)/(2.26), parameters substituted."""
    i, x = ca.SX.sym("i_ca"), ca.SX.sym("x_f")
    return ca.Function("T_t", [i, x], [valve.numeric(torque_motor(valve, i, x))])


def run(out_dir: Path, quick: bool = False) -> dict:
    """Fig. 2.8: torque surface and its non-linear residue; figures and CSV into ``out_dir``."""
    out_dir = Path(out_dir)
    n = 21 if quick else 41
    valve = TwoStageValve("valve")
    linear = TwoStageValve("valve", effects={"torque_motor_nonlinear": False})
    T_nl, T_lin = torque_function(valve), torque_function(linear)

    v = valve.values
    i_max, x_f0 = v["K_ca"], v["x_f0"]
    T_max = float(T_nl(i_max, 0.0))
    ib, xb = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")
    T_map, T_lin_map = T_nl.map(ib.size), T_lin.map(ib.size)
    Tt = np.array(T_map(i_max * ib.ravel(), x_f0 * xb.ravel())).reshape(ib.shape) / T_max
    Tl = np.array(T_lin_map(i_max * ib.ravel(), x_f0 * xb.ravel())).reshape(ib.shape) / T_max
    residue = Tt - Tl

    K_t, K_b = (float(valve.numeric(k)) for k in torque_motor_gains(valve))
    gap_use = v["l_a"] / v["l_f"] * x_f0 / v["g"]
    res_max = float(np.max(np.abs(residue)))
    at = np.unravel_index(np.argmax(np.abs(residue)), residue.shape)
    inner = np.abs(xb) <= 0.5
    res_inner = float(np.max(np.abs(residue[inner])))
    # the region a 25 % step visits (flapper jump ≈ 0.7 x_f0, studies/step_responses.py)
    step25 = (np.abs(ib) <= 0.25) & (np.abs(xb) <= 0.75)
    res_step25 = float(np.max(np.abs(residue[step25])))
    rms_ratio = float(np.sqrt(np.mean(residue ** 2) / np.mean(Tt ** 2)))
    numbers = {
        "T_max_Nm": T_max, "i_max_A": i_max, "x_f0_m": x_f0,
        "K_t_Nm_per_A": K_t, "K_b_N": K_b, "K_a_N": v["K_a"], "K_b_over_K_a": K_b / v["K_a"],
        "armature_gap_use": gap_use,
        "residue_max": res_max, "residue_max_at_i": float(ib[at]),
        "residue_max_at_xf": float(xb[at]), "residue_max_inner_half": res_inner,
        "residue_max_step25_region": res_step25, "residue_rms_over_torque_rms": rms_ratio,
    }
    conclusions = [
        f"at full flapper deflection x_f0 the armature tip uses {100 * gap_use:.0f} % of the "
        f"air gap g, so T_t/T_max is a nearly flat surface (seed: 15 %)",
        f"the linear motor (2.26) leaves an rms residue of {100 * rms_ratio:.1f} % of the rms "
        f"torque over the used range: "
        + ("nearly linear, (2.26) is a good approximation" if rms_ratio < 0.1
           else "not nearly linear"),
        f"the residue (T_t − T_t,lin)/T_max is {100 * res_inner:.1f} % at most for "
        f"|x_f| ≤ x_f0/2 but {100 * res_max:.1f} % in the corner i = {ib[at]:+.0f} i_max, "
        f"x_f = {xb[at]:+.0f} x_f0 (current and deflection cross terms); the region a 25 % step "
        f"visits (|i| ≤ 0.25 i_max, |x_f| ≤ 0.75 x_f0) has {100 * res_step25:.1f} %",
        f"the magnetic stiffness K_b = {K_b:.0f} N is {K_b / v['K_a']:.2f} of the flexure "
        f"stiffness K_a = {v['K_a']:.0f} N: the same order, as the seed remarks (p. 40)",
    ]

    table, png = write_residue_surfaces(
        out_dir, NAME, "fig2_8", (ib, xb), Tt, Tl,
        ("i_ca/i_max", "x_f/x_f0", "T_t/T_max", "T_t_lin/T_max", "residue"),
        (r"current $i_{ca}/i_{max}$ [–]", r"flapper $x_f/x_{f0}$ [–]", r"$T_t/T_{max}$ [–]"),
        "Fig. 2.8 — torque-motor non-linearity (2.2), pilot valve; residue: the linear "
        "contribution (2.26) subtracted")
    figures = [png]
    return {"numbers": numbers, "conclusions": conclusions, "figures": figures,
            "csv": [table]}

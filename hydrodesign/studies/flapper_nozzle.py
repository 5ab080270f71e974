"""Steady-state characteristics of the flapper-nozzle stage — seed Section 2.2.5, Figs. 2.9, 2.10.

Build: the pilot valve (:class:`TwoStageValve` defaults), with and without the nozzle outlet
restriction (effect ``outlet_restriction``). The stage's equations are the valve's own: the
pressure ODEs of the spool end chambers and the nozzle outlet chamber (2.5), (2.6), (2.10),
(2.11), taken from the component and set to zero, with the spool velocity ``v_s`` as the flow
``A_s v_s`` that the stage sends to the spool. One more condition closes the problem:

- *pressure controller* (spool blocked, Fig. 2.9 left): ``A_s v_s = 0``, the stage gives ΔP_n;
- *flow controller* (spool free, chambers short-circuited, Fig. 2.9 right): ``P_n1 = P_n2``,
  the stage gives the flow ``Φ_n1 − Φ_01 = A_s ẋ_s``;
- *loaded flow controller* (Fig. 2.10): ``P_n1 − P_n2 = ΔP_n`` given, the surface
  A_s ẋ_s(x_f, ΔP_n), and the same minus its linear part at the neutral point (exact
  derivatives through the solver, implicit-function theorem in CasADi).

Scalings as the seed (p. 40–41): x_f by x_f0, pressures above tank by P_s − P_t, flows by the
nominal nozzle flow Φ_n,nom = C_d π D_n x_f0 √((P_s − P_t)/ρ).

Decide: pressure and flow gains are reasonably linear and the outlet restriction only lowers
them a little; the loaded characteristic is flat in the middle and deviates where the flapper
is near neutral and the pressure difference is large — whether that matters is left to the step
responses (``studies/step_responses.py``).

Run: ``python studies/flapper_nozzle.py [--out DIR] [--quick]`` (the repository's script).
"""

from __future__ import annotations

import csv
from pathlib import Path

import casadi as ca
import numpy as np
from matplotlib.figure import Figure

from ..components.valve.two_stage import TwoStageValve
from ..core import Component
from ..io import atomic_path, atomic_write

NAME = "flapper_nozzle"
P_S, P_T = 2.01e7, 1e5  # absolute supply and tank pressure [Pa] (models/pilot_valve.toml)


def nominal_nozzle_flow(c: Component, dp: float) -> float:
    """The seed's flow scaling Φ_n,nom = C_d π D_n x_f0 √(Δp/ρ) (p. 41; a scale, not a law)."""
    v = c.values
    return v["C_d"] * np.pi * v["D_n"] * v["x_f0"] * np.sqrt(dp / v["rho"])


class NozzleStage:
    """Steady states of the flapper-nozzle stage of ``valve`` on supply ``p_s``, tank ``p_t``.

    :meth:`solve` returns (P_n1, P_n2, P_n3, Q_spool) in SI for a flapper deflection and either
    a blocked spool (``dp_n=None``) or a given nozzle pressure difference.
    """

    def __init__(self, valve: TwoStageValve, p_s: float, p_t: float):
        self.valve = valve
        st = valve.states
        ode = valve.equations.ode
        ports = valve.ports
        self.restricted = "P_n3" in st
        self.q_nom = nominal_nozzle_flow(valve, p_s - p_t)
        self.p_s, self.p_t = p_s, p_t
        x_f, v_s = st["x_f"].symbol, st["v_s"].symbol
        p1, p2 = st["P_n1"].symbol, st["P_n2"].symbol
        p3 = st["P_n3"].symbol if self.restricted else None
        rows = [ode["P_n1"], ode["P_n2"]] + ([ode["P_n3"]] if self.restricted else [])
        q_spool = valve.outputs["Q_pilot"].expr
        dp_n = valve.outputs["dP_n"].expr
        pressures = [p1, p2] + ([p3] if self.restricted else [])
        # scaled unknowns: pressures above tank / (P_s - P_t), spool flow / Φ_n,nom
        w = ca.SX.sym("w", len(pressures) + 1)
        A_s = valve.values["A_s"]
        subs_from = ca.vertcat(*pressures, v_s, ports["P"].p, ports["T"].p)
        subs_to = ca.vertcat(*[p_t + (p_s - p_t) * w[k] for k in range(len(pressures))],
                             w[-1] * self.q_nom / A_s, p_s, p_t)
        xs, target = ca.SX.sym("x_f"), ca.SX.sym("target")

        def closed(extra: ca.SX) -> ca.Function:
            res = valve.numeric(ca.substitute(ca.vertcat(*rows), subs_from, subs_to))
            res = ca.substitute(res, x_f, xs)
            jac = ca.Function("J", [w, xs], [ca.jacobian(res, w)])(self.start(), 0.0)
            scale = np.max(np.abs(np.array(jac)), axis=1)
            res = ca.vertcat(res / ca.DM(scale), extra)
            return ca.rootfinder("nozzle_stage", "newton",
                                 ca.Function("r", [w, ca.vertcat(xs, target)], [res]),
                                 {"abstol": 1e-12, "max_iter": 60, "error_on_fail": True})

        q_scaled = valve.numeric(ca.substitute(q_spool, subs_from, subs_to)) / self.q_nom
        dp_scaled = valve.numeric(ca.substitute(dp_n, subs_from, subs_to)) / (p_s - p_t)
        self.blocked = closed(q_scaled - target)
        self.loaded = closed(dp_scaled - target)
        self._out = ca.Function("out", [w], [ca.vertcat(
            *[p_t + (p_s - p_t) * w[k] for k in range(len(pressures))],
            ca.DM(p_t) if not self.restricted else ca.SX.zeros(0, 1),
            w[-1] * self.q_nom)])
        self._w = w
        self._q_scaled, self._dp_scaled = q_scaled, dp_scaled

    def start(self) -> np.ndarray:
        """Start values (scaled): neutral-ish nozzle pressures, no spool flow."""
        return np.array([0.6, 0.6] + ([0.1] if self.restricted else []) + [0.0])

    def sweep(self, xf_bar: np.ndarray, target: float, blocked: bool) -> np.ndarray:
        """Solve along ``xf_bar`` (x_f/x_f0, ascending, containing the neutral region) by
        continuation outward from the point nearest 0; rows (P_n1, P_n2, P_n3, Q_spool), SI."""
        rf = self.blocked if blocked else self.loaded
        x_f0 = self.valve.values["x_f0"]
        sol = np.zeros((xf_bar.size, self.start().size))
        k0 = int(np.argmin(np.abs(xf_bar)))
        w0 = np.ravel(np.array(rf(self.start(), [x_f0 * xf_bar[k0], target])))
        for order in (range(k0, xf_bar.size), range(k0, -1, -1)):
            w = w0
            for k in order:
                w = np.ravel(np.array(rf(w, [x_f0 * xf_bar[k], target])))
                sol[k] = w
        return np.array([np.ravel(np.array(self._out(s))) for s in sol])

    def linear_gains(self) -> tuple[float, float]:
        """∂Q̄/∂x̄_f and ∂Q̄/∂ΔP̄_n of the loaded stage at the neutral point (scaled, exact)."""
        par = ca.MX.sym("par", 2)
        w = self.loaded(ca.DM(self.start()), par)
        q = ca.Function("q", [self._w], [self._q_scaled])(w)
        J = ca.Function("J", [par], [ca.jacobian(q, par)])([0.0, 0.0])
        x_f0 = self.valve.values["x_f0"]
        return float(J[0]) * x_f0, float(J[1])


def pressure_gain_linearity(xb: np.ndarray, y: np.ndarray, span: float) -> tuple[float, float]:
    """(slope at 0, largest deviation from the tangent over |x̄| ≤ span relative to the
    tangent's value at the span end) of a characteristic y(x̄)."""
    k0 = int(np.argmin(np.abs(xb)))
    slope = float(np.gradient(y, xb)[k0])
    m = np.abs(xb) <= span + 1e-12
    dev = np.max(np.abs(y[m] - slope * xb[m])) / abs(slope * span)
    return slope, float(dev)


def run(out_dir: Path, quick: bool = False) -> dict:
    """Figs. 2.9 and 2.10; figures and CSVs into ``out_dir``; numbers and conclusions back."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n1 = 41 if quick else 101
    xb = np.linspace(-1.0, 1.0, n1)
    stages = {"with": NozzleStage(TwoStageValve("valve"), P_S, P_T),
              "without": NozzleStage(TwoStageValve("valve",
                                                   effects={"outlet_restriction": False}),
                                     P_S, P_T)}
    dpn = P_S - P_T
    curves: dict[str, dict[str, np.ndarray]] = {}
    numbers: dict[str, float] = {}
    for key, st in stages.items():
        pc = st.sweep(xb, 0.0, blocked=True)       # pressure controller
        fc = st.sweep(xb, 0.0, blocked=False)      # flow controller
        curves[key] = {"pc": pc, "fc": fc}
        g_p, lin_p = pressure_gain_linearity(xb, (pc[:, 0] - pc[:, 1]) / dpn, 0.5)
        _, lin_p1 = pressure_gain_linearity(xb, (pc[:, 0] - pc[:, 1]) / dpn, 1.0)
        g_q, lin_q = pressure_gain_linearity(xb, fc[:, 3] / st.q_nom, 0.5)
        _, lin_q1 = pressure_gain_linearity(xb, fc[:, 3] / st.q_nom, 1.0)
        numbers.update({
            f"pressure_gain_{key}": g_p, f"pressure_nonlin_half_{key}": lin_p,
            f"pressure_nonlin_full_{key}": lin_p1,
            f"flow_gain_{key}": g_q, f"flow_nonlin_half_{key}": lin_q,
            f"flow_nonlin_full_{key}": lin_q1})
    st = stages["with"]
    numbers["P_n_neutral_over_Ps"] = float((curves["with"]["pc"][n1 // 2, 0] - P_T) / dpn)
    numbers["P_n3_neutral_over_Ps"] = float((curves["with"]["pc"][n1 // 2, 2] - P_T) / dpn)
    numbers["Phi_n_nom_m3s"] = st.q_nom

    # Fig. 2.10: loaded flow controller over (x_f, ΔP_n), with outlet restriction
    n2 = 15 if quick else 31
    xs2 = np.linspace(-1.0, 1.0, n2)
    # ΔP_n over the range the blocked stage reaches at full flapper deflection
    dp_reach = float(np.max(np.abs(curves["with"]["pc"][:, 0] - curves["with"]["pc"][:, 1])))
    dps = np.linspace(-0.75, 0.75, n2)
    surf = np.array([st.sweep(xs2, float(d), blocked=False)[:, 3] / st.q_nom for d in dps]).T
    gx, gd = st.linear_gains()
    X, D = np.meshgrid(xs2, dps, indexing="ij")
    lin = gx * X + gd * D
    residue = surf - lin
    full = float(np.max(np.abs(surf)))
    at = np.unravel_index(np.argmax(np.abs(residue)), residue.shape)
    centre = (np.abs(X) <= 0.25) & (np.abs(D) <= 0.125)
    # statically reachable states lie between the free (ΔP_n = 0) and the blocked (Q = 0)
    # characteristics: ΔP_n opposes x_f and |ΔP_n| ≤ |ΔP_n,blocked(x_f)|
    blocked_dp = np.interp(xs2, xb, (curves["with"]["pc"][:, 0] - curves["with"]["pc"][:, 1])
                           / dpn)
    reach = (D * blocked_dp[:, None] >= 0) & (np.abs(D) <= np.abs(blocked_dp)[:, None] + 1e-9)
    k_mid = int(np.argmin(np.abs(xs2)))
    numbers.update({
        "surface_gain_x": gx, "surface_gain_dp": gd,
        "surface_residue_max_over_full": float(np.max(np.abs(residue))) / full,
        "surface_residue_max_at_xf": float(X[at]), "surface_residue_max_at_dp": float(D[at]),
        "surface_residue_centre_over_full": float(np.max(np.abs(residue[centre]))) / full,
        "surface_residue_reachable_over_full": float(np.max(np.abs(residue[reach]))) / full,
        "surface_residue_at_neutral_flapper_over_full":
            float(np.max(np.abs(residue[k_mid]))) / full,
        "dP_n_blocked_max_over_Ps": dp_reach / dpn,
    })

    w, wo = "with", "without"
    conclusions = [
        f"pressure controller: gain dΔP̄_n/dx̄_f = {numbers['pressure_gain_' + w]:.2f} with "
        f"and {numbers['pressure_gain_' + wo]:.2f} without outlet restriction; deviation from "
        f"the tangent {100 * numbers['pressure_nonlin_half_' + w]:.1f} % / "
        f"{100 * numbers['pressure_nonlin_half_' + wo]:.1f} % at |x̄_f| ≤ 0.5: reasonably "
        f"linear for small deflections, the restriction "
        + ("lowers the gain slightly" if abs(numbers["pressure_gain_" + w])
           < abs(numbers["pressure_gain_" + wo]) else "does not lower the gain")
        + (" and makes it slightly more linear" if numbers["pressure_nonlin_half_" + w]
           < numbers["pressure_nonlin_half_" + wo] else " but not more linear"),
        f"flow controller: gain dQ̄/dx̄_f = {numbers['flow_gain_' + w]:.2f} with and "
        f"{numbers['flow_gain_' + wo]:.2f} without outlet restriction; deviation from the "
        f"tangent {100 * numbers['flow_nonlin_full_' + w]:.1f} % over the full stroke: quite "
        f"linear, the restriction "
        + ("makes the flow gain slightly smaller" if numbers["flow_gain_" + w]
           < numbers["flow_gain_" + wo] else "does not make the flow gain smaller"),
        f"loaded flow controller (Fig. 2.10): flat in the middle (residue "
        f"{100 * numbers['surface_residue_centre_over_full']:.1f} % of full scale for "
        f"|x̄_f| ≤ 0.25, |ΔP̄_n| ≤ 0.125), up to "
        f"{100 * numbers['surface_residue_max_over_full']:.0f} % at x̄_f = {X[at]:+.2f}, "
        f"ΔP̄_n = {D[at]:+.2f} and "
        f"{100 * numbers['surface_residue_at_neutral_flapper_over_full']:.0f} % at x̄_f = 0, "
        f"|ΔP̄_n| = {dps[-1]:.2f} (seed: up to 20 % where x_f is small and ΔP_n large); in "
        f"the statically reachable states (ΔP_n opposing x_f, inside the blocked "
        f"characteristic) at most "
        f"{100 * numbers['surface_residue_reachable_over_full']:.1f} %",
    ]

    csv1 = out_dir / f"{NAME}_fig2_9.csv"
    with atomic_write(csv1, newline="") as fh:
        wr = csv.writer(fh)
        head = ["x_f/x_f0"]
        cols = [xb]
        for key in ("with", "without"):
            for case in ("pc", "fc"):
                c = curves[key][case]
                head += [f"{case}_{key}_P_n1/Ps", f"{case}_{key}_P_n2/Ps",
                         f"{case}_{key}_P_n3/Ps", f"{case}_{key}_Q/Phi_nom"]
                cols += [(c[:, 0] - P_T) / dpn, (c[:, 1] - P_T) / dpn, (c[:, 2] - P_T) / dpn,
                         c[:, 3] / stages[key].q_nom]
        wr.writerow(head)
        for row in np.column_stack(cols):
            wr.writerow([f"{val:.6g}" for val in row])
    csv2 = out_dir / f"{NAME}_fig2_10.csv"
    with atomic_write(csv2, newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["x_f/x_f0", "dP_n/Ps", "Q/Phi_nom", "Q_lin/Phi_nom", "residue"])
        for row in zip(X.ravel(), D.ravel(), surf.ravel(), lin.ravel(), residue.ravel(),
                       strict=True):
            wr.writerow([f"{val:.6g}" for val in row])
    csv3 = out_dir / f"{NAME}.csv"
    with atomic_write(csv3, newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["quantity", "value"])
        for k, val in numbers.items():
            wr.writerow([k, f"{val:.6g}"])

    figures = [out_dir / f"{NAME}_fig2_9.png", out_dir / f"{NAME}_fig2_10.png"]
    fig = Figure(figsize=(10, 7.5))
    axs = fig.subplots(2, 2, sharex=True)
    for key, style in (("with", "-"), ("without", "--")):
        pc, fc = curves[key]["pc"], curves[key]["fc"]
        axs[0, 0].plot(xb, (pc[:, 0] - pc[:, 1]) / dpn, style, label=f"{key} outlet restr.")
        axs[0, 1].plot(xb, fc[:, 3] / stages[key].q_nom, style, label=f"{key} outlet restr.")
    for col, case in ((0, "pc"), (1, "fc")):
        c = curves["with"][case]
        for k, (lab, style) in enumerate(((r"$P_{n1}$", "-"), (r"$P_{n2}$", "--"),
                                          (r"$P_{n3}$", "-"))):
            axs[1, col].plot(xb, (c[:, k] - P_T) / dpn, style, label=lab)
        axs[1, col].set_ylabel(r"pressure $(P - P_t)/(P_s - P_t)$ [–]")
        axs[1, col].set_xlabel(r"flapper position $x_f/x_{f0}$ [–]")
        axs[1, col].legend(fontsize=8)
    axs[0, 0].set_ylabel(r"pressure difference $\Delta P_n/(P_s - P_t)$ [–]")
    axs[0, 1].set_ylabel(r"flow to spool $A_s\dot x_s/\Phi_{n,nom}$ [–]")
    axs[0, 0].set_title("pressure controller (spool blocked)")
    axs[0, 1].set_title("flow controller (spool free)")
    for ax in axs.ravel():
        ax.grid(True, alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    axs[0, 1].legend(fontsize=8)
    fig.suptitle("Fig. 2.9 — steady-state characteristics of the flapper-nozzle stage")
    fig.tight_layout()
    with atomic_path(figures[0]) as tmp:
        fig.savefig(tmp, format="png", dpi=110)

    fig = Figure(figsize=(11, 4.8))
    for k, (z, title, zlabel) in enumerate((
            (surf, "flow to spool", r"$A_s\dot x_s/\Phi_{n,nom}$ [–]"),
            (residue, "linear contribution subtracted", r"residue$/\Phi_{n,nom}$ [–]"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.plot_surface(X, D, z, cmap="viridis", linewidth=0.2, edgecolor="k", alpha=0.9)
        ax.set_xlabel(r"flapper $x_f/x_{f0}$ [–]")
        ax.set_ylabel(r"$\Delta P_n/(P_s - P_t)$ [–]")
        ax.set_zlabel(zlabel, labelpad=8)
        ax.set_title(title)
        ax.view_init(elev=25, azim=-60)
    fig.suptitle(r"Fig. 2.10 — loaded flapper-nozzle stage, $\Phi_{n1} - \Phi_{01} = "
                 r"A_s\dot x_s$ (with outlet restriction)")
    fig.subplots_adjust(left=0.02, right=0.95, wspace=0.15)
    with atomic_path(figures[1]) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return {"numbers": numbers, "conclusions": conclusions, "figures": figures,
            "csv": [csv1, csv2, csv3]}

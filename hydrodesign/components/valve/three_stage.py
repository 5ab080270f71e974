"""Three-stage servo-valve: the two-stage flapper-nozzle valve as pilot of a main spool, seed
Section 2.2.4, eqs. (2.20)–(2.25).

The pilot equations are those of :func:`~hydrodesign.components.valve.two_stage.
flapper_nozzle_valve` (written once); its load ports feed the two main-spool end chambers.

Main stage (seed p. 36): the main-spool pressure dynamics are above 2.5 kHz and are dropped, so
the chamber pressures ``P_m1``, ``P_m2`` and the main-spool velocity ``v_m`` are *algebraic*
unknowns fixed by

- the static mass balances (2.20): ``Φ_m1 = A_m ẋ_m`` (pilot flow into chamber 1) and
  ``Φ_m2 = A_m ẋ_m`` (flow out of chamber 2 into the pilot),
- the static force balance (2.21): ``A_m (P_m1 − P_m2) = 0`` (inertia, friction and main-spool
  flow forces neglected).

This is the algebraic loop of seed Appendix B; it is handed to the kernel as an index-1 DAE
(IDAS / Newton), not broken by a guessed lag. Its Jacobian is regular at ``x_s = 0`` because the
pilot spool's radial clearance and land leakage (2.17)–(2.18) keep ``∂Φ/∂P_m`` non-zero (and the
smoothed land switch keeps it non-zero even for an ideal critical-centre pilot).

The main spool is thereby a non-linear integrator, closed by the electrical position loop
(2.22) ``u_pilot = K_pm (u − K_ms x_m)``. Main-spool port flows (2.23)–(2.25) have the form of
(2.16)–(2.18) with the valve-port pressures (``ports.py``). The pilot is supplied from the same
P and T ports as the main stage.

Defaults: a SIMONA-scale valve, ≈ 200 L/min at 70 bar valve drop, main-spool stroke ±1 mm,
20 mm main spool, −90° phase at ≈ 105 Hz with small signals (main loop pair 115 Hz, damping
0.36).
"""

from __future__ import annotations

from hydrodesign.core import Component, Effect, nonnegative, positive
from hydrodesign.core.component import Parameter

from .ports import axial_flow_force, port_flows
from .ports import rated_flow as _rated_flow
from .two_stage import PILOT_EFFECTS, PILOT_PARAMETERS, flapper_nozzle_valve, spool_ports

MAIN_PARAMETERS: tuple[Parameter, ...] = (
    positive("A_m", "m^2", 3.14e-4, "main-spool end area (20 mm spool)",
             "assumed (SIMONA-scale valve)"),
    positive("x_m_max", "m", 1.0e-3, "rated main-spool stroke", "assumed (±1 mm)"),
    positive("h_m", "m", 0.061, "width of the main-spool port openings (2.24)",
             "chosen so that the rated flow is 200 L/min at 70 bar valve drop"),
    nonnegative("c_rm", "m", 2.0e-6, "radial clearance of the main spool (2.24)",
                "seed text: order 2 µm (p. 45)"),
    Parameter("d_m1", "m", 0.0, "underlap of main land 1, P→A (negative = overlap)",
              "assumed: critical centre"),
    Parameter("d_m2", "m", 0.0, "underlap of main land 2, A→T", "assumed: critical centre"),
    Parameter("d_m3", "m", 0.0, "underlap of main land 3, B→T", "assumed: critical centre"),
    Parameter("d_m4", "m", 0.0, "underlap of main land 4, P→B", "assumed: critical centre"),
    positive("x_tm", "m", 5.0e-7, "land transition width of the smoothed main-port switch",
             "chosen: 0.05 % of x_m_max"),
    positive("K_ms", "1/m", 1.0e3, "main-spool position sensor gain (2.22)",
             "chosen: 1/x_m_max, full command gives full stroke"),
    positive("K_pm", "1", 1.1, "main-spool position loop gain (2.22)",
             "chosen so that the −90° phase frequency is ≈ 105 Hz (loop damping 0.36)"),
)


class ThreeStageValve(Component):
    """Three-stage servo-valve (seed eqs. 2.1–2.25): flapper-nozzle pilot, main spool with
    algebraic chamber pressures and an electrical position loop. See the module docstring.

    Input ``u`` (command, ±1 full scale); hydraulic ports ``P``, ``T``, ``A``, ``B`` of the main
    stage (the pilot is supplied from the same P and T).
    """

    KIND = "three-stage-valve"
    PARAMETERS = PILOT_PARAMETERS + MAIN_PARAMETERS
    EFFECTS = PILOT_EFFECTS + (
        Effect("main_port_leakage", True,
               "clearance leakage of overlapped main-spool lands (2.25)"),
    )

    def build(self) -> None:
        p = self.par
        u = self.input("u", "1", "valve command (±1 full scale)", nominal=1.0)
        P = self.port("P", "supply port", p_start=2e7)
        T = self.port("T", "return port", p_start=0.0)
        A = self.port("A", "load port A", p_start=1e7)
        B = self.port("B", "load port B", p_start=1e7)

        x_m = self.state("x_m", "m", "main-spool position", nominal=1e-4)
        p_m1 = self.algebraic("P_m1", "Pa", "main-spool chamber 1 pressure (static, 2.20)",
                              nominal=2e7, start=1.0e7)
        p_m2 = self.algebraic("P_m2", "Pa", "main-spool chamber 2 pressure (static, 2.20)",
                              nominal=2e7, start=1.0e7)
        v_m = self.algebraic("v_m", "m/s", "main-spool velocity", nominal=0.1)

        # electrical main-spool position loop (2.22)
        u_pilot = p("K_pm") * (u - p("K_ms") * x_m)
        pilot = flapper_nozzle_valve(self, u_pilot, P.p, T.p, p_m1, p_m2)
        # static chamber mass balances (2.20) and force balance (2.21)
        q_scale, f_scale = 1e-5, 1e2
        self.residual("main chamber 1 mass balance (2.20)",
                      (pilot.flows.q_a - p("A_m") * v_m) / q_scale)
        self.residual("main chamber 2 mass balance (2.20)",
                      (-pilot.flows.q_b - p("A_m") * v_m) / q_scale)
        self.residual("main spool force balance (2.21)", p("A_m") * (p_m1 - p_m2) / f_scale)
        self.ode(x_m, v_m)

        # main-spool port flows (2.23)-(2.25)
        geom = spool_ports(self, "m")
        main = port_flows(x_m, P.p, T.p, A.p, B.p, geom)
        self.residual("supply port flow", P.q - main.q_p - pilot.q_supply)
        self.residual("return port flow", T.q + main.q_t + pilot.q_return)
        self.residual("port A flow (2.23)", A.q + main.q_a)
        self.residual("port B flow (2.23)", B.q + main.q_b)

        self.output("x_m", "m", "main-spool position", x_m, nominal=1e-4)
        self.output("spool", "1", "normalised main-spool position x_m/x_m_max",
                    x_m / p("x_m_max"))
        self.output("v_m", "m/s", "main-spool velocity", v_m, nominal=0.1)
        self.output("u_pilot", "1", "pilot command (2.22)", u_pilot)
        self.output("x_s", "m", "pilot spool position", pilot.x_s, nominal=1e-4)
        self.output("x_f", "m", "flapper deflection", pilot.x_f, nominal=1e-5)
        self.output("i_ca", "A", "torque-motor current", pilot.i_ca, nominal=1e-2)
        self.output("dP_n", "Pa", "nozzle pressure difference P_n1 − P_n2", pilot.dP_n,
                    nominal=1e6)
        self.output("P_m1", "Pa", "main-spool chamber 1 pressure", p_m1, nominal=1e7)
        self.output("P_m2", "Pa", "main-spool chamber 2 pressure", p_m2, nominal=1e7)
        self.output("Q_A", "m^3/s", "flow out of port A (2.23)", main.q_a, nominal=1e-3)
        self.output("Q_B", "m^3/s", "flow out of port B (2.23)", main.q_b, nominal=1e-3)
        self.output("Q_P", "m^3/s", "flow in from the supply port (main + pilot)",
                    main.q_p + pilot.q_supply, nominal=1e-3)
        self.output("Q_T", "m^3/s", "flow out to the return port (main + pilot)",
                    main.q_t + pilot.q_return, nominal=1e-3)
        self.output("F_ax_main", "N", "axial flow force on the main spool (2.19 form; "
                    "neglected in the force balance, seed p. 36)",
                    axial_flow_force(x_m, P.p, T.p, A.p, B.p, geom))

    def rated_flow(self, dp_valve: float = 70e5) -> float:
        """Ideal critical-centre main-stage flow [m³/s] at full stroke and valve drop
        ``dp_valve`` (A short-circuited to B)."""
        v = self.values
        return _rated_flow(v["C_d"], v["h_m"], v["x_m_max"], dp_valve, v["rho"])


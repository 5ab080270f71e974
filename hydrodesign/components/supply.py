"""Supply and return: ideal pressure source, tank, ideal flow source, accumulator with pump.

Pressures are absolute (the gas law of the accumulator needs them so). Supply pressure and
scale: PHYSICS.md §3 (P_s ≈ 200 bar); supply-pressure sag as a model extension: PHYSICS.md §8.
"""

from __future__ import annotations

from hydrodesign.core import Component, Effect, nonnegative, positive

from .fluid import ISO_VG32
from .smooth import smooth_max0, smooth_sign


class PressureSource(Component):
    """Ideal pressure source: port P at the pressure p_s, any flow (residual P.p − p_s).

    With the effect ``variable_pressure`` the input ``dp_s`` [Pa] is added to p_s (a supply
    pressure disturbance to linearise or simulate with). Connect it through a resistance (valve,
    orifice, line), never straight to a capacitance (a chamber), which would fix a state.
    """

    KIND = "pressure-source"
    PARAMETERS = (positive("p_s", "Pa", 2e7, "supply pressure (absolute)",
                           source="PHYSICS.md §3 (P_s ≈ 200 bar)"),)
    EFFECTS = (Effect("variable_pressure", False, "input dp_s added to p_s"),)

    def build(self) -> None:
        P = self.port("P", "supply outlet", p_nominal=1e7, q_nominal=1e-3, p_start=2e7)
        p = self.par("p_s")
        if self.on("variable_pressure"):
            p = p + self.input("dp_s", "Pa", "supply pressure deviation", nominal=1e6)
        self.residual("source pressure", P.p - p)
        self.output("q", "m^3/s", "flow delivered by the source", -P.q, nominal=1e-3)


class Tank(Component):
    """Tank (return) at the constant pressure p_t: port T, residual T.p − p_t."""

    KIND = "tank"
    PARAMETERS = (positive("p_t", "Pa", 1e5, "tank pressure (absolute)",
                           source="assumed (atmospheric, as ../shared/peer)"),)

    def build(self) -> None:
        T = self.port("T", "tank return", p_nominal=1e5, q_nominal=1e-3, p_start=1e5)
        self.residual("tank pressure", T.p - self.par("p_t"))
        self.output("q", "m^3/s", "flow returned into the tank", T.q, nominal=1e-3)


class FlowSource(Component):
    """Ideal flow source: delivers the input flow Q out of port P whatever the pressure.

    Residual P.q + Q = 0 (P.q is positive into the component). A negative Q draws flow. Use it
    as an ideal valve in tests, or as a constant consumer of an accumulator.
    """

    KIND = "flow-source"
    PARAMETERS = ()

    def build(self) -> None:
        P = self.port("P", "outlet", p_nominal=1e7, q_nominal=1e-3, p_start=1e7)
        Q = self.input("Q", "m^3/s", "flow delivered out of port P", nominal=1e-3)
        self.residual("imposed flow", P.q + Q)
        self.output("p", "Pa", "pressure at the outlet", P.p, nominal=1e7)


class Accumulator(Component):
    """Gas-charged accumulator fed by a pressure-compensated pump; state: its pressure p.

    Gas (PHYSICS.md §8 "supply-pressure sag"; standard accumulator sizing): a fixed gas mass,
    polytropic p·V_g^n = p₀·V₀^n (``n`` = 1 isothermal, 1.4 isentropic), precharge ``p_0`` with
    the gas volume ``V_0`` (the accumulator size), so for p > p₀ V_g = V₀(p₀/p)^{1/n} and the
    capacitance is −dV_g/dp = V_g/(n p). Below the precharge the bladder is empty and only the
    oil volume ``V_oil`` (pump line, manifold) is compliant, V_oil/E. The gas capacitance is
    switched in by the smooth step ½(1 + smooth_sign(p − p₀, ``dp_smooth``)), so

        ṗ = (Q_pump(p) + Q_P) / (σ(p)·V_g/(n p) + V_oil/E),   Q_P the flow into port P.

    Pump (pressure-compensated, e.g. axial piston): full flow Q_max below p_set − Δp_c, falling
    linearly to zero at p_set (the compensator band Δp_c = ``dp_comp``):
    Q_pump = Q_max·sat((p_set − p)/Δp_c) with sat(r) = smooth_max0(r, ε) − smooth_max0(r − 1, ε),
    ε = ``eps_comp`` = 0.02: the corners of the characteristic are rounded by at most
    ε/2·Q_max, and above p_set the pump delivers a small positive flow (< ε²/4·Q_max/|r|),
    which a consumer or leakage has to take. In steady state with a draw Q_d < Q_max, p settles
    at p_set − Δp_c·Q_d/Q_max; with Q_d > Q_max the pressure sags.

    Assumptions: no pump or accumulator dynamics besides the gas (no pipe inertia, no heat
    transfer model, relief valve not modelled), pressures absolute, the accumulator sits at the
    supply port (no line).
    """

    KIND = "accumulator-supply"
    PARAMETERS = (
        positive("V_0", "m^3", 1e-2, "gas volume at precharge (accumulator size)",
                 source="assumed (10 L bladder accumulator)"),
        positive("p_0", "Pa", 1.2e7, "gas precharge pressure (absolute)",
                 source="assumed (0.6 p_set, a usual sizing rule)"),
        positive("n", "1", 1.4, "polytropic exponent of the gas (1 isothermal, 1.4 isentropic)",
                 upper=1.67, source="assumed (fast cycles: isentropic N2)"),
        nonnegative("V_oil", "m^3", 1e-3, "compliant oil volume at the supply node",
                    source="assumed"),
        positive("E", "Pa", ISO_VG32.bulk_modulus, "oil bulk modulus", source="PHYSICS.md §1"),
        nonnegative("Q_max", "m^3/s", 2e-3, "maximum pump flow", source="assumed (120 L/min)"),
        positive("p_set", "Pa", 2e7, "compensator setting (zero-flow pressure)",
                 source="PHYSICS.md §3 (P_s ≈ 200 bar)"),
        positive("dp_comp", "Pa", 5e5, "compensator band (full to zero flow)",
                 source="assumed (5 bar)"),
        positive("eps_comp", "1", 0.02, "corner smoothing of the pump characteristic",
                 source="assumed (numerical)"),
        positive("dp_smooth", "Pa", 1e5, "smoothing width of the precharge transition",
                 source="assumed (numerical)"),
    )

    def build(self) -> None:
        # start in the middle of the compensator band, where the characteristic is linear
        # (a start at a corner sends Newton onto the flat part of the pump characteristic)
        p_start = self.values["p_set"] - 0.5 * self.values["dp_comp"]
        p = self.state("p", "Pa", "accumulator (supply) pressure", nominal=1e7, start=p_start)
        P = self.port("P", "supply outlet", p_nominal=1e7, q_nominal=1e-3, p_start=p_start)
        n, p0 = self.par("n"), self.par("p_0")
        V_g = self.par("V_0") * (p0 / p) ** (1.0 / n)
        charged = 0.5 * (1.0 + smooth_sign(p - p0, self.par("dp_smooth")))
        C = charged * V_g / (n * p) + self.par("V_oil") / self.par("E")
        r = (self.par("p_set") - p) / self.par("dp_comp")
        eps = self.par("eps_comp")
        Q_pump = self.par("Q_max") * (smooth_max0(r, eps) - smooth_max0(r - 1.0, eps))
        self.ode(p, (Q_pump + P.q) / C)
        self.residual("port pressure is accumulator pressure", P.p - p)
        self.output("p", "Pa", "supply pressure", p, nominal=1e7)
        self.output("Q_pump", "m^3/s", "pump flow", Q_pump, nominal=1e-3)
        self.output("V_gas", "m^3", "gas volume (valid above precharge)", V_g, nominal=1e-2)

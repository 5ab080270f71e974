"""Reduced, physically structured servo-valve models for control design and identification.

Seed Section 2.5 / Summary: the pilot valve behaves as a 4th-order low pass, the main spool of
the three-stage valve as an integrator inside its electrical position loop (5th order in all);
the relevant static non-linearity is the port-flow characteristic of the main stage
(2.23)–(2.25), written once in ``ports.py``.

- :class:`ReducedThreeStageValve`: pilot = two 2nd-order sections from ``u_pilot`` to the
  normalised pilot flow ``y`` (1 = pilot flow at full pilot command), main spool
  ``ẋ_m = K_i y`` in the loop ``u_pilot = K_pm (u − K_ms x_m)`` (2.22), static main-stage port
  flows. :meth:`ReducedThreeStageValve.from_datasheet` sizes it from catalogue facts.
- :class:`FlowSourceValve`: ideal flow-control valve, spool position = command (optionally
  through a 1st- or 2nd-order spool lag), static port flows sized by the rated flow
  ``Q_N`` at the rated valve drop ``Δp_N``: per land ``Q = Q_N (s/x_max) √(Δp/(Δp_N/2))``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from hydrodesign.components.smooth import smooth_max0, smooth_min0
from hydrodesign.core import Component, Effect, nonnegative, positive
from hydrodesign.core.component import Parameter

from .ports import SpoolPorts, axial_flow_force, port_flows, port_width_for

_FLUID: tuple[Parameter, ...] = (
    positive("rho", "kg/m^3", 870.0, "oil density", "assumed (mineral oil)"),
    positive("eta", "Pa*s", 0.03, "dynamic viscosity (land leakage)", "assumed (ISO VG 32)"),
    positive("C_d", "1", 0.61, "discharge coefficient", "seed text: constant C_d"),
    positive("dp_t", "Pa", 1e5, "laminar transition pressure of the orifice law",
             "chosen so that errors are < 3e-5 at valve drops above 30 bar"),
)


def pilot_flow_gain(y: ca.SX, r: ca.SX, y_c: ca.SX) -> ca.SX:
    """Normalised pilot flow of a pilot whose flow gain falls with its opening (effect
    ``pilot_flow_gain``): ``q = (1 − r)·y + r·y_c·tanh(y/y_c)``. Slope 1 at null (the
    small-signal gain, so ``K_i`` keeps its meaning), ``1 − r`` beyond a few ``y_c``.

    Why: near null the pilot's radial clearance adds a flow of its own, which the opening
    land takes over and the closing land loses (seed (2.17)–(2.18), Fig. 2.15: with 1 µm
    clearance the null flow gain is 44 % above the rated, r = 0.44/1.44). That share fades
    quickly: hydrodesign's two-stage pilot with 1 µm clearance has a secant flow gain of
    1.44 × rated at 0.01 % command, 1.27 at 0.1 %, 1.006 at 1 %. A pilot stage also
    saturates softly (flapper-nozzle, torque motor) over a wider range. One smooth, odd,
    monotonic curve (r < 1) carries either; its describing function enters the fits through
    ``identification.fit``'s pilot column. Measured on ``example_c``'s valve runs: with it
    the three amplitudes fit at once (cost 8585 → 1355, r ≈ 0.77 over y_c ≈ 0.16: the soft
    saturation, not the clearance); without it the 2 % run alone fits to its noise (cost
    2.7) with a 4 % higher small-signal K_i than the 10 % run, whose own linear fit (cost
    103) lags the data by 1.8° at 94 Hz: the gain the loop sees falls as the pilot opens."""
    return (1 - r) * y + r * y_c * ca.tanh(y / y_c)


def _lands(prefix: str, source: str) -> tuple[Parameter, ...]:
    names = ("P→A", "A→T", "B→T", "P→B")
    return tuple(Parameter(f"d_{prefix}{i}", "m", 0.0,
                           f"underlap of land {i}, {names[i - 1]} (negative = overlap)", source)
                 for i in range(1, 5))


def saturate(y: ca.SX, width: float = 0.05) -> ca.SX:
    """Smooth saturation of ``y`` at ±1 (corner width ``width``), odd, slope 1 at 0."""
    return y - smooth_max0(y - 1.0, width) - smooth_min0(y + 1.0, width)


def _ports(c: Component, stage: str, h: ca.SX) -> SpoolPorts:
    p = c.par
    return SpoolPorts(h=h, c_r=p(f"c_r{stage}"),
                      d=tuple(p(f"d_{stage}{i}") for i in range(1, 5)),  # type: ignore[arg-type]
                      cd=p("C_d"), rho=p("rho"), eta=p("eta"), x_t=p(f"x_t{stage}"),
                      dp_t=p("dp_t"), leakage=c.on("port_leakage"),
                      g_lam=p(f"G_{stage}") if c.on("null_leakage") else 0.0)


def _port_residuals(c: Component, x: ca.SX, g: SpoolPorts) -> object:
    P = c.port("P", "supply port", p_start=2e7)
    T = c.port("T", "return port", p_start=0.0)
    A = c.port("A", "load port A", p_start=1e7)
    B = c.port("B", "load port B", p_start=1e7)
    f = port_flows(x, P.p, T.p, A.p, B.p, g)
    c.residual("supply port flow", P.q - f.q_p)
    c.residual("return port flow", T.q + f.q_t)
    c.residual("port A flow", A.q + f.q_a)
    c.residual("port B flow", B.q + f.q_b)
    c.output("Q_A", "m^3/s", "flow out of port A", f.q_a, nominal=1e-3)
    c.output("Q_B", "m^3/s", "flow out of port B", f.q_b, nominal=1e-3)
    c.output("Q_P", "m^3/s", "flow in from the supply port", f.q_p, nominal=1e-3)
    c.output("Q_T", "m^3/s", "flow out to the return port", f.q_t, nominal=1e-3)
    return f


class ReducedThreeStageValve(Component):
    """Three-stage valve, 5th order (seed Section 2.5): pilot as two 2nd-order low-pass
    sections, main spool an integrator ``ẋ_m = K_i·y`` inside the loop (2.22), main-stage
    port flows (2.23)–(2.25) from ``ports.py``. Defaults: critical centre, values of the
    default :class:`~hydrodesign.components.valve.three_stage.ThreeStageValve`.

    Input ``u`` (±1 full scale); ports ``P, T, A, B``. With the effect ``pilot_flow_limit``
    the main-spool velocity ``K_i y`` is limited smoothly (corner 5 %) to ±``v_m_max``: the
    pilot spool stroke limits the pilot flow.

    Effect ``pilot_flow_gain``: the pilot flow gain falls with the pilot opening, the share
    ``r_pg`` of the small-signal gain fading over ``y_pg`` of the pilot flow
    (:func:`pilot_flow_gain`); the small-signal loop is unchanged.

    Effect ``null_leakage``: a laminar conductance ``G_m`` across every main land (ports.py,
    Merritt's practical critical-centre valve, K_c0 = π w r_c²/(32 μ)): the null leakage and
    pressure-flow slope of a real valve without the loss of flow gain near null that the
    sharp-edge area with a clearance (2.24) brings.

    Effect ``opening_limit``: the port flows see the opening ``x_m_open·sat(x_m/x_m_open)``
    (smooth saturation :func:`saturate`, corner 5 %): beyond ±``x_m_open`` the port windows
    are fully open and the flow no longer grows with the stroke (valve flow saturation).
    Effect ``flow_forces``: the axial flow force F_ax (2.19, ``ports.axial_flow_force``,
    restoring) acts on the main spool, which the pilot drives through its end chambers; with
    the main-spool inertia neglected (seed p. 36) the pilot's pressure-flow slope K_c,p turns
    the force into a lost velocity, ``ẋ_m = K_i y − K_ff F_ax`` with ``K_ff = K_c,p/A_m²``
    (the pilot flow drops by K_c,p·F_ax/A_m when its chambers hold F_ax/A_m). With the load
    ports blocked (setup ``valve``) no flow passes the lands and F_ax = 0.
    """

    KIND = "reduced-three-stage-valve"
    PARAMETERS = (
        positive("f_p1", "Hz", 521.0, "natural frequency of pilot section 1",
                 "chosen: fit of the default pilot FRF (flapper mode)"),
        positive("zeta_p1", "1", 0.70, "damping of pilot section 1",
                 "chosen: fit of the default pilot FRF (flapper mode)"),
        positive("f_p2", "Hz", 3615.0, "natural frequency of pilot section 2",
                 "chosen: fit of the default pilot FRF (spool-loop pole 125 Hz)"),
        positive("zeta_p2", "1", 14.5, "damping of pilot section 2 (> 1: two real poles)",
                 "chosen: fit of the default pilot FRF (spool-loop pole 125 Hz)"),
        positive("K_i", "m/s", 0.637, "main-spool velocity per unit pilot command (small signal)",
                 "chosen: pilot flow gain of the default pilot at x_s = 0 over A_m (the 1 µm "
                 "clearance raises it 44 % above the rated 0.44 m/s, seed Fig. 2.15)"),
        positive("v_m_max", "m/s", 0.44, "largest main-spool velocity (pilot flow limit)",
                 "chosen: 8.3 L/min pilot flow at 200 bar into a 20 mm main spool"),
        positive("K_pm", "1", 1.1, "main-spool position loop gain (2.22)", "as ThreeStageValve"),
        positive("K_ms", "1/m", 1.0e3, "main-spool position sensor gain (2.22)",
                 "chosen: 1/x_m_max"),
        positive("x_m_max", "m", 1.0e-3, "rated main-spool stroke", "assumed (±1 mm)"),
        positive("h_m", "m", 0.061, "width of the main-spool port openings (2.24)",
                 "chosen so that the rated flow is 200 L/min at 70 bar valve drop"),
        nonnegative("c_rm", "m", 2.0e-6, "radial clearance of the main spool",
                    "seed text: order 2 µm (p. 45)"),
        *_lands("m", "assumed: critical centre"),
        nonnegative("G_m", "m^3/(s*Pa)", 1.0e-12, "laminar null-leakage conductance of each "
                    "main land (effect null_leakage; ports.py)", "assumed: Merritt's "
                    "π w r_c²/(32 μ) for r_c ≈ 2 µm, w = h_m, ISO VG 32"),
        positive("x_tm", "m", 5.0e-7, "land transition width of the smoothed port switch",
                 "chosen: 0.05 % of x_m_max"),
        positive("x_m_open", "m", 1.0e-3, "spool opening at which the port windows are fully "
                 "open (effect opening_limit)", "assumed: = x_m_max"),
        nonnegative("r_pg", "1", 0.31, "share of the pilot's small-signal flow gain that fades "
                    "with the opening (effect pilot_flow_gain)",
                    "start value: the seed's clearance share, Fig. 2.15 (the 1 µm pilot "
                    "clearance raises the null flow gain 44 % above the rated, 0.44/1.44)"),
        positive("y_pg", "1", 0.1, "normalised pilot flow over which that share fades "
                 "(effect pilot_flow_gain)", "assumed: 10 % of the pilot flow, a start for "
                 "the fit (the clearance alone fades within about 1 %)"),
        nonnegative("K_ff", "m/(s*N)", 1.0e-4, "main-spool velocity lost per newton of axial "
                    "flow force (effect flow_forces): pilot pressure-flow slope / A_m²",
                    "assumed"),
        *_FLUID,
    )
    EFFECTS = (
        Effect("port_leakage", True, "clearance leakage of overlapped main lands (2.25)"),
        Effect("null_leakage", False, "laminar null leakage G_m Δp across every main land "
               "(Merritt 1967: a practical critical-centre valve; ports.py)"),
        Effect("pilot_flow_limit", True, "pilot flow limited to ±1 (pilot spool stroke)"),
        Effect("pilot_flow_gain", False, "pilot flow gain falls with the pilot opening: the "
               "share r_pg of the small-signal gain fades over y_pg (clearance flow near "
               "null, the pilot's soft saturation)"),
        Effect("opening_limit", False, "port opening saturates at ±x_m_open (port windows "
               "fully open): the flow saturates at large spool strokes"),
        Effect("flow_forces", False, "axial flow force (2.19) on the main spool loads the "
               "pilot: main-spool velocity K_i y − K_ff F_ax"),
    )

    def build(self) -> None:
        p = self.par
        u = self.input("u", "1", "valve command (±1 full scale)", nominal=1.0)
        y1 = self.state("y_1", "1", "pilot section 1 output")
        w1 = self.state("w_1", "1/s", "pilot section 1 rate", nominal=1e3)
        y2 = self.state("y_2", "1", "pilot section 2 output = normalised pilot flow")
        w2 = self.state("w_2", "1/s", "pilot section 2 rate", nominal=1e3)
        x_m = self.state("x_m", "m", "main-spool position", nominal=1e-4)
        u_pilot = p("K_pm") * (u - p("K_ms") * x_m)  # (2.22)
        om1, om2 = 2 * ca.pi * p("f_p1"), 2 * ca.pi * p("f_p2")
        self.ode(y1, w1)
        self.ode(w1, om1 ** 2 * (u_pilot - y1) - 2 * p("zeta_p1") * om1 * w1)
        self.ode(y2, w2)
        self.ode(w2, om2 ** 2 * (y1 - y2) - 2 * p("zeta_p2") * om2 * w2)
        v_m = p("K_i") * (pilot_flow_gain(y2, p("r_pg"), p("y_pg"))
                          if self.on("pilot_flow_gain") else y2)
        if self.on("pilot_flow_limit"):
            v_m = p("v_m_max") * saturate(v_m / p("v_m_max"))
        x_open = (p("x_m_open") * saturate(x_m / p("x_m_open"))
                  if self.on("opening_limit") else x_m)
        geom = _ports(self, "m", p("h_m"))
        _port_residuals(self, x_open, geom)
        if self.on("flow_forces"):
            P, T, A, B = (self.ports[k].p for k in ("P", "T", "A", "B"))
            f_ax = axial_flow_force(x_open, P, T, A, B, geom)
            v_m = v_m - p("K_ff") * f_ax
            self.output("F_ax", "N", "axial flow force on the main spool (2.19)", f_ax,
                        nominal=10.0)
        self.ode(x_m, v_m)
        self.output("x_m", "m", "main-spool position", x_m, nominal=1e-4)
        self.output("spool", "1", "normalised main-spool position", x_m / p("x_m_max"))
        self.output("u_pilot", "1", "pilot command (2.22)", u_pilot)
        self.output("pilot_flow", "1", "normalised pilot flow", y2)
        self.output("v_m", "m/s", "main-spool velocity", v_m, nominal=0.1)

    @classmethod
    def loop_gain_for(cls, phase_90_frequency: float, f_p1: float, zeta_p1: float,
                      f_p2: float, zeta_p2: float) -> float:
        """Main-loop crossover ω_m = K_pm K_ms K_i [rad/s] that puts the −90° phase of
        x_m/u = ω_m G/(s + ω_m G) (G the two pilot sections) at ``phase_90_frequency``."""
        s = 2j * math.pi * phase_90_frequency

        def section(f: float, z: float) -> complex:
            w = 2 * math.pi * f
            return w * w / (s * s + 2 * z * w * s + w * w)

        g = section(f_p1, zeta_p1) * section(f_p2, zeta_p2)

        def phase(om: float) -> float:
            return math.degrees(np.angle(om * g / (s + om * g))) + 90.0

        return brentq(phase, 1e-3 * abs(s), 1e2 * abs(s), xtol=1e-9)

    @classmethod
    def from_datasheet(cls, name: str, rated_flow: float, rated_pressure_drop: float,
                       phase_90_frequency: float, spool_stroke: float,
                       **kw: float) -> ReducedThreeStageValve:
        """Size from catalogue facts: rated flow [m³/s] at the rated valve drop [Pa] (A and B
        short-circuited, full stroke), −90° phase frequency [Hz] and main-spool stroke [m].

        ``h_m`` follows from the rated flow (critical centre, two lands in series); the pilot
        sections default to 4× and 2.5× the −90° frequency (damping 0.7, 1.0) unless given in
        ``kw``; the loop gain ``K_i`` is solved so that the phase is −90° at
        ``phase_90_frequency`` with ``K_ms = 1/stroke`` and ``K_pm`` (default 1); the
        velocity limit ``v_m_max`` defaults to ``K_i`` (full pilot command). Other
        parameters (underlaps, clearance, fluid) pass through ``kw``.
        """
        f_p1 = kw.pop("f_p1", 4.0 * phase_90_frequency)
        zeta_p1 = kw.pop("zeta_p1", 0.7)
        f_p2 = kw.pop("f_p2", 2.5 * phase_90_frequency)
        zeta_p2 = kw.pop("zeta_p2", 1.0)
        k_pm = kw.pop("K_pm", 1.0)
        k_ms = kw.pop("K_ms", 1.0 / spool_stroke)
        defaults = {p.name: p.default for p in cls.PARAMETERS}
        cd, rho = kw.get("C_d", defaults["C_d"]), kw.get("rho", defaults["rho"])
        om = cls.loop_gain_for(phase_90_frequency, f_p1, zeta_p1, f_p2, zeta_p2)
        kw.setdefault("x_tm", 5e-4 * spool_stroke)
        kw.setdefault("x_m_open", spool_stroke)
        k_i = om / (k_pm * k_ms)
        kw.setdefault("v_m_max", k_i)  # pilot flow saturates at full pilot command
        return cls(name, f_p1=f_p1, zeta_p1=zeta_p1, f_p2=f_p2, zeta_p2=zeta_p2,
                   K_pm=k_pm, K_ms=k_ms, K_i=k_i, x_m_max=spool_stroke,
                   h_m=port_width_for(rated_flow, rated_pressure_drop, spool_stroke, cd, rho),
                   **kw)


class FlowSourceValve(Component):
    """Ideal flow-control valve: spool position ``x = x_max·u`` (or through a spool lag),
    static four-land port flows (2.16)–(2.18) sized by the rated flow ``Q_N`` at the rated valve
    drop ``Δp_N`` (full stroke, A short-circuited to B): per land
    ``Q = Q_N (s/x_max) √(Δp/(Δp_N/2))``, i.e. ``Q = Q_N √(Δp/Δp_N)`` over the valve.

    Input ``u`` (±1 full scale); ports ``P, T, A, B``. Effects ``spool_lag`` (1st order, time
    constant ``1/(2π f_s)``) and ``spool_lag_second_order`` (2nd order ``f_s``, ``zeta_s``;
    takes precedence).
    """

    KIND = "flow-source-valve"
    PARAMETERS = (
        positive("Q_N", "m^3/s", 200.0 / 60000.0, "rated flow at the rated valve drop",
                 "assumed (datasheet): 200 L/min"),
        positive("dp_N", "Pa", 70e5, "rated valve drop (both lands)", "datasheet convention"),
        positive("x_max", "m", 1.0e-3, "rated spool stroke", "assumed (±1 mm)"),
        nonnegative("c_r", "m", 0.0, "radial clearance (leakage, smooth zero crossing)",
                    "assumed: ideal valve"),
        *_lands("", "assumed: critical centre"),
        positive("x_t", "m", 5.0e-7, "land transition width of the smoothed port switch",
                 "chosen: 0.05 % of x_max"),
        positive("f_s", "Hz", 100.0, "spool lag natural / corner frequency", "assumed"),
        positive("zeta_s", "1", 0.7, "spool lag damping (2nd order)", "assumed"),
        *_FLUID,
    )
    EFFECTS = (
        Effect("spool_lag", False, "1st-order spool lag, corner f_s"),
        Effect("spool_lag_second_order", False, "2nd-order spool lag (f_s, zeta_s)"),
        Effect("port_leakage", True, "clearance leakage of overlapped lands (2.18)"),
    )

    def build(self) -> None:
        p = self.par
        u = self.input("u", "1", "valve command (±1 full scale)", nominal=1.0)
        target = p("x_max") * u
        om = 2 * ca.pi * p("f_s")
        if self.on("spool_lag_second_order"):
            x = self.state("x", "m", "spool position", nominal=1e-4)
            v = self.state("v", "m/s", "spool velocity", nominal=0.1)
            self.ode(x, v)
            self.ode(v, om ** 2 * (target - x) - 2 * p("zeta_s") * om * v)
        elif self.on("spool_lag"):
            x = self.state("x", "m", "spool position", nominal=1e-4)
            self.ode(x, om * (target - x))
        else:
            x = target
        h = p("Q_N") / (p("C_d") * p("x_max") * ca.sqrt(p("dp_N") / p("rho")))
        g = SpoolPorts(h=h, c_r=p("c_r"), d=tuple(p(f"d_{i}") for i in range(1, 5)),  # type: ignore[arg-type]
                       cd=p("C_d"), rho=p("rho"), eta=p("eta"), x_t=p("x_t"), dp_t=p("dp_t"),
                       leakage=self.on("port_leakage"))
        _port_residuals(self, x, g)
        self.output("x", "m", "spool position", x, nominal=1e-4)
        self.output("spool", "1", "normalised spool position", x / p("x_max"))

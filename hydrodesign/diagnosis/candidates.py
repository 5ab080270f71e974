"""The library of candidate unmodelled effects: model extensions with few parameters.

Each :class:`Candidate` switches on physics that already exists in the component library
(never a second copy of an equation) and names the few parameters a refit frees, with their
start values; the grey-box fit (:class:`hydrodesign.identification.fit.GreyBoxFit`) bounds
every fitted parameter to [start/4, 4·start], so the start is the geometric middle of the
plausible range stated per candidate.

- ``spool-overlap`` / ``spool-underlap``: the main-stage lands' under/overlap d_m1..d_m4 of the
  reduced three-stage valve (seed (2.23)–(2.25), ``components/valve/ports.py``), tied to one
  value d for all four lands (a symmetric spool); overlap is d < 0. Seen by the SIDF through
  the equivalent (describing-function) linearisation over the measured spool amplitude
  (``identification.describing._equivalent``): an overlap lowers the flow gain at small amplitudes.
- ``leakage``: laminar internal leakage across the piston Q = C_li (p₁ − p₂)
  (``Actuator`` effect ``internal_leakage``, PHYSICS.md §3).
- ``entrained-air``: free air in the oil, pressure-dependent bulk modulus
  (``Actuator`` effect ``entrained_air``, ``components/fluid.effective_bulk_modulus``).
- ``supply-sag``: the constant supply replaced by an accumulator charged by a
  pressure-compensated pump of limited flow (``components/supply.Accumulator``, PHYSICS.md §8):
  three parameters, the pump flow Q_max, the accumulator's gas volume V_0 at its precharge
  p_0 and the precharge itself. How deep the supply sags is set by Q_max against the mean
  demand; how fast it sags and swings within a cycle by the gas capacitance V_g/(n p), which
  vanishes below the precharge (an empty bladder): a pump flow alone, with a fixed
  accumulator, leaves no gas below a high precharge and cannot follow a supply that falls
  to less than half its setting. The plausible ranges of the size and the precharge are
  wider than the refit's [start/4, 4·start] (``Candidate.ranges``); the three are fitted
  together in the time domain (``timedomain.refine_joint``), the size and the precharge
  anchored at their starts (``Candidate.anchored``).

- ``line-dynamics``: the lines between valve and actuator carry pressure waves. Where the
  campaign's ``[rig]`` lists its lines (:func:`library`): each listed line as a modal line
  (``ModalLine``, seed Appendix D) of its own length and diameter, the listed oil's density
  and viscosity, the effective bulk modulus of the oil in the lines (the wave speed) free;
  a listed line whose first resonance lies far above the band of the data is no candidate.
  Without listed lines: a ``LumpedLine`` (``components/line.py``, PHYSICS.md §4, 4
  segments) of length L (both lines alike), holding a tenth of the chamber's dead volume per
  metre, that volume taken out of the chamber's dead volume (the total oil volume stays the
  one of the nominal model).
- ``coulomb-friction``: smoothed Coulomb friction F_c·sgn(v) of seals (``Actuator`` effect
  ``coulomb_friction``).
- ``valve-saturation``: the main-stage flow saturates at large strokes, the port windows being
  fully open beyond ±x_open (``ReducedThreeStageValve`` effect ``opening_limit``).
- ``flow-forces``: the axial flow force (2.19) on the main spool loads the pilot
  (``ReducedThreeStageValve`` effect ``flow_forces``), a lost main-spool velocity K_ff·F_ax;
  nil with blocked ports, so it shows as a difference of the spool response between the
  valve-alone and the actuator setups.
- ``sensor-dynamics``: the ΔP transducer reads through a first-order lag of corner f_c
  (``Actuator`` effect ``sensor_dynamics``, ``components/sensor.py``).
- ``base-compliance``: the cylinder sits on a spring (k_b) – damper base (``Actuator`` effect
  ``base_compliance``, ``components/base.py``).

The names are the vocabulary of the diagnosis JSON. How each is seen: the SIDF fit linearises
about the trim with describing functions over the measured spool amplitude (the spool
non-linearities: lands, opening limit; the pilot-flow limit) and over the measured piston
velocity amplitude (Coulomb friction, b + 4F_c/(πV)), so those and every linear effect
(leakage, air, lines, sensor, base, flow forces, supply compliance) are in its reach; a supply
that sags only when the demand exceeds the pump is not (a linearisation draws no mean flow):
its pump flow is fitted on the time-domain window of the large-amplitude run
(``diagnosis.timedomain``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping

import casadi as ca

from hydrodesign.components.supply import Accumulator
from hydrodesign.core.system import Dae, System
from hydrodesign.lines import Representation

from .settings import DEFAULTS, DiagnosisSettings

#: factor range of every fitted parameter about its start (GreyBoxFit's default bounds)
BOUNDS = (0.25, 4.0)
#: the log grid of a multi-start refit (factors of the start, inside BOUNDS): the range's
#: geometric sixths and middle
MULTI_STARTS = (0.4, 1.0, 2.5)


@dataclasses.dataclass(frozen=True)
class Candidate:
    """An unmodelled effect as a model extension.

    ``extend(system)`` changes the System in place (components replaced with an effect switched
    on, or swapped for another component type); ``tie(dae)`` optionally ties parameters in the
    flattened Dae; ``params`` maps the qualified parameters the refit frees to a start-value
    function of the nominal Dae (SI); ``meaning`` is the one-line physical meaning."""

    name: str
    meaning: str
    params: Mapping[str, Callable[[Dae], float]]
    extend: Callable[[System], None]
    tie: Callable[[Dae], Dae] | None = None
    #: start factors of a multi-start refit (empty: one start at the start value). A
    #: candidate that adds a resonance whose frequency its parameter sets (a line length, a
    #: base stiffness) has a multimodal fit: the resonance can lock onto the wrong feature of
    #: the measured FRF, so it is refitted from a log grid over its range (same bounds).
    #: So is the ΔP sensor's lag: the calibration absorbs part of it (a lower bulk modulus
    #: and mass), which leaves the lag's fit from one start in a far local optimum
    starts: tuple[float, ...] = ()
    #: explicit ranges (lo, hi) of parameters whose plausible range is wider than the refit's
    #: [start/4, 4·start] (functions of the nominal Dae, SI): used where the time domain fits
    #: them and for the at-a-bound test; the SIDF fit keeps its factor bounds
    ranges: Mapping[str, Callable[[Dae], tuple[float, float]]] = dataclasses.field(
        default_factory=dict)
    #: parameters held near their start by a weak prior when the time domain fits them
    #: (``timedomain.refine_joint``): determined by the data only in some campaigns
    anchored: tuple[str, ...] = ()

    def build(self, system_factory: Callable[[], System]) -> tuple[Dae, dict[str, float]]:
        """The extended Dae and the start values of the candidate's parameters."""
        system = system_factory()
        self.extend(system)
        dae = system.flatten()
        if self.tie is not None:
            dae = self.tie(dae)
        start = {k: float(f(dae)) for k, f in self.params.items()}
        return dae.with_parameters(**start), start

    def range_of(self, dae: Dae, name: str, start: float) -> tuple[float, float]:
        """The range of parameter ``name`` (of this candidate): its explicit range, else
        [start/4, 4·start] (sorted, for a negative start)."""
        if name not in self.ranges:
            return factor_range(start)
        lo, hi = sorted(map(float, self.ranges[name](dae)))
        return lo, hi


def factor_range(start: float) -> tuple[float, float]:
    """The refit's range of a parameter, [start/4, 4·start] (:data:`BOUNDS`; sorted, for a
    negative start)."""
    lo, hi = sorted((BOUNDS[0] * start, BOUNDS[1] * start))
    return lo, hi


def with_effect(component: str, effect: str, **values: float) -> Callable[[System], None]:
    """``extend`` that rebuilds ``component`` with ``effect`` switched on (other effects and
    parameter values kept, ``values`` overriding)."""

    def extend(system: System) -> None:
        c = system.components[component]
        effects = {**c.effects, effect: True}
        system.replace(type(c)(c.name, effects=effects, **{**c.values, **values}))
    return extend


def substituted(dae: Dae, old: ca.SX, new: ca.SX) -> Dae:
    """``dae`` with the parameter symbols ``old`` replaced by the expressions ``new`` in its
    equations, outputs and explicit variables (a ``Candidate.tie``)."""
    def sub(e: ca.SX) -> ca.SX:
        return ca.substitute(e, old, new)
    return dataclasses.replace(dae, f=sub(dae.f), g=sub(dae.g), h=sub(dae.h),
                               explicit={k: sub(v) for k, v in dae.explicit.items()})


def tie_lands(valve: str = "valve", stage: str = "m") -> Callable[[Dae], Dae]:
    """``tie`` that makes the four lands' under/overlaps of ``valve`` one parameter
    (``d_{stage}1`` used for all four: a symmetric spool)."""

    def tie(dae: Dae) -> Dae:
        idx = [dae.kind_of(f"{valve}.d_{stage}{i}")[1] for i in range(1, 5)]
        return substituted(dae, ca.vertcat(*[dae.p[i] for i in idx[1:]]),
                           ca.vertcat(*[dae.p[idx[0]]] * 3))
    return tie


def _lands(sign: float) -> Callable[[Dae], float]:
    # 1 % of the main-spool stroke: range 0.25 … 4 % of the stroke
    return lambda dae: sign * 0.01 * dae.parameter_value("valve.x_m_max")


#: supply-sag: ranges of the accumulator's gas volume at precharge [m^3] (0.1 … 40 L, from a
#: small pressure-line accumulator to a large bladder one) and of its precharge as a fraction
#: of the supply pressure (5 … 90 %; sizing rules put it at 0.6–0.9 of the lowest working
#: pressure). Both start at a usual sizing (a 10 L bladder accumulator precharged to 0.6 p_s,
#: the ``Accumulator`` defaults), where they are anchored (``Candidate.anchored``): above the
#: precharge only the gas content V_0·p_0^(1/n) counts, so the precharge is seen only once
#: the supply falls below it, and on a short window the size trades with the pump flow
SAG_V0_RANGE = (1e-4, 4e-2)
SAG_P0_RANGE = (0.05, 0.9)
SAG_V0_START, SAG_P0_START = 1e-2, 0.6


def _supply_pressure(dae: Dae) -> float:
    v = dae.parameter_value
    return v("supply.p_s") if "supply.p_s" in dae.parameter_names else v("supply.p_set")


def _supply_sag(system: System) -> None:
    """Swap the pressure source for an accumulator of the same setting: p_set = p_s with the
    compensator band of 5 bar above the nominal supply (so that the zero-draw pressure is the
    listed one); gas volume and precharge are the candidate's parameters."""
    old = system.components["supply"]
    p_s = old.values["p_s"]
    dp_comp = 5e5
    system.replace(Accumulator("supply", p_set=p_s + 0.5 * dp_comp, dp_comp=dp_comp,
                               p_0=0.6 * p_s, Q_max=60.0 / 60000.0))


#: line-dynamics: start length [m], line volume per metre as a fraction of the dead volume,
#: segments of the lumped line
LINE_LENGTH, LINE_FRACTION_PER_M, LINE_SEGMENTS = 2.0, 0.1, 4
LINES = (("line_A", "valve.A", "actuator.A", "V_10"), ("line_B", "valve.B", "actuator.B", "V_20"))


def _line_dynamics(system: System) -> None:
    """Replace the direct valve–chamber joints by lumped lines (module docstring); the System
    is changed in place (``hydrodesign.lines.insert_lines`` builds the new one)."""
    from hydrodesign.lines import LineSpec, insert_lines

    act = system.components["actuator"]
    pairs = {frozenset((a, b)) for _, a, b, _ in LINES}
    system.hydraulic = [c for c in system.hydraulic if frozenset(c) not in pairs]
    specs = []
    for name, a, b, vol in LINES:
        area = LINE_FRACTION_PER_M * act.values[vol]
        d = math.sqrt(4.0 * area / math.pi)
        specs.append(LineSpec(name, a, b, LINE_LENGTH, d,
                              representation=Representation("lumped", LINE_SEGMENTS),
                              E=act.values["E"]))
    new = insert_lines(system, specs)
    system.components, system.hydraulic, system.signals = (new.components, new.hydraulic,
                                                           new.signals)


def _tie_lines(dae: Dae) -> Dae:
    """Both lines of one length L (``line_A.length``); each chamber's dead volume reduced by
    its line's volume A_l·L so that the oil volume is the nominal one."""
    sym = {s.name: dae.p[i] for i, s in enumerate(dae.parameters)}
    L = sym["line_A.length"]
    old, new = [sym["line_B.length"]], [L]
    for name, _, _, vol in LINES:
        d = dae.parameter_value(f"{name}.inner_diameter")
        old.append(sym[f"actuator.{vol}"])
        new.append(dae.parameter_value(f"actuator.{vol}") - math.pi * d * d / 4.0 * L)
    return substituted(dae, ca.vertcat(*old), ca.vertcat(*new))


#: listed lines: (line name = the ``[rig]`` facts' prefix, valve port, chamber port, the
#: chamber's dead-volume parameter) and the band [Hz] their modes must cover
LISTED_LINES = (("line_1", "valve.A", "actuator.A", "V_10"),
                ("line_2", "valve.B", "actuator.B", "V_20"))
LINE_BAND_HZ = 1000.0


def listed_lines(facts: Mapping[str, float]) -> list[tuple[str, str, str, str, float, float]]:
    """(name, valve port, chamber port, dead-volume parameter, length, inner diameter) of the
    lines the ``[rig]`` facts list (``line_1.*``, ``line_2.*``), empty unless both are."""
    out = []
    for name, a, b, vol in LISTED_LINES:
        length, diameter = facts.get(f"{name}.length"), facts.get(f"{name}.inner_diameter")
        if length is None or diameter is None:
            return []
        out.append((name, a, b, vol, float(length), float(diameter)))
    return out


def _fluid(facts: Mapping[str, float]) -> tuple[float, float, float]:
    """(ρ, E, ν) of the oil: the ``[rig]`` facts, else ISO VG 32."""
    from hydrodesign.components.fluid import ISO_VG32

    return (float(facts.get("fluid.density", ISO_VG32.density)),
            float(facts.get("fluid.bulk_modulus", ISO_VG32.bulk_modulus)),
            float(facts.get("fluid.kinematic_viscosity", ISO_VG32.kinematic_viscosity)))


def listed_line_resonance(facts: Mapping[str, float]) -> float:
    """The lowest quarter-wave frequency c/(4L) [Hz] of the listed lines at the listed oil's
    wave speed c = √(E/ρ) (the first resonance of a line into a stiff chamber lies between
    it and the half-wave c/(2L)); ∞ without listed lines."""
    rho, E, _ = _fluid(facts)
    lines = listed_lines(facts)
    return min((math.sqrt(E / rho) / (4.0 * L) for *_, L, _ in lines), default=math.inf)


def listed_line_specs(facts: Mapping[str, float], representation: str = "modal") -> list:
    """The listed lines as ``LineSpec`` (valve port → chamber port) with their listed length
    and diameter and the listed oil's density, bulk modulus and viscosity; ``modal``: modal
    lines (``ModalLine``, seed Appendix D: the line with its chamber) with the modes below
    :data:`LINE_BAND_HZ`; otherwise the representation named (e.g. ``exact``)."""
    from hydrodesign.lines import LineSpec, parse_representation

    rho, E, nu = _fluid(facts)
    c = math.sqrt(E / rho)
    return [LineSpec(name, a, b, L, d, rho=rho, E=E, nu=nu,
                     representation=(Representation(
                         "modal", max(2, math.ceil(2.0 * L * LINE_BAND_HZ / c)))
                         if representation == "modal" else parse_representation(representation)),
                     sources={"length": f"[rig] {name}.length",
                              "inner_diameter": f"[rig] {name}.inner_diameter",
                              "rho": "[rig] fluid.density",
                              "nu": "[rig] fluid.kinematic_viscosity"})
            for name, a, b, _, L, d in listed_lines(facts)]


def without_listed_lines(system: System, facts: Mapping[str, float]) -> None:
    """``system`` (lines as volume: each valve port joined to its chamber, the line's oil in
    the chamber's dead volume) made ready for the listed lines: the joints removed and each
    chamber back at its listed dead volume (changed in place)."""
    pairs = {frozenset((a, b)) for _, a, b, _ in LISTED_LINES}
    system.hydraulic = [j for j in system.hydraulic if frozenset(j) not in pairs]
    act = system.components["actuator"]
    values = dict(act.values)
    for *_, vol, L, d in listed_lines(facts):
        values[vol] -= math.pi * d * d / 4.0 * L
    system.replace(type(act)(act.name, effects=dict(act.effects), **values))


def _listed_line_dynamics(facts: Mapping[str, float]) -> Callable[[System], None]:
    """``extend`` that puts the listed lines (:func:`listed_line_specs`, modal) between the
    valve and the chambers (:func:`without_listed_lines`)."""
    from hydrodesign.lines import insert_lines

    def extend(system: System) -> None:
        without_listed_lines(system, facts)
        new = insert_lines(system, listed_line_specs(facts))
        system.components, system.hydraulic, system.signals = (new.components, new.hydraulic,
                                                               new.signals)
    return extend


def _tie_line_moduli(dae: Dae) -> Dae:
    """One effective bulk modulus of the oil in both lines (``line_1.E``: one hose and oil)."""
    sym = {s.name: dae.p[i] for i, s in enumerate(dae.parameters)}
    return substituted(dae, sym["line_2.E"], sym["line_1.E"])


def library(facts: Mapping[str, float] | None = None, f_measured: float | None = None,
            settings: DiagnosisSettings = DEFAULTS) -> dict[str, Candidate]:
    """The candidates for a campaign with ``[rig]`` ``facts`` (SI): :data:`LIBRARY`, but for
    ``line-dynamics`` where the facts list both lines: then each listed line with its own
    length and diameter and the listed oil, freeing only what the facts cannot know, the
    effective bulk modulus of the oil in the lines (hose compliance, air; the wave speed
    √(E/ρ)), started at the listed oil's. With ``f_measured`` (the highest frequency of the
    SIDF points) a line whose first resonance lies above ``settings.line_visible_factor``
    times it is no candidate (the data see it as a volume only)."""
    facts = facts or {}
    out = dict(LIBRARY)
    if listed_lines(facts):
        del out["line-dynamics"]
        if f_measured is None or (listed_line_resonance(facts)
                                  < settings.line_visible_factor * f_measured):
            _, E, _ = _fluid(facts)
            out["line-dynamics"] = Candidate(
                "line-dynamics", "the listed valve-actuator lines carry pressure waves (modal "
                "lines of the listed lengths and diameters; the oil's effective bulk modulus "
                "in the lines in ¼ … 4 × the listed, wave speed ½ … 2 ×)",
                {"line_1.E": lambda d, E=E: E}, _listed_line_dynamics(facts),
                _tie_line_moduli, starts=MULTI_STARTS)
    return out


def _flow_force_gain(share: float) -> Callable[[Dae], float]:
    """K_ff that slows the main-spool loop (rate ω_m = K_pm K_ms K_i) by ``share`` of ω_m
    through the flow-force gradient at null, K_f = dF_ax/dx_m ≈ 2 cos θ C_d h_m (p_s − p_t)
    (both open lands at half the supply drop; cos θ = 0.358, 69° jets, ``ports.SpoolPorts``)."""
    def start(dae: Dae) -> float:
        v = dae.parameter_value
        om = v("valve.K_pm") * v("valve.K_ms") * v("valve.K_i")
        dp = _supply_pressure(dae) - v("tank.p_t")
        return share * om / (2.0 * 0.358 * v("valve.C_d") * v("valve.h_m") * dp)
    return start


LIBRARY: dict[str, Candidate] = {c.name: c for c in (
    Candidate("spool-overlap", "the main-spool lands overlap the ports by d (dead band of "
              "the flow gain around centre); d in 0.25 … 4 % of the spool stroke",
              {"valve.d_m1": _lands(-1.0)}, lambda s: None, tie_lands(), starts=MULTI_STARTS),
    Candidate("spool-underlap", "the main-spool lands underlap the ports by d (flow gain and "
              "pressure-flow coefficient raised around centre); d in 0.25 … 4 % of the stroke",
              {"valve.d_m1": _lands(1.0)}, lambda s: None, tie_lands(), starts=MULTI_STARTS),
    Candidate("leakage", "laminar leakage across the piston, Q = C_li (p1 - p2), C_li in "
              "5e-13 … 8e-12 m^3/(s Pa)",
              {"actuator.C_li": lambda d: 2e-12},
              with_effect("actuator", "internal_leakage")),
    Candidate("entrained-air", "free air in the oil lowers the bulk modulus at low pressure; "
              "air fraction at 1 bar in 0.1 … 1.6 %",
              {"actuator.alpha_air": lambda d: 0.004},
              with_effect("actuator", "entrained_air")),
    Candidate("supply-sag", "the supply is an accumulator (gas volume V_0 at precharge p_0) "
              "fed by a pump of limited flow Q_max: the supply pressure sags at large flows; "
              "Q_max in 15 … 240 L/min, V_0 in 0.1 … 40 L, p_0 in 5 … 90 % of p_s",
              {"supply.Q_max": lambda d: 60.0 / 60000.0,
               "supply.V_0": lambda d: SAG_V0_START,
               "supply.p_0": lambda d: SAG_P0_START * _supply_pressure(d)},
              _supply_sag,
              ranges={"supply.V_0": lambda d: SAG_V0_RANGE,
                      "supply.p_0": lambda d: (SAG_P0_RANGE[0] * _supply_pressure(d),
                                               SAG_P0_RANGE[1] * _supply_pressure(d))},
              anchored=("supply.V_0", "supply.p_0")),
    Candidate("line-dynamics", "the valve-actuator lines carry pressure waves (lumped "
              "lines of length L in 0.5 … 8 m, the oil volume kept)",
              {"line_A.length": lambda d: LINE_LENGTH}, _line_dynamics, _tie_lines,
              starts=MULTI_STARTS),
    Candidate("coulomb-friction", "seal friction F_c sgn(v) on the piston, F_c in "
              "50 … 800 N", {"actuator.F_coulomb": lambda d: 200.0},
              with_effect("actuator", "coulomb_friction")),
    Candidate("valve-saturation", "the main-stage flow saturates beyond a spool opening "
              "x_open (port windows fully open), x_open in 0.75 … 12 % of the stroke",
              {"valve.x_m_open": lambda d: 0.03 * d.parameter_value("valve.x_m_max")},
              with_effect("valve", "opening_limit")),
    Candidate("flow-forces", "the axial flow force on the main spool slows it by K_ff F_ax "
              "(loads the pilot); K_ff from 5 to 80 % of the main-loop rate per flow-force "
              "gradient", {"valve.K_ff": _flow_force_gain(0.2)},
              with_effect("valve", "flow_forces")),
    Candidate("sensor-dynamics", "the ΔP transducer lags with a first-order corner f_c in "
              "25 … 400 Hz", {"actuator.f_dp_sensor": lambda d: 100.0},
              with_effect("actuator", "sensor_dynamics"), starts=MULTI_STARTS),
    Candidate("base-compliance", "the cylinder is mounted on a spring k_b (2.5e6 … 4e7 N/m) "
              "and damper to ground, base mass 500 kg",
              {"actuator.k_base": lambda d: 1.0e7},
              with_effect("actuator", "base_compliance"), starts=MULTI_STARTS),
)}

"""The nominal model of a campaign's rig: its ``[rig]`` facts as a model file (TOML text).

:func:`model_from_campaign` writes the default nominal structure, the model a designer would
build from the datasheets before any measurement (seed Chapter 3 starts from it):

- constant supply and return pressure (``pressure-source``, ``tank``);
- the reduced 5th-order three-stage valve (seed Section 2.5) sized as
  :meth:`~hydrodesign.components.valve.reduced.ReducedThreeStageValve.from_datasheet` does,
  from ``valve.rated_flow``, ``valve.rated_pressure_drop``, ``valve.phase_90_frequency`` and
  ``valve.spool_stroke``, with a pilot flow gain that falls with the pilot opening (effect
  ``pilot_flow_gain``: started at the seed's clearance share of the null gain, r = 0.31,
  fading over 10 % of the pilot flow; the fit identifies both) and with critical-centre
  main-stage lands (no under- or overlap);
- the null leakage of a real critical-centre valve, through the main spool's radial clearance
  c_rm: the sharp-edge clearance area h√(s² + c_r²) of (2.24) and a laminar conductance G_m
  across every main land (effect ``null_leakage``, ports.py: Merritt's (1967) K_c0 =
  π w r_c²/(32 μ) for the port width h_m, with the ideal valve's flow gain at null). With the
  datasheet's ``valve.internal_leakage`` (spool centred, ports blocked, at the supply
  pressure) the clearance is the one at which both together pass it
  (:func:`null_leakage_setting`); without it the seed's "order 2 µm" (p. 45). The leakage
  sets the chamber pressures at rest (ideal ports with c_rm = 0 let the low-pressure chamber
  drain to the return pressure) and the valve's pressure-flow coefficient K_c at null, hence
  the damping of the hydraulic resonance. The grey-box fit identifies c_rm and G_m
  (``hydrodesign identify``: chamber pressures at rest and the SIDF). A clearance as large as
  a real valve's leakage needs through the sharp-edge area alone would remove the flow gain
  within ±c_r of null; the laminar path keeps it;
- the actuator with the listed areas, stroke, viscous friction and bearing leakage (to the
  tank), optionally a leakage across the piston (``internal_leakage``, C_li, started at the
  component's assumed value; the facts list none), and the cavitation floor (effect
  ``cavitation``: the chamber pressures stay above zero absolute, as a real fluid's do; a
  large run can pull a chamber to 0 bar, tests/test_identify.py);
- the lines as volume only: π d²/4 · L of each line added to the chamber's dead volume
  (PHYSICS.md §3: "dead volumes incl. lines if lines are not modelled");
- the load mass, and the constant load force. Sign: the campaign's ``load.gravity_force`` is
  "+ pushes towards +x", the actuator's ``gravity_force`` parameter acts towards x = 0, so the
  parameter is minus the campaign value.

Pressures: the model's pressures are absolute (``hydrodesign.components``). The campaign's
supply 200 bar and return 2 bar are taken as absolute too, i.e. in the reference of the
measured p_1, p_2, which are then compared with the model's states without an offset (the
examples' measured chamber pressures carry no visible atmospheric offset; reading 200 bar as
gauge would move both by 1 bar, 0.5 % of the supply).

Every value's source names the ``[rig]`` key(s) it comes from (``campaign [rig] <key>``).
"""

from __future__ import annotations

import json
import math

import casadi as ca

from ..components.actuator import Actuator
from ..components.valve.ports import SpoolPorts, port_flows
from ..components.valve.reduced import ReducedThreeStageValve
from ..errors import InputError
from ..units import format_quantity
from .data import Campaign

#: The valve parameters that ``from_datasheet`` sizes and the model file sets.
_VALVE_SIZED = ("f_p1", "zeta_p1", "f_p2", "zeta_p2", "K_i", "v_m_max", "K_pm", "K_ms",
                "x_m_max", "h_m", "x_tm")
_VALVE_KEYS = ("valve.rated_flow", "valve.rated_pressure_drop", "valve.phase_90_frequency",
               "valve.spool_stroke")
_UNITS = {p.name: p.unit for p in ReducedThreeStageValve.PARAMETERS}
_PILOT = {p.name: p for p in ReducedThreeStageValve.PARAMETERS if p.name in ("r_pg", "y_pg")}
_ACT = {p.name: p for p in Actuator.PARAMETERS if p.name == "C_li"}


def _fact(campaign: Campaign, key: str) -> float:
    if key not in campaign.rig:
        raise InputError(f"{campaign.path or campaign.name}: rig.{key}: missing; the nominal "
                         f"model needs it")
    value = campaign.rig[key]
    if not isinstance(value, float):
        raise InputError(f"{campaign.path or campaign.name}: rig.{key}: expected a quantity, "
                         f"got {value!r}")
    return value


def merritt_null_leakage(width: float, clearance: float, viscosity: float) -> float:
    """Laminar null-leakage conductance of one land of a practical critical-centre valve,
    K_c0 = π w r_c²/(32 μ) [m³/(s·Pa)] (Merritt 1967, ch. 5): port width ``width`` w [m],
    radial clearance ``clearance`` r_c [m], dynamic viscosity ``viscosity`` μ [Pa s]."""
    return math.pi * width * clearance ** 2 / (32.0 * viscosity)


def _s(text: str) -> str:
    """A TOML basic string (JSON string syntax is valid TOML; UTF-8 kept)."""
    return json.dumps(text, ensure_ascii=False)


def _entry(name: str, value: float, unit: str, source: str) -> str:
    text = (repr(float(value)) if unit in ("", "1") else
            f"{float(value)!r} {unit}")
    return f"{name} = {{ value = {_s(text)}, source = {_s(source)} }}"


#: the nominal radial clearance of the main spool (seed p. 45: "order 2 µm")
CLEARANCE = 2.0e-6


def blocked_port_leakage(ports: SpoolPorts, p_s: float,
                         p_t: float) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The main stage's internal leakage as a datasheet states it: spool centred (x = 0), both
    load ports blocked, supply at ``p_s``, return at ``p_t``, from ``ports.port_flows``
    (2.23)–(2.25). Returns the ports' normalised pressures π = [π_A, π_B] (symbols, p = p_t +
    π (p_s − p_t)), the blocked ports' flows [q_a, q_b] (zero at the ports' pressures) and the
    supply flow q_p, as expressions of π."""
    pi = ca.SX.sym("pi", 2)
    f = port_flows(0.0, p_s, p_t, p_t + pi[0] * (p_s - p_t), p_t + pi[1] * (p_s - p_t), ports)
    return pi, ca.vertcat(f.q_a, f.q_b), f.q_p


def null_leakage_setting(leakage: float, valve: ReducedThreeStageValve, p_s: float,
                         p_t: float, rho: float, eta: float, clearance_flow: bool,
                         laminar: bool = True) -> tuple[float, float]:
    """``(c_rm, G_m)`` of the nominal main stage whose internal leakage
    (:func:`blocked_port_leakage`) is the datasheet's ``leakage`` [m³/s] at ``p_s`` → ``p_t``.

    ``clearance_flow``: one radial clearance r_c carries both paths of a practical
    critical-centre valve, the sharp-edge clearance area h_m r_c of (2.24) and Merritt's
    laminar K_c0 = π h_m r_c²/(32 η) per land (:func:`merritt_null_leakage`): returns
    ``(r_c, K_c0(r_c))``, or ``(r_c, 0)`` without the ``laminar`` path. Otherwise the ports
    are ideal (c_rm = 0) and the laminar conductance alone passes the leakage: ``(0, G)``.
    Either way the smoothed land switch of ports.py is part of the flow, so the nominal model
    reproduces the fact as it is simulated.
    Solved by Newton (CasADi ``rootfinder``) on the port equations; q_p grows monotonically
    with r_c and G. Raises ``ValueError`` when no positive clearance or conductance passes
    ``leakage``."""
    if not (clearance_flow or laminar):
        raise ValueError("a valve without clearance flow and laminar leakage cannot leak")
    z = ca.SX.sym("z")  # r_c / CLEARANCE, or G over the bridge's G = leakage/(p_s − p_t)
    v = valve.values
    if clearance_flow:
        c_r = CLEARANCE * z
        g_lam = merritt_null_leakage(v["h_m"], c_r, eta) if laminar else 0.0
    else:
        c_r, g_lam = 0.0, z * leakage / (p_s - p_t)
    ports = SpoolPorts(h=v["h_m"], c_r=c_r, d=(0.0, 0.0, 0.0, 0.0), cd=v["C_d"], rho=rho,
                       eta=eta, x_t=v["x_tm"], dp_t=v["dp_t"], leakage=clearance_flow,
                       g_lam=g_lam)
    pi, blocked, q_p = blocked_port_leakage(ports, p_s, p_t)
    unknowns = ca.vertcat(pi, z)
    residual = ca.vertcat(blocked, q_p - leakage) / leakage
    solve = ca.rootfinder("null_leakage", "newton", {"x": unknowns, "g": residual},
                          {"abstol": 1e-12, "max_iter": 100, "error_on_fail": False})
    sol = solve(x0=[0.5, 0.5, 1.0])
    if not solve.stats()["success"] or not float(sol["x"][2]) > 0.0:
        raise ValueError(f"{leakage * 6e4:g} L/min cannot be passed by the nominal valve's "
                         f"centred spool at {(p_s - p_t) / 1e5:g} bar (no positive clearance "
                         f"or conductance does)")
    k = float(sol["x"][2])
    if clearance_flow:
        r_c = CLEARANCE * k
        return r_c, merritt_null_leakage(v["h_m"], r_c, eta) if laminar else 0.0
    return 0.0, k * leakage / (p_s - p_t)


def _null_leakage(campaign: Campaign, valve: ReducedThreeStageValve, clearance: float | None,
                  laminar: bool, mu: float) -> tuple[float, float, str, str]:
    """The nominal valve's clearance c_rm and laminar conductance G_m with their sources
    (:func:`model_from_campaign`'s ``clearance`` and ``null_leakage``)."""
    fact = campaign.rig.get("valve.internal_leakage")
    fitted = "; identified by the fit"
    merritt = ("Merritt's K_c0 = π w r_c²/(32 μ) with w = h_m, r_c = {:.4g} µm, μ = ρν of "
               "the listed fluid")
    if isinstance(fact, float) and (clearance is None or clearance == 0.0 and laminar):
        p_s = _fact(campaign, "supply.pressure")
        p_t = _fact(campaign, "supply.return_pressure")
        try:
            c_rm, g_m = null_leakage_setting(fact, valve, p_s, p_t,
                                             _fact(campaign, "fluid.density"), mu,
                                             clearance_flow=clearance is None, laminar=laminar)
        except ValueError as err:
            raise InputError(f"{campaign.path or campaign.name}: rig.valve.internal_leakage: "
                             f"{err}") from None
        stated = (f"campaign [rig] valve.internal_leakage ({fact * 6e4:.4g} L/min, spool "
                  f"centred, ports blocked, supply.pressure to supply.return_pressure)")
        if clearance is None:
            return (c_rm, g_m, stated + ": the radial clearance whose clearance flow (2.24)"
                    + (" and Merritt laminar leakage pass" if laminar else " passes") + " it"
                    + fitted, stated + ": " + merritt.format(c_rm * 1e6) + fitted)
        return (0.0, g_m, "campaign [rig] valve.kind (ideal critical-centre ports)",
                stated + ": the laminar conductance of each land that passes it alone" + fitted)
    r_c = CLEARANCE if clearance is None else clearance
    c_src = ("seed text: radial clearance of order 2 µm (p. 45); not in the campaign's [rig] "
             "facts" + fitted if r_c > 0 else
             "campaign [rig] valve.kind (ideal critical-centre ports)")
    g_ref = r_c or CLEARANCE
    return (r_c, merritt_null_leakage(valve.values["h_m"], g_ref, mu), c_src,
            "start value: " + merritt.format(g_ref * 1e6) + fitted)


def model_from_campaign(campaign: Campaign, clearance: float | None = None,
                        pilot_gain: bool = True, null_leakage: bool = True,
                        internal_leakage: bool = False, cavitation: bool = True) -> str:
    """TOML text (``hydrodesign.modelfile`` format) of the rig's nominal model (module docstring).
    ``clearance``: the main spool's radial clearance c_rm [m]; 0 gives ideal critical-centre
    ports without port leakage; ``None`` (default): the clearance at which the valve passes
    the datasheet's ``valve.internal_leakage`` (:func:`null_leakage_setting`, through the
    clearance area and, with ``null_leakage``, Merritt's laminar leakage of that clearance),
    or :data:`CLEARANCE` without that fact. With ideal ports and ``null_leakage`` the laminar
    conductance G_m alone passes the stated leakage; without the fact it is Merritt's for
    :data:`CLEARANCE`. A positive ``clearance`` is taken as given, with Merritt's G_m for it.
    ``pilot_gain``: the pilot flow gain that falls with the opening (effect ``pilot_flow_gain``,
    started at the seed's clearance share r = 0.31); False: a constant pilot flow gain up to the
    pilot-flow limit. ``null_leakage``: the valve's laminar null leakage G_m (module
    docstring). ``internal_leakage``: a leakage across the piston C_li as well.
    ``cavitation``: the chamber pressures' floor at zero absolute (module docstring). Raises
    :class:`~hydrodesign.errors.InputError` if a needed fact is missing or the valve is not a
    three-stage valve (the only nominal valve structure here)."""
    if clearance is not None and not clearance >= 0.0:
        raise ValueError(f"clearance must be >= 0, not {clearance!r}")
    where = campaign.path or campaign.name
    kind = campaign.rig.get("valve.kind", "three-stage")
    if kind != "three-stage":
        raise InputError(f"{where}: rig.valve.kind: {kind!r}; the nominal model has a "
                         f"three-stage valve only")
    act_kind = campaign.rig.get("actuator.kind", "double-concentric")
    q_n, dp_n, f90, stroke_v = (_fact(campaign, k) for k in _VALVE_KEYS)
    valve = ReducedThreeStageValve.from_datasheet("valve", q_n, dp_n, f90, stroke_v)
    mu = _fact(campaign, "fluid.density") * _fact(campaign, "fluid.kinematic_viscosity")
    c_rm, g_m, c_src, g_src = _null_leakage(campaign, valve, clearance, null_leakage, mu)

    def line_volume(i: int) -> float:
        d = _fact(campaign, f"line_{i}.inner_diameter")
        return math.pi * d * d / 4.0 * _fact(campaign, f"line_{i}.length")

    v10 = _fact(campaign, "actuator.dead_volume_1") + line_volume(1)
    v20 = _fact(campaign, "actuator.dead_volume_2") + line_volume(2)
    leak = _fact(campaign, "actuator.bearing_leakage")
    stroke = _fact(campaign, "actuator.stroke")
    positions = [r.piston_position for r in campaign.runs if r.piston_position is not None]
    x_op = positions[0] if positions else 0.5 * stroke

    lines = [*_model_header(campaign, where, c_rm), *_fluid_and_supply(campaign),
             *_valve_table(valve, c_rm, g_m, c_src, g_src, null_leakage, pilot_gain),
             *_actuator_table(campaign, stroke, v10, v20, leak, internal_leakage, cavitation),
             *_signals_and_trim(x_op)]
    if act_kind not in ("double-concentric", "double-rod", "single-rod"):
        raise InputError(f"{where}: rig.actuator.kind: {act_kind!r} is not known")
    return "\n".join(lines) + "\n"


#: the source of a value read from the campaign's facts (followed by the key)
_SRC = "campaign [rig] "


def _model_header(campaign: Campaign, where: str, c_rm: float) -> list[str]:
    """The model file's opening comment, connections and ``[model]`` table."""
    model_name = "rig_" + "".join(ch if ch.isalnum() else "_" for ch in campaign.name)
    return [
        f"# Nominal model of the rig of campaign {campaign.name!r} ({where}), written by",
        "# hydrodesign.identification.rig_model.model_from_campaign from its [rig] facts:",
        f"# reduced three-stage valve (datasheet sizing, critical centre, clearance "
        f"{c_rm * 1e6:.4g} µm), lines as",
        "# volume only, constant supply and return pressure (taken as absolute).",
        "",
        "connections = [",
        '    ["supply.P", "valve.P"],',
        '    ["tank.T", "valve.T"],',
        '    ["valve.A", "actuator.A"],',
        '    ["valve.B", "actuator.B"],',
        '    ["actuator.D", "tank.T"],',
        "]",
        "",
        "[model]",
        f"name = {_s(model_name)}",
        f"description = {_s(f'nominal model of the rig of campaign {campaign.name}')}",
        "",
    ]


def _fluid_and_supply(campaign: Campaign) -> list[str]:
    """The ``[fluid]`` table and the constant supply and return pressure (taken as
    absolute)."""
    src = _SRC
    return [
        "[fluid]",
        _entry("density", _fact(campaign, "fluid.density"), "kg/m^3", src + "fluid.density"),
        _entry("bulk_modulus", _fact(campaign, "fluid.bulk_modulus"), "Pa",
               src + "fluid.bulk_modulus"),
        _entry("kinematic_viscosity", _fact(campaign, "fluid.kinematic_viscosity"), "m^2/s",
               src + "fluid.kinematic_viscosity"),
        "",
        "[components.supply]",
        'type = "pressure-source"',
        "[components.supply.parameters]",
        _entry("p_s", _fact(campaign, "supply.pressure"), "Pa",
               src + "supply.pressure (taken as absolute)"),
        "",
        "[components.tank]",
        'type = "tank"',
        "[components.tank.parameters]",
        _entry("p_t", _fact(campaign, "supply.return_pressure"), "Pa",
               src + "supply.return_pressure (taken as absolute)"),
        "",
    ]


def _valve_table(valve: ReducedThreeStageValve, c_rm: float, g_m: float, c_src: str,
                 g_src: str, null_leakage: bool, pilot_gain: bool) -> list[str]:
    """The reduced three-stage valve: datasheet sizing, critical-centre lands, the null
    leakage (c_rm, G_m) and the pilot flow gain's start (module docstring)."""
    src = _SRC
    sized = src + ", ".join(_VALVE_KEYS) + " (sized as ReducedThreeStageValve.from_datasheet)"
    return [
        "[components.valve]",
        'type = "reduced-three-stage-valve"',
        f"effects = {{ port_leakage = {'true' if c_rm > 0 else 'false'}, "
        f"null_leakage = {'true' if null_leakage else 'false'}, "
        f"pilot_flow_limit = true, pilot_flow_gain = {'true' if pilot_gain else 'false'} }}",
        "[components.valve.parameters]",
        *(_entry(n, valve.values[n], _UNITS[n], sized) for n in _VALVE_SIZED),
        _entry("c_rm", c_rm, "m", c_src),
        *((_entry("G_m", g_m, "m^3/(s*Pa)", g_src),) if null_leakage else ()),
        *(_entry(f"d_m{i}", 0.0, "m", src + "valve.kind (nominal: critical-centre lands)")
          for i in range(1, 5)),
        *((_entry("r_pg", _PILOT["r_pg"].default, "1", _PILOT["r_pg"].source + "; "
                  "identified by the fit"),
           _entry("y_pg", _PILOT["y_pg"].default, "1", _PILOT["y_pg"].source + "; "
                  "identified by the fit")) if pilot_gain else ()),
        "",
    ]


def _actuator_table(campaign: Campaign, stroke: float, v10: float, v20: float, leak: float,
                    internal_leakage: bool, cavitation: bool) -> list[str]:
    """The actuator: the listed areas, stroke, friction and bearing leakage, the dead volumes
    with the lines' volumes, the load mass and force (module docstring)."""
    src = _SRC
    return [
        "[components.actuator]",
        'type = "actuator"',
        f"effects = {{ bearing_leakage = {'true' if leak > 0 else 'false'}, "
        f"internal_leakage = {'true' if internal_leakage else 'false'}, "
        f"cavitation = {'true' if cavitation else 'false'}, "
        f"coulomb_friction = false, end_stops = true }}",
        "[components.actuator.parameters]",
        _entry("stroke", stroke, "m", src + "actuator.stroke"),
        _entry("M", _fact(campaign, "load.mass"), "kg", src + "load.mass"),
        _entry("area_1", _fact(campaign, "actuator.area_1"), "m^2", src + "actuator.area_1"),
        _entry("area_2", _fact(campaign, "actuator.area_2"), "m^2", src + "actuator.area_2"),
        _entry("V_10", v10, "m^3", src + "actuator.dead_volume_1 + line_1.length × π "
               "line_1.inner_diameter²/4 (line as volume only)"),
        _entry("V_20", v20, "m^3", src + "actuator.dead_volume_2 + line_2.length × π "
               "line_2.inner_diameter²/4 (line as volume only)"),
        _entry("C_lb", leak, "m^3/(s*Pa)", src + "actuator.bearing_leakage"),
        *((_entry("C_li", _ACT["C_li"].default, "m^3/(s*Pa)", "start value: Actuator default ("
                  + _ACT["C_li"].source + "; the [rig] facts list none), identified by the "
                  "fit"),) if internal_leakage else ()),
        _entry("b", _fact(campaign, "actuator.viscous_friction"), "N*s/m",
               src + "actuator.viscous_friction"),
        _entry("gravity_force", -_fact(campaign, "load.gravity_force"), "N",
               src + "load.gravity_force (sign flipped: the campaign's force pushes towards "
               "+x, the parameter acts towards x = 0)"),
        "",
    ]


def _signals_and_trim(x_op: float) -> list[str]:
    """The campaign's signal names mapped to the model's quantities, the trim's free input
    and the operating point at the piston position ``x_op``."""
    return [
        "[signals]",
        'u = "valve.u"',
        'x_m = "valve.spool"',
        'x = "actuator.x"',
        'x_p = "actuator.x"',
        'a_p = "actuator.a"',
        'dp = "actuator.dp"',
        'p_1 = "actuator.p_1"',
        'p_2 = "actuator.p_2"',
        'F = "actuator.F_ext"',
        "",
        "[trim]",
        'free = ["valve.u"]',
        "",
        "[operating_point]",
        f"x = {_s(format_quantity(x_op, 'm'))}",
        'F = "0 N"',
    ]

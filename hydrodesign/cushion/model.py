"""Cushioned actuator systems, failure scenarios and the steady motion they start from.

PHYSICS.md §7: the worst case is the valve saturated towards the end, the supply still pushing,
gravity, over a range of load masses. Two systems are built from the same components:

- :func:`cushioned_system` — the full model (any valve) with a cushion inserted between the
  actuator chamber at the chosen end and the valve port; the chamber's dead volume becomes the
  cushion's dead volume ``V_c0`` and the rest of it the cushion's port volume ``V_d``;
- :func:`design_system` — the same actuator and cushion with the saturated valve replaced by two
  fixed orifices (supply → driving chamber, cushion port → tank) whose areas reproduce the
  full model's steady motion at full speed (same Cd·A·√(2Δp/ρ) law), for the design NLP.

:func:`steady_motion` solves the full non-linear equations for the steady run at a fixed
position (every state derivative zero except ẋ = v), by CasADi's Newton rootfinder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from hydrodesign.components.actuator import Actuator
from hydrodesign.components.cushion import HoleGeometry, PegGeometry, cushion_component
from hydrodesign.components.plug import Orifice
from hydrodesign.components.supply import PressureSource, Tank
from hydrodesign.core import System
from hydrodesign.core.system import Dae
from hydrodesign.errors import InputError

G = 9.81
CUSHION = "cushion"


@dataclass(frozen=True)
class Scenario:
    """One failure case: load mass M [kg], speed into the end as a fraction of the maximum
    (saturated-valve) speed, and the weight along the axis [N] (towards x = 0, as the
    actuator's ``gravity_force``)."""

    name: str
    mass: float
    speed_factor: float = 1.0
    gravity_force: float = 0.0


@dataclass(frozen=True)
class CushionSpec:
    """What the cushion must do and the fixed construction data (SI)."""

    end: int = 2
    length: float = 0.2            # cushion length s_c
    rated_pressure: float = 2.5e7  # the cylinder's rated pressure (ISO 6022 250 bar series,
    #                                the series above the model's 200 bar supply)
    pressure_factor: float = 2.0   # the cushion peak allowed as a multiple of the rated
    #                                pressure (assumed: a brief transient, not a working load)
    v_final: float = 0.1           # allowed speed at the end cap
    dead_volume: float = 5.0e-5    # trapped volume left at full insertion (V_c0)
    bore: float = 0.03             # PIH bore diameter
    knots: int = 9                 # PIH profile knots
    holes: int = 8                 # CDH hole count
    pressure_margin: float = 0.05  # the NLP keeps p ≤ (1 − margin)·p_max (model differences)
    entry: float = 0.025           # steady run starts this far before the cushion (before
    #                                the CDH main port, 20 mm, starts to close)

    @property
    def p_max(self) -> float:
        """Peak cushion pressure limit (absolute): rated pressure × pressure factor."""
        return self.rated_pressure * self.pressure_factor

    def limits(self) -> dict:
        """The limits and their source, SI (for JSON and the report)."""
        return {"peak_pressure": self.p_max, "rated_pressure": self.rated_pressure,
                "pressure_factor": self.pressure_factor,
                "pressure_source": f"cylinder rated pressure {self.rated_pressure / 1e5:g} bar "
                                   f"(ISO 6022 250 bar series) x {self.pressure_factor:g} "
                                   f"(assumed allowance for the brief cushion peak)",
                "final_speed": self.v_final}

    @property
    def p_design(self) -> float:
        """The pressure bound of the design NLP: (1 − pressure_margin)·p_max."""
        return (1.0 - self.pressure_margin) * self.p_max


def design_scenarios(actuator_mass: float, upright: bool = True) -> list[Scenario]:
    """Mass 0.75/1/1.25 × the model's M at full speed; the heaviest also with its weight
    (an upright leg) pushing towards the end 1 or pulling away from end 2."""
    out = [Scenario("M-25%", 0.75 * actuator_mass), Scenario("M", actuator_mass),
           Scenario("M+25%", 1.25 * actuator_mass)]
    if upright:
        m = 1.25 * actuator_mass
        out.append(Scenario("M+25% upright", m, 1.0, m * G))
    return out


def unseen_scenarios(actuator_mass: float) -> list[Scenario]:
    """Not designed for (issue 7): the model's mass M +20 % and −20 % at full speed, and M at
    70 % of the full speed (−30 %)."""
    return [Scenario("M+20%", 1.2 * actuator_mass),
            Scenario("M-20%", 0.8 * actuator_mass),
            Scenario("M at 70% speed", actuator_mass, 0.7)]


def find_actuator(system: System) -> Actuator:
    acts = [c for c in system.components.values() if isinstance(c, Actuator)]
    if len(acts) != 1:
        raise InputError(f"cushion design needs exactly one actuator in the model, found "
                         f"{len(acts)}")
    return acts[0]


def _chamber(end: int) -> tuple[str, str, str]:
    """(cushion chamber port, dead-volume parameter, driving chamber port) of ``end``."""
    return ("B", "V_20", "A") if end == 2 else ("A", "V_10", "B")


def _actuator_copy(act: Actuator, **values: float) -> Actuator:
    return Actuator(act.name, effects=dict(act.effects), **{**act.values, **values})


def cushioned_system(system: System, geometry: PegGeometry | HoleGeometry,
                     spec: CushionSpec) -> System:
    """The full model with the cushion at ``spec.end`` (module docstring)."""
    act = find_actuator(system)
    port, vpar, _ = _chamber(spec.end)
    target = f"{act.name}.{port}"
    v_total = act.values[vpar]
    if v_total <= spec.dead_volume:
        raise InputError(f"actuator {vpar} = {v_total:g} m^3 is not above the cushion dead "
                         f"volume {spec.dead_volume:g} m^3")
    new = System(system.name + "_cushioned", [], aliases=dict(system.aliases),
                 trim_free=list(system.trim_free))
    for c in system.components.values():
        new.add(_actuator_copy(act, **{vpar: spec.dead_volume}) if c is act else c)
    new.add(cushion_component(CUSHION, geometry, spec.end, stroke=act.values["stroke"],
                              V_d=v_total - spec.dead_volume))
    found = False
    for a, b in system.hydraulic:
        if target in (a, b):
            other = b if a == target else a
            new.connect(target, f"{CUSHION}.a")
            new.connect(f"{CUSHION}.b", other)
            found = True
        else:
            new.connect(a, b)
    if not found:
        raise InputError(f"port {target} is not connected; no cushion can be inserted")
    for a, b in system.signals:
        new.connect(a, b)
    new.connect(f"{act.name}.x", f"{CUSHION}.x")
    return new


@dataclass(frozen=True)
class ValveEquivalent:
    """The saturated valve as two fixed orifices (areas at Cd = 0.61) and the pressures."""

    area_in: float
    area_out: float
    p_s: float
    p_t: float
    v_max: float


def valve_input(dae: Dae) -> str:
    if "u" in dae.aliases:
        return dae.canonical("u")
    if dae.trim_free:
        return dae.canonical(dae.trim_free[0])
    raise InputError("the model names no valve command (alias u or a trim-free input)")


def steady_motion(dae: Dae, x_name: str, x_value: float, inputs: dict[str, float],
                  params: dict[str, float], v_guess: float) -> np.ndarray:
    """States and algebraics (concatenated, SI) of the steady run at x = ``x_value``:
    all state derivatives but ẋ zero, by Newton on the scaled equations."""
    ix = dae.kind_of(x_name)[1]
    iv = dae.kind_of(x_name.rsplit(".", 1)[0] + ".v")[1]
    nx = dae.x.numel()
    others = [i for i in range(nx) if i != ix]
    u = dae.u_default()
    for k, v in inputs.items():
        u[dae.kind_of(k)[1]] = v
    p = dae.with_parameters(**params).p_values
    nom = np.concatenate([dae.x_nominal()[others], dae.z_nominal()])
    us = ca.SX.sym("us", len(others) + dae.z.numel())
    xfull = [None] * nx
    for j, i in enumerate(others):
        xfull[i] = us[j] * nom[j]
    xfull[ix] = x_value
    xv = ca.vertcat(*xfull)
    zv = us[len(others):] * nom[len(others):]
    fz = ca.Function("fz", [dae.x, dae.z, dae.u, dae.p], [dae.f, dae.g])
    f, g = fz(xv, zv, u, p)
    xn = dae.x_nominal()
    res = ca.vertcat(*[f[i] / xn[i] for i in others], g)
    rf = ca.rootfinder("steady", "newton", ca.Function("r", [us], [res]),
                       {"error_on_fail": False, "max_iter": 200})
    guess = np.concatenate([dae.x_start()[others], dae.z_start()]) / nom
    guess[others.index(iv)] = v_guess / nom[others.index(iv)]
    sol = np.array(rf(guess)).ravel()
    r = np.abs(np.array(ca.Function("r", [us], [res])(sol)).ravel())
    if not np.all(np.isfinite(r)) or r.max() > 1e-6:
        raise RuntimeError(f"steady motion at {x_name} = {x_value:g} m not found "
                           f"(residual {r.max():.3g})")
    out = np.empty(nx + dae.z.numel())
    out[others] = sol[:len(others)] * nom[:len(others)]
    out[ix] = x_value
    out[nx:] = sol[len(others):] * nom[len(others):]
    return out


def valve_equivalent(system: System, dae: Dae, spec: CushionSpec,
                     gravity_force: float = 0.0) -> ValveEquivalent:
    """Orifice areas giving the full model's saturated steady run (towards ``spec.end``)."""
    act = find_actuator(system)
    s = act.values["stroke"]
    sign = 1.0 if spec.end == 2 else -1.0
    sol = steady_motion(dae, f"{act.name}.x", 0.5 * s, {valve_input(dae): sign},
                        {f"{act.name}.gravity_force": gravity_force}, sign * 1.0)
    val = dict(zip(dae.state_names + dae.algebraic_names, sol, strict=True))
    v = abs(val[f"{act.name}.v"])
    p_drive = val[f"{act.name}.p_1" if spec.end == 2 else f"{act.name}.p_2"]
    p_cush = val[f"{act.name}.p_2" if spec.end == 2 else f"{act.name}.p_1"]
    p_s, p_t = _supply_tank(system, dae)
    rho = 870.0
    for c in system.components.values():
        if "rho" in c.values:
            rho = c.values["rho"]
            break
    area = act.values["area_1"], act.values["area_2"]
    a_drive, a_cush = (area[0], area[1]) if spec.end == 2 else (area[1], area[0])
    q_in, q_out = a_drive * v, a_cush * v
    cd = 0.61
    return ValveEquivalent(q_in / (cd * math.sqrt(2 * (p_s - p_drive) / rho)),
                           q_out / (cd * math.sqrt(2 * (p_cush - p_t) / rho)), p_s, p_t, v)


def _supply_tank(system: System, dae: Dae) -> tuple[float, float]:
    p_s = p_t = None
    for c in system.components.values():
        if isinstance(c, PressureSource):
            p_s = c.values["p_s"]
        elif isinstance(c, Tank):
            p_t = c.values["p_t"]
    if p_s is None or p_t is None:
        raise InputError("cushion design needs a pressure-source supply and a tank")
    return p_s, p_t


def design_system(system: System, geometry: PegGeometry | HoleGeometry, spec: CushionSpec,
                  valve: ValveEquivalent) -> System:
    """Actuator + cushion with the saturated valve as fixed orifices (module docstring)."""
    act = find_actuator(system)
    port, vpar, drive = _chamber(spec.end)
    comps = [PressureSource("supply", p_s=valve.p_s), Tank("tank", p_t=valve.p_t),
             Orifice("valve_in", area=valve.area_in), Orifice("valve_out", area=valve.area_out),
             _actuator_copy(act, **{vpar: spec.dead_volume}),
             cushion_component(CUSHION, geometry, spec.end, stroke=act.values["stroke"],
                               V_d=act.values[vpar] - spec.dead_volume)]
    s = System("cushion_design", comps)
    s.connect("supply.P", "valve_in.a")
    s.connect("valve_in.b", f"{act.name}.{drive}")
    s.connect(f"{act.name}.{port}", f"{CUSHION}.a")
    s.connect(f"{CUSHION}.b", "valve_out.a")
    s.connect("valve_out.b", "tank.T")
    s.connect(f"{act.name}.D", "tank.T")
    s.connect(f"{act.name}.x", f"{CUSHION}.x")
    return s


def scenario_params(act_name: str, sc: Scenario) -> dict[str, float]:
    return {f"{act_name}.M": sc.mass, f"{act_name}.gravity_force": sc.gravity_force}


def with_geometry(geometry: PegGeometry | HoleGeometry, values: np.ndarray
                  ) -> PegGeometry | HoleGeometry:
    """``geometry`` with its design variables replaced (PIH: diameters; CDH: positions,
    diameters)."""
    values = [float(v) for v in values]
    if isinstance(geometry, PegGeometry):
        return replace(geometry, diameters=tuple(values))
    n = len(geometry.diameters)
    return replace(geometry, positions=tuple(values[:n]), diameters=tuple(values[n:2 * n]))


def design_parameter_names(geometry: PegGeometry | HoleGeometry) -> list[str]:
    n = len(geometry.diameters)
    if isinstance(geometry, PegGeometry):
        return [f"{CUSHION}.d_{k}" for k in range(n)]
    return [f"{CUSHION}.y_{k}" for k in range(n)] + [f"{CUSHION}.dh_{k}" for k in range(n)]


def design_vector(geometry: PegGeometry | HoleGeometry) -> np.ndarray:
    if isinstance(geometry, PegGeometry):
        return np.array(geometry.diameters)
    return np.array(list(geometry.positions) + list(geometry.diameters))

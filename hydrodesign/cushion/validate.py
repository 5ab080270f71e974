"""Validation of a cushion design by forward simulation of the full non-linear model.

The full model (:func:`~hydrodesign.cushion.model.cushioned_system`: the model file's valve,
actuator and supply with the cushion inserted) is simulated by CVODES/IDAS
(:func:`hydrodesign.core.simulate.simulate`, variable-step BDF: independent of the NLP's Radau
collocation) from the steady saturated run ``spec.entry`` before the cushion, the valve held
saturated towards the end. Figures per scenario: peak deceleration and peak cushion pressure
until the piston reaches the end cap (x within 1 mm of the stroke end), and the speed there;
the entry speed v₀ and the ideal stop's deceleration a* = (v₀² − v_f²)/(2 s_c)
(:func:`~hydrodesign.cushion.design.ideal_deceleration`), the bound of a stop within the
cushion length, against which the peak is reported.

Energy balance (:func:`energy_balance`, PHYSICS.md §3, §7): from the start to the end cap,
½Mv₀² − ½Mv_e² + W_supply + W_gravity = D_friction + D_cushion + D_leak + W_out + ΔU, with
W_supply = ∫A_d p_d·w dt the work of the driving chamber on the piston, W_gravity the weight's
work, D_friction = ∫b w² dt, D_cushion = ∫Q_c Δp_c dt (restriction), D_leak = ∫C_lb p_c(p_c −
p_D)/... the trapped chamber's bearing leakage work, W_out = ∫p_port Q_out dt the work passed to
the valve and ΔU = Σ∫(V/E) p dp the compression energy stored in the trapped and port volumes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hydrodesign.components.cushion import HoleGeometry, PegGeometry
from hydrodesign.core.simulate import SimResult, simulate, value_of
from hydrodesign.core.system import Dae, System

from .model import (
    CUSHION,
    CushionSpec,
    Scenario,
    cushioned_system,
    find_actuator,
    scenario_params,
    steady_motion,
    valve_input,
)


@dataclass
class Validation:
    """Figures of one scenario (SI) and the time response."""

    scenario: Scenario
    peak_deceleration: float
    peak_pressure: float
    final_speed: float
    reached_end: bool
    t_end: float
    result: SimResult
    entry_speed: float = float("nan")
    ideal_deceleration: float = float("nan")  # a* = (v₀² − v_f²)/(2 s_c) of this entry speed

    def as_dict(self) -> dict:
        return {"scenario": self.scenario.name, "mass": self.scenario.mass,
                "speed_factor": self.scenario.speed_factor,
                "gravity_force": self.scenario.gravity_force,
                "peak_deceleration": self.peak_deceleration,
                "peak_pressure": self.peak_pressure, "final_speed": self.final_speed,
                "reached_end": self.reached_end, "entry_speed": self.entry_speed,
                "ideal_deceleration": self.ideal_deceleration,
                "ratio_to_ideal": self.peak_deceleration / self.ideal_deceleration}


def validate(system: System, geometry: PegGeometry | HoleGeometry, spec: CushionSpec,
             scenario: Scenario, points: int = 3000, horizon: float | None = None
             ) -> Validation:
    """Simulate the full cushioned model for ``scenario`` (module docstring)."""
    return validate_all(system, geometry, spec, [scenario], points, horizon)[0]


def validate_all(system: System, geometry: PegGeometry | HoleGeometry, spec: CushionSpec,
                 scenarios: list[Scenario], points: int = 3000, horizon: float | None = None,
                 progress: Callable[[str], None] | None = None) -> list[Validation]:
    """:func:`validate` for each of ``scenarios``, the cushioned model flattened once (the
    scenarios differ in parameters and start only)."""
    dae = cushioned_system(system, geometry, spec).flatten()
    out = []
    for sc in scenarios:
        if progress:
            progress(f"validate {sc.name}")
        out.append(_validate_flat(dae, system, spec, sc, points, horizon))
    return out


def _validate_flat(dae: Dae, system: System, spec: CushionSpec, scenario: Scenario,
                   points: int, horizon: float | None) -> Validation:
    """One scenario on the flattened cushioned model ``dae``."""
    act = find_actuator(system)
    a = act.name
    s = act.values["stroke"]
    sign = 1.0 if spec.end == 2 else -1.0
    x_start = s - spec.length - spec.entry if spec.end == 2 else spec.length + spec.entry
    u_name = valve_input(dae)
    params = scenario_params(a, scenario)
    sol = steady_motion(dae, f"{a}.x", x_start, {u_name: sign}, params, sign * 3.0)
    nx = dae.x.numel()
    x0 = sol[:nx].copy()
    x0[dae.kind_of(f"{a}.v")[1]] *= scenario.speed_factor
    dae_p = dae.with_parameters(**params)
    v0 = abs(x0[dae.kind_of(f"{a}.v")[1]])
    horizon = horizon or 4.0 * spec.length / max(v0, 1e-3) + 0.4
    t = np.linspace(0.0, horizon, points)
    res = simulate(dae_p, t, inputs={u_name: sign}, x0=x0, rtol=1e-7, atol=1e-9)
    x, v = res[f"{a}.x"], res[f"{a}.v"]
    x_end = s - 1e-3 if spec.end == 2 else 1e-3
    past = np.nonzero(sign * (x - x_end) >= 0)[0]
    reached = bool(past.size)
    k_end = int(past[0]) if reached else t.size - 1
    keep = slice(0, k_end + 1)
    decel = -sign * res[f"{a}.a"][keep]
    p_c = res[f"{a}.p_2" if spec.end == 2 else f"{a}.p_1"][keep]
    if reached and k_end > 0:
        f = (x_end - x[k_end - 1]) / (x[k_end] - x[k_end - 1])
        v_end = abs(v[k_end - 1] + f * (v[k_end] - v[k_end - 1]))
    else:
        v_end = abs(v[k_end])
    from .design import ideal_deceleration

    return Validation(scenario, float(decel.max()), float(p_c.max()), float(v_end), reached,
                      float(t[k_end]), res, float(v0), ideal_deceleration(float(v0), spec))


def energy_balance(system: System, geometry: PegGeometry | HoleGeometry, spec: CushionSpec,
                   val: Validation) -> dict[str, float]:
    """The terms of the energy balance of the module docstring, from start to end cap [J]."""
    act = find_actuator(system)
    a = act.name
    dae = cushioned_system(system, geometry, spec).flatten().with_parameters(
        **scenario_params(a, val.scenario))
    res = val.result
    k = int(np.searchsorted(res.t, val.t_end)) + 1
    t = res.t[:k]

    def sig(name: str) -> np.ndarray:
        return np.asarray(value_of(res, dae, name), dtype=float)[:k]

    def integral(y: np.ndarray) -> float:
        return float(np.trapezoid(y, t))

    v = sig(f"{a}.v")
    w = v if spec.end == 2 else -v
    M = val.scenario.mass
    A1, A2 = act.values["area_1"], act.values["area_2"]
    pd_name, pc_name = (f"{a}.p_1", f"{a}.p_2") if spec.end == 2 else (f"{a}.p_2", f"{a}.p_1")
    A_d, A_c = (A1, A2) if spec.end == 2 else (A2, A1)
    p_drive, p_c = sig(pd_name), sig(pc_name)
    p_port = sig(f"{CUSHION}.p_d")
    q_c = sig(f"{CUSHION}.q")
    q_out = -sig(f"{CUSHION}.b.q")
    p_D = sig(f"{a}.D.p")
    E = act.values["E"]
    x = sig(f"{a}.x")
    s = act.values["stroke"]
    V_c = spec.dead_volume + A_c * ((s - x) if spec.end == 2 else x)
    V_d = dae.parameter_value(f"{CUSHION}.V_d")
    E_d = dae.parameter_value(f"{CUSHION}.E")
    C_lb = act.values["C_lb"] if act.effects["bearing_leakage"] else 0.0

    def stored(V: np.ndarray, p: np.ndarray, E_: float) -> float:
        return float(np.sum(0.5 * (V[1:] + V[:-1]) / E_ * 0.5 * (p[1:] + p[:-1]) * np.diff(p)))

    g_sign = -1.0 if spec.end == 2 else 1.0   # weight acts towards x = 0
    terms = {
        "kinetic": 0.5 * M * (w[0] ** 2 - w[-1] ** 2),
        "supply_work": integral(A_d * p_drive * w),
        "gravity_work": integral(g_sign * val.scenario.gravity_force * w),
        "friction": integral(act.values["b"] * v * v),
        "cushion_restriction": integral(q_c * (p_c - p_port)),
        "bearing_leakage": integral(C_lb * (p_c - p_D) * p_c),
        "to_valve": integral(p_port * q_out),
        "stored": stored(V_c, p_c, E) + stored(np.full_like(p_port, V_d), p_port, E_d),
    }
    terms["in"] = terms["kinetic"] + terms["supply_work"] + terms["gravity_work"]
    terms["out"] = (terms["friction"] + terms["cushion_restriction"] + terms["bearing_leakage"]
                    + terms["to_valve"] + terms["stored"])
    return terms

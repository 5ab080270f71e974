"""Fluid properties, entrained air, supply components: facts from outside the code.

- c = √(E/ρ), μ = ρν (PHYSICS.md §1);
- oil with free isothermal air: E_eff → E_oil at high pressure, the textbook value
  1/((1−α₀)/E + α₀/p₀) at p₀, much lower near atmospheric pressure, close to PHYSICS.md's
  approximate formula, and equal to −V/(dV/dp) of the mixture volume law;
- accumulator without pump: the pressure follows the polytropic gas law p·V_g^n = const while a
  constant flow is drawn; with the pump: steady pressure at p_set (within the compensator band)
  below Q_max, pressure sag above;
- orifice: Q = C_d A √(2Δp/ρ); plug: no flow.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hydrodesign.components import (
    COMPONENTS,
    Accumulator,
    FlowSource,
    Fluid,
    Orifice,
    Plug,
    PressureSource,
    Tank,
    effective_bulk_modulus,
)
from hydrodesign.core import System
from hydrodesign.core.simulate import simulate
from hydrodesign.core.trim import consistent_algebraics, trim

E_OIL, ALPHA, P0 = 1.4e9, 0.01, 1e5


def e_eff(p: float, alpha: float = ALPHA, n: float = 1.0) -> float:
    return float(effective_bulk_modulus(p, E_OIL, alpha, P0, n))


def test_fluid_defaults():
    f = Fluid()
    assert f.density == 870.0 and f.bulk_modulus == 1.4e9 and f.kinematic_viscosity == 3e-5
    assert f.speed_of_sound == pytest.approx(1268.5, rel=1e-4)
    assert f.dynamic_viscosity == pytest.approx(0.0261, rel=1e-9)
    with pytest.raises(ValueError):
        Fluid(density=-1.0)


def test_entrained_air_limits():
    # at p0: the classic mixture value (oil and air compliances add, volume-weighted)
    assert e_eff(P0) == pytest.approx(1.0 / ((1 - ALPHA) / E_OIL + ALPHA / P0), rel=1e-4)
    assert e_eff(P0, n=1.4) == pytest.approx(1.0 / ((1 - ALPHA) / E_OIL + ALPHA / (1.4 * P0)),
                                             rel=1e-4)
    # at high pressure the air is squeezed to nothing
    assert e_eff(3e7) == pytest.approx(E_OIL, rel=5e-3)
    assert e_eff(1e9) == pytest.approx(E_OIL, rel=1e-5)
    # near atmospheric pressure the mixture is very soft
    assert e_eff(P0) < 0.01 * E_OIL
    assert e_eff(1e6) < 0.5 * E_OIL
    # no air: plain oil
    assert e_eff(1e6, alpha=0.0) == pytest.approx(E_OIL, rel=1e-12)
    # monotone in p, finite and positive for any pressure (incl. p ≤ 0)
    p = np.concatenate([np.linspace(-1e6, 0, 11), np.logspace(0, 9, 200)])
    vals = np.array([e_eff(pk) for pk in p])
    assert np.all(np.isfinite(vals)) and np.all(vals > 0)
    assert np.all(np.diff(vals) >= 0)


def test_entrained_air_against_mixture_volume_law_and_physics_formula():
    # independent derivation: V(p) = V_oil + V_air for a unit sample, E_eff = −V/(dV/dp)
    p = ca.SX.sym("p")
    V = (1 - ALPHA) * ca.exp(-(p - P0) / E_OIL) + ALPHA * P0 / p
    ref = ca.Function("ref", [p], [-V / ca.jacobian(V, p)])
    # PHYSICS.md §1 approximation (oil volume change neglected in the mixture volume)
    approx = 1.0 / (1 / E_OIL + (ALPHA * P0 / p**2) / (1 - ALPHA + ALPHA * P0 / p))
    approx = ca.Function("approx", [p], [approx])
    for pk in (2e5, 1e6, 5e6, 2e7):
        assert e_eff(pk) == pytest.approx(float(ref(pk)), rel=1e-4)
        assert e_eff(pk) == pytest.approx(float(approx(pk)), rel=0.03)


def drawn_accumulator(**params: float):
    s = System("acc", [Accumulator("acc", **params), FlowSource("draw")])
    s.connect("acc.P", "draw.P")
    return s.flatten()


@pytest.mark.parametrize("n", [1.0, 1.4])
def test_accumulator_follows_gas_law_without_pump(n):
    V_0, p_0, Q_d, p_i = 1e-2, 1.2e7, 1e-3, 1.8e7
    dae = drawn_accumulator(V_0=V_0, p_0=p_0, n=n, Q_max=0.0, V_oil=0.0)
    t = np.linspace(0.0, 1.5, 151)
    res = simulate(dae, t, inputs={"draw.Q": -Q_d}, x0={"acc.p": p_i})
    V_g = V_0 * (p_0 / p_i) ** (1 / n) + Q_d * t      # the drawn oil is replaced by gas volume
    expected = p_0 * (V_0 / V_g) ** n
    assert res["acc.p"] == pytest.approx(expected, rel=2e-3)
    assert res["acc.p"][-1] < 0.85 * p_i


def test_pump_holds_p_set_below_q_max():
    Q_max, p_set, dp_c = 2e-3, 2e7, 5e5
    dae = drawn_accumulator(Q_max=Q_max, p_set=p_set, dp_comp=dp_c)
    for Q_d in (0.2e-3, 1e-3, 1.8e-3):
        op = trim(dae, at={"draw.Q": -Q_d})
        p = op.value("acc.p")
        assert p_set - dp_c <= p <= p_set
        assert p == pytest.approx(p_set, rel=0.025)
        # linear compensator characteristic: the drop is proportional to the drawn flow
        assert p == pytest.approx(p_set - dp_c * Q_d / Q_max, abs=2e-3 * dp_c)
    # and a simulation from a discharged accumulator gets there
    t = np.linspace(0.0, 20.0, 401)
    res = simulate(dae, t, inputs={"draw.Q": -1e-3}, x0={"acc.p": 1.5e7})
    assert res["acc.p"][-1] == pytest.approx(p_set - dp_c * 0.5, abs=1e3)


def test_supply_sags_when_draw_exceeds_q_max():
    Q_max, Q_d, V_0, p_0, n, p_i = 2e-3, 3e-3, 1e-2, 1.2e7, 1.4, 1.9e7
    dae = drawn_accumulator(Q_max=Q_max, V_0=V_0, p_0=p_0, n=n, V_oil=0.0)
    t = np.linspace(0.0, 2.0, 101)
    res = simulate(dae, t, inputs={"draw.Q": -Q_d}, x0={"acc.p": p_i})
    p = res["acc.p"]
    assert np.all(np.diff(p) < 0)
    # the pump runs at Q_max all along, the net draw empties the gas law
    V_g = V_0 * (p_0 / p_i) ** (1 / n) + (Q_d - Q_max) * t
    assert p == pytest.approx(p_0 * (V_0 / V_g) ** n, rel=2e-3)
    assert res["acc.Q_pump"] == pytest.approx(Q_max, rel=1e-4)


def test_orifice_between_source_and_tank():
    cd, area, rho, p_s, p_t = 0.61, 2e-6, 870.0, 2e7, 1e5
    s = System("orifice", [PressureSource("src", p_s=p_s), Orifice("o", Cd=cd, area=area),
                           Tank("tank", p_t=p_t)])
    s.connect("src.P", "o.a")
    s.connect("o.b", "tank.T")
    dae = s.flatten()
    q = float(dae.function([dae.expr("o.a.q")])([], [], [], dae.p_values, 0.0))
    assert q == pytest.approx(cd * area * np.sqrt(2 * (p_s - p_t) / rho), rel=1e-6)
    assert float(dae.function([dae.expr("tank.q")])([], [], [], dae.p_values, 0.0)) == \
        pytest.approx(q, rel=1e-12)


def test_plug_blocks_and_variable_supply_pressure():
    s = System("blocked", [PressureSource("src", effects={"variable_pressure": True}),
                           Orifice("o"), Plug("plug")])
    s.connect("src.P", "o.a")
    s.connect("o.b", "plug.a")
    dae = s.flatten()
    assert dae.input_names == ["src.dp_s"]
    fun = dae.function([dae.expr("o.a.q"), dae.expr("plug.a.p")])
    # the orifice flow is implicit here (no flow ⇒ equal pressures): solve g = 0
    z0 = dae.z_start()
    z0 = consistent_algebraics(dae, np.zeros(0), np.array([1e6]), dae.p_values, z0)
    q, p_plug = (float(v) for v in fun([], z0, [1e6], dae.p_values, 0.0))
    assert q == pytest.approx(0.0, abs=1e-12)
    assert p_plug == pytest.approx(2e7 + 1e6, rel=1e-9)


def test_registry_has_every_kind():
    for kind, cls in COMPONENTS.items():
        assert cls.KIND == kind
    for cls in (Accumulator, FlowSource, Orifice, Plug, PressureSource, Tank):
        assert COMPONENTS[cls.KIND] is cls
    assert COMPONENTS["actuator"].__name__ == "Actuator"

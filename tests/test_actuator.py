"""The actuator against facts from outside the code (PHYSICS.md §3, Merritt, conservation laws).

- ω_h² = (E/M)(A₁²/V₁ + A₂²/V₂) at any piston position, minimum at mid-stroke, where it is
  Merritt's √(4EA²/(V_t M));
- piston position over load flow: an integrator (gain 1/A) times a badly damped 2nd order;
- blocked ports: the oil lost from the chambers is the oil counted at the drain port; the
  pressure decays as the RC law p_t + (p₀ − p_t)·exp(−t·E·C_lb/V); the stored energy does not grow;
- an end stop holds the piston within a few mm of the stroke end under full supply pressure.
"""

from __future__ import annotations

import numpy as np
import pytest

from hydrodesign.components import Actuator, FlowSource, Orifice, Plug, PressureSource, Tank
from hydrodesign.core import System
from hydrodesign.core.linearise import linearise
from hydrodesign.core.simulate import simulate, value_of
from hydrodesign.core.trim import trim

S, M, A, V0, E = 1.15, 1000.0, 1.5e-3, 2.5e-4, 1.4e9   # the defaults (PHYSICS.md §3)
P_T = 1e5
POSITIONS = [0.1, 0.35, 0.575, 0.8, 1.05]


def rig(act: Actuator, feed_a, feed_b, p_t: float = P_T):
    """Actuator with ports A and B on the one-port components ``feed_a``, ``feed_b`` and the
    drain D to a tank at ``p_t``; returns the flat DAE."""
    s = System("rig", [act, feed_a, feed_b, Tank("tank", p_t=p_t)])
    for port, feed in (("A", feed_a), ("B", feed_b)):
        s.connect(f"act.{port}", f"{feed.name}.{next(iter(feed.ports))}")
    s.connect("act.D", "tank.T")
    return s.flatten()


def plugged(act: Actuator, p_t: float = P_T):
    """Both valve ports blocked."""
    return rig(act, Plug("pa"), Plug("pb"), p_t)


def flow_driven(act: Actuator):
    """Fed by two ideal flow sources (an ideal, infinitely stiff valve)."""
    return rig(act, FlowSource("qa"), FlowSource("qb"))


def omega_h_analytic(x: float, A1: float = A, A2: float = A) -> float:
    V1, V2 = V0 + A1 * x, V0 + A2 * (S - x)
    return float(np.sqrt(E / M * (A1**2 / V1 + A2**2 / V2)))


def resonance(ss) -> complex:
    """The eigenvalue of the hydraulic resonance (largest imaginary part)."""
    ev = np.linalg.eigvals(ss.A)
    return complex(ev[np.argmax(ev.imag)])


def test_omega_h_over_stroke_and_merritt():
    # leakage tiny (it only makes the pressures determined at trim), no friction
    dae = plugged(Actuator("act", C_lb=1e-16, b=0.0))
    w = []
    for x in POSITIONS:
        op = trim(dae, at={"act.x": x}, free=["act.F_ext"])
        lam = resonance(linearise(dae, op))
        assert abs(lam) == pytest.approx(omega_h_analytic(x), rel=5e-3)
        assert op.value("act.omega_h") == pytest.approx(omega_h_analytic(x), rel=5e-3)
        w.append(abs(lam))
    assert int(np.argmin(w)) == POSITIONS.index(0.575)
    V_t = 2 * V0 + A * S
    merritt = np.sqrt(4 * E * A**2 / (V_t * M))
    assert w[2] == pytest.approx(merritt, rel=5e-3)
    assert 8.0 < merritt / (2 * np.pi) < 15.0  # PHYSICS.md §3: 8–15 Hz for a SIMONA-like leg


def test_omega_h_single_rod():
    A2 = 0.6 * A
    dae = plugged(Actuator.single_rod("act", area_2=A2, C_lb=1e-16, b=0.0,
                                      effects={"coulomb_friction": False,
                                               "bearing_leakage": True}))
    for x in (0.2, 0.9):
        op = trim(dae, at={"act.x": x}, free=["act.F_ext"])
        assert abs(resonance(linearise(dae, op))) == pytest.approx(
            omega_h_analytic(x, A, A2), rel=5e-3)


def test_position_over_flow_is_integrator_times_badly_damped_second_order():
    dae = flow_driven(Actuator("act"))  # defaults: bearing leakage, b = 2000 N·s/m
    op = trim(dae, at={"act.x": 0.575, "qa.Q": 0.0, "qb.Q": 0.0}, free=["act.F_ext"])
    ss = linearise(dae, op, inputs=["qa.Q", "qb.Q"], outputs=["act.x"])
    ev = np.linalg.eigvals(ss.A)
    wh = omega_h_analytic(0.575)
    lam = resonance(ss)
    zeta = -lam.real / abs(lam)
    assert abs(lam) == pytest.approx(wh, rel=0.02)
    assert 0.0 < zeta < 0.1
    assert np.sum(np.abs(ev) < 1e-6 * wh) == 1          # the integrator (position)
    assert np.all(ev.real <= 1e-9)
    # load flow Q_L into A and out of B: x/Q_L → 1/(A s) well below ω_h
    b_load = ss.B[:, 0] - ss.B[:, 1]
    for w in (0.02 * wh, 0.05 * wh):
        g = complex((ss.C @ np.linalg.solve(1j * w * np.eye(4) - ss.A, b_load))[0])
        assert abs(g) * w * A == pytest.approx(1.0 / (1.0 - (w / wh) ** 2), rel=0.01)
        assert np.degrees(np.angle(g)) == pytest.approx(-90.0, abs=3.0)


@pytest.mark.parametrize("area_2", [A, 0.6 * A])
def test_mass_balance_drain_counts_the_leakage(area_2):
    act = Actuator("act", area_2=area_2, effects={"internal_leakage": True})
    dae = plugged(act)
    C_lb = act.values["C_lb"]
    names = ["act.x", "act.v", "act.p_1", "act.p_2"]
    idx = [dae.state_names.index(n) for n in names]
    fun = dae.function([dae.f, dae.expr("act.D.q")])
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, v, p1, p2 = rng.uniform([0.05, -1, 1e6, 1e6], [1.1, 1, 2e7, 2e7])
        xs = np.zeros(4)
        xs[idx] = [x, v, p1, p2]
        f, q_d = fun(xs, [], [0.0], dae.p_values, 0.0)
        f = np.ravel(np.array(f))[idx]
        q_d = float(q_d)
        V1, V2 = V0 + A * x, V0 + area_2 * (S - x)
        # oil volume balance of the closed chambers (internal leakage cancels)
        dV_oil = V1 * f[2] / E + A * v + V2 * f[3] / E - area_2 * v
        assert dV_oil == pytest.approx(q_d, rel=1e-9, abs=1e-15)
        assert -q_d == pytest.approx(C_lb * (p1 - P_T) + C_lb * (p2 - P_T), rel=1e-12)


def test_blocked_pressure_decay_is_the_counted_leakage():
    dae = plugged(Actuator("act"))
    x_mid, p0 = 0.575, 1e7
    t = np.linspace(0.0, 1.0, 201)
    res = simulate(dae, t, inputs={"act.F_ext": 0.0},
                   x0={"act.x": x_mid, "act.v": 0.0, "act.p_1": p0, "act.p_2": p0})
    V = V0 + A * x_mid
    C_lb = 2e-12
    tau = V / (E * C_lb)                                # ≈ 0.40 s
    expected = P_T + (p0 - P_T) * np.exp(-t / tau)
    assert np.max(np.abs(res["act.p_1"] - expected)) < 1e-4 * p0
    assert np.max(np.abs(res["act.x"] - x_mid)) < 1e-9
    # oil out of the drain = compressed oil lost from the two chambers
    q_d = value_of(res, dae, "act.D.q")
    drained = -np.trapezoid(q_d, t)
    lost = sum(V * (p0 - res[n][-1]) / E for n in ("act.p_1", "act.p_2"))
    assert drained == pytest.approx(lost, rel=1e-3)


def stored_energy(res, area_2: float = A) -> np.ndarray:
    """½Mv² + Σ V_i p_i²/(2E) (the usual linear-compressibility approximation)."""
    x, v = res["act.x"], res["act.v"]
    V1, V2 = V0 + A * x, V0 + area_2 * (S - x)
    return 0.5 * M * v**2 + (V1 * res["act.p_1"] ** 2 + V2 * res["act.p_2"] ** 2) / (2 * E)


@pytest.mark.parametrize("lossless", [True, False])
def test_stored_energy_does_not_grow(lossless):
    act = (Actuator("act", b=0.0, effects={"bearing_leakage": False}) if lossless
           else Actuator("act", effects={"internal_leakage": True}))
    dae = plugged(act)
    t = np.linspace(0.0, 0.5, 1001)
    res = simulate(dae, t, inputs={"act.F_ext": 0.0}, rtol=1e-8, atol=1e-10,
                   x0={"act.x": 0.575, "act.v": 0.1, "act.p_1": 1e7, "act.p_2": 1e7})
    W = stored_energy(res)
    assert np.max(W) <= W[0] * (1 + 2e-3)
    if lossless:
        assert np.min(W) >= W[0] * (1 - 2e-3)            # conserved up to the approximation
    else:
        assert W[-1] < 0.5 * W[0]


@pytest.mark.parametrize("end", ["top", "bottom"])
def test_end_stop_holds_the_piston(end):
    """Full supply pressure (200 bar) drives the piston at ≈ 1 m/s into the end stop."""
    act = Actuator("act")
    s = System("push", [act, PressureSource("supply", p_s=2e7), Tank("tank", p_t=P_T),
                        Orifice("in_", area=2e-5), Orifice("out", area=2e-5)])
    hi, lo = ("act.A", "act.B") if end == "top" else ("act.B", "act.A")
    s.connect("supply.P", "in_.a")
    s.connect("in_.b", hi)
    s.connect(lo, "out.a")
    s.connect("out.b", "tank.T")
    s.connect("act.D", "tank.T")
    dae = s.flatten()
    x_start = 0.9 if end == "top" else 0.25
    t = np.linspace(0.0, 1.0, 2001)
    res = simulate(dae, t, inputs={"act.F_ext": 0.0},
                   x0={"act.x": x_start, "act.v": 0.0, "act.p_1": 1e7, "act.p_2": 1e7})
    x, v = res["act.x"], res["act.v"]
    overshoot = np.max(x - S) if end == "top" else np.max(-x)
    assert np.max(np.abs(v)) > 0.5                     # it did hit the stop at speed
    assert 0.0 < overshoot < 3e-3                      # "a few mm" at most
    assert abs(v[-1]) < 1e-3                           # and rests there
    final = x[-1] - S if end == "top" else -x[-1]
    assert final == pytest.approx(A * (2e7 - P_T) / 1e9, rel=0.05)  # F/k_stop



def test_entrained_air_lowers_omega_h_as_the_mixture_modulus_says():
    """With free air, ω_h follows E_eff(p) of the mixture (the pressure level is set through
    the drain: with bearing leakage the blocked chambers settle at the drain pressure)."""
    alpha = 0.01
    w = {}
    for p_level in (2e5, 1e7):
        act = Actuator("act", b=0.0, alpha_air=alpha, effects={"entrained_air": True})
        dae = plugged(act, p_t=p_level)
        op = trim(dae, at={"act.x": 0.575}, free=["act.F_ext"],
                  guess={"act.p_1": p_level, "act.p_2": p_level})
        assert op.value("act.p_1") == pytest.approx(p_level, rel=1e-6)
        # PHYSICS.md §1 mixture modulus (isothermal air; it neglects the oil's own volume
        # change in the mixture volume, which differs from the exact form by < 1e-4 here)
        e_mix = 1.0 / (1 / E + (alpha * 1e5 / p_level**2) / (1 - alpha + alpha * 1e5 / p_level))
        w[p_level] = abs(resonance(linearise(dae, op)))
        assert w[p_level] == pytest.approx(omega_h_analytic(0.575) * np.sqrt(e_mix / E),
                                           rel=5e-3)
    assert w[1e7] > 5 * w[2e5]

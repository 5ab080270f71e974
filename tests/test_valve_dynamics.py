"""Servo-valve dynamics against the seed's findings (Section 2.2.5, Fig. 2.18; Summary), sizing
facts and conservation of mass."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import least_squares

from hydrodesign.components.plug import Plug
from hydrodesign.components.supply import PressureSource, Tank
from hydrodesign.components.valve import (
    FlowSourceValve,
    ReducedThreeStageValve,
    ThreeStageValve,
    TwoStageValve,
)
from hydrodesign.components.valve.two_stage import torque_motor_gains
from hydrodesign.core import Component, System
from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import jacobian_blocks, linearise
from hydrodesign.core.reduce import modal_truncation
from hydrodesign.core.simulate import simulate, step
from hydrodesign.core.trim import trim

L_MIN = 1.0 / 60000.0


def rig(valve: Component, ps: float = 2e7, pt: float = 1e5, blocked: bool = False):
    """Valve between a supply and a tank; A short-circuited to B, or both blocked."""
    parts = [valve, PressureSource("sup", p_s=ps), Tank("tank", p_t=pt)]
    if blocked:
        parts += [Plug("pa"), Plug("pb")]
    s = System("rig", parts)
    s.connect("sup.P", "v.P")
    s.connect("tank.T", "v.T")
    if blocked:
        s.connect("pa.a", "v.A")
        s.connect("pb.a", "v.B")
    else:
        s.connect("v.A", "v.B")
    return s.flatten()


def test_pilot_parameters_in_the_spirit_of_the_seed():
    """Seed p. 39–40: K_b of the order of K_a; armature tip travel at x_f0 ≈ 15 % of g."""
    v = TwoStageValve("v")
    _, K_b = torque_motor_gains(v)
    kb = float(ca.substitute(K_b, ca.vertcat(*v.param_symbols.values()),
                             ca.DM(list(v.values.values()))))
    assert 0.3 < kb / v.values["K_a"] < 1.0
    assert v.values["l_a"] / v.values["l_f"] * v.values["x_f0"] / v.values["g"] == \
        pytest.approx(0.15, rel=0.05)


def test_pilot_rated_flow_at_70_bar():
    """Seed p. 38: the small pilot valve gives ≈ 5 L/min at 70 bar valve drop (full command,
    ports short-circuited)."""
    v = TwoStageValve("v")
    dae = rig(v, ps=70e5 + 1e5)
    op = trim(dae, at={"v.u": 1.0})
    assert op.value("v.Q_A") / L_MIN == pytest.approx(5.0, rel=0.2)
    assert v.rated_flow(70e5) / L_MIN == pytest.approx(5.0, rel=0.02)


def test_pilot_small_signal_dynamics():
    """Linearised pilot: low pass with −90° at 100–200 Hz (±10 %), four modes below 2.5 kHz
    (≈ 4th order, seed Summary), flapper mode between 300 Hz and 1.5 kHz."""
    dae = rig(TwoStageValve("v"))
    ss = linearise(dae, trim(dae, at={"v.u": 0.0}), inputs=["v.u"], outputs=["v.Q_A"])
    fr = bode(ss, "v.u", "v.Q_A", f_hz=np.logspace(0, 4, 2000))
    assert 90.0 < fr.crossing(-90.0, relative_to_dc=True) < 220.0
    lam = np.linalg.eigvals(ss.A)
    assert np.all(lam.real < 0)
    assert modal_truncation(ss, f_max_hz=2500.0).nstates == 4
    f_osc = np.abs(lam[np.abs(lam.imag) > 1.0]) / (2 * np.pi)
    flapper = f_osc[f_osc < 2500.0]
    assert flapper.size == 2 and np.all((flapper > 300.0) & (flapper < 1.5e3))


@pytest.mark.parametrize("effect", [e.name for e in TwoStageValve.EFFECTS])
def test_every_effect_switch_gives_a_working_valve(effect):
    """Each effect toggled: the valve still reaches the steady state x_s ≈ u·x_s_max that its
    spool feedback (2.13 or 2.15) imposes."""
    default = {e.name: e.default for e in TwoStageValve.EFFECTS}[effect]
    v = TwoStageValve("v", effects={effect: not default})
    op = trim(rig(v), at={"v.u": 0.2})
    assert op.value("v.x_s") == pytest.approx(0.2 * v.values["x_s_max"], rel=0.1)


def _normalised_steps(effects: dict[str, bool]) -> np.ndarray:
    """Spool flow responses to steps of 0.1, 1, 10, 25 % divided by step size (seed Fig. 2.18),
    ideal port geometry so that only the dynamic non-linearities show."""
    v = TwoStageValve("v", effects=effects, c_rs=0.0, x_ts=5e-9)
    dae = rig(v)
    op = trim(dae, at={"v.u": 0.0})
    t = np.linspace(0.0, 0.01, 401)
    return t, np.array([simulate(dae, t, inputs={"v.u": step(5e-4, a)}, x0=op)["v.Q_A"] / a
                        for a in (0.001, 0.01, 0.1, 0.25)])


def _spread(y: np.ndarray) -> float:
    return float(np.max(np.abs(y - y[0])) / np.max(np.abs(y[0])))


def test_step_responses_seed_fig_2_18():
    """Seed Fig. 2.18: with the torque motor linear, the nozzle-flow and flapper flow-force
    non-linearities leave the normalised responses coinciding (< 2 %); the torque-motor
    non-linearity makes the 25 % response differ (> 2 %); flapper flow forces speed the response
    up slightly."""
    t, lin = _normalised_steps({"torque_motor_nonlinear": False})
    assert _spread(lin) < 0.02
    _, nonlin = _normalised_steps({})
    assert _spread(nonlin) > 0.02
    _, no_ff = _normalised_steps({"torque_motor_nonlinear": False, "flapper_flow_forces": False})

    def t63(y):
        return t[np.argmax(y > 0.632 * y[-1])]
    assert t63(lin[1]) < t63(no_ff[1]) < 1.2 * t63(lin[1])


def test_blocked_ports_conserve_mass():
    """A and B blocked: in steady state the flow in from P equals the flow out to T."""
    for valve in (TwoStageValve("v"), TwoStageValve("v", d_s1=5e-6, d_s2=-5e-6)):
        dae = rig(valve, blocked=True)
        for u in (0.0, 0.3, -0.6):
            op = trim(dae, at={"v.u": u})
            q_p, q_t = op.value("v.Q_P"), op.value("v.Q_T")
            assert q_p > 0
            assert q_p == pytest.approx(q_t, rel=1e-8)


def test_three_stage_algebraic_loop_regular_at_centre():
    """Seed Appendix B: the main-spool chamber pressures and velocity are algebraic; their
    Jacobian ∂g/∂z is regular at x_s = 0 (clearance and leakage), so the DAE is index 1."""
    dae = rig(ThreeStageValve("v"))
    assert {"v.P_m1", "v.P_m2", "v.v_m"} <= set(dae.algebraic_names) | set(dae.explicit)
    op = trim(dae, at={"v.u": 0.0})
    assert abs(op.value("v.x_s")) < 1e-9
    gz = jacobian_blocks(dae, op, [])["gz"]
    assert np.linalg.matrix_rank(gz) == gz.shape[0]


def test_three_stage_sizing():
    """SIMONA scale: 150–250 L/min at 70 bar; −90° at 100–150 Hz; x_m follows u statically."""
    v = ThreeStageValve("v")
    assert 150.0 < v.rated_flow(70e5) / L_MIN < 250.0
    dae = rig(v, ps=70e5 + 1e5)
    op = trim(dae, at={"v.u": 1.0})
    assert op.value("v.Q_A") / L_MIN == pytest.approx(v.rated_flow(70e5) / L_MIN, rel=0.05)
    assert op.value("v.x_m") == pytest.approx(v.values["x_m_max"], rel=1e-6)


def test_three_stage_is_fifth_order_and_matches_reduced_model():
    """Seed Summary: the three-stage valve is ≈ 5th order (pilot 4th order, main spool an
    integrator in its loop). Modal truncation to < 2.5 kHz keeps 5 states; the reduced model
    (pilot = two 2nd-order sections fitted to the *pilot* FRF alone, K_i = pilot flow gain /
    A_m) reproduces the full linearised three-stage FRF within 0.5 dB / 3° up to 2·f_90."""
    full = ThreeStageValve("v")
    dae = rig(full)
    ss = linearise(dae, trim(dae, at={"v.u": 0.0}), inputs=["v.u"], outputs=["v.x_m"])
    assert modal_truncation(ss, f_max_hz=2500.0).nstates == 5
    f = np.logspace(0, 3, 300)
    h_full = bode(ss, "v.u", "v.x_m", f_hz=f)
    f90 = h_full.crossing(-90.0, relative_to_dc=True)
    assert 100.0 < f90 < 150.0

    pilot = rig(TwoStageValve("v"))
    sp = linearise(pilot, trim(pilot, at={"v.u": 0.0}), inputs=["v.u"], outputs=["v.Q_A"])
    fp = np.logspace(0, 3, 200)
    hp = bode(sp, "v.u", "v.Q_A", f_hz=fp).h
    g0 = hp[0].real

    def sections(th, fr):
        s = 2j * np.pi * fr
        w1, w2 = 2 * np.pi * th[0], 2 * np.pi * th[2]
        return (w1 ** 2 / (s * s + 2 * th[1] * w1 * s + w1 ** 2)
                * w2 ** 2 / (s * s + 2 * th[3] * w2 * s + w2 ** 2))

    def res(th):
        e = sections(th, fp) - hp / g0
        return np.concatenate([e.real, e.imag])

    th = least_squares(res, [500, 0.7, 1000, 2.0],
                       bounds=([10, 0.05, 10, 0.05], [1e4, 5, 1e5, 50])).x
    red = ReducedThreeStageValve("v", f_p1=th[0], zeta_p1=th[1], f_p2=th[2], zeta_p2=th[3],
                                 K_i=g0 / full.values["A_m"], K_pm=full.values["K_pm"],
                                 effects={"pilot_flow_limit": False})
    dr = rig(red)
    sr = linearise(dr, trim(dr, at={"v.u": 0.0}), inputs=["v.u"], outputs=["v.x_m"])
    h_red = bode(sr, "v.u", "v.x_m", f_hz=f)
    sel = f <= 2 * f90
    assert np.max(np.abs(h_red.mag_db - h_full.mag_db)[sel]) < 0.5
    assert np.max(np.abs(h_red.phase_deg - h_full.phase_deg)[sel]) < 3.0


def test_reduced_from_datasheet_hits_phase_frequency():
    """from_datasheet: the linearised reduced valve has its −90° at the stated frequency."""
    r = ReducedThreeStageValve.from_datasheet("v", 200 * L_MIN, 70e5, 120.0, 1e-3)
    dae = rig(r)
    ss = linearise(dae, trim(dae, at={"v.u": 0.0}), inputs=["v.u"], outputs=["v.x_m"])
    fr = bode(ss, "v.u", "v.x_m", f_hz=np.logspace(0, 3, 2000))
    assert fr.crossing(-90.0, relative_to_dc=True) == pytest.approx(120.0, rel=0.01)


def test_pilot_flow_gain_keeps_the_small_signal_loop_and_fades_at_large_openings():
    """Effect ``pilot_flow_gain`` (share r of the pilot's null flow gain fading over y_c):
    the small-signal valve is the same (−90° at the datasheet's frequency, as without it),
    the main-spool velocity per unit pilot flow is K_i at null and (1 − r)·K_i at openings
    far beyond y_c, and it grows monotonically in between (r < 1)."""
    kw = {"effects": {"pilot_flow_gain": True, "pilot_flow_limit": False},
          "r_pg": 0.6, "y_pg": 0.05}
    r = ReducedThreeStageValve.from_datasheet("v", 200 * L_MIN, 70e5, 120.0, 1e-3, **kw)
    dae = rig(r)
    ss = linearise(dae, trim(dae, at={"v.u": 0.0}), inputs=["v.u"], outputs=["v.x_m"])
    fr = bode(ss, "v.u", "v.x_m", f_hz=np.logspace(0, 3, 2000))
    assert fr.crossing(-90.0, relative_to_dc=True) == pytest.approx(120.0, rel=0.01)
    iy, im = dae.state_names.index("v.y_2"), dae.state_names.index("v.x_m")
    slope = ca.Function("s", [dae.x, dae.z, dae.u, dae.p],
                        [ca.jacobian(dae.f[im], dae.x[iy])])
    k_i = r.values["K_i"]

    def at(y: float) -> float:
        x = np.zeros(dae.x.numel())
        x[iy] = y
        return float(slope(x, np.zeros(dae.z.numel()), dae.u_default(), dae.p_values))

    assert at(0.0) == pytest.approx(k_i, rel=1e-9)
    assert at(0.5) == pytest.approx(0.4 * k_i, rel=1e-6)
    assert at(-0.5) == pytest.approx(0.4 * k_i, rel=1e-6)
    ys = np.linspace(0.0, 0.5, 51)
    assert all(0.4 * k_i - 1e-9 <= at(y) <= k_i + 1e-9 for y in ys)
    assert np.all(np.diff([at(y) for y in ys]) <= 1e-12)


@pytest.mark.parametrize("effects", [{}, {"spool_lag": True}, {"spool_lag_second_order": True}])
def test_flow_source_valve_rated_flow(effects):
    """Q = Q_N √(Δp/Δp_N) at full command (A short-circuited to B), with or without lag."""
    v = FlowSourceValve("v", effects=effects, Q_N=100 * L_MIN, dp_N=70e5)
    for dp in (70e5, 140e5):
        dae = rig(v, ps=dp + 1e5)
        op = trim(dae, at={"v.u": 1.0})
        assert op.value("v.Q_A") == pytest.approx(100 * L_MIN * np.sqrt(dp / 70e5), rel=1e-3)

"""Spool port flows, leakage and flow force (seed eqs. 2.16–2.19) against analytic results and
the seed's findings on the spool-flow characteristic (seed pp. 44–45, Figs. 2.13–2.15)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from hydrodesign.components.smooth import orifice_flow
from hydrodesign.components.valve import VALVES, FlowSourceValve, ReducedThreeStageValve
from hydrodesign.components.valve.ports import (
    SpoolPorts,
    axial_flow_force,
    overlap_leakage,
    port_flows,
    rated_flow,
)

PS, PT = 2e7, 0.0
X_MAX, H, CD, RHO, ETA = 1e-3, 0.06, 0.61, 870.0, 0.03
Q_N = CD * H * X_MAX * np.sqrt((PS - PT) / RHO)  # seed p. 44: Φ_m,nom


def _flows(d=(0.0, 0.0, 0.0, 0.0), c_r=0.0, x_t=5e-8, leakage=True):
    """Numeric (x, P_A, P_B) -> (q_a, q_b, q_p, q_t, F_ax) of one spool."""
    x, pa, pb = ca.SX.sym("x"), ca.SX.sym("pa"), ca.SX.sym("pb")
    g = SpoolPorts(h=H, c_r=c_r, d=tuple(d), cd=CD, rho=RHO, eta=ETA, x_t=x_t, dp_t=1e5,
                   leakage=leakage)
    f = port_flows(x, PS, PT, pa, pb, g)
    fax = axial_flow_force(x, PS, PT, pa, pb, g)
    fun = ca.Function("q", [x, pa, pb], [f.q_a, f.q_b, f.q_p, f.q_t, fax])
    return lambda *a: [float(v) for v in fun(*a)]


def _load_flow(fl, x: float, dp_load: float = 0.0) -> tuple[float, float]:
    """Steady flow through a load with P_A − P_B = dp_load (flow out of A = flow into B):
    returns (flow, P_A)."""
    def balance(pa):
        q_a, q_b, *_ = fl(x, pa, pa - dp_load)
        return q_a + q_b
    lo, hi = max(PT, PT + dp_load) + 1.0, min(PS, PS + dp_load) - 1.0
    pa = brentq(balance, lo, hi, xtol=1e-3)
    return fl(x, pa, pa - dp_load)[0], pa


def test_critical_centre_flow_linear_in_spool_position():
    """Seed p. 44: at zero load pressure the flow is linear in x (critical centre)."""
    fl = _flows()
    for xn in (-1.0, -0.5, -0.1, -0.02, 0.02, 0.1, 0.3, 0.7, 1.0):
        q, pa = _load_flow(fl, xn * X_MAX)
        assert q == pytest.approx(Q_N * xn, rel=0.01)
        assert pa == pytest.approx(0.5 * (PS + PT), rel=1e-3)


def test_zero_spool_flow_independent_of_load_pressure():
    """Seed p. 44: at x = 0 the flow does not depend on the load pressure (small leakage)."""
    fl = _flows(c_r=2e-6)
    flows = [_load_flow(fl, 0.0, dp)[0] for dp in (-0.8 * PS, -0.3 * PS, 0.0, 0.3 * PS, 0.8 * PS)]
    assert max(abs(q) for q in flows) < 2e-3 * Q_N


@pytest.mark.parametrize("xn", [-0.8, -0.3, 0.1, 0.5, 1.0])
@pytest.mark.parametrize("load", [-0.6, -0.2, 0.3, 0.7])
def test_load_pressure_dependence_of_ideal_valve(xn, load):
    """Ideal critical-centre valve: Q = Q_N x √((P_s − P_t − sign(x) ΔP)/(P_s − P_t))."""
    fl = _flows()
    dp = load * (PS - PT)
    q, _ = _load_flow(fl, xn * X_MAX, dp)
    expected = Q_N * xn * np.sqrt((PS - PT - np.sign(xn) * dp) / (PS - PT))
    assert q == pytest.approx(expected, rel=0.005)


def test_underlap_doubles_gain_and_offsets_outside():
    """Seed p. 45: 1 % underlap on all lands doubles the flow gain inside ±1 %; outside it the
    flow is offset by 1 % of the nominal flow."""
    fl = _flows(d=(0.01 * X_MAX,) * 4)
    h = 0.002 * X_MAX
    for xn in (-0.006, -0.003, 0.0, 0.004, 0.007):
        gain = (_load_flow(fl, xn * X_MAX + h)[0] - _load_flow(fl, xn * X_MAX - h)[0]) / (2 * h)
        assert gain == pytest.approx(2 * Q_N / X_MAX, rel=0.03)
    for xn in (0.02, 0.05, 0.3, 1.0):
        for sgn in (1, -1):
            q = _load_flow(fl, sgn * xn * X_MAX)[0]
            assert q - sgn * Q_N * xn == pytest.approx(sgn * 0.01 * Q_N, rel=0.03)


def test_overlap_gives_dead_band_with_leakage_only():
    """Seed p. 45: 1 % overlap gives (nearly) zero gain inside ±1 %, only clearance leakage; and
    a 1 % offset outside. The leakage of an overlapped land is far below the open flow."""
    fl = _flows(d=(-0.01 * X_MAX,) * 4, c_r=2e-6)
    for xn in (-0.008, -0.004, 0.0, 0.004, 0.008):
        assert abs(_load_flow(fl, xn * X_MAX)[0]) < 2e-3 * Q_N
    for xn in (0.03, 0.2, 1.0):
        q = _load_flow(fl, xn * X_MAX)[0]
        assert q == pytest.approx(Q_N * (xn - 0.01), rel=0.02)


def test_overlap_leakage_limits():
    """(2.18): continuous with the open orifice of area h·c_r at zero overlap; laminar clearance
    flow h c³ Δp / (12 η L) for a long overlap."""
    c, dp = 2e-6, 1e7
    at_edge = float(overlap_leakage(dp, 1e-12, H, c, CD, RHO, ETA, 1e5))
    assert at_edge == pytest.approx(float(orifice_flow(CD, H * c, dp, RHO, 1e5)), rel=1e-6)
    long = 5e-3
    laminar = H * c ** 3 * dp / (12 * ETA * long)
    assert float(overlap_leakage(dp, long, H, c, CD, RHO, ETA, 1e5)) == pytest.approx(
        laminar, rel=0.01)
    # continuity of the whole land model across the edge with clearance
    fl = _flows(d=(0.0,) * 4, c_r=c, x_t=5e-8)
    q = [fl(x, 1e7, 1e7)[0] for x in (-1e-6, -2e-7, 0.0, 2e-7, 1e-6)]
    assert np.all(np.diff(q) > 0)


def test_axial_flow_force_proportional_to_drops_and_restoring():
    """(2.19): F_ax = 2 cos θ C_d h x [(P_s − P_A) + (P_B − P_t)] for x > 0 (critical centre);
    it acts against x (restoring) and is linear in the pressure drops."""
    fl = _flows()
    for xn in (0.1, 0.5, 1.0):
        x = xn * X_MAX
        for pa, pb in ((1e7, 1e7), (1.4e7, 0.6e7), (0.5e7, 0.2e7)):
            f = fl(x, pa, pb)[4]
            assert f == pytest.approx(2 * 0.358 * CD * H * x * ((PS - pa) + (pb - PT)), rel=1e-3)
            assert fl(-x, pb, pa)[4] == pytest.approx(-f, rel=1e-3)
            assert f > 0  # positive force for positive x: enters (2.12) as −F_ax


def test_port_flows_conserve_mass():
    """Flow in from P equals the flows out of A, B and T for any state of the spool."""
    fl = _flows(d=(1e-5, -1e-5, 2e-5, 0.0), c_r=2e-6)
    for x in (-3e-4, -5e-6, 0.0, 7e-6, 4e-4):
        for pa, pb in ((1e7, 1e7), (1.8e7, 0.3e7)):
            q_a, q_b, q_p, q_t, _ = fl(x, pa, pb)
            assert q_p == pytest.approx(q_a + q_b + q_t, rel=1e-12, abs=1e-15)


def test_flow_source_valve_sized_by_datasheet():
    """FlowSourceValve: Q = Q_N √(Δp/Δp_N) at full stroke; datasheet sizing of the reduced
    three-stage gives the same rated flow."""
    v = FlowSourceValve("fsv", Q_N=2e-3, dp_N=70e5)
    assert v.KIND in VALVES
    r = ReducedThreeStageValve.from_datasheet("r", 2e-3, 70e5, 120.0, 1e-3)
    vv = r.values
    assert rated_flow(vv["C_d"], vv["h_m"], vv["x_m_max"], 70e5, vv["rho"]) == pytest.approx(2e-3)


def test_laminar_null_leakage_is_merritts_practical_critical_centre_valve():
    """Merritt (1967, ch. 5): a practical critical-centre valve leaks at null laminar through
    its radial clearance, with the pressure sensitivity K_c0 = π w r_c²/(32 μ) per land and
    the ideal valve's flow gain at null; a symmetric bridge of four such lands leaks
    K_c0 (p_s − p_t) at null, and the load flow falls by K_c0 per pascal of load pressure.
    The effect added to an ideal critical-centre spool changes exactly those two, not the
    flow gain, at null and at an opening."""
    from hydrodesign.identification.rig_model import merritt_null_leakage

    g_lam = merritt_null_leakage(H, 3e-6, ETA)
    assert g_lam == pytest.approx(np.pi * H * 9e-12 / (32 * ETA))
    x, pa, pb = ca.SX.sym("x"), ca.SX.sym("pa"), ca.SX.sym("pb")

    def spool(g: float):
        s = SpoolPorts(h=H, c_r=0.0, d=(0.0,) * 4, cd=CD, rho=RHO, eta=ETA, x_t=5e-8,
                       dp_t=1e5, g_lam=g)
        f = port_flows(x, PS, PT, pa, pb, s)
        # load flow q_L = (q_a − q_b)/2 against the load pressure p_L = p_a − p_b, with the
        # bridge's mean pressure held: p_a = (p_s + p_t + p_L)/2, p_b = (p_s + p_t − p_L)/2
        q_l = 0.5 * (f.q_a - f.q_b)
        return ca.Function("s", [x, pa, pb], [f.q_p, ca.jacobian(q_l, x),
                                              0.5 * (ca.jacobian(q_l, pa)
                                                     - ca.jacobian(q_l, pb))])

    ideal, real = spool(0.0), spool(g_lam)
    mid = 0.5 * (PS + PT)
    for x0 in (0.0, 0.3 * X_MAX):
        qi, kqi, kci = (float(v) for v in ideal(x0, mid, mid))
        qr, kqr, kcr = (float(v) for v in real(x0, mid, mid))
        assert kqr == pytest.approx(kqi, rel=1e-12)
        assert kcr - kci == pytest.approx(-g_lam, rel=1e-9)
        assert qr - qi == pytest.approx(g_lam * (PS - PT), rel=1e-9)

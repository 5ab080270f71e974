"""Issue 6, remaining claims: the Kalman velocity filter against the analytic steady-state gain,
the valve-compensation law of the controller component, and the robust ΔP loop against the H∞
optimum of the same mixed-sensitivity problem (python-control/slycot)."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest

from hydrodesign.components.controllers import LinearController
from hydrodesign.control.dp_loop import robust_dp_loop
from hydrodesign.control.estimation import kalman_observer
from hydrodesign.control.hinf import hinf_comparison, weighted_norm
from hydrodesign.control.loops import freq_grid
from hydrodesign.control.plant import plant_cases
from hydrodesign.modelfile import load_model


def test_kalman_gain_is_the_double_integrator_solution():
    """Without friction (b = 0) the model is a double integrator driven by a force of intensity
    Q: the steady-state Kalman gain is l₁ = √2·(q/r)^¼, l₂ = (q/r)^½ with q = Q/M², r = σ²·dt
    (the classic closed-form Riccati solution; error poles ζ = 1/√2 at ω = (q/r)^¼)."""
    # a moderate case and a realistic one (σ = 20 µm position noise sampled at 10 kHz)
    for M, A, Q, sig2, dt in [(1000.0, 3e-3, 1e4, 1e-6, 1e-2), (1000.0, 1.5e-3, 1e4, 4e-10, 1e-4)]:
        obs = kalman_observer(M, A, 0.0, Q, sig2, dt)
        l = np.asarray(obs.B)[:, 0]
        ratio = (Q / M ** 2) / (sig2 * dt)
        assert l == pytest.approx([np.sqrt(2) * ratio ** 0.25, ratio ** 0.5], rel=1e-9)
        wn = ratio ** 0.25
        ev = np.linalg.eigvals(np.asarray(obs.A))
        assert np.abs(ev) == pytest.approx([wn, wn], rel=1e-9)
        assert -ev[0].real / abs(ev[0]) == pytest.approx(1 / np.sqrt(2), rel=1e-9)
        # the acceleration input is A/M per Pa of ΔP (the model M ẍ = A ΔP)
        assert np.asarray(obs.B)[:, 1] == pytest.approx([0.0, A / M])


def test_valve_compensation_undoes_the_load_pressure_factor():
    """With the effect ``valve_compensation`` the command u satisfies
    u·√((P_s − sgn(u)·ΔP)/P_s) = u_c (the port-flow law of seed (2.23)–(2.25), PHYSICS.md §6)
    up to the smoothing of the floor (smooth_max0, width 0.05: < 0.5 % at |ΔP| ≤ 0.6 P_s), so
    the valve flow is proportional to u_c for any load."""
    P_s = 200e5
    c = LinearController("ctrl", [], np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 0.0]],
                         ["e", "dp"], effects={"valve_compensation": True, "saturation": False},
                         P_s=P_s)
    e, dp = c.inputs["e"].symbol, c.inputs["dp"].symbol
    f = ca.Function("u", [e, dp], [c.numeric(c.outputs["u"].expr)])
    for u_c in (-0.6, -0.2, 0.2, 0.6):
        for load in (-120e5, -40e5, 0.0, 40e5, 120e5):
            u = float(f(u_c, load))
            factor = (P_s - np.sign(u) * load) / P_s
            assert u * np.sqrt(factor) == pytest.approx(u_c, rel=5e-3), (u_c, load)


@pytest.fixture(scope="module")
def dp_design():
    _, info = load_model("models/simona_reduced.toml")
    case = plant_cases(info.dae, [0.575])[0]
    return case, robust_dp_loop([case])


def test_fixed_structure_is_no_better_than_the_hinf_optimum(dp_design):
    """H∞ theory: no stabilising controller beats the optimum γ of ‖[W₁S; W₂KS; W₃T]‖∞, and
    mixsyn's controller attains (nearly) it. So the fixed-structure controller, evaluated on the
    same weights, has γ ≥ γ_hinf; the H∞ controller stabilises the full plant and its weighted
    norm on a dense grid does not exceed the γ slycot reports."""
    case, design = dp_design
    h = hinf_comparison(case, design)
    assert h.stable
    assert h.gamma_fixed >= 0.99 * h.gamma_hinf
    w = freq_grid(0.05, 5000.0, 3000)
    P = case.frf("actuator.dp", w)
    K = np.asarray(control.frequency_response(h.controller, w).complex).ravel()
    g_grid = weighted_norm(K * P, K / design.K_proportional, w / 1e3,
                           2 * np.pi * design.bandwidth_hz / 1e3)
    assert g_grid <= h.gamma_hinf * 1.01
    assert g_grid >= 0.9 * h.gamma_hinf  # the grid resolves the peak

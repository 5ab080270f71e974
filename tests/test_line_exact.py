"""Checks of the exact four-pole line model against facts from outside the code.

Sources: PHYSICS.md §4 (lossless poles ω_k = kπc/L, partial fractions of coth, the 207 Hz
chamber example); Hagen–Poiseuille resistance 8μL/(πr⁴); series and asymptotics of J₀, J₁
(Abramowitz & Stegun 9.1.10, 9.2.1) for the limits of B = 2J₁(χ)/(χJ₀(χ)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import jv

from hydrodesign.components.line_exact import (
    MODELS,
    LineGeometry,
    bessel_ratio_B,
    chamber_terminated,
    four_pole,
    impedance_closed_end,
    impedance_open_end,
    propagation,
)

# PHYSICS.md §4 example: L = 1.6 m, r = 6 mm, E = 1.4 GPa, ρ = 870 kg/m³, ν = 3e-5 m²/s
GEOM = LineGeometry(1.6, 0.012, 870.0, 1.4e9, 3.0e-5)


def test_geometry_properties():
    g = GEOM
    assert g.c == pytest.approx(math.sqrt(1.4e9 / 870.0))
    assert g.c == pytest.approx(1268.5, abs=0.1)
    assert g.T == pytest.approx(1.6 / g.c)
    assert g.Z0 == pytest.approx(870.0 * g.c / (math.pi * 0.006**2))
    assert g.D_n == pytest.approx(3e-5 * 1.6 / (g.c * 0.006**2))
    assert g.c / (4 * g.length) == pytest.approx(198.2, abs=0.1)  # PHYSICS.md: 198 Hz
    # E = ρc², so Z0·T = ρL/A_l (inertance) and T/Z0 = V_line/E (capacitance)
    assert g.Z0 * g.T == pytest.approx(870.0 * 1.6 / g.area)
    assert g.T / g.Z0 == pytest.approx(g.volume / 1.4e9)
    with pytest.raises(ValueError):
        LineGeometry(-1.0, 0.01)
    with pytest.raises(ValueError):
        four_pole(GEOM, 1j, "turbulent")


def test_lossless_closed_end_poles_at_k_pi_c_over_L():
    g = GEOM
    k = np.arange(1, 8)
    wk = k * math.pi * g.c / g.length
    _, _, a21, _ = four_pole(g, 1j * wk, "lossless")
    assert np.max(np.abs(a21 * g.Z0)) < 1e-12  # sinh(jω_kT) = 0
    # P_i/Q_i = Z0 coth(sT) = -j Z0 cot(ωT): crosses ±∞ at ω_k, grows like 1/δ
    for d in (1e-4, 1e-6):
        zp = impedance_closed_end(g, 1j * wk * (1 + d), "lossless")
        zm = impedance_closed_end(g, 1j * wk * (1 - d), "lossless")
        # Z0 coth(jk π(1+δ)) ≈ Z0/(j k π δ)
        assert np.abs(zp) == pytest.approx(g.Z0 / (k * math.pi * d), rel=1e-3)
        assert np.all(np.sign(zp.imag) == -np.sign(zm.imag))
        assert np.max(np.abs(zp.real)) < 1e-6 * g.Z0  # purely reactive


def test_lossless_partial_fractions_converge():
    g = GEOM
    s = np.array([50.0 + 300.0j, 10.0 + 2500.0j, 200.0 + 9000.0j])
    exact = impedance_closed_end(g, s, "lossless")
    assert exact == pytest.approx(g.Z0 / np.tanh(s * g.T), rel=1e-12)

    def truncated(n):
        k = np.arange(1, n + 1)[:, None]
        wk = k * math.pi * g.c / g.length
        return g.bulk_modulus / g.volume * (1.0 / s + np.sum(2 * s / (s**2 + wk**2), axis=0))

    errs = [np.max(np.abs(truncated(n) / exact - 1)) for n in (10, 100, 1000, 10000)]
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False))
    assert errs[-1] < 1e-3  # tail of Σ 2s/(s²+ω_k²) ~ 2sT²/(π² N): O(1/N)
    assert errs[-1] * 10000 == pytest.approx(errs[-2] * 1000, rel=0.1)


@pytest.mark.parametrize("model", MODELS)
def test_reciprocity_determinant_is_one(model):
    f = np.logspace(-1, 4, 200)
    a11, a12, a21, a22 = four_pole(GEOM, 2j * np.pi * f, model)
    det = a11 * a22 - a12 * a21
    assert np.max(np.abs(det - 1)) < 1e-8


def test_bessel_ratio_matches_scipy_and_asymptotics():
    # moderate |χ| on the s = jω ray (arg χ = 3π/4): direct jv
    x = np.logspace(-3, 2, 60)
    chi = x * np.exp(3j * np.pi / 4)
    direct = 2 * jv(1, chi) / (chi * jv(0, chi))
    assert bessel_ratio_B(chi) == pytest.approx(direct, rel=1e-10)
    # large |χ| (jv overflows): B → 2j/χ (J₁/J₀ → j for Im χ → +∞), continuous at the switch
    chi = np.array([1e3, 1e4, 0.999e5, 1.001e5, 1e7]) * np.exp(3j * np.pi / 4)
    B = bessel_ratio_B(chi)
    assert np.all(np.isfinite(B))
    assert B == pytest.approx(2j / chi * (1 - 1j / (2 * chi)), rel=1e-6)
    assert B == pytest.approx(2j / chi, rel=1e-3)
    # B is even in χ: the branch of √(s r²/ν) is irrelevant
    assert bessel_ratio_B(-chi) == pytest.approx(B)


def test_dissipative_tends_to_lossless_as_viscosity_vanishes():
    """High-frequency limit: B ≈ 2√(ν/s)/r, so 1−B → 1 and w = 1/√(1−B) → 1 as ν → 0."""
    f = np.array([10.0, 100.0, 1000.0])
    s = 2j * np.pi * f
    g_loss, z_loss = propagation(GEOM, s, "lossless")
    prev = np.inf
    for nu in (1e-5, 1e-7, 1e-9, 1e-11):
        g = LineGeometry(1.6, 0.012, 870.0, 1.4e9, nu)
        gam, zc = propagation(g, s, "dissipative")
        err = np.max(np.abs(zc / z_loss - 1))
        assert err < prev
        prev = err
        r = g.radius
        B_hf = 2 * np.sqrt(nu / s) / r - nu / (s * r**2)  # Hankel expansion, 2 terms
        w_hf = 1 / np.sqrt(1 - B_hf)
        if nu <= 1e-7:
            assert zc / g.Z0 == pytest.approx(w_hf, rel=1e-6)
    assert prev < 1e-4
    gam, _ = propagation(LineGeometry(1.6, 0.012, 870.0, 1.4e9, 0.0), s, "dissipative")
    assert gam == pytest.approx(g_loss)


def test_dissipative_tends_to_linear_friction_at_low_frequency():
    """Low frequency: B = 1 + χ²/8 + χ⁴/48 + …, χ² = −s r²/ν, so
    1 − B = (s r²/8ν)(1 − s r²/6ν + …) and w² = 1/(1−B) = 8ν/(s r²) + 4/3 + O(s),
    against w² = 8ν/(s r²) + 1 for linear friction (the dissipative model raises the inertance
    by the Poiseuille-profile factor 4/3). Both therefore agree as s → 0."""
    g = GEOM
    r, nu = g.radius, g.kinematic_viscosity
    a = 8 * nu / r**2  # 6.67 1/s
    s = 2j * np.pi * np.array([1e-4, 1e-3, 1e-2, 1e-1])
    _, z_d = propagation(g, s, "dissipative")
    _, z_l = propagation(g, s, "linear")
    w2_d, w2_l = (z_d / g.Z0) ** 2, (z_l / g.Z0) ** 2
    assert w2_l - a / s == pytest.approx(np.ones(4), rel=1e-9)
    # O(s r²/ν) correction: s r²/ν = 0.75j at 0.1 Hz, so check the constant below 0.01 Hz
    assert w2_d[:3] - a / s[:3] == pytest.approx(4 / 3 * np.ones(3), rel=1e-3, abs=1e-3)
    ratio_err = np.abs(z_d / z_l - 1)
    # Z_d/Z_l = √((a/s + 4/3)/(a/s + 1)) ≈ 1 + s/(6a): the models agree to O(s) as s → 0
    assert ratio_err[:3] == pytest.approx(np.abs(s[:3]) / (6 * a), rel=1e-2)
    # 1 − B = (s r²/8ν)(1 − s r²/6ν + O(s²))
    chi = 1j * np.sqrt(s * r**2 / nu)
    y = s * r**2 / nu
    assert 1 - bessel_ratio_B(chi[:3]) == pytest.approx(y[:3] / 8 * (1 - y[:3] / 6), rel=1e-3)


@pytest.mark.parametrize("model", ["linear", "dissipative"])
def test_static_limit_is_laminar_resistance(model):
    """Steady flow Q through the line (Q_i = Q_o = Q): P_i − P_o = (a11−1)P_o + a12 Q, a11 → 1,
    so ΔP/Q → a12. With P_o = 0 the input impedance a12/a22 = Z_c tanh Γ ≈ Z₀ T w² s → Z₀T·8ν/r²
    = 8μL/(πr⁴). Also a21 → sV_line/E → 0 (no storage at DC)."""
    g = GEOM
    R = 8 * g.density * g.kinematic_viscosity * g.length / (math.pi * g.radius**4)
    assert g.laminar_resistance == pytest.approx(R)
    s = np.array([1e-6j, 1e-5 + 0j])
    a11, a12, a21, a22 = four_pole(g, s, model)
    assert a12 / a22 == pytest.approx(R * np.ones(2), rel=1e-4)
    assert a12 == pytest.approx(R * np.ones(2), rel=1e-4)
    assert impedance_open_end(g, s, model) == pytest.approx(R * np.ones(2), rel=1e-4)
    assert a11 == pytest.approx(np.ones(2), rel=1e-4)
    assert np.abs(a21) == pytest.approx(np.abs(s) * g.volume / g.bulk_modulus, rel=1e-3)
    # lossless has no resistance
    assert np.all(np.abs(impedance_open_end(g, s, "lossless")) < 1e-3 * R)


def _first_peak(geom, model, V_c):
    f = np.linspace(100.0, 300.0, 40001)
    s = 2j * np.pi * f
    p_o, _ = chamber_terminated(geom, s, model, V_c)
    return f[np.argmax(np.abs(s * p_o))]


def test_physics_md_chamber_example_207_hz():
    """PHYSICS.md §4: L = 1.6 m, r = 6 mm, E = 1.4 GPa, V_c = 1.1 L, piston blocked: first peak
    of |s·P_o/Q_i| at 207 Hz, c/(4L) = 198 Hz. ν = 3e-5 m²/s gives 206.9 Hz, 32 cSt 206.8 Hz
    (both reproduce it); the lossless line gives 210.6 Hz (tan ωT = −ωT·V_c/V_line)."""
    V_c = 1.1e-3
    f_d = _first_peak(GEOM, "dissipative", V_c)
    assert f_d == pytest.approx(207.0, rel=0.02)
    assert f_d == pytest.approx(206.9, abs=0.3)
    g32 = LineGeometry(1.6, 0.012, 870.0, 1.4e9, 3.2e-5)
    assert _first_peak(g32, "dissipative", V_c) == pytest.approx(207.0, rel=0.02)
    # lossless: root of tan θ = −θ V_c/V_line in (π/2, π), θ = ωT
    from scipy.optimize import brentq

    ratio = V_c / GEOM.volume
    theta = brentq(lambda t: math.tan(t) + t * ratio, math.pi / 2 + 1e-9, math.pi - 1e-9)
    f_ll = theta / (2 * math.pi * GEOM.T)
    assert _first_peak(GEOM, "lossless", V_c) == pytest.approx(f_ll, abs=0.02)
    # between the closed-end (c/2L) and open-end (c/4L) first modes
    assert GEOM.c / (4 * GEOM.length) < f_d < f_ll < GEOM.c / (2 * GEOM.length)


@pytest.mark.parametrize("model", MODELS)
def test_chamber_termination_consistent_with_four_pole(model):
    g, V_c = GEOM, 1.1e-3
    s = 2j * np.pi * np.logspace(0, 3.5, 50)
    a11, a12, a21, a22 = four_pole(g, s, model)
    yc = s * V_c / g.bulk_modulus
    p_o, p_i = chamber_terminated(g, s, model, V_c)
    assert p_o == pytest.approx(1 / (a21 + a22 * yc), rel=1e-9)
    assert p_i == pytest.approx((a11 + a12 * yc) / (a21 + a22 * yc), rel=1e-9)
    # V_c = 0 is the closed end; low frequency: one capacitance of V_line + V_c
    _, p_i0 = chamber_terminated(g, s, model, 0.0)
    assert p_i0 == pytest.approx(impedance_closed_end(g, s, model), rel=1e-9)
    s_lo = np.array([2j * np.pi * 0.01])
    p_o_lo, _ = chamber_terminated(g, s_lo, model, V_c)
    assert p_o_lo * s_lo == pytest.approx(g.bulk_modulus / (g.volume + V_c), rel=1e-3)


def test_ratio_functions_do_not_overflow_at_high_frequency():
    g = LineGeometry(50.0, 0.004, 870.0, 1.4e9, 1e-4)  # long thin line, Re Γ large
    s = 2j * np.pi * np.logspace(3, 6, 20)
    zc = propagation(g, s, "dissipative")[1]
    z = impedance_closed_end(g, s, "dissipative")
    p_o, p_i = chamber_terminated(g, s, "dissipative", 1e-3)
    assert np.all(np.isfinite(z)) and np.all(np.isfinite(p_o)) and np.all(np.isfinite(p_i))
    assert z[-1] == pytest.approx(zc[-1], rel=1e-6)  # coth Γ → 1: the characteristic impedance

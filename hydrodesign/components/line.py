"""Transmission lines for time-domain models: lumped segments and a modal line-with-chamber.

Source: ``../shared/PHYSICS.md`` §4 (the seed copy lacks its Section 2.4 and Appendices D, E;
what is written here is derived below and checked against the exact four-pole of
:mod:`hydrodesign.components.line_exact` in ``tests/test_line_models.py``).

Representations (the names used by model files and ``--lines``; ``exact`` is frequency domain
only, :mod:`hydrodesign.components.line_exact`; ``volume`` adds the line volume to the chamber's
dead volume, done by :mod:`hydrodesign.lines`):

- :class:`LumpedLine` (``lumped:N``, KIND ``line-lumped``): N segments of capacitance, laminar
  resistance and inertance;
- :class:`ModalLine` (``modal:N``, KIND ``line-modal``): the line *together with* the chamber at
  its end (seed Appendix D), N modes whose frequencies move with the chamber volume, the
  frequency-dependent (Bessel) friction in the mode poles and residues, and the exact static
  pressure distribution including the laminar resistance (seed Appendix E).

Both are in impedance form at the valve end (flow in, pressure out, no direct feedthrough): a
servo-valve is nearly a flow source (PHYSICS.md §4).

Notation: length L, inner radius r, area A_l = πr², line volume V_l = A_l L, fluid ρ, E, ν,
c = √(E/ρ), T = L/c, Z₀ = ρc/A_l, dissipation number D_n = νL/(c r²), laminar (Hagen–Poiseuille)
resistance R = 8ρνL/(πr⁴); chamber volume V_c, c_r = V_c/V_l = 1/κ.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from hydrodesign.core import Component, nonnegative, positive
from hydrodesign.core.component import Parameter

from .fluid import ISO_VG32
from .line_exact import bessel_ratio_B
from .smooth import smooth_max0

_SRC = "PHYSICS.md §4 (assumed line)"
_J01 = 2.404825557695773  # first zero of J₀


def _line_parameters(nu_positive: bool) -> tuple[Parameter, ...]:
    nu = (positive if nu_positive else nonnegative)(
        "nu", "m^2/s", ISO_VG32.kinematic_viscosity, "kinematic viscosity of the oil",
        source="PHYSICS.md §1")
    return (
        positive("length", "m", 1.6, "line length L", source=_SRC),
        positive("inner_diameter", "m", 0.012, "inner diameter 2r of the line", source=_SRC),
        positive("rho", "kg/m^3", ISO_VG32.density, "oil density", source="PHYSICS.md §1"),
        positive("E", "Pa", ISO_VG32.bulk_modulus, "effective bulk modulus of oil and line "
                 "wall (ModalLine: also of the end chamber)", source="PHYSICS.md §1"),
        nu,
    )


def _geometry(comp: Component):
    """Symbolic (A_l, V_l, c, T, R, r) of a line component."""
    L, d = comp.par("length"), comp.par("inner_diameter")
    rho, E, nu = comp.par("rho"), comp.par("E"), comp.par("nu")
    r = 0.5 * d
    A_l = math.pi * r**2
    c = ca.sqrt(E / rho)
    R = 8.0 * rho * nu * L / (math.pi * r**4)
    return A_l, A_l * L, c, L / c, R, r


class LumpedLine(Component):
    """A line as N lumped segments (PHYSICS.md §4, "lumped alternative").

    Each segment of length L/N has the capacitance C = V_l/(N E), the inertance I = ρL/(N A_l)
    and the laminar resistance R_s = 8μL/(πr⁴N). Order, from the valve end a to the chamber
    end b: C, (R_s, I), C, (R_s, I), …, C, (R_s, I), so

        C ṗ_j = q_{j−1} − q_j  (q_0 = Q_a, the flow into port a),
        I q̇_j = p_j − p_{j+1} − R_s q_j  (p_{N+1} = p_b),

    port a: p_a = p_1 (a pressure state: the valve, a flow source, feeds a capacitance); port b:
    the flow out of b is q_N (a flow state), so b connects to an actuator chamber that holds its
    own pressure state without an index problem.

    The friction is the steady laminar one; the continuum limit (N → ∞) is the four-pole with
    linear friction (``line_exact`` model ``"linear"``), not the dissipative Bessel model, whose
    friction rises with frequency. The segment count is structural (constructor argument).
    Assumptions: rigid line of uniform section, laminar flow, no cavitation, small amplitude
    (no convective terms), E includes the wall compliance.
    """

    KIND = "line-lumped"
    PARAMETERS = _line_parameters(nu_positive=False)

    def __init__(self, name: str, segments: int = 8, effects: dict[str, bool] | None = None,
                 **params: float):
        if not (isinstance(segments, int) and segments >= 1):
            raise ValueError(f"{self.KIND} '{name}': segments must be an integer >= 1, "
                             f"got {segments!r}")
        self.segments = segments
        super().__init__(name, effects=effects, **params)

    def build(self) -> None:
        N = self.segments
        A_l, V_l, _c, _T, R, _r = _geometry(self)
        C = V_l / (N * self.par("E"))
        inertance = self.par("rho") * self.par("length") / (N * A_l)
        R_s = R / N
        a = self.port("a", "valve end", p_nominal=1e7, q_nominal=1e-3)
        b = self.port("b", "chamber end", p_nominal=1e7, q_nominal=1e-3)
        p = [self.state(f"p_{j}", "Pa", f"pressure of segment {j} (from the valve end)",
                        nominal=1e7, start=1e7) for j in range(1, N + 1)]
        q = [self.state(f"q_{j}", "m^3/s", f"flow through segment {j} towards the chamber",
                        nominal=1e-3, start=0.0) for j in range(1, N + 1)]
        for j in range(N):
            q_in = a.q if j == 0 else q[j - 1]
            p_next = b.p if j == N - 1 else p[j + 1]
            self.ode(p[j], (q_in - q[j]) / C)
            self.ode(q[j], (p[j] - p_next - R_s * q[j]) / inertance)
        self.residual("valve-end pressure is the first segment pressure", a.p - p[0])
        self.residual("chamber-end flow is the last segment flow", b.q + q[-1])
        self.output("p_valve", "Pa", "pressure at the valve end", p[0], nominal=1e7)
        self.output("q_chamber", "m^3/s", "flow delivered into the chamber", q[-1],
                    nominal=1e-3)


# ---- the dissipative mode poles and residues (universal functions) ---------------------------
#: Fit range of u = √(D_n/θ): the mode poles need θ/D_n ≥ 8, so D_n ≤ (π/2)/8 ≈ 0.196 for the
#: first mode (θ₁ > π/2) — beyond that the lowest modes approach critical damping.
_Y_MIN = 8.0
_U_MAX = 1.0 / math.sqrt(_Y_MIN)
_FIT_DEGREE = 12
DN_MAX = 0.5 * math.pi / _Y_MIN


def _w_and_B(S: complex) -> tuple[complex, complex]:
    """w = 1/√(1 − B), B = 2J₁(χ)/(χJ₀(χ)), χ = j√S (S = s r²/ν; line_exact's w)."""
    B = complex(bessel_ratio_B(np.array([1j * np.sqrt(S + 0j)]))[0])
    return 1.0 / np.sqrt(1.0 - B), B


@functools.lru_cache(maxsize=1)
def _mode_fit() -> tuple[tuple[float, ...], ...]:
    """Power-series coefficients (in u = 1/√y) of a(u), b(u), m_r(u), m_i(u) (see ModalLine).

    For each y = θ/D_n the root S of S·w(S) = j·y (the pole s = (ν/r²)S of a mode whose lossless
    root is Γ = jθ) is found by complex Newton on the exact Bessel model, continued from the
    boundary-layer asymptote S ≈ jy − √(jy); the derivative is analytic,
    d(Sw)/dS = 1.5w − w³SB²/8 (from dB/dχ = 2(1 − B)/χ + χB²/2). The residue factor is
    m = w/(d(Sw)/dS). Then a = −Re(S)·u, b = (y − Im S)·u (both → 1/√2 as u → 0), fitted by
    Chebyshev least squares of degree 12 on 400 points of u ∈ (0, 1/√8]; the fit error is below
    3·10⁻⁴ (absolute) for all four.
    """
    us = np.linspace(1e-4, _U_MAX, 400)[::-1]
    y0 = 1.0 / us[0] ** 2
    S = 1j * y0 - np.sqrt(1j * y0)
    rows = []
    for u in us:
        y = 1.0 / u**2
        for _ in range(50):
            w, B = _w_and_B(S)
            dS = -(S * w - 1j * y) / (1.5 * w - w**3 * S * B**2 / 8.0)
            S += dS
            if abs(dS) < 1e-14 * abs(S):
                break
        w, B = _w_and_B(S)
        m = 1.0 / (1.5 - w**2 * S * B**2 / 8.0)
        rows.append((-S.real * u, (y - S.imag) * u, m.real, m.imag))
    vals = np.array(rows)
    out = []
    for j in range(4):
        cheb = np.polynomial.chebyshev.Chebyshev.fit(us, vals[:, j], _FIT_DEGREE,
                                                     domain=[0.0, _U_MAX])
        out.append(tuple(float(x) for x in cheb.convert(kind=np.polynomial.Polynomial).coef))
    return tuple(out)


def _horner(coef: tuple[float, ...], u):
    acc = coef[-1]
    for c in reversed(coef[:-1]):
        acc = acc * u + c
    return acc


def mode_root(k: int, c_r, newton_steps: int = 6):
    """Root θ_k ∈ ((k − ½)π, kπ) of the lossless characteristic equation of a line fed by a
    flow source and ending in a chamber, sinh z + (z/κ) cosh z = 0 at z = jθ, i.e.
    tan θ = −θ·c_r (c_r = V_c/V_l = 1/κ), as a CasADi (or float) expression of c_r.

    Written θ = kπ − atan(θ c_r); Newton on g(θ) = θ − kπ + atan(θ c_r), which is increasing
    and concave, from θ₀ = kπ − atan(kπ c_r) (g(θ₀) ≤ 0), converges monotonically; six unrolled
    steps reach machine precision. Limits: c_r → 0 (closed far end) θ = kπ; c_r → ∞ (open far
    end) θ = (k − ½)π.
    """
    kpi = k * math.pi
    th = kpi - ca.atan(kpi * c_r)
    for _ in range(newton_steps):
        th = th - (th - kpi + ca.atan(th * c_r)) / (1.0 + c_r / (1.0 + (th * c_r) ** 2))
    return th


WINDOWS = ("rectangular", "hann", "hamming", "blackman")


def window_weights(window: str, n: int) -> list[float]:
    """Weights of the residues of modes k = 1 … n: the right half of a symmetric window of
    half-length n + 1, x = k/(n + 1): rectangular 1; Hann ½(1 + cos πx); Hamming
    0.54 + 0.46 cos πx; Blackman 0.42 + 0.5 cos πx + 0.08 cos 2πx (PHYSICS.md §4: a window on
    the residues limits Gibbs ringing)."""
    if window not in WINDOWS:
        raise ValueError(f"unknown window {window!r}; choose one of {WINDOWS}")
    out = []
    for k in range(1, n + 1):
        x = k / (n + 1)
        out.append({"rectangular": 1.0,
                    "hann": 0.5 * (1.0 + math.cos(math.pi * x)),
                    "hamming": 0.54 + 0.46 * math.cos(math.pi * x),
                    "blackman": (0.42 + 0.5 * math.cos(math.pi * x)
                                 + 0.08 * math.cos(2.0 * math.pi * x))}[window])
    return out


class ModalLine(Component):
    """A line and the chamber at its end as one modal element (seed App. D, E; PHYSICS.md §4).

    Ports: ``a`` the valve end (flow Q_a in, pressure P_i out) and ``b`` the piston side of the
    chamber (Q_b = the flow into the element there, i.e. minus the flow the piston displaces
    and the chamber leaks; pressure P_o, the chamber pressure, out). Input ``V_c``: the chamber
    volume (the actuator output ``V_1``/``V_2``, whose effect ``chamber_compliance`` is then
    off), so the modes move with the piston. Outputs ``p_valve`` = P_i, ``p_chamber`` = P_o.

    Derivation (exact four-pole, PHYSICS.md §4, chamber Y_c = sV_c/E: Y_c P_o = Q_o + Q_b):

        P_o = (Q_a + cosh Γ·Q_b)/D,  P_i = (cosh Γ + Z_cY_c sinh Γ)/D·Q_a + Q_b/D,
        D = sinh Γ/Z_c + Y_c cosh Γ = F(Γ)/(Z₀ w),  F(Γ) = sinh Γ + c_r Γ cosh Γ,

    with Γ = sTw, Z_c = Z₀w. The poles are F(Γ(s)) = 0: Γ = ±jθ_k with tan θ_k = −c_r θ_k
    (:func:`mode_root`), plus s = 0. Lossless partial fractions (Mittag-Leffler; the residues
    at ±jθ_k are real):

        H(s) = (E/(V_l + V_c))·[1 1; 1 1]/s + (E/V_l)·Σ_k 2 v_k v_kᵀ·s/(s² + ω_k²),

    ω_k = θ_k/T, v_k = [(−1)^k √(1 + θ_k²c_r²), 1]/√(1 + c_r + θ_k²c_r²) for
    H = ∂[P_i; P_o]/∂[Q_a; Q_b]: each mode is rank one (the 2×2 residue has zero determinant by
    tan θ_k = −c_r θ_k), and the k = 0 term is the total volume. Limits: c_r → 0 gives
    1/sinh sT (ω_k = kπc/L), c_r → ∞ the open-end modes (k − ½)πc/L.

    Dissipation. w(s) depends on s only through S = s r²/ν, so the dissipative pole of mode k,
    sTw(s) = jθ_k, is s_k = (ν/r²)·S(θ_k/D_n) with one universal function S(y), and its residue
    is the lossless one times the universal complex factor m = Tw/Γ'(s_k) (the same for all four
    transfer functions, since F(Γ) carries the whole θ-dependence). S and m come from the exact
    Bessel model, fitted once in u = √(D_n/θ) (:func:`_mode_fit`): s_k = −α_k + jβ_k with
    α_k = a(u)√(θ_k D_n)/T, β_k = (θ_k − b(u)√(θ_k D_n))/T. A complex pair gives the
    strictly proper term 2v_kv_kᵀ·(m_r s + m_rα_k − m_iβ_k)/(s² + 2α_k s + |s_k|²).

    Truncation (N modes, residue weights w_k of the window): the modes beyond N are replaced by
    one oscillator at the dissipative pole of mode N + 1 carrying the remaining low-frequency
    compliance K = M/(1 + c_r)² − Σ_{k ≤ N} 2w_k v_kv_kᵀ/θ_k², with
    M = [[⅓ + c_r + c_r², −(⅙ + c_r/2)], [−(⅙ + c_r/2), ⅓]] (the s-coefficient of the lossless
    Taylor expansion, so Σ_k 2v_kv_kᵀ/θ_k² = M/(1 + c_r)²; its rank-one part u uᵀ,
    u = [√K₁₁, K₁₂/√K₁₁], is used, exact in the P_i/Q_a and P_o/Q_a entries).

    Steady state (seed App. E). With Γ² ≈ sRC_l at low frequency the exact finite part of H at
    s → 0 is F_e = R·M/(1 + c_r)² (derived from the Taylor expansion of D; it gives
    P_i − P_o = R·Q for a steady through-flow, the laminar resistance), whereas the modes
    contribute F_m = Σ 2w_k(E/V_l)v_kv_kᵀ(m_rα_k − m_iβ_k)/|s_k|². The difference, which in the
    exact model comes from the viscous (real-axis) poles near s = −j₀₁²ν/r², is added as
    (F_e − F_m)/(1 + sτ) with τ = r²/(j₀₁²ν), j₀₁ = 2.405 the first zero of J₀ (two filter
    states, no feedthrough): the DC gain is exact for any N and window.

    States: p_0 (mean pressure), per mode π_k, φ_k [Pa] (π̇ = g v·Q − 2απ − |s|φ, φ̇ = |s|π;
    this form conserves π² + φ² when the frequency moves with V_c), the remainder oscillator,
    two filtered flows; 2N + 5 in all.

    Validity: D_n ≤ 0.196 (the fit range; beyond it the first mode is near critical damping
    and the construction refuses). The chamber oil has the line's E. Small amplitude, laminar
    flow, rigid line; the frequencies follow V_c quasi-statically.
    """

    KIND = "line-modal"
    PARAMETERS = _line_parameters(nu_positive=True)

    def __init__(self, name: str, modes: int = 4, window: str = "rectangular",
                 effects: dict[str, bool] | None = None, **params: float):
        if not (isinstance(modes, int) and modes >= 1):
            raise ValueError(f"{self.KIND} '{name}': modes must be an integer >= 1, "
                             f"got {modes!r}")
        if window not in WINDOWS:
            raise ValueError(f"{self.KIND} '{name}': unknown window {window!r}; "
                             f"choose one of {WINDOWS}")
        self.modes = modes
        self.window = window
        super().__init__(name, effects=effects, **params)

    def dissipation_number(self) -> float:
        """D_n = νL/(c r²) of the parameter values."""
        v = self.values
        c = math.sqrt(v["E"] / v["rho"])
        return v["nu"] * v["length"] / (c * (0.5 * v["inner_diameter"]) ** 2)

    def build(self) -> None:
        dn_value = self.dissipation_number()
        if dn_value > DN_MAX:
            raise ValueError(f"{self.KIND} '{self.name}': dissipation number D_n = "
                             f"{dn_value:.3g} is above {DN_MAX:.3g}, the range of the modal "
                             "model; use a lumped line")
        N = self.modes
        E = self.par("E")
        _A_l, V_l, _c, T, R, r = _geometry(self)
        nu = self.par("nu")
        D_n = nu * T / r**2
        a = self.port("a", "valve end of the line", p_nominal=1e7, q_nominal=1e-3)
        b = self.port("b", "piston side of the end chamber", p_nominal=1e7, q_nominal=1e-3)
        V_c = self.input("V_c", "m^3", "chamber volume at the line end (actuator V_1 or V_2)",
                         nominal=1e-3, default=1e-3)
        Q = ca.vertcat(a.q, b.q)
        c_r = V_c / V_l
        g = E / V_l
        fit_a, fit_b, fit_mr, fit_mi = _mode_fit()

        def pole(theta):
            u = ca.sqrt(D_n / theta)
            root = ca.sqrt(theta * D_n)
            alpha = _horner(fit_a, u) * root / T
            beta = (theta - _horner(fit_b, u) * root) / T
            return alpha, beta, u

        p0 = self.state("p_0", "Pa", "mean pressure of line and chamber (k = 0 term)",
                        nominal=1e7, start=1e7)
        self.ode(p0, E / (V_l + V_c) * (a.q + b.q))
        P = ca.vertcat(p0, p0)
        M = ca.vertcat(ca.horzcat(1.0 / 3.0 + c_r + c_r**2, -(1.0 / 6.0 + 0.5 * c_r)),
                       ca.horzcat(-(1.0 / 6.0 + 0.5 * c_r), 1.0 / 3.0)) / (1.0 + c_r) ** 2
        K = M
        F_m = ca.SX.zeros(2, 2)
        for k, wk in enumerate(window_weights(self.window, N), start=1):
            theta = mode_root(k, c_r)
            tc = theta * c_r
            v = ca.vertcat((-1.0) ** k * ca.sqrt(1.0 + tc**2), 1.0) / ca.sqrt(1.0 + c_r + tc**2)
            alpha, beta, u = pole(theta)
            om = ca.sqrt(alpha**2 + beta**2)
            m_r, m_i = _horner(fit_mr, u), _horner(fit_mi, u)
            num0 = m_r * alpha - m_i * beta
            pi_k = self.state(f"pi_{k}", "Pa", f"mode {k}: pressure amplitude", nominal=1e6)
            phi_k = self.state(f"phi_{k}", "Pa", f"mode {k}: conjugate amplitude", nominal=1e6)
            self.ode(pi_k, 2.0 * wk * g * ca.dot(v, Q) - 2.0 * alpha * pi_k - om * phi_k)
            self.ode(phi_k, om * pi_k)
            P = P + v * (m_r * pi_k + num0 / om * phi_k)
            K = K - 2.0 * wk * (v @ v.T) / theta**2
            F_m = F_m + 2.0 * wk * g * (v @ v.T) * num0 / om**2
        # remainder oscillator at the dissipative pole of mode N + 1
        alpha, beta, _u = pole(mode_root(N + 1, c_r))
        om = ca.sqrt(alpha**2 + beta**2)
        # K₁₁ > 0 by construction (a sum of the positive terms beyond N); the smooth floor
        # (width 1e-9, K₁₁ ≈ 1/(π²N) ≫ 1e-9) only keeps √ finite at round-off
        k11 = smooth_max0(K[0, 0], 1e-9)
        u_rem = ca.vertcat(ca.sqrt(k11), K[0, 1] / ca.sqrt(k11))
        pi_r = self.state("pi_rem", "Pa", "remainder of the truncated modes: amplitude",
                          nominal=1e6)
        phi_r = self.state("phi_rem", "Pa", "remainder of the truncated modes: conjugate",
                           nominal=1e6)
        self.ode(pi_r, g * (T * om) ** 2 * ca.dot(u_rem, Q) - 2.0 * alpha * pi_r - om * phi_r)
        self.ode(phi_r, om * pi_r)
        P = P + u_rem * pi_r
        # steady-state correction (App. E): exact finite DC part incl. the laminar resistance
        F_e = R * M
        rate = _J01**2 * nu / r**2
        qf_a = self.state("qf_a", "m^3/s", "valve-end flow, low-pass filtered (static "
                          "correction)", nominal=1e-3)
        qf_b = self.state("qf_b", "m^3/s", "chamber-side flow, low-pass filtered (static "
                          "correction)", nominal=1e-3)
        self.ode(qf_a, rate * (a.q - qf_a))
        self.ode(qf_b, rate * (b.q - qf_b))
        P = P + (F_e - F_m) @ ca.vertcat(qf_a, qf_b)

        self.residual("valve-end pressure of the modal model", a.p - P[0])
        self.residual("chamber pressure of the modal model", b.p - P[1])
        self.output("p_valve", "Pa", "pressure at the valve end of the line", P[0], nominal=1e7)
        self.output("p_chamber", "Pa", "pressure in the end chamber", P[1], nominal=1e7)
        self.output("f_1", "Hz", "frequency of the first line mode (lossless root)",
                    mode_root(1, c_r) / (2.0 * math.pi * T), nominal=100.0)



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
  its end (seed Appendix D), N modes whose frequencies move with the chamber volume, each with
  the frequency-dependent (Bessel) friction as a few fitted real poles, three residual modes
  for the truncated tail, and the exact static pressure distribution including the laminar
  resistance (seed Appendix E).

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
from scipy.optimize import nnls
from scipy.special import ive

from hydrodesign.core import Component, nonnegative, positive
from hydrodesign.core.component import Parameter

from .fluid import ISO_VG32
from .smooth import smooth_max0

_SRC = "PHYSICS.md §4 (assumed line)"
_J01 = 2.404825557695773  # first zero of J₀
#: residual modes: the exact modes N + 1 … N + _EXACT_TAIL, then one moment-matched mode
_EXACT_TAIL = 1

#: Σ_k 2v_{k,1}²/θ_k^(2i+2) and Σ_k 2v_{k,1}v_{k,2}/θ_k^(2i+2) over all modes, i = 0 … 3 / 0, 1,
#: as functions of c_r: (−1)^i times the Γ^(2i+1) coefficients of the Laurent series at Γ = 0 of
#: (cosh Γ + cΓ sinh Γ)/F(Γ) and 1/F(Γ), F = sinh Γ + cΓ cosh Γ (derived with sympy; checked
#: against the mode sums in tests/test_line_models.py)
_MOMENTS_11 = (
    lambda c: (3 * c**2 + 3 * c + 1) / (3 * (c + 1) ** 2),
    lambda c: (15 * c**3 + 15 * c**2 + 6 * c + 1) / (45 * (c + 1) ** 3),
    lambda c: (126 * c**4 + 147 * c**3 + 72 * c**2 + 18 * c + 2) / (945 * (c + 1) ** 4),
    lambda c: ((765 * c**5 + 1035 * c**4 + 610 * c**3 + 198 * c**2 + 36 * c + 3)
               / (14175 * (c + 1) ** 5)),
)
_MOMENTS_12 = (
    lambda c: -(3 * c + 1) / (6 * (c + 1) ** 2),
    lambda c: -(75 * c**2 + 42 * c + 7) / (360 * (c + 1) ** 3),
)


def _line_parameters() -> tuple[Parameter, ...]:
    nu = nonnegative(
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
    PARAMETERS = _line_parameters()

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


# ---- the frequency-dependent (Bessel) friction as a sum of real poles ----------------------
#: Poles σ_j of the friction fit in S = s r²/ν: one per decade from the first zero region of
#: J₂ (j₂,₁² = 26.4) up to 1e8 (the modes of D_n ≥ 1e-5 lie below S ≈ 3·10⁷).
_FRICTION_POLES = tuple(float(x) for x in np.geomspace(26.0, 1e8, 8))
#: a friction pole σ_j is kept as a state in mode k while σ_j ≤ _KEEP·y_k (y_k = kπ/D_n, the
#: mode in S); the faster ones are merged into one moment-matched pole (see ModalLine).
_KEEP = 1.5
#: friction poles below y_k/_LOW are merged into one (high-frequency moments)
_LOW = 5.0
#: the same for the residual modes (k > N), which only need their low-frequency friction
_KEEP_R, _LOW_R = 1.5, 5.0


def _z_exact(S: np.ndarray) -> np.ndarray:
    """z(S) = S·w(S)² = S·I₀(√S)/I₂(√S), the series impedance sTw² of the line divided by D_n
    (w² = 1/(1 − B) = −J₀(χ)/J₂(χ) at χ = j√S; line_exact's w), exponentially scaled."""
    x = np.sqrt(np.asarray(S, dtype=complex))
    return S * ive(0, x) / ive(2, x)


@functools.lru_cache(maxsize=1)
def friction_fit() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(σ_j, a_j) of z(S) ≈ S + 8 + Σ_j a_j·S/(S + σ_j), a_j ≥ 0 (a positive-real friction).

    The exact z(S) = S·I₀(√S)/I₂(√S) is meromorphic with simple poles at S = −j₂,ₙ² (zeros of
    J₂), z(0) = 8 (Hagen–Poiseuille), z ≈ S + 2√S at large S (boundary layer): a sum of real
    poles (Zielke's weighting function in the Laplace domain). The infinitely many poles are
    replaced by eight fixed ones, one per decade (:data:`_FRICTION_POLES`), weights a_j by
    non-negative least squares of the relative complex error on S = jΩ, Ω ∈ [1e-2, 1e8] (600
    points). Measured: |z_fit − S|/|z − S| within 4.2 % and 2.4° on Ω ∈ [1, 1e7];
    Σ a_j/σ_j = 0.336 (exact ⅓: the Poiseuille-profile inertance 4/3). Universal: fitted once.
    """
    sig = np.array(_FRICTION_POLES)
    S = 1j * np.geomspace(1e-2, 1e8, 600)
    target = _z_exact(S) - S - 8.0
    A = np.array([S / (S + sj) for sj in sig]).T / np.abs(target)[:, None]
    b = target / np.abs(target)
    a, _ = nnls(np.vstack([A.real, A.imag]), np.concatenate([b.real, b.imag]))
    return tuple(float(x) for x in sig), tuple(float(x) for x in a)


def friction_poles(y: float, low: float | None = None,
                   keep_above: float | None = None) -> list[tuple[float, float]]:
    """The (σ, a) pairs of a mode at S ≈ y (y = θ/D_n): the fitted poles σ_j ≤ _KEEP·y and, if
    any are faster, one pole merged from them that keeps their first two low-frequency moments
    Σa_j/σ_j (an inertance) and Σa_j/σ_j² (σ_e = m₁/m₂, a_e = m₁σ_e); poles slower than
    y/_LOW are merged into one that keeps their first two high-frequency moments Σa_j and
    Σa_jσ_j (σ_e = Σa_jσ_j/Σa_j)."""
    low = _LOW if low is None else low
    keep_above = _KEEP if keep_above is None else keep_above
    sig, a = friction_fit()
    pairs = [(s, w) for s, w in zip(sig, a, strict=True) if w > 0.0]
    keep = [(s, w) for s, w in pairs if y / low <= s <= keep_above * y]
    fast = [(s, w) for s, w in pairs if s > keep_above * y]
    slow = [(s, w) for s, w in pairs if s < y / low]
    if len(fast) > 0:
        m1 = sum(w / s for s, w in fast)
        m2 = sum(w / s**2 for s, w in fast)
        keep.append((m1 / m2, m1 * m1 / m2))
    if len(slow) > 0:
        a0 = sum(w for _, w in slow)
        keep.append((sum(w * s for s, w in slow) / a0, a0))
    return keep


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

    with Γ = sTw, Z_c = Z₀w, Z_cY_c = c_rΓ. F is odd in Γ with the zeros Γ = ±jθ_k,
    tan θ_k = −c_r θ_k (:func:`mode_root`), so the Mittag-Leffler expansion *in Γ* (exact for
    every Γ, the lossless residues are real) is

        H(s) = ∂[P_i; P_o]/∂[Q_a; Q_b] = (E/(V_l + V_c))·[1 1; 1 1]/s
               + Z₀·Σ_k 2 v_k v_kᵀ · Γw/(Γ² + θ_k²),   Γw = sTw² =: Z(s),

    v_k = [(−1)^k √(1 + θ_k²c_r²), 1]/√(1 + c_r + θ_k²c_r²) (each mode rank one: the 2×2
    residue has zero determinant by tan θ_k = −c_r θ_k; the k = 0 term is the total volume).
    Each mode is Z/(sTZ + θ_k²) = 1/(sT + θ_k²/Z): a capacitance T in parallel with a branch of
    series impedance Z/θ_k², i.e. an oscillator whose inertance branch carries the *full*
    frequency-dependent friction. Z = D_n·z(S), S = s r²/ν, with the universal
    z(S) = S·I₀(√S)/I₂(√S) (:func:`friction_fit`), approximated by
    z ≈ S + 8 + Σ_j a_j S/(S + σ_j). This form, unlike a sum of damped pole pairs, keeps the
    friction of every mode at every frequency (the real part of the valve-port impedance at its
    antiresonances is the line friction), and the exact dissipative poles are its roots.
    Limits: ν → 0 gives ω_k = θ_k/T; c_r → 0 kπc/L (closed far end), c_r → ∞ (k − ½)πc/L.

    States of mode k (window weight w_k, g_k = √(2w_k)·v_k): π_k, φ_k [m³/s] and one ψ_kj per
    friction pole,

        T π̇_k = g_k·Q − θ_k φ_k,   T φ̇_k = θ_k π_k − D_n(8φ_k + Σ_j a_j(φ_k − ψ_kj)),
        ψ̇_kj = (σ_j ν/r²)(φ_k − ψ_kj),   P += Z₀ g_k π_k

    (φ_k = q_k/θ_k: the skew coupling θ_k conserves π² + φ² when θ_k moves with V_c). Friction
    poles σ_j > 3·kπ/D_n (far above the mode, in S) are merged into one pole with the same two
    low-frequency moments (:func:`friction_poles`; structural, from the parameter values).

    Truncation (seed App. D/E, residual modes). Mode N + 1 is kept exactly (weight 1); the
    rest k > N + 1 is the two-node Gauss quadrature of the positive measure μ_k = 2v_{k,1}²/θ_k²
    at x_k = 1/θ_k² (moments m_i = Σ μ_k x_k^i, i = 0 … 3, matched exactly), each node a mode
    θ_j² = 1/x_j with vector u_j = θ_j·[√W_j, C_j/√W_j] (W_j the Gauss weights; C_j matches the
    first two moments of P_o/Q_a, Σ 2v_{k,1}v_{k,2}/θ_k^(2i+2), i = 0, 1). The moments of all
    modes are closed forms in c_r (:data:`_MOMENTS_11`, :data:`_MOMENTS_12`; e.g.
    Σ_k 2v_kv_kᵀ/θ_k² = M/(1 + c_r)², M = [[⅓ + c_r + c_r², −(⅙ + c_r/2)], [−(⅙ + c_r/2), ⅓]]);
    the kept modes (with their window weight w_k) are subtracted, so the window's missing
    residue (1 − w_k) goes into the residual modes. Why Gauss: near the N-th mode the
    valve-port impedance has antiresonances of quality ~1/ζ (ζ ≈ 10⁻³ at D_n = 10⁻⁴), so the
    reactive tail must be right to ~10⁻³ there, which one moment-matched mode is not (up to
    2.4 dB / 21° off at N = 8, D_n = 10⁻⁴, against 0.3 dB / 1.6° with the Gauss modes).

    Friction per mode (structural, from the parameter values): y_k = kπ/D_n (the mode in S);
    the fitted poles σ_j ∈ [y_k/5, 1.5·y_k] are kept; faster ones are merged into one pole with
    their two low-frequency moments (an inertance and its correction), slower ones into one
    with their two high-frequency moments Σa_j, Σa_jσ_j (:func:`friction_poles`). This costs
    ≈ 3 friction states per mode.

    Steady state (seed App. E). At s = 0, Z = 8D_n and each mode gives 8D_n·2w_kv_kv_kᵀ/θ_k²,
    so the modes sum to R·M/(1 + c_r)² (R = Z₀·8D_n = 8μL/(πr⁴), Hagen–Poiseuille) — exact for
    any N and window — except the (2,2) entry the rank-one residual modes miss,
    d = Σ_{k>N+1} 2v_{k,2}²/θ_k² − Σ_j C_j²/W_j, added as R·d·q_f with q_f the chamber-side
    flow low-passed at j₀₁²ν/r² (one state, no feedthrough). Then P_i − P_o = R·Q for a steady
    through-flow.

    States: p_0; per mode (N kept, 1 exact and 2 Gauss residual) π, φ and its friction states;
    q_f. Measured (tests/test_line_models.py line, V_c = 1.1 L): 23–27 states for N = 2, 33–37
    for N = 4, 53–57 for N = 8 (D_n = 10⁻¹ … 10⁻⁴); both FRFs within 0.5 dB and 4.1° of the
    exact Bessel model up to the N-th mode. Validity: the friction fit is for D_n ≥ 1e-5 (S of
    the modes ≤ 1e7); the chamber oil has the line's E; small amplitude, laminar flow, rigid
    line; the modes follow V_c quasi-statically. A lossless line (ν = 0, D_n = 0; structural,
    from the parameter value) has undamped modes ω_k = θ_k/T and neither friction states nor
    q_f. Simulation cost: the far Gauss node lies near
    3·ω_N and is lightly damped (ζ ≈ 0.01); in the default model CVODES slows down sharply for
    N ≥ 9 (benchmarks/bench_lines.py), so use the smallest N for the band.
    """

    KIND = "line-modal"
    PARAMETERS = _line_parameters()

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

    def _mode(self, tag: str, what: str, theta, g_in, g_out, Q, k_nominal: float,
              T, D_n, rate, residual: bool = False):
        """One Γ-form mode (see the class docstring); returns its pressure contribution."""
        pi_k = self.state(f"pi_{tag}", "m^3/s", f"{what}: capacitive amplitude", nominal=1e-3)
        phi_k = self.state(f"phi_{tag}", "m^3/s", f"{what}: inertive amplitude (branch flow "
                           "/ θ)", nominal=1e-3)
        fric = 8.0 * phi_k
        poles = []
        if self._dn_nominal > 0.0:  # a lossless line (ν = 0) has no friction memory
            y = k_nominal * math.pi / self._dn_nominal
            poles = friction_poles(y, *((_LOW_R, _KEEP_R) if residual else ()))
        for j, (sig, a_j) in enumerate(poles):
            psi = self.state(f"psi_{tag}_{j}", "m^3/s", f"{what}: friction memory {j} "
                             f"(pole S = {sig:.3g})", nominal=1e-3)
            self.ode(psi, sig * rate * (phi_k - psi))
            fric = fric + a_j * (phi_k - psi)
        self.ode(pi_k, (ca.dot(g_in, Q) - theta * phi_k) / T)
        self.ode(phi_k, (theta * pi_k - D_n * fric) / T)
        return g_out * pi_k

    def build(self) -> None:
        self._dn_nominal = self.dissipation_number()
        N = self.modes
        E = self.par("E")
        _A_l, V_l, _c, T, R, r = _geometry(self)
        nu = self.par("nu")
        D_n = nu * T / r**2
        rate = nu / r**2
        Z0 = E / V_l * T
        a = self.port("a", "valve end of the line", p_nominal=1e7, q_nominal=1e-3)
        b = self.port("b", "piston side of the end chamber", p_nominal=1e7, q_nominal=1e-3)
        V_c = self.input("V_c", "m^3", "chamber volume at the line end (actuator V_1 or V_2)",
                         nominal=1e-3, default=1e-3)
        Q = ca.vertcat(a.q, b.q)
        c_r = V_c / V_l

        p0 = self.state("p_0", "Pa", "mean pressure of line and chamber (k = 0 term)",
                        nominal=1e7, start=1e7)
        self.ode(p0, E / (V_l + V_c) * (a.q + b.q))
        P = ca.vertcat(p0, p0)
        # tail moments Σ_k 2v_kv_kᵀ/θ_k^(2i+2): closed forms (all k) minus the kept modes
        m11 = [q(c_r) for q in _MOMENTS_11]
        m12 = [q(c_r) for q in _MOMENTS_12]
        k22 = 1.0 / (3.0 * (1.0 + c_r) ** 2)
        weights = window_weights(self.window, N) + [1.0] * _EXACT_TAIL
        for k, wk in enumerate(weights, start=1):
            theta = mode_root(k, c_r)
            tc = theta * c_r
            v = ca.vertcat((-1.0) ** k * ca.sqrt(1.0 + tc**2), 1.0) / ca.sqrt(1.0 + c_r + tc**2)
            g = math.sqrt(2.0 * wk) * v
            what = f"mode {k}" if k <= N else f"residual mode {k}"
            P = P + Z0 * self._mode(str(k), what, theta, g, g, Q, k, T, D_n, rate,
                                    residual=k > N)
            x = 1.0 / theta**2
            for i in range(4):
                m11[i] = m11[i] - 2.0 * wk * v[0] ** 2 * x ** (i + 1)
            for i in range(2):
                m12[i] = m12[i] - 2.0 * wk * v[0] * v[1] * x ** (i + 1)
            k22 = k22 - 2.0 * wk * v[1] ** 2 * x
        # the rest: two-node Gauss quadrature of the (positive) tail measure μ_k = 2v_{k,1}²/θ_k²
        # at x_k = 1/θ_k² (matches m0 … m3 of P_i/Q_a and, by the node weights c, m0, m1 of
        # P_o/Q_a); nodes = roots of x² + βx + γ orthogonal to 1, x under μ
        m0, m1, m2, m3 = m11
        det = m1 * m1 - m0 * m2  # < 0 for a measure with more than one point (Cauchy–Schwarz)
        beta = (m0 * m3 - m1 * m2) / det
        gamma = (m2 * m2 - m1 * m3) / det
        root = ca.sqrt(smooth_max0(beta * beta - 4.0 * gamma, 1e-30))
        nodes = ((-beta + root) / 2.0, (-beta - root) / 2.0)
        w1 = (m1 - m0 * nodes[1]) / (nodes[0] - nodes[1])
        c1 = (m12[1] - m12[0] * nodes[1]) / (nodes[0] - nodes[1])
        rest = N + _EXACT_TAIL
        for j, (xj, wj, cj) in enumerate(zip(nodes, (w1, m0 - w1), (c1, m12[0] - c1),
                                             strict=True)):
            theta_r = 1.0 / ca.sqrt(xj)
            u = theta_r * ca.vertcat(ca.sqrt(wj), cj / ca.sqrt(wj))
            P = P + Z0 * self._mode(f"rem{j + 1}", f"residual of the modes beyond {rest} "
                                    f"(Gauss node {j + 1})", theta_r, u, u, Q,
                                    rest + 1 + 2 * j, T, D_n, rate, residual=True)
            k22 = k22 - cj * cj / wj
        # static correction of the (2,2) entry the rank-one residual modes miss (App. E); it is
        # R times a flow, so a lossless line (R = 0) has none
        if self._dn_nominal > 0.0:
            qf_b = self.state("qf_b", "m^3/s", "chamber-side flow, low-pass filtered (static "
                              "correction)", nominal=1e-3)
            self.ode(qf_b, _J01**2 * rate * (b.q - qf_b))
            P = P + ca.vertcat(0.0, R * k22 * qf_b)

        self.residual("valve-end pressure of the modal model", a.p - P[0])
        self.residual("chamber pressure of the modal model", b.p - P[1])
        self.output("p_valve", "Pa", "pressure at the valve end of the line", P[0], nominal=1e7)
        self.output("p_chamber", "Pa", "pressure in the end chamber", P[1], nominal=1e7)
        self.output("f_1", "Hz", "frequency of the first line mode (lossless root)",
                    mode_root(1, c_r) / (2.0 * math.pi * T), nominal=100.0)

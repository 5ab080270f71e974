"""Exact four-pole (transfer-matrix) model of a hydraulic transmission line, frequency domain only.

Source: ``../shared/PHYSICS.md`` §4; J. S. Stecki & D. C. Davis, "Fluid transmission lines –
distributed parameter models", Proc. IMechE 200 (1986); A. F. d'Souza & R. Oldenburger,
"Dynamic response of fluid lines", J. Basic Eng. 86 (1964) 589–598 (after N. B. Nichols, 1962).

A line of length L and inner radius r (area A_l = πr²) between the port i (valve) and the
port o (chamber), Laplace variable s, pressures P and volume flows Q (Q in the direction i → o):

    [P_i; Q_i] = [[cosh Γ, Z_c sinh Γ], [sinh Γ / Z_c, cosh Γ]] · [P_o; Q_o],

    Z₀ = ρc/A_l,  T = L/c,  c = √(E/ρ).

Every model here is written as Γ = sT·w(s), Z_c = Z₀·w(s) with

- ``"lossless"``:     w = 1;
- ``"linear"``:       w = √((s + 8ν/r²)/s)             (Γ = T√(s(s + 8ν/r²)));
- ``"dissipative"``:  w = 1/√(1 − B),  B = 2J₁(χ)/(χ J₀(χ)),  χ = j√(s r²/ν)
  (laminar flow with frequency-dependent friction; Nichols / d'Souza–Oldenburger).

Branches. B is an even function of χ (J₁(χ)/χ and J₀(χ) are even), so the branch of √(s r²/ν)
does not matter. The same w is used in Γ and Z_c; flipping its sign flips both Γ and Z_c, which
leaves cosh Γ, Z_c sinh Γ and sinh Γ / Z_c unchanged, so the four-pole is branch-free. The
principal root is taken (Re w ≥ 0), which gives Re Γ ≥ 0 on the imaginary axis (waves decay in
their direction of travel); the ratio functions use e^{−2Γ} and need this.

Overflow. For s = jω, Im χ = √(ωr²/(2ν)) grows without bound and J₀, J₁ overflow; the ratio is
computed with the exponentially scaled Bessel functions ``scipy.special.jve`` (the scale factor
e^{−|Im χ|} cancels). Where even those fail (|χ| ≳ 1e5 or non-finite) the large-|χ| asymptotic
form J₁/J₀ → j (Im χ > 0, valid to O(1/χ)) with its next Hankel term is used:
B ≈ (2/χ)·j·(1 − j/(2χ)) = 2j/χ + 1/χ², i.e. B ≈ 2√(ν/s)/r − ν/(s r²).

Limits (derived; checked in ``tests/test_line_exact.py``):

- low frequency, B = 1 + χ²/8 + χ⁴/48 + …, so 1 − B = (s r²/8ν)(1 − s r²/6ν + …) and
  w² = 1/(1 − B) = 8ν/(s r²) + 4/3 + O(s): the linear-friction model (w² = 8ν/(s r²) + 1) with
  the inertance raised by the Poiseuille-profile factor 4/3;
- high frequency / ν → 0: B ≈ 2√(ν/s)/r → 0, the lossless line;
- static: a11, a22 → 1, a21 → 0 and the open-end input impedance a12/a22 = Z_c tanh Γ → Z₀·T·8ν/r²
  = 8μL/(πr⁴), the laminar (Hagen–Poiseuille) resistance, for both friction models.

Frequency domain only: no time-domain simulation, no CasADi symbols (numpy arrays of complex s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import jve

MODELS = ("lossless", "linear", "dissipative")

_CHI_ASYMPTOTIC = 1e5  # |χ| above which the asymptotic form of J₁/J₀ is used


@dataclass(frozen=True)
class LineGeometry:
    """A hydraulic line: length L [m], inner diameter d [m], fluid density ρ [kg/m³], effective
    bulk modulus E [Pa], kinematic viscosity ν [m²/s]. SI values only."""

    length: float
    inner_diameter: float
    density: float = 870.0
    bulk_modulus: float = 1.4e9
    kinematic_viscosity: float = 3.0e-5

    def __post_init__(self) -> None:
        for name in ("length", "inner_diameter", "density", "bulk_modulus"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LineGeometry.{name} must be > 0, got {getattr(self, name)}")
        if not self.kinematic_viscosity >= 0:
            raise ValueError("LineGeometry.kinematic_viscosity must be >= 0")

    @property
    def radius(self) -> float:
        """Inner radius r = d/2 [m]."""
        return 0.5 * self.inner_diameter

    @property
    def area(self) -> float:
        """Flow area A_l = πr² [m²]."""
        return math.pi * self.radius**2

    @property
    def volume(self) -> float:
        """Line volume V_line = A_l·L [m³]."""
        return self.area * self.length

    @property
    def c(self) -> float:
        """Speed of sound c = √(E/ρ) [m/s]."""
        return math.sqrt(self.bulk_modulus / self.density)

    @property
    def Z0(self) -> float:
        """Characteristic impedance of the lossless line Z₀ = ρc/A_l [Pa·s/m³]."""
        return self.density * self.c / self.area

    @property
    def T(self) -> float:
        """Wave travel time T = L/c [s]."""
        return self.length / self.c

    @property
    def dissipation_number(self) -> float:
        """Dissipation number D_n = νL/(c r²) [-]."""
        return self.kinematic_viscosity * self.length / (self.c * self.radius**2)

    @property
    def D_n(self) -> float:
        """Alias of :attr:`dissipation_number`."""
        return self.dissipation_number

    @property
    def laminar_resistance(self) -> float:
        """Hagen–Poiseuille resistance 8μL/(πr⁴) = 8ρνL/(πr⁴) [Pa·s/m³]."""
        return (
            8.0 * self.density * self.kinematic_viscosity * self.length / (math.pi * self.radius**4)
        )


def bessel_ratio_B(chi: np.ndarray) -> np.ndarray:
    """B = 2J₁(χ)/(χ J₀(χ)) for complex χ, overflow-safe.

    Uses the scaled ``jve`` (the factors e^{−|Im χ|} cancel in the ratio); for |χ| above
    ``_CHI_ASYMPTOTIC`` or where ``jve`` is not finite, the asymptotic expansion
    J₁(z)/J₀(z) ≈ ± j·(1 + (∓ j)/(2z)) for Im z → ±∞ (from the Hankel expansions), and for
    |χ| < 1e-4 the series B = 1 + χ²/8 + χ⁴/48.
    """
    chi = np.asarray(chi, dtype=complex)
    out = np.empty_like(chi)
    small = np.abs(chi) < 1e-4
    big = np.abs(chi) > _CHI_ASYMPTOTIC
    mid = ~(small | big)
    y = chi[small] ** 2
    out[small] = 1.0 + y / 8.0 + y * y / 48.0
    with np.errstate(all="ignore"):
        z = chi[mid]
        out[mid] = 2.0 * jve(1, z) / (z * jve(0, z))
    bad = big | (mid & ~np.isfinite(out))
    if np.any(bad):
        z = chi[bad]
        sgn = np.where(z.imag >= 0, 1.0, -1.0)
        # H^(1)/H^(2) asymptotics: J1/J0 = sgn·j·(1 − sgn·j/(2z) + O(z⁻²))
        ratio = sgn * 1j * (1.0 - sgn * 1j / (2.0 * z))
        out[bad] = 2.0 * ratio / z
    return out


def _w(geom: LineGeometry, s: np.ndarray, model: str) -> np.ndarray:
    """The factor w(s) of Γ = sT·w and Z_c = Z₀·w (principal root, Re w ≥ 0)."""
    if model == "lossless":
        return np.ones_like(s)
    nu, r = geom.kinematic_viscosity, geom.radius
    if model == "linear":
        return np.sqrt((s + 8.0 * nu / r**2) / s)
    if model == "dissipative":
        if nu == 0.0:
            return np.ones_like(s)
        chi = 1j * np.sqrt(s * r**2 / nu)
        return 1.0 / np.sqrt(1.0 - bessel_ratio_B(chi))
    raise ValueError(f"unknown line model {model!r}; choose one of {MODELS}")


def propagation(geom: LineGeometry, s, model: str = "dissipative"):
    """(Γ(s), Z_c(s)) of the line for the friction model ``model``; s complex, nonzero."""
    s = np.asarray(s, dtype=complex)
    if np.any(s == 0):
        raise ValueError("s = 0 is singular for the friction models; use a small |s| instead")
    w = _w(geom, s, model)
    return s * geom.T * w, geom.Z0 * w


def four_pole(geom: LineGeometry, s, model: str = "dissipative"):
    """Four-pole entries (a11, a12, a21, a22) = (cosh Γ, Z_c sinh Γ, sinh Γ / Z_c, cosh Γ) with
    [P_i; Q_i] = [[a11, a12], [a21, a22]]·[P_o; Q_o] (PHYSICS.md §4).

    The determinant is a11·a22 − a12·a21 = cosh²Γ − sinh²Γ = 1 (reciprocity). The entries grow
    like e^{Re Γ}; for very long lines at very high frequency prefer the ratio functions below.
    """
    gam, zc = propagation(geom, s, model)
    ch, sh = np.cosh(gam), np.sinh(gam)
    return ch, zc * sh, sh / zc, ch.copy()


def _tanh_sech(gam: np.ndarray):
    """tanh Γ and sech Γ via e^{−2Γ}, stable for Re Γ ≥ 0 (large Re Γ cannot overflow)."""
    e2 = np.exp(-2.0 * gam)
    return (1.0 - e2) / (1.0 + e2), 2.0 * np.exp(-gam) / (1.0 + e2)


def impedance_closed_end(geom: LineGeometry, s, model: str = "dissipative"):
    """Input impedance P_i/Q_i of the line with the far end closed (Q_o = 0):
    a11/a21 = Z_c coth Γ. Lossless: poles at s = ±jkπc/L (sinh Γ = 0) including the capacitance
    term E/(V_line s) at k = 0; Z₀ coth(sT) = (E/V_line)[1/s + Σ_k 2s/(s² + ω_k²)]."""
    gam, zc = propagation(geom, s, model)
    th, _ = _tanh_sech(gam)
    return zc / th


def impedance_open_end(geom: LineGeometry, s, model: str = "dissipative"):
    """Input impedance P_i/Q_i with the far end at constant pressure (P_o = 0):
    a12/a22 = Z_c tanh Γ; its static limit is the laminar resistance 8μL/(πr⁴)."""
    gam, zc = propagation(geom, s, model)
    th, _ = _tanh_sech(gam)
    return zc * th


def chamber_terminated(geom: LineGeometry, s, model: str, V_c: float):
    """Line fed by a flow source Q_i at port i, ending in a chamber of volume V_c (piston
    blocked): Q_o = (s V_c/E)·P_o = Y_c P_o. Then P_i = (a11 + a12 Y_c) P_o and
    Q_i = (a21 + a22 Y_c) P_o, so

        P_o/Q_i = 1/(sinh Γ / Z_c + Y_c cosh Γ) = sech Γ / (tanh Γ / Z_c + Y_c),
        P_i/Q_i = (1 + Z_c Y_c tanh Γ) / (tanh Γ / Z_c + Y_c).

    Returns (P_o/Q_i, P_i/Q_i) arrays. The chamber uses the line's bulk modulus E. This is the
    valve → line → actuator-chamber case of PHYSICS.md §4 (impedance form: flow in, pressure out).
    """
    if not V_c >= 0:
        raise ValueError("V_c must be >= 0")
    s = np.asarray(s, dtype=complex)
    gam, zc = propagation(geom, s, model)
    th, sech = _tanh_sech(gam)
    yc = s * V_c / geom.bulk_modulus
    den = th / zc + yc
    return sech / den, (1.0 + zc * yc * th) / den

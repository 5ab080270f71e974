"""Hydraulic fluid properties and the effective bulk modulus of oil with entrained air.

Source: ``../shared/PHYSICS.md`` §1 (ISO VG32 mineral oil at 40 °C; E of 1.0–1.6 GPa for hard
tubes; entrained air gives a pressure-dependent E). All values SI; pressures *absolute* (the gas
law needs them so; the tank is at about 1e5 Pa).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from .smooth import smooth_max0

Expr = ca.SX | ca.MX | ca.DM | float


@dataclass(frozen=True)
class Fluid:
    """A hydraulic fluid: density ρ [kg/m³], bulk modulus E [Pa], kinematic viscosity ν [m²/s].

    Defaults: ISO VG32 mineral oil at 40 °C (PHYSICS.md §1): ρ = 870 kg/m³, ν = 3·10⁻⁵ m²/s
    (≈ 32 cSt), E = 1.4 GPa (an effective value for hard tubes).
    """

    density: float = 870.0
    bulk_modulus: float = 1.4e9
    kinematic_viscosity: float = 3.0e-5

    def __post_init__(self) -> None:
        for name in ("density", "bulk_modulus", "kinematic_viscosity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Fluid.{name} must be a positive finite number, got {value}")

    @property
    def dynamic_viscosity(self) -> float:
        """μ = ρν [Pa·s]."""
        return self.density * self.kinematic_viscosity

    @property
    def speed_of_sound(self) -> float:
        """c = √(E/ρ) [m/s] (PHYSICS.md §1; the wave speed of a rigid-walled line)."""
        return math.sqrt(self.bulk_modulus / self.density)


ISO_VG32 = Fluid()
"""The default fluid of hydrodesign (PHYSICS.md §1)."""


def effective_bulk_modulus(p: Expr, E_oil: Expr, alpha0: Expr, p0: Expr, n: Expr = 1.0,
                           p_min: Expr = 1e3) -> Expr:
    """Effective bulk modulus E_eff(p) [Pa] of oil carrying free (undissolved) air.

    Model (PHYSICS.md §1, derived here). A sample of volume V₀ at the reference pressure ``p0``
    holds the air volume fraction ``alpha0``. With a constant oil bulk modulus (dp = −E dV/V,
    so V_oil = (1 − α₀)V₀·e^{−(p−p₀)/E}) and a fixed mass of air obeying p·V_air^n = const
    (``n`` = 1 isothermal, the default; 1.4 isentropic), V_air = α₀V₀·(p₀/p)^{1/n}. Then
    E_eff = −V dp/dV with V = V_oil + V_air gives the exact form

        E_eff(p) = [(1−α₀)e + α₀(p₀/p)^{1/n}] / [(1−α₀)e/E + α₀(p₀/p)^{1/n}/(n p)],
        e = exp(−(p − p₀)/E).

    Limits: E_eff → E as p → ∞; E_eff(p₀) = 1/((1−α₀)/E + α₀/(n p₀)); E_eff → n·p as p → 0
    (pure gas). PHYSICS.md's 1/E_eff = 1/E + (α₀p₀/p²)/(1 − α₀ + α₀p₀/p) is this form with
    e = 1 (oil volume change neglected in the mixture volume) and n = 1.

    Assumptions: the air neither dissolves nor comes out of solution (Henry's law ignored), it is
    finely dispersed (same pressure as the oil), and its temperature follows the polytropic law.

    Guard at p → 0 and below (a chamber may be sucked empty in simulation): the formula uses the
    smoothed absolute pressure p_g = p_min + smooth_max0(p − p_min, p_min) ≥ p_min, so E_eff stays
    finite and > 0 for any p (about n·p_min, i.e. tiny, when p ≤ 0, which slows a further pressure
    fall, like cavitation does). The relative error of p_g is below (p_min/p)²/4, i.e. 2.5·10⁻⁵ at
    p = 1e5 Pa for the default p_min = 1e3 Pa.

    Works on CasADi expressions and on plain floats.
    """
    pg = p_min + smooth_max0(p - p_min, p_min)
    e = ca.exp(-(pg - p0) / E_oil)
    air = alpha0 * (p0 / pg) ** (1.0 / n)
    oil = (1.0 - alpha0) * e
    return (oil + air) / (oil / E_oil + air / (n * pg))

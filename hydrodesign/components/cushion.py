"""Hydraulic end-of-stroke cushions: peg-in-hole (PIH) and closing drain holes (CDH).

PHYSICS.md §7 (the seed copy lacks its Chapter 5). A cushion sits in the outflow path of the
actuator chamber at one stroke end: the chamber oil (the *trapped volume*, the actuator's
chamber at that end with the cushion dead volume as ``V_10``/``V_20``) leaves through the cushion
restriction into the port volume ``V_d`` (the port, the manifold and the line up to the valve),
then through the valve to tank. The restriction depends on the penetration ξ of the piston into
the cushion zone of length ``s_c`` (ξ = x − (s − s_c) at end 2, ξ = s_c − x at end 1), fed in by
the signal input ``x`` (connect ``actuator.x`` to ``cushion.x``). The actuator's own stiff end
stop stays in place as the metal contact behind the cushion.

**PIH** (:func:`pih_flow`): the peg on the piston, diameter d(ξ) at the bore edge (piecewise
linear between knots at ξ_k = k·s_c/(n−1), preceded by a nose chamfer from d = 0 at ξ = −l_ch),
enters a bore of diameter D with a cylindrical land of length l. The annular gap h = (D − d)/2
has the area A = π/4·(D² − d²) and, in series, a turbulent edge loss and a laminar land
(PHYSICS.md §7):

    Δp = R_lam Q + ρ Q|Q| / (2 C_d² A²),   R_lam = 12 μ l / (π d_m h³ (1 + 1.5 ε²)),

d_m = (D + d)/2, ε the relative eccentricity; the explicit root
Q = 2Δp / (R_lam + √(R_lam² + 2ρ|Δp|/(C_d² A²))) (cancellation-free, as the overlapped spool
land of ``valve/ports.py``) is the turbulent orifice for a wide gap and the laminar gap for a
narrow one, so the geometry dictates the regime. |Δp| is smoothed by
:func:`~hydrodesign.components.smooth.smooth_abs` over ``dp_t``; the knots of d(ξ) are rounded
by :func:`~hydrodesign.components.smooth.smooth_max0` over ``W_KNOT`` (50 µm: the diameter is
off by at most w·|Δslope|/2 at a knot and by w²|Δslope|/(4|ξ − ξ_k|) away from it: 0.04 µm
100 mm from the chamfer), the gap by smooth_max0 over 1 µm.

**CDH** (:func:`cdh_open_area`): n holes of diameter d_k centred at ξ = y_k in the cylinder
wall, covered by the piston edge; a hole whose centre the edge has passed by e is open over the
circular segment A(e) = r² acos(e/r) − e√(r² − e²) (|e| < r; πr² before, 0 after), plus a fixed
final throttle A_thr so the end is still reached slowly, plus the main port (diameter
``port``, centred at ξ = −port/2): the chamber's outlet that the piston edge covers just before
the drain holes, so the full-speed run is not throttled by the holes. Flow: turbulent orifice
:func:`~hydrodesign.components.smooth.orifice_flow`. Smoothing: e/r is clamped to [−1, 1] by
smooth_max0 over 0.02 (the segment area is C¹ in e, so this rounds only the onset and the end
of the covering, by < 0.3 % of πr²), and √(1 − u²) is kept positive by smooth_max0 over 10⁻⁴.

Assumptions: rigid peg, bore and wall; the cushion pressure acts on the whole piston area of
that chamber; quasi-steady restriction flow (no fluid inertia in the gap or holes); isothermal
oil with constant bulk modulus in V_d.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from hydrodesign.core import Component, nonnegative, positive
from hydrodesign.core.component import Parameter

from .fluid import ISO_VG32
from .smooth import orifice_flow, smooth_abs, smooth_max0

Expr = ca.SX | ca.MX | float

#: knot rounding width of the peg profile [m] and the gap floor width [m]
W_KNOT = 5e-5
H_FLOOR = 1e-6


def penetration(x: Expr, end: int, stroke: Expr, length: Expr) -> Expr:
    """Penetration ξ of the piston into the cushion zone of length ``length`` at ``end``."""
    return x - (stroke - length) if end == 2 else length - x


def _ramps(xi: Expr, knots: Sequence[Expr], values: Sequence[Expr], w: float) -> Expr:
    """Piecewise-linear interpolation through (knots, values), constant outside, with the kinks
    rounded by smooth_max0 over ``w``."""
    out = values[0]
    slope_prev = 0.0
    for k in range(len(knots) - 1):
        slope = (values[k + 1] - values[k]) / (knots[k + 1] - knots[k])
        out = out + (slope - slope_prev) * smooth_max0(xi - knots[k], w)
        slope_prev = slope
    return out - slope_prev * smooth_max0(xi - knots[-1], w)


def peg_diameter(xi: Expr, diameters: Sequence[Expr], length: Expr, chamfer: Expr) -> Expr:
    """Peg diameter d(ξ) at the bore edge: knots ξ_k = k·length/(n−1) with ``diameters``,
    a nose chamfer from 0 at ξ = −chamfer to d_0 at ξ = 0, constant beyond the last knot."""
    n = len(diameters)
    knots = [-chamfer] + [length * k / (n - 1) for k in range(n)]
    return _ramps(xi, knots, [0.0, *diameters], W_KNOT)


def pih_flow(xi: Expr, dp: Expr, diameters: Sequence[Expr], bore: Expr, length: Expr,
             chamfer: Expr, land: Expr, ecc: Expr, cd: Expr, rho: Expr, mu: Expr,
             dp_t: Expr) -> Expr:
    """Flow [m³/s] through the PIH gap at penetration ξ under Δp (module docstring)."""
    d = peg_diameter(xi, diameters, length, chamfer)
    h = smooth_max0(0.5 * (bore - d), H_FLOOR)
    d_m = bore - h
    area = math.pi * d_m * h
    r_lam = 12.0 * mu * land / (math.pi * d_m * h**3 * (1.0 + 1.5 * ecc**2))
    k_turb = 2.0 * rho / (cd * area) ** 2
    return 2.0 * dp / (r_lam + ca.sqrt(r_lam**2 + k_turb * smooth_abs(dp, dp_t)))


def segment_fraction(e_over_r: Expr) -> Expr:
    """Open fraction of a round hole whose centre the covering edge has passed by e (in units
    of r): (acos u − u√(1 − u²))/π, smoothed at u = ±1 (module docstring)."""
    u = e_over_r - smooth_max0(e_over_r - 1.0, 0.02) + smooth_max0(-1.0 - e_over_r, 0.02)
    s = ca.sqrt(smooth_max0(1.0 - u * u, 1e-4))
    return (ca.atan2(s, u) - u * s) / math.pi


def cdh_open_area(xi: Expr, positions: Sequence[Expr], diameters: Sequence[Expr],
                  throttle: Expr) -> Expr:
    """Open drain area [m²] at penetration ξ: the uncovered segments of all holes plus the
    final throttle."""
    area = throttle
    for y, d in zip(positions, diameters, strict=True):
        r = 0.5 * d
        area = area + math.pi * r * r * segment_fraction((xi - y) / r)
    return area


@dataclass(frozen=True)
class PegGeometry:
    """PIH geometry (SI): peg diameters at equally spaced knots over the cushion length."""

    length: float
    bore: float
    diameters: tuple[float, ...]
    chamfer: float = 5e-3
    land: float = 5e-3
    eccentricity: float = 0.0

    kind = "pih"

    def describe(self) -> dict:
        return {"type": "pih", "length": self.length, "bore": self.bore,
                "peg_diameters": list(self.diameters), "chamfer": self.chamfer,
                "land": self.land, "eccentricity": self.eccentricity}


@dataclass(frozen=True)
class HoleGeometry:
    """CDH geometry (SI): hole centre positions along ξ, diameters and the final throttle."""

    length: float
    positions: tuple[float, ...]
    diameters: tuple[float, ...]
    throttle: float
    port: float = 0.02

    kind = "cdh"

    def describe(self) -> dict:
        return {"type": "cdh", "length": self.length, "hole_positions": list(self.positions),
                "hole_diameters": list(self.diameters), "throttle_area": self.throttle,
                "port_diameter": self.port}


_FLUID: tuple[Parameter, ...] = (
    positive("Cd", "1", 0.7, "discharge coefficient of the gap edge / holes",
             source="assumed (sharp edge)"),
    positive("rho", "kg/m^3", ISO_VG32.density, "oil density", source="PHYSICS.md §1"),
    positive("mu", "Pa*s", ISO_VG32.density * ISO_VG32.kinematic_viscosity,
             "dynamic viscosity", source="PHYSICS.md §1"),
    positive("E", "Pa", ISO_VG32.bulk_modulus, "bulk modulus of the oil in V_d",
             source="PHYSICS.md §1"),
    positive("V_d", "m^3", 3.8e-4, "port volume between cushion and valve (port, manifold, "
             "line)", source="assumed: default model's dead volume less the cushion's"),
    positive("stroke", "m", 1.15, "actuator stroke s", source="PHYSICS.md §3"),
    positive("dp_t", "Pa", 1e4, "laminar transition pressure of the smoothing",
             source="assumed (numerical)"),
)


class _Cushion(Component):
    """Common structure: ports a (trapped chamber) and b (to the valve), input x, state p_d."""

    geometry: PegGeometry | HoleGeometry

    def __init__(self, name: str, geometry: PegGeometry | HoleGeometry, end: int = 2,
                 effects: dict[str, bool] | None = None, **params: float):
        if end not in (1, 2):
            raise ValueError(f"cushion '{name}': end must be 1 or 2, got {end}")
        self.geometry = geometry
        self.end = end
        super().__init__(name, effects, **params)

    def restriction_flow(self, xi: Expr, dp: Expr) -> Expr:  # pragma: no cover - abstract
        raise NotImplementedError

    def build(self) -> None:
        p_d = self.state("p_d", "Pa", "port pressure behind the cushion", nominal=1e7,
                         start=1e6)
        a = self.port("a", "trapped cushion chamber (actuator side)", p_nominal=1e7,
                      q_nominal=1e-3, p_start=1e6)
        b = self.port("b", "valve side", p_nominal=1e7, q_nominal=1e-3, p_start=1e6)
        x = self.input("x", "m", "piston position (connect actuator.x)", nominal=1.0,
                       default=0.5 * self.values["stroke"])
        xi = penetration(x, self.end, self.par("stroke"), self.geometry.length)
        q = self.restriction_flow(xi, a.p - p_d)
        self.ode(p_d, self.par("E") / self.par("V_d") * (q + b.q))
        self.residual("cushion restriction flow", a.q - q)
        self.residual("port pressure", b.p - p_d)
        self.output("xi", "m", "penetration into the cushion", xi, nominal=0.1)
        self.output("q", "m^3/s", "flow through the cushion restriction", q, nominal=1e-3)
        self.output("dp", "Pa", "pressure drop over the cushion restriction", a.p - p_d,
                    nominal=1e7)


class PegInHoleCushion(_Cushion):
    """Peg-in-hole cushion (module docstring); the peg diameters are the parameters d_0 …
    d_{n−1} (build the class for n knots with :meth:`with_knots`)."""

    KIND = "cushion-pih"
    PARAMETERS: tuple[Parameter, ...] = _FLUID

    @classmethod
    def with_knots(cls, n: int) -> type[PegInHoleCushion]:
        pars = tuple(positive(f"d_{k}", "m", 0.02, f"peg diameter at knot {k}",
                              source="design") for k in range(n))
        return type(f"PegInHoleCushion{n}", (cls,), {"PARAMETERS": _FLUID + pars})

    @classmethod
    def of(cls, name: str, geometry: PegGeometry, end: int = 2, **params: float
           ) -> PegInHoleCushion:
        n = len(geometry.diameters)
        d = {f"d_{k}": v for k, v in enumerate(geometry.diameters)}
        return cls.with_knots(n)(name, geometry, end, **d, **params)

    def restriction_flow(self, xi: Expr, dp: Expr) -> Expr:
        g = self.geometry
        ds = [self.par(f"d_{k}") for k in range(len(g.diameters))]
        return pih_flow(xi, dp, ds, g.bore, g.length, g.chamfer, g.land, g.eccentricity,
                        self.par("Cd"), self.par("rho"), self.par("mu"), self.par("dp_t"))


class DrainHoleCushion(_Cushion):
    """Closing-drain-hole cushion (module docstring); hole positions y_k, diameters dh_k and
    the throttle area are parameters (class for n holes by :meth:`with_holes`)."""

    KIND = "cushion-cdh"
    PARAMETERS: tuple[Parameter, ...] = _FLUID

    @classmethod
    def with_holes(cls, n: int) -> type[DrainHoleCushion]:
        pars: tuple[Parameter, ...] = ()
        for k in range(n):
            pars += (Parameter(f"y_{k}", "m", 0.01 * k, f"centre of hole {k} along ξ",
                               source="design"),
                     positive(f"dh_{k}", "m", 0.005, f"diameter of hole {k}", source="design"))
        pars += (nonnegative("A_thr", "m^2", 1e-7, "final throttle area", source="design"),)
        return type(f"DrainHoleCushion{n}", (cls,), {"PARAMETERS": _FLUID + pars})

    @classmethod
    def of(cls, name: str, geometry: HoleGeometry, end: int = 2, **params: float
           ) -> DrainHoleCushion:
        n = len(geometry.diameters)
        vals = {f"y_{k}": y for k, y in enumerate(geometry.positions)}
        vals.update({f"dh_{k}": d for k, d in enumerate(geometry.diameters)})
        return cls.with_holes(n)(name, geometry, end, **vals, A_thr=geometry.throttle,
                                 **params)

    def restriction_flow(self, xi: Expr, dp: Expr) -> Expr:
        g = self.geometry
        n = len(g.diameters)
        area = cdh_open_area(xi, [-0.5 * g.port] + [self.par(f"y_{k}") for k in range(n)],
                             [g.port] + [self.par(f"dh_{k}") for k in range(n)],
                             self.par("A_thr"))
        return orifice_flow(self.par("Cd"), area, dp, self.par("rho"), self.par("dp_t"))


def cushion_component(name: str, geometry: PegGeometry | HoleGeometry, end: int = 2,
                      **params: float) -> PegInHoleCushion | DrainHoleCushion:
    """The cushion component for ``geometry`` (PIH or CDH) at ``end``."""
    if isinstance(geometry, PegGeometry):
        return PegInHoleCushion.of(name, geometry, end, **params)
    return DrainHoleCushion.of(name, geometry, end, **params)

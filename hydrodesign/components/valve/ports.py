"""Spool port geometry and flows of a four-land servo-valve spool, written once for every stage.

Seed eqs. (2.16)–(2.19) for the pilot spool and (2.23)–(2.25) for the main spool of the
three-stage valve (same form). The spool has four control lands; land ``i`` has its own
underlap ``d_i`` (negative = overlap):

====  ==========  ============  =========================
land  path        opens for     opening coordinate s_i
====  ==========  ============  =========================
1     P → A       x > −d_1      s_1 = d_1 + x
2     A → T       x < d_2       s_2 = d_2 − x
3     B → T       x > −d_3      s_3 = d_3 + x
4     P → B       x < d_4       s_4 = d_4 − x
====  ==========  ============  =========================

A land is open for ``s > 0`` and overlapped (closed) for ``s < 0`` with overlap length ``−s``.

**Open land** (2.17, sharp edges): area ``A = h √(s² + c_r²)``, turbulent orifice flow
``Q = C_d A √(2Δp/ρ)``.

**Overlapped land** (2.18): the clearance ``c_r`` leaks through a laminar resistance
proportional to the overlap length ``L = −s``, ``Δp_lam = 12 η L Q / (h c_r³)``, in series with
a turbulent edge term ``Δp_turb = ρ Q² / (2 C_d² h² c_r²)``. The quadratic
``a Q² + b Q = Δp`` has the explicit root written here in its cancellation-free form

    Q = 2 Δp h c_r³ / (12 η L + √((12 η L)² + 2 ρ |Δp| c_r⁴ / C_d²)),

which tends to the open-land flow with area ``h c_r`` as ``L → 0`` (continuity, the point of
the construction) and to zero for ``c_r → 0`` (no clearance, no leakage).

**Laminar null leakage** (``g_lam``, a switchable effect of the stages that pass it): a
constant laminar conductance across every land, ``Q = g_lam Δp``, added to the flows above.
Merritt (1967, ch. 5, leakage of a practical critical-centre valve) finds the null leakage of
a real critical-centre valve laminar through the radial clearance, with the pressure
sensitivity ``K_c0 = π w r_c²/(32 μ)`` (w the port width, r_c the clearance) and the flow
gain at null that of the ideal valve. Per land ``g_lam = K_c0`` (a symmetric bridge of four
such lands has the load-flow slope ``−g_lam`` and the null leakage ``g_lam (p_s − p_t)``).
It is the null value, kept over the whole stroke: beyond a few µm the orifice flow of an
open land is orders of magnitude larger, and an overlapped land's (2.18) leakage is then
below it. The sharp-edge area (2.17) with a clearance as large would instead remove the
flow gain within ±c_r of null (the area's slope s/√(s² + c_r²) vanishes there).

**Smoothing** (for Newton / Ipopt / CVODES; all through ``components/smooth.py``):

- the open/closed switch of each land is a blend ``Q = σ(s) Q_open + (1 − σ(s)) Q_leak`` with
  the smooth step ``σ(s) = (1 + smooth_sign(s, x_t))/2``; the open area uses
  ``s⁺ = smooth_max0(s, x_t)`` and the overlap length ``L = smooth_max0(−s, x_t)``. ``x_t`` is
  the *land transition width* (a stage parameter, default 0.05–0.1 % of the spool stroke). Away
  from the land edge the error decays as ``(x_t/s)²``: at ``|s| = 10 x_t`` the step is within
  0.25 % of 0/1; so a 1 % underlap or overlap is resolved exactly enough to test the seed's
  findings (Figs. 2.13–2.15);
- ``|Δp|`` and the orifice root use the laminar region of :func:`signed_sqrt` below the
  transition pressure ``dp_t`` (same formula in both branches, so the blend is consistent at
  ``s = 0``).

Sign conventions: ``q_a`` is the flow out of the valve into port A (seed Φ_m1 / Φ_p1), ``q_b``
the flow out of the valve into port B (= −Φ_m2), ``q_p`` the flow into the valve from P,
``q_t`` the flow out of the valve to T; ``q_p = q_a + q_b + q_t`` holds identically.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca

from hydrodesign.components.smooth import (
    orifice_flow,
    smooth_abs,
    smooth_max0,
    smooth_sign,
)

Expr = ca.SX | ca.MX | float


@dataclass(frozen=True)
class SpoolPorts:
    """Geometry and fluid data of one four-land spool (expressions: symbols or numbers, SI).

    ``h``: port width (area gradient) [m]; ``c_r``: radial clearance [m]; ``d``: underlaps of
    lands 1–4 [m] (negative = overlap); ``cd``: discharge coefficient; ``rho``: density
    [kg/m³]; ``eta``: dynamic viscosity [Pa s]; ``x_t``: land transition width [m];
    ``dp_t``: laminar transition pressure [Pa]; ``leakage``: whether overlapped lands leak
    through the clearance (2.18); ``cos_theta``: cosine of the jet angle (2.19); ``g_lam``:
    laminar null-leakage conductance of each land [m³/(s·Pa)] (module docstring; 0: none).
    """

    h: Expr
    c_r: Expr
    d: tuple[Expr, Expr, Expr, Expr]
    cd: Expr
    rho: Expr
    eta: Expr
    x_t: Expr
    dp_t: Expr
    leakage: bool = True
    cos_theta: Expr = 0.358
    g_lam: Expr = 0.0


class PortFlows(NamedTuple):
    """Flows of one spool (m³/s), sign conventions in the module docstring."""

    q_a: Expr
    q_b: Expr
    q_p: Expr
    q_t: Expr
    lands: tuple[Expr, Expr, Expr, Expr]  # land flows 1..4 in their path direction


#: +1 for lands that open with positive x (1: P→A, 3: B→T), −1 for 2 (A→T) and 4 (P→B).
LAND_SENSE = (1.0, -1.0, 1.0, -1.0)


def land_opening(x: Expr, d: Expr, sense: float) -> Expr:
    """Opening coordinate ``s = d + sense·x`` of a land (> 0 open, < 0 overlapped by −s)."""
    return d + sense * x


def open_fraction(s: Expr, x_t: Expr) -> Expr:
    """Smooth open/closed step σ(s) ∈ (0, 1) of width ``x_t`` (module docstring)."""
    return 0.5 * (1.0 + smooth_sign(s, x_t))


def opening_area(s: Expr, h: Expr, c_r: Expr, x_t: Expr) -> Expr:
    """Open-land area (2.17)/(2.24), ``h √(s⁺² + c_r²)`` with ``s⁺`` the smoothed max(s, 0)."""
    sp = smooth_max0(s, x_t)
    return h * ca.sqrt(sp * sp + c_r * c_r)


def overlap_leakage(dp: Expr, overlap: Expr, h: Expr, c_r: Expr, cd: Expr, rho: Expr,
                    eta: Expr, dp_t: Expr) -> Expr:
    """Leakage through an overlapped land (2.18)/(2.25): laminar clearance resistance ∝
    ``overlap`` in series with the turbulent edge term; explicit root of the quadratic,
    cancellation-free form (module docstring). ``overlap`` must be > 0 when ``c_r`` may be 0.
    """
    lam = 12.0 * eta * overlap
    return 2.0 * dp * h * c_r ** 3 / (
        lam + ca.sqrt(lam * lam + 2.0 * rho * smooth_abs(dp, dp_t) * c_r ** 4 / cd ** 2))


def land_flow(s: Expr, dp: Expr, g: SpoolPorts) -> Expr:
    """Flow through one land in its path direction for opening ``s`` and drop ``dp``:
    blend of the open orifice (2.16)/(2.17) and the overlapped leakage (2.18)."""
    sigma = open_fraction(s, g.x_t)
    q_open = orifice_flow(g.cd, opening_area(s, g.h, g.c_r, g.x_t), dp, g.rho, g.dp_t)
    q_lam = g.g_lam * dp
    if not g.leakage:
        return sigma * q_open + q_lam
    q_leak = overlap_leakage(dp, smooth_max0(-s, g.x_t), g.h, g.c_r, g.cd, g.rho, g.eta,
                             g.dp_t)
    return sigma * q_open + (1.0 - sigma) * q_leak + q_lam


def land_drops(p_s: Expr, p_t: Expr, p_a: Expr, p_b: Expr) -> tuple[Expr, Expr, Expr, Expr]:
    """Pressure drops across lands 1–4 along their path: P→A, A→T, B→T, P→B."""
    return (p_s - p_a, p_a - p_t, p_b - p_t, p_s - p_b)


def port_flows(x: Expr, p_s: Expr, p_t: Expr, p_a: Expr, p_b: Expr, g: SpoolPorts) -> PortFlows:
    """Spool flows (2.16)/(2.23) to the load ports for spool position ``x``."""
    q = tuple(land_flow(land_opening(x, d, sense), dp, g)
              for d, sense, dp in zip(g.d, LAND_SENSE, land_drops(p_s, p_t, p_a, p_b),
                                      strict=True))
    q1, q2, q3, q4 = q
    return PortFlows(q_a=q1 - q2, q_b=q4 - q3, q_p=q1 + q4, q_t=q2 + q3, lands=q)


def effective_areas(x: Expr, g: SpoolPorts) -> tuple[Expr, ...]:
    """Areas of the jets that carry momentum, σ_i·A_i (the leakage through the clearance of an
    overlapped land is laminar and carries none)."""
    out = []
    for d, sense in zip(g.d, LAND_SENSE, strict=True):
        s = land_opening(x, d, sense)
        out.append(open_fraction(s, g.x_t) * opening_area(s, g.h, g.c_r, g.x_t))
    return tuple(out)


def axial_flow_force(x: Expr, p_s: Expr, p_t: Expr, p_a: Expr, p_b: Expr,
                     g: SpoolPorts) -> Expr:
    """Axial flow force (2.19), positive in +x; it enters the spool equation with a minus sign
    (restoring: the jets tend to close the ports),

        F_ax = 2 cos θ C_d [A_1 (P_s − P_A) − A_2 (P_A − P_t) + A_3 (P_B − P_t) − A_4 (P_s − P_B)].
    """
    a1, a2, a3, a4 = effective_areas(x, g)
    dp1, dp2, dp3, dp4 = land_drops(p_s, p_t, p_a, p_b)
    return 2.0 * g.cos_theta * g.cd * (a1 * dp1 - a2 * dp2 + a3 * dp3 - a4 * dp4)


def rated_flow(cd: float, h: float, x_max: float, dp_valve: float, rho: float) -> float:
    """Ideal critical-centre flow at full stroke with ``dp_valve`` over the whole valve (two
    lands in series with A and B short-circuited): ``Q_N = C_d h x_max √(Δp_v/ρ)``."""
    return cd * h * x_max * (dp_valve / rho) ** 0.5


def port_width_for(rated: float, dp_valve: float, x_max: float, cd: float, rho: float) -> float:
    """The port width ``h`` that gives flow ``rated`` at ``dp_valve`` and full stroke (inverse
    of :func:`rated_flow`) — how a datasheet sizes a spool."""
    return rated / (cd * x_max * (dp_valve / rho) ** 0.5)

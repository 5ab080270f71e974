"""Smooth replacements of the non-smooth functions of hydraulics, so Newton and Ipopt behave.

Every non-smooth function in hydrodesign goes through this module; each is C∞, odd or
monotone where the original is, and tends to the original away from a stated transition width.

- :func:`signed_sqrt` — orifice law ``sign(Δp)·√|Δp|``, replaced by ``Δp / (Δp² + Δp_t²)^¼``.
  Below the transition pressure ``Δp_t`` the flow is linear in Δp (a laminar region, which is
  what a real orifice does at small Reynolds number); at ``|Δp| = 10 Δp_t`` the relative error is
  0.25 %, at ``100 Δp_t`` 2.5·10⁻⁵.
- :func:`smooth_sign` — ``v / √(v² + v_t²)``: Coulomb friction direction, valve port selection.
- :func:`smooth_abs` — ``√(x² + ε²)``; :func:`smooth_max0` — ``(x + √(x² + ε²))/2`` (≥ 0),
  used for one-sided openings and end stops; the error is at most ε/2 at x = 0.
"""

from __future__ import annotations

import casadi as ca

Expr = ca.SX | ca.MX | float


def signed_sqrt(dp: Expr, dp_t: Expr) -> Expr:
    """sign(Δp)·√|Δp| with a linear (laminar) region below the transition pressure ``dp_t``."""
    return dp / (dp * dp + dp_t * dp_t) ** 0.25


def orifice_flow(cd: Expr, area: Expr, dp: Expr, rho: Expr, dp_t: Expr) -> Expr:
    """Turbulent orifice flow Q = C_d A √(2Δp/ρ), signed, smoothed by :func:`signed_sqrt`."""
    return cd * area * ca.sqrt(2.0 / rho) * signed_sqrt(dp, dp_t)


def smooth_sign(v: Expr, v_t: Expr) -> Expr:
    """sign(v) smoothed over the width ``v_t``."""
    return v / ca.sqrt(v * v + v_t * v_t)


def smooth_abs(x: Expr, eps: Expr) -> Expr:
    """|x| smoothed over ``eps`` (always ≥ |x|, error ≤ eps at 0)."""
    return ca.sqrt(x * x + eps * eps)


def smooth_max0(x: Expr, eps: Expr) -> Expr:
    """max(x, 0) smoothed over ``eps`` (always > 0, error ≤ eps/2 at 0)."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def smooth_min0(x: Expr, eps: Expr) -> Expr:
    """min(x, 0) smoothed over ``eps``."""
    return 0.5 * (x - ca.sqrt(x * x + eps * eps))

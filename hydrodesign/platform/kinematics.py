"""Kinematics of the Gough–Stewart platform: pose, leg lengths, leg Jacobian, forward kinematics.

Pose q = (x, y, z, φ, θ, ψ): the position of the platform origin in the fixed frame (z up) and
the roll–pitch–yaw (Tait–Bryan z-y'-x'') angles, R = R_z(ψ) R_y(θ) R_x(φ), singular only at
θ = ±90°, far outside any motion base's workspace.

- Inverse kinematics (closed form): leg i is l_i = r + R p_i − b_i, its length L_i = |l_i|
  (Merlet, *Parallel Robots*, 2nd ed., §4.1).
- Leg Jacobian: J_q = ∂L/∂q from CasADi; in twist coordinates (v, ω_b), v the velocity of the
  origin in the fixed frame and ω_b the angular velocity in the platform frame,
  J = J_q · diag(I, E(η)⁻¹) with ω_b = E(η) η̇ (the body-rate relation of z-y'-x'' angles).
- Forward kinematics: Newton on L(q) − L_measured = 0 with CasADi's exact Jacobian
  (``rootfinder``), started from the neutral pose or a given guess (the Stewart platform has up
  to 40 assembly modes; Newton from a nearby pose finds the one the machine is in).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from .geometry import Expr, Geometry

POSE = ("x", "y", "z", "roll", "pitch", "yaw")
#: the platform's degrees of freedom, in the order of :data:`POSE`
DOF = ("surge", "sway", "heave", "roll", "pitch", "yaw")
POSE_UNITS = ("m", "m", "m", "rad", "rad", "rad")


def rotation(roll: Expr, pitch: Expr, yaw: Expr) -> ca.SX:
    """R = R_z(ψ) R_y(θ) R_x(φ): platform frame to fixed frame."""
    cf, sf = ca.cos(roll), ca.sin(roll)
    ct, st = ca.cos(pitch), ca.sin(pitch)
    cp, sp = ca.cos(yaw), ca.sin(yaw)
    return ca.vertcat(
        ca.horzcat(cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
        ca.horzcat(sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
        ca.horzcat(-st, ct * sf, ct * cf))


def body_rate_matrix(roll: Expr, pitch: Expr) -> ca.SX:
    """E(η) with ω_b = E(η)·(φ̇, θ̇, ψ̇) for z-y'-x'' angles."""
    cf, sf = ca.cos(roll), ca.sin(roll)
    ct, st = ca.cos(pitch), ca.sin(pitch)
    return ca.vertcat(ca.horzcat(1, 0, -st), ca.horzcat(0, cf, sf * ct),
                      ca.horzcat(0, -sf, cf * ct))


def euler_rates(roll: Expr, pitch: Expr, w: Expr) -> ca.SX:
    """(φ̇, θ̇, ψ̇) = E(η)⁻¹ ω_b, written out (E is inverted in closed form)."""
    cf, sf = ca.cos(roll), ca.sin(roll)
    ct, tt = ca.cos(pitch), ca.tan(pitch)
    p, q, r = w[0], w[1], w[2]
    return ca.vertcat(p + (q * sf + r * cf) * tt, q * cf - r * sf, (q * sf + r * cf) / ct)


def legs(pose: Expr, B: Expr, P: Expr) -> ca.SX:
    """3×6 leg vectors l_i = r + R p_i − b_i (fixed frame)."""
    R = rotation(pose[3], pose[4], pose[5])
    return ca.repmat(pose[:3], 1, 6) + ca.mtimes(R, P) - B


def leg_lengths(pose: Expr, B: Expr, P: Expr) -> ca.SX:
    """The six joint-to-joint lengths L_i = |l_i| (6×1)."""
    lv = legs(pose, B, P)
    return ca.sqrt(ca.sum1(lv * lv)).T


def pose_jacobian(pose: ca.SX, B: Expr, P: Expr) -> ca.SX:
    """J_q = ∂L/∂q (6×6), exact (CasADi); ``pose`` must be a symbol."""
    return ca.jacobian(leg_lengths(pose, B, P), pose)


def twist_map(pose: Expr) -> ca.SX:
    """T(η) with q̇ = T·(v, ω_b): identity on v, E(η)⁻¹ on ω_b (6×6)."""
    w = ca.SX.sym("w", 3)
    rates = euler_rates(pose[3], pose[4], w)
    Einv = ca.jacobian(rates, w)  # linear in w: exactly E(η)⁻¹
    return ca.diagcat(ca.SX.eye(3), Einv)


def leg_jacobian(pose: ca.SX, B: Expr, P: Expr) -> ca.SX:
    """J with L̇ = J·(v, ω_b) (6×6): J_q·T(η). Its transpose maps the leg forces F (along the
    legs, + extending) to the force on the platform (fixed frame) and the moment about its
    origin (platform frame) — virtual work, Merlet §6.1."""
    return ca.mtimes(pose_jacobian(pose, B, P), twist_map(pose))


@lru_cache(maxsize=16)
def _functions(geometry: Geometry) -> tuple[ca.Function, ca.Function, ca.Function]:
    q = ca.SX.sym("q", 6)
    B, P = geometry.B, geometry.P
    L = leg_lengths(q, B, P)
    ik = ca.Function("ik", [q], [L])
    jac = ca.Function("J", [q], [leg_jacobian(q, B, P)])
    Lm = ca.SX.sym("L", 6)
    res = ca.Function("res", [q, Lm], [L - Lm])
    fk = ca.rootfinder("fk", "newton", res, {"abstol": 1e-14, "max_iter": 50,
                                             "error_on_fail": True})
    return ik, jac, fk


def inverse_kinematics(geometry: Geometry, pose: np.ndarray) -> np.ndarray:
    """The six leg lengths [m] at ``pose``."""
    return np.ravel(np.array(_functions(geometry)[0](np.asarray(pose, dtype=float))))


def jacobian(geometry: Geometry, pose: np.ndarray) -> np.ndarray:
    """The leg Jacobian J (L̇ = J·(v, ω_b)) at ``pose``."""
    return np.array(_functions(geometry)[1](np.asarray(pose, dtype=float)))


class KinematicsError(RuntimeError):
    """Forward kinematics found no pose for the leg lengths (outside the reachable set)."""


def neutral_pose(geometry: Geometry) -> np.ndarray:
    """Every leg at mid-stroke, no rotation (:meth:`Geometry.neutral_height`)."""
    return np.array([0.0, 0.0, geometry.neutral_height(), 0.0, 0.0, 0.0])


def forward_kinematics(geometry: Geometry, lengths: np.ndarray,
                       guess: np.ndarray | None = None) -> np.ndarray:
    """The pose whose leg lengths are ``lengths`` (Newton from ``guess``, default the neutral
    pose); raises :class:`KinematicsError` if Newton does not converge."""
    q0 = neutral_pose(geometry) if guess is None else np.asarray(guess, dtype=float)
    try:
        q = _functions(geometry)[2](q0, np.asarray(lengths, dtype=float))
    except RuntimeError as err:
        raise KinematicsError(f"forward kinematics: no pose for the leg lengths "
                              f"{np.round(lengths, 4).tolist()} m from the guess "
                              f"({str(err).splitlines()[-1][:100]})") from None
    return np.ravel(np.array(q))

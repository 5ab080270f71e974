"""Hydraulic natural frequencies of the motion platform: oil springs in the legs, the platform's
mass matrix, and the eigen-analysis of the two (seed §1.2.2: the coupling between the
platform's inertia and the actuators' hydraulics).

Each leg's oil columns are a spring of stiffness k_i = E₁A₁²/V₁(x_i) + E₂A₂²/V₂(x_i) (the
actuator's output ``k_h``, PHYSICS.md §3), position dependent through the chamber volumes. For a
small displacement twist δξ = (δr, δθ_b) of the platform the legs lengthen by δL = J δξ
(:func:`~.kinematics.leg_jacobian`), so the platform's stiffness is K = Jᵀ diag(k) J. The mass
matrix M is the Hessian of the kinetic energy with respect to (v, ω_b)
(:func:`~.dynamics.kinetic_energy`, from CasADi). The undamped natural frequencies at a pose are
the roots of det(K − ω² M) = 0 (generalised symmetric eigenproblem, scipy ``eigh``), the mode
shapes the eigenvectors. Neglected: damping (leakage, friction, the valves' pressure–flow
slope), the geometric stiffness of the leg forces (of order F/L, ~10⁻³ of K here), the valves'
and lines' dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.optimize

from hydrodesign.components.actuator import Actuator

from .dynamics import Platform, kinetic_energy
from .geometry import LEGS
from .kinematics import DOF, inverse_kinematics, jacobian


def stiffness_function(actuator: Actuator) -> ca.Function:
    """x ↦ k_h [N/m] of ``actuator`` (its own output expression; the parameters and, with
    entrained air, the start pressures substituted)."""
    expr = actuator.numeric(actuator.outputs["k_h"].expr)
    var = (actuator.inputs["x_in"] if actuator.on("driven_motion") else actuator.states["x"])
    others = [v for n, v in actuator.states.items() if n != "x"]
    x = ca.SX.sym("x")
    expr = ca.substitute(expr, ca.vertcat(var.symbol, *[v.symbol for v in others]),
                         ca.vertcat(x, *[v.start for v in others]))
    return ca.Function("k_h", [x], [expr])


def leg_stiffness(actuator: Actuator, x: float) -> float:
    """k_h [N/m] of ``actuator`` at piston position ``x``."""
    return float(stiffness_function(actuator)(x))


def mass_matrix_function(platform: Platform) -> ca.Function:
    """q ↦ M (6×6) with T = ½ νᵀ M ν, ν = (v, ω_b) (exact Hessian of the kinetic energy)."""
    q, nu = ca.SX.sym("q", 6), ca.SX.sym("nu", 6)
    vals = platform.values
    inertia = ca.diag(ca.DM([vals["I_xx"], vals["I_yy"], vals["I_zz"]]))
    c = ca.DM([vals["c_x"], vals["c_y"], vals["c_z"]])
    T = kinetic_energy(q, nu[:3], nu[3:], vals["m"], inertia, c)
    return ca.Function("M", [q], [ca.substitute(ca.hessian(T, nu)[0], nu, ca.DM.zeros(6))])


def mass_matrix(platform: Platform, pose: np.ndarray) -> np.ndarray:
    """M at ``pose``."""
    return np.array(mass_matrix_function(platform)(np.asarray(pose, dtype=float)))


@dataclass
class NaturalFrequencies:
    """Undamped hydraulic modes at one pose: frequencies [Hz] (ascending), mode shapes (columns,
    in (v, ω_b), M-normalised), the legs' piston positions [m] and stiffnesses [N/m], and the
    dominant DOF of each mode."""

    pose: np.ndarray
    f_hz: np.ndarray
    shapes: np.ndarray
    x_legs: np.ndarray
    k_legs: np.ndarray
    M: np.ndarray

    @property
    def dominant(self) -> list[str]:
        """The DOF with the largest share φ_j (Mφ)_j of each mode's kinetic energy."""
        share = self.shapes * (self.M @ self.shapes)
        return [DOF[int(np.argmax(share[:, k]))] for k in range(self.f_hz.size)]

    @property
    def lowest_hz(self) -> float:
        return float(self.f_hz[0])


def system_frequencies(system, pose: np.ndarray) -> NaturalFrequencies:
    """:func:`natural_frequencies` of a motion system's platform and its six leg actuators
    (:func:`~.motion_system.platform_legs`)."""
    from .motion_system import platform_legs

    name, legs = platform_legs(system)
    return natural_frequencies(system.components[name],
                               [system.components[leg] for leg in legs], pose)


class HydraulicModes:
    """The eigen-analysis of one platform on its legs, evaluated at any pose (module
    docstring); ``actuators``: one per leg, or one for all six."""

    def __init__(self, platform: Platform, actuators: list[Actuator] | Actuator):
        acts = actuators if isinstance(actuators, list) else [actuators] * LEGS
        self.platform = platform
        self.geometry = platform.geometry
        self._k = [stiffness_function(a) for a in acts]
        self._M = mass_matrix_function(platform)

    def at(self, pose: np.ndarray) -> NaturalFrequencies:
        pose = np.asarray(pose, dtype=float)
        x = inverse_kinematics(self.geometry, pose) - self.geometry.L_min
        k = np.array([float(f(xi)) for f, xi in zip(self._k, x, strict=True)])
        J = jacobian(self.geometry, pose)
        K = J.T @ np.diag(k) @ J
        M = np.array(self._M(pose))
        w2, shapes = scipy.linalg.eigh(K, M)
        return NaturalFrequencies(pose, np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi), shapes,
                                  x, k, M)


def natural_frequencies(platform: Platform, actuators: list[Actuator] | Actuator,
                        pose: np.ndarray) -> NaturalFrequencies:
    """The eigen-analysis of Jᵀ diag(k) J against M at ``pose`` (module docstring)."""
    return HydraulicModes(platform, actuators).at(pose)


@dataclass
class LowestMode:
    """The lowest hydraulic natural frequency found over a set of reachable poses: its value
    [Hz], the pose, the mode there, and how many poses were evaluated."""

    f_hz: float
    pose: np.ndarray
    modes: NaturalFrequencies
    evaluated: int


def lowest_over(modes: HydraulicModes, poses: np.ndarray, refine: int = 3) -> LowestMode:
    """The minimum of the lowest natural frequency over ``poses`` (rows, all reachable),
    improved by Nelder–Mead inside the workspace (a pose out of stroke counts as +∞) from
    each of the ``refine`` best poses (0: no refinement)."""
    from .workspace import margin

    lows = np.array([modes.at(q).lowest_hz for q in poses])
    order = np.argsort(lows)
    best, best_f = poses[order[0]], float(lows[order[0]])
    count = len(poses)

    def objective(q):
        return modes.at(q).lowest_hz if margin(modes.geometry, q) >= 0 else np.inf
    for k in order[:refine]:
        res = scipy.optimize.minimize(objective, poses[k], method="Nelder-Mead",
                                      options={"xatol": 1e-5, "fatol": 1e-6, "maxiter": 600})
        count += res.nfev
        if res.fun < best_f:
            best, best_f = res.x, float(res.fun)
    found = modes.at(best)
    return LowestMode(found.lowest_hz, np.asarray(best), found, count)

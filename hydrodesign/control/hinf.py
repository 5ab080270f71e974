"""The robust ΔP loop against the H∞ optimum of the same mixed-sensitivity problem (issue 6,
item 3), with python-control's :func:`control.mixsyn` (slycot).

Problem (Skogestad & Postlethwaite, *Multivariable Feedback Control*, §3.8.6 and §9.3): for one
plant P = ΔP/u, minimise γ = ‖[W₁S; W₂KS; W₃T]‖∞ with

    W₁(s) = (s/M_S + ω_b)/(s + ε ω_b)   (|S| ≤ M_S at high frequency, |S| ≲ s/ω_b below ω_b),
    W₂ = w_u (a small control-effort weight, makes D₁₂ full rank),
    W₃ = 1/M_T                          (|T| ≤ M_T),

ε = 0.25: the weight's low-frequency pole is kept off the origin (``hinfsyn`` refuses a pure
integrator, PHYSICS.md §9) and the demand on |S| below ω_b moderate, |S(0)| ≤ ε·γ, because the
fixed structure (no integrator) only has to keep |L| ≥ 1 up to ω_b; with ε → 0 its γ would
measure the missing integral action, not the loop shape. The target ω_b is the crossover the
fixed-structure design achieved.
Any stabilising controller has γ ≥ γ_opt, and ``mixsyn`` returns a controller with γ_hinf just
above γ_opt, so γ of the fixed-structure controller on the same weights is ≥ γ_hinf (up to the
solver's bisection tolerance): the comparison shows how far the low-order structure is from the
best any controller can do.

Numerics: the plant is normalised by the best proportional gain K₀ (u = K₀·ũ), state-balanced,
its time axis scaled by 10³ (frequencies in krad/s), and then made minimal
(:func:`control.minreal`: the rigid-body position mode is not observable in ΔP); without the
time scaling ``mixsyn`` runs for minutes on this plant. The controller is scaled back and the
closed loop with the full exact plant checked for stability
(:func:`~hydrodesign.control.dp_loop.loop_stable`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from .dp_loop import DpLoopDesign, dp_plant, loop_stable
from .loops import crossover, freq_grid
from .plant import NAMES, PlantCase, PlantNames

TIME_SCALE = 1e3  # rad/s per unit of the scaled frequency axis
EPS = 0.25        # low-frequency pole of W1 at ε·ω_b (|S(0)| ≤ ε·γ)


@dataclass
class HinfComparison:
    """γ of the H∞ controller and of the fixed-structure one on the same weights, the H∞
    controller (SI, input ΔP error, output u), its order, crossover [Hz], peak |S| and |T| and
    closed-loop stability on the full plant, and the synthesis time [s]."""

    gamma_hinf: float
    gamma_fixed: float
    target_hz: float
    controller: control.StateSpace
    order: int
    crossover_hz: float
    peak_S: float
    peak_T: float
    stable: bool
    seconds: float

    def as_dict(self) -> dict:
        return {k: (float(v) if isinstance(v, float | np.floating) else v)
                for k, v in self.__dict__.items() if k != "controller"}


def weights(target: float, max_S: float = 2.0, max_T: float = 2.0, w_u: float = 0.1
            ) -> tuple[control.StateSpace, control.StateSpace, control.StateSpace]:
    """W₁, W₂, W₃ of the module docstring; ``target`` ω_b in the (scaled) rad/s of the plant."""
    s = control.tf("s")
    W1 = control.ss((s / max_S + target) / (s + EPS * target))
    return W1, control.ss([], [], [], [[w_u]]), control.ss([], [], [], [[1.0 / max_T]])


def weighted_norm(L: np.ndarray, K: np.ndarray, w: np.ndarray, target: float,
                  max_S: float = 2.0, max_T: float = 2.0, w_u: float = 0.1) -> float:
    """max over the grid of ‖[W₁S; W₂KS; W₃T]‖ (a column: the 2-norm) for the loop L = K·P
    and the (normalised) controller K on ω = ``w`` (same units as ``target``)."""
    s = 1j * w
    S = 1.0 / (1.0 + L)
    W1 = (s / max_S + target) / (s + EPS * target)
    v = np.abs(W1 * S) ** 2 + np.abs(w_u * K * S) ** 2 + np.abs(L * S / max_T) ** 2
    return float(np.sqrt(v.max()))


def _normalised(case: PlantCase, K0: float, names: PlantNames) -> control.StateSpace:
    P = dp_plant(case, names)
    A, B, C, D = (np.asarray(P.A), np.asarray(P.B), np.asarray(P.C) * K0,
                  np.asarray(P.D) * K0)
    _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A = A * sc[None, :] / sc[:, None]
    Ps = control.ss(A / TIME_SCALE, B / sc[:, None] / TIME_SCALE, C * sc[None, :], D)
    return control.minreal(Ps, tol=1e-6, verbose=False)


def hinf_comparison(case: PlantCase, design: DpLoopDesign, max_S: float = 2.0,
                    max_T: float = 2.0, w_u: float = 0.1, names: PlantNames = NAMES
                    ) -> HinfComparison:
    """H∞ mixed-sensitivity optimum on ``case`` at the bandwidth ``design`` achieved, against
    ``design``'s fixed-structure controller (module docstring)."""
    K0 = design.K_proportional
    target = 2 * np.pi * design.bandwidth_hz / TIME_SCALE
    Pn = _normalised(case, K0, names)
    t0 = time.perf_counter()
    Ks, _, info = control.mixsyn(Pn, *weights(target, max_S, max_T, w_u))
    seconds = time.perf_counter() - t0
    n = Ks.nstates
    Ak = np.asarray(Ks.A).reshape(n, n)
    ctrl = control.ss(Ak * TIME_SCALE, np.asarray(Ks.B) * TIME_SCALE,
                      np.asarray(Ks.C) * K0, np.asarray(Ks.D) * K0)
    w = freq_grid(0.05, 5000.0, 2000)
    P_w = case.frf(names.dp, w, names=names)
    K_h = np.asarray(control.frequency_response(ctrl, w).complex).ravel()
    K_f = np.asarray(control.frequency_response(design.controller, w).complex).ravel()
    ws = w / TIME_SCALE
    g_fixed = weighted_norm(K_f * P_w, K_f / K0, ws, target, max_S, max_T, w_u)
    L_h = K_h * P_w
    S_h = 1.0 / (1.0 + L_h)
    return HinfComparison(float(info[0]), g_fixed, design.bandwidth_hz, ctrl, n,
                          crossover(w, L_h) / (2 * np.pi), float(np.abs(S_h).max()),
                          float(np.abs(L_h * S_h).max()), loop_stable(case, ctrl, names),
                          seconds)

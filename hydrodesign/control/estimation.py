"""Velocity estimation from position and ΔP (PHYSICS.md §6: velocity is rarely measured on long
strokes).

Both estimators are linear systems with inputs (x, ΔP) and output v̂:

- :func:`filtered_differentiator` — v̂ = ω_e² s/(s + ω_e)² · x (a differentiator behind a
  critically damped 2nd-order low-pass);
- :func:`velocity_observer` — the Luenberger observer of the load mechanics
  M ẍ = A ΔP − b ẋ (PHYSICS.md §3, the motion equation) with ΔP as known input:
  d x̂/dt = v̂ + l₁(x − x̂), d v̂/dt = (A ΔP − b v̂)/M + l₂(x − x̂). With l₁ = 2ω_e − b/M and
  l₂ = ω_e² − l₁ b/M its error poles are a double pole at −ω_e, so its transfer from x to v̂ is
  the filtered differentiator's (same noise path, same delay), while the model acceleration
  A ΔP/M fills in what the filter lags. "Equal delay" in a comparison means equal ω_e.
- :func:`kalman_observer` — the same model with the steady-state Kalman gain
  (:func:`control.lqe`) for a force-disturbance intensity and the position-noise variance.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg


def filtered_differentiator(omega_e: float) -> control.StateSpace:
    """v̂ = ω_e² s/(s + ω_e)² x; inputs (x, dp), output v_hat (dp unused)."""
    s = control.tf("s")
    G = control.ss(omega_e ** 2 * s / (s + omega_e) ** 2)
    return control.ss(G.A, np.hstack([G.B, np.zeros_like(G.B)]), G.C,
                      np.hstack([G.D, [[0.0]]]), inputs=["x", "dp"], outputs=["v_hat"])


def _mechanics(M: float, A: float, b: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    F = np.array([[0.0, 1.0], [0.0, -b / M]])
    G = np.array([[0.0], [A / M]])
    H = np.array([[1.0, 0.0]])
    return F, G, H


def _observer(F: np.ndarray, G: np.ndarray, H: np.ndarray, Lg: np.ndarray) -> control.StateSpace:
    Lg = Lg.reshape(2, 1)
    Ao = F - Lg @ H
    Bo = np.hstack([Lg, G])
    return control.ss(Ao, Bo, [[0.0, 1.0]], [[0.0, 0.0]], inputs=["x", "dp"],
                      outputs=["v_hat"], states=["x_hat", "v_hat"])


def velocity_observer(M: float, A: float, b: float, omega_e: float) -> control.StateSpace:
    """Luenberger observer with a double error pole at −ω_e (module docstring)."""
    F, G, H = _mechanics(M, A, b)
    l1 = 2 * omega_e - b / M
    l2 = omega_e ** 2 - l1 * b / M
    return _observer(F, G, H, np.array([l1, l2]))


def kalman_observer(M: float, A: float, b: float, force_psd: float,
                    position_variance: float, dt: float) -> control.StateSpace:
    """Steady-state Kalman filter: process noise a force of intensity ``force_psd`` [N²·s],
    measurement noise of variance ``position_variance`` [m²] sampled every ``dt`` s (intensity
    σ²·dt)."""
    F, G, H = _mechanics(M, A, b)
    Gw = np.array([[0.0], [1.0 / M]])
    q, r = float(force_psd), float(position_variance * dt)
    # The filter Riccati equation F P + P Fᵀ − P Hᵀ r⁻¹ H P + Gw q Gwᵀ = 0, solved in scaled
    # states (position in units of √r, velocity in √r·ω₀ with ω₀ = (q/(M² r))^¼, the filter's
    # bandwidth) and a unit measurement noise; python-control's lqe on the raw numbers loses
    # the solution for realistic sensor noise (σ = 20 µm at 10 kHz).
    w0 = (q / (M * M * r)) ** 0.25
    T = np.diag([np.sqrt(r), np.sqrt(r) * w0])
    Ti = np.linalg.inv(T)
    Fs, Hs = Ti @ F @ T, H @ T / np.sqrt(r)
    Qs = Ti @ Gw @ Gw.T @ Ti.T * q
    Ps = scipy.linalg.solve_continuous_are(Fs.T, Hs.T, Qs, np.eye(1))
    L = T @ Ps @ Hs.T / np.sqrt(r)  # L = P Hᵀ / r with P = T Ps Tᵀ
    return _observer(F, G, H, L)


def estimate(est: control.StateSpace, t: np.ndarray, x: np.ndarray, dp: np.ndarray,
             v0: float = 0.0) -> np.ndarray:
    """Run an estimator on sampled (x, ΔP) (linear interpolation between samples), started in
    its steady state for constant x = x[0], ΔP = dp[0] (v̂ starts at ``v0`` for the observers)."""
    U = np.vstack([x, dp])
    A, B = np.asarray(est.A), np.asarray(est.B)
    xs0 = -np.linalg.solve(A, B @ U[:, 0]) if np.linalg.matrix_rank(A) == A.shape[0] \
        else np.zeros(A.shape[0])
    if est.nstates == 2 and est.state_labels == ["x_hat", "v_hat"]:
        xs0 = np.array([x[0], v0])
    r = control.forced_response(est, T=t, U=U, X0=xs0)
    return np.asarray(r.outputs).ravel()

"""Model reduction that keeps the named inputs and outputs.

- :func:`modal_truncation`: keep the modes up to a frequency (or the n slowest), drop the fast
  ones and replace them by their static contribution, ``D_r = D + C_f (−A_f)⁻¹ B_f`` (DC-gain
  matching, exact for the dropped part at s = 0). This is the "physically argued" reduction of the
  seed (Section 2.5): fast dynamics (nozzle pressures, main-spool chamber) become static.
- :func:`balanced_truncation`: square-root balanced truncation of the stable part with
  singular-perturbation (DC-matching) residualisation; integrators and unstable modes are split
  off first and kept exactly.

Both use an ordered real Schur form and a Sylvester equation to decouple the kept and dropped
parts (numerically safer than an eigenvector basis near repeated eigenvalues).
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg


def _split(A: np.ndarray, select) -> tuple[np.ndarray, int]:
    """An invertible T with T⁻¹AT = blockdiag(A₁, A₂), A₁ holding the selected eigenvalues."""
    n = A.shape[0]
    Ab, D = scipy.linalg.matrix_balance(A, permute=False)
    T_s, Z, k = scipy.linalg.schur(Ab, output="real", sort=select)
    if k in (0, n):
        return D @ Z, k
    T11, T12, T22 = T_s[:k, :k], T_s[:k, k:], T_s[k:, k:]
    X = scipy.linalg.solve_sylvester(T11, -T22, -T12)
    W = np.eye(n)
    W[:k, k:] = X
    return D @ Z @ W, k


def _named(sys: control.StateSpace, A, B, C, D, states: list[str]) -> control.StateSpace:
    out = control.StateSpace(A, B, C, D, states=states, inputs=list(sys.input_labels),
                             outputs=list(sys.output_labels), name=f"{sys.name}_red")
    for attr in ("operating_point", "aliases"):
        if hasattr(sys, attr):
            setattr(out, attr, getattr(sys, attr))
    return out


def modal_truncation(sys: control.StateSpace, f_max_hz: float | None = None,
                     order: int | None = None, dc_match: bool = True) -> control.StateSpace:
    """Keep the modes with |λ|/2π ≤ ``f_max_hz`` (or the ``order`` slowest states).

    The dropped modes must be stable (they are the fast ones); with ``dc_match`` their static
    gain is added to D, so the reduced model has the exact DC gain of every dropped mode.
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    lam = np.linalg.eigvals(A)
    if order is not None:
        if not 0 <= order <= n:
            raise ValueError(f"order must be in [0, {n}]")
        mags = np.sort(np.abs(lam))
        if order == n:
            return _named(sys, A, B, C, D, list(sys.state_labels))
        cut = 0.5 * (mags[order - 1] + mags[order]) if order > 0 else 0.5 * mags[0]
        if order > 0 and np.isclose(mags[order - 1], mags[order], rtol=1e-9):
            raise ValueError(f"order {order} splits a complex pair; use {order + 1} or "
                             f"{order - 1}")
    elif f_max_hz is not None:
        cut = 2 * np.pi * f_max_hz
    else:
        raise ValueError("give f_max_hz or order")
    T, k = _split(A, lambda re, im: np.hypot(re, im) <= cut)
    Ti = np.linalg.inv(T)
    At, Bt, Ct = Ti @ A @ T, Ti @ B, C @ T
    A1, B1, C1 = At[:k, :k], Bt[:k], Ct[:, :k]
    A2, B2, C2 = At[k:, k:], Bt[k:], Ct[:, k:]
    Dr = D.copy()
    if dc_match and A2.size:
        if np.max(np.linalg.eigvals(A2).real) >= 0:
            raise ValueError("a dropped mode is not stable; raise f_max_hz")
        Dr = D + C2 @ np.linalg.solve(-A2, B2)
    states = [f"mode_{i}" for i in range(k)]
    return _named(sys, A1, B1, C1, Dr, states)


def balanced_truncation(sys: control.StateSpace, order: int, dc_match: bool = True,
                        marginal_tol: float = 1e-8) -> control.StateSpace:
    """Balanced truncation to ``order`` states (marginal/unstable part kept exactly)."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(A))))) if n else 1.0
    T, k = _split(A, lambda re, im: re >= -marginal_tol * scale)
    Ti = np.linalg.inv(T)
    At, Bt, Ct = Ti @ A @ T, Ti @ B, C @ T
    Au, Bu, Cu = At[:k, :k], Bt[:k], Ct[:, :k]
    As, Bs, Cs = At[k:, k:], Bt[k:], Ct[:, k:]
    r = order - k
    if r < 0:
        raise ValueError(f"order {order} is below the {k} marginal/unstable states")
    if r >= As.shape[0]:
        return _named(sys, A, B, C, D, list(sys.state_labels))
    Wc = scipy.linalg.solve_continuous_lyapunov(As, -Bs @ Bs.T)
    Wo = scipy.linalg.solve_continuous_lyapunov(As.T, -Cs.T @ Cs)
    Lc = _psd_factor(Wc)
    Lo = _psd_factor(Wo)
    U, sv, Vt = np.linalg.svd(Lo.T @ Lc)
    sv_sqrt = np.sqrt(np.maximum(sv, 1e-300))
    Tb = Lc @ Vt.T / sv_sqrt       # balancing transformation
    Tbi = (U / sv_sqrt).T @ Lo.T
    Ab, Bb, Cb = Tbi @ As @ Tb, Tbi @ Bs, Cs @ Tb
    A11, A12, A21, A22 = Ab[:r, :r], Ab[:r, r:], Ab[r:, :r], Ab[r:, r:]
    B1, B2, C1, C2 = Bb[:r], Bb[r:], Cb[:, :r], Cb[:, r:]
    if dc_match:
        A22i = np.linalg.inv(A22)
        Ar = A11 - A12 @ A22i @ A21
        Br = B1 - A12 @ A22i @ B2
        Cr = C1 - C2 @ A22i @ A21
        Dr = D - C2 @ A22i @ B2
    else:
        Ar, Br, Cr, Dr = A11, B1, C1, D
    Af = scipy.linalg.block_diag(Au, Ar)
    Bf = np.vstack([Bu, Br])
    Cf = np.hstack([Cu, Cr])
    return _named(sys, Af, Bf, Cf, Dr, [f"bal_{i}" for i in range(k + r)])


def _psd_factor(W: np.ndarray) -> np.ndarray:
    """L with W ≈ L Lᵀ for a (numerically) positive semi-definite Gramian."""
    W = 0.5 * (W + W.T)
    vals, vecs = np.linalg.eigh(W)
    vals = np.clip(vals, 0.0, None)
    return vecs * np.sqrt(vals)

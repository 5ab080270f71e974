"""Parameter uncertainty of a grey-box fit, honest under model error.

The local covariance (SᵀS)⁻¹ s² of a least-squares fit (S = dr/dθ, s² = Σr²/(N − n)) assumes
independent residuals. A fitted model is never the rig: its error shows as residuals that are
smooth in frequency and shared by the outputs at one frequency (the ΔP and x_p responses of one
excitation err together), so N residuals carry far fewer than N independent pieces of
information and the local covariance is too narrow.

The heteroskedasticity-and-autocorrelation-consistent (HAC) sandwich (Newey & West 1987,
*Econometrica* 55:703; with clustered series as in Arellano 1987) replaces the s² in the middle
by the empirical covariance of the residual scores::

    V = H⁻¹ Ω H⁻¹,   H = SᵀS,
    Ω = Σ_series Σ_t Σ_τ w(|t − τ|) g_t g_τᵀ,   g_t = Σ_{i ∈ t} S_iᵀ r_i,

with a series per run (its points ordered by frequency), a time index t per excitation frequency
(all outputs at one frequency summed: their errors are one), the Bartlett weights
w(l) = 1 − l/(B + 1) (B the bandwidth, Newey & West 1994: B = max(1, ⌊4 (T/100)^{2/9}⌋) for a
series of T frequencies, so that a model error spanning neighbouring frequencies counts as one
piece of information) and a small-sample factor G/(G − 1) over the G series. For independent
residuals V is the local covariance; for correlated ones it is wider, by as much as the
residuals say.

The reported standard deviation of each parameter is the larger of the local and the HAC one
(the sandwich from a few runs can underestimate too); the correlation matrix is the
sandwich's. Both are computed on the
identifiable subspace: the columns of S are normalised, an eigen-direction of H below
:data:`IDENTIFIABLE_RTOL` of the largest is not identified, and a parameter with a share of more
than 10⁻⁶ in such a direction, or one the residuals do not depend on, has an infinite standard
deviation (its correlations NaN).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Hashable, Sequence

import numpy as np

#: an eigenvalue of the normalised information matrix SᵀS below this fraction of the largest
#: is a direction the data do not see
IDENTIFIABLE_RTOL = 1e-12


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """Standard deviations of the fitted parameters (in the fit's scaled variables): ``std``
    the reported, the larger of ``local`` and ``hac``; ``corr`` the sandwich's correlation."""

    std: np.ndarray
    corr: np.ndarray
    local: np.ndarray
    hac: np.ndarray


def bartlett_bandwidth(length: int) -> int:
    """Newey & West's (1994) automatic Bartlett bandwidth ⌊4 (T/100)^{2/9}⌋, at least 1."""
    return max(1, int(4.0 * (max(length, 1) / 100.0) ** (2.0 / 9.0)))


def _subspace(S: np.ndarray):
    """(normalised S, column norms, seen columns, H⁺ on the identifiable subspace, lost)."""
    norms = np.linalg.norm(S, axis=0)
    seen = norms > 0
    Sn = S[:, seen] / norms[seen]
    w, V = np.linalg.eigh(Sn.T @ Sn)
    keep = w > IDENTIFIABLE_RTOL * max(float(w.max()), 1e-300)
    h_inv = (V[:, keep] / w[keep]) @ V[:, keep].T
    lost = np.sum(V[:, ~keep] ** 2, axis=1) > 1e-6
    return Sn, norms, seen, h_inv, lost


def _std_corr(cov_n: np.ndarray, norms: np.ndarray, seen: np.ndarray,
              lost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = seen.size
    std = np.full(n, np.inf)
    corr = np.full((n, n), np.nan)
    idx = np.flatnonzero(seen)
    d = np.diag(cov_n)
    ok = (~lost) & (d > 0)
    std[idx[ok]] = np.sqrt(d[ok]) / norms[idx[ok]]
    sd_n = np.where(ok, np.sqrt(np.abs(d)), np.nan)
    corr[np.ix_(idx, idx)] = cov_n / np.outer(sd_n, sd_n)
    return std, corr


def local_covariance(S: np.ndarray, sigma2: float) -> tuple[np.ndarray, np.ndarray]:
    """(standard deviations, correlation) of θ from (SᵀS)⁺ s² on the identifiable subspace."""
    n = S.shape[1]
    if not np.any(np.linalg.norm(S, axis=0) > 0):
        return np.full(n, np.inf), np.full((n, n), np.nan)
    Sn, norms, seen, h_inv, lost = _subspace(S)
    return _std_corr(h_inv * sigma2, norms, seen, lost)


def hac_meat(scores: np.ndarray, series: Sequence[Hashable],
             index: Sequence[float]) -> np.ndarray:
    """Ω = G/(G−1) Σ_series Σ_{t,τ} w(|t−τ|) g_t g_τᵀ of the per-row scores ``scores``
    (rows × parameters): rows with equal (series, index) are summed into one g_t, the g_t of
    a series ordered by index, Bartlett weights with :func:`bartlett_bandwidth`."""
    p = scores.shape[1]
    groups: dict[Hashable, dict[float, np.ndarray]] = {}
    for row, (s, t) in enumerate(zip(series, index, strict=True)):
        per = groups.setdefault(s, {})
        per[t] = per.get(t, np.zeros(p)) + scores[row]
    omega = np.zeros((p, p))
    for per in groups.values():
        g = np.array([per[t] for t in sorted(per)])
        band = bartlett_bandwidth(len(g))
        omega += g.T @ g
        for lag in range(1, min(band, len(g) - 1) + 1):
            c = g[lag:].T @ g[:-lag]
            omega += (1.0 - lag / (band + 1.0)) * (c + c.T)
    n_series = len(groups)
    return omega * (n_series / (n_series - 1.0) if n_series > 1 else 1.0)


def fit_uncertainty(S: np.ndarray, r: np.ndarray, sigma2: float, series: Sequence[Hashable],
                    index: Sequence[float]) -> Uncertainty:
    """The local and the HAC standard deviations of a fit with residuals ``r`` and
    sensitivity ``S`` (rows of both labelled by ``series`` and ``index``, see the module),
    and the reported larger of the two."""
    n = S.shape[1]
    if not np.any(np.linalg.norm(S, axis=0) > 0):
        inf, nan = np.full(n, np.inf), np.full((n, n), np.nan)
        return Uncertainty(inf, nan, inf, inf)
    Sn, norms, seen, h_inv, lost = _subspace(S)
    local, _ = _std_corr(h_inv * sigma2, norms, seen, lost)
    omega = hac_meat(Sn * np.asarray(r)[:, None], series, index)
    hac, corr_hac = _std_corr(h_inv @ omega @ h_inv, norms, seen, lost)
    std = np.where(np.isfinite(local) & np.isfinite(hac), np.maximum(local, hac), np.inf)
    return Uncertainty(std, corr_hac, local, hac)

"""The parameter covariance of a fit from its residuals' sensitivity (PHYSICS.md §5)."""

from __future__ import annotations

import numpy as np

#: an eigen-direction of the column-normalised information matrix below this fraction of the
#: largest eigenvalue is not identified (condition number 10¹²)
IDENTIFIABLE_RTOL = 1e-12


def _covariance(S: np.ndarray, sigma2: float) -> tuple[np.ndarray, np.ndarray]:
    """(standard deviations, correlation matrix) of θ from the sensitivity S = dr/dθ: the
    pseudo-inverse of SᵀS on its identifiable subspace. The columns are normalised first
    (so that the threshold does not depend on the parameters' scaling); an eigen-direction
    below :data:`IDENTIFIABLE_RTOL` of the largest is not identified, and a parameter with a
    share of more than 10⁻⁶ in such a direction gets an infinite standard deviation (its
    correlations NaN); a parameter the residuals do not depend on at all (a zero column,
    e.g. a multiplicative parameter that starts at 0) likewise."""
    n = S.shape[1]
    norms = np.linalg.norm(S, axis=0)
    seen = norms > 0
    std = np.full(n, np.inf)
    corr = np.full((n, n), np.nan)
    if not seen.any():
        return std, corr
    Sn = S[:, seen] / norms[seen]
    w, V = np.linalg.eigh(Sn.T @ Sn)
    keep = w > IDENTIFIABLE_RTOL * max(float(w.max()), 1e-300)
    cov_n = (V[:, keep] / w[keep]) @ V[:, keep].T * sigma2
    lost = np.sum(V[:, ~keep] ** 2, axis=1) > 1e-6
    idx = np.flatnonzero(seen)
    d = np.diag(cov_n)
    ok = (~lost) & (d > 0)
    std[idx[ok]] = np.sqrt(d[ok]) / norms[idx[ok]]
    sd_n = np.where(ok, np.sqrt(np.abs(d)), np.nan)
    c = cov_n / np.outer(sd_n, sd_n)
    corr[np.ix_(idx, idx)] = c
    return std, corr

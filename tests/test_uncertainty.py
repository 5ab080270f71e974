"""The HAC sandwich of :mod:`hydrodesign.identification.uncertainty` against Monte Carlo truth.

A straight line fitted to G series of T points (a fit's runs and their frequencies), with
residuals that are white or AR(1) along each series: the true standard deviation of the
estimates is their spread over replicates. For white residuals the local covariance
(SᵀS)⁻¹s² and the sandwich are both right; for correlated ones (model error that spans
neighbouring frequencies) the local one is too narrow by the known factor √((1 − ρ)/(1 + ρ))
for a mean and the sandwich recovers most of it (Newey & West's Bartlett kernel is biased low
at small bandwidths, Andrews 1991).
"""

from __future__ import annotations

import numpy as np
import pytest

from hydrodesign.identification.uncertainty import bartlett_bandwidth, fit_uncertainty

T, G, REPLICATES = 23, 6, 400


def spread_and_estimates(rho: float, seed: int = 1):
    """(true σ of the fitted (intercept, slope), mean local σ, mean HAC σ) over replicates."""
    rng = np.random.default_rng(seed)
    f = np.logspace(0, 2, T)
    x = np.tile(np.log(f), G)
    X = np.column_stack([np.ones_like(x), x])
    series, index = np.repeat(np.arange(G), T), np.tile(f, G)
    est, local, hac = [], [], []
    for _ in range(REPLICATES):
        e = np.empty((G, T))
        e[:, 0] = rng.standard_normal(G)
        for t in range(1, T):
            e[:, t] = rho * e[:, t - 1] + np.sqrt(1 - rho ** 2) * rng.standard_normal(G)
        y = 1.0 + 0.5 * x + e.ravel()
        th = np.linalg.lstsq(X, y, rcond=None)[0]
        r = y - X @ th
        u = fit_uncertainty(X, r, float(r @ r) / (len(y) - 2), series, index)
        est.append(th)
        local.append(u.local)
        hac.append(u.hac)
        assert np.all(u.std >= np.maximum(u.local, u.hac) - 1e-15)
    return np.std(est, axis=0), np.mean(local, axis=0), np.mean(hac, axis=0)


def test_white_residuals_both_estimates_are_right():
    true, local, hac = spread_and_estimates(0.0)
    assert local / true == pytest.approx([1.0, 1.0], abs=0.1)
    assert hac / true == pytest.approx([1.0, 1.0], abs=0.12)


def test_correlated_residuals_the_sandwich_widens_where_the_local_one_is_too_narrow():
    rho = 0.5
    true, local, hac = spread_and_estimates(rho)
    # a mean of AR(1) residuals: the local σ is short by about √((1 − ρ)/(1 + ρ)) = 0.58
    assert np.all(local / true < 0.7)
    assert np.all(hac / true > 0.8) and np.all(hac / true < 1.1)


def test_bandwidth_rule():
    """Newey & West (1994): ⌊4 (T/100)^{2/9}⌋, at least one lag."""
    assert [bartlett_bandwidth(n) for n in (1, 23, 100, 1000)] == [1, 2, 4, 6]


def test_unseen_parameter_has_infinite_deviation():
    S = np.column_stack([np.linspace(0, 1, 10), np.zeros(10)])
    u = fit_uncertainty(S, np.linspace(-1, 1, 10), 1.0, [0] * 10, range(10))
    assert np.isfinite(u.std[0]) and np.isinf(u.std[1])

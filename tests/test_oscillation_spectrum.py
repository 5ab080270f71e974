"""The periodogram of the limit-cycle search (:func:`hydrodesign.identification.validate.
sustained_oscillation`) against its definition |Σ_n y_n e^(−2πj f τ_n)|, evaluated directly."""

from __future__ import annotations

import numpy as np
import pytest

from hydrodesign.identification.validate import _amplitude_spectrum


def _direct(tau: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    return np.abs(np.exp(-2j * np.pi * np.outer(grid, tau)) @ y)


@pytest.mark.parametrize("n", [2001, 3000])
def test_uniform_samples_give_the_dft_on_the_search_grid(n):
    """A recorded run (2 kHz, starting at 0.3 s): the FFT route equals the direct sum at
    every grid frequency f₀ + k/(20 T), f₀ off the FFT's bins, to rounding."""
    rng = np.random.default_rng(n)
    t = 0.3 + np.arange(n) / 2000.0
    y = np.sin(2 * np.pi * 11.3 * t) + 0.3 * rng.standard_normal(n)
    tau = t - t[0]
    grid = np.arange(2.0 / 3.0, 40.0, 1.0 / (20.0 * tau[-1]))
    exact = _direct(tau, y, grid)
    assert np.max(np.abs(_amplitude_spectrum(tau, y, grid) - exact)) < 1e-10 * exact.max()


def test_non_uniform_samples_take_the_direct_sum():
    rng = np.random.default_rng(3)
    tau = np.sort(rng.uniform(0.0, 1.0, 700))
    tau -= tau[0]
    y = np.cos(2 * np.pi * 40.0 * tau)
    grid = np.arange(4.0, 200.0, 1.0 / (20.0 * tau[-1]))
    assert np.allclose(_amplitude_spectrum(tau, y, grid), _direct(tau, y, grid),
                       rtol=1e-12, atol=1e-9)

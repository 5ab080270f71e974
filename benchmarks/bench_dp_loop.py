"""Benchmark: the robust ΔP-loop NLP (Ipopt, exact CasADi gradients) against a derivative-free
optimiser (scipy Nelder–Mead on an exact-penalty form) on the same problem.

Problem: :func:`hydrodesign.control.dp_loop.dp_problem` on the embedded default at three piston
positions (maximise log ω_b subject to |S| ≤ 2, |T| ≤ 2 on the grid and |L(jω_b)| ≥ 1 for every
plant), the same start (the best proportional gain) and bounds. The baseline minimises
f(z) + ρ·Σ max(0, −g(z)) with ρ = 100 (exact penalty: the constrained optimum is a minimiser for
ρ above the largest multiplier), bounds by clipping, evaluating the same CasADi functions
numerically. Printed: both optima (target bandwidth and the achieved worst-case crossover, Hz),
the largest constraint violation of each, and last the ratio of wall-clock times.

    python benchmarks/bench_dp_loop.py
"""

from __future__ import annotations

import time

import numpy as np
import scipy.optimize

from hydrodesign.control.dp_loop import (
    FixedStructure,
    _design,
    best_proportional_gain,
    dp_problem,
    robust_dp_loop,
)
from hydrodesign.control.loops import freq_grid
from hydrodesign.control.plant import NAMES, plant_cases, stroke_positions
from hydrodesign.modelfile import load_model


def main() -> None:
    _, info = load_model(None)
    dae = info.dae
    cases = plant_cases(dae, stroke_positions(dae, 3))
    st = FixedStructure()
    w = freq_grid(1.0, 3000.0, 300)

    t0 = time.perf_counter()
    ip = robust_dp_loop(cases, st, w=w)
    t_ipopt = time.perf_counter() - t0

    t0 = time.perf_counter()
    K0 = best_proportional_gain(cases, 2.0, 2.0, w, NAMES)
    F, G, scale, z0, lb, ub = dp_problem(cases, st, 2.0, 2.0, w, NAMES, K0)

    def penalty(z: np.ndarray) -> float:
        z = np.clip(z, lb, ub)
        g = np.array(G(z)).ravel()
        return float(F(z)) + 100.0 * float(np.sum(np.maximum(0.0, -g)))
    res = scipy.optimize.minimize(penalty, z0, method="Nelder-Mead",
                                  options={"maxfev": 20000, "xatol": 1e-6, "fatol": 1e-9,
                                           "adaptive": True})
    z = np.clip(res.x, lb, ub)
    nm = _design(cases, st, scale, z, K0, w, NAMES, res.message, 0.0, 2.0)
    t_nm = time.perf_counter() - t0
    viol_nm = float(np.max(np.maximum(0.0, -np.array(G(z)).ravel())))
    zi = np.array([np.log(ip.params[n] / scale[n]) for n in st.names]
                  + [np.log(ip.target_hz)])
    viol_ip = float(np.max(np.maximum(0.0, -np.array(G(zi)).ravel())))
    print(f"Ipopt:       target {ip.target_hz:8.2f} Hz, worst-case crossover "
          f"{ip.bandwidth_hz:8.2f} Hz, max violation {viol_ip:.1e}, stable {ip.stable}, "
          f"{t_ipopt:.2f} s ({ip.status})")
    print(f"Nelder-Mead: target {nm.target_hz:8.2f} Hz, worst-case crossover "
          f"{nm.bandwidth_hz:8.2f} Hz, max violation {viol_nm:.1e}, stable {nm.stable}, "
          f"{t_nm:.2f} s ({res.nfev} evaluations)")
    print(f"time ratio Nelder-Mead / Ipopt: {t_nm / t_ipopt:.1f}")


if __name__ == "__main__":
    main()

"""Benchmark: the PIH cushion design, NLP (CasADi collocation + Ipopt, exact derivatives) vs.
a derivative-free search (scipy Nelder–Mead) on the same objective.

Both minimise Σ_j â_j/a*_j over the design scenarios (PHYSICS.md §7) for the default model:
the NLP with the constraints (pressure limit, final speed, monotone peg) in the collocation
problem, the baseline through :meth:`CushionProblem.evaluate` — forward simulation (CVODES) of
each scenario with penalties for the constraints — starting from the same initial geometry,
in the same scaled variables, until Nelder–Mead's tolerances or ``MAXFEV`` evaluations.
Printed: both optima (evaluated by the same forward-simulation objective), the evaluation
counts, and last the ratio of wall-clock times measured in this run.

    python benchmarks/bench_cushion.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize

from hydrodesign.cushion import CushionProblem, CushionSpec, design_scenarios, valve_equivalent
from hydrodesign.cushion.design import design_vector
from hydrodesign.modelfile import load_model

MAXFEV = 200


def main() -> None:
    system, info = load_model(None)
    spec = CushionSpec()
    valve = valve_equivalent(system, info.dae, spec)
    problem = CushionProblem(system, "pih", spec, design_scenarios(1000.0), valve, intervals=30)
    theta0 = design_vector(problem.guess)
    print(f"initial geometry: objective {problem.evaluate(theta0):.4f}")

    t0 = time.perf_counter()
    res = problem.solve()
    t_nlp = time.perf_counter() - t0
    f_nlp = problem.evaluate(design_vector(res.geometry))
    print(f"NLP ({res.status}): {t_nlp:.1f} s, NLP objective {res.objective:.4f}, "
          f"by simulation {f_nlp:.4f}")
    print("  peg diameters [mm]:", np.round(np.array(res.geometry.diameters) * 1e3, 4))

    scale = spec.bore
    count = [0]

    def fun(z: np.ndarray) -> float:
        count[0] += 1
        return problem.evaluate(z * scale)

    t0 = time.perf_counter()
    nm = minimize(fun, theta0 / scale, method="Nelder-Mead",
                  options={"maxfev": MAXFEV, "xatol": 1e-6, "fatol": 1e-4})
    t_nm = time.perf_counter() - t0
    print(f"Nelder-Mead: {t_nm:.1f} s, {count[0]} evaluations, objective {nm.fun:.4f} "
          f"({nm.message})")
    print("  peg diameters [mm]:", np.round(nm.x * scale * 1e3, 4))
    print(f"time ratio derivative-free / NLP: {t_nm / t_nlp:.1f}")


if __name__ == "__main__":
    main()

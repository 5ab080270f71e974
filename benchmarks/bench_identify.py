"""Benchmark: the grey-box SIDF fit (Ipopt, exact CasADi derivatives) against
``scipy.optimize.least_squares`` with finite-difference Jacobians on the same problem.

Problem: a virtual-rig campaign of the nominal model of ``../shared/data/example_c`` with the
bulk modulus −10 %, the mass +5 % and both pilot frequencies −8 % (the acceptance case of
``tests/test_identify.py``), fitted from the nominal start. The baseline minimises the same
weighted log-complex residual r(θ) (``GreyBoxFit.reduced_residual``: the trim and the FRF
solved by Newton inside each evaluation) with 2-point finite differences, trust-region
reflective, the same bounds. Printed: both optima (relative to the truth), both costs, the
wall-clock times and last their ratio (baseline / Ipopt; for Ipopt once for the solve alone and
once including the construction of the NLP with its exact Hessian, which dominates on this
6-parameter problem) measured in this run.

    python benchmarks/bench_identify.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import least_squares

from hydrodesign.identification import rig
from hydrodesign.identification.campaign import read_campaign
from hydrodesign.identification.fit import GreyBoxFit, fit_points
from hydrodesign.identification.rig_model import model_from_campaign
from hydrodesign.identification.sidf import estimate_sidf
from hydrodesign.modelfile import loads_model

PARAMS = ["valve.f_p1", "valve.f_p2", "valve.K_i", "valve.h_m", "actuator.E", "actuator.M"]


def problem():
    """(nominal DAE, truth DAE, fit points) of the acceptance case."""
    c0 = read_campaign("../shared/data/example_c")
    _, info = loads_model(model_from_campaign(c0), "nominal")
    nom = info.dae
    truth = nom.with_parameters(**{
        "actuator.E": 0.90 * nom.parameter_value("actuator.E"),
        "actuator.M": 1.05 * nom.parameter_value("actuator.M"),
        "valve.f_p1": 0.92 * nom.parameter_value("valve.f_p1"),
        "valve.f_p2": 0.92 * nom.parameter_value("valve.f_p2")})
    camp = rig.virtual_campaign(truth, rig.identification_runs(nom), {}, sample_rate=2000.0)
    return nom, truth, fit_points(camp, estimate_sidf(camp), distortion_max=0.3)


def main() -> None:
    nom, truth, pts = problem()
    gb = GreyBoxFit(nom, pts, PARAMS)
    t0 = time.perf_counter()
    res = gb.solve()
    t_ipopt = time.perf_counter() - t0
    fun = gb.reduced_residual()
    lo, hi = gb.bounds
    t0 = time.perf_counter()
    ls = least_squares(fun, np.ones(len(PARAMS)), jac="2-point", bounds=(lo, hi),
                       method="trf", xtol=1e-10, ftol=1e-10)
    t_ls = time.perf_counter() - t0
    print(f"{'parameter':<14} {'truth':>12} {'Ipopt':>9} {'least_sq':>9}  (error vs truth)")
    for k, name in enumerate(PARAMS):
        tv = truth.parameter_value(name)
        print(f"{name:<14} {tv:12.5g} {100 * (res.params[name] / tv - 1):+8.2f}% "
              f"{100 * (ls.x[k] * gb.start[name] / tv - 1):+8.2f}%")
    print(f"Ipopt (exact):         cost {res.cost:.6g}, {res.iterations} iterations, "
          f"solve {res.seconds:.2f} s ({t_ipopt:.2f} s with building the NLP and its "
          f"exact Hessian), {res.status}")
    print(f"least_squares (FD):    cost {ls.cost:.6g}, {ls.nfev} evaluations, {t_ls:.2f} s, "
          f"{ls.message}")
    print(f"time ratio least_squares / Ipopt: {t_ls / res.seconds:.2f} (solve only), "
          f"{t_ls / t_ipopt:.2f} (Ipopt incl. building the NLP)")


if __name__ == "__main__":
    main()

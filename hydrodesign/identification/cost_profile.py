"""The standard deviations of a grey-box fit checked on the profile of its cost (:mod:`.fit`).

The local and HAC standard deviations (:mod:`.uncertainty`) assume a cost that is quadratic
in the parameters over the interval they report. The profile check (Venzon & Moolgavkar 1988,
*Appl. Stat.* 37:87) refits with one parameter held at θ̂ ± kσ: where the cost is quadratic,
each side rises by Δ± ≈ ½k²s²; on a flatter side (ρ = 2Δ/(k²s²) < 1) σ is widened to σ/√ρ,
the quadratic through that profile point, and checked once more there.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .fit_result import FitResult

#: the profile check holds each parameter at θ̂ ± this many σ: the reported 2σ interval is
#: the one checked
PROFILE_SIGMAS = 2.0


def with_profile(result: FitResult, solve: Callable[..., FitResult], names: Sequence[str],
                 tied: Mapping[str, str], k: float = PROFILE_SIGMAS) -> FitResult:
    """``result`` (the optimum of a fit of ``names``, ``tied`` parameters following theirs)
    with each finite standard deviation checked on the profile of the cost; ``solve(warm=,
    fixed=)``: the fit's solve against the result's points (SI values of warm starts and of
    held parameters). ``result.profile`` holds the final ρ of each side (at least 1 within
    the solver's tolerance once widened)."""
    warm = dict(result.params)
    base = solve(warm=warm)
    cost0 = min(base.cost, result.cost)
    unc = dict(result.uncertainty)
    profile: dict[str, tuple[float, float]] = {}
    for name in names:
        sd = unc.get(name, math.inf)
        if name in result.unseen or not (np.isfinite(sd) and sd > 0):
            continue
        for _ in range(2):
            rho = []
            for sign in (-1.0, 1.0):
                held = solve(warm=warm, fixed={name: result.params[name] + sign * k * sd})
                rho.append(2.0 * (held.cost - cost0) / (k * k * result.sigma2)
                           if held.converged else math.nan)
            profile[name] = (rho[0], rho[1])
            flattest = np.nanmin(rho) if np.isfinite(rho).any() else math.nan
            if not (flattest < 1.0):
                break
            sd /= math.sqrt(max(flattest, 1e-6))
        unc[name] = sd
    for t_name, src in tied.items():
        unc[t_name] = unc.get(src, 0.0)
    return dataclasses.replace(result, uncertainty=unc, profile=profile)

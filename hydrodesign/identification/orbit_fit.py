"""The grey-box fit on the model's periodic orbits: a first-order-consistent correction of the
quasi-linear fit.

The NLP of :class:`~.fit.GreyBoxFit` differentiates the model's *quasi-linear* describing
function G_ql (the equivalent linearisation about the trim). Where the response is far from
sinusoidal that is an approximation; the model's true describing function G_orb is that of its
periodic steady state (:mod:`.periodic`), whose derivatives ∂log G_orb/∂θ come from the
variational equations of the orbit (CasADi Jacobians, the orbit's start moving with θ:
:meth:`~.periodic.PeriodicResponse.harmonic_sensitivities`). Each pass k replaces, in the same
NLP (Ipopt, exact derivatives), every point's model log gain by

    log G_ql(θ) + [log G_orb(θ_k) − log G_ql(θ_k)] + [∂log G_orb/∂θ − ∂log G_ql/∂θ]_k (θ − θ_k),

which has the orbit's value and slope at θ_k (a first-order-consistent correction, as in
space mapping and multilevel optimisation; the constant term alone is the defect correction
the diagnosis uses, :func:`hydrodesign.diagnosis.calibration.defect_corrected`), and solves it from
θ_k. At a fixed point the residuals, the stationarity condition and the Jacobian of the
reported uncertainty are exactly those of the fit of the orbits' describing functions to the
SIDF. Converged when no parameter moves by more than :data:`ORBIT_STEP_TOL` of its standard
deviation in a pass, or the pass lowers the cost by less than :data:`ORBIT_COST_RTOL` of it.

Why: on example_c the quasi-linear DF of the smallest run's chamber pressures is up to
0.6 Np (5 dB) off the model's own orbit at 1 Hz: the main spool swings through its null
region (10–24 µm against a clearance of 1.5 µm), and the chambers' common mode (p₁ + p₂)/2 is
the small difference of two port flows. Fitted on the orbits with the chamber pressures,
every output of every stepped-sine run is within 1 dB / 5° (``tests/test_identify.py``).
With the constant correction alone
the iteration crept (contraction ≈ 0.75 a pass along C_lb/G_m, 14 passes) to a point that is
not the orbit fit's optimum (its stationarity is the quasi-linear Jacobian's): on the default
fit runs b came out at 2441 N s/m, 7 % above the force balance of the measured harmonics
(2280; the fit on the orbits: 2335), and a descent on the orbits' own cost from there still
lowered it by 12 %.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping

import numpy as np

from .data import Run
from .fit import FitResult, GreyBoxFit
from .periodic import OrbitGuess, OrbitSensitivities, run_gain_sensitivities
from .points import corrected_points

#: passes at most (each: the orbits of every fitted segment with their parameter
#: sensitivities, the quasi-linear Jacobian, and a warm-started Ipopt solve)
ORBIT_PASSES = 10
#: converged when every parameter's change in a pass is below this fraction of its σ
ORBIT_STEP_TOL = 0.1
#: or when a pass lowers the orbit fit's cost by less than this fraction of it (a flat valley
#: of correlated parameters, where halved steps of 0.2 σ change the cost by 1e-5 of it:
#: example_c's default fit runs)
ORBIT_COST_RTOL = 1e-4
#: halvings of a pass's step at most, where the full step does not lower the orbit fit's cost
ORBIT_HALVINGS = 4
#: the distortion (HOSIDF, module ``sidf``) below which a point enters a fit on the orbits:
#: the orbit's describing function carries the model's distortion, so a point is left out only
#: where its higher harmonics are as large as the first (example_c's most distorted admitted
#: point: a015's p_1 at 1 Hz, 0.84)
ORBIT_DISTORTION_MAX = 1.0
#: the actuator outputs a fit on the orbits uses: the chamber pressures one by one carry their
#: common mode, which ΔP does not (module docstring)
ORBIT_OUTPUTS = ("x_p", "dp", "a_p", "x_m", "p_1", "p_2")


@dataclasses.dataclass(frozen=True)
class OrbitPass:
    """One pass: the largest parameter change in σ, the largest |log(G_ql/G_orb)| over the
    points at the pass's start (Np), and the points whose orbit did not converge (they keep
    their measured gain and no correction)."""

    step_sigma: float
    defect: float
    no_orbit: int


#: per run, per segment frequency: where Newton starts the orbit
Starts = dict[str, dict[float, OrbitGuess]]
#: per run, per segment frequency: the orbit's start (SI) and its sensitivities (or none)
Found = dict[str, dict[float, tuple[np.ndarray, OrbitSensitivities | None]]]


def orbit_jacobian(fit: GreyBoxFit, params: Mapping[str, float], runs: Mapping[str, Run],
                   derivatives: bool = True, starts: Starts | None = None,
                   found: Found | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The describing function of the model's periodic steady state at each of ``fit``'s
    points with the fitted parameters at ``params`` (SI), and ∂log G/∂θ (complex, points ×
    fitted parameters, θ of :meth:`~.fit.GreyBoxFit.scaled`; a tied parameter counts for
    the one it is tied to; without ``derivatives`` the gains alone, the matrix NaN); NaN
    rows where the orbit did not converge. ``starts``: where Newton starts the orbits
    (:func:`predicted`, :func:`~.periodic.run_gain_sensitivities`); ``found`` receives this
    evaluation's orbits (their starts and sensitivities)."""
    names = list(fit.names)
    scales = list(fit.theta_scales())
    values = {**{n: float(fit.start[n]) for n in names}, **dict(params)}
    for t, src in fit.tied.items():
        names.append(t)
        scales.append(scales[fit.names.index(src)])
        values[t] = values[src]
    dae = fit.dae.with_parameters(**values)
    wanted: dict[str, list[str]] = {}
    for p in fit.points:
        outs = wanted.setdefault(p.run, [])
        if p.output not in outs:
            outs.append(p.output)
    gains: dict[tuple[str, str, float], tuple[complex, np.ndarray]] = {}
    for run, outs in wanted.items():
        for (o, f), v in run_gain_sensitivities(
                dae, runs[run], outs, names if derivatives else [],
                scales if derivatives else [], starts=(starts or {}).get(run),
                found=found.setdefault(run, {}) if found is not None else None).items():
            gains[(run, o, f)] = v
    n = len(fit.names)
    gain = np.full(len(fit.points), complex(math.nan, math.nan))
    dlog = np.full((len(fit.points), n), complex(math.nan, math.nan))
    for i, p in enumerate(fit.points):
        if (key := (p.run, p.output, p.frequency_hz)) in gains:
            g, d = gains[key]
            gain[i] = g
            if derivatives:
                dlog[i] = d[:n]
                for j, src in enumerate(fit.tied.values()):
                    dlog[i, fit.names.index(src)] += d[n + j]
    return gain, dlog


def predicted(fit: GreyBoxFit, found: Found, theta_from: np.ndarray,
              theta_to: np.ndarray | None = None) -> Starts:
    """Newton's starts at θ ``theta_to`` (default ``theta_from``) from the orbits ``found``
    at ``theta_from``: each start moved to first order, x₀ + (∂x₀/∂θ) Δθ, with the orbit's
    monodromy matrix as the first chord, where the orbit carries its sensitivities; the
    start itself otherwise (at the same θ it is the orbit: no Newton step at all)."""
    step = np.zeros(len(fit.names)) if theta_to is None else theta_to - theta_from
    # a tied parameter moves with the one it is tied to (orbit_jacobian's columns)
    step = np.concatenate([step, [step[fit.names.index(src)] for src in fit.tied.values()]])
    return {run: {f: (OrbitGuess(x0 + sens.start @ step, sens.monodromy) if sens is not None
                      else OrbitGuess(x0))
                  for f, (x0, sens) in orbits.items()}
            for run, orbits in found.items()}


def orbit_fit(fit: GreyBoxFit, first: FitResult, runs: Mapping[str, Run],
              passes: int = ORBIT_PASSES, progress: Callable[[str], None] | None = None
              ) -> tuple[FitResult, list[OrbitPass], bool]:
    """The fit on the orbits (module docstring) from the quasi-linear optimum ``first`` of
    ``fit``: the result at the start of the last pass, the passes, and whether the iteration
    converged (:data:`ORBIT_STEP_TOL`, :data:`ORBIT_COST_RTOL`) within ``passes``. Each
    pass's solve is a step of a descent on the orbit fit's own objective
    (:meth:`~.fit.GreyBoxFit.merit` with the orbits' gains): where it does not lower it, the
    step is halved (at most :data:`ORBIT_HALVINGS` times), since the corrected model is exact
    to first order only (full steps alone can cycle between two points several σ apart)."""
    names = fit.names
    params = {n: float(first.params[n]) for n in names if n in first.params}
    log: list[OrbitPass] = []
    # each evaluation's Newton starts from the orbits at the last accepted parameters,
    # moved to first order along the step (``predicted``)
    at_k: Found = {}
    orb, d_orb = orbit_jacobian(fit, params, runs, found=at_k)
    merit = fit.merit(params, orb)
    full_before = True
    for k in range(passes):
        ql, d_ql = fit.quasi_linear(params)
        d = d_orb - d_ql
        d[~np.all(np.isfinite(d), axis=1)] = 0.0  # no orbit: no correction
        theta_k = fit.scaled(params)
        targets = corrected_points(fit.points, ql, orb)
        sol = fit.solve(points=targets, warm=params, correction=(d, theta_k))
        full = fit.scaled(sol.params) - theta_k
        lam, trial, trial_merit = 1.0, params, merit
        for _ in range(ORBIT_HALVINGS + 1):
            trial = fit.unscaled(theta_k + lam * full)
            # the full step with its derivatives where the last pass took a full step (the
            # next pass starts from them; passes tend to repeat their kind of step)
            with_d = lam == 1.0 and full_before
            trial_found: Found = {}
            trial_orb, trial_d = orbit_jacobian(
                fit, trial, runs, derivatives=with_d,
                starts=predicted(fit, at_k, theta_k, theta_k + lam * full), found=trial_found)
            trial_merit = fit.merit(trial, trial_orb)
            if trial_merit <= merit:
                break
            lam *= 0.5
        else:
            lam = 0.0  # no descent along the step: the orbit fit is at its optimum
        # σ in θ's units (θ is affine in each parameter)
        sigma = np.array([sol.uncertainty.get(n, math.inf) for n in names]) / np.abs(
            fit.theta_scales())
        moved = [abs(s) / sd for s, sd in zip(lam * full, sigma, strict=True)
                 if np.isfinite(sd) and sd > 0]
        defect = np.abs(np.log(ql / orb))
        log.append(OrbitPass(max(moved, default=0.0),
                             float(np.nanmax(defect)) if np.isfinite(defect).any() else math.nan,
                             int(np.sum(~np.isfinite(orb)))))
        if progress is not None:
            progress(f"orbit fit pass {k + 1}/{passes}: step {lam:g}, largest change "
                     f"{log[-1].step_sigma:.2f} σ, cost {merit:.6g} -> "
                     f"{trial_merit if lam else merit:.6g}")
        # converged: the accepted step is below ORBIT_STEP_TOL σ or lowers the cost by less
        # than ORBIT_COST_RTOL of it; or no step along the corrected model's lowers the
        # cost and that model's own step is within 1σ
        full_sigma = max((abs(s) / sd for s, sd in zip(full, sigma, strict=True)
                          if np.isfinite(sd) and sd > 0), default=0.0)
        settled = (log[-1].step_sigma < ORBIT_STEP_TOL
                   or merit - trial_merit < ORBIT_COST_RTOL * merit) if lam > 0.0 \
            else full_sigma < 1.0
        if lam == 0.0 or settled or k == passes - 1:
            # the result where the correction was formed, whose residuals and Jacobian are
            # the orbits' exactly; the last pass's step (below ORBIT_STEP_TOL σ, or lowering
            # the cost by less than ORBIT_COST_RTOL of it, when converged) is not taken
            at = fit.evaluate(params, targets, (d, theta_k), sol.converged,
                              f"{sol.status} (on the periodic orbits)", sol.iterations)
            return fit.with_profile(at, targets, (d, theta_k)), log, settled
        params, merit = trial, trial_merit
        if lam == 1.0 and full_before:
            orb, d_orb, at_k = trial_orb, trial_d, trial_found
        else:  # the derivatives at the accepted step, its orbits found already
            at_k = {}
            orb, d_orb = orbit_jacobian(fit, params, runs, found=at_k, starts=predicted(
                fit, trial_found, fit.scaled(params)))
        full_before = lam == 1.0
    return first, log, False

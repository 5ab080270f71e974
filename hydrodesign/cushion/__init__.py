"""Model-based cushioning design (PHYSICS.md §7, issue 7): scenarios, the design NLP, naive
baselines, validation by full non-linear simulation and design files.

Typical use::

    system, info = load_model(None)
    out = optimise(system, info.dae, "pih")        # DesignRun: design, validations, baselines
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from hydrodesign.components.cushion import HoleGeometry, PegGeometry
from hydrodesign.core.system import Dae, System

from .design import CushionProblem, DesignResult, equal_holes, initial_geometry, naive_of
from .designfile import read_design, write_design
from .model import (
    CushionSpec,
    Scenario,
    design_scenarios,
    find_actuator,
    unseen_scenarios,
    valve_equivalent,
)
from .validate import Validation, energy_balance, validate, validate_all


@dataclass
class DesignRun:
    """A design with its validations on the design and unseen scenarios and the baseline's."""

    spec: CushionSpec
    design: DesignResult
    validations: list[Validation]
    unseen: list[Validation]
    baseline: PegGeometry | HoleGeometry
    baseline_validations: list[Validation]
    #: PIH: the best straight taper (its two diameters optimised by the same NLP, scenarios
    #: and constraints), the tuned baseline a profile must beat
    taper: PegGeometry | None = None
    taper_validations: list[Validation] = field(default_factory=list)
    #: CDH: the best equally spaced equal holes (their one diameter optimised by the same NLP,
    #: scenarios and constraints), the tuned baseline the hole pattern must beat
    equal_holes: HoleGeometry | None = None
    equal_holes_validations: list[Validation] = field(default_factory=list)
    #: the NLP's pressure bound [Pa] after the limit rounds of :func:`within_limits`
    p_design: float = float("nan")

    def limits_met(self) -> bool:
        """Every validation of the design (design and unseen scenarios) within the limits."""
        return all(limits_met(v, self.spec) for v in self.validations + self.unseen)


#: the final speed is met to the integration's resolution of the end cap crossing
SPEED_TOLERANCE = 1.01


def limits_met(v: Validation, spec: CushionSpec) -> bool:
    """One validation reaches the end within the peak-pressure and the final-speed limits."""
    return (v.reached_end and v.peak_pressure <= spec.p_max
            and v.final_speed <= spec.v_final * SPEED_TOLERANCE)


def within_limits(solve: Callable[[CushionSpec, PegGeometry | HoleGeometry | None],
                                  DesignResult],
                  system: System, spec: CushionSpec, scenarios: list[Scenario],
                  rounds: int = 3, progress: Callable[[str], None] | None = None
                  ) -> tuple[DesignResult, list[Validation], float]:
    """Design, validate by full simulation, and while a design scenario's peak pressure or
    final speed exceeds its limit tighten the NLP's bound by the excess ratio and re-solve
    from the last geometry (at most ``rounds`` solves): the design model resolves the
    pressure at its collocation points and differs from the full model, so the full model
    decides. If a tighter bound has no solution the last design stays and its validations
    show the excess (:meth:`DesignRun.limits_met` flags it). Returns (result, validations,
    the pressure bound of the result)."""
    bound, guess = spec, None
    for k in range(rounds):
        try:
            trial = solve(bound, guess)
        except RuntimeError:
            if k == 0:
                raise
            break       # the tighter bound is infeasible: the last design stays, flagged
        result, guess = trial, trial.geometry
        vals = validate_all(system, result.geometry, spec, scenarios, progress=progress)
        p_over = max(v.peak_pressure for v in vals) / spec.p_max
        v_over = max(v.final_speed for v in vals) / spec.v_final
        p_design = bound.p_design
        if all(limits_met(v, spec) for v in vals) or k == rounds - 1:
            break
        bound = replace(bound, pressure_margin=1.0 - (1.0 - bound.pressure_margin)
                        / max(p_over, 1.0) * (0.99 if p_over > 1.0 else 1.0),
                        v_final=bound.v_final / max(v_over, 1.0)
                        * (0.99 if v_over > SPEED_TOLERANCE else 1.0))
        if progress:
            progress(f"limits: peak pressure {p_over:.2f} x, final speed {v_over:.2f} x the "
                     f"limit; re-solve")
    return result, vals, p_design


def optimise(system: System, dae: Dae, kind: str, spec: CushionSpec | None = None,
             progress: Callable[[str], None] | None = None) -> DesignRun:
    """Design (NLP in the penetration domain, the worst ratio of peak deceleration to a*
    minimised, the limits checked by full simulation, :func:`within_limits`), validate on
    design and unseen scenarios, validate the naive design and the tuned baseline (PIH: the
    best straight taper, CDH: the best equal holes)."""
    spec = spec or CushionSpec()
    m = find_actuator(system).values["M"]
    scs = design_scenarios(m)
    valve = valve_equivalent(system, dae, spec)

    def solve(bound: CushionSpec, guess):
        result = CushionProblem(system, kind, bound, scs, valve, guess=guess).solve(progress)
        if result.status != "solved":
            raise RuntimeError(f"cushion design NLP ({kind}): {result.status}")
        return result

    result, vals, p_design = within_limits(solve, system, spec, scs, progress=progress)
    unseen = validate_all(system, result.geometry, spec, unseen_scenarios(m))
    base = naive_of(result.geometry, spec)
    base_vals = validate_all(system, base, spec, scs)
    run = DesignRun(spec, result, vals, unseen, base, base_vals, p_design=p_design)
    if progress:
        progress("best straight taper" if kind == "pih" else "best equal holes")
    if kind == "pih":
        run.taper, run.taper_validations = _tuned(best_taper, system, spec, scs, valve,
                                                  progress)
    else:
        run.equal_holes, run.equal_holes_validations = _tuned(
            best_equal_holes, system, spec, scs, valve, progress)
    return run


def _tuned(design, system: System, spec: CushionSpec, scenarios, valve, progress):
    """A tuned baseline (``design``: :func:`best_taper` or :func:`best_equal_holes`) with its
    limits met as the design's (:func:`within_limits`), and its validations."""
    result, vals, _ = within_limits(
        lambda bound, guess: design(system, bound, scenarios, valve, guess), system, spec,
        scenarios, progress=progress)
    return result.geometry, vals


def best_taper(system: System, spec: CushionSpec, scenarios, valve,
               guess: PegGeometry | None = None) -> DesignResult:
    """The best straight-taper peg: the design NLP with two profile knots (nose and root
    diameter), the same scenarios, limits and objective."""
    result = CushionProblem(system, "pih", replace(spec, knots=2), scenarios, valve,
                            guess=guess).solve()
    if result.status != "solved":
        raise RuntimeError(f"cushion design NLP (straight taper): {result.status}")
    return result


#: penalty weight of the equal-hole search: 1 % over a limit costs 10 a*, so the search keeps
#: to the limits wherever a diameter meets them
PENALTY = 1e3


def best_equal_holes(system: System, spec: CushionSpec, scenarios, valve,
                     guess: HoleGeometry | None = None, grid: int = 10) -> DesignResult:
    """The best CDH of ``spec.holes`` equally spaced equal holes (:func:`equal_holes`, the
    throttle of the design's guess): the one diameter by a bounded scalar search on the design
    model's forward simulation (:meth:`CushionProblem.evaluate`: the design NLP's objective
    on the same scenarios, its limits as steep penalties, :data:`PENALTY`), the best of a
    log-spaced grid refined by Brent's method between its neighbours. A scalar search rather
    than the NLP: with all holes tied to one diameter, Ipopt finds no feasible point from the
    guess."""
    import time

    import numpy as np
    from scipy.optimize import minimize_scalar

    from .design import HOLE_MAX, HOLE_MIN, WEB

    t0 = time.perf_counter()
    if guess is None:
        ideal = initial_geometry("cdh", system, spec, valve, max(sc.mass for sc in scenarios))
        guess = equal_holes(spec, float(sum(math.pi * d * d / 4 for d in ideal.diameters)),
                            ideal.throttle)
    problem = CushionProblem(system, "cdh", spec, scenarios, valve, guess=guess)
    n, L = len(guess.diameters), spec.length
    d_hi = min(HOLE_MAX, L / n - WEB, 2.0 * (L - 2e-3 - guess.positions[-1]))

    def cost(d: float) -> float:
        return problem.evaluate(np.array([*guess.positions, *([d] * n)]), weight=PENALTY)

    ds = np.geomspace(HOLE_MIN, d_hi, grid)
    costs = [cost(d) for d in ds]
    k = int(np.argmin(costs))
    best = minimize_scalar(cost, bounds=(ds[max(k - 1, 0)], ds[min(k + 1, grid - 1)]),
                           method="bounded", options={"xatol": 1e-5})
    d, value = (float(best.x), float(best.fun)) if best.fun <= costs[k] else (ds[k], costs[k])
    return DesignResult(replace(guess, diameters=(float(d),) * n), guess, list(scenarios), [],
                        [], float(value), "solved", time.perf_counter() - t0)


__all__ = ["CushionProblem", "CushionSpec", "DesignResult", "DesignRun", "Scenario",
           "Validation", "best_equal_holes", "best_taper", "design_scenarios", "energy_balance",
           "limits_met", "naive_of", "optimise", "read_design", "unseen_scenarios", "validate",
           "validate_all", "valve_equivalent", "within_limits", "write_design"]

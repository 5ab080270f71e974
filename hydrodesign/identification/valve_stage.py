"""The valve stage of a two-stage identification (PHYSICS.md §5): the pilot sections, the
main-loop gain, the pilot flow gain that fades with the opening (if the model has the effect
``pilot_flow_gain``) and the pilot-flow limit fitted to the valve-alone stepped-sine runs.
Used by ``hydrodesign identify`` and by the diagnosis's calibration.

The fading share ``valve.r_pg`` is fitted additively over :data:`FADING_SHARE_RANGE` (a share
may be zero; below 1 the flow keeps growing with the opening). Why the effect: on example_c's
valve runs the loop gain falls as the pilot opens (the 2 % run alone fits with a higher K_i
than the 10 % run), which a constant pilot gain cannot follow (5° off at 94 Hz); with the
effect every run is within 1 dB / 5° up to 100 Hz (``tests/test_identify.py``). The hard
limit is then not determined and held: the fading curve is the saturation the data show.

One fit of all parameters on every given valve point, the pilot-flow limit ``valve.v_m_max``
over the wide range :data:`VELOCITY_LIMIT_RANGE` about the model's value (fitted through its
describing function at the measured spool amplitude, ``GreyBoxFit(df_pilot=True)``), the
others within 1/4 … 4 × the model's values (``bounds_about="model"``, the calibration) or
their start values (``"start"``, ``identify``), from the first of two starts whose fit
converges:

1. a linear pre-fit (every parameter but the limit) on the small-amplitude runs up to
   100 Hz: the valve-alone runs except the largest, at most the two smallest (ranked by
   their largest measured spool amplitude), where the pilot flow stays below its limit;
2. the model's own values (``model_start``; ``identify`` uses the pre-fit's start only).

If a fit's points do not determine the limit (standard deviation above half its value: no
run reaches it), it is held at the model's value and the rest refitted.

Why the wide range: the datasheet sizing of the limit (v_m_max = K_i, the main-spool
velocity at full pilot command) is a guess, up to 6× off on the example campaigns, so the
default bounds do not reach it; held within them the limit ends at its bound and the pilot
sections take up the large run's saturation, which the held-out runs then miss. Why the
fallback: on campaigns with few valve amplitudes the fit from the pre-fit may not converge.
Why two kinds of bounds: about the model's values ``identify``'s fit of example_c's valve
runs from its pre-fit runs to a bound and does not converge, so ``identify`` bounds about
the start; the diagnosis's calibration keeps the bounds about the model, under which its
refits of the study campaigns converge. Why the hold: a single small valve run does not
reach the limit, and a limit fitted to it is far too low for larger runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hydrodesign.core.system import Dae

from .fit import FitResult, GreyBoxFit
from .points import FitPoint

VELOCITY_LIMIT = "valve.v_m_max"
#: range of the pilot-flow limit, factors on the model's value (module docstring); the
#: other parameters keep the bounds 1/4 … 4
VELOCITY_LIMIT_RANGE = (0.02, 4.0)
#: the fading share of the pilot flow gain (effect pilot_flow_gain), fitted additively
FADING_SHARE = "valve.r_pg"
#: range of the fading share of the pilot flow gain (effect pilot_flow_gain; a share, below 1
#: so that the flow keeps growing with the opening)
FADING_SHARE_RANGE = (0.0, 0.9)
#: highest frequency of the linear pre-fit [Hz]
LINEAR_F_MAX = 100.0
#: the limit is not seen by the points when its standard deviation exceeds this fraction of
#: its value; it is then held at its start
UNSEEN = 0.5


def small_runs(points: Sequence[FitPoint]) -> list[str]:
    """The valve-alone runs of the linear pre-fit: all but the largest (ranked by the largest
    measured spool amplitude of their points), at most the two smallest; the only run if
    there is one."""
    size: dict[str, float] = {}
    for p in points:
        size[p.run] = max(size.get(p.run, 0.0), abs(p.spool_amplitude))
    ranked = sorted(size, key=lambda r: size[r])
    return ranked[:max(1, min(2, len(ranked) - 1))]


def _share_bounds(dae: Dae, names: Sequence[str]) -> dict[str, tuple[float, float, float]]:
    """Additive bounds (scale, lower, upper) of the fading share, if fitted."""
    if FADING_SHARE not in names:
        return {}
    return {FADING_SHARE: (max(dae.parameter_value(FADING_SHARE), 0.05),
                           *FADING_SHARE_RANGE)}


def fit_valve_stage(dae: Dae, points: Sequence[FitPoint], names: Sequence[str],
                    max_iter: int = 200, eps_floor: float = 0.005, prefit: bool = True,
                    model_start: bool = True, bounds_about: str = "model"
                    ) -> tuple[FitResult, GreyBoxFit, Dae]:
    """The fit of the module docstring on the valve-alone ``points``; returns the kept fit's
    result, its NLP and the Dae at its start (whose values the result's ``fitted_dae``
    extends). ``prefit`` / ``model_start``: which starts are tried (the model's values alone
    if no pre-fit is possible); ``bounds_about``: ``"model"`` or ``"start"`` (module
    docstring)."""
    if bounds_about not in ("model", "start"):
        raise ValueError(f"bounds_about: 'model' or 'start', not {bounds_about!r}")
    names = [n for n in names if n in dae.parameter_names]
    starts = []
    if prefit and VELOCITY_LIMIT in names:
        lin = [n for n in names if n != VELOCITY_LIMIT]
        chosen = set(small_runs(points))
        pts_lin = [p for p in points if p.run in chosen and p.frequency_hz <= LINEAR_F_MAX]
        if pts_lin and lin:
            pre = GreyBoxFit(dae, pts_lin, lin, eps_floor=eps_floor,
                             additive=_share_bounds(dae, lin)).solve(max_iter=max_iter)
            if pre.converged:
                starts.append(dae.with_parameters(**pre.params))
    if model_start or not starts:
        starts.append(dae)
    about_model: dict[str, tuple[float, float, float]] = {}
    for n in names:
        v = dae.parameter_value(n)
        lo, hi = VELOCITY_LIMIT_RANGE if n == VELOCITY_LIMIT else (0.25, 4.0)
        about_model[n] = (abs(v), *sorted((lo * v, hi * v)))
    about_model.update(_share_bounds(dae, names))
    # bounds about the start: GreyBoxFit's default 1/4 … 4 ×, the limit's range as above
    about_start = {k: v for k, v in about_model.items()
                   if k in (VELOCITY_LIMIT, FADING_SHARE)}
    additive = about_model if bounds_about == "model" else about_start
    tried: list[tuple[FitResult, GreyBoxFit, Dae]] = []
    for start in starts:
        fit = GreyBoxFit(start, points, names, eps_floor=eps_floor, additive=additive)
        res = fit.solve(max_iter=max_iter)
        if VELOCITY_LIMIT in names and not res.uncertainty.get(VELOCITY_LIMIT, math.inf) < \
                UNSEEN * abs(res.params[VELOCITY_LIMIT]):
            # the points do not show the limit (no run reaches it): held at the model's value
            res = fit.solve(max_iter=max_iter,
                            fixed={VELOCITY_LIMIT: dae.parameter_value(VELOCITY_LIMIT)})
        if res.converged:  # the first start whose fit converges (the pre-fit's, if any)
            return res, fit, start
        tried.append((res, fit, start))
    return min(tried, key=lambda t: t[0].cost)

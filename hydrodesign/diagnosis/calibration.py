"""Calibration of the nominal model before the diagnosis, in the two stages of
``hydrodesign identify`` (:func:`hydrodesign.identification.identify`, PHYSICS.md §5): the valve
parameters on the valve-alone runs, then the actuator parameters (and the valve's port width,
which only the actuator runs see) on the actuator runs, the valve fixed at its stage-1 values.

The valve stage is :func:`~hydrodesign.identification.valve_stage.fit_valve_stage`, as in
``identify``. Fitting the valve on its own data first keeps the valve's pilot dynamics from
trading off against the hydraulic resonance (seen on ``example_a``: fitted in one stage, the
valve-alone gap at 100–250 Hz stayed at 3 dB), so that ordinary parameter error is not
mistaken for a missing effect.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from hydrodesign.core.system import Dae
from hydrodesign.identification.fit import FitPoint, FitResult, GreyBoxFit, StaticPoint
from hydrodesign.identification.pipeline import ACTUATOR_PARAMETERS, VALVE_PARAMETERS
from hydrodesign.identification.valve_stage import fit_valve_stage

#: the parameters calibrated by default: both stages of ``hydrodesign identify``
DEFAULT_NOMINAL: tuple[str, ...] = (*VALVE_PARAMETERS, *ACTUATOR_PARAMETERS)
EPS_FLOOR = 0.005


def stage_of(name: str) -> str:
    """``"valve"`` for a parameter of the valve stage (those of ``identify``'s valve stage and
    any other ``valve.*`` parameter except the port width), else ``"actuator"``."""
    if name in VALVE_PARAMETERS:
        return "valve"
    if name in ACTUATOR_PARAMETERS:
        return "actuator"
    return "valve" if name.startswith("valve.") else "actuator"


@dataclasses.dataclass
class Calibration:
    """The calibrated parameters (SI), the stage fits, the calibrated Dae."""

    params: dict[str, float]
    stages: list[tuple[str, FitResult]]
    dae: Dae

    @property
    def converged(self) -> bool:
        return all(r.converged for _, r in self.stages)

    @property
    def train_gap(self) -> float:
        """RMS noise-normalised residual over the training points of both stages."""
        sq = []
        for _, r in self.stages:
            g = np.array([p.gain for p in r.points])
            ratio = r.model_gain / g
            w = np.array([max(p.eps, EPS_FLOOR) for p in r.points])
            sq.append(np.log(np.abs(ratio)) ** 2 / w ** 2 + np.angle(ratio) ** 2 / w ** 2)
        if not sq:
            return math.nan
        v = np.concatenate(sq)
        return float(math.sqrt(np.sum(v) / (2 * v.size)))


def calibrate(dae: Dae, points: Sequence[FitPoint], params: Sequence[str],
              max_iter: int = 200,
              correct: Callable[[Dae, Sequence[FitPoint], np.ndarray], list[FitPoint]]
              | None = None,
              refine: Callable[[Dae], dict[str, float]] | None = None,
              statics: Sequence[StaticPoint] = ()) -> Calibration:
    """The two-stage fit of ``params`` on the training ``points`` (module docstring). A stage
    without points or parameters is skipped. ``correct(dae, points, model_gain)``: the
    actuator stage is refitted once, from the same start, on the points it returns for the
    first fit's model and its quasi-linear gains (the diagnosis's defect correction,
    :func:`hydrodesign.diagnosis.core.defect_corrected`: the actuator runs are where the
    quasi-linear model's describing functions are approximate). The valve runs that reach
    the pilot-flow limit are approximate too, but a corrected valve refit was measured to be
    fragile (on ``example_c``, from one of two near-equal first fits the corrected refit took
    the main-loop gain to 1.7 and the held-out gap to 30 noise units; from the other it gave
    7.3), so the valve stage stays as measured. ``refine(dae)``: after that, values of
    actuator-stage parameters fitted elsewhere (the diagnosis: the viscous friction on the
    large-amplitude run, :data:`hydrodesign.diagnosis.core.TIME_CALIBRATED`); the stage's
    other parameters are refitted with them held. ``statics``: rest values fitted with the
    actuator stage (:class:`~hydrodesign.identification.fit.StaticPoint`)."""
    current = dae
    out: dict[str, float] = {}
    stages: list[tuple[str, FitResult]] = []
    for setup in ("valve", "actuator"):
        names = [n for n in params if stage_of(n) == setup and n in current.parameter_names
                 and current.uses(n)]
        pts = [p for p in points if p.setup == setup]
        if not names or not pts:
            continue
        # one NLP per stage: the refits below change its targets or hold parameters; the
        # valve stage as identify fits it (identification.valve_stage: the linear valve on
        # the small runs first, the pilot-flow limit over its wide range)
        if setup == "valve":
            res, fit, current = fit_valve_stage(current, pts, names, max_iter, EPS_FLOOR)
        else:
            fit = GreyBoxFit(current, pts, names, eps_floor=EPS_FLOOR, statics=statics)
            res = fit.solve(max_iter=max_iter)
        # what the stage's fit held (a pilot-flow limit its points do not show)
        kept = {n: current.parameter_value(n) for n in names if n not in res.params}
        if correct is not None and setup == "actuator":
            pts = correct(current.with_parameters(**res.params), pts, res.model_gain)
            res = fit.solve(max_iter=max_iter, points=pts, fixed=kept)
        held = refine(current.with_parameters(**res.params)) if (
            refine is not None and setup == "actuator") else {}
        rest = [n for n in names if n not in held and n not in kept]
        if held and rest:
            res = fit.solve(max_iter=max_iter, points=pts, fixed={**kept, **held})
        stages.append((setup, res))
        out.update({**res.params, **held})
        current = current.with_parameters(**res.params, **held)
    return Calibration(out, stages, current)

"""Stage 2 of the diagnosis, the calibration of the nominal model, in the two stages of
``hydrodesign identify`` (:func:`hydrodesign.identification.identify`, PHYSICS.md §5): the
valve parameters on the valve-alone training runs, then the actuator parameters (and the
valve's port width, which only the actuator runs see) on the actuator training runs, the
valve fixed at its stage-1 values, so that ordinary parameter error is not mistaken for a
missing effect.

The valve stage is :func:`~hydrodesign.identification.valve_stage.fit_valve_stage`, as in
``identify``: fitting the valve on its own data first keeps the valve's pilot dynamics from
trading off against the hydraulic resonance. The actuator stage is refitted once on
defect-corrected points (:func:`defect_corrected`), and the time-calibrated parameters
(``DiagnosisSettings.time_calibrated``: the viscous friction) are fitted on the large run's
training window instead (:func:`time_calibrated`), the rest of the stage refitted with them
held; the training runs' rest values are fitted with the actuator stage. The refits of the
candidates (:mod:`.refits`) use the same two devices.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from hydrodesign.core.system import Dae
from hydrodesign.identification.data import Run
from hydrodesign.identification.fit import FitResult, GreyBoxFit
from hydrodesign.identification.pipeline import ACTUATOR_PARAMETERS, VALVE_PARAMETERS
from hydrodesign.identification.points import FitPoint, StaticPoint, corrected_points
from hydrodesign.identification.valve_stage import fit_valve_stage

from . import timedomain as td
from .candidates import factor_range
from .gap import evaluate, simulated_sidf
from .settings import DEFAULTS, DiagnosisSettings
from .split import Split

#: the parameters calibrated by default: both stages of ``hydrodesign identify``
DEFAULT_NOMINAL: tuple[str, ...] = (*VALVE_PARAMETERS, *ACTUATOR_PARAMETERS)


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
    eps_floor: float = DEFAULTS.eps_floor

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
            w = np.array([max(p.eps, self.eps_floor) for p in r.points])
            sq.append(np.log(np.abs(ratio)) ** 2 / w ** 2 + np.angle(ratio) ** 2 / w ** 2)
        if not sq:
            return math.nan
        v = np.concatenate(sq)
        return float(math.sqrt(np.sum(v) / (2 * v.size)))


def defect_corrected(dae: Dae, points: Sequence[FitPoint], runs: dict[str, Run],
                     sample_rate: float, ql: np.ndarray | None = None,
                     eps_floor: float = DEFAULTS.eps_floor) -> list[FitPoint]:
    """The training points with the quasi-linear model's describing-function error at
    ``dae`` taken out: G'_meas = G_meas · G_ql(θ)/G_sim(θ), G_ql the quasi-linear SIDF of
    :class:`GreyBoxFit` (:func:`~hydrodesign.diagnosis.gap.evaluate`), G_sim the SIDF of the
    non-linear simulation of the point's run (:func:`~hydrodesign.diagnosis.gap.simulated_sidf`),
    both at the parameters of ``dae``.

    Why (a defect correction, as in iterated defect correction for discretisations): the
    quasi-linear model is what the NLP can differentiate, but its describing functions are
    approximations where the motion is not sinusoidal (a spool under a seal friction's
    stick-slip, a chamber near tank pressure, the resonance of a lightly damped mode), so
    the quasi-linear optimum is biased. The ratio G_ql/G_sim changes slowly with θ, so a fit
    of the quasi-linear model to the corrected points lands near the parameters whose
    *simulated* SIDF fits the measured one — the view the held-out score uses. A point whose
    simulation fails keeps its measured value. ``ql``: the quasi-linear gains at ``dae`` when
    known (a fit's ``model_gain`` at its optimum), else evaluated."""
    if ql is None:
        ql = evaluate(dae, points, eps_floor).model_gain
    return corrected_points(points, ql, simulated_sidf(dae, points, runs,
                                                      sample_rate).model_gain)


def time_calibrated(dae: Dae, start: Dae, names: Sequence[str], train_w: Sequence[td.Window],
                    sample_rate: float,
                    settings: DiagnosisSettings = DEFAULTS) -> dict[str, float]:
    """The time-calibrated parameters (``settings.time_calibrated``) among ``names`` fitted
    on the time-domain training windows ``train_w``
    (:func:`~hydrodesign.diagnosis.timedomain.refine_scalar`), one after the other from
    ``dae``, each in its range about its value in ``start`` (the model's own value, so that
    the range does not drift with earlier fits); nothing without training windows. Used by
    the calibration and after every candidate's refit."""
    out: dict[str, float] = {}
    for k in settings.time_calibrated if train_w else ():
        if k in names:
            out[k], _ = td.refine_scalar(dae, k, *factor_range(start.parameter_value(k)),
                                         train_w, sample_rate, settings=settings)
            dae = dae.with_parameters(**{k: out[k]})
    return out


def calibrate(dae: Dae, points: Sequence[FitPoint], params: Sequence[str],
              max_iter: int = DEFAULTS.calibration_max_iter,
              correct: Callable[[Dae, Sequence[FitPoint], np.ndarray], list[FitPoint]]
              | None = None,
              refine: Callable[[Dae], dict[str, float]] | None = None,
              statics: Sequence[StaticPoint] = (),
              eps_floor: float = DEFAULTS.eps_floor) -> Calibration:
    """The two-stage fit of ``params`` on the training ``points`` (module docstring). A stage
    without points or parameters is skipped. ``correct(dae, points, model_gain)``: the
    actuator stage is refitted once, from the same start, on the points it returns for the
    first fit's model and its quasi-linear gains (:func:`defect_corrected`: the actuator
    runs are where the quasi-linear model's describing functions are approximate). The valve
    runs that reach the pilot-flow limit are approximate too, but a corrected valve refit is
    fragile (from near-equal first fits it can carry the main-loop gain far off), so the
    valve stage stays as first fitted. ``refine(dae)``: after that, values of actuator-stage
    parameters fitted elsewhere (:func:`time_calibrated`); the stage's other parameters are
    refitted with them held. ``statics``: rest values fitted with the actuator stage
    (:class:`~hydrodesign.identification.points.StaticPoint`)."""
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
            res, fit, current = fit_valve_stage(current, pts, names, max_iter, eps_floor)
        else:
            fit = GreyBoxFit(current, pts, names, eps_floor=eps_floor, statics=statics)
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
    return Calibration(out, stages, current, eps_floor)


def calibrate_nominal(dae: Dae, data: Split, params: Sequence[str],
                      settings: DiagnosisSettings = DEFAULTS) -> Calibration:
    """The diagnosis's calibration of ``dae`` on the training data of ``data``: the
    two-stage fit of ``params`` (:func:`calibrate`) with ``settings.defect_iterations``
    defect corrections of the actuator stage, the time-calibrated parameters fitted on the
    training window and the training runs' rest values fitted with the actuator stage."""
    train_w = data.windows_of("train")

    def correct(d: Dae, pts: Sequence[FitPoint], ql: np.ndarray) -> list[FitPoint]:
        return defect_corrected(d, pts, data.runs, data.sample_rate, ql, settings.eps_floor)

    def refine(d: Dae) -> dict[str, float]:
        return time_calibrated(d, dae, params, train_w, data.sample_rate, settings)
    return calibrate(dae, data.points_train, params, settings.calibration_max_iter,
                     correct=correct if settings.defect_iterations else None, refine=refine,
                     statics=data.statics, eps_floor=settings.eps_floor)

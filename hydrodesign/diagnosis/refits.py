"""Stage 5 of the diagnosis, the refits: one candidate (or a candidate on top of those
already selected) fitted on the training data and scored on the held-out data.

A :class:`RefitTask` carries everything a refit needs (plain data, so that it pickles to a
worker of :func:`hydrodesign.sweep.sweep`); :func:`refit` returns a :class:`RefitResult`.
The steps of one refit:

1. the model with the candidates applied (:func:`build_extended`), the calibration's and the
   selected candidates' values fixed, the newest candidate's parameters and the
   actuator-stage parameters fitted on the training SIDF with the training runs' rest
   values; a candidate that adds a resonance (line length, base stiffness, a sensor lag)
   is fitted from several starts (``Candidate.starts``), the lowest training cost kept
   (:func:`fit_from_starts`);
2. a candidate parameter the SIDF cannot determine (standard deviation above
   ``DiagnosisSettings.undetermined_sd`` of its value, e.g. the pump flow of a sagging
   supply, which a linearisation at zero mean flow does not see) or that the SIDF fit puts
   at a bound of its range is fitted on the time-domain training window instead: one by a
   log grid and bounded Brent (:func:`~hydrodesign.diagnosis.timedomain.refine_scalar`);
   several, all of the candidate's together with the time-calibrated nominal parameters, by
   a grid on the first and Nelder–Mead (:func:`~hydrodesign.diagnosis.timedomain.refine_joint`)
   (:func:`refine_in_time`);
3. the other parameters refitted on the defect-corrected training points, the time-refined
   ones held (:func:`corrected_refit`);
4. the time-calibrated nominal parameters (the viscous friction) refined on the training
   window as in the calibration;
5. the held-out score (:func:`~hydrodesign.diagnosis.gap.score_model`) and which of the
   candidate's parameters ended at a bound of their range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence

from hydrodesign.core.system import Dae, System
from hydrodesign.identification.data import Run
from hydrodesign.identification.fit import FitResult, GreyBoxFit
from hydrodesign.identification.points import FitPoint, StaticPoint

from . import timedomain as td
from .calibration import defect_corrected, time_calibrated
from .candidates import LIBRARY, Candidate, factor_range, library
from .gap import Score, gap_of, score_model
from .settings import DEFAULTS, DiagnosisSettings


def system_factory(model_text: str, where: str) -> Callable[[], System]:
    """A function that builds the (unflattened) System of ``model_text`` anew."""
    from hydrodesign.modelfile import loads_model

    def make() -> System:
        system, _ = loads_model(model_text, where, flatten=False)
        return system
    return make


def build_extended(model_text: str, where: str, names: Sequence[str],
                   lib: Mapping[str, Candidate] | None = None) -> tuple[Dae, dict[str, float]]:
    """The model with the candidates ``names`` of ``lib`` (default :data:`LIBRARY`) applied;
    (dae, start values of their params)."""
    lib = LIBRARY if lib is None else lib
    system = system_factory(model_text, where)()
    starts: dict[str, float] = {}
    for n in names:
        lib[n].extend(system)
    dae = system.flatten()
    for n in names:
        c = lib[n]
        if c.tie is not None:
            dae = c.tie(dae)
        starts.update({k: float(f(dae)) for k, f in c.params.items()})
    return dae.with_parameters(**starts), starts


def known(dae: Dae, values: Mapping[str, float]) -> dict[str, float]:
    """The entries of ``values`` that are parameters of ``dae``."""
    names = set(dae.parameter_names)
    return {k: v for k, v in values.items() if k in names}


@dataclasses.dataclass(frozen=True)
class RefitTask:
    """One refit: the nominal model (``model`` text, ``where`` for messages), the candidates
    ``names`` applied to it (the last one is fitted, the others are the selected ones),
    ``fixed`` the values fitted before (the calibrated valve stage and the selected
    candidates), ``hold`` the selected candidates' parameters that the time domain fitted
    (held at their values: the SIDF cannot see them), ``nominal_params`` the nominal
    parameters refitted with the candidate, the training and held-out SIDF points, the
    time-domain windows, the training runs' rest values, the runs to simulate (None: the
    held-out SIDF by the quasi-linear model, no defect correction), the campaign's
    ``[rig]`` facts and highest SIDF frequency (which decide the candidates,
    :func:`~hydrodesign.diagnosis.candidates.library`) and the settings."""

    model: str
    where: str
    names: list[str]
    fixed: dict[str, float]
    nominal_params: list[str]
    train: list[FitPoint]
    held: list[FitPoint]
    sample_rate: float
    windows: list[td.Window] = dataclasses.field(default_factory=list)
    hold: dict[str, float] = dataclasses.field(default_factory=dict)
    statics: list[StaticPoint] = dataclasses.field(default_factory=list)
    runs: dict[str, Run] | None = None
    facts: dict[str, float] | None = None
    f_measured: float | None = None
    settings: DiagnosisSettings = DEFAULTS

    def library(self) -> dict[str, Candidate]:
        """The candidates of this task's campaign."""
        return library(self.facts, self.f_measured, self.settings)


@dataclasses.dataclass(frozen=True)
class RefitResult:
    """What a refit ends with: the fitted parameters (the candidates' and the nominal ones
    refitted with them), the held-out :class:`~hydrodesign.diagnosis.gap.Score`, the training
    gap of the last fit (against its defect-corrected points), whether the fit converged and
    its status, the candidate parameters fitted in the time domain and those at a bound of
    their range (``DiagnosisSettings.bound_tol``)."""

    names: list[str]
    params: dict[str, float]
    score: Score
    gap_train: float
    converged: bool
    status: str
    refined_in_time: list[str] = dataclasses.field(default_factory=list)
    at_bound: list[str] = dataclasses.field(default_factory=list)

    @property
    def gap_after(self) -> float:
        """The held-out gap of the refitted model (∞ when it could not be evaluated)."""
        return self.score.gap


def refit(task: RefitTask) -> RefitResult:
    """:func:`fit_and_score`, with a candidate model that cannot be evaluated (no
    equilibrium at a run's operating point, e.g. an opening limit on top of a selected
    overlap) reported as a failed refit (not converged, gap ∞, ``status`` saying why)
    instead of ending the diagnosis."""
    from hydrodesign.core.simulate import SimulationError
    from hydrodesign.core.trim import TrimError

    try:
        return fit_and_score(task)
    except (TrimError, SimulationError) as exc:
        return RefitResult(list(task.names), {}, Score.failed(), math.inf, False,
                           f"failed: {type(exc).__name__}: {str(exc)[:160]}")


def fit_from_starts(dae: Dae, train: Sequence[FitPoint], fitted: Sequence[str],
                    newest: Candidate | None, starts: dict[str, float],
                    statics: Sequence[StaticPoint] = (),
                    settings: DiagnosisSettings = DEFAULTS) -> tuple[FitResult, GreyBoxFit]:
    """The training fit (with the rest values ``statics``) and its NLP; for a candidate with
    start factors (``Candidate.starts``) one fit per factor of its parameters' start, within
    the same bounds (start/4 … 4·start, as additive parameters), the converged one with the
    lowest training cost kept. One NLP serves all the factors (``GreyBoxFit.solve_starts``:
    the starts are data of the NLP), left at the best start, which the later refits of the
    candidate reuse."""
    factors = newest.starts if newest is not None else ()
    if not factors:
        fit = GreyBoxFit(dae, train, fitted, eps_floor=settings.eps_floor, statics=statics)
        return fit.solve(max_iter=settings.refit_max_iter), fit
    own = [k for k in newest.params if k in fitted]
    tries = [({k: f * starts[k] for k in own},
              {k: (f * starts[k], *factor_range(starts[k])) for k in own}) for f in factors]
    fit = GreyBoxFit(dae, train, fitted, eps_floor=settings.eps_floor, start=tries[0][0],
                     additive=tries[0][1], restart=own, statics=statics)
    return fit.solve_starts(tries, max_iter=settings.refit_max_iter), fit


def log_distance(v: float, lo: float, hi: float) -> float:
    """Log-distance of ``v`` from the nearer end of [lo, hi] (same sign); 0 outside the range
    (a parameter the SIDF fitted within its factor bounds but outside the candidate's
    explicit range, ``Candidate.ranges``, e.g. a precharge above the supply pressure, counts
    as at a bound)."""
    a, b = sorted((abs(lo), abs(hi)))
    if not a <= abs(v) <= b:
        return 0.0
    return min(abs(math.log(v / lo)), abs(math.log(v / hi)))


@dataclasses.dataclass
class _Refit:
    """The state of one refit between its steps: the extended model at the fixed values, its
    start values, the parameters fitted, the newest candidate, the fit and its NLP, the
    current parameters and the model at them."""

    dae: Dae
    starts: dict[str, float]
    fitted: list[str]
    newest: Candidate | None
    res: FitResult
    fit: GreyBoxFit
    params: dict[str, float]
    fdae: Dae

    @property
    def newest_params(self) -> list[str]:
        return list(self.newest.params) if self.newest is not None else []

    def span(self, k: str) -> tuple[float, float]:
        """The range of the newest candidate's parameter ``k``."""
        return self.newest.range_of(self.dae, k, self.starts.get(k, self.params[k]))


def refine_in_time(r: _Refit, train_w: Sequence[td.Window], sample_rate: float,
                   settings: DiagnosisSettings) -> list[str]:
    """Step 2 (module docstring): the newest candidate's parameters that the SIDF cannot
    determine or puts at a bound (by the selection's own test, ``bound_tol``, an explicit
    range included) fitted on the training windows; a candidate with several parameters has
    them all refined together once one needs it (they trade), from their starts (the SIDF
    having said nothing of them) and with the time-calibrated nominal parameters (on a large
    motion the viscous friction trades with a sagging supply). Updates ``r``; returns the
    names refined."""
    res, params = r.res, r.params
    refined = [k for k in r.newest_params if train_w and (
        not res.uncertainty.get(k, math.inf) < settings.undetermined_sd * abs(params[k])
        or k in res.at_bound or log_distance(params[k], *r.span(k)) < settings.bound_tol)]
    if refined and len(r.newest_params) > 1:
        refined = list(r.newest_params)
    if len(refined) == 1:
        k = refined[0]
        params[k], _ = td.refine_scalar(r.fdae, k, *r.span(k), train_w, sample_rate,
                                        settings=settings)
        r.fdae = r.fdae.with_parameters(**{k: params[k]})
    elif refined:
        spans = {k: r.span(k) for k in refined}
        spans.update({k: factor_range(r.dae.parameter_value(k))
                      for k in settings.time_calibrated if k in r.fitted})
        found, _ = td.refine_joint(r.fdae.with_parameters(**{k: r.starts[k] for k in refined}),
                                   spans, train_w, sample_rate, anchored=r.newest.anchored,
                                   settings=settings)
        params.update(found)
        r.fdae = r.fdae.with_parameters(**found)
    return refined


def corrected_refit(r: _Refit, task: RefitTask, refined: Sequence[str],
                    hold: Mapping[str, float]) -> list[str]:
    """Step 3 (module docstring): the parameters not refined in time refitted on the
    defect-corrected training points, in the same NLP (for a candidate with several starts:
    that of the best start), started from the fit before the correction (the correction is
    a small change of the targets). A refit that does not converge is no fit (its trim
    constraints are violated) and is discarded when the fit before it converged. Updates
    ``r``; returns notes for the status."""
    notes: list[str] = []
    for _ in range(task.settings.defect_iterations if task.runs else 0):
        pts = defect_corrected(r.fdae, task.train, task.runs, task.sample_rate,
                               None if refined else r.res.model_gain, task.settings.eps_floor)
        held = {k: r.params[k] for k in refined}
        new = r.fit.solve(max_iter=task.settings.refit_max_iter, points=pts, fixed=held,
                          warm={k: v for k, v in r.params.items() if k in r.res.params})
        if not new.converged and r.res.converged:
            notes.append(f"defect-corrected refit discarded ({new.status})")
            break
        r.res = new
        r.params = {**new.params, **held, **hold}
        r.fdae = r.dae.with_parameters(**r.params)
    return notes


def fit_and_score(task: RefitTask) -> RefitResult:
    """Fit the model with the candidates ``task.names`` on the training data and score it on
    the held-out data (the steps of the module docstring)."""
    settings = task.settings
    names = list(task.names)
    lib = task.library()
    dae, starts = build_extended(task.model, task.where, names, lib)
    hold = known(dae, task.hold)
    dae = dae.with_parameters(**{**known(dae, task.fixed), **hold})
    own = [k for n in names for k in lib[n].params]
    fitted = [k for k in dict.fromkeys([*task.nominal_params, *own])
              if k in set(dae.parameter_names) and k not in hold and dae.uses(k)]
    newest = lib[names[-1]] if names else None
    res, fit = fit_from_starts(dae, task.train, fitted, newest, starts, task.statics, settings)
    r = _Refit(dae, starts, fitted, newest, res, fit, {**dict(res.params), **hold},
               res.fitted_dae)
    train_w = [w for w in task.windows if w.role == "train"]
    refined = refine_in_time(r, train_w, task.sample_rate, settings)
    notes = corrected_refit(r, task, refined, hold)
    nominal = time_calibrated(r.fdae, dae, [k for k in fitted if k not in r.newest_params],
                              train_w, task.sample_rate, settings)
    r.params.update(nominal)
    r.fdae = r.fdae.with_parameters(**nominal)
    bound = [k for k in r.newest_params
             if log_distance(r.params[k], *r.span(k)) < settings.bound_tol]
    score = score_model(r.fdae, task.held, task.windows, task.sample_rate, task.runs, settings)
    return RefitResult(names, r.params, score, gap_of(r.res, settings.eps_floor),
                       r.res.converged, "; ".join([r.res.status, *notes]), refined, bound)


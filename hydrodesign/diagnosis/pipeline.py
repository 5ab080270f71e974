"""Sim-to-real gap diagnosis: where the gap lies, which unmodelled effect causes it, how far it
shrinks once that effect is added (built on ``hydrodesign.identification``, PHYSICS.md §5).

:func:`diagnose` runs the stages in this order, each a module of its own:

1. **split** (:mod:`.split`): the stepped-sine runs of each setup dealt alternately to a
   training and a held-out set by amplitude, the large-amplitude run and the step runs as
   time-domain windows (:mod:`.timedomain`: the large run's first segment trains, its
   following segments are held out, the step runs are reported);
2. **calibrate** (:mod:`.calibration`): the nominal model's valve parameters on the
   valve-alone training runs, then its actuator parameters on the actuator training runs
   (defect-corrected once, the viscous friction on the training window, the rest values
   with them), so that ordinary parameter error is not mistaken for a missing effect;
3. **gap** (:mod:`.gap`): the calibrated model's held-out gap in noise units,
   gap = √(½ g_f² + ½ g_t²) of the simulated SIDF and the time-domain windows;
4. **localise** (:mod:`.localisation`): the held-out residuals grouped by signal, octave
   band, amplitude and position and ranked by their share of gap²;
5. **refit** (:mod:`.refits`): each candidate of the campaign's library
   (:func:`~hydrodesign.diagnosis.candidates.library`) refitted on the training data with
   the actuator-stage parameters (the valve stage stays calibrated), its parameters that
   the SIDF cannot see fitted in the time domain, and scored on the held-out data;
6. **select** (:mod:`.selection`): greedy forward selection under the significance rule
   with a one-step lookahead for two effects that mask each other, rounds of refits on top
   of the selected candidates, and whether the remaining gap is explained;
7. the :class:`~hydrodesign.diagnosis.result.Diagnosis`: the regions before and after, every
   candidate's score, the selection, the step runs simulated on both models.

Every threshold is a field of :class:`~hydrodesign.diagnosis.settings.DiagnosisSettings`
(``settings=``). The refits of a round run through :func:`hydrodesign.sweep.sweep`
(processes or a dask cluster; ``scheduler="serial"`` for a loop in this process); progress is
reported through ``progress``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence

from hydrodesign.errors import InputError
from hydrodesign.identification.data import Campaign

from . import timedomain as td
from .calibration import DEFAULT_NOMINAL, Calibration, calibrate_nominal, stage_of
from .candidates import LIBRARY, Candidate, library, listed_line_resonance
from .gap import Score, score_model
from .localisation import Region, regions
from .refits import RefitResult, RefitTask, build_extended, known, refit
from .result import Diagnosis
from .selection import RefitRound, Selection, explained_by, forward_selection
from .settings import DEFAULTS, DiagnosisSettings
from .split import Split, median_amplitude, split


def nominal_model_text(campaign: Campaign) -> str:
    """The diagnosis's default nominal model: the campaign's ``[rig]`` facts with the default
    nominal structure (``identification.rig_model.model_from_campaign``) — the reduced
    three-stage valve with its pilot dynamics and a constant pilot flow gain up to the
    pilot-flow limit (``pilot_gain=False``), *ideal critical-centre ports* (no radial
    clearance: a port geometry the facts do not state is not assumed), the actuator with the
    listed viscous friction and bearing leakage, lines as volume, constant supply, ideal
    sensors, the cavitation floor of the oil — and the valve's null leakage as a laminar
    conductance G_m of the lands (Merritt's practical critical-centre valve, ``valve.G_m``):
    with ``valve.internal_leakage`` listed, the conductance that passes the stated flow alone
    (``rig_model.null_leakage_setting``), otherwise Merritt's for the seed's 2 µm clearance.
    It is calibrated with the bearing leakage."""
    from hydrodesign.identification.rig_model import model_from_campaign

    return model_from_campaign(campaign, clearance=0.0, pilot_gain=False, null_leakage=True,
                               cavitation=True)


def candidates_of(campaign: Campaign, data: Split, pool: Sequence[str],
                  settings: DiagnosisSettings,
                  say: Callable[[str], None]) -> tuple[dict[str, Candidate], list[str]]:
    """The campaign's candidate library (those whose size the ``[rig]`` facts fix take it
    from them, :func:`~hydrodesign.diagnosis.candidates.library`) and the names of ``pool``
    in it (a listed line far above the band of the data is no candidate)."""
    lib = library(campaign.rig, data.f_measured, settings)
    for n in [n for n in pool if n not in lib]:
        say(f"{n}: not a candidate here (the listed lines' first resonance, "
            f"{listed_line_resonance(campaign.rig):.0f} Hz, lies far above the highest SIDF "
            f"frequency, {data.f_measured:.0f} Hz)")
    return lib, [n for n in pool if n in lib]


def refit_point(point: dict[str, RefitTask]) -> RefitResult:
    """:func:`~hydrodesign.diagnosis.refits.refit` of the sweep point ``{"task": task}`` (the
    points of :func:`hydrodesign.sweep.sweep` are mappings)."""
    return refit(point["task"])


def refit_rounds(campaign: Campaign, model_text: str, where: str, data: Split,
                 cal: Calibration, nominal_params: Sequence[str], settings: DiagnosisSettings,
                 scheduler, workers: int | None) -> RefitRound:
    """``refit_round(selected, hold, pool, round)`` of the selection: one :class:`RefitTask`
    per candidate of ``pool`` on top of ``selected``, run through
    :func:`hydrodesign.sweep.sweep`. The refits start from the model's own values of the
    actuator-stage parameters and from the candidates' start values (the fit bounds each
    parameter to [1/4, 4] × its start, so starting from an earlier fit would let the bounds
    drift); the valve stage stays fixed at its calibration."""
    from hydrodesign.sweep import sweep

    valve_fixed = {k: v for k, v in cal.params.items() if stage_of(k) == "valve"}
    actuator_params = [n for n in nominal_params if stage_of(n) == "actuator"]

    def refit_round(selected: list[str], hold: dict[str, float], pool: list[str],
                    rnd: int) -> list[RefitResult]:
        tasks = [RefitTask(model=model_text, where=where, names=[*selected, n],
                           fixed=valve_fixed, nominal_params=actuator_params,
                           train=data.points_train, held=data.points_held,
                           sample_rate=data.sample_rate, windows=data.windows, hold=hold,
                           statics=data.statics, runs=data.runs, facts=dict(campaign.rig),
                           f_measured=data.f_measured, settings=settings) for n in pool]
        return sweep(refit_point, [{"task": t} for t in tasks], scheduler=scheduler,
                     workers=workers, desc=f"diagnose round {rnd}")
    return refit_round


def simulated_steps(model_text: str, where: str, data: Split, cal: Calibration,
                    sel: Selection, lib: dict[str, Candidate], settings: DiagnosisSettings,
                    say: Callable[[str], None]
                    ) -> tuple[list[td.SignalResidual], list[td.SignalResidual]]:
    """The step runs (reported windows) simulated on the calibrated and on the final model."""
    steps = data.windows_of("report")
    if not steps:
        return [], []
    say(f"simulating the {len(steps)} step runs (reported)")
    signals = settings.step_signals
    nominal = td.residuals(cal.dae, steps, data.sample_rate, signals, settings)
    if not sel.selected:
        return nominal, nominal
    dae, _ = build_extended(model_text, where, sel.selected, lib)
    final = td.residuals(dae.with_parameters(**known(dae, sel.params)), steps,
                         data.sample_rate, signals, settings)
    return nominal, final


def diagnose(campaign: Campaign, model_text: str | None = None, where: str = "<model>",
             candidates: Iterable[str] | None = None,
             train: Sequence[str] | None = None, held: Sequence[str] | None = None,
             f_max: float | None = None, max_effects: int = 2,
             nominal_params: Sequence[str] = DEFAULT_NOMINAL,
             scheduler=None, workers: int | None = None, n_regions: int = 12,
             progress: Callable[[str], None] | None = None,
             time_domain: bool = True,
             settings: DiagnosisSettings = DEFAULTS) -> Diagnosis:
    """Diagnose the sim-to-real gap of ``campaign`` (the stages of the module docstring).

    ``model_text``: the nominal model (TOML text; default: built from the campaign's ``[rig]``
    facts by :func:`nominal_model_text`);
    ``candidates``: names from the library (default: all); ``train``/``held``: run files
    (default :func:`~hydrodesign.diagnosis.split.split_runs`); ``f_max``: highest SIDF
    frequency used; ``nominal_params``: the model's own parameters calibrated (split into the
    valve and the actuator stage by :func:`~hydrodesign.diagnosis.calibration.stage_of`);
    ``time_domain``: use the time-domain windows (default); ``scheduler`` / ``workers``:
    where the refits run (:func:`hydrodesign.sweep.sweep`; ``"serial"`` for a loop in this
    process); ``settings``: the thresholds."""
    from hydrodesign.modelfile import loads_model

    t_start = time.perf_counter()
    say = progress or (lambda s: None)
    if model_text is None:
        model_text = nominal_model_text(campaign)
        where = f"nominal model of {campaign.name}"
    pool = list(LIBRARY if candidates is None else candidates)
    for n in pool:
        if n not in LIBRARY:
            raise InputError(f"candidate {n!r} is not in the library ({', '.join(LIBRARY)})")
    # 1. split
    data = split(campaign, train, held, f_max, time_domain, settings, say)
    lib, pool = candidates_of(campaign, data, pool, settings, say)
    # 2. calibrate
    _, info = loads_model(model_text, where)
    dae0 = info.dae
    nominal_params = [n for n in nominal_params if n in dae0.parameter_names and dae0.uses(n)]
    say("calibrating the nominal model: valve stage, then actuator stage")
    cal = calibrate_nominal(dae0, data, nominal_params, settings)
    # 3. gap
    say("scoring the calibrated model on the held-out data")
    score0 = score_model(cal.dae, data.points_held, data.windows, data.sample_rate,
                         data.held_runs, settings)
    say(f"nominal gap {score0.gap:.3g} (SIDF {score0.g_f:.3g}, time {score0.g_t:.3g})")
    # 4. localise
    regions0 = regions(score0.sidf, campaign, score0.time, data.windows, settings)
    # 5. refit and 6. select: rounds of refits on top of the selected candidates
    refit_round = refit_rounds(campaign, model_text, where, data, cal, nominal_params,
                               settings, scheduler, workers)
    sel = forward_selection(pool, cal.params, score0, cal.train_gap, refit_round,
                            max_effects, say, lib, settings)
    explained = explained_by(sel.score, attributed=bool(sel.selected), settings=settings)
    steps_nominal, steps_final = simulated_steps(model_text, where, data, cal, sel, lib,
                                                 settings, say)
    seconds = time.perf_counter() - t_start
    say(f"selected: {', '.join(sel.selected) or 'nothing'}; remaining gap "
        f"{sel.score.gap:.3g} ({'explained' if explained else 'unexplained'}); "
        f"{seconds:.0f} s")
    # 7. the Diagnosis
    return result_of(campaign, data, cal, score0, regions0, sel, explained, n_regions,
                     seconds, steps_nominal, steps_final, settings)


def result_of(campaign: Campaign, data: Split, cal: Calibration, score0: Score,
              regions0: list[Region], sel: Selection, explained: bool, n_regions: int,
              seconds: float, steps_nominal: list[td.SignalResidual],
              steps_final: list[td.SignalResidual],
              settings: DiagnosisSettings) -> Diagnosis:
    """The :class:`Diagnosis` of the stages' results: the candidates significant first, then
    by their gap after the refit; the regions of both models cut to ``n_regions``."""
    final = sel.score
    return Diagnosis(
        campaign=campaign.name, nominal_gap=score0.gap, regions=regions0[:n_regions],
        candidates=sorted(sel.scores.values(), key=lambda c: (not c.significant, c.gap_after)),
        selected=sel.selected, remaining_gap=final.gap, explained=bool(explained),
        train_runs=data.train, held_runs=data.held, calibration=dict(cal.params),
        final_params=sel.params,
        remaining_regions=regions(final.sidf, campaign, final.time, data.windows,
                                  settings)[:n_regions],
        nominal_train_gap=cal.train_gap, final_train_gap=sel.train_gap,
        nominal_gap_sidf=score0.g_f, nominal_gap_time=score0.g_t, remaining_gap_sidf=final.g_f,
        remaining_gap_time=final.g_t, windows=[w.name for w in data.windows],
        nominal_score=score0, final_score=final,
        levels={r.file: median_amplitude(r) for r in campaign.runs}, seconds=seconds,
        steps_nominal=steps_nominal, steps_final=steps_final)

"""Sim-to-real gap diagnosis: where the gap lies, which unmodelled effect causes it, how far it
shrinks once that effect is added (issue 5).

Procedure (built on ``hydrodesign.identification``, PHYSICS.md §5):

1. split: the stepped-sine runs of each setup (valve alone; actuator) sorted by piston position
   and excitation amplitude, alternately to a *training* and a *held-out* set (first to
   training), so that both span the amplitudes and positions; step runs are not used
   (the SIDF fit is frequency-domain);
2. calibration: the nominal model's own parameters
   (:data:`~hydrodesign.identification.fit.DEFAULT_PARAMETERS`: pilot frequencies, main-loop
   gain, port width, E, mass, viscous friction, bearing leakage) fitted on the training SIDF
   (grey-box fit, exact CasADi gradients), so that ordinary parameter error is not mistaken
   for a missing effect;
3. the gap: on the held-out SIDF points, the noise-normalised log-complex error of the model
   r = log(G_model/G_meas)/ε (magnitude in nepers and phase in radians, each divided by the
   point's relative SIDF noise ε floored at 0.005, as in the fit), and

       gap = √( Σ (Re r)² + (Im r)² ) / (2N) )            (dimensionless)

   i.e. the RMS held-out residual in units of the measurement noise (≈ 1 for a perfect model
   with well-estimated noise);
4. localisation: the held-out residuals grouped by output signal, frequency band (octaves),
   excitation amplitude and piston position, ranked by their share of Σ r²;
5. attribution: each candidate of :data:`~hydrodesign.diagnosis.candidates.LIBRARY` refitted
   (its parameters plus the nominal ones) on the training runs and scored on the held-out
   runs; greedy forward selection (the best candidate joins the model, the rest are refitted
   on top of it) while the best one is *significant*:

       gap_after · (1 + PENALTY · k)  <  (1 − MIN_GAIN) · gap_current,

   k the candidate's added parameters (PENALTY = 0.05, MIN_GAIN = 0.25): a candidate must cut
   the validated gap by a quarter after a 5 % penalty per parameter. Alternatives sharing a
   parameter (overlap / underlap) leave the pool with the selected one;
6. explained: the remaining gap is at most EXPLAINED_GAP × the training gap of the final model
   (the held-out runs are fitted about as well as the training runs were; a missing effect
   that is not in the library leaves the held-out gap far above the training gap, or leaves a
   large gap everywhere, see :func:`diagnose`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from hydrodesign.identification.data import Campaign, Run
from hydrodesign.identification.fit import (
    DEFAULT_PARAMETERS,
    FitPoint,
    FitResult,
    GreyBoxFit,
    fit_points,
)
from hydrodesign.identification.sidf import estimate_sidf

from .candidates import LIBRARY

PENALTY = 0.05
MIN_GAIN = 0.25
EXPLAINED_GAP = 3.0
EPS_FLOOR = 0.005
#: alternatives that share parameters: selecting one removes the others from the pool
EXCLUSIVE = ({"spool-overlap", "spool-underlap"},)


# ---- data split ---------------------------------------------------------------------------------
def _level(run: Run) -> float:
    amps = [s.amplitude for s in run.segments]
    return float(np.median(amps)) if amps else float(run.amplitude or 0.0)


def split_runs(campaign: Campaign) -> tuple[list[str], list[str]]:
    """(training, held-out) run files: per setup, the stepped-sine runs sorted by (piston
    position, amplitude level) and dealt alternately, the first to training."""
    train: list[str] = []
    held: list[str] = []
    for setup in ("valve", "actuator"):
        runs = sorted(campaign.runs_of(setup, "stepped-sine"),
                      key=lambda r: (r.piston_position or 0.0, _level(r)))
        for i, r in enumerate(runs):
            (train if i % 2 == 0 else held).append(r.file)
    return train, held


# ---- the gap ------------------------------------------------------------------------------------
def weighted_residuals(res: FitResult, eps_floor: float = EPS_FLOOR) -> np.ndarray:
    """(N, 2) noise-normalised log errors (magnitude [Np], phase [rad]) per point of ``res``."""
    g = np.array([p.gain for p in res.points])
    ratio = res.model_gain / g
    w = np.array([max(p.eps, eps_floor) for p in res.points])
    return np.column_stack([np.log(np.abs(ratio)) / w, np.angle(ratio) / w])


def gap_of(res: FitResult) -> float:
    """The validation measure of the module docstring."""
    r = weighted_residuals(res)
    return float(math.sqrt(np.mean(r ** 2))) if r.size else float("nan")


def evaluate(dae, points: Sequence[FitPoint]) -> FitResult:
    """The model's SIDF at ``points`` (no fitting: Ipopt stopped at the start)."""
    name = next(s.name for s in dae.parameters if s.name.startswith("actuator.")
                or s.name.startswith("valve."))
    return GreyBoxFit(dae, points, [name], eps_floor=EPS_FLOOR).solve(max_iter=0)


# ---- localisation ------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Region:
    """A region of the held-out data: signal, frequency band, amplitude level, piston position
    (None for the valve-alone runs), mean gain and phase error, share of the squared gap."""

    signal: str
    f_lo_hz: float
    f_hi_hz: float
    amplitude: float
    position_m: float | None
    gain_error_db: float
    phase_error_deg: float
    share: float
    points: int

    def as_json(self) -> dict:
        return {"signal": self.signal, "f_lo_hz": self.f_lo_hz, "f_hi_hz": self.f_hi_hz,
                "amplitude": self.amplitude, "position_m": self.position_m,
                "gain_error_db": self.gain_error_db, "phase_error_deg": self.phase_error_deg}


def regions(res: FitResult, campaign: Campaign) -> list[Region]:
    """Held-out residuals grouped by (signal, octave band, amplitude, position), ranked by their
    share of Σ r² (largest first)."""
    levels = {r.file: _level(r) for r in campaign.runs}
    r = weighted_residuals(res)
    db, deg = res.errors()
    total = float(np.sum(r ** 2)) or 1.0
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(res.points):
        band = math.floor(math.log2(p.frequency_hz))
        pos = None if p.position is None else round(p.position, 3)
        groups.setdefault((p.output, band, round(levels.get(p.run, 0.0), 6), pos), []).append(i)
    out = [Region(sig, 2.0 ** band, 2.0 ** (band + 1), amp, pos, float(np.mean(db[idx])),
                  float(np.mean(deg[idx])), float(np.sum(r[idx] ** 2) / total), len(idx))
           for (sig, band, amp, pos), idx in groups.items()]
    return sorted(out, key=lambda g: -g.share)


# ---- refits (pure: run on any worker) ------------------------------------------------------------
def _system_factory(model_text: str, where: str) -> Callable:
    from hydrodesign.modelfile import loads_model

    def make():
        system, _ = loads_model(model_text, where, flatten=False)
        return system
    return make


def build_extended(model_text: str, where: str, names: Sequence[str]):
    """The model with the candidates ``names`` applied; (dae, start values of their params)."""
    make = _system_factory(model_text, where)
    system = make()
    starts: dict[str, float] = {}
    for n in names:
        LIBRARY[n].extend(system)
    dae = system.flatten()
    for n in names:
        c = LIBRARY[n]
        if c.tie is not None:
            dae = c.tie(dae)
        starts.update({k: float(f(dae)) for k, f in c.params.items()})
    return dae.with_parameters(**starts), starts


def refit(point: dict) -> dict:
    """Fit the model with candidates ``point["names"]`` on the training points, score on the
    held-out points. ``point``: model text and where, names, fixed (values of parameters fitted
    before: the calibration and the selected candidates), nominal parameter names, train/held
    FitPoints. Returns the fitted parameters, the held-out gap, training gap and status."""
    names = list(point["names"])
    dae, starts = build_extended(point["model"], point["where"], names)
    fixed = {k: v for k, v in point["fixed"].items() if k in dae.parameter_names or
             any(s.name == k for s in dae.parameters)}
    dae = dae.with_parameters(**fixed)
    fitted = list(point["nominal_params"]) + [k for n in names for k in LIBRARY[n].params]
    fitted = list(dict.fromkeys(fitted))
    res = GreyBoxFit(dae, point["train"], fitted, eps_floor=EPS_FLOOR).solve(max_iter=150)
    val = evaluate(res.fitted_dae, point["held"])
    return {"names": names, "params": res.params, "gap_after": gap_of(val),
            "gap_train": gap_of(res), "converged": res.converged, "status": res.status,
            "added": sum(len(LIBRARY[n].params) for n in names)}


# ---- the diagnosis ------------------------------------------------------------------------------
@dataclasses.dataclass
class CandidateScore:
    name: str
    params: dict[str, float]
    gap_after: float
    shrink: float
    significant: bool
    converged: bool
    round: int

    def as_json(self) -> dict:
        return {"name": self.name, "params": dict(self.params), "gap_after": self.gap_after,
                "shrink": self.shrink, "significant": self.significant}


@dataclasses.dataclass
class Diagnosis:
    """The result; :meth:`as_json` is the fixed schema of the issue."""

    campaign: str
    nominal_gap: float
    regions: list[Region]
    candidates: list[CandidateScore]
    selected: list[str]
    remaining_gap: float
    explained: bool
    train_runs: list[str]
    held_runs: list[str]
    calibration: dict[str, float]
    final_params: dict[str, float]
    remaining_regions: list[Region] = dataclasses.field(default_factory=list)
    nominal_train_gap: float = float("nan")
    final_train_gap: float = float("nan")

    def as_json(self) -> dict:
        return {"campaign": self.campaign, "nominal_gap": self.nominal_gap,
                "regions": [g.as_json() for g in self.regions],
                "candidates": [c.as_json() for c in self.candidates],
                "selected": list(self.selected), "remaining_gap": self.remaining_gap,
                "explained": bool(self.explained)}


def _sweep(fn, grid, scheduler, workers, desc):
    from hydrodesign.sweep import sweep

    return sweep(fn, grid, scheduler=scheduler, workers=workers, desc=desc)


def diagnose(campaign: Campaign, model_text: str | None = None, where: str = "<model>",
             candidates: Iterable[str] | None = None,
             train: Sequence[str] | None = None, held: Sequence[str] | None = None,
             f_max: float | None = None, max_effects: int = 2,
             nominal_params: Sequence[str] = DEFAULT_PARAMETERS,
             scheduler=None, workers: int | None = None, n_regions: int = 12,
             progress: Callable[[str], None] | None = None) -> Diagnosis:
    """Diagnose the sim-to-real gap of ``campaign`` (module docstring).

    ``model_text``: the nominal model (TOML text; default: built from the campaign's ``[rig]``
    facts by :func:`~hydrodesign.identification.rig_model.model_from_campaign`);
    ``candidates``: names from the library (default: all); ``train``/``held``: run files
    (default :func:`split_runs`); ``f_max``: highest SIDF frequency used; ``scheduler`` /
    ``workers``: where the refits run (:func:`hydrodesign.sweep.sweep`; ``"serial"`` for a
    loop in this process)."""
    from hydrodesign.identification.rig_model import model_from_campaign
    from hydrodesign.modelfile import loads_model

    say = progress or (lambda s: None)
    if model_text is None:
        model_text = model_from_campaign(campaign)
        where = f"nominal model of {campaign.name}"
    pool = list(LIBRARY if candidates is None else candidates)
    for n in pool:
        if n not in LIBRARY:
            from hydrodesign.errors import InputError
            raise InputError(f"candidate {n!r} is not in the library ({', '.join(LIBRARY)})")
    tr, ho = split_runs(campaign)
    train = list(train) if train is not None else tr
    held = list(held) if held is not None else ho
    table = estimate_sidf(campaign, list(train) + list(held))
    pts_train = fit_points(campaign, table, train, f_max=f_max)
    pts_held = fit_points(campaign, table, held, f_max=f_max)
    if not pts_train or not pts_held:
        from hydrodesign.errors import InputError
        raise InputError(f"{campaign.path or campaign.name}: no usable SIDF points in the "
                         f"training or held-out runs")
    _, info = loads_model(model_text, where)
    dae0 = info.dae
    nominal_params = [n for n in nominal_params if n in dae0.parameter_names]
    say("calibrating the nominal model")
    cal = GreyBoxFit(dae0, pts_train, nominal_params, eps_floor=EPS_FLOOR).solve(max_iter=200)
    val0 = evaluate(cal.fitted_dae, pts_held)
    nominal_gap = gap_of(val0)
    regs = regions(val0, campaign)
    base = {"model": model_text, "where": where, "nominal_params": nominal_params,
            "train": pts_train, "held": pts_held}
    selected: list[str] = []
    fixed = dict(cal.params)
    current_gap = nominal_gap
    final_val, final_train_gap = val0, gap_of(cal)
    scores: dict[str, CandidateScore] = {}
    rnd = 0
    while pool and len(selected) < max_effects:
        rnd += 1
        say(f"round {rnd}: refitting {len(pool)} candidates on top of "
            f"{selected or 'the calibrated model'}")
        grid = [{**base, "names": [*selected, n], "fixed": fixed} for n in pool]
        results = _sweep(refit, grid, scheduler, workers, f"diagnose round {rnd}")
        ranked = sorted(zip(pool, results, strict=True), key=lambda t: t[1]["gap_after"]
                        * (1 + PENALTY * len(LIBRARY[t[0]].params)))
        if rnd == 1:  # each candidate's own score: alone on top of the calibrated model
            for n, r in ranked:
                own = {k: v for k, v in r["params"].items() if k in LIBRARY[n].params}
                scores[n] = CandidateScore(n, own, r["gap_after"],
                                           1 - r["gap_after"] / nominal_gap, False,
                                           bool(r["converged"]), rnd)
        best, res = ranked[0]
        penalised = res["gap_after"] * (1 + PENALTY * len(LIBRARY[best].params))
        if not (res["converged"] and penalised < (1 - MIN_GAIN) * current_gap):
            break
        own = {k: v for k, v in res["params"].items() if k in LIBRARY[best].params}
        scores[best] = CandidateScore(best, own, res["gap_after"],
                                      1 - res["gap_after"] / nominal_gap, True, True, rnd)
        selected.append(best)
        fixed = dict(res["params"])
        current_gap = res["gap_after"]
        final_train_gap = res["gap_train"]
        pool = [n for n in pool if n != best and not any(best in s and n in s
                                                         for s in EXCLUSIVE)]
    if selected:
        dae_f, _ = build_extended(model_text, where, selected)
        final_val = evaluate(dae_f.with_parameters(**fixed), pts_held)
    remaining = gap_of(final_val)
    explained = remaining <= EXPLAINED_GAP * final_train_gap
    cands = sorted(scores.values(), key=lambda c: (not c.significant, c.gap_after))
    return Diagnosis(campaign.name, nominal_gap, regs[:n_regions], cands, selected, remaining,
                     bool(explained), train, held, dict(cal.params), fixed,
                     regions(final_val, campaign)[:n_regions], gap_of(cal), final_train_gap)

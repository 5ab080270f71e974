"""Stage 6 of the diagnosis, the selection: which candidates join the model.

Greedy forward selection (:func:`forward_selection`): every candidate of the pool is refitted
on top of the model so far (:mod:`.refits`), ranked by its penalised held-out gap, and the
best one whose fit converged inside its parameter ranges joins the model while it is
*significant* (:func:`significant`); the alternatives sharing a parameter with it
(``DiagnosisSettings.exclusive``: overlap / underlap) leave the pool with it. When the first
round selects nothing although the gap is above the noise level, a one-step lookahead
(``DiagnosisSettings.lookahead``) refits the others on top of the best candidate and
selects the pair if it is significant (two effects that mask each other, each refitted alone
to a compromise); both members of such a pair are scored as the pair. Once the selected
model's gap is at the noise level no further round is refitted (nothing could be
significant). :func:`explained_by` then says whether what remains is explained.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .calibration import stage_of
from .candidates import LIBRARY, Candidate
from .gap import Score, spread
from .refits import RefitResult
from .settings import DEFAULTS, DiagnosisSettings


def significant(gap_before: float, after: Score, k: int,
                settings: DiagnosisSettings = DEFAULTS) -> bool:
    """The significance rule: a candidate with ``k`` added parameters is significant when the
    gap before it is above the noise level (``gap_before > settings.gap_noise``: a model
    within that many noise units of the data has no gap left to attribute) and its penalised
    validated gap reduction exceeds the spread of the after-model's gap across the held-out
    units (runs, time-domain signals),

        gap_before − gap_after · (1 + penalty·k)  >  std_u(gap_after,u).

    Why: with the effect in the model, what remains of the gap is ordinary error and noise,
    which scatter from run to run by about that spread; an improvement smaller than the
    scatter is indistinguishable from re-fitting ordinary error (the clean campaign), while a
    missing effect concentrated in some runs (an overlap at small amplitudes) leaves a large
    reduction and, once added, an even remainder. The threshold is the data's own scatter,
    not a tuned fraction, so it does not move with the number of frequencies."""
    return bool(np.isfinite(after.gap) and gap_before > settings.gap_noise and
                gap_before - after.gap * (1 + settings.penalty * k) > spread(after.units))


def explained_by(score: Score, attributed: bool = True,
                 settings: DiagnosisSettings = DEFAULTS) -> bool:
    """Explained: a gap above the noise level (``settings.gap_noise``) that no candidate
    closed (``attributed`` False: nothing selected) is unexplained however even it is; a gap
    at the noise level, or one an effect was selected for, is explained when the final
    model's held-out gap is even across the held-out units of each view (SIDF: runs ×
    signals; time domain: windows × signals): no unit lies more than
    ``settings.outlier_spreads`` spreads (standard deviation of the other units of its view,
    at least ``settings.outlier_min_spread`` noise units) above their median. A missing
    effect outside the library leaves its trace concentrated where it acts (e.g. one signal
    far above the rest). Units are compared within their view only: the two normalise by
    different noise measures (SIDF: the point's relative noise; time domain: a record's NRMSE
    floor, which the calibration error of a clean model already exceeds several times on a
    large motion), and a view with fewer than three units cannot show an outlier."""
    if not attributed and score.gap > settings.gap_noise:
        return False
    time_units = {f"{s.window}:{s.signal}" for s in score.time}
    views: dict[bool, list[float]] = {}
    for k, x in score.units.items():
        if np.isfinite(x):
            views.setdefault(k in time_units, []).append(x)
    for vals in views.values():
        v = sorted(vals)
        if len(v) < 3:
            continue
        for i, x in enumerate(v):
            others = np.array(v[:i] + v[i + 1:])
            s = float(np.std(others, ddof=1))
            if x > float(np.median(others)) + settings.outlier_spreads * max(
                    s, settings.outlier_min_spread):
                return False
    return True


@dataclasses.dataclass
class CandidateScore:
    """A candidate as the diagnosis reports it: its fitted parameters, the held-out gap after
    its refit and the shrink 1 − gap_after/nominal gap, whether it is selected
    (``significant``), whether its fit converged, the round it was scored in, the gap's two
    parts and the spread the significance rule compared with."""

    name: str
    params: dict[str, float]
    gap_after: float
    shrink: float
    significant: bool
    converged: bool
    round: int
    gap_sidf: float = float("nan")
    gap_time: float = float("nan")
    threshold: float = float("nan")

    def as_json(self) -> dict:
        """The schema's candidate entry; ``gap_after`` and ``shrink`` are null when the
        refitted model could not be simulated on the held-out runs (its gap is infinite,
        which JSON cannot hold; such a candidate is never significant)."""
        def finite(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {"name": self.name, "params": dict(self.params),
                "gap_after": finite(self.gap_after), "shrink": finite(self.shrink),
                "significant": self.significant}


@dataclasses.dataclass
class Selection:
    """What :func:`forward_selection` ends with: the selected candidates, every candidate's
    score, the final model's held-out score, its parameters (the calibration's and the
    selected candidates') and its training gap."""

    selected: list[str]
    scores: dict[str, CandidateScore]
    score: Score
    params: dict[str, float]
    train_gap: float


#: ``refit_round(selected, hold, pool, round)``: one refit result per candidate of ``pool`` on
#: top of ``selected`` (``hold``: parameters held at their values)
RefitRound = Callable[[list[str], dict[str, float], list[str], int], list[RefitResult]]


def _scored(name: str, r: RefitResult, own: Mapping[str, float], nominal_gap: float,
            significant_: bool, rnd: int) -> CandidateScore:
    return CandidateScore(name, dict(own), r.gap_after, 1 - r.gap_after / nominal_gap,
                          significant_, bool(r.converged), rnd, r.score.g_f, r.score.g_t,
                          spread(r.score.units))


def _say_round(say: Callable[[str], None], pool: Sequence[str],
               results: Sequence[RefitResult]) -> None:
    for n, r in zip(pool, results, strict=True):
        failed = str(r.status).startswith("failed") or "discarded" in str(r.status)
        say(f"  {n}: gap {r.gap_after:.3g} (SIDF {r.score.g_f:.3g}, time "
            f"{r.score.g_t:.3g}), spread {spread(r.score.units):.3g}"
            + (f"; {r.status}" if failed else ""))


@dataclasses.dataclass
class _Model:
    """The model of the selection so far: the selected candidates, their parameters that the
    time domain fitted (held in later rounds), the parameters, the held-out score and the
    training gap."""

    selected: list[str]
    hold: dict[str, float]
    params: dict[str, float]
    score: Score
    train_gap: float

    def add(self, name: str, r: RefitResult, valve_fixed: Mapping[str, float]) -> None:
        self.selected.append(name)
        self.hold = {**self.hold, **{k: r.params[k] for k in r.refined_in_time}}
        self.params = {**valve_fixed, **r.params}
        self.score = r.score
        self.train_gap = r.gap_train


def forward_selection(pool: Sequence[str], calibrated: dict[str, float], score0: Score,
                      train_gap0: float, refit_round: RefitRound, max_effects: int = 2,
                      say: Callable[[str], None] = lambda s: None,
                      lib: Mapping[str, Candidate] | None = None,
                      settings: DiagnosisSettings = DEFAULTS) -> Selection:
    """Greedy forward selection with a one-step lookahead (module docstring).
    ``calibrated``: the calibrated model's parameters, ``score0`` its held-out score and
    ``train_gap0`` its training gap; ``refit_round``: see :data:`RefitRound`."""
    pool = list(pool)
    lib = LIBRARY if lib is None else lib
    nominal_gap = score0.gap
    valve_fixed = {k: v for k, v in calibrated.items() if stage_of(k) == "valve"}
    model = _Model([], {}, dict(calibrated), score0, train_gap0)
    scores: dict[str, CandidateScore] = {}
    tentative: tuple[str, RefitResult] | None = None
    scores_alone: dict[str, CandidateScore] = {}
    rnd = 0
    # the first round always runs (every candidate's own score is reported)
    while pool and len(model.selected) < max_effects and (
            rnd == 0 or model.score.gap > settings.gap_noise):
        rnd += 1
        say(f"round {rnd}: refitting {len(pool)} candidates on top of "
            f"{', '.join(model.selected) or 'the calibrated model'}")
        results = refit_round(list(model.selected), dict(model.hold), list(pool), rnd)
        _say_round(say, pool, results)
        ranked = sorted(zip(pool, results, strict=True), key=lambda t: t[1].gap_after
                        * (1 + settings.penalty * len(lib[t[0]].params)))
        for n, r in ranked:
            sig = (bool(r.converged) and not r.at_bound
                   and significant(model.score.gap, r.score, len(lib[n].params), settings))
            if rnd == 1 or sig:  # each candidate's own score: alone on the calibrated model
                own = {p: v for p, v in r.params.items() if p in lib[n].params}
                scores[n] = _scored(n, r, own, nominal_gap, sig, rnd)
        # the best candidate whose fit converged inside its parameter ranges
        eligible = [(n, r) for n, r in ranked if r.converged and not r.at_bound]
        best, res = eligible[0] if eligible else (None, None)
        k_best = len(lib[best].params) if best else 0
        if tentative is not None:
            # the lookahead round: the pair stands only if its second is significant on top
            # of the first and the pair against the calibrated model with both
            # candidates' parameters counted
            first, res_first = tentative
            k_pair = k_best + len(lib[first].params)
            if best is None or not (significant(model.score.gap, res.score, k_best, settings)
                                    and significant(nominal_gap, res.score, k_pair, settings)):
                say(f"lookahead: no partner makes {first} significant; it is not selected")
                break
            # both members are scored as the pair (neither alone closed the gap)
            pair = _scored(first, res, {p: v for p, v in res.params.items()
                                        if p in lib[first].params}, nominal_gap, False, rnd)
            scores[first] = dataclasses.replace(
                pair, significant=scores[first].significant, converged=scores[first].converged)
            say(f"lookahead: {first} with {best} is significant (gap {nominal_gap:.3g} -> "
                f"{res.gap_after:.3g}; {first} alone {res_first.gap_after:.3g})")
            tentative = None
        elif best is None:
            break
        elif not significant(model.score.gap, res.score, k_best, settings):
            if not (settings.lookahead and not model.selected and max_effects >= 2
                    and len(pool) > 1 and model.score.gap > settings.gap_noise
                    and res.gap_after < model.score.gap):
                break
            # masked pair: the best, which does reduce the gap, joins tentatively and the
            # others are refitted on top of it
            say(f"lookahead: {best} ({model.score.gap:.3g} -> {res.gap_after:.3g}) is not "
                f"significant alone; refitting the others on top of it")
            tentative = (best, res)
            scores_alone = {n: dataclasses.replace(c) for n, c in scores.items()}
        model.add(best, res, valve_fixed)
        pool = [n for n in pool if n != best and not any(best in s and n in s
                                                         for s in settings.exclusive)]
    if tentative is not None:  # no partner, or the pool ran out before the lookahead round
        model, scores = _Model([], {}, dict(calibrated), score0, train_gap0), scores_alone
    for n, c in scores.items():
        c.significant = n in model.selected
    return Selection(model.selected, scores, model.score, model.params, model.train_gap)

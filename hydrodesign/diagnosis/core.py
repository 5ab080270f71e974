"""Sim-to-real gap diagnosis: where the gap lies, which unmodelled effect causes it, how far it
shrinks once that effect is added (issue 5).

Procedure (built on ``hydrodesign.identification``, PHYSICS.md §5):

1. split (:func:`split_runs`): the stepped-sine runs of each setup (valve alone; actuator)
   except the large-amplitude run (:func:`~hydrodesign.diagnosis.timedomain.large_run`),
   per piston position sorted by amplitude and dealt alternately to a *training* and a
   *held-out* set (smallest and largest amplitude to training); the large-amplitude
   run and the step runs give the time-domain windows (:mod:`.timedomain`: the large run's
   first segment trains, its following segments and the step runs are held out);
2. calibration in the two stages of ``hydrodesign identify`` (:mod:`.calibration`): the valve
   parameters on the valve-alone training runs, then the actuator parameters (and the
   valve's port width) on the actuator training runs, the valve fixed — so that ordinary
   parameter error is not mistaken for a missing effect; the actuator stage is refitted once
   on defect-corrected points (:func:`defect_corrected`: the measured SIDF less the
   quasi-linear model's describing-function error, as a simulation of the training runs
   shows it), and the viscous friction is fitted on the large run's training window instead
   (:data:`TIME_CALIBRATED`), the rest of the stage refitted with it held; the rest values
   of the training runs that begin at rest (the holding command and pressures,
   :data:`STATIC_REST`) are fitted with the actuator stage and with every refit;
3. the gap (one dimensionless measure, in units of the measurement noise, ≈ 1 for a perfect
   model): the frequency-domain part g_f = RMS over the held-out SIDF points of the
   noise-normalised log-complex error r = log(G_model/G_meas)/ε (magnitude [Np] and phase
   [rad], each divided by the point's relative SIDF noise ε floored at 0.005, as in the fit),
   G_model the model's own SIDF from a non-linear simulation of the held-out run with its
   measured excitation and controller (:func:`simulated_sidf`: the score is a validation by
   simulation, free of the describing-function approximations the training fit makes);
   the time-domain part g_t = RMS over the held-out windows and signals of NRMSE/ε_t (ε_t the
   noise floor of the record, :mod:`.timedomain`); combined as

       gap = √( ½ g_f² + ½ g_t² )        (g_f alone when there is no time-domain window)

   with equal weights *per view*, not per point: the SIDF has hundreds of points and the time
   domain a few signals, but each view sees effects the other cannot (an overlap at small
   amplitudes is a first-harmonic gain loss the SIDF resolves; a supply sag at large flows is
   invisible to a linearisation), so neither may be drowned by the other's number of points;
4. localisation: the held-out residuals grouped by output signal, frequency band (octaves),
   excitation amplitude and piston position (time-domain windows: the window's band,
   amplitude and position), ranked by their share of gap²; heat maps in :mod:`.figures`;
5. attribution: each candidate of :data:`~hydrodesign.diagnosis.candidates.LIBRARY` refitted
   (its parameters plus the actuator-stage parameters; the valve stage stays calibrated) on
   the training SIDF; a candidate parameter the SIDF cannot determine (standard deviation
   above half its value, e.g. the pump flow of a sagging supply, which a linearisation at
   zero mean flow does not see) or that the SIDF fit puts at a bound of its range (an
   overlap whose actuator points are all too distorted for the quasi-linear fit) is then
   fitted on the time-domain training window (one parameter: log grid and bounded Brent,
   :func:`~hydrodesign.diagnosis.timedomain.refine_scalar`; several, e.g. a supply's pump
   flow, accumulator size and precharge: a grid on the first, then Nelder–Mead on all,
   :func:`~hydrodesign.diagnosis.timedomain.refine_joint`); then the other parameters are
   refitted once on the defect-corrected training points (:func:`defect_corrected`, at the
   first fit's parameters), the time-refined ones held, and the viscous friction is refined
   on the training window as in the calibration; a candidate
   that adds a resonance (line length, base stiffness) is refitted from several starts
   (``Candidate.starts``), the lowest training cost kept; each is scored on
   the held-out data; greedy forward selection (the best joins the model, the rest are
   refitted on top of it) while the best one is *significant* (:func:`significant`) and its
   parameters are inside their ranges (one at a bound, :data:`BOUND_TOL`, is not identified);
   alternatives sharing a parameter (overlap / underlap) leave the pool with the selected one;
   when the first round selects nothing although the gap is above the noise level, a
   one-step lookahead (:data:`LOOKAHEAD`) refits the others on top of the best candidate and
   selects the pair if it is significant (two effects that mask each other); both members of
   such a pair are scored as the pair; once the selected model's gap is at the noise level,
   no further round is refitted (nothing could be significant);
6. explained: see :func:`explained_by`.

Cost: one refit per candidate and round (one SIDF NLP, built once and solved twice: on the
training points and, after one simulation of the actuator training runs, on the
defect-corrected ones; one simulation per held-out stepped-sine run at the campaign's rate —
measured 1.2 s for a 17 s actuator run at 2 kHz — one of the large run's held-out window at
250 Hz, 0.14 s, and for a parameter the SIDF cannot see 17 grid points and up to ten Brent
steps on the training window; three NLPs for a candidate with start factors). Measured: the
whole library on the clean study campaign of ``tests/test_diagnosis_withheld.py``, 175 s on
two workers; progress is reported through ``progress``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from hydrodesign.identification.data import Campaign, Run
from hydrodesign.identification.fit import (
    FitPoint,
    FitResult,
    GreyBoxFit,
    StaticPoint,
    corrected_points,
    fit_points,
    static_points,
)
from hydrodesign.identification.sidf import estimate_sidf

from . import timedomain as td
from .calibration import DEFAULT_NOMINAL, calibrate, stage_of
from .candidates import LIBRARY, Candidate, factor_range, library, listed_line_resonance

#: penalty per added parameter on the validated gap (ranking and significance)
PENALTY = 0.05
EPS_FLOOR = 0.005
#: a candidate's parameter within this log-distance of an end of its range is at the bound
#: (1 %): the data ask for more than the candidate's physics gives inside its stated range,
#: so it is not identified and cannot be significant (e.g. a "sagging" supply at the largest
#: pump flow of the range, which only shifts the supply pressure)
BOUND_TOL = 0.01
#: weights of the frequency- and time-domain views in gap² (module docstring, item 3)
W_SIDF, W_TIME = 0.5, 0.5
#: alternatives that share parameters: selecting one removes the others from the pool
EXCLUSIVE = ({"spool-overlap", "spool-underlap"},)
#: nominal parameters fitted on the time-domain training window (the large-amplitude run),
#: not on the SIDF, in the calibration and after every candidate's refit: the viscous
#: friction b. Why: the SIDF sees b only through the damping of the hydraulic mode, where it
#: trades with the bearing leakage (and the valve's pressure-flow coefficient), while a large
#: motion sees it directly as the force b·v at velocities far above the stepped sines'.
#: Measured on a clean virtual-rig campaign: SIDF-calibrated b = 0.52 × true (σ 27 %), the
#: held-out time-domain gap 5.9 noise units, which a sagging supply "explained"; b refined on
#: the training window: 1.06 × true, held-out time-domain gap 0.44 (true parameters 0.41)
TIME_CALIBRATED = ("actuator.b",)
#: defect-correction passes of every training fit (:func:`defect_corrected`): one
DEFECT_ITERATIONS = 1
#: the SIDF estimator of the diagnosis, measured and simulated runs alike: the plain Fourier
#: estimate (``transients="none"``), not the free-oscillation removal ``identify`` uses (module
#: ``identification.sidf``, "free response"). Measured with the removal (session 8, whole
#: library, two workers): example_a then selects spool-overlap, alone (the calibrated model's gap
#: 51.0 -> 16.6, shrink 0.675, d = -13.2 um for 2.5 % of the stroke, about 25 um), and example_c
#: still selects nothing (7.42); but the study's spool-overlap case
#: (``studies/diagnosis_withheld.py``, plain: selected, 0.963) selects nothing: its nominal gap
#: becomes 51.1 with an SIDF part of 0.37, i.e. the removal takes the overlap's signature out of
#: the describing functions (a dead band in a position loop is not a linear free response; the
#: fitted "oscillation" absorbs its hunting) and the overlap refit runs to its bound. Without the
#: damping limit FREE_ZETA_MAX example_a selected nothing either (overlap 3.4 um). Session 10,
#: with the removal searched about the setup's consensus frequency
#: (``sidf.reference_frequencies``: the small run's 2.4-2.8 Hz hunting is no longer taken for a
#: free response): example_a selects spool-overlap alone (50.0 -> 24.1, shrink 0.518, d = -9.6
#: um, 630 s with other jobs), but the study's spool-overlap case still selects nothing (nominal
#: 38.6, SIDF part 0.39; the overlap refit runs to its bound, -40 um). There the SIDF carries
#: almost only x_m: the held-out x_p and dp points fail the distortion gate either way, and the
#: removal lets two training x_p points of the largest mid-stroke run pass it (11.7 and 26.5 Hz:
#: distortion 0.12 / 0.37 plain, 0.09 / 0.04 with the ringing removed), and they pull the
#: overlap's refit: with only the points the plain estimate admits (``diagnose`` does so whenever
#: the removal is on) the overlap case selects spool-overlap alone (shrink 0.962, d = -30.2 um
#: for -30). But then the clean study campaign selects entrained-air (alpha 0.11 %, near its
#: lower bound; shrink 0.734): its nominal gap rises from 0.52 to 2.15 (SIDF 1.9, time 2.37; the
#: held-out actuator runs' dp, x_p, a_p 2.5-3.1 noise units), and the same (2.16, entrained-air)
#: when each simulated run is searched about its measured run's frequency. Two causes, measured:
#: with the removal the held-out points' noise falls 5-100x (the ringing no longer counts as
#: noise), mostly to the floor EPS_FLOOR, so an ordinary model error of 0.1 dB reads two noise
#: units; with the floor at 0.02 the SIDF part returns to 0.51, but the time-domain part stays
#: 2.37 (plain: below 0.6): the parameters calibrated on the cleaned SIDF predict the large run's
#: held-out window worse, and entrained-air is selected again (0.747). So the removal is not yet
#: safe for the diagnosis; kept plain until that is resolved (the admission code is inert then).
TRANSIENTS = "none"
#: which distortion admits a point of x_p, a_p and ΔP (``fit_points``): False, the point's own,
#: the rule every gate and finding of the diagnosis was measured with. ``identify`` judges them
#: by the piston velocity's distortion (``points._admission_distortion``), which admits the
#: low-frequency force balance; the diagnosis is not re-measured with it yet
MOTION_DISTORTION = False
#: noise level of the gap: a model whose held-out gap is at most this many noise units has
#: nothing left that the data can attribute (a perfect model scores ≈ 1, see item 3)
GAP_NOISE = 1.5
#: fit the training runs' rest values (the rest prelude of a stepped-sine actuator run,
#: :func:`~hydrodesign.identification.fit.static_points`: the command and the pressures that
#: hold the load) with the SIDF, in the calibration and every refit, as ``identify`` fits the
#: step runs' rest values. Why: the holding command carries the leakage flows (bearing
#: leakage, the valve's null leakage, a leakage across the piston) at the load pressure, which
#: the SIDF sees only through the damping of the hydraulic mode, where they trade with the
#: viscous friction and with the candidates' parameters. Measured on the study's
#: line-dynamics case (session 17): the SIDF refit put the bearing leakage at 2.7x its truth
#: and left a held-out time-domain gap of 3.64 (1.24 with it at the truth), which a sagging
#: supply then "explained"; with the rest values 1.97, the whole gap 2.59 -> 1.43. On the
#: whole study (``tests/test_diagnosis_withheld.py``, KNOWN) the coulomb-friction and
#: line-dynamics cases then pass. The rest values pin only combinations (the holding command:
#: an overlap plus the opening that passes the bearing leakage through the port width), so a
#: parameter no SIDF point sees is held at its start (``GreyBoxFit`` ``hold_unseen``): on the
#: study's spool-overlap case, whose actuator runs give x_m points only, the calibration had
#: otherwise put the port width at ¼ and the bearing leakage at its bound to open the
#: critical-centre spool by the measured 31.5 µm, and the overlap refit ran to its bound
#: along that valley (nominal gap 75.8; held: 14.6, the overlap −30.0 µm, shrink 0.951). The
#: step runs' rest windows are not used by the diagnosis (not measured on the example
#: campaigns, whose stepped-sine runs have no rest: they are diagnosed as before)
STATIC_REST = True
#: one-step lookahead of the forward selection (module docstring, item 5): when no candidate
#: is significant on the calibrated model although its gap is above the noise level, the
#: best one (if it reduces the gap at all) joins tentatively and the others are refitted on
#: top of it; the pair is selected when its second is significant on top of the first and
#: the pair against the calibrated model, both candidates' parameters counted. Why: two
#: effects can mask each other, each refitted alone to a compromise (measured on the study's
#: pair, a 40 Hz ΔP-transducer lag with a 6e-12 m³/(s Pa) piston leakage, session 12:
#: sensor-dynamics alone 46.9 Hz, shrink 0.095; leakage alone at the end of its range,
#: −0.025; nothing selected). Costs one round more on a campaign whose gap nothing closes
LOOKAHEAD = True


# ---- data split ---------------------------------------------------------------------------------
def _level(run: Run) -> float:
    amps = [s.amplitude for s in run.segments]
    return float(np.median(amps)) if amps else float(run.amplitude or 0.0)


def split_runs(campaign: Campaign) -> tuple[list[str], list[str]]:
    """(training, held-out) run files of the SIDF: per setup, the stepped-sine runs (without
    the large-amplitude run) grouped by piston position; within a group sorted by amplitude
    level and dealt alternately, the first (smallest amplitude) to training, so that the
    training runs span the smallest and the largest amplitude and the held-out runs lie in
    between (validation by interpolation, not extrapolation: an effect of small amplitudes,
    e.g. an overlap, is then in the training data); runs alone at their position are dealt
    alternately among themselves in the order of position, the first to training."""
    big = td.large_run(campaign)
    train: list[str] = []
    held: list[str] = []
    for setup in ("valve", "actuator"):
        groups: dict[float, list[Run]] = {}
        for r in campaign.runs_of(setup, "stepped-sine"):
            if big is None or r.file != big.file:
                groups.setdefault(round(r.piston_position or 0.0, 4), []).append(r)
        single: list[Run] = []
        for _, runs in sorted(groups.items()):
            if len(runs) == 1:
                single += runs
                continue
            for i, r in enumerate(sorted(runs, key=_level)):
                (train if i % 2 == 0 else held).append(r.file)
        for i, r in enumerate(single):
            (train if i % 2 == 0 else held).append(r.file)
    return train, held


# ---- the gap ------------------------------------------------------------------------------------
def weighted_residuals(res: FitResult | HeldSidf, eps_floor: float = EPS_FLOOR) -> np.ndarray:
    """(N, 2) noise-normalised log errors (magnitude [Np], phase [rad]) per point of ``res``."""
    g = np.array([p.gain for p in res.points])
    ratio = res.model_gain / g
    w = np.array([max(p.eps, eps_floor) for p in res.points])
    return np.column_stack([np.log(np.abs(ratio)) / w, np.angle(ratio) / w])


def gap_of(res: FitResult | HeldSidf) -> float:
    """The frequency-domain part g_f of the gap (module docstring)."""
    r = weighted_residuals(res)
    return float(math.sqrt(np.mean(r ** 2))) if r.size else float("nan")


def combine(g_f: float, g_t: float) -> float:
    """gap = √(½ g_f² + ½ g_t²) (either alone when the other is missing)."""
    if not np.isfinite(g_t):
        return g_f
    if not np.isfinite(g_f):
        return g_t
    return float(math.sqrt(W_SIDF * g_f ** 2 + W_TIME * g_t ** 2))


def evaluate(dae, points: Sequence[FitPoint]) -> FitResult:
    """The model's quasi-linear SIDF at ``points`` (no fitting: the NLP at its start)."""
    name = next(s.name for s in dae.parameters if s.name.startswith("actuator.")
                or s.name.startswith("valve."))
    return GreyBoxFit(dae, points, [name], eps_floor=EPS_FLOOR).at_start(uncertainty=False)


@dataclasses.dataclass(frozen=True)
class HeldSidf:
    """The model's SIDF at the held-out points (what a Score keeps of a FitResult: plain
    numbers, so that a Score travels back from a dask worker)."""

    points: list[FitPoint]
    model_gain: np.ndarray

    @staticmethod
    def of(res: FitResult) -> HeldSidf:
        return HeldSidf(list(res.points), np.asarray(res.model_gain))

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """(dB, deg) error of the model FRF against each measured point."""
        g = np.array([p.gain for p in self.points])
        ratio = self.model_gain / g
        return 20.0 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))


@dataclasses.dataclass
class Score:
    """A model scored on held-out data: SIDF result, time-domain residuals, the gap and the
    per-unit gaps (each held-out SIDF run × output signal, each time-domain window × signal)
    that the significance rule compares."""

    sidf: HeldSidf | None
    time: list[td.SignalResidual]
    g_f: float
    g_t: float
    gap: float
    units: dict[str, float]

    @staticmethod
    def of(sidf: FitResult | HeldSidf | None, time: list[td.SignalResidual]) -> Score:
        if isinstance(sidf, FitResult):
            sidf = HeldSidf.of(sidf)
        g_f = gap_of(sidf) if sidf is not None else math.nan
        g_t = td.td_gap(time)
        units: dict[str, float] = {}
        if sidf is not None:
            r = weighted_residuals(sidf)
            for run, sig in dict.fromkeys((p.run, p.output) for p in sidf.points):
                idx = [i for i, p in enumerate(sidf.points) if p.run == run and p.output == sig]
                units[f"{run}:{sig}"] = float(math.sqrt(np.mean(r[idx] ** 2)))
        for s in time:
            units[f"{s.window}:{s.signal}"] = float(s.normalised)
        return Score(sidf, list(time), g_f, g_t, combine(g_f, g_t), units)


def spread(units: dict[str, float]) -> float:
    """Standard deviation of the per-unit gaps (0 for fewer than two units)."""
    v = np.array([x for x in units.values() if np.isfinite(x)])
    return float(np.std(v, ddof=1)) if v.size > 1 else 0.0


def significant(gap_before: float, after: Score, k: int) -> bool:
    """The significance rule: a candidate with ``k`` added parameters is significant when the
    gap before it is above the noise level (``gap_before > GAP_NOISE``: a model within 1.5
    noise units of the data has no gap left to attribute) and its penalised validated gap
    reduction exceeds the spread of the after-model's gap across the held-out units (runs,
    time-domain signals),

        gap_before − gap_after · (1 + PENALTY·k)  >  std_u(gap_after,u).

    Why: with the effect in the model, what remains of the gap is ordinary error and noise,
    which scatter from run to run by about that spread; an improvement smaller than the
    scatter is indistinguishable from re-fitting ordinary error (the clean campaign), while a
    missing effect concentrated in some runs (an overlap at small amplitudes) leaves a large
    reduction and, once added, an even remainder. The threshold is measured on the data, not
    a tuned fraction, so it does not move with the number of frequencies."""
    return bool(np.isfinite(after.gap) and gap_before > GAP_NOISE and
                gap_before - after.gap * (1 + PENALTY * k) > spread(after.units))


def explained_by(score: Score, attributed: bool = True) -> bool:
    """Explained: a gap above the noise level (:data:`GAP_NOISE`) that no candidate closed
    (``attributed`` False: nothing selected) is unexplained however even it is (issue 5
    item 6: "a gap that no candidate closes is reported as unexplained"); a gap at the noise
    level, or one an effect was selected for, is explained when the final model's held-out
    gap is even across the held-out units of each view (SIDF: runs × signals; time domain:
    windows × signals): no unit lies more than three spreads (standard deviation of the
    other units of its view, at least one noise unit) above their median. A missing effect
    outside the library leaves its trace concentrated where it acts (e.g. one signal far
    above the rest). Units are compared within their view only: the two normalise by
    different noise measures (SIDF: the point's relative noise; time domain: a record's
    NRMSE floor of 0.5 %, which the calibration error of a clean model already exceeds
    several times on a large motion), and a view with fewer than three units cannot show an
    outlier. Measured (tests): a 20 % span error of the x_p channel, which no candidate
    closes, is unexplained by the first rule (held-out gap 3.35, nothing selected); an 8 %
    one leaves 1.37, below the noise level: no gap to explain."""
    if not attributed and score.gap > GAP_NOISE:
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
            if x > float(np.median(others)) + 3.0 * max(s, 1.0):
                return False
    return True


# ---- localisation ------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Region:
    """A region of the held-out data: signal, frequency band, amplitude level, piston position
    (None for the valve-alone runs), mean gain and phase error, share of the squared gap.
    Time-domain windows: the band is the window's segment frequency (steps: 0 … Nyquist),
    the amplitude the command amplitude (steps: the step height in m), the errors those of
    the first harmonic (steps: RMS ratio, phase 0); ``kind`` says which."""

    signal: str
    f_lo_hz: float
    f_hi_hz: float
    amplitude: float
    position_m: float | None
    gain_error_db: float
    phase_error_deg: float
    share: float
    points: int
    kind: str = "sidf"

    def as_json(self) -> dict:
        return {"signal": self.signal, "f_lo_hz": self.f_lo_hz, "f_hi_hz": self.f_hi_hz,
                "amplitude": self.amplitude, "position_m": self.position_m,
                "gain_error_db": self.gain_error_db, "phase_error_deg": self.phase_error_deg}


def regions(res: FitResult | HeldSidf | None, campaign: Campaign,
            time: Sequence[td.SignalResidual] = (),
            wins: Sequence[td.Window] = ()) -> list[Region]:
    """Held-out residuals grouped by (signal, octave band, amplitude, position), ranked by their
    share of gap² (largest first); time-domain windows × signals as regions of their own."""
    levels = {r.file: _level(r) for r in campaign.runs}
    out: list[Region] = []
    n_f = len(res.points) if res is not None else 0
    w_f, w_t = (W_SIDF, W_TIME) if (n_f and time) else (1.0, 1.0)
    contrib_f = np.zeros(0)
    if res is not None and n_f:
        r = weighted_residuals(res)
        contrib_f = w_f * np.sum(r ** 2, axis=1) / (2 * n_f)
    contrib_t = np.array([w_t * s.normalised ** 2 / len(time) for s in time])
    total = float(np.sum(contrib_f) + np.sum(contrib_t)) or 1.0
    if res is not None and n_f:
        db, deg = res.errors()
        groups: dict[tuple, list[int]] = {}
        for i, p in enumerate(res.points):
            band = math.floor(math.log2(p.frequency_hz))
            pos = None if p.position is None else round(p.position, 3)
            groups.setdefault((p.output, band, round(levels.get(p.run, 0.0), 6), pos),
                              []).append(i)
        out += [Region(sig, 2.0 ** band, 2.0 ** (band + 1), amp, pos, float(np.mean(db[idx])),
                       float(np.mean(deg[idx])), float(np.sum(contrib_f[idx]) / total),
                       len(idx))
                for (sig, band, amp, pos), idx in groups.items()]
    by_name = {w.name: w for w in wins}
    for s, c in zip(time, contrib_t, strict=True):
        w = by_name.get(s.window)
        if w is not None and w.frequency_hz is not None:
            band = math.floor(math.log2(w.frequency_hz))
            f_lo, f_hi, kind = 2.0 ** band, 2.0 ** (band + 1), "time: stepped sine"
        else:
            f_lo, f_hi, kind = 0.0, 0.5 * campaign.sample_rate, "time: step"
        out.append(Region(s.signal, f_lo, f_hi, float(w.amplitude) if w else 0.0,
                          None if (w is None or w.position is None) else round(w.position, 3),
                          float(s.gain_error_db) if np.isfinite(s.gain_error_db) else 0.0,
                          float(s.phase_error_deg) if np.isfinite(s.phase_error_deg) else 0.0,
                          float(c / total), 1, kind))
    return sorted(out, key=lambda g: -g.share)


# ---- refits (pure: run on any worker) ------------------------------------------------------------
def _system_factory(model_text: str, where: str) -> Callable:
    from hydrodesign.modelfile import loads_model

    def make():
        system, _ = loads_model(model_text, where, flatten=False)
        return system
    return make


def build_extended(model_text: str, where: str, names: Sequence[str],
                   lib: dict[str, Candidate] | None = None):
    """The model with the candidates ``names`` of ``lib`` (default :data:`LIBRARY`) applied;
    (dae, start values of their params)."""
    lib = LIBRARY if lib is None else lib
    make = _system_factory(model_text, where)
    system = make()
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


def _known(dae, values: dict[str, float]) -> dict[str, float]:
    names = set(dae.parameter_names)
    return {k: v for k, v in values.items() if k in names}


def simulated_sidf(dae, held: Sequence[FitPoint], runs: dict[str, Run],
                   sample_rate: float) -> HeldSidf:
    """The model's SIDF at the held-out points by non-linear simulation: each held-out run
    simulated with its measured excitation and its own position controller
    (:func:`~hydrodesign.identification.validate.validate_run`) and put through the same
    estimator as the measurement (same windows, same input column), so that the score
    compares like with like — no describing-function approximation in it. (The training fit
    is the quasi-linear NLP of :class:`GreyBoxFit`, whose describing functions are
    approximations: measured on a clean virtual-rig campaign, the true parameters' quasi-linear
    SIDF is 1–7 dB off the measured one at the resonance and off-centre positions, where their
    simulated SIDF is within the noise.) A run whose simulation fails gives infinite errors
    at its points (scored, never hidden)."""
    from hydrodesign.identification.sidf import reference_frequencies, sidf_of_run
    from hydrodesign.identification.validate import validate_run

    gains: dict[tuple[str, str, float], complex] = {}
    sims: dict[str, tuple[Run, list[str]]] = {}
    for file in dict.fromkeys(p.run for p in held):
        outs = sorted({p.output for p in held if p.run == file})
        try:
            sims[file] = (validate_run(dae, runs[file], sample_rate, outs).simulated, outs)
        except Exception:  # noqa: BLE001 - a model that cannot be simulated scores inf
            pass
    refs: dict[str, float] = {}
    if TRANSIENTS == "free-mode":  # the campaign's estimator: one consensus per setup
        try:
            refs = reference_frequencies([s for s, _ in sims.values()], sample_rate,
                                         outputs={f: o for f, (_, o) in sims.items()})
        except Exception:  # noqa: BLE001 - then each run about its own peak
            refs = {}
    for file, (sim, outs) in sims.items():
        try:
            for row in sidf_of_run(sim, sample_rate, outs, transients=TRANSIENTS,
                                   f_ref=refs.get(file)):
                gains[(file, row.output, row.frequency_hz)] = complex(row.gain)
        except Exception:  # noqa: BLE001 - a model that cannot be simulated scores inf
            pass
    model = np.array([gains.get((p.run, p.output, p.frequency_hz), complex(math.inf, 0.0))
                      for p in held])
    return HeldSidf(list(held), model)


def score_model(dae, held: Sequence[FitPoint], wins: Sequence[td.Window],
                sample_rate: float, runs: dict[str, Run] | None = None) -> Score:
    """The held-out :class:`Score` of ``dae``: the SIDF part by :func:`simulated_sidf` when the
    held-out ``runs`` are given (the diagnosis), else by the quasi-linear model
    (:func:`evaluate`); the time-domain part by simulating the held-out windows."""
    if not held:
        sidf = None
    elif runs is not None:
        sidf = simulated_sidf(dae, held, runs, sample_rate)
    else:
        sidf = evaluate(dae, held)
    time = td.residuals(dae, [w for w in wins if w.role == "held"], sample_rate)
    return Score.of(sidf, time)


#: Ipopt iterations of a candidate's training fit
REFIT_MAX_ITER = 150


def _fit_multistart(dae, train: Sequence[FitPoint], fitted: Sequence[str],
                    newest: Candidate | None, starts: dict[str, float],
                    statics: Sequence[StaticPoint] = ()) -> tuple[FitResult, GreyBoxFit]:
    """The training fit (with the rest values ``statics``) and its NLP; for a candidate with
    start factors
    (``Candidate.starts``) one fit per factor of its parameters' start, within the same
    bounds (start/4 … 4·start, as additive parameters), the converged one with the lowest
    training cost kept. One NLP serves all the factors (``GreyBoxFit.solve_starts``: the
    starts are data of the NLP), left at the best start, which the later refits of the
    candidate reuse."""
    factors = newest.starts if newest is not None else ()
    if not factors:
        fit = GreyBoxFit(dae, train, fitted, eps_floor=EPS_FLOOR, statics=statics)
        return fit.solve(max_iter=REFIT_MAX_ITER), fit
    own = [k for k in newest.params if k in fitted]
    tries = [({k: f * starts[k] for k in own},
              {k: (f * starts[k], *factor_range(starts[k])) for k in own}) for f in factors]
    fit = GreyBoxFit(dae, train, fitted, eps_floor=EPS_FLOOR, start=tries[0][0],
                     additive=tries[0][1], restart=own, statics=statics)
    return fit.solve_starts(tries, max_iter=REFIT_MAX_ITER), fit


def _log_distance(v: float, lo: float, hi: float) -> float:
    """Log-distance of ``v`` from the nearer end of [lo, hi] (same sign); 0 outside the range
    (a parameter the SIDF fitted within its factor bounds but outside the candidate's
    explicit range, ``Candidate.ranges``, e.g. a precharge above the supply pressure, counts
    as at a bound: measured on the study's entrained-air case, p_0 223 bar)."""
    a, b = sorted((abs(lo), abs(hi)))
    if not a <= abs(v) <= b:
        return 0.0
    return min(abs(math.log(v / lo)), abs(math.log(v / hi)))


def defect_corrected(dae, points: Sequence[FitPoint], runs: dict[str, Run],
                     sample_rate: float, ql: np.ndarray | None = None) -> list[FitPoint]:
    """The training points with the quasi-linear model's describing-function error at
    ``dae`` taken out: G'_meas = G_meas · G_ql(θ)/G_sim(θ), G_ql the quasi-linear SIDF of
    :class:`GreyBoxFit` (:func:`evaluate`), G_sim the SIDF of the non-linear simulation of
    the point's run (:func:`simulated_sidf`), both at the parameters of ``dae``.

    Why (a defect correction, as in iterated defect correction for discretisations): the
    quasi-linear model is what the NLP can differentiate, but its describing functions are
    approximations where the motion is not sinusoidal (a spool under a seal friction's
    stick-slip, a chamber near tank pressure, the resonance of a lightly damped mode): on a
    virtual-rig campaign with 400 N Coulomb friction the true parameters' quasi-linear
    training gap is 7.0 noise units, their simulated one 1.1, so the quasi-linear optimum
    is biased (friction fitted at the upper end of its range, the viscous friction at 4×).
    The ratio G_ql/G_sim changes slowly with θ, so a fit of the quasi-linear model to the
    corrected points lands near the parameters whose *simulated* SIDF fits the measured
    one — the view the held-out score uses. A point whose simulation fails keeps its
    measured value. ``ql``: the quasi-linear gains at ``dae`` when known (a fit's
    ``model_gain`` at its optimum), else evaluated."""
    if ql is None:
        ql = evaluate(dae, points).model_gain
    return corrected_points(points, ql, simulated_sidf(dae, points, runs,
                                                      sample_rate).model_gain)


def time_calibrated(dae, start, names: Sequence[str], train_w: Sequence[td.Window],
                    sample_rate: float) -> dict[str, float]:
    """The :data:`TIME_CALIBRATED` parameters among ``names`` fitted on the time-domain
    training windows ``train_w`` (:func:`~hydrodesign.diagnosis.timedomain.refine_scalar`),
    one after the other from ``dae``, each in its range about its value in ``start`` (the
    model's own value, so that the range does not drift with earlier fits); nothing
    without training windows. Used by the calibration and after every candidate's refit."""
    out: dict[str, float] = {}
    for k in TIME_CALIBRATED if train_w else ():
        if k in names:
            out[k], _ = td.refine_scalar(dae, k, *factor_range(start.parameter_value(k)),
                                         train_w, sample_rate)
            dae = dae.with_parameters(**{k: out[k]})
    return out


def refit(point: dict) -> dict:
    """:func:`_refit`, with a candidate model that cannot be evaluated reported as a failed
    refit (not converged, gap ∞, ``status`` saying why) instead of ending the diagnosis: a
    combination of effects without an equilibrium at a run's operating point (measured: the
    valve-saturation candidate at its start, an opening limit of 30 µm, on top of a selected
    overlap of 31 µm and the calibrated parameters of the study's spool-overlap case; the
    fit's trim at x = 0.28 m was infeasible and ended the whole diagnosis)."""
    from hydrodesign.core.simulate import SimulationError
    from hydrodesign.core.trim import TrimError

    try:
        return _refit(point)
    except (TrimError, SimulationError) as exc:
        failed = Score(None, [], math.inf, math.inf, math.inf, {})
        names = list(point["names"])
        return {"names": names, "params": {}, "score": failed, "gap_after": math.inf,
                "gap_train": math.inf, "converged": False,
                "status": f"failed: {type(exc).__name__}: {str(exc)[:160]}",
                "added": sum(len(_library(point)[n].params) for n in names),
                "refined_in_time": [], "at_bound": []}


def _library(point: dict) -> dict[str, Candidate]:
    """The candidates of a refit's campaign (``point["facts"]``, its ``[rig]``, and
    ``point["f_measured"]``, :func:`~hydrodesign.diagnosis.candidates.library`)."""
    return library(point.get("facts"), point.get("f_measured"))


def _refit(point: dict) -> dict:
    """Fit the model with candidates ``point["names"]`` on the training data, score it on the
    held-out data (module docstring, item 5). ``point``: model text and where, names, fixed
    (values fitted before: the calibration and the selected candidates), hold (optional: the
    parameters of selected candidates that the time domain fitted, held at their values: the
    SIDF cannot see them, and only the newest candidate's are fitted in the time domain),
    nominal_params (the parameters refitted with the candidate), train/held FitPoints,
    windows, sample_rate.
    Returns the fitted parameters, the held-out Score, the training gap (of the last fit,
    against its defect-corrected points) and status."""
    names = list(point["names"])
    lib = _library(point)
    dae, starts = build_extended(point["model"], point["where"], names, lib)
    hold = _known(dae, point.get("hold") or {})
    dae = dae.with_parameters(**{**_known(dae, point["fixed"]), **hold})
    own = [k for n in names for k in lib[n].params]
    fitted = list(dict.fromkeys([*point["nominal_params"], *own]))
    fitted = [k for k in fitted if k in set(dae.parameter_names) and k not in hold
              and dae.uses(k)]
    newest = names[-1] if names else None
    res, fit = _fit_multistart(dae, point["train"], fitted, lib[newest] if newest else None,
                               starts, point.get("statics") or ())
    params = {**dict(res.params), **hold}
    fdae = res.fitted_dae
    wins = point.get("windows") or []
    train_w = [w for w in wins if w.role == "train"]
    newest_params = list(lib[newest].params) if newest else []

    def span(k: str) -> tuple[float, float]:
        return lib[newest].range_of(dae, k, starts.get(k, params[k]))
    # the parameters the SIDF cannot determine or puts at a bound: fitted in the time domain,
    # one alone by a grid and Brent, several together (from their starts, the SIDF having
    # said nothing of them) by a grid on the first and Nelder-Mead, together with the
    # time-calibrated nominal parameters (the viscous friction: on a large motion it trades
    # with a sagging supply; measured on a virtual rig with a 20 L/min pump and a 10 L
    # accumulator, a search at the SIDF's friction put the pump at 22 L/min and left a
    # held-out gap that leakage, Coulomb friction or sensor dynamics then "explained")
    # A parameter counts as at a bound by the selection's own test (BOUND_TOL, outside an
    # explicit range included), not only by the NLP's 1e-4; a candidate with several
    # parameters has them all refined together once one of them needs it (they trade: a
    # supply's precharge that the SIDF fit put at 348 bar, above the supply, while the pump
    # flow and the size looked determined, left the study's supply-sag case unselected)
    refined = [k for k in newest_params if train_w and (
        not res.uncertainty.get(k, math.inf) < 0.5 * abs(params[k]) or k in res.at_bound
        or _log_distance(params[k], *span(k)) < BOUND_TOL)]
    if refined and len(newest_params) > 1:
        refined = list(newest_params)
    if len(refined) == 1:
        k = refined[0]
        params[k], _ = td.refine_scalar(fdae, k, *span(k), train_w, point["sample_rate"])
        fdae = fdae.with_parameters(**{k: params[k]})
    elif refined:
        spans = {k: span(k) for k in refined}
        spans.update({k: factor_range(dae.parameter_value(k)) for k in TIME_CALIBRATED
                      if k in fitted})
        found, _ = td.refine_joint(fdae.with_parameters(**{k: starts[k] for k in refined}),
                                   spans, train_w, point["sample_rate"],
                                   anchored=lib[newest].anchored)
        params.update(found)
        fdae = fdae.with_parameters(**found)
    runs = point.get("runs")
    notes: list[str] = []
    for _ in range(DEFECT_ITERATIONS if runs else 0):
        # the refined parameters stay where the time domain put them (the SIDF cannot see
        # them); the rest are refitted on the defect-corrected training points
        pts = defect_corrected(fdae, point["train"], runs, point["sample_rate"],
                               None if refined else res.model_gain)
        # the same NLP (for a candidate with several starts: that of the best start), started
        # from the fit before the correction: the correction is a small change of the
        # targets. A refit that does not converge is no fit (its trim constraints are
        # violated) and is discarded when the fit before it converged. Measured with the
        # fading pilot gain on the study's sensor-dynamics case: the refit from the start
        # ended at 151 Hz, M 370 kg, E 7.3e8 with the constraints violated (one resonance
        # point's correction was −4.4 dB), after a first fit of 39.7 Hz for 40; started from
        # that fit, it gives 40.5 Hz and the case passes (shrink 0.909, session 14).
        held = {k: params[k] for k in refined}
        new = fit.solve(max_iter=REFIT_MAX_ITER, points=pts, fixed=held,
                        warm={k: v for k, v in params.items() if k in res.params})
        if not new.converged and res.converged:
            notes.append(f"defect-corrected refit discarded ({new.status})")
            break
        res = new
        params = {**res.params, **held, **hold}
        fdae = dae.with_parameters(**params)
    held_b = time_calibrated(fdae, dae, [k for k in fitted if k not in newest_params],
                             train_w, point["sample_rate"])
    params.update(held_b)
    fdae = fdae.with_parameters(**held_b)
    bound = [k for k in newest_params if _log_distance(params[k], *span(k)) < BOUND_TOL]
    score = score_model(fdae, point["held"], wins, point["sample_rate"], point.get("runs"))
    return {"names": names, "params": params, "score": score, "gap_after": score.gap,
            "gap_train": gap_of(res), "converged": res.converged,
            "status": "; ".join([res.status, *notes]),
            "added": sum(len(lib[n].params) for n in names), "refined_in_time": refined,
            "at_bound": bound}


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
class Diagnosis:
    """The result; :meth:`as_json` is the fixed schema of the issue. Besides the schema's
    fields: the runs and windows used, the calibration, the final parameters, the regions of
    the remaining gap, training gaps, the gap's two parts (``*_sidf``, ``*_time``) and the
    held-out scores of the calibrated and the final model (``nominal_score``,
    ``final_score``, for heat maps and the report)."""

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
    nominal_gap_sidf: float = float("nan")
    nominal_gap_time: float = float("nan")
    remaining_gap_sidf: float = float("nan")
    remaining_gap_time: float = float("nan")
    windows: list[str] = dataclasses.field(default_factory=list)
    nominal_score: Score | None = dataclasses.field(default=None, repr=False)
    final_score: Score | None = dataclasses.field(default=None, repr=False)
    levels: dict[str, float] = dataclasses.field(default_factory=dict, repr=False)
    seconds: float = float("nan")
    #: the step runs simulated on the calibrated and on the final model (reported, not in
    #: the score: see :data:`~hydrodesign.diagnosis.timedomain.STEP_SIGNALS`)
    steps_nominal: list[td.SignalResidual] = dataclasses.field(default_factory=list)
    steps_final: list[td.SignalResidual] = dataclasses.field(default_factory=list)

    def as_json(self) -> dict:
        return {"campaign": self.campaign, "nominal_gap": float(self.nominal_gap),
                "regions": [g.as_json() for g in self.regions],
                "candidates": [c.as_json() for c in self.candidates],
                "selected": list(self.selected), "remaining_gap": float(self.remaining_gap),
                "explained": bool(self.explained)}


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


def forward_selection(pool: Sequence[str], calibrated: dict[str, float], score0: Score,
                      train_gap0: float,
                      refit_round: Callable[[list[str], dict[str, float], list[str], int],
                                            list[dict]],
                      max_effects: int = 2,
                      say: Callable[[str], None] = lambda s: None,
                      lib: dict[str, Candidate] | None = None) -> Selection:
    """Greedy forward selection with a one-step lookahead (module docstring, item 5;
    :func:`significant`, :data:`LOOKAHEAD`). ``calibrated``: the calibrated model's
    parameters, ``score0`` its held-out score and ``train_gap0`` its training gap;
    ``refit_round(selected, hold, pool, round)``: one :func:`refit` result per candidate of
    ``pool`` on top of ``selected`` (``hold``: parameters held at their values)."""
    pool = list(pool)
    lib = LIBRARY if lib is None else lib
    nominal_gap = score0.gap
    valve_fixed = {k: v for k, v in calibrated.items() if stage_of(k) == "valve"}
    selected: list[str] = []
    # the selected candidates' parameters that the time domain fitted: held in later rounds
    hold: dict[str, float] = {}
    fixed = dict(calibrated)
    current = score0
    final_train_gap = train_gap0
    scores: dict[str, CandidateScore] = {}
    tentative: tuple[str, dict] | None = None
    scores_alone: dict[str, CandidateScore] = {}
    rnd = 0
    # a selected effect that brings the gap to the noise level leaves nothing significant to
    # add (significant()): no further round is refitted. The first round always runs (every
    # candidate's own score is reported)
    while pool and len(selected) < max_effects and (rnd == 0 or current.gap > GAP_NOISE):
        rnd += 1
        say(f"round {rnd}: refitting {len(pool)} candidates on top of "
            f"{', '.join(selected) or 'the calibrated model'}")
        results = refit_round(list(selected), dict(hold), list(pool), rnd)
        for n, r in zip(pool, results, strict=True):
            say(f"  {n}: gap {r['gap_after']:.3g} (SIDF {r['score'].g_f:.3g}, time "
                f"{r['score'].g_t:.3g}), spread {spread(r['score'].units):.3g}"
                + (f"; {r['status']}" if str(r["status"]).startswith("failed")
                   or "discarded" in str(r["status"]) else ""))
        ranked = sorted(zip(pool, results, strict=True), key=lambda t: t[1]["gap_after"]
                        * (1 + PENALTY * len(lib[t[0]].params)))
        for n, r in ranked:
            k = len(lib[n].params)
            own = {p: v for p, v in r["params"].items() if p in lib[n].params}
            sig = (bool(r["converged"]) and not r["at_bound"]
                   and significant(current.gap, r["score"], k))
            if rnd == 1 or sig:  # each candidate's own score: alone on the calibrated model
                scores[n] = CandidateScore(n, own, r["gap_after"],
                                           1 - r["gap_after"] / nominal_gap, sig,
                                           bool(r["converged"]), rnd, r["score"].g_f,
                                           r["score"].g_t, spread(r["score"].units))
        # the best candidate whose fit converged inside its parameter ranges
        eligible = [(n, r) for n, r in ranked if r["converged"] and not r["at_bound"]]
        best, res = eligible[0] if eligible else (None, None)
        k_best = len(lib[best].params) if best else 0
        if tentative is not None:
            # the lookahead round: the pair stands only if its second is significant on top
            # of the first and the pair against the calibrated model with both
            # candidates' parameters counted
            first, res_first = tentative
            k_pair = k_best + len(lib[first].params)
            if best is None or not (significant(current.gap, res["score"], k_best)
                                    and significant(nominal_gap, res["score"], k_pair)):
                say(f"lookahead: no partner makes {first} significant; it is not selected")
                selected, hold, fixed, scores = [], {}, dict(calibrated), scores_alone
                current, final_train_gap, tentative = score0, train_gap0, None
                break
            # both members are scored as the pair (neither alone closed the gap)
            own = {p: v for p, v in res["params"].items() if p in lib[first].params}
            scores[first] = dataclasses.replace(
                scores[first], params=own, gap_after=res["gap_after"],
                shrink=1 - res["gap_after"] / nominal_gap, round=rnd,
                gap_sidf=res["score"].g_f, gap_time=res["score"].g_t,
                threshold=spread(res["score"].units))
            say(f"lookahead: {first} with {best} is significant (gap {nominal_gap:.3g} -> "
                f"{res['gap_after']:.3g}; {first} alone {res_first['gap_after']:.3g})")
            tentative = None
        elif best is None:
            break
        elif not significant(current.gap, res["score"], k_best):
            if best in scores and scores[best].round == rnd:
                scores[best].significant = False
            if not (LOOKAHEAD and not selected and max_effects >= 2 and len(pool) > 1
                    and current.gap > GAP_NOISE and res["gap_after"] < current.gap):
                break
            # masked pair (module docstring, item 5): the best, which does reduce the gap,
            # joins tentatively and the others are refitted on top of it
            say(f"lookahead: {best} ({current.gap:.3g} -> {res['gap_after']:.3g}) is not "
                f"significant alone; refitting the others on top of it")
            tentative = (best, res)
            scores_alone = {n: dataclasses.replace(c) for n, c in scores.items()}
        selected.append(best)
        hold = {**hold, **{k: res["params"][k] for k in res["refined_in_time"]}}
        fixed = {**valve_fixed, **res["params"]}
        current = res["score"]
        final_train_gap = res["gap_train"]
        pool = [n for n in pool if n != best and not any(best in s and n in s
                                                         for s in EXCLUSIVE)]
    if tentative is not None:  # the pool ran out before the lookahead round
        selected, fixed, scores = [], dict(calibrated), scores_alone
        current, final_train_gap = score0, train_gap0
    for n, c in scores.items():
        c.significant = n in selected
    return Selection(selected, scores, current, fixed, final_train_gap)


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


def _sweep(fn, grid, scheduler, workers, desc):
    from hydrodesign.sweep import sweep

    return sweep(fn, grid, scheduler=scheduler, workers=workers, desc=desc)


def diagnose(campaign: Campaign, model_text: str | None = None, where: str = "<model>",
             candidates: Iterable[str] | None = None,
             train: Sequence[str] | None = None, held: Sequence[str] | None = None,
             f_max: float | None = None, max_effects: int = 2,
             nominal_params: Sequence[str] = DEFAULT_NOMINAL,
             scheduler=None, workers: int | None = None, n_regions: int = 12,
             progress: Callable[[str], None] | None = None,
             time_domain: bool = True, held_horizon: float = td.HELD_HORIZON) -> Diagnosis:
    """Diagnose the sim-to-real gap of ``campaign`` (module docstring).

    ``model_text``: the nominal model (TOML text; default: built from the campaign's ``[rig]``
    facts by :func:`nominal_model_text`);
    ``candidates``: names from the library (default: all); ``train``/``held``: run files
    (default :func:`split_runs`); ``f_max``: highest SIDF frequency used; ``nominal_params``:
    the model's own parameters calibrated (split into the valve and the actuator stage by
    :func:`~hydrodesign.diagnosis.calibration.stage_of`); ``time_domain``: use the
    time-domain windows (default); ``scheduler`` / ``workers``: where the refits run
    (:func:`hydrodesign.sweep.sweep`; ``"serial"`` for a loop in this process)."""
    import time as _time

    from hydrodesign.errors import InputError
    from hydrodesign.modelfile import loads_model

    t_start = _time.perf_counter()
    say = progress or (lambda s: None)
    if model_text is None:
        model_text = nominal_model_text(campaign)
        where = f"nominal model of {campaign.name}"
    pool = list(LIBRARY if candidates is None else candidates)
    for n in pool:
        if n not in LIBRARY:
            raise InputError(f"candidate {n!r} is not in the library ({', '.join(LIBRARY)})")
    tr, ho = split_runs(campaign)
    train = list(train) if train is not None else tr
    held = list(held) if held is not None else ho
    wins = td.windows(campaign, held_horizon) if time_domain else []
    say(f"SIDF of {len(train) + len(held)} runs; time-domain windows: "
        f"{', '.join(w.name + ' (' + w.role + ')' for w in wins) or 'none'}")
    table = estimate_sidf(campaign, list(train) + list(held), transients=TRANSIENTS)
    pts_train = fit_points(campaign, table, train, f_max=f_max,
                           motion_distortion=MOTION_DISTORTION)
    pts_held = fit_points(campaign, table, held, f_max=f_max,
                          motion_distortion=MOTION_DISTORTION)
    if TRANSIENTS != "none":
        # the removal changes the values of the points the plain estimate admits, never
        # which points: the set the engine's gates were measured with (TRANSIENTS)
        plain = estimate_sidf(campaign, list(train) + list(held), transients="none")
        admitted = {(p.run, p.output, p.frequency_hz)
                    for p in fit_points(campaign, plain, list(train) + list(held),
                                        f_max=f_max, motion_distortion=MOTION_DISTORTION)}
        pts_train = [p for p in pts_train if (p.run, p.output, p.frequency_hz) in admitted]
        pts_held = [p for p in pts_held if (p.run, p.output, p.frequency_hz) in admitted]
    if not pts_train or not pts_held:
        raise InputError(f"{campaign.path or campaign.name}: no usable SIDF points in the "
                         f"training or held-out runs")
    # the candidates of this campaign: those whose size the [rig] facts fix take it from
    # them (candidates.library); a listed line far above the measured band is none
    facts = dict(campaign.rig)
    f_measured = max(p.frequency_hz for p in [*pts_train, *pts_held])
    lib = library(facts, f_measured)
    for n in [n for n in pool if n not in lib]:
        say(f"{n}: not a candidate here (the listed lines' first resonance, "
            f"{listed_line_resonance(facts):.0f} Hz, lies far above the measured "
            f"{f_measured:.0f} Hz)")
    pool = [n for n in pool if n in lib]
    _, info = loads_model(model_text, where)
    dae0 = info.dae
    nominal_params = [n for n in nominal_params if n in dae0.parameter_names and dae0.uses(n)]
    sim_runs = {r.file: r for r in campaign.runs if r.file in set(held) | set(train)}
    say("calibrating the nominal model: valve stage, then actuator stage")
    train_w = [w for w in wins if w.role == "train"]

    def correct(d, pts, ql):
        return defect_corrected(d, pts, sim_runs, campaign.sample_rate, ql)

    def refine(d) -> dict[str, float]:
        return time_calibrated(d, dae0, nominal_params, train_w, campaign.sample_rate)
    # the rest values of the training runs (the rest prelude of a stepped-sine run: the
    # command and the pressures that hold the load), fitted with the SIDF (STATIC_REST)
    statics = (static_points(campaign, train, excitations=("stepped-sine",))
               if STATIC_REST else [])
    if statics:
        say(f"rest values of {len(statics)} training runs fitted with the SIDF")
    cal = calibrate(dae0, pts_train, nominal_params,
                    correct=correct if DEFECT_ITERATIONS else None, refine=refine,
                    statics=statics)
    act_params = [n for n in nominal_params if stage_of(n) == "actuator"]
    say("scoring the calibrated model on the held-out data")
    held_runs = {r.file: r for r in campaign.runs if r.file in set(held)}
    score0 = score_model(cal.dae, pts_held, wins, campaign.sample_rate, held_runs)
    nominal_gap = score0.gap
    say(f"nominal gap {nominal_gap:.3g} (SIDF {score0.g_f:.3g}, time {score0.g_t:.3g})")
    base = {"model": model_text, "where": where, "nominal_params": act_params,
            "train": pts_train, "held": pts_held, "windows": wins, "runs": sim_runs,
            "sample_rate": campaign.sample_rate, "statics": statics, "facts": facts,
            "f_measured": f_measured}
    # refits start from the model's own values of the actuator-stage parameters and from the
    # candidates' start values (GreyBoxFit bounds each parameter to [1/4, 4] × its start, so
    # starting from an earlier fit would let the bounds drift); the valve stage stays fixed
    valve_fixed = {k: v for k, v in cal.params.items() if stage_of(k) == "valve"}

    def refit_round(selected: list[str], hold: dict[str, float], pool: list[str],
                    rnd: int) -> list[dict]:
        grid = [{**base, "names": [*selected, n], "fixed": valve_fixed, "hold": hold}
                for n in pool]
        return _sweep(refit, grid, scheduler, workers, f"diagnose round {rnd}")
    sel = forward_selection(pool, cal.params, score0, cal.train_gap, refit_round,
                            max_effects, say, lib)
    selected, scores, current, fixed = sel.selected, sel.scores, sel.score, sel.params
    final_train_gap = sel.train_gap
    steps = [w for w in wins if w.role == "report"]
    steps_nominal = steps_final = []
    if steps:
        say(f"simulating the {len(steps)} step runs (reported)")
        steps_nominal = td.residuals(cal.dae, steps, campaign.sample_rate,
                                     signals=("x_p", "x_m", "dp"))
        steps_final = steps_nominal
        if selected:
            dae_f, _ = build_extended(model_text, where, selected, lib)
            steps_final = td.residuals(dae_f.with_parameters(**_known(dae_f, fixed)), steps,
                                       campaign.sample_rate, signals=("x_p", "x_m", "dp"))
    explained = explained_by(current, attributed=bool(selected))
    cands = sorted(scores.values(), key=lambda c: (not c.significant, c.gap_after))
    final_sidf = current.sidf
    seconds = _time.perf_counter() - t_start
    say(f"selected: {', '.join(selected) or 'nothing'}; remaining gap {current.gap:.3g} "
        f"({'explained' if explained else 'unexplained'}); {seconds:.0f} s")
    return Diagnosis(campaign.name, nominal_gap,
                     regions(score0.sidf, campaign, score0.time, wins)[:n_regions],
                     cands, selected, current.gap, bool(explained), train, held,
                     dict(cal.params), fixed,
                     regions(final_sidf, campaign, current.time, wins)[:n_regions],
                     cal.train_gap, final_train_gap, score0.g_f, score0.g_t, current.g_f,
                     current.g_t, [w.name for w in wins], score0, current,
                     {r.file: _level(r) for r in campaign.runs}, seconds, steps_nominal,
                     steps_final)

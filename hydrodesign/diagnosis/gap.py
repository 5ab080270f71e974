"""Stage 3 of the diagnosis, the gap: one dimensionless measure of how far a model is from
the held-out data, in units of the measurement noise (≈ 1 for a perfect model).

- The frequency-domain part g_f: the RMS over the held-out SIDF points of the
  noise-normalised log-complex error r = log(G_model/G_meas)/ε (magnitude [Np] and phase
  [rad], each divided by the point's relative SIDF noise ε floored at
  ``DiagnosisSettings.eps_floor``, as in the fit), G_model the model's own SIDF from a
  non-linear simulation of the held-out run with its measured excitation and controller
  (:func:`simulated_sidf`: the score is a validation by simulation, free of the
  describing-function approximations the training fit makes).
- The time-domain part g_t: the RMS over the held-out windows and signals of NRMSE/ε_t
  (ε_t the noise floor of the record, :mod:`.timedomain`).
- Combined as gap = √(w_f g_f² + w_t g_t²), ½ each (g_f alone without a time-domain
  window): equal weights *per view*, not per point. The SIDF has hundreds of points and the
  time domain a few signals, but each view sees effects the other cannot (an overlap at
  small amplitudes is a first-harmonic gain loss the SIDF resolves; a supply sag at large
  flows is invisible to a linearisation), so neither may be drowned by the other's number
  of points.

A :class:`Score` also keeps the per-unit gaps (each held-out SIDF run × output signal, each
time-domain window × signal) that the significance rule and the explained test compare.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from hydrodesign.identification.data import Run
from hydrodesign.identification.fit import FitResult, GreyBoxFit
from hydrodesign.identification.points import FitPoint

from . import timedomain as td
from .settings import DEFAULTS, DiagnosisSettings


@dataclasses.dataclass(frozen=True)
class HeldSidf:
    """The model's SIDF at the held-out points (what a Score keeps of a FitResult: plain
    numbers, so that a Score travels back from a worker)."""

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


def weighted_residuals(res: FitResult | HeldSidf,
                       eps_floor: float = DEFAULTS.eps_floor) -> np.ndarray:
    """(N, 2) noise-normalised log errors (magnitude [Np], phase [rad]) per point of ``res``."""
    g = np.array([p.gain for p in res.points])
    ratio = res.model_gain / g
    w = np.array([max(p.eps, eps_floor) for p in res.points])
    return np.column_stack([np.log(np.abs(ratio)) / w, np.angle(ratio) / w])


def gap_of(res: FitResult | HeldSidf, eps_floor: float = DEFAULTS.eps_floor) -> float:
    """The frequency-domain part g_f of the gap (module docstring)."""
    r = weighted_residuals(res, eps_floor)
    return float(math.sqrt(np.mean(r ** 2))) if r.size else float("nan")


def combine(g_f: float, g_t: float, settings: DiagnosisSettings = DEFAULTS) -> float:
    """gap = √(w_f g_f² + w_t g_t²) (either alone when the other is missing)."""
    if not np.isfinite(g_t):
        return g_f
    if not np.isfinite(g_f):
        return g_t
    return float(math.sqrt(settings.w_sidf * g_f ** 2 + settings.w_time * g_t ** 2))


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
    def of(sidf: FitResult | HeldSidf | None, time: list[td.SignalResidual],
           settings: DiagnosisSettings = DEFAULTS) -> Score:
        if isinstance(sidf, FitResult):
            sidf = HeldSidf.of(sidf)
        g_f = gap_of(sidf, settings.eps_floor) if sidf is not None else math.nan
        g_t = td.td_gap(time)
        units: dict[str, float] = {}
        if sidf is not None:
            r = weighted_residuals(sidf, settings.eps_floor)
            for run, sig in dict.fromkeys((p.run, p.output) for p in sidf.points):
                idx = [i for i, p in enumerate(sidf.points) if p.run == run and p.output == sig]
                units[f"{run}:{sig}"] = float(math.sqrt(np.mean(r[idx] ** 2)))
        for s in time:
            units[f"{s.window}:{s.signal}"] = float(s.normalised)
        return Score(sidf, list(time), g_f, g_t, combine(g_f, g_t, settings), units)

    @staticmethod
    def failed() -> Score:
        """The score of a model that cannot be evaluated: every gap infinite."""
        return Score(None, [], math.inf, math.inf, math.inf, {})


def spread(units: dict[str, float]) -> float:
    """Standard deviation of the per-unit gaps (0 for fewer than two units)."""
    v = np.array([x for x in units.values() if np.isfinite(x)])
    return float(np.std(v, ddof=1)) if v.size > 1 else 0.0


def evaluate(dae, points: Sequence[FitPoint],
             eps_floor: float = DEFAULTS.eps_floor) -> FitResult:
    """The model's quasi-linear SIDF at ``points`` (no fitting: the NLP at its start)."""
    name = next(s.name for s in dae.parameters if s.name.startswith("actuator.")
                or s.name.startswith("valve."))
    return GreyBoxFit(dae, points, [name], eps_floor=eps_floor).at_start(uncertainty=False)


def simulated_sidf(dae, held: Sequence[FitPoint], runs: dict[str, Run],
                   sample_rate: float) -> HeldSidf:
    """The model's SIDF at the points ``held`` by non-linear simulation: each of their runs
    simulated with its measured excitation and its own position controller
    (:func:`~hydrodesign.identification.validate.validate_run`) and put through the same
    estimator as the measurement (same windows, same input column, the plain Fourier
    estimate), so that the score compares like with like — no describing-function
    approximation in it (the quasi-linear SIDF of :class:`GreyBoxFit` is several dB off at
    the resonance and at off-centre positions where the simulated one is within the noise).
    A run whose simulation fails gives infinite errors at its points (scored, never
    hidden)."""
    from hydrodesign.identification.sidf import sidf_of_run
    from hydrodesign.identification.validate import validate_run

    gains: dict[tuple[str, str, float], complex] = {}
    for file in dict.fromkeys(p.run for p in held):
        outs = sorted({p.output for p in held if p.run == file})
        try:
            sim = validate_run(dae, runs[file], sample_rate, outs).simulated
            for row in sidf_of_run(sim, sample_rate, outs, transients="none"):
                gains[(file, row.output, row.frequency_hz)] = complex(row.gain)
        except Exception:  # noqa: BLE001 - a model that cannot be simulated scores inf
            pass
    model = np.array([gains.get((p.run, p.output, p.frequency_hz), complex(math.inf, 0.0))
                      for p in held])
    return HeldSidf(list(held), model)


def score_model(dae, held: Sequence[FitPoint], wins: Sequence[td.Window],
                sample_rate: float, runs: dict[str, Run] | None = None,
                settings: DiagnosisSettings = DEFAULTS) -> Score:
    """The held-out :class:`Score` of ``dae``: the SIDF part by :func:`simulated_sidf` when the
    held-out ``runs`` are given (the diagnosis), else by the quasi-linear model
    (:func:`evaluate`); the time-domain part by simulating the held-out windows."""
    if not held:
        sidf = None
    elif runs is not None:
        sidf = simulated_sidf(dae, held, runs, sample_rate)
    else:
        sidf = evaluate(dae, held, settings.eps_floor)
    time = td.residuals(dae, [w for w in wins if w.role == "held"], sample_rate,
                        settings=settings)
    return Score.of(sidf, time, settings)

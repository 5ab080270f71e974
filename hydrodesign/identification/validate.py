"""Cross-validation: the identified non-linear model against runs not used for fitting.

PHYSICS.md §5 (the thesis' procedure, last step): simulate the identified non-linear model
with the measured excitation and the run's own position controller (virtual rig,
:func:`~hydrodesign.identification.rig.simulate_run` with the recorded ``r``), and compare
with the measured time responses:

    NRMSE = ‖y_sim − y_meas‖₂ / ‖y_meas − mean(y_meas)‖₂   per run and signal,

i.e. the RMS error relative to the signal's own variation (0: perfect; 1: no better than the
measured mean; the complement of MATLAB's ``compare`` fit). For stepped-sine runs the same
simulation also gives the model's SIDF, compared point by point with the measured one
(:func:`model_sidf`), which keeps the run's transients, amplitudes and non-linearity in both;
or, without the transients, from the model's periodic steady state per segment
(:func:`model_frf`, module :mod:`.periodic`), what ``identify``'s ``frf_check`` uses: a
position loop that rings with a damping ratio near zero carries into each segment a ringing
set by the whole run before it, which the model reproduces only in kind.

A loop beyond its stability margin does not settle after a step: it limit-cycles (example_c's
step runs, kp = 5 1/m: ±150 bar at 10.9 Hz to the end of the record). The phase of such a
cycle is not reproducible sample by sample (a 1 % frequency error drifts half a cycle in 3 s,
and NRMSE then exceeds 100 % whatever the amplitude), so a step run also reports its
sustained oscillation, measured and simulated (:func:`sustained_oscillation`): frequency and
amplitude of the dominant sinusoid over the record's tail, which is what a describing-
function analysis of the loop predicts and what the model is to be judged on there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np

from hydrodesign.core.system import Dae

from .data import Campaign, Run
from .rig import simulate_run
from .sidf import SidfTable, sidf_of_run


def nrmse(y_sim: np.ndarray, y_meas: np.ndarray) -> float:
    """‖y_sim − y_meas‖ / ‖y_meas − mean(y_meas)‖ (see the module docstring)."""
    y_meas = np.asarray(y_meas, dtype=float)
    den = float(np.linalg.norm(y_meas - np.mean(y_meas)))
    num = float(np.linalg.norm(np.asarray(y_sim, dtype=float) - y_meas))
    return num / den if den > 0 else float("inf")


#: the tail of a step run searched for a sustained oscillation: from this long after the last
#: step to the end of the record [s]
CYCLE_SETTLE = 0.5
#: an oscillation is sustained when its amplitude in the second half of the tail is at least
#: this fraction of the first half's (a decaying ring-out is not a limit cycle)
CYCLE_SUSTAINED = 0.8
#: and when its amplitude is at least this many times the RMS of what else the tail holds
#: (noise, ring-outs, drift): the line carries more power than the rest together
CYCLE_SNR = 1.5


@dataclasses.dataclass(frozen=True)
class Oscillation:
    """A sustained oscillation of one signal: frequency [Hz] and amplitude (signal units)."""

    frequency_hz: float
    amplitude: float


def _dominant(t: np.ndarray, y: np.ndarray, f_lo: float, f_hi: float) -> tuple[float, float,
                                                                                  float]:
    """(frequency, amplitude, residual RMS) of the dominant sinusoid of y (mean and trend
    removed): periodogram peak on a grid of 1/(20 T), refined by a parabola through the peak
    and its neighbours, amplitude by least squares."""
    tau = t - t[0]
    basis0 = np.column_stack([np.ones_like(tau), tau])
    y = y - basis0 @ np.linalg.lstsq(basis0, y, rcond=None)[0]
    span = float(tau[-1]) if tau.size > 1 else 0.0
    grid = np.arange(f_lo, f_hi, 1.0 / (20.0 * span))
    power = _amplitude_spectrum(tau, y, grid)
    k = int(np.argmax(power))
    f = float(grid[k])
    if 0 < k < grid.size - 1:
        a, b, c = power[k - 1], power[k], power[k + 1]
        den = a - 2 * b + c
        if den < 0:
            f += 0.5 * (a - c) / den * float(grid[1] - grid[0])
    amp, resid = _line(tau, y, f)
    return f, amp, float(np.sqrt(np.mean(resid ** 2)))


def _amplitude_spectrum(tau: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """|Σ_n y_n e^(−2πj f τ_n)| at the frequencies ``grid`` = f₀ + k/(20 T), T = τ_N−1.

    For uniform samples (τ_n = n·Δt to 1e-9 Δt, a recorded run) it is one FFT: with y
    modulated by e^(−2πj f₀ τ) and zero-padded to M = 20 (N − 1) samples, bin k lies at
    f₀ + k/(M Δt) = f₀ + k/(20 T), the grid itself, in O(M log M) instead of the direct
    sum's O(N·len(grid)). Non-uniform samples take the direct sum."""
    n = tau.size
    dt = float(tau[-1]) / (n - 1)
    if np.max(np.abs(tau - dt * np.arange(n))) > 1e-9 * dt:
        return np.abs(np.exp(-2j * np.pi * np.outer(grid, tau)) @ y)
    m = 20 * (n - 1)
    spectrum = np.fft.fft(y * np.exp(-2j * np.pi * grid[0] * tau), m)
    return np.abs(spectrum[: grid.size])


def _line(tau: np.ndarray, y: np.ndarray, f: float) -> tuple[float, np.ndarray]:
    """Amplitude of the sinusoid at ``f`` in y (with a mean and a linear trend, by least
    squares) and the residual."""
    w = 2 * np.pi * f * tau
    basis = np.column_stack([np.cos(w), np.sin(w), np.ones_like(tau), tau])
    coef = np.linalg.lstsq(basis, y, rcond=None)[0]
    return float(np.hypot(coef[0], coef[1])), y - basis @ coef


def sustained_oscillation(t: np.ndarray, y: np.ndarray, t0: float, t1: float | None = None,
                          f_lo: float | None = None, f_hi: float | None = None
                          ) -> Oscillation | None:
    """The sustained oscillation of ``y`` over [t0, t1) (default to the end), or None: the
    dominant sinusoid between ``f_lo`` (default: four periods in the window) and ``f_hi``
    (default a quarter of the sampling rate) is kept when it stands :data:`CYCLE_SNR` ×
    above the residual and holds its amplitude over the window (second half ≥
    :data:`CYCLE_SUSTAINED` × first half)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = (t >= t0) & (t < (t1 if t1 is not None else np.inf))
    t, y = t[keep], y[keep]
    if t.size < 8:
        return None
    span = float(t[-1] - t[0])
    f_lo = f_lo if f_lo is not None else 4.0 / span
    f_hi = f_hi if f_hi is not None else 0.25 / float(np.median(np.diff(t)))
    if f_hi <= f_lo or span * f_lo < 2.0:
        return None
    f, amp, rms = _dominant(t, y, f_lo, f_hi)
    if not amp > CYCLE_SNR * rms:
        return None
    half = t.size // 2
    parts = [_line(t[sl] - t[sl][0], y[sl], f)[0]
             for sl in (slice(0, half), slice(half, t.size))]
    if parts[1] < CYCLE_SUSTAINED * parts[0]:
        return None
    return Oscillation(float(f), float(amp))


@dataclasses.dataclass
class RunValidation:
    """One run simulated on the model: NRMSE per signal, the simulated run and, for a step
    run, the sustained oscillations per signal (measured, model; module docstring)."""

    run: str
    nrmse: dict[str, float]
    simulated: Run
    measured: Run
    cycles: dict[str, tuple[Oscillation, Oscillation | None]] = dataclasses.field(
        default_factory=dict)

    def cycles_dict(self) -> dict[str, dict[str, list[float | None]]]:
        """JSON form: signal → {"frequency_hz": [rig, model], "amplitude": [rig, model]}."""
        return {s: {"frequency_hz": [m.frequency_hz, None if x is None else x.frequency_hz],
                    "amplitude": [m.amplitude, None if x is None else x.amplitude]}
                for s, (m, x) in self.cycles.items()}

    def plot(self, path: str | None = None, signals: Sequence[str] | None = None):
        """Overlay of measured and simulated signals (one axis per signal)."""
        import matplotlib

        if path:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        from hydrodesign.io import atomic_path

        names = list(signals or self.nrmse)
        fig, axes = plt.subplots(len(names), 1, sharex=True, squeeze=False,
                                 figsize=(8.0, 1.9 * len(names) + 0.8))
        for ax, n in zip(axes[:, 0], names, strict=True):
            ax.plot(self.measured.t, self.measured.data[n], lw=0.8, label="measured")
            ax.plot(self.simulated.t, self.simulated.data[n], lw=0.8, label="model")
            ax.set_ylabel(n)
            ax.set_title(f"{n}: NRMSE {100 * self.nrmse[n]:.1f} %", fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        axes[-1, 0].set_xlabel("t [s]")
        fig.suptitle(self.run, fontsize=9)
        fig.tight_layout()
        if path:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=130, bbox_inches="tight")
        return fig


def validate_run(dae: Dae, run: Run, sample_rate: float,
                 signals: Iterable[str] | None = None) -> RunValidation:
    """Simulate ``run`` on ``dae`` with its measured ``r`` and controller; NRMSE of
    ``signals`` (default the run's outputs that the run has)."""
    sim = simulate_run(dae, run, sample_rate, sensors=None, use_recorded_r=True)
    names = [s for s in (signals or run.outputs) if s in run.data and s in sim.data]
    cycles: dict[str, tuple[Oscillation, Oscillation | None]] = {}
    if run.excitation == "step" and run.steps:
        t0 = max(s.t for s in run.steps) + CYCLE_SETTLE
        for s in names:
            meas = sustained_oscillation(run.t, run.data[s], t0)
            if meas is not None:
                cycles[s] = (meas, sustained_oscillation(sim.t, sim.data[s], t0))
    return RunValidation(run.file, {s: nrmse(sim.data[s], run.data[s]) for s in names},
                         sim, run, cycles)


def cross_validate(dae: Dae, campaign: Campaign, runs: Iterable[str] | None = None,
                   signals: Iterable[str] | None = None) -> dict[str, RunValidation]:
    """:func:`validate_run` for the runs ``runs`` (files; default: every run)."""
    chosen = [r for r in campaign.runs if runs is None or r.file in set(runs)]
    return {r.file: validate_run(dae, r, campaign.sample_rate, signals) for r in chosen}


def model_frf(dae: Dae, run: Run, sample_rate: float,
              outputs: Iterable[str] | None = None) -> tuple[SidfTable, SidfTable]:
    """(measured, model) SIDF of the stepped-sine ``run``: the measured one
    (:func:`~.sidf.sidf_of_run`, free response removed) and the model's describing function
    from its periodic steady state at each segment (:mod:`.periodic`), which no transient of
    the run's history biases; rows in the same order, for :func:`frf_check`."""
    from .periodic import run_describing_function

    outs = [o for o in (outputs if outputs is not None else run.outputs)
            if o not in ("t", "r", "u") and o in run.data]
    meas = SidfTable(sidf_of_run(run, sample_rate, outs))
    model, _ = run_describing_function(dae, run, sample_rate, outs)
    return meas, model


def model_sidf(validation: RunValidation, sample_rate: float,
               outputs: Iterable[str] | None = None) -> tuple[SidfTable, SidfTable]:
    """(measured, model) SIDF of a validated stepped-sine run, same windows and input."""
    outs = list(outputs) if outputs is not None else list(validation.nrmse)
    meas = SidfTable(sidf_of_run(validation.measured, sample_rate, outs))
    sim = SidfTable(sidf_of_run(validation.simulated, sample_rate, outs))
    return meas, sim


#: the relative noise (std of log N) above which a measured SIDF point cannot check a model to
#: 1 dB / 5° (its own 1σ is then 0.43 dB / 2.9°): :func:`frf_check` counts it apart
FRF_CHECK_NOISE = 0.05


def frf_check(meas: SidfTable, sim: SidfTable, f_max: float = 100.0,
              noise_max: float = FRF_CHECK_NOISE) -> dict[str, dict]:
    """A model's SIDF (:func:`model_frf`: its periodic steady state per segment; or
    :func:`model_sidf`: the SIDF of its simulation of the measured run) against the measured
    one, per output up to ``f_max`` [Hz]: ``max_db`` / ``max_deg`` (the largest absolute
    errors) and the frequencies where they occur, over the points whose measured relative
    noise is at most ``noise_max``; ``points`` checked, ``noisy`` left out and ``failed``
    (the model gives no gain there: an orbit that did not converge). The describing function
    of a non-linear run is what the model's periodic response gives, so this judges the model
    where the quasi-linear fit's own describing function is approximate (a saturating pilot,
    a large motion)."""
    out: dict[str, dict] = {}
    for a, b in zip(meas.rows, sim.rows, strict=True):
        if a.frequency_hz > f_max:
            continue
        row = out.setdefault(a.output, {"max_db": 0.0, "at_db_hz": None, "max_deg": 0.0,
                                        "at_deg_hz": None, "points": 0, "noisy": 0,
                                        "failed": 0})
        if not np.isfinite(b.gain) or b.gain == 0:
            row["failed"] += 1
            continue
        eps = a.gain_db_std / (20.0 / np.log(10.0))
        if not eps <= noise_max:
            row["noisy"] += 1
            continue
        ratio = b.gain / a.gain
        e_db, e_deg = abs(20 * np.log10(abs(ratio))), abs(np.degrees(np.angle(ratio)))
        row["points"] += 1
        if e_db >= row["max_db"]:
            row["max_db"], row["at_db_hz"] = float(e_db), float(a.frequency_hz)
        if e_deg >= row["max_deg"]:
            row["max_deg"], row["at_deg_hz"] = float(e_deg), float(a.frequency_hz)
    return out


def sidf_errors(meas: SidfTable, sim: SidfTable, f_max: float | None = None
                ) -> list[tuple[str, float, float, float]]:
    """(output, frequency, dB error, degree error) of the model SIDF against the measured."""
    out = []
    for a, b in zip(meas.rows, sim.rows, strict=True):
        if f_max is not None and a.frequency_hz > f_max:
            continue
        ratio = b.gain / a.gain
        out.append((a.output, a.frequency_hz, float(20 * np.log10(abs(ratio))),
                    float(np.degrees(np.angle(ratio)))))
    return out

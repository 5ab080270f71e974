"""Sinusoidal-input describing functions (SIDF) from stepped-sine runs (PHYSICS.md §5).

For an input u = u₀ + a sin ωt and, after the transient, an output y, the SIDF at (a, ω) is
N(a, ω) = Y₁/U₁, the ratio of the first Fourier coefficients of y and u over a whole number of
periods (seed Chapter 3, as read in PHYSICS.md §5). :func:`estimate_sidf` computes it per
stepped-sine segment of a :class:`~hydrodesign.identification.data.Campaign`:

- window: the measured part [t_measure, t_end) of the segment, cut to the largest whole number
  of periods that fits, counted back from its end (N samples, N·Δt within half a sample of the
  periods); the window mean is removed first (a DC level such as the piston position would
  otherwise leak into Y₁ through the half-sample misfit);
- Y_k = :func:`hydrodesign.core.frequency.fourier_coefficient` of harmonic k, for k = 1…K
  (K = ``harmonics``, only harmonics below the Nyquist frequency); U₁ likewise of the run's
  input (what the valve got, so a position loop around the test does not bias N);
- distortion = √(Σ_{k=2..K} |Y_k|²)/|Y₁| (higher-order SIDF: how non-linear the point is);
- noise: the residual after removing the mean and the K harmonics, σ² = Σr²/(N − 2K − 1),
  taken as white; the first-harmonic estimate then has a standard deviation σ√(2/N) in each
  of its components, so the relative standard deviation of N is
  ε = √((σ_y√(2/N)/|Y₁|)² + (σ_u√(2/N)/|U₁|)²), reported as ε·20/ln 10 dB and ε·180/π degrees
  (small-ε linearisation; coloured noise makes it an estimate, not a bound).

Closed-form describing functions of two static non-linearities (Gelb & Vander Velde 1968,
Slotine & Li 1991 §5.3), for identifying them from the amplitude dependence:
:func:`describing_function_saturation` and :func:`describing_function_dead_zone`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.frequency import FrequencyResponse, fourier_coefficient
from ..errors import InputError
from ..io import atomic_path, atomic_write
from .data import Campaign, Run, Segment

#: Columns of :meth:`SidfTable.to_csv`.
CSV_COLUMNS = ("run", "output", "frequency_hz", "amplitude", "gain", "phase_deg", "distortion")


# ---- closed-form describing functions --------------------------------------------------------
def _sat_fraction(a: np.ndarray, limit: float) -> np.ndarray:
    """(2/π)(asin ρ + ρ√(1−ρ²)), ρ = min(limit/a, 1): the SIDF of a unit-slope saturation."""
    rho = np.minimum(limit / a, 1.0)
    return (2.0 / np.pi) * (np.arcsin(rho) + rho * np.sqrt(1.0 - rho * rho))


def describing_function_saturation(a: float | np.ndarray, limit: float,
                                   slope: float = 1.0) -> float | np.ndarray:
    """SIDF of the saturation y = slope·clip(x, −limit, limit) for x = a sin ωt:
    N(a) = slope for a ≤ limit, else (2·slope/π)[asin(ρ) + ρ√(1 − ρ²)], ρ = limit/a
    (Gelb & Vander Velde 1968; Slotine & Li 1991 eq. 5.8). Real: no phase shift."""
    if limit <= 0:
        raise ValueError("limit must be positive")
    a_arr = np.asarray(a, dtype=float)
    if np.any(a_arr <= 0):
        raise ValueError("the amplitude a must be positive")
    n = slope * _sat_fraction(a_arr, limit)
    return float(n) if np.ndim(n) == 0 else n


def describing_function_dead_zone(a: float | np.ndarray, width: float,
                                  slope: float = 1.0) -> float | np.ndarray:
    """SIDF of the dead zone y = slope·(x − width·sgn x) for |x| > width, 0 inside, where
    ``width`` is the half-width of the dead band |x| ≤ width:
    N(a) = 0 for a ≤ width, else slope·[1 − (2/π)(asin ρ + ρ√(1 − ρ²))], ρ = width/a
    (a dead zone is the identity minus a saturation at ±width; Slotine & Li 1991 eq. 5.9)."""
    if width <= 0:
        raise ValueError("width must be positive")
    a_arr = np.asarray(a, dtype=float)
    if np.any(a_arr <= 0):
        raise ValueError("the amplitude a must be positive")
    n = slope * (1.0 - _sat_fraction(a_arr, width))
    return float(n) if np.ndim(n) == 0 else n


# ---- estimation ------------------------------------------------------------------------------
@dataclass(frozen=True)
class SidfPoint:
    """One SIDF estimate: ``run`` (its file), ``output`` at ``frequency_hz`` and the segment's
    commanded ``amplitude`` (input units); ``gain`` the complex N = Y₁/U₁; ``phase_deg`` its
    phase, unwrapped along frequency within the run and output; ``input_amplitude`` = |U₁|."""

    run: str
    output: str
    frequency_hz: float
    amplitude: float
    gain: complex
    phase_deg: float
    distortion: float
    input_amplitude: float
    input_distortion: float
    output_amplitude: float
    gain_db_std: float
    phase_deg_std: float
    periods: int

    @property
    def magnitude(self) -> float:
        """|N| in output units per unit input."""
        return abs(self.gain)

    @property
    def gain_db(self) -> float:
        return 20.0 * math.log10(abs(self.gain)) if self.gain != 0 else -math.inf


@dataclass
class SidfTable:
    """SIDF estimates of a campaign: one :class:`SidfPoint` per run, segment and output."""

    rows: list[SidfPoint] = field(default_factory=list)
    input: str = "u"

    def __len__(self) -> int:
        return len(self.rows)

    def select(self, run: str | None = None, output: str | None = None) -> list[SidfPoint]:
        """The rows of one run (its file) and/or output, in frequency order."""
        rows = [r for r in self.rows if (run is None or r.run == run)
                and (output is None or r.output == output)]
        return sorted(rows, key=lambda r: (r.run, r.output, r.frequency_hz))

    @property
    def runs(self) -> list[str]:
        return list(dict.fromkeys(r.run for r in self.rows))

    @property
    def outputs(self) -> list[str]:
        return list(dict.fromkeys(r.output for r in self.rows))

    def response(self, run: str, output: str) -> FrequencyResponse:
        """The SIDF of one run and output as a :class:`FrequencyResponse` (for Bode plots)."""
        rows = self.select(run, output)
        if not rows:
            raise KeyError(f"no SIDF rows for run {run!r}, output {output!r}")
        return FrequencyResponse(np.array([r.frequency_hz for r in rows]),
                                 np.array([r.gain for r in rows]), input=self.input,
                                 output=output, label=run)

    def to_csv(self, path: str) -> None:
        """CSV with columns ``run,output,frequency_hz,amplitude,gain,phase_deg,distortion``;
        ``gain`` is |N| in output units per unit input, ``phase_deg`` the unwrapped phase."""
        with atomic_write(path, newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(CSV_COLUMNS)
            for r in self.rows:
                w.writerow([r.run, r.output, f"{r.frequency_hz:.9g}", f"{r.amplitude:.9g}",
                            f"{abs(r.gain):.9g}", f"{r.phase_deg:.9g}", f"{r.distortion:.6g}"])

    def plot(self, path: str | None = None, outputs: Sequence[str] | None = None):
        """Amplitude × frequency maps: per output, |N| [dB] and phase against frequency, one
        line per run (each run one amplitude level), with ±1σ noise bars."""
        import matplotlib

        if path:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        outs = list(outputs or self.outputs)
        if not outs:
            raise ValueError("no SIDF rows to plot")
        fig, axes = plt.subplots(2, len(outs), sharex="col", squeeze=False,
                                 figsize=(4.2 * len(outs) + 1.0, 5.5))
        for j, out in enumerate(outs):
            for run in self.runs:
                rows = self.select(run, out)
                if not rows:
                    continue
                f = np.array([r.frequency_hz for r in rows])
                amps = sorted({round(r.amplitude, 12) for r in rows})
                stem = run.rsplit("/", 1)[-1].split(".")[0]
                label = (f"{stem} (a = {amps[0]:.3g})" if len(amps) == 1 else
                         f"{stem} (a = {amps[0]:.2g}…{amps[-1]:.2g})")
                axes[0, j].errorbar(f, [r.gain_db for r in rows],
                                    yerr=[r.gain_db_std for r in rows], marker="o", ms=3,
                                    capsize=2, label=label)
                axes[1, j].errorbar(f, [r.phase_deg for r in rows],
                                    yerr=[r.phase_deg_std for r in rows], marker="o", ms=3,
                                    capsize=2)
            axes[0, j].set_title(f"{out} / {self.input}")
            axes[0, j].set_ylabel("|N| [dB]")
            axes[1, j].set_ylabel("phase [deg]")
            axes[1, j].set_xlabel("frequency [Hz]")
            for ax in axes[:, j]:
                ax.set_xscale("log")
                ax.grid(True, which="both", alpha=0.3)
            axes[0, j].legend(fontsize=6)
        fig.tight_layout()
        if path:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=150, bbox_inches="tight")
        return fig


@dataclass(frozen=True)
class _Harmonics:
    coefficients: np.ndarray  # Y_1..Y_K (complex)
    sigma: float  # residual standard deviation
    n: int  # samples in the window
    periods: int


def _window(t: np.ndarray, seg: Segment, sample_rate: float) -> tuple[slice, int]:
    """Samples of the last whole periods of the measured part [t_measure, t_end)."""
    dt = 1.0 / sample_rate
    inside = np.flatnonzero((t >= seg.t_measure - 1e-9 * dt) & (t < seg.t_end - 1e-9 * dt))
    if inside.size < 2:
        raise InputError(f"segment at {seg.frequency} Hz: no samples in its measured part")
    span = (t[inside[-1]] - t[inside[0]]) + dt  # [first, last + dt) is covered by the samples
    period = 1.0 / seg.frequency
    periods = int(math.floor(span / period + 1e-9))
    if periods < 1:
        raise InputError(f"segment at {seg.frequency} Hz: less than one period measured")
    n = int(round(periods * period * sample_rate))
    last = int(inside[-1])
    first = max(int(inside[0]), last - n)
    return slice(first, last + 1), periods


def _harmonics(t: np.ndarray, y: np.ndarray, f: float, k_max: int) -> _Harmonics:
    y = y - np.mean(y)
    coeffs = np.array([fourier_coefficient(t, y, f, k, whole_periods=False)
                       for k in range(1, k_max + 1)])
    fitted = sum((c * np.exp(1j * 2 * np.pi * f * k * t)).real
                 for k, c in enumerate(coeffs, start=1))
    resid = y - fitted
    dof = max(t.size - 2 * k_max - 1, 1)
    return _Harmonics(coeffs, float(math.sqrt(np.sum(resid ** 2) / dof)), t.size,
                      int(round((t[-1] - t[0]) * f)))


def sidf_of_run(run: Run, sample_rate: float, outputs: Iterable[str] | None = None,
                harmonics: int = 5) -> list[SidfPoint]:
    """SIDF points of one stepped-sine run (see the module docstring); ``outputs`` defaults to
    the run's outputs."""
    if run.excitation != "stepped-sine" or not run.segments:
        raise InputError(f"{run.file}: SIDF needs a stepped-sine run with segments "
                         f"(excitation is {run.excitation!r})")
    outs = list(outputs) if outputs is not None else list(run.outputs)
    for o in outs:
        if o not in run.data:
            raise InputError(f"{run.file}: no column {o!r} (columns: {', '.join(run.data)})")
    t = run.t
    rows: dict[str, list[SidfPoint]] = {o: [] for o in outs}
    for seg in sorted(run.segments, key=lambda s: s.frequency):
        window, _ = _window(t, seg, sample_rate)
        tw = t[window]
        k_max = max(1, min(harmonics, int(math.floor(0.5 * sample_rate / seg.frequency
                                                      - 1e-9))))
        hu = _harmonics(tw, run.data[run.input][window], seg.frequency, k_max)
        u1 = hu.coefficients[0]
        if abs(u1) == 0.0:
            raise InputError(f"{run.file}: segment at {seg.frequency} Hz: the input "
                             f"{run.input} has no first harmonic")
        eps_u = hu.sigma * math.sqrt(2.0 / hu.n) / abs(u1)
        dist_u = (float(np.sqrt(np.sum(np.abs(hu.coefficients[1:]) ** 2)) / abs(u1))
                  if k_max >= 2 else math.nan)
        for o in outs:
            hy = _harmonics(tw, run.data[o][window], seg.frequency, k_max)
            y1 = hy.coefficients[0]
            gain = complex(y1 / u1)
            eps_y = hy.sigma * math.sqrt(2.0 / hy.n) / abs(y1) if abs(y1) > 0 else math.inf
            eps = math.hypot(eps_y, eps_u)
            dist = (float(np.sqrt(np.sum(np.abs(hy.coefficients[1:]) ** 2)) / abs(y1))
                    if k_max >= 2 and abs(y1) > 0 else math.nan)
            rows[o].append(SidfPoint(
                run=run.file, output=o, frequency_hz=seg.frequency, amplitude=seg.amplitude,
                gain=gain, phase_deg=math.degrees(np.angle(gain)), distortion=dist,
                input_amplitude=abs(u1), input_distortion=dist_u, output_amplitude=abs(y1),
                gain_db_std=20.0 / math.log(10.0) * eps, phase_deg_std=math.degrees(eps),
                periods=hy.periods))
    out: list[SidfPoint] = []
    for o in outs:
        pts = rows[o]
        phases = np.degrees(np.unwrap(np.radians([p.phase_deg for p in pts])))
        out += [_with_phase(p, float(ph)) for p, ph in zip(pts, phases, strict=True)]
    return out


def _with_phase(p: SidfPoint, phase: float) -> SidfPoint:
    from dataclasses import replace

    return replace(p, phase_deg=phase)


def estimate_sidf(campaign: Campaign, runs: Iterable[str] | None = None,
                  outputs: Iterable[str] | None = None, harmonics: int = 5) -> SidfTable:
    """SIDF of every stepped-sine run of ``campaign`` (or of the run files ``runs``), for each
    run's outputs (or the ``outputs`` given, where a run has them)."""
    chosen = campaign.runs_of(excitation="stepped-sine")
    if runs is not None:
        names = list(runs)
        known = {r.file for r in campaign.runs}
        for n in names:
            if n not in known:
                raise InputError(f"run {n!r} is not in the campaign ({', '.join(sorted(known))})")
        chosen = [r for r in chosen if r.file in names]
    if not chosen:
        raise InputError(f"{campaign.path or campaign.name}: no stepped-sine runs to estimate "
                         f"an SIDF from")
    inputs = {r.input for r in chosen}
    wanted = list(outputs) if outputs is not None else None
    rows: list[SidfPoint] = []
    for run in chosen:
        outs = run.outputs if wanted is None else [o for o in wanted if o in run.outputs]
        if outs:
            rows += sidf_of_run(run, campaign.sample_rate, outs, harmonics)
    if not rows:
        raise InputError(f"none of the chosen runs has the outputs {wanted}")
    return SidfTable(rows=rows, input=inputs.pop() if len(inputs) == 1 else "input")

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
  (small-ε linearisation; coloured noise makes it an estimate, not a bound);
- free response (``transients="free-mode"``, the default): a stepped sine run inside a
  position loop near its stability margin keeps ringing at the loop's lightly damped mode
  long after a segment starts (example_c: ζ < 0.005 at 11–12 Hz, an amplitude of the order
  of the forced one, 0.2 s settling), and a Fourier coefficient over a few periods then
  mixes that free oscillation into Y₁ and U₁ (±3 dB, ±20° at the resonance, varying with the
  switching phase, not with amplitude). The free response of a linear(ised) system is a sum
  of decaying modes, so each segment's signals are fitted, by least squares on the same
  window, to the mean, the K harmonics *and* one damped oscillation e^{−στ}(c cos ω_f τ +
  d sin ω_f τ) with (σ, ω_f) common to the segment's signals, plus a linear drift (the slow
  real poles of the loop, over a window of a few periods; variable projection:
  :func:`_free_mode`). It is kept where it explains at least :data:`FREE_FRACTION` of
  what the harmonics leave, in the segment and in the run as a whole, where it is lightly
  damped (ζ ≤ :data:`FREE_ZETA_MAX`, not pinned to an end of its search band), and where
  it does not inflate the first harmonic's variance more than :data:`FREE_VIF_MAX` × (a
  mode too close to the excitation frequency cannot be told from it); elsewhere the plain
  estimate stands unchanged. The first harmonic and its noise then come from that
  regression (covariance σ²(AᵀA)⁻¹), and the point records the mode (``free_mode_hz``,
  ``free_mode_decay``). Where the search looks: about the run's dominant residual
  frequency if it agrees with the setup's consensus over the campaign (the runs of one
  setup share one loop; :func:`reference_frequencies`), else about the consensus, so that
  an oscillation that only one run shows (a dead band's hunting, set by the non-linearity)
  is left to the describing function.

Closed-form describing functions of two static non-linearities (Gelb & Vander Velde 1968,
Slotine & Li 1991 §5.3), for identifying them from the amplitude dependence:
:func:`describing_function_saturation` and :func:`describing_function_dead_zone`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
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
    #: the free oscillation removed from the segment (frequency [Hz], decay rate σ [1/s]),
    #: NaN when none was (module docstring, "free response")
    free_mode_hz: float = math.nan
    free_mode_decay: float = math.nan
    #: |Y_k|/|Y₁| for k = 2…K (the harmonics :attr:`distortion` sums), so that a distortion
    #: can be weighted as another signal of the same motion carries it (:meth:`weighted_distortion`)
    harmonic_ratios: tuple[float, ...] = ()

    @property
    def magnitude(self) -> float:
        """|N| in output units per unit input."""
        return abs(self.gain)

    @property
    def gain_db(self) -> float:
        return 20.0 * math.log10(abs(self.gain)) if self.gain != 0 else -math.inf

    def weighted_distortion(self, power: int) -> float:
        """√(Σ_{k≥2} (k^power |Y_k|)²)/|Y₁|: the distortion of the signal's ``power``-th time
        derivative (1: the velocity of a measured position; −1: of a measured acceleration);
        ``power = 0`` is :attr:`distortion`. NaN without harmonics."""
        if not self.harmonic_ratios:
            return math.nan
        k = np.arange(2, len(self.harmonic_ratios) + 2, dtype=float)
        return float(np.sqrt(np.sum((k ** power * np.asarray(self.harmonic_ratios)) ** 2)))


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

    def plot(self, path: str | None = None, outputs: Sequence[str] | None = None,
             columns: int = 3):
        """Amplitude × frequency maps as a grid: per output a panel of |N| [dB] over one of the
        phase, against frequency, at most ``columns`` outputs side by side; one line per run
        (each run one amplitude level, in the same colour and marker in every panel) with ±1σ
        noise bars; the runs' legend below the grid, off the data."""
        import matplotlib

        if path:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        outs = list(outputs or self.outputs)
        if not outs:
            raise ValueError("no SIDF rows to plot")
        runs = [run for run in self.runs if any(self.select(run, o) for o in outs)]
        cycle = plt.rcParams["axes.prop_cycle"].by_key().get("color", ["C0"])
        markers = "osD^vP*Xh<>"
        style = {run: {"color": cycle[k % len(cycle)], "marker": markers[k % len(markers)]}
                 for k, run in enumerate(runs)}
        ncols = min(columns, len(outs))
        nrows = -(-len(outs) // ncols)
        fig = plt.figure(figsize=(4.3 * ncols, 4.6 * nrows + 0.35 * (len(runs) // 3 + 1)),
                         layout="constrained")
        grid = fig.add_gridspec(2 * nrows, ncols, height_ratios=[3, 2] * nrows)
        labels: dict[str, object] = {}
        for j, out in enumerate(outs):
            r, c = divmod(j, ncols)
            ax_g = fig.add_subplot(grid[2 * r, c])
            ax_p = fig.add_subplot(grid[2 * r + 1, c], sharex=ax_g)
            for run in runs:
                rows = self.select(run, out)
                if not rows:
                    continue
                f = np.array([r.frequency_hz for r in rows])
                kw = {**style[run], "ms": 3.5, "capsize": 2, "linewidth": 1.0}
                line = ax_g.errorbar(f, [r.gain_db for r in rows],
                                     yerr=[r.gain_db_std for r in rows], **kw)
                ax_p.errorbar(f, [r.phase_deg for r in rows],
                              yerr=[r.phase_deg_std for r in rows], **kw)
                labels.setdefault(run, line)
            ax_g.set_title(f"{out} / {self.input}")
            ax_g.set_ylabel("|N| [dB]")
            ax_p.set_ylabel("phase [deg]")
            ax_p.set_xlabel("frequency [Hz]")
            ax_g.tick_params(labelbottom=False)
            for ax in (ax_g, ax_p):
                ax.set_xscale("log")
                ax.grid(True, which="both", alpha=0.3)
        fig.legend(list(labels.values()), [self._run_label(run) for run in labels],
                   loc="outside lower center", ncols=min(3, len(labels)), fontsize=8,
                   frameon=False)
        if path:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=150)
        return fig

    def _run_label(self, run: str) -> str:
        """A run's legend entry: its file stem and its commanded amplitude (range)."""
        amps = sorted({round(r.amplitude, 12) for r in self.select(run)})
        stem = run.rsplit("/", 1)[-1].split(".")[0]
        return (f"{stem} (a = {amps[0]:.3g})" if len(amps) == 1 else
                f"{stem} (a = {amps[0]:.2g}…{amps[-1]:.2g})")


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


#: share of the residual (after mean and harmonics, noise-normalised) a free oscillation must
#: explain, in a segment and in its run, to be removed (module docstring, "free response")
FREE_FRACTION = 0.2
#: largest inflation of the first harmonic's variance by the free-mode columns
FREE_VIF_MAX = 10.0
#: the free-mode frequency is searched within this factor of the run's residual-spectrum peak
FREE_BAND = 1.3
#: only a lightly damped mode is a free oscillation to remove: a fit with a larger damping
#: ratio, or one pinned to an end of the band, is a curve fit of something else (a dead
#: band's hunting, a non-linear transient) and is left in the plain estimate
FREE_ZETA_MAX = 0.3


@dataclass
class _Segment:
    """One segment's window and its regression pieces for the free-response search."""

    seg: Segment
    window: slice
    tau: np.ndarray  # time from the window's start [s]
    k_max: int
    q: np.ndarray  # orthonormal basis of [1, cos kωτ, sin kωτ]
    r: np.ndarray  # noise-normalised residuals of the signals after projection, N × n_sig

    def __post_init__(self) -> None:
        # the ramp column τ of the oscillation's regressors does not depend on (σ, ω): its
        # part orthogonal to the harmonic basis and its products are formed once
        self._ramp = self.tau - self.q @ (self.q.T @ self.tau)
        self._ramp_ramp = float(self._ramp @ self._ramp)
        self._ramp_r = self._ramp @ self.r

    def explained(self, sigma: float, omega: float) -> float:
        """Normalised sum of squares removed by the damped oscillation (σ, ω) (variable
        projection: its columns e^(−στ)cos ωτ, e^(−στ)sin ωτ and the ramp τ orthogonalised
        against the harmonic basis; the two oscillating ones as the real and imaginary parts
        of e^((−σ + jω)τ))."""
        z = np.exp(complex(-sigma, omega) * self.tau)
        m = np.column_stack([z.real, z.imag])
        m = m - self.q @ (self.q.T @ m)
        mr = m.T @ self._ramp
        g = np.empty((3, 3))
        g[:2, :2] = m.T @ m
        g[:2, 2] = g[2, :2] = mr
        g[2, 2] = self._ramp_ramp
        b = np.vstack([m.T @ self.r, self._ramp_r])
        try:
            return float(np.sum(b * np.linalg.solve(g, b)))
        except np.linalg.LinAlgError:
            return 0.0

    @property
    def total(self) -> float:
        return float(np.sum(self.r ** 2))


def _basis(tau: np.ndarray, f: float, k_max: int,
           mode: tuple[float, float] | None = None) -> np.ndarray:
    cols = [np.ones_like(tau)]
    for k in range(1, k_max + 1):
        cols += [np.cos(2 * np.pi * f * k * tau), np.sin(2 * np.pi * f * k * tau)]
    if mode is not None:
        e = np.exp(-mode[0] * tau)
        cols += [e * np.cos(mode[1] * tau), e * np.sin(mode[1] * tau), tau]
    return np.column_stack(cols)


def _free_mode(seg: _Segment, omega0: float, band: float) -> tuple[float, float, float]:
    """(σ, ω_f, explained) of the best damped oscillation of one segment: a scan of ω_f over
    [ω₀/band, ω₀·band] (undamped), then σ and ω_f refined together (Nelder–Mead on the
    explained sum of squares, ω_f kept in the band and σ ≥ −1/s)."""
    from scipy.optimize import minimize

    lo, hi = omega0 / band, omega0 * band
    grid = omega0 * np.geomspace(1.0 / band, band, 41)
    w0 = float(grid[int(np.argmax([seg.explained(0.0, w) for w in grid]))])

    def loss(p: np.ndarray) -> float:
        sigma, omega = p[0] * omega0, p[1] * omega0
        if not lo <= omega <= hi or sigma < -1.0:
            return 0.0
        return -seg.explained(sigma, omega)

    res = minimize(loss, [0.01, w0 / omega0], method="Nelder-Mead",
                   options={"initial_simplex": [[0.0, w0 / omega0], [0.02, w0 / omega0],
                                                [0.0, w0 / omega0 * 1.01]],
                            "xatol": 1e-5, "fatol": 1e-6 * seg.total, "maxiter": 200})
    sigma, omega = float(res.x[0] * omega0), float(res.x[1] * omega0)
    return sigma, omega, -float(res.fun)


def _segments(run: Run, windows: list[tuple[Segment, slice, int]],
              signals: Sequence[str]) -> list[_Segment]:
    """The segments' regression pieces: the signals' residuals after the mean and the
    harmonics, each signal normalised by its own residual standard deviation."""
    t = run.t
    segs: list[_Segment] = []
    for seg, window, k_max in windows:
        tau = t[window] - t[window][0]
        a0 = _basis(tau, seg.frequency, k_max)
        if tau.size <= a0.shape[1] + 2:
            continue
        q, _ = np.linalg.qr(a0)
        cols = []
        for name in signals:
            y = np.asarray(run.data[name][window], dtype=float)
            r = y - q @ (q.T @ y)
            sig = math.sqrt(float(np.sum(r ** 2)) / (y.size - a0.shape[1]))
            cols.append(r / sig if sig > 0 else np.zeros_like(r))
        segs.append(_Segment(seg, window, tau, k_max, q, np.column_stack(cols)))
    return segs


def _frequency_grid(run: Run, segs: Sequence[_Segment]) -> np.ndarray:
    """Frequencies [Hz] of the residual periodogram: from half the lowest excitation
    frequency (at least 0.5 Hz) to a quarter of the lower of the sample rate and four times
    the highest excitation frequency."""
    f_max = 0.25 * min(1.0 / float(np.median(np.diff(run.t))), 4.0 * max(s.seg.frequency
                                                                          for s in segs))
    return np.geomspace(max(0.5, 0.5 * min(s.seg.frequency for s in segs)), f_max, 200)


def _periodogram(segs: Sequence[_Segment], fgrid: np.ndarray) -> np.ndarray:
    """Residual power at ``fgrid``, each segment's periodogram weighed per sample."""
    power = np.zeros_like(fgrid)
    for s in segs:
        e = np.exp(-2j * np.pi * np.outer(fgrid, s.tau))
        power += np.sum(np.abs(e @ s.r) ** 2, axis=1) / s.tau.size ** 2
    return power


def _free_modes(run: Run, windows: list[tuple[Segment, slice, int]],
                signals: Sequence[str], f_ref: float | None = None
                ) -> dict[float, tuple[float, float]]:
    """Per segment frequency: the free oscillation (σ, ω_f) to remove, where it is
    significant (module docstring, "free response"); empty if the run has none. The search
    band is centred on ``f_ref`` [Hz] (the loop's free-response frequency of the run's
    group, :func:`reference_frequencies`), else on the run's own dominant residual
    frequency."""
    segs = _segments(run, windows, signals)
    if not segs:
        return {}
    return _search(segs, _peak(run, segs) if f_ref is None else f_ref)


def _peak(run: Run, segs: Sequence[_Segment]) -> float:
    """The run's dominant residual frequency [Hz]."""
    fgrid = _frequency_grid(run, segs)
    return float(fgrid[int(np.argmax(_periodogram(segs, fgrid)))])


def _search(segs: Sequence[_Segment], f_ref: float) -> dict[float, tuple[float, float]]:
    """:func:`_free_modes` of the segments ``segs``, searched about ``f_ref`` [Hz]."""
    omega0 = 2 * np.pi * f_ref
    found = {s.seg.frequency: _free_mode(s, omega0, FREE_BAND) for s in segs}
    total = sum(s.total for s in segs)
    if sum(v[2] for v in found.values()) < FREE_FRACTION * total:
        return {}
    out: dict[float, tuple[float, float]] = {}
    for s in segs:
        sigma, omega, explained = found[s.seg.frequency]
        if explained < FREE_FRACTION * s.total:
            continue
        edge = min(omega / (omega0 / FREE_BAND), omega0 * FREE_BAND / omega)
        if sigma > FREE_ZETA_MAX * math.hypot(sigma, omega) or edge < 1.01:
            continue
        a = _basis(s.tau, s.seg.frequency, s.k_max, (sigma, omega))
        a0 = _basis(s.tau, s.seg.frequency, s.k_max)
        try:
            g, g0 = np.linalg.inv(a.T @ a), np.linalg.inv(a0.T @ a0)
        except np.linalg.LinAlgError:
            continue
        if (g[1, 1] + g[2, 2]) > FREE_VIF_MAX * (g0[1, 1] + g0[2, 2]):
            continue
        out[s.seg.frequency] = (sigma, omega)
    return out


def reference_frequencies(runs: Sequence[Run], sample_rate: float, harmonics: int = 5,
                          outputs: Mapping[str, Sequence[str]] | None = None
                          ) -> dict[str, float]:
    """Run file → the frequency [Hz] about which its free response is searched (module
    docstring, "free response"). The stepped-sine runs of one setup share one loop, whose
    lightly damped mode moves little with the piston position (example_c: 11.1 Hz at mid
    stroke, 11.9 Hz at 0.3 and 0.85 m), so their free responses agree in frequency. Each
    run's own dominant residual frequency is kept if it lies within the search band
    (×/÷ :data:`FREE_BAND`) of the setup's consensus, the median over the runs whose own
    search removes an oscillation; a run outside it is searched about the consensus. A
    dead band's hunting in one small run (study campaign, overlap 30 µm: a 2.4–2.8 Hz
    "mode" growing at the decay bound, where the loop rings at 11–12 Hz) is then not
    removed as a free response: it is the describing function's business."""
    return {file: f for file, (f, _) in
            _references(runs, sample_rate, harmonics, outputs).items()}


def _references(runs: Sequence[Run], sample_rate: float, harmonics: int,
                outputs: Mapping[str, Sequence[str]] | None
                ) -> dict[str, tuple[float, dict[float, tuple[float, float]] | None]]:
    """Run file → (:func:`reference_frequencies`' frequency, the free modes found about it
    when that is the run's own peak, else None: the search about the consensus is still to
    be made)."""
    own: dict[str, tuple[float, dict[float, tuple[float, float]]]] = {}
    votes: dict[str, list[float]] = {}
    for run in runs:
        if run.excitation != "stepped-sine" or not run.segments:
            continue
        outs = list(outputs[run.file]) if outputs is not None else list(run.outputs)
        signals = list(dict.fromkeys([run.input, *outs]))
        if not all(n in run.data and np.all(np.isfinite(run.data[n])) for n in signals):
            continue
        segs = _segments(run, _windows(run, sample_rate, harmonics), signals)
        if not segs:
            continue
        f = _peak(run, segs)
        own[run.file] = (f, _search(segs, f))
        if own[run.file][1]:
            votes.setdefault(run.setup, []).append(f)
    setup_of = {r.file: r.setup for r in runs}
    out: dict[str, tuple[float, dict[float, tuple[float, float]] | None]] = {}
    for file, (f, modes) in own.items():
        v = votes.get(setup_of[file])
        f_c = float(np.median(v)) if v else f
        out[file] = (f, modes) if f_c / FREE_BAND <= f <= f_c * FREE_BAND else (f_c, None)
    return out


def _windows(run: Run, sample_rate: float, harmonics: int) -> list[tuple[Segment, slice, int]]:
    """(segment, measured window, number of harmonics) in frequency order."""
    windows = []
    for seg in sorted(run.segments, key=lambda s: s.frequency):
        window, _ = _window(run.t, seg, sample_rate)
        k_max = max(1, min(harmonics, int(math.floor(0.5 * sample_rate / seg.frequency
                                                      - 1e-9))))
        windows.append((seg, window, k_max))
    return windows


def _regression(t: np.ndarray, y: np.ndarray, f: float, k_max: int,
                mode: tuple[float, float]) -> _Harmonics:
    """Harmonics Y_1..Y_K by least squares with the mean and the free oscillation ``mode``
    as further columns; ``sigma`` scaled so that σ√(2/N) is the first harmonic's standard
    deviation per component (as for :func:`_harmonics`)."""
    tau = t - t[0]
    a = _basis(tau, f, k_max, mode)
    g = np.linalg.inv(a.T @ a)
    c = g @ (a.T @ y)
    resid = y - a @ c
    var = float(np.sum(resid ** 2)) / max(y.size - a.shape[1], 1)
    # Y_k = (a_k − j b_k) e^{−jkωt₀}: the fit's time origin is the window's start
    coeffs = np.array([(c[2 * k - 1] - 1j * c[2 * k]) * np.exp(-2j * np.pi * f * k * t[0])
                       for k in range(1, k_max + 1)])
    sd1 = math.sqrt(var * 0.5 * (g[1, 1] + g[2, 2]))
    return _Harmonics(coeffs, sd1 / math.sqrt(2.0 / y.size), y.size,
                      int(round((t[-1] - t[0]) * f)))


def sidf_of_run(run: Run, sample_rate: float, outputs: Iterable[str] | None = None,
                harmonics: int = 5, transients: str = "free-mode",
                f_ref: float | None = None) -> list[SidfPoint]:
    """SIDF points of one stepped-sine run (see the module docstring); ``outputs`` defaults to
    the run's outputs; ``transients``: ``"free-mode"`` removes a lightly damped free
    oscillation where one is found, ``"none"`` is the plain Fourier estimate; ``f_ref``:
    the free-response frequency [Hz] to search about (:func:`reference_frequencies`;
    default the run's own dominant residual frequency)."""
    if run.excitation != "stepped-sine" or not run.segments:
        raise InputError(f"{run.file}: SIDF needs a stepped-sine run with segments "
                         f"(excitation is {run.excitation!r})")
    if transients not in ("free-mode", "none"):
        raise ValueError(f"transients must be 'free-mode' or 'none', not {transients!r}")
    outs = list(outputs) if outputs is not None else list(run.outputs)
    for o in outs:
        if o not in run.data:
            raise InputError(f"{run.file}: no column {o!r} (columns: {', '.join(run.data)})")
    windows = _windows(run, sample_rate, harmonics)
    modes = (_modes_of(run, windows, outs, f_ref) if transients == "free-mode" else {})
    return _points(run, windows, outs, modes)


def _modes_of(run: Run, windows: list[tuple[Segment, slice, int]], outs: Sequence[str],
              f_ref: float | None) -> dict[float, tuple[float, float]]:
    """The free modes :func:`sidf_of_run` removes: none if a signal is not finite or none can
    be fitted (the plain estimate stands)."""
    signals = list(dict.fromkeys([run.input, *outs]))
    if not all(np.all(np.isfinite(run.data[n])) for n in signals):
        return {}
    try:
        return _free_modes(run, windows, signals, f_ref)
    except (np.linalg.LinAlgError, ValueError):
        return {}


def _points(run: Run, windows: list[tuple[Segment, slice, int]], outs: Sequence[str],
            modes: Mapping[float, tuple[float, float]]) -> list[SidfPoint]:
    """:func:`sidf_of_run`'s points, with the free modes ``modes`` removed per segment."""
    t = run.t
    rows: dict[str, list[SidfPoint]] = {o: [] for o in outs}
    for seg, window, k_max in windows:
        tw = t[window]
        mode = modes.get(seg.frequency)

        def harm(name: str, mode=mode, window=window, tw=tw, seg=seg, k_max=k_max
                 ) -> _Harmonics:
            y = np.asarray(run.data[name][window], dtype=float)
            if mode is None:
                return _harmonics(tw, y, seg.frequency, k_max)
            return _regression(tw, y, seg.frequency, k_max, mode)

        hu = harm(run.input)
        u1 = hu.coefficients[0]
        if abs(u1) == 0.0:
            raise InputError(f"{run.file}: segment at {seg.frequency} Hz: the input "
                             f"{run.input} has no first harmonic")
        eps_u = hu.sigma * math.sqrt(2.0 / hu.n) / abs(u1)
        dist_u = (float(np.sqrt(np.sum(np.abs(hu.coefficients[1:]) ** 2)) / abs(u1))
                  if k_max >= 2 else math.nan)
        f_free, decay = ((mode[1] / (2 * math.pi), mode[0]) if mode is not None
                         else (math.nan, math.nan))
        for o in outs:
            hy = harm(o)
            y1 = hy.coefficients[0]
            gain = complex(y1 / u1)
            eps_y = hy.sigma * math.sqrt(2.0 / hy.n) / abs(y1) if abs(y1) > 0 else math.inf
            eps = math.hypot(eps_y, eps_u)
            ratios = (tuple(float(r) for r in np.abs(hy.coefficients[1:]) / abs(y1))
                      if k_max >= 2 and abs(y1) > 0 else ())
            dist = float(np.sqrt(np.sum(np.square(ratios)))) if ratios else math.nan
            rows[o].append(SidfPoint(
                run=run.file, output=o, frequency_hz=seg.frequency, amplitude=seg.amplitude,
                gain=gain, phase_deg=math.degrees(np.angle(gain)), distortion=dist,
                input_amplitude=abs(u1), input_distortion=dist_u, output_amplitude=abs(y1),
                gain_db_std=20.0 / math.log(10.0) * eps, phase_deg_std=math.degrees(eps),
                periods=hy.periods, free_mode_hz=f_free, free_mode_decay=decay,
                harmonic_ratios=ratios))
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
                  outputs: Iterable[str] | None = None, harmonics: int = 5,
                  transients: str = "free-mode",
                  progress: Callable[[str, int, int], None] | None = None) -> SidfTable:
    """SIDF of every stepped-sine run of ``campaign`` (or of the run files ``runs``), for each
    run's outputs (or the ``outputs`` given, where a run has them); ``transients`` as for
    :func:`sidf_of_run`. ``progress(what, done, total)`` is told each step: the search for the
    free oscillations (``free-mode``) and each run."""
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
    outs_of = {r.file: (r.outputs if wanted is None else [o for o in wanted if o in r.outputs])
               for r in chosen}
    refs: dict[str, tuple[float, dict[float, tuple[float, float]] | None]] = {}
    total = len(chosen) + (transients == "free-mode")
    done = 0

    def tick(what: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(what, done, total)

    if transients == "free-mode":
        try:
            refs = _references([r for r in chosen if outs_of[r.file]], campaign.sample_rate,
                               harmonics, outs_of)
        except (np.linalg.LinAlgError, ValueError):
            refs = {}  # each run then searches about its own peak
        tick("free oscillations found")
    rows: list[SidfPoint] = []
    for run in chosen:
        outs = outs_of[run.file]
        if not outs:
            tick(f"{run.file}: none of the outputs")
            continue
        f_ref, modes = refs.get(run.file, (None, None))
        if modes is None:
            rows += sidf_of_run(run, campaign.sample_rate, outs, harmonics, transients, f_ref)
        else:  # searched already about its own peak (_references)
            rows += _points(run, _windows(run, campaign.sample_rate, harmonics), outs, modes)
        tick(run.file)
    if not rows:
        raise InputError(f"none of the chosen runs has the outputs {wanted}")
    return SidfTable(rows=rows, input=inputs.pop() if len(inputs) == 1 else "input")

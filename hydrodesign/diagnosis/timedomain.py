"""Time-domain residuals of the diagnosis: the large-amplitude and step runs simulated on the
model with their measured excitation and their own position controller
(:func:`hydrodesign.identification.validate.validate_run`), compared signal by signal.

Why: the SIDF fit linearises the model about a trim (with the describing function of the
spool amplitude only), so an effect that shows only at large flows, e.g. a supply that sags
when the demand exceeds the pump (PHYSICS.md §8), is invisible to it; the simulated large
runs see it.

Windows (short horizons, so that a refit stays affordable):

- the stepped-sine actuator run with the largest excitation (per campaign; it is left out of
  the SIDF split) is simulated from its start (its steady state at r = 0), so that slow
  states (an accumulator's charge) carry their history; its first segment is the *training*
  window (used only to fit parameters the SIDF cannot see, see :func:`refine_scalar`), the
  following segments up to ``held_horizon`` s after it the *held-out* window, scored
  from the end of the training window on;
- every step run is a ``report`` window: simulated and compared whole, shown in the regions
  and the report but not in the score (``DiagnosisSettings.step_signals``).

Measure per window and signal: NRMSE = ‖y_sim − y‖ / ‖y − ȳ‖ (``validate.nrmse``) divided by
its noise floor ε = max(σ̂/std(y), ε_floor), σ̂ the sensor noise estimated from the record
itself (second differences: for a signal smooth at the sampling rate,
var(y[k+1] − 2y[k] + y[k−1]) = 6σ²), so that — like the SIDF gap — a perfect model scores
≈ 1 (noise units); the floor ε_floor is the SIDF points' (``DiagnosisSettings.eps_floor``).
The thresholds of the windows and searches are those of
:class:`~hydrodesign.diagnosis.settings.DiagnosisSettings`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from hydrodesign.core.system import Dae
from hydrodesign.identification.data import Campaign, Run
from hydrodesign.identification.validate import nrmse, validate_run

from .settings import DEFAULTS, DiagnosisSettings


@dataclasses.dataclass(frozen=True)
class Window:
    """A run cropped to [0, t_stop], scored on [t_score, t_stop]; ``role`` train | held."""

    run: Run
    t_score: float
    t_stop: float
    role: str
    frequency_hz: float | None  # the segment frequency (stepped sine) or None (steps)
    amplitude: float  # command amplitude (stepped sine) or step height [m] (steps)
    position: float | None

    @property
    def name(self) -> str:
        return f"{self.run.file}[{self.t_score:g}-{self.t_stop:g} s]"


def _crop(run: Run, t_stop: float, step: int = 1) -> Run:
    k = np.flatnonzero(run.data["t"] <= t_stop + 1e-12)[::step]
    return dataclasses.replace(run, data={n: v[k] for n, v in run.data.items()})


def decimation(sample_rate: float, rate: float) -> int:
    """Every how many samples the large run is kept for its simulation (≥ ``rate``)."""
    return max(1, int(sample_rate // rate))


def largest_amplitude(run: Run) -> float:
    """The largest segment amplitude of ``run`` (its amplitude without segments)."""
    amps = [s.amplitude for s in run.segments]
    return float(np.max(amps)) if amps else float(run.amplitude or 0.0)


def large_run(campaign: Campaign, settings: DiagnosisSettings = DEFAULTS) -> Run | None:
    """The actuator stepped-sine run whose largest amplitude exceeds every other actuator
    run's by ``settings.large_run_ratio`` (None if there is no such 'large-amplitude' run)."""
    runs = [r for r in campaign.runs_of("actuator", "stepped-sine") if "t" in r.data]
    if len(runs) < 2:
        return None
    runs = sorted(runs, key=largest_amplitude)
    return runs[-1] if (largest_amplitude(runs[-1])
                        > settings.large_run_ratio * largest_amplitude(runs[-2])) else None


def windows(campaign: Campaign, settings: DiagnosisSettings = DEFAULTS) -> list[Window]:
    """The time-domain windows of the module docstring."""
    out: list[Window] = []
    q = decimation(campaign.sample_rate, settings.sim_rate)
    big = large_run(campaign, settings)
    held_horizon = settings.held_horizon
    if big is not None and big.segments and big.controller is not None:
        segs = sorted(big.segments, key=lambda s: s.t_start)
        s0 = segs[0]
        pos = big.piston_position
        out.append(Window(_crop(big, s0.t_end, q), s0.t_measure, s0.t_end, "train",
                          s0.frequency, s0.amplitude, pos))
        t_stop = next((s.t_end for s in segs[1:] if s.t_end >= s0.t_end + held_horizon),
                      segs[-1].t_end)
        held = [s for s in segs[1:] if s.t_end <= t_stop + 1e-9]
        if held:
            out.append(Window(_crop(big, t_stop, q), s0.t_end, t_stop, "held",
                              held[0].frequency, float(np.median([s.amplitude for s in held])),
                              pos))
    for r in campaign.runs_of("actuator", "step"):
        if "t" not in r.data or r.controller is None:
            continue
        height = max((abs(s.x_ref - r.controller.x_ref) for s in r.steps), default=0.0)
        out.append(Window(r, 0.0, float(r.data["t"][-1]), "report", None, height,
                          r.piston_position))
    return out


def noise_std(y: np.ndarray) -> float:
    """Sensor noise estimated from second differences (module docstring)."""
    d2 = np.diff(np.asarray(y, dtype=float), 2)
    return float(np.std(d2) / math.sqrt(6.0)) if d2.size > 2 else 0.0


@dataclasses.dataclass(frozen=True)
class SignalResidual:
    """One window and signal: NRMSE, its noise floor, the noise-normalised residual
    NRMSE/ε, and the first-harmonic (stepped sine) or RMS (steps) gain error [dB] and the
    phase error [deg] (0 for steps) of the simulated signal against the measured one."""

    window: str
    signal: str
    nrmse: float
    floor: float
    gain_error_db: float
    phase_error_deg: float

    @property
    def normalised(self) -> float:
        return self.nrmse / self.floor


def _harmonic(t: np.ndarray, y: np.ndarray, f: float) -> complex:
    return complex(2.0 * np.mean(y * np.exp(-2j * math.pi * f * t)))


def residuals(dae: Dae, wins: Sequence[Window], sample_rate: float,
              signals: Sequence[str] | None = None, settings: DiagnosisSettings = DEFAULTS,
              progress: Callable[[str], None] | None = None) -> list[SignalResidual]:
    """Simulate every window on ``dae`` and compare ``signals`` (default: the scored ones,
    ``settings.time_signals``; module docstring). A window whose simulation fails scores
    NRMSE = inf (reported, never hidden)."""
    signals = settings.time_signals if signals is None else signals
    out: list[SignalResidual] = []
    for w in wins:
        if progress:
            progress(f"simulating {w.name}")
        names = [s for s in signals if s in w.run.data and s in w.run.outputs]
        try:
            v = validate_run(dae, w.run, sample_rate, names)
            sim = v.simulated.data
        except Exception:  # noqa: BLE001 - a model that cannot be simulated scores inf
            sim = None
        t = w.run.data["t"]
        k = (t >= w.t_score) & (t <= w.t_stop + 1e-12)
        for s in names:
            y = w.run.data[s][k]
            floor = max(noise_std(y) / max(float(np.std(y)), 1e-300), settings.eps_floor)
            if sim is None or not np.all(np.isfinite(sim[s][k])):
                out.append(SignalResidual(w.name, s, math.inf, floor, math.nan, math.nan))
                continue
            ys = sim[s][k]
            e = nrmse(ys, y)
            if w.frequency_hz is not None and w.role == "train":
                ratio = _harmonic(t[k], ys, w.frequency_hz) / _harmonic(t[k], y, w.frequency_hz)
            else:
                ratio = complex(np.linalg.norm(ys - ys.mean()) /
                                max(np.linalg.norm(y - y.mean()), 1e-300))
            out.append(SignalResidual(w.name, s, e, floor, 20 * math.log10(abs(ratio)),
                                      math.degrees(math.atan2(ratio.imag, ratio.real))))
    return out


def td_gap(res: Sequence[SignalResidual]) -> float:
    """RMS of the noise-normalised NRMSE over windows and signals (nan if none)."""
    if not res:
        return math.nan
    return float(math.sqrt(np.mean([r.normalised ** 2 for r in res])))


def refine_scalar(dae: Dae, name: str, lo: float, hi: float, wins: Sequence[Window],
                  sample_rate: float, max_evals: int | None = None,
                  settings: DiagnosisSettings = DEFAULTS) -> tuple[float, float]:
    """Fit one parameter ``name`` in [lo, hi] to minimise the time-domain gap of the training
    windows ``wins``; returns (value, gap). Used for parameters the SIDF fit cannot see
    (:mod:`~hydrodesign.diagnosis.refits`). A coarse log grid of ``settings.grid_points``
    over the range, then bounded Brent (``max_evals`` evaluations, default
    ``settings.scalar_max_evals``; no derivative needed) between the grid neighbours of its
    best point.

    The search runs on log|v| with the bounds' common sign (a negative parameter, e.g. an
    overlap d < 0, is searched on log(−v)); bounds of opposite signs (or one at 0) are
    refused: the candidates' ranges are factor ranges about a non-zero start."""
    from scipy.optimize import minimize_scalar

    max_evals = settings.scalar_max_evals if max_evals is None else max_evals
    lo, hi = sorted((float(lo), float(hi)))
    if lo * hi <= 0.0:
        raise ValueError(f"refine_scalar {name}: bounds [{lo:g}, {hi:g}] must share one sign")
    sign = 1.0 if lo > 0 else -1.0
    a, b = sorted((math.log(abs(lo)), math.log(abs(hi))))

    def value(s: float) -> float:
        return sign * math.exp(s)

    def cost(s: float) -> float:
        g = td_gap(residuals(dae.with_parameters(**{name: value(s)}), wins, sample_rate,
                             settings=settings))
        return g if np.isfinite(g) else 1e12

    grid = np.linspace(a, b, settings.grid_points)
    costs = [cost(float(s)) for s in grid]
    i = int(np.argmin(costs))
    left, right = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, grid.size - 1)])
    r = minimize_scalar(cost, bounds=(left, right), method="bounded",
                        options={"maxiter": max_evals, "xatol": 0.005})
    if r.fun <= costs[i]:
        return value(float(r.x)), float(r.fun)
    return value(float(grid[i])), float(costs[i])


def refine_joint(dae: Dae, ranges: dict[str, tuple[float, float]], wins: Sequence[Window],
                 sample_rate: float, max_evals: int | None = None,
                 anchored: Sequence[str] = (),
                 settings: DiagnosisSettings = DEFAULTS) -> tuple[dict[str, float], float]:
    """Fit several parameters ``ranges`` (name → (lo, hi), positive) together to minimise the
    time-domain gap of the training windows ``wins``, starting from their values in ``dae``;
    returns (values, gap). The first parameter is the one that sets the large-signal limit
    (a pump flow): its narrow valley is found first by :func:`refine_scalar`'s log grid at the
    others' start values; then bounded Nelder–Mead on the logarithms of all (no derivative:
    the cost is a simulation), from that point, with a simplex of half a grid step along the
    first and a sixth of the log range along each other (towards the middle of its range),
    ``max_evals`` evaluations (default ``settings.joint_max_evals``). Every evaluation is
    kept, so the returned point is the best one simulated.

    ``anchored``: parameters held near their start by a weak prior, the search minimising
    gap + w·ln²(v/v_start), w = ``settings.anchor_weight`` (the returned gap is the gap
    alone): for a
    parameter the window can determine only sometimes (an accumulator's precharge, seen only
    when the pressure falls below it; above it only the gas content V_0·p_0^(1/n) counts, a
    valley along which the search would drift to a bound), so that without evidence it stays
    at its stated typical value."""
    from scipy.optimize import minimize

    max_evals = settings.joint_max_evals if max_evals is None else max_evals
    names = list(ranges)
    if len(names) < 2:
        raise ValueError("refine_joint needs two parameters or more (one: refine_scalar)")
    logs = []
    for k in names:
        lo, hi = sorted(ranges[k])
        if lo <= 0.0:
            raise ValueError(f"refine_joint {k}: bounds [{lo:g}, {hi:g}] must be positive")
        logs.append((math.log(lo), math.log(hi)))
    best: dict = {"cost": math.inf, "gap": math.inf, "x": None}
    x0 = np.array([math.log(dae.parameter_value(k)) for k in names])
    x0 = np.clip(x0, [a for a, _ in logs], [b for _, b in logs])
    prior = [(i, float(x0[i])) for i, k in enumerate(names) if k in set(anchored)]

    def cost(x: np.ndarray) -> float:
        x = np.clip(x, [a for a, _ in logs], [b for _, b in logs])
        g = td_gap(residuals(dae.with_parameters(**dict(zip(names, np.exp(x), strict=True))),
                             wins, sample_rate, settings=settings))
        g = g if np.isfinite(g) else 1e12
        c = g + settings.anchor_weight * sum((x[i] - m) ** 2 for i, m in prior)
        if c < best["cost"]:
            best.update(cost=c, gap=g, x=np.array(x))
        return c

    a0, b0 = logs[0]
    n_grid = settings.grid_points
    grid = np.linspace(a0, b0, n_grid)
    costs = [cost(np.r_[s, x0[1:]]) for s in grid]
    x0[0] = grid[int(np.argmin(costs))]
    simplex = [x0.copy()]
    for i, (a, b) in enumerate(logs):
        v = x0.copy()
        if i == 0:
            step = 0.5 * (b0 - a0) / (n_grid - 1)
            v[0] += step if x0[0] + step <= b0 else -step
        else:
            v[i] += (b - a) / 6.0 * (1.0 if x0[i] < 0.5 * (a + b) else -1.0)
        simplex.append(v)
    minimize(cost, x0, method="Nelder-Mead", bounds=logs,
             options={"initial_simplex": np.array(simplex), "maxfev": max_evals,
                      "xatol": 0.01, "fatol": 0.01})
    return dict(zip(names, map(float, np.exp(best["x"])), strict=True)), float(best["gap"])

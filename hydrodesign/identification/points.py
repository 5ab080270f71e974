"""The SIDF points and rest values a grey-box fit is fitted to (PHYSICS.md §5): which
points of a campaign's SIDF table are admitted (:func:`fit_points`, the distortion of the
piston velocity for the motion outputs), the rest values of the step runs
(:func:`static_points`), and the defect-corrected targets of a fit on periodic orbits
(:func:`corrected_points`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .data import Campaign
from .sidf import SidfPoint, SidfTable, estimate_sidf

NEPER_DB = 20.0 / math.log(10.0)  # 1 Np in dB


@dataclasses.dataclass(frozen=True)
class FitPoint:
    """One SIDF measurement used in a fit: relative noise ``eps`` (std of log N)."""

    run: str
    output: str
    frequency_hz: float
    gain: complex
    eps: float
    setup: str
    position: float | None
    spool_amplitude: float = 0.0  # measured first-harmonic amplitude of x_m (normalised)
    distortion: float = 0.0
    #: measured means over the window, (column, SI value): x_m, p_1, p_2 where measured
    means: tuple[tuple[str, float], ...] = ()
    #: measured first harmonics of p_1, p_2 relative to that of x_m, (column, Y/X_m), SI per 1
    harmonics: tuple[tuple[str, complex], ...] = ()
    #: measured first-harmonic amplitude of the piston velocity [m/s] (ω·|X_p|, or |A_p|/ω
    #: without x_p), for the velocity describing function (Coulomb friction); 0: none
    velocity_amplitude: float = 0.0


@dataclasses.dataclass(frozen=True)
class StaticPoint:
    """The rig at rest at one piston position: measured means of campaign columns (``values``,
    SI) and their uncertainties (``sigma``), e.g. the chamber pressures and the command that
    hold the load. The fit compares them with the model's trim at ``position``: they carry the
    valve's null leakage (radial clearance, under/overlap) and the bearing leakage, which the
    SIDF sees only through the damping."""

    run: str
    position: float
    values: Mapping[str, float]
    sigma: Mapping[str, float]


#: uncertainty floors of a static value (SI): pressures 1 bar (0.5 % of a 200 bar supply: the
#: model's static accuracy asked for, well above the standard error of a 0.2 s mean), the
#: command 2e-4 (0.02 % of full scale)
STATIC_FLOOR: dict[str, float] = {"p_1": 1e5, "p_2": 1e5, "dp": 1e5, "u": 2e-4}


def static_points(campaign: Campaign, runs: Iterable[str] | None = None,
                  columns: Sequence[str] = ("p_1", "p_2", "u"), min_duration: float = 0.05,
                  floor: Mapping[str, float] | None = None,
                  excitations: Sequence[str] = ("step",)) -> list[StaticPoint]:
    """Rest windows of the actuator runs of the kinds ``excitations``: the samples before the
    first reference step of a step run, or before the first segment of a stepped-sine run
    (its rest prelude), at least ``min_duration`` long: per run the mean of ``columns`` and
    of x_p (the position), with σ = max(standard error of the mean, ``floor`` (default
    :data:`STATIC_FLOOR`)). A run that records ΔP but not both chamber pressures gives the
    mean ΔP instead (with both, ΔP would count the same information twice)."""
    floor = dict(STATIC_FLOOR if floor is None else floor)
    chosen = set(runs) if runs is not None else None
    out: list[StaticPoint] = []
    for kind in excitations:
        for run in campaign.runs_of("actuator", kind):
            if (chosen is not None and run.file not in chosen) or "x_p" not in run.data:
                continue
            starts = ([s.t for s in run.steps] if kind == "step"
                      else [s.t_start for s in run.segments])
            if not starts:
                continue
            t = run.t
            k = t < min(starts)
            if not k.any() or t[k][-1] - t[0] < min_duration:
                continue
            cols = list(columns)
            if "dp" in run.data and not {"p_1", "p_2"} <= set(run.data) \
                    and {"p_1", "p_2"} & set(cols) and "dp" not in cols:
                cols = [c for c in cols if c not in ("p_1", "p_2")] + ["dp"]
            vals, sig = {}, {}
            for c in cols:
                if c in run.data:
                    y = run.data[c][k]
                    vals[c] = float(np.mean(y))
                    sig[c] = max(float(np.std(y)) / math.sqrt(y.size), floor.get(c, 0.0))
            if vals:
                out.append(StaticPoint(run.file, float(np.mean(run.data["x_p"][k])), vals,
                                       sig))
    return out


# ---- data selection ---------------------------------------------------------------------------
#: the measured signals of the piston motion and the power k^power that turns their k-th
#: harmonic into the velocity's (x_p → ẋ: k; a_p → ẋ: 1/k), :func:`_admission_distortion`
MOTION_OUTPUTS: dict[str, int] = {"x_p": 1, "a_p": -1}


def _admission_distortion(row: SidfPoint,
                          rows: Mapping[tuple[str, str, float], SidfPoint]) -> float:
    """The distortion that admits ``row`` to a fit (:func:`fit_points`): its own HOSIDF
    distortion, except for the piston's motion and force outputs (x_p, a_p, ΔP), judged by
    the distortion of the segment's piston *velocity*, from whichever of x_p and a_p gives
    the smaller value (both measure it; noise only adds to a harmonic's estimate, and the
    position's harmonics are buried in noise at high frequency, the acceleration's at low).

    Why: the non-linearity of an actuator run is the valve's flow, which sets the velocity;
    the rest of the chain to x_p, a_p and ΔP is an integrator and the mechanics
    A ΔP = M ẍ + b ẋ + F, linear, and a linear filter passes the first harmonic exactly,
    however it weighs the higher ones. ΔP and a_p weigh the k-th harmonic of the motion up to
    k² times more than x_p does, so their own distortion is large wherever the motion carries a
    few per cent of harmonics (example_c, 1–4 Hz: x_p 0.03–0.07, ΔP and a_p 0.11–0.47): judged
    by it the fit lost the low-frequency force balance, which alone separates the viscous
    friction b from the hydraulic damping of the resonance (valve K_c, leakage).

    The premise is linear mechanics. A friction force non-linearity (Coulomb) makes the
    admitted low-frequency points rest on the friction's describing function: on a campaign
    with withheld Coulomb friction the diagnosis's friction refit then runs to its bound,
    so the diagnosis keeps the own-distortion rule (``diagnosis.split.split``)."""
    own = row.distortion if np.isfinite(row.distortion) else 0.0
    if row.output not in (*MOTION_OUTPUTS, "dp"):
        return own
    est = [ref.weighted_distortion(power) for out, power in MOTION_OUTPUTS.items()
           if (ref := rows.get((row.run, out, row.frequency_hz))) is not None
           and ref.harmonic_ratios]
    return min(est) if est else own


def corrected_points(points: Sequence[FitPoint], quasi_linear: np.ndarray,
                     model: np.ndarray) -> list[FitPoint]:
    """The points with the quasi-linear describing function's error taken out of their
    targets, G'_meas = G_meas · G_ql / G_model per point (G_model the model's describing
    function by other means: its periodic orbit, its simulated SIDF); a point without either
    gain keeps its measured one. A fit of the quasi-linear model to these points has the
    residuals of G_model at the parameters where both were evaluated (defect correction)."""
    out = []
    for p, q, g in zip(points, quasi_linear, model, strict=True):
        ok = np.isfinite(q) and np.isfinite(g) and abs(q) > 0 and abs(g) > 0
        out.append(dataclasses.replace(p, gain=complex(p.gain * q / g)) if ok else p)
    return out


def fit_points(campaign: Campaign, table: SidfTable | None = None,
               runs: Iterable[str] | None = None,
               outputs: Mapping[str, Sequence[str]] | None = None,
               f_max: float | None = None, eps_max: float = 0.2,
               distortion_max: float = 0.1, motion_distortion: bool = True
               ) -> list[FitPoint]:
    """The SIDF points a fit uses: stepped-sine runs ``runs`` (default all), the outputs per
    setup (default ``valve``: x_m; ``actuator``: x_p, dp, a_p, x_m), frequencies up to
    ``f_max``, points whose relative noise is below ``eps_max`` (a noise-dominated point
    biases a log error) and whose harmonic distortion (HOSIDF, module ``sidf``) is below
    ``distortion_max`` (a strongly non-linear point, e.g. a saturated pilot, is not described
    by the quasi-linear model; with ``motion_distortion`` x_p, a_p and ΔP by the piston
    velocity's distortion, :func:`_admission_distortion`, else by their own). Each point
    carries the measured spool amplitude of its segment (the x_m row of the same run and
    frequency) for the equivalent linearisation."""
    outputs = dict(outputs or {"valve": ("x_m",), "actuator": ("x_p", "dp", "a_p", "x_m")})
    table = table if table is not None else estimate_sidf(campaign, runs)
    chosen = set(runs) if runs is not None else None
    by_file = {r.file: r for r in campaign.runs}
    spool = {(r.run, r.frequency_hz): r.output_amplitude for r in table.rows if r.output == "x_m"}
    first = {(r.run, r.output, r.frequency_hz): r.gain for r in table.rows}
    amplitude = {(r.run, r.output, r.frequency_hz): r.output_amplitude for r in table.rows}
    drift = _nonstationarity(campaign, table)
    rows = {(r.run, r.output, r.frequency_hz): r for r in table.rows}
    pts: list[FitPoint] = []
    for row in table.rows:
        run = by_file.get(row.run)
        if run is None or (chosen is not None and row.run not in chosen):
            continue
        if row.output not in outputs.get(run.setup, ()):
            continue
        if f_max is not None and row.frequency_hz > f_max:
            continue
        # the drift between the window's halves is the ringing of a free oscillation; where
        # the SIDF removed one (module sidf, "free response"), its regression noise stands
        ringing = 0.0 if math.isfinite(row.free_mode_hz) else drift.get(
            (row.run, row.output, row.frequency_hz), 0.0)
        eps = max(row.gain_db_std / NEPER_DB, ringing)
        if not np.isfinite(eps) or eps > eps_max or row.gain == 0:
            continue
        # without the motion's rows every point is judged by its own distortion
        dist = _admission_distortion(row, rows if motion_distortion else {})
        if dist > distortion_max:
            continue
        pos = None
        if run.setup == "actuator":
            pos = float(np.mean(run.data["x_p"])) if "x_p" in run.data else run.piston_position
        x_amp = spool.get((row.run, row.frequency_hz), row.input_amplitude)
        seg = next((s for s in run.segments if s.frequency == row.frequency_hz), None)
        means: tuple[tuple[str, float], ...] = ()
        if seg is not None:
            k = (run.t >= seg.t_measure) & (run.t < seg.t_end)
            means = tuple((c, float(np.mean(run.data[c][k]))) for c in ("x_m", "p_1", "p_2")
                          if c in run.data and k.any())
        gx = first.get((row.run, "x_m", row.frequency_hz))
        harm = tuple((c, complex(first[(row.run, c, row.frequency_hz)] / gx))
                     for c in ("p_1", "p_2") if gx and (row.run, c, row.frequency_hz) in first)
        om = 2.0 * math.pi * row.frequency_hz
        v_amp = 0.0
        if run.setup == "actuator":
            if (row.run, "x_p", row.frequency_hz) in amplitude:
                v_amp = om * amplitude[(row.run, "x_p", row.frequency_hz)]
            elif (row.run, "a_p", row.frequency_hz) in amplitude:
                v_amp = amplitude[(row.run, "a_p", row.frequency_hz)] / om
        pts.append(FitPoint(row.run, row.output, row.frequency_hz, complex(row.gain), eps,
                            run.setup, pos, float(x_amp), float(dist), means, harm,
                            float(v_amp)))
    return pts


def _nonstationarity(campaign: Campaign, table: SidfTable) -> dict[tuple, float]:
    """Per (run, output, frequency): half the relative difference of N = Y₁/U₁ between the
    first and the second half of the measured window (whole periods each). A transient left
    from the previous segment (the lightly damped hydraulic resonance rings for a few tenths
    of a second) is not in the SIDF's white-noise estimate but shows up here; the fit takes
    the larger of the two as the point's uncertainty, except at points whose free
    oscillation the SIDF removed (:func:`fit_points`)."""
    from hydrodesign.core.frequency import fourier_coefficient

    by_file = {r.file: r for r in campaign.runs}
    out: dict[tuple, float] = {}
    for run_name in table.runs:
        run = by_file.get(run_name)
        if run is None:
            continue
        t = run.t
        for seg in run.segments:
            k = np.flatnonzero((t >= seg.t_measure) & (t < seg.t_end))
            periods = int(np.floor((t[k[-1]] - t[k[0]]) * seg.frequency + 1e-9)) if k.size else 0
            if periods < 2:
                continue
            t_mid = t[k[-1]] - (periods // 2) * (1.0 / seg.frequency)
            halves = [k[t[k] <= t_mid], k[t[k] >= t_mid]]
            for o in run.outputs:
                if o not in run.data:
                    continue
                ns = []
                for h in halves:
                    try:
                        u1 = fourier_coefficient(t[h], run.data[run.input][h], seg.frequency)
                        y1 = fourier_coefficient(t[h], run.data[o][h], seg.frequency)
                    except ValueError:
                        break
                    ns.append(y1 / u1 if u1 != 0 else np.nan)
                if len(ns) == 2 and np.all(np.isfinite(ns)) and abs(ns[1]) > 0:
                    out[(run.file, o, seg.frequency)] = 0.5 * float(abs(ns[0] - ns[1])
                                                                    / abs(ns[1]))
    return out

"""The result of a grey-box fit (:mod:`.fit`): parameters, their uncertainty and the residuals.

:class:`FitResult` holds the fitted parameters (SI, by qualified name), their standard
deviations, the per-run residuals, the solver status and the model FRF at every fitted point;
:func:`result_at` forms it at a point (θ, w) of the NLP (:mod:`.greybox_nlp`).

The uncertainty: the Jacobian S = dr/dθ at the optimum with the trim and the lifted FRF
eliminated by the implicit function theorem (dw/dθ = −c_w⁻¹ c_θ), covariance (SᵀS)⁻¹ s²,
s² = Σr²/(N − n) (the residual variance, so that a noise weight that is off by a factor does
not bias the uncertainty), and the HAC sandwich that holds when model error makes the
residuals of neighbouring frequencies and of the outputs at one frequency err together; the
larger is reported (:mod:`~hydrodesign.identification.uncertainty`). Both are computed on the
identifiable subspace: a parameter the data do not see has an infinite standard deviation,
and does not make the others' infinite. Standard deviations are reported in SI.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from hydrodesign.core.system import Dae

from .greybox_nlp import GreyBoxNlp
from .points import NEPER_DB, FitPoint
from .uncertainty import fit_uncertainty


@dataclasses.dataclass
class RunResidual:
    """Per run: weighted RMS residual, largest magnitude (dB) and phase (deg) error, points."""

    run: str
    rms: float
    max_db: float
    max_deg: float
    points: int

    def as_dict(self) -> dict[str, float | int]:
        return {"rms": self.rms, "max_db": self.max_db, "max_deg": self.max_deg,
                "points": self.points}


@dataclasses.dataclass
class FitResult:
    """A grey-box fit: parameters (SI, by qualified name), their standard deviations, the
    per-run residuals, the solver status and the model FRF at every fitted point."""

    params: dict[str, float]
    start: dict[str, float]
    uncertainty: dict[str, float]
    correlation: np.ndarray
    residuals: dict[str, RunResidual]
    points: list[FitPoint]
    model_gain: np.ndarray
    converged: bool
    status: str
    iterations: int
    cost: float
    sigma2: float
    seconds: float
    dae: Dae = dataclasses.field(repr=False)
    at_bound: list[str] = dataclasses.field(default_factory=list)
    #: per static run and column: measured, model (trim at the fit) and σ
    statics: dict[str, dict[str, dict[str, float]]] = dataclasses.field(default_factory=dict)
    #: parameters held at their start because no SIDF point depends on them (only the rest
    #: values do: :class:`~.fit.GreyBoxFit` ``hold_unseen``); reported with an infinite uncertainty
    unseen: list[str] = dataclasses.field(default_factory=list)
    #: the local standard deviations (SᵀS)⁻¹s², which assume independent residuals; the
    #: reported ``uncertainty`` is the larger of these and the HAC sandwich's
    #: (:mod:`~hydrodesign.identification.uncertainty`)
    uncertainty_local: dict[str, float] = dataclasses.field(default_factory=dict)
    #: per parameter checked on the cost's profile (:meth:`~.fit.GreyBoxFit.with_profile`): the
    #: ratio ρ of the cost's rise at θ̂ − kσ and θ̂ + kσ to the quadratic ½k²s²
    profile: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)

    @property
    def fitted_dae(self) -> Dae:
        """The model DAE with the fitted parameter values."""
        return self.dae.with_parameters(**self.params)

    def as_dict(self) -> dict:
        return {"params": dict(self.params), "start": dict(self.start),
                "uncertainty": dict(self.uncertainty),
                "uncertainty_local": dict(self.uncertainty_local),
                "profile": {k: list(v) for k, v in self.profile.items()},
                "fit": {r: v.as_dict() for r, v in self.residuals.items()},
                "converged": self.converged, "status": self.status,
                "iterations": self.iterations, "cost": self.cost, "sigma2": self.sigma2,
                "at_bound": list(self.at_bound), "seconds": self.seconds,
                "statics": self.statics, "unseen": list(self.unseen)}

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """(dB, deg) error of the model FRF against each measured point."""
        g = np.array([p.gain for p in self.points])
        ratio = self.model_gain / g
        return NEPER_DB * np.log(np.abs(ratio)), np.degrees(np.angle(ratio))

    def plot(self, path: str | None = None, runs: Sequence[str] | None = None):
        """Bode overlay per run and output: measured SIDF (markers, ±1σ) and fitted model."""
        import matplotlib

        if path:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        from hydrodesign.io import atomic_path

        keys = list(dict.fromkeys((p.run, p.output) for p in self.points
                                  if runs is None or p.run in runs))
        outs = list(dict.fromkeys(k[1] for k in keys))
        fig, axes = plt.subplots(2, len(outs), squeeze=False, sharex="col",
                                 figsize=(4.2 * len(outs) + 1.0, 5.5))
        for run, out in keys:
            j = outs.index(out)
            idx = [i for i, p in enumerate(self.points) if p.run == run and p.output == out]
            f = np.array([self.points[i].frequency_hz for i in idx])
            gm = np.array([self.points[i].gain for i in idx])
            eps = np.array([self.points[i].eps for i in idx])
            gf = self.model_gain[idx]
            label = run.rsplit("/", 1)[-1].split(".")[0]
            line = axes[0, j].errorbar(f, 20 * np.log10(np.abs(gm)), yerr=NEPER_DB * eps,
                                       fmt="o", ms=3, capsize=2, label=label)
            color = line[0].get_color()
            axes[0, j].plot(f, 20 * np.log10(np.abs(gf)), "-", color=color, lw=1)
            ph_m = np.degrees(np.unwrap(np.angle(gm)))
            ph_f = ph_m + np.degrees(np.angle(gf / gm))
            axes[1, j].errorbar(f, ph_m, yerr=np.degrees(eps), fmt="o", ms=3, capsize=2,
                                color=color)
            axes[1, j].plot(f, ph_f, "-", color=color, lw=1)
            axes[0, j].set_title(f"{out} / u: SIDF (o) and fitted model (—)")
            axes[0, j].set_ylabel("|G| [dB]")
            axes[1, j].set_ylabel("phase [deg]")
            axes[1, j].set_xlabel("frequency [Hz]")
        for ax in axes.ravel():
            ax.set_xscale("log")
            ax.grid(True, which="both", alpha=0.3)
        for j in range(len(outs)):
            axes[0, j].legend(fontsize=6)
        fig.tight_layout()
        if path:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=150, bbox_inches="tight")
        return fig



def result_at(nlp: GreyBoxNlp, th: np.ndarray, w: np.ndarray, converged: bool, status: str,
              iterations: int, seconds: float, points: Sequence[FitPoint] | None = None,
              fixed: Mapping[str, float] | None = None, uncertainty: bool = True,
              unseen: Sequence[str] = (),
              correction: tuple[np.ndarray, np.ndarray] | None = None) -> FitResult:
    """The :class:`FitResult` of ``nlp`` at (θ, w) against ``points`` (the NLP's own by
    default; corrected with ``correction``), with the solver's ``converged``, ``status``,
    ``iterations`` and ``seconds``. ``fixed``: parameters held (not fitted: no column, no
    uncertainty, not reported); ``unseen``: parameters held at their start because no SIDF
    point sees them (an infinite uncertainty); without ``uncertainty`` the sensitivities are
    not formed (every standard deviation infinite, the correlations NaN). A result whose
    constraints are violated is reported as not converged."""
    scaling = nlp.scaling
    n = len(scaling.names)
    points = list(nlp.points if points is None else points)
    fixed = dict(fixed or {})
    target = nlp.targets(points)
    r, c, g = (np.ravel(np.array(ca.DM(a))) for a in nlp.evaluate(th, w, target, correction))
    # held parameters (``fixed``) are not fitted: no column, no uncertainty, not reported
    free = [k for k in range(n) if scaling.names[k] not in fixed]
    names = [scaling.names[k] for k in free]
    dof = max(r.size - len(free) + len(unseen), 1)
    sigma2 = float(np.sum(r ** 2) / dof)
    scale = np.array([scaling.scale(k) for k in free])
    if uncertainty:
        std, corr, std_local = _standard_deviations(nlp, th, w, target, correction, r, sigma2,
                                                    free, unseen, points)
    else:
        std, corr = np.full(len(free), np.inf), np.full((len(free), len(free)), np.nan)
        std_local = std
    g = np.ravel(g)
    npt = len(points)
    gains = g[0:2 * npt:2] + 1j * g[1:2 * npt:2]
    at_bound = [scaling.names[k] for k in free
                if min(th[k] - scaling.lo[k], scaling.hi[k] - th[k])
                < 1e-4 * max(abs(th[k]), 1e-3)]
    values = {k: float(scaling.value(i, t))
              for i, (k, t) in enumerate(zip(scaling.names, th, strict=True))}
    params = {k: values[k] for k in names}
    # a standard deviation is a magnitude: |scale| (an additive parameter's scale is
    # negative for a negative start, e.g. an overlap); an unidentifiable direction
    # (singular or indefinite information matrix) has an infinite one, never NaN
    unc, unc_local = ({k: float(sd * abs(s)) if np.isfinite(sd) else math.inf
                       for k, sd, s in zip(names, sds, scale, strict=True)}
                      for sds in (std, std_local))
    for t_name, src in scaling.tied.items():  # tied parameters take their source's value
        params[t_name], unc[t_name] = values[src], unc.get(src, 0.0)
        unc_local[t_name] = unc_local.get(src, 0.0)
    if np.max(np.abs(np.ravel(c)), initial=0.0) > 1e-6:
        converged = False
        status = f"{status} (trim constraints violated)"
    return FitResult(
        params=params,
        start={k: scaling.start[k] for k in names},
        uncertainty=unc, uncertainty_local=unc_local,
        correlation=corr, residuals=_run_residuals(points, r, gains), points=points,
        model_gain=gains, converged=converged, status=status, iterations=iterations,
        cost=float(0.5 * np.sum(r ** 2)), sigma2=sigma2, seconds=seconds,
        dae=nlp.dae.with_parameters(**fixed) if fixed else nlp.dae,
        at_bound=at_bound, statics=_rest_values(nlp, g[2 * npt:]), unseen=list(unseen))


def _standard_deviations(nlp: GreyBoxNlp, th: np.ndarray, w: np.ndarray, target: np.ndarray,
                         correction: tuple[np.ndarray, np.ndarray] | None, r: np.ndarray,
                         sigma2: float, free: list[int], unseen: Sequence[str],
                         points: Sequence[FitPoint]) -> tuple[np.ndarray, np.ndarray,
                                                              np.ndarray]:
    """(reported, correlation, local) standard deviations in θ of the ``free`` parameters
    (:func:`~.uncertainty.fit_uncertainty` on S = dr/dθ)."""
    names = [nlp.scaling.names[k] for k in free]
    S = nlp.sensitivity(th, w, target, correction)[:, free]
    # a held unseen parameter was not fitted: a zero column, an infinite deviation
    S[:, [i for i, k in enumerate(names) if k in unseen]] = 0.0
    # residual rows: two per point (its run's series, at its frequency), then the
    # rest values (one series per step run)
    series = [pt.run for pt in points for _ in range(2)] + \
        [f"{nlp.statics[j].run} (rest)" for j, _ in nlp.static_rows]
    index = [pt.frequency_hz for pt in points for _ in range(2)] + \
        [0.0] * len(nlp.static_rows)
    unc_fit = fit_uncertainty(S, r, sigma2, series, index)
    return unc_fit.std, unc_fit.corr, unc_fit.local


def _run_residuals(points: Sequence[FitPoint], r: np.ndarray, gains: np.ndarray
                   ) -> dict[str, RunResidual]:
    """Per run: the RMS of its weighted residuals ``r`` and its largest magnitude and phase
    errors of the model ``gains`` against the measured ones."""
    per: dict[str, list[int]] = {}
    for i, pt in enumerate(points):
        per.setdefault(pt.run, []).append(i)
    db = NEPER_DB * np.log(np.abs(gains / np.array([p.gain for p in points])))
    deg = np.degrees(np.angle(gains / np.array([p.gain for p in points])))
    residuals = {}
    for run, idx in per.items():
        rr = np.concatenate([r[2 * i:2 * i + 2] for i in idx])
        residuals[run] = RunResidual(run, float(np.sqrt(np.mean(rr ** 2))),
                                     float(np.max(np.abs(db[idx]))),
                                     float(np.max(np.abs(deg[idx]))), len(idx))
    return residuals


def _rest_values(nlp: GreyBoxNlp, static_model: np.ndarray) -> dict[str, dict[str, dict]]:
    """Per static run and column: measured, model (``static_model``, the trim at the fit)
    and σ."""
    statics: dict[str, dict[str, dict]] = {}
    for (j, col), val in zip(nlp.static_rows, static_model, strict=True):
        st = nlp.statics[j]
        statics.setdefault(st.run, {})[col] = {"measured": float(st.values[col]),
                                               "model": float(val),
                                               "sigma": float(st.sigma[col])}
    return statics

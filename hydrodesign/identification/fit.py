"""Grey-box identification: physical parameters fitted to SIDF data (PHYSICS.md §5).

The NLP and its result are here (:class:`GreyBoxFit`, :class:`FitResult`); the points it is
fitted to in :mod:`.points`, the describing-function linearisation in :mod:`.describing`, the
covariance in :mod:`.covariance`.

The procedure of the thesis (PHYSICS.md §5, seed Chapter 3 as read there): fit the linear
dynamics of the reduced, physically structured model in the frequency domain. Here:

- the model is any hydrodesign DAE (by default the nominal model of ``rig_model``: reduced
  three-stage valve, actuator, constant supply); the fitted quantities are some of its physical
  parameters θ (valve pilot frequencies and damping, main-loop gain, port width; bulk modulus,
  moving mass, viscous friction, bearing leakage), each scaled by its start value, with bounds;
- for every operating point (setup ``valve``: the valve alone at zero command; setup
  ``actuator``: the mean measured piston position) the steady state x₀(θ) is part of the NLP
  (equality constraints f(x₀, u₀; θ) = 0 with the piston position fixed and the command free,
  as in :func:`hydrodesign.core.trim.trim`), so the trim moves with θ exactly;
- A(θ), B(θ), C(θ), D(θ) are exact CasADi Jacobians at (x₀(θ), θ) (algebraic part eliminated
  as in :mod:`hydrodesign.core.linearise`), and the open-loop plant FRF from the valve command
  (what the SIDF measures: N = Y₁/U₁ with U₁ the command the valve got, so the run's position
  loop does not bias it) is G(jω; θ) = C (jωI − A)⁻¹ B + D, from the real 2n system
  [−A, −ωI; ωI, −A][X_r; X_i] = [B; 0] (states scaled by their nominal values), whose
  solution X is lifted into the NLP as variables with that system as equality constraints
  (small, sparse expressions instead of a symbolic inverse per frequency);
- actuator runs: A, B, C, D are the equivalent (describing-function) linearisation for the
  segment's measured spool amplitude (:func:`~.describing._equivalent`; Gelb & Vander Velde
  1968), since a critical-centre valve's flow gain and pressure-flow coefficient at null
  depend on the opening amplitude, which the plain Jacobian at the trim does not see;
- the describing function can be centred on the measured window means of x_m, p_1, p_2
  with the measured pressure swing averaged along (``df_centre="measured"``, a two-input
  DF): a spool that rests at the edge of an overlapped land to hold the load moves its mean
  under excitation, which the trim does not see (virtual rig: overlap 25 µm recovered
  within 1 % this way, +63 % centred on the trim);
- the pilot-flow limit (main-spool velocity saturation ``v_m_max``) and a pilot flow gain
  that fades with the opening (effect ``pilot_flow_gain``, any static ẋ_m = F(y)) enter
  through their describing function: the amplitude A of the pilot flow that feeds them is
  an NLP variable per point, fixed by the measured spool amplitude a (the first harmonic of
  ẋ_m = F(y) equals ω·a, quadrature over ``PILOT_NODES``), and the pilot-flow column of A
  and C is replaced by its 2cos²θ-weighted average over y = A sin θ;
- rest values (:class:`StaticPoint`: the chamber pressures and the holding command before
  the first step of a step run) are residuals of the trim at their position: they carry the
  valve's null leakage (radial clearance, under/overlap) and the bearing leakage; they pin
  only combinations of them, so a parameter that no SIDF point depends on is held at its
  start rather than moved along that valley (``GreyBoxFit`` ``hold_unseen``);
- parameters that may be zero or change sign (land widths) are fitted additively
  (``additive``), parameters may be tied to a fitted one (``tied``: four lands of one width);
- residual per point: the log-complex error log(G_model/G_meas) = ln|ratio| + j·arg(ratio),
  i.e. magnitude in nepers (1 Np = 8.69 dB) and phase in radians weighed alike (1 rad ↔ 1 Np),
  with arg by atan2 of the ratio (no phase unwrapping needed while the error is below 180°),
  each divided by the SIDF's relative noise ε (module ``sidf``), floored at ``eps_floor``;
- Ipopt solves min ½Σr² + ½λ²Σ(θ − 1)² s.t. trim constraints and bounds, with exact
  gradients and Hessian from CasADi; a run that does not reach Ipopt's "Solve_Succeeded" is
  reported (``FitResult.converged``, ``status``), never hidden. The second term, λ =
  :data:`PRIOR_WEIGHT`, is a weak pull to the start: a direction the data do not see (e.g.
  the actuator parameters when every actuator point is too distorted to be used) stays at
  its start instead of drifting to the centre of its box, where an interior-point method
  ends on a flat cost (seen: E, M, b, C_lb and the port width all at 2.125 = (¼ + 4)/2 ×
  start). Its curvature λ² = 10⁻⁶ is six orders below one noise-normalised residual's: it
  moves an identified parameter by about λ²(θ − 1)σ_θ² (σ_θ its relative standard
  deviation; 5·10⁻⁹ for σ_θ = 10 % and a start 50 % off), far below σ_θ; it is not part of
  the reported cost or of the uncertainty. It is weak: Ipopt stops once its gradient is
  below the tolerance, so a flat direction ends near the start, not on it (a stronger
  λ = 10⁻² makes a multimodal valve fit fail);
- uncertainty: the Jacobian S = dr/dθ at the optimum with the trim eliminated by the implicit
  function theorem (dx₀/dθ = −c_x⁻¹ c_θ), covariance (SᵀS)⁻¹ s², s² = Σr²/(N − n) (the
  residual variance, so that a noise weight that is off by a factor does not bias the
  uncertainty), and the HAC sandwich that holds when model error makes the residuals of
  neighbouring frequencies and of the outputs at one frequency err together; the larger is
  reported (:mod:`~hydrodesign.identification.uncertainty`). Both are computed on the
  identifiable subspace: a parameter the data do not see has an infinite standard deviation,
  and does not make the others' infinite. Standard deviations are reported in SI.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Mapping, Sequence

import casadi as ca
import numpy as np
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import spsolve

from hydrodesign.core.system import Dae
from hydrodesign.core.trim import trim

from .data import Campaign
from .describing import (
    PILOT_NODES,
    _equivalent,
    _first_harmonic,
    _first_harmonic_function,
    _frf_system,
    _linear_blocks,
)

# corrected_points and static_points: re-exported for hydrodesign/diagnosis/ until its
# redesign imports them from .points
from .points import (  # noqa: F401
    NEPER_DB,
    FitPoint,
    StaticPoint,
    corrected_points,
    fit_points,
    static_points,
)
from .rig import COLUMNS, valve_alone
from .sidf import SidfTable
from .uncertainty import fit_uncertainty

#: weight λ of the pull to the start values in the NLP objective (module docstring)
PRIOR_WEIGHT = 1e-3
#: the profile check of a standard deviation holds each parameter at θ̂ ± this many σ
#: (:meth:`GreyBoxFit.with_profile`): the reported 2σ interval is the one checked
PROFILE_SIGMAS = 2.0
#: a fitted parameter whose column of the SIDF residuals' sensitivity (noise units per unit
#: of the scaled parameter, i.e. per 100 % change) has a norm below this at the start is not
#: seen by the SIDF points (``GreyBoxFit`` ``hold_unseen``)
UNSEEN_TOL = 1e-6

#: parameters fitted by default (those of the nominal model that a rig's facts do not pin down;
#: dead volumes, areas and stroke are drawing facts and stay fixed, see PHYSICS.md §3)
#: The pilot dampings stay at their start values: with both sections' frequencies and
#: dampings free, the four trade off against each other inside the valve bandwidth (seen on
#: virtual-rig data: standard deviations of 30-60 %); pass them in ``params`` to fit them.
DEFAULT_PARAMETERS: tuple[str, ...] = (
    "valve.f_p1", "valve.f_p2", "valve.K_i", "valve.h_m",
    "actuator.E", "actuator.M", "actuator.b", "actuator.C_lb",
)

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
    #: values do: ``GreyBoxFit`` ``hold_unseen``); reported with an infinite uncertainty
    unseen: list[str] = dataclasses.field(default_factory=list)
    #: the local standard deviations (SᵀS)⁻¹s², which assume independent residuals; the
    #: reported ``uncertainty`` is the larger of these and the HAC sandwich's
    #: (:mod:`~hydrodesign.identification.uncertainty`)
    uncertainty_local: dict[str, float] = dataclasses.field(default_factory=dict)
    #: per parameter checked on the cost's profile (:meth:`GreyBoxFit.with_profile`): the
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


# ---- the NLP ----------------------------------------------------------------------------------
@dataclasses.dataclass
class _Group:
    """One operating point: its DAE, trim unknowns ``w`` (scaled) and the state, input and
    algebraic expressions in them, the trim residuals divided by the data symbols ``rows``,
    and the numeric functions of its start (:meth:`GreyBoxFit._group_start`)."""

    key: tuple
    dae: Dae
    x_expr: ca.SX
    u_expr: ca.SX
    w: ca.SX
    cons: ca.SX
    z_expr: ca.SX
    rows: ca.SX
    jac: ca.Function  # d(trim residuals)/dw (w, θ, restartable starts)
    w_num: ca.Function  # (X, Z, U) of (w, θ, restartable starts)
    fixed_u: dict[int, float]
    free_u: list[int]
    x_free: list[int]


@dataclasses.dataclass
class _LiftedStart:
    """What the start values of one lifted FRF point need (:meth:`start`): its spool
    describing function (``_equivalent``'s arguments), its measured centre (state index →
    value), ω, the state scales, and for the pilot-flow limit (``pilot``: state index,
    amplitude unit a₀, first harmonic of the spool rate, column function) its first-harmonic
    function."""

    lin: ca.Function
    centre: dict[int, float]
    omega: float
    im: int | None
    amp: float
    co: list[tuple[int, complex]]
    vdf: tuple | None
    sx: np.ndarray
    pilot_fh: ca.Function | None
    pilot: tuple | None

    def start(self, X0, Z0, U0, p0) -> tuple[list[np.ndarray], np.ndarray]:
        """([pilot amplitude factor (if any), lifted FRF], row scales of its 2n system) at the
        trim (X0, Z0, U0) and parameters p0: the factor by bisection
        (:meth:`GreyBoxFit._pilot_alpha`), the FRF by a dense solve, the rows by their
        maxima (equilibration)."""
        Xc0 = ca.DM(X0)
        for j, val in self.centre.items():
            Xc0 = ca.vertcat(Xc0[:j], ca.DM(val), Xc0[j + 1:])
        vals: list[np.ndarray] = []
        rate0 = None
        if self.pilot is not None:
            iy, a0, vel, colf = self.pilot
            alpha0 = GreyBoxFit._pilot_alpha(self.pilot_fh, X0, Z0, U0, p0, a0, vel)
            vals.append(np.array([alpha0]))
            rate0 = (iy, alpha0 * a0, colf)
        mats0 = _equivalent(self.lin, Xc0, ca.DM(Z0), ca.DM(U0), ca.DM(p0), self.im, self.amp,
                            rate0, PILOT_NODES, self.co, self.vdf)
        M0, rhs0 = (np.array(ca.DM(m)) for m in _frf_system(*mats0[:2], self.sx, self.omega))
        vals.append(np.linalg.solve(M0, rhs0).ravel())
        row = np.max(np.abs(M0), axis=1)
        row[row == 0] = 1.0
        return vals, row


class GreyBoxFit:
    """The SIDF fit of a model's parameters ``params`` (qualified names) to ``points``.

    ``bounds``: (lower, upper) factors on the start values (default 1/4 … 4); ``columns`` maps
    campaign columns to model quantities (default :data:`~hydrodesign.identification.rig.COLUMNS`).

    ``statics``: rest values (:func:`static_points`) fitted with the SIDF: residual
    (trim value − measured)/σ per value, the trim at the static's position part of the NLP.
    ``additive``: parameters that may be zero or change sign (e.g. the underlaps ``d_m*``,
    negative = overlap), name → (scale, lower, upper) in SI: value = start + scale·(θ − 1)
    instead of start·θ. ``tied``: parameter → fitted parameter whose value it takes (e.g. the
    four lands of a symmetric spool). ``df_pilot``: describing function of the pilot-flow limit
    (the main-spool velocity saturation) at the measured spool amplitude of every point, as
    ``df_spool`` does for the port flows (module docstring). ``df_centre``: where the spool's
    describing function is centred for actuator points: ``"trim"`` (the rest state at the
    point's position) or ``"measured"`` (the measured window means of x_m, p_1 and p_2, the
    other states at the trim): an asymmetric characteristic, such as a spool that rests at the
    edge of an overlapped land to hold the load, moves the mean spool position and chamber
    pressures under excitation (dual-input describing function, Gelb & Vander Velde 1968
    Ch. 6, with the bias taken from the measurement instead of solved for).

    ``restart``: fitted parameters whose start (and additive scale) may be changed after
    construction (:meth:`restart`, :meth:`solve_starts`): their starts and every row scale
    of the constraints are data of the NLP instead of numbers in it, so that one NLP serves
    a multistart. The values it computes are those of a fit built at that start.

    ``hold_unseen``: with ``statics``, a fitted parameter that no SIDF point depends on at the
    start of a solve (the norm of its sensitivity column below :data:`UNSEEN_TOL`) is held
    there and reported in ``FitResult.unseen`` with an infinite uncertainty. The rest values
    pin only combinations: the holding command pins the spool opening that passes the
    leakage, i.e. an overlap plus an opening set by the bearing leakage over the port width,
    and the pressures pin the ratio of the leakages. Alone they would move the parameters
    along that valley, which no SIDF point bounds and the weak prior does not hold: on a
    spool-overlap campaign whose actuator runs give x_m points only (every ΔP and x_p point
    distorted by the dead band beyond the admission limits), fits from different overlap
    starts end at different overlaps, port widths and bulk moduli with the same cost.
    """

    def __init__(self, dae: Dae, points: Sequence[FitPoint],
                 params: Sequence[str] = DEFAULT_PARAMETERS,
                 start: Mapping[str, float] | None = None,
                 bounds: tuple[float, float] = (0.25, 4.0),
                 columns: Mapping[str, str] | None = None, eps_floor: float = 0.005,
                 valve: str = "valve", df_spool: bool = True,
                 statics: Sequence[StaticPoint] = (),
                 additive: Mapping[str, tuple[float, float, float]] | None = None,
                 tied: Mapping[str, str] | None = None, df_pilot: bool = True,
                 df_centre: str = "trim", df_velocity: bool = True,
                 restart: Sequence[str] = (), hold_unseen: bool = True):
        if not points and not statics:
            raise ValueError("no SIDF points to fit")
        self.dae = dae
        self.points = list(points)
        self.columns = dict(COLUMNS if columns is None else columns)
        self.names = [dae.canonical(n) for n in params]
        for n in self.names:
            if dae.kind_of(n)[0] != "parameter":
                raise ValueError(f"'{n}' is not a parameter of {dae.name}")
        self.start = {n: float(dae.parameter_value(n)) for n in self.names}
        self.start.update({dae.canonical(k): float(v) for k, v in (start or {}).items()})
        self.bounds = bounds
        self.eps_floor = eps_floor
        self.valve = valve
        self.df_spool = df_spool
        self.df_pilot = df_pilot
        self.df_velocity = df_velocity
        if df_centre not in ("trim", "measured"):
            raise ValueError(f"df_centre: 'trim' or 'measured', not {df_centre!r}")
        self.df_centre = df_centre
        self.statics = list(statics)
        self.hold_unseen = hold_unseen
        self.additive = {dae.canonical(k): tuple(map(float, v))
                         for k, v in (additive or {}).items()}
        self.tied = {dae.canonical(k): dae.canonical(v) for k, v in (tied or {}).items()}
        for k, v in self.tied.items():
            if v not in self.names or dae.kind_of(k)[0] != "parameter":
                raise ValueError(f"tied: '{k}' must be a parameter and '{v}' a fitted one")
        self.restartable = [dae.canonical(k) for k in restart]
        for k in self.restartable:
            if k not in self.names:
                raise ValueError(f"restart: '{k}' is not a fitted parameter of this fit")
        self._bounds()
        self._build()

    # -- construction --
    def _bounds(self) -> None:
        """The θ bounds of the current start: the factors ``bounds``, or for an additive
        parameter its SI range (value = start + scale·(θ − 1))."""
        lo, hi = self.bounds
        self._lo = np.full(len(self.names), lo, dtype=float)
        self._hi = np.full(len(self.names), hi, dtype=float)
        for k, n in enumerate(self.names):
            if n in self.additive:
                sc, a, b = self.additive[n]
                # a negative scale (the start of an overlap, d < 0) turns the bounds round
                self._lo[k], self._hi[k] = sorted((1.0 + (a - self.start[n]) / sc,
                                                   1.0 + (b - self.start[n]) / sc))

    def _value(self, k: int, th, symbolic: bool = False):
        """Parameter ``k``'s value (SI) at the scaled variable ``th``; ``symbolic``: with the
        start (and scale) of a restartable parameter as the NLP's symbols (:meth:`restart`)."""
        n = self.names[k]
        sym = self._start_sym.get(n) if symbolic else None
        start = self.start[n] if sym is None else sym[0]
        if n in self.additive:
            scale = self.additive[n][0] if sym is None else sym[1]
            return start + scale * (th - 1.0)
        return start * th

    def _scale(self, k: int) -> float:
        n = self.names[k]
        return self.additive[n][0] if n in self.additive else self.start[n]

    def _p_of(self, theta: ca.SX) -> ca.SX:
        idx = {n: self.dae.kind_of(n)[1] for n in self.names}
        entries = [ca.SX(float(v)) for v in self.dae.p_values]
        for k, n in enumerate(self.names):
            entries[idx[n]] = self._value(k, theta[k], symbolic=True)
        for t, n in self.tied.items():
            entries[self.dae.kind_of(t)[1]] = entries[idx[n]]
        return ca.vertcat(*entries)

    def _group(self, key: tuple, theta: ca.SX, p: ca.SX) -> _Group:
        """The symbolic part of one operating point: the scaled trim unknowns w, the state,
        algebraic and input expressions in w, and the trim residuals divided by row scales
        that are NLP data (:meth:`_start_values`: the row maxima of their Jacobian at the
        start, as :func:`~hydrodesign.core.trim.trim` equilibrates)."""
        setup, pos = key
        cols = self.columns
        if setup == "valve":
            outs = sorted({self.columns[pt.output] for pt in self.points if pt.setup == "valve"})
            dae = valve_alone(self.dae, self.valve, outs)
            fixed_u = {0: 0.0}
            free_u: list[int] = []
            fixed_x: dict[int, float] = {}
        else:
            dae = self.dae
            ku, iu = dae.kind_of(cols["u"])
            kx, ix = dae.kind_of(cols["x_p"])
            fixed_x = {ix: float(pos)}
            free_u = [iu]
            fixed_u = {i: float(v) for i, v in enumerate(dae.u_default()) if i != iu}
        sx, sz, su = dae.x_nominal(), dae.z_nominal(), dae.u_nominal()
        nx, nz, nu = dae.x.numel(), dae.z.numel(), dae.u.numel()
        x_free = [i for i in range(nx) if i not in fixed_x]
        tag = f"{setup}_{len(self._groups)}"
        w = ca.SX.sym(f"w_{tag}", len(x_free) + nz + len(free_u))
        xe = [ca.SX(fixed_x.get(i, 0.0)) for i in range(nx)]
        for k, i in enumerate(x_free):
            xe[i] = w[k] * sx[i]
        ze = [w[len(x_free) + k] * sz[k] for k in range(nz)]
        ue = [ca.SX(fixed_u.get(i, 0.0)) for i in range(nu)]
        for k, i in enumerate(free_u):
            ue[i] = w[len(x_free) + nz + k] * su[i]
        X, Z, U = ca.vertcat(*xe), (ca.vertcat(*ze) if nz else ca.SX(0, 1)), ca.vertcat(*ue)
        res = ca.vertcat(dae.f, dae.g)
        res = ca.substitute(res, ca.vertcat(dae.x, dae.z, dae.u, dae.p), ca.vertcat(X, Z, U, p))
        rows = ca.SX.sym(f"rows_{tag}", res.numel())
        grp = _Group(key, dae, X, U, w, res / rows, Z, rows,
                     ca.Function("J", [w, theta, self._start_vec], [ca.jacobian(res, w)]),
                     ca.Function("wn", [w, theta, self._start_vec], [X, Z, U]),
                     fixed_u, free_u, x_free)
        return grp

    def _group_start(self, grp: _Group, p_start: np.ndarray, start_vec: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(w₀, row scales) of a group at the start parameters ``p_start``: the trim there
        (the valve alone rests at zero), scaled by the nominal values."""
        dae = grp.dae
        setup, pos = grp.key
        if setup == "valve":
            x0n, z0n, u0n = np.zeros(dae.x.numel()), np.zeros(dae.z.numel()), \
                np.zeros(dae.u.numel())
        else:
            cols = self.columns
            op = trim(dataclasses.replace(dae, p_values=p_start),
                      at={cols["x_p"]: float(pos), **{dae.inputs[i].name: v
                                                      for i, v in grp.fixed_u.items()}},
                      free=[cols["u"]])
            x0n, z0n, u0n = op.x, op.z, op.u
        sx, sz, su = dae.x_nominal(), dae.z_nominal(), dae.u_nominal()
        x_free, free_u, nz = grp.x_free, grp.free_u, dae.z.numel()
        w0 = np.concatenate([x0n[x_free] / sx[x_free], z0n / sz if nz else [],
                             u0n[free_u] / su[free_u]]).astype(float)
        # equilibrate the rows at the start (as trim does)
        jac0 = np.array(grp.jac(w0, np.ones(len(self.names)), start_vec))
        row = np.max(np.abs(jac0), axis=1)
        row[row == 0] = 1.0
        return w0, row

    def _build(self) -> None:
        """The symbolic NLP (once): residuals, trim and lifted-FRF constraints in θ, the
        trim unknowns and lifted variables, with the start-dependent numbers (starts of
        the restartable parameters, row scales) as data symbols; then their values at the
        start (:meth:`_start_values`)."""
        n = len(self.names)
        theta = ca.SX.sym("theta", n)
        self._start_sym: dict[str, tuple[ca.SX, ca.SX | None]] = {}
        start_syms: list[ca.SX] = []
        for k in self.restartable:
            s = ca.SX.sym(f"start_{len(start_syms)}", 2 if k in self.additive else 1)
            self._start_sym[k] = (s[0], s[1] if k in self.additive else None)
            start_syms.append(s)
        self._start_vec = ca.vertcat(*start_syms) if start_syms else ca.SX(0, 1)
        p = self._p_of(theta)
        self._p_fun = ca.Function("p", [theta, self._start_vec], [p])
        self._groups: list[_Group] = []
        keys = list(dict.fromkeys([self._key(pt) for pt in self.points]
                                  + [("actuator", round(st.position, 4))
                                     for st in self.statics]))
        lifted: list[ca.SX] = []
        lcons: list[ca.SX] = []
        #: per group, what the start values of its lifted variables need (one
        #: :class:`_LiftedStart` per lifted FRF point, in ``lifted``'s order)
        self._lifted_start: list[list[_LiftedStart]] = []
        row_syms: list[ca.SX] = []
        g_re: list[ca.SX] = [ca.SX(0)] * len(self.points)
        g_im: list[ca.SX] = [ca.SX(0)] * len(self.points)
        static_r: list[ca.SX] = []
        self._static_rows: list[tuple[int, str]] = []
        static_expr: list[ca.SX] = []
        for key in keys:
            grp = self._group(key, theta, p)
            Z = grp.z_expr
            self._groups.append(grp)
            row_syms.append(grp.rows)
            starts_here: list[_LiftedStart] = []
            self._lifted_start.append(starts_here)
            dae = grp.dae
            for j, st in enumerate(self.statics):
                if ("actuator", round(st.position, 4)) != key:
                    continue
                for col, val in st.values.items():
                    e = ca.substitute(dae.expr(self.columns[col]),
                                      ca.vertcat(dae.x, dae.z, dae.u, dae.p),
                                      ca.vertcat(grp.x_expr, Z, grp.u_expr, p))
                    static_r.append((e - val) / st.sigma[col])
                    static_expr.append(e)
                    self._static_rows.append((j, col))
            idx = [i for i, pt in enumerate(self.points) if self._key(pt) == key]
            if not idx:
                continue
            outs = list(dict.fromkeys(self.columns[self.points[i].output] for i in idx))
            iu = dae.kind_of(self.columns["u"])[1]
            A, B, C, D = _linear_blocks(dae, outs, iu)
            lin = ca.Function("lin", [dae.x, dae.z, dae.u, dae.p], [A, B, C, D])
            sx = dae.x_nominal()
            im, xscale = self._df_state(dae)
            pilot = self._pilot(dae, outs)
            # the pilot first harmonic as one numeric function (start values by bisection)
            pilot_fh = _first_harmonic_function(pilot[1], pilot[0]) if pilot else None
            velocity = self._velocity(dae, outs)
            cache: dict[tuple[float, float], tuple[ca.SX, ca.SX]] = {}
            for i in idx:
                pt = self.points[i]
                amp = pt.spool_amplitude * xscale if (im is not None and pt.setup != "valve") \
                    else 0.0
                centre = self._centre(dae, pt, xscale) if (
                    self.df_centre == "measured" and pt.setup != "valve" and amp > 0) else {}
                v_amp = pt.velocity_amplitude if (velocity is not None
                                                  and pt.setup != "valve") else 0.0
                vdf = (velocity[0], v_amp, velocity[1]) if v_amp > 0 else None
                ck = (pt.frequency_hz, round(amp, 12), round(pt.spool_amplitude, 12),
                      tuple(sorted(centre.items())), round(v_amp, 12))
                if ck not in cache:
                    Xc = grp.x_expr
                    for j, val in centre.items():
                        Xc = ca.vertcat(Xc[:j], ca.SX(val), Xc[j + 1:])
                    om = 2 * math.pi * pt.frequency_hz
                    rate = None
                    pilot_start = None
                    if pilot is not None and pt.spool_amplitude > 0:
                        iy, fxm, colf, slope0, sc = pilot
                        vel = om * pt.spool_amplitude * sc  # first harmonic of dx_m/dt
                        a0 = vel / slope0
                        al = ca.SX.sym(f"a_{len(lifted)}")
                        lifted.append(al)
                        lcons.append((_first_harmonic(fxm, grp.x_expr, Z, grp.u_expr, p, iy,
                                                      al * a0, PILOT_NODES) - vel) / vel)
                        rate = (iy, al * a0, colf)
                        pilot_start = (iy, a0, vel, colf)
                    co = self._co(dae, pt, xscale) if centre else []
                    mats = _equivalent(lin, Xc, Z, grp.u_expr, p, im, amp, rate, PILOT_NODES,
                                       co, vdf)
                    Mq, rhs = _frf_system(*mats[:2], sx, om)
                    v = ca.SX.sym(f"v_{len(lifted)}", rhs.numel())
                    lifted.append(v)
                    rows = ca.SX.sym(f"vrows_{len(lifted)}", rhs.numel())
                    row_syms.append(rows)
                    lcons.append((Mq @ v - rhs) / rows)
                    starts_here.append(_LiftedStart(lin, centre, om, im, amp, co, vdf, sx,
                                                    pilot_fh, pilot_start))
                    nn = rhs.numel() // 2
                    Cs = mats[2] @ ca.diag(ca.DM(sx))
                    cache[ck] = (Cs @ v[:nn] + mats[3], Cs @ v[nn:])
                gr, gi = cache[ck]
                k = outs.index(self.columns[pt.output])
                g_re[i], g_im[i] = gr[k], gi[k]
        # the measured points enter as NLP parameters (target: per point 1/G_meas as
        # (re, im) and the weight 1/max(ε, floor)), so that one solver serves fits to other
        # targets at the same points (:meth:`solve` ``points``)
        npt = len(self.points)
        target = ca.SX.sym("target", 3 * npt)
        # a first-order correction of the log gains, linear in θ about θ_k, in a second NLP
        # built beside the plain one (:meth:`solve` ``correction``: the fit on the periodic
        # orbits, module orbit_fit); the plain NLP stays as it was, since another sparsity
        # pattern changes Ipopt's path, and a multi-modal fit its optimum
        lin = ca.SX.sym("lin", 2 * npt, n)
        theta_k = ca.SX.sym("theta_k", n)
        shift = lin @ (theta - theta_k) if npt else ca.SX(0, 1)
        resid: list[ca.SX] = []
        shifted: list[ca.SX] = []
        for i in range(npt):
            a, b, wgt = target[3 * i], target[3 * i + 1], target[3 * i + 2]
            rr = g_re[i] * a - g_im[i] * b  # Re(G_model / G_meas)
            ri = g_im[i] * a + g_re[i] * b  # Im(G_model / G_meas)
            resid += [0.5 * ca.log(rr ** 2 + ri ** 2) * wgt, ca.atan2(ri, rr) * wgt]
            shifted += [shift[2 * i] * wgt, shift[2 * i + 1] * wgt]
        resid += static_r
        shifted += [ca.SX(0)] * len(static_r)
        self._target = target
        self._corr = ca.vertcat(ca.vec(lin), theta_k)
        self._target0 = self._targets(self.points)
        self._solvers: dict[tuple, ca.Function] = {}
        self._newton: ca.Function | None = None
        #: the trim and lifted variables at the last solve's optimum (``solve`` ``warm``)
        self._last_w: np.ndarray | None = None
        self._theta = theta
        self._w = ca.vertcat(*[g.w for g in self._groups], *lifted)
        #: the NLP's start-dependent data: the restartable starts, then the row scales
        self._data = ca.vertcat(self._start_vec, *row_syms)
        self._r = ca.vertcat(*resid)
        self._cons = ca.vertcat(*[g.cons for g in self._groups], *lcons)
        self._gain = ca.vertcat(*[ca.vertcat(a, b) for a, b in zip(g_re, g_im, strict=True)],
                                *static_expr)
        self._r_corr = self._r + ca.vertcat(*shifted) if shifted else self._r
        # the actuator's NLP as one graph, its repeated subexpressions shared: the points of
        # a trim repeat the model's Jacobian blocks in their equivalent linearisations
        # (example_c's actuator stage: 317k nodes in the constraints, 132k shared; building
        # its NLP with the exact Hessian 15 s, 6 s shared). The same values to the last bit,
        # but other rounding in the Hessian; the valve-only NLPs (0.8 s to build) are left as
        # they are, since a pilot-limit fit from a start 5.5x off follows its Ipopt path to
        # rounding: shared, it agreed for 27 iterations, then parted and did not converge in
        # 400 where the unshared one converged in 57 (test_identify's pilot-limit test)
        if any(pt.setup != "valve" for pt in self.points) or self.statics:
            self._r, self._cons, self._gain, self._r_corr = ca.cse(
                [self._r, self._cons, self._gain, self._r_corr])
        self._values = ca.Function("fit", [theta, self._w, target, self._data],
                                   [self._r, self._cons, self._gain])
        self._values_corr = ca.Function(
            "fit_corrected", [theta, self._w, target, self._corr, self._data],
            [self._r_corr, self._cons, self._gain])
        #: dr/d(θ, w) and dc/d(θ, w) for the uncertainty (plain and corrected), built when
        #: first needed (a fit only evaluated at its start, :meth:`at_start`, needs none)
        self._jacobians: dict[bool, ca.Function] = {}
        self._start_values()

    def _start_values(self) -> None:
        """The numbers of the current start: the trim unknowns and lifted variables there
        (``_w0``: trim of each group; pilot amplitude factor by bisection; lifted FRF by a
        dense solve of its real 2n system) and the NLP data (``_data0``: restartable starts,
        row scales of the trim residuals and of the lifted systems)."""
        n = len(self.names)
        start_vec = np.concatenate([
            [self.start[k], *([self.additive[k][0]] if k in self.additive else [])]
            for k in self.restartable]) if self.restartable else np.zeros(0)
        p_start = np.array(self._p_fun(np.ones(n), start_vec)).ravel()
        # in the order of _build: the groups' trim unknowns, then the lifted variables;
        # the data: the starts, then per group its trim rows followed by its lifted rows
        w_groups, lifted0, rows = [], [], []
        for grp, entries in zip(self._groups, self._lifted_start, strict=True):
            w0, row = self._group_start(grp, p_start, start_vec)
            w_groups.append(w0)
            rows.append(row)
            X0, Z0, U0 = (np.array(v) for v in grp.w_num(w0, np.ones(n), start_vec))
            for entry in entries:
                vals, row_v = entry.start(X0, Z0, U0, p_start)
                lifted0 += vals
                rows.append(row_v)
        self._w0 = np.concatenate(w_groups + lifted0)
        self._data0 = np.concatenate([start_vec, *rows])

    def restart(self, start: Mapping[str, float],
                additive: Mapping[str, tuple[float, float, float]] | None = None) -> None:
        """Move the fit to another start of its restartable parameters (``restart`` of the
        constructor) without rebuilding the NLP: the starts and the row scales are the NLP's
        data, so the result is that of a fit built at this start. ``additive``: the new
        (scale, lower, upper) of restartable additive parameters."""
        start = {self.dae.canonical(k): float(v) for k, v in start.items()}
        additive = {self.dae.canonical(k): tuple(map(float, v))
                    for k, v in (additive or {}).items()}
        for k in [*start, *additive]:
            if k not in self.restartable:
                raise ValueError(f"restart: '{k}' is not a restartable parameter of this fit")
            if k in additive and k not in self.additive:
                raise ValueError(f"restart: '{k}' is not fitted additively")
        self.start.update(start)
        self.additive.update(additive)
        self._bounds()
        self._start_values()
        self._last_w = None

    def solve_starts(self, starts: Sequence[tuple[Mapping[str, float],
                                                  Mapping[str, tuple[float, float, float]]
                                                  | None]],
                     **kw) -> FitResult:
        """A multistart: :meth:`solve` (``kw``) from each (start, additive) of the
        restartable parameters (:meth:`restart`); the converged result with the lowest cost
        is returned and the fit is left at its start (so that a later ``solve`` with
        ``warm``, ``points`` or ``fixed`` continues from it)."""
        best = None
        for start, additive in starts:
            self.restart(start, additive)
            res = self.solve(**kw)
            if best is None or (res.converged, -res.cost) > (best[0].converged, -best[0].cost):
                best = res, start, additive, self._last_w
        if best is None:
            raise ValueError("solve_starts: no start given")
        res, start, additive, w = best
        self.restart(start, additive)
        self._last_w = w
        return res

    def _targets(self, points: Sequence[FitPoint]) -> np.ndarray:
        """The NLP's target parameters of ``points`` (see :meth:`_build`): they must be the
        fit's own points (run, output, frequency) with other gains or noise."""
        if len(points) != len(self.points) or any(
                (p.run, p.output, p.frequency_hz) != (q.run, q.output, q.frequency_hz)
                for p, q in zip(points, self.points, strict=True)):
            raise ValueError("targets: the points must be the fit's own (run, output, "
                             "frequency), in its order")
        out = np.empty(3 * len(points))
        for i, pt in enumerate(points):
            inv = 1.0 / complex(pt.gain)
            out[3 * i:3 * i + 3] = inv.real, inv.imag, 1.0 / max(pt.eps, self.eps_floor)
        return out

    def no_correction(self) -> tuple[np.ndarray, np.ndarray]:
        """The correction (D, θ_k) that changes nothing (D = 0): :meth:`solve` with it is the
        plain fit, solved in the corrected NLP (the fit on the periodic orbits starts from
        that optimum and then needs only the one NLP: its construction, 15 s on example_c's
        actuator stage, once)."""
        return np.zeros((len(self.points), len(self.names)), complex), np.ones(len(self.names))

    def _correction(self, correction: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The corrected NLP's parameters of ``correction`` (D, θ_k): each point's model log
        gain plus D_i (θ − θ_k), D complex (points × fitted parameters)."""
        n, npt = len(self.names), len(self.points)
        d, theta_k = np.asarray(correction[0], complex), np.asarray(correction[1], float)
        if d.shape != (npt, n) or theta_k.shape != (n,):
            raise ValueError(f"correction: D must be {npt} x {n} and θ_k {n}, not "
                             f"{d.shape} and {theta_k.shape}")
        lin = np.zeros((2 * npt, n))
        lin[0::2], lin[1::2] = d.real, d.imag
        return np.concatenate([lin.ravel(order="F"), theta_k])

    def _evaluate(self, th: np.ndarray, w: np.ndarray, target: np.ndarray,
                  correction: tuple[np.ndarray, np.ndarray] | None = None):
        """(r, c, gains) of the plain NLP, or of the corrected one with ``correction``."""
        if correction is None:
            return self._values(th, w, target, self._data0)
        return self._values_corr(th, w, target, self._correction(correction), self._data0)

    def _centre(self, dae: Dae, pt: FitPoint, xscale: float) -> dict[int, float]:
        """State index → measured window mean (state units) for ``df_centre="measured"``."""
        out: dict[int, float] = {}
        for col, val in pt.means:
            if col == "x_m":
                name = f"{self.valve}.x_m"
                if name in dae.state_names:
                    out[dae.state_names.index(name)] = val * xscale
            elif col in self.columns and self.columns[col] in dae.state_names:
                out[dae.state_names.index(self.columns[col])] = val
        return out

    def _co(self, dae: Dae, pt: FitPoint, xscale: float) -> list[tuple[int, complex]]:
        """(state index, first harmonic per unit of the spool state) of the measured chamber
        pressures, for the two-input describing function of ``df_centre="measured"``."""
        out = []
        for col, ratio in pt.harmonics:
            if col in self.columns and self.columns[col] in dae.state_names:
                out.append((dae.state_names.index(self.columns[col]), complex(ratio) / xscale))
        return out

    def _pilot(self, dae: Dae, outs: Sequence[str]):
        """(index of the pilot-flow state, f of the spool rate, its column function, small-
        signal slope at the start, metres per normalised spool unit) when the spool rate
        depends non-linearly on the pilot flow (pilot-flow limit) and ``df_pilot``; else None.
        """
        iy_name, im_name = f"{self.valve}.y_2", f"{self.valve}.x_m"
        if not (self.df_pilot and iy_name in dae.state_names and im_name in dae.state_names):
            return None
        iy, im = dae.state_names.index(iy_name), dae.state_names.index(im_name)
        y = dae.x[iy]
        fxm = dae.f[im]
        dfy = ca.jacobian(fxm, y)
        if not ca.depends_on(dfy, y) or (dae.z.numel() and ca.depends_on(dae.g, y)):
            return None
        h = ca.vertcat(*[dae.expr(o) for o in outs])
        colf = ca.Function("col", [dae.x, dae.z, dae.u, dae.p],
                           [ca.jacobian(dae.f, y), ca.jacobian(h, y)])
        f = ca.Function("fxm", [dae.x, dae.z, dae.u, dae.p], [fxm])
        slope0 = float(ca.Function("d", [dae.x, dae.z, dae.u, dae.p], [dfy])(
            np.zeros(dae.x.numel()), np.zeros(dae.z.numel()), dae.u_default(), dae.p_values))
        full = self.dae
        spool = ca.Function("s", [full.x, full.z, full.u, full.p],
                            [ca.jacobian(full.expr(self.columns["x_m"]), full.x)])(
            self.dae.x_start(), self.dae.z_start(), self.dae.u_default(), self.dae.p_values)
        g = float(np.array(spool).ravel()[self.dae.state_names.index(im_name)])
        if slope0 <= 0 or g == 0:
            return None
        return iy, f, colf, slope0, 1.0 / g

    def _velocity(self, dae: Dae, outs: Sequence[str]) -> tuple[int, ca.Function] | None:
        """(index of the piston-velocity state, ``[f, h](x, z, u, p)`` of the outputs ``outs``)
        when the state derivatives depend non-linearly on the piston velocity (Coulomb or
        Stribeck friction) and ``df_velocity``; else None (a linear friction needs no
        describing function). The velocity state is the one state that dx_p/dt depends on."""
        xp = self.columns.get("x_p")
        if not self.df_velocity or xp not in dae.state_names:
            return None
        ix = dae.state_names.index(xp)
        dep = [j for j in range(dae.x.numel()) if ca.depends_on(dae.f[ix], dae.x[j])]
        if len(dep) != 1:
            return None
        iv = dep[0]
        v = dae.x[iv]
        if not ca.depends_on(ca.jacobian(dae.f, v), v) or (
                dae.z.numel() and ca.depends_on(dae.g, v)):
            return None
        h = ca.vertcat(*[dae.expr(o) for o in outs])
        return iv, ca.Function("fh", [dae.x, dae.z, dae.u, dae.p], [dae.f, h])

    @staticmethod
    def _pilot_alpha(fh: ca.Function, X0, Z0, U0, p0, a0: float, vel: float) -> float:
        """Start value of the pilot-amplitude factor: F(α a0) = vel solved by bisection
        (F, the first harmonic of the spool rate, grows monotonically with the amplitude);
        ``fh(x, z, u, p, a)``: :func:`_first_harmonic_function`."""
        def F(al: float) -> float:
            return float(fh(X0, Z0, U0, p0, al * a0)) - vel
        lo, hi = 1.0, 2.0
        if F(lo) >= 0:
            return 1.0
        while F(hi) < 0 and hi < 1e4:
            hi *= 2.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if F(mid) < 0 else (lo, mid)
        return 0.5 * (lo + hi)

    def _key(self, pt: FitPoint) -> tuple:
        return (pt.setup, None if pt.position is None else round(pt.position, 4))

    def _df_state(self, dae: Dae) -> tuple[int | None, float]:
        """Index of the spool state for the equivalent linearisation and the factor from the
        measured (normalised) spool amplitude to that state's unit."""
        name = f"{self.valve}.x_m"
        if self.df_spool and name in dae.state_names and "x_m" in self.columns:
            i = dae.state_names.index(name)
            d = ca.Function("d", [dae.x, dae.z, dae.u, dae.p],
                            [ca.jacobian(dae.expr(self.columns["x_m"]), dae.x[i])])
            g = float(d(dae.x_start(), dae.z_start(), dae.u_default(), dae.p_values))
            if g != 0.0:
                return i, 1.0 / g
        return None, 0.0

    # -- solving --
    def residuals(self, theta: np.ndarray, w: np.ndarray) -> np.ndarray:
        return np.ravel(np.array(self._values(theta, w, self._target0, self._data0)[0]))

    def solve(self, max_iter: int = 200, tol: float = 1e-8, verbose: bool = False,
              hessian: str = "exact", points: Sequence[FitPoint] | None = None,
              fixed: Mapping[str, float] | None = None,
              warm: Mapping[str, float] | None = None,
              correction: tuple[np.ndarray, np.ndarray] | None = None) -> FitResult:
        """Solve the NLP with Ipopt and return the :class:`FitResult`. Gradients and
        constraint Jacobians are exact (CasADi); ``hessian``: ``"exact"`` (CasADi) or
        ``"limited-memory"`` (Ipopt's L-BFGS).

        ``warm``: start values (SI) of fitted parameters, e.g. an earlier fit's optimum when
        the targets changed little (the trim and lifted variables are made consistent with
        them, as for ``fixed``); the bounds and the prior stay those of the fit's start.

        ``points``: fit other targets at the fit's own points (same run, output and
        frequency, e.g. defect-corrected gains); ``fixed``: fitted parameters held at these
        SI values (bounds lb = ub, which Ipopt takes out of the problem): the result is that
        of a fit of the others on the model with these values. Either reuses the solver of
        an earlier call (its construction, the exact Hessian of the Lagrangian, costs more
        than the solve). ``correction``: (D, θ_k), each point's model log gain corrected by
        D_i·(θ − θ_k) (:meth:`_correction`; the fit on the periodic orbits makes the corrected
        model's gains and their θ-derivatives those of the orbits at θ_k)."""
        n = len(self.names)
        target = self._target0 if points is None else self._targets(points)
        fixed = {self.dae.canonical(k): float(v) for k, v in (fixed or {}).items()}
        warm = {self.dae.canonical(k): float(v) for k, v in (warm or {}).items()}
        for what, given in (("fixed", fixed), ("warm", warm)):
            for k in given:
                if k not in self.names:
                    raise ValueError(f"{what}: '{k}' is not a fitted parameter of this fit")
        corrected = correction is not None
        key = (max_iter, tol, verbose, hessian, corrected)
        if key not in self._solvers:
            v = ca.vertcat(self._theta, self._w)
            prior = 0.5 * PRIOR_WEIGHT ** 2 * ca.sumsqr(self._theta - 1.0)
            nlp = {"x": v,
                   "p": (ca.vertcat(self._target, self._corr, self._data) if corrected
                         else ca.vertcat(self._target, self._data)),
                   "f": 0.5 * ca.sumsqr(self._r_corr if corrected else self._r) + prior,
                   "g": self._cons}
            opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False,
                    "ipopt.sb": "yes", "ipopt.max_iter": max_iter, "ipopt.tol": tol,
                    "ipopt.hessian_approximation": hessian}
            self._solvers[key] = ca.nlpsol("greybox", "ipopt", nlp, opts)
        solver = self._solvers[key]
        th0 = np.ones(n)
        lo, hi = self._lo.copy(), self._hi.copy()
        for k, name in enumerate(self.names):
            if name in warm:
                th0[k] = float(np.clip(self._theta_of(k, warm[name]), lo[k], hi[k]))
            if name in fixed:
                th0[k] = lo[k] = hi[k] = self._theta_of(k, fixed[name])
        w0 = self._consistent_w(th0, self._last_w if warm else None) if (fixed or warm) \
            else self._w0
        unseen = self._unseen(th0, w0, target, lo, hi) if (self.statics
                                                           and self.hold_unseen) else []
        for k in unseen:
            lo[k] = hi[k] = th0[k]
        lbx = np.concatenate([lo, np.full(w0.size, -np.inf)])
        ubx = np.concatenate([hi, np.full(w0.size, np.inf)])
        t0 = time.perf_counter()
        pv = np.concatenate([target, self._correction(correction), self._data0]) if corrected \
            else np.concatenate([target, self._data0])
        sol = solver(x0=np.concatenate([th0, w0]), p=pv, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
        seconds = time.perf_counter() - t0
        stats = solver.stats()
        x = np.ravel(np.array(sol["x"]))
        th, w = x[:n], x[n:]
        self._last_w = w
        return self._result(th, w, bool(stats.get("success")), str(stats.get("return_status")),
                            int(stats.get("iter_count", -1)), seconds, points, fixed,
                            unseen=[self.names[k] for k in unseen], correction=correction)

    def _unseen(self, th: np.ndarray, w: np.ndarray, target: np.ndarray, lo: np.ndarray,
                hi: np.ndarray) -> list[int]:
        """Indices of the free parameters (lo < hi) that no SIDF point depends on at (θ, w):
        the norm of their column of dr_SIDF/dθ below :data:`UNSEEN_TOL` (``hold_unseen``).
        None in a fit of rest values alone (no SIDF points: such a fit was asked for)."""
        rows = 2 * len(self.points)
        if rows == 0:
            return []
        norms = np.linalg.norm(self._sensitivity(th, w, target)[:rows], axis=0)
        return [k for k in range(len(self.names)) if lo[k] < hi[k] and norms[k] < UNSEEN_TOL]

    def _consistent_w(self, th: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        """The trim and lifted FRF variables that satisfy the constraints at ``th`` (Newton
        from ``near``, e.g. the last solve's values for a warm start, then from the start's):
        a held parameter away from its start would otherwise begin Ipopt from an infeasible
        point, where a fit built at that value begins feasible (and an infeasible start can
        end in a far worse optimum). The start's values when Newton fails from both."""
        if self._newton is None:
            self._newton = ca.rootfinder(
                "w_at", "newton",
                ca.Function("c", [self._w, self._theta, self._data], [self._cons]),
                {"abstol": 1e-10, "max_iter": 50, "error_on_fail": True})
        for w_start in ([] if near is None else [near]) + [self._w0]:
            try:
                w = np.ravel(np.array(self._newton(w_start, th, self._data0)))
            except RuntimeError:
                continue
            if np.all(np.isfinite(w)):
                return w
        return self._w0

    def at_start(self, uncertainty: bool = True) -> FitResult:
        """The result at the start parameters, without solving (the model's quasi-linear
        SIDF at the points: the trim and the lifted FRF variables of the start are the
        solution of the constraints there), reported as not converged. Without
        ``uncertainty`` the sensitivities are not formed (every standard deviation is
        reported infinite, the correlations NaN): the model's SIDF alone, for scoring."""
        return self._result(np.ones(len(self.names)), self._w0, False, "not solved (start)",
                            0, 0.0, uncertainty=uncertainty)

    def scaled(self, params: Mapping[str, float]) -> np.ndarray:
        """The NLP's scaled variables θ (1 at the start) of the fitted parameters ``params``
        (SI; those not given at their start), and :meth:`unscaled` the inverse."""
        return np.array([self._theta_of(k, float(params[n])) if n in params else 1.0
                         for k, n in enumerate(self.names)])

    def unscaled(self, theta: np.ndarray) -> dict[str, float]:
        return {n: float(self._value(k, float(t)))
                for k, (n, t) in enumerate(zip(self.names, theta, strict=True))}

    def theta_scales(self) -> np.ndarray:
        """∂p/∂θ of each fitted parameter (SI per unit of θ: its start, or an additive
        parameter's scale)."""
        return np.array([self._scale(k) for k in range(len(self.names))])

    def quasi_linear(self, params: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """The model's quasi-linear SIDF at the fit's points with the fitted parameters at
        ``params`` (SI; those not given at their start), the trim and lifted variables
        solved there (:meth:`_consistent_w`), and ∂log G/∂θ (complex, points × parameters,
        θ of :meth:`scaled`; the trim eliminated, :meth:`_sensitivity`); NaN where the trim
        and lifted variables cannot be made consistent."""
        th = self.scaled(params)
        w = self._consistent_w(th, self._last_w)
        _, c, g = (np.ravel(np.array(ca.DM(a))) for a in self._evaluate(th, w, self._target0))
        npt = len(self.points)
        if np.max(np.abs(c), initial=0.0) > 1e-6:
            return (np.full(npt, complex(math.nan, math.nan)),
                    np.full((npt, len(self.names)), complex(math.nan, math.nan)))
        sens = self._sensitivity(th, w, self._target0)[:2 * npt]
        wgt = self._target0[2:3 * npt:3][:, None]
        return g[0:2 * npt:2] + 1j * g[1:2 * npt:2], (sens[0::2] + 1j * sens[1::2]) / wgt

    def evaluate(self, params: Mapping[str, float], points: Sequence[FitPoint] | None = None,
                 correction: tuple[np.ndarray, np.ndarray] | None = None,
                 converged: bool = True, status: str = "evaluated", iterations: int = 0
                 ) -> FitResult:
        """The :class:`FitResult` at ``params`` (SI) without solving, against ``points`` with
        ``correction`` (:meth:`solve`), reported with the given status."""
        th = self.scaled(params)
        w = self._consistent_w(th, self._last_w)
        return self._result(th, w, converged, status, iterations, 0.0, points,
                            correction=correction)

    def with_profile(self, result: FitResult, points: Sequence[FitPoint] | None = None,
                     correction: tuple[np.ndarray, np.ndarray] | None = None,
                     k: float = PROFILE_SIGMAS) -> FitResult:
        """``result`` (the optimum of this fit against ``points`` with ``correction``, as
        :meth:`solve` takes them) with each finite standard deviation checked on the profile
        of the cost (Venzon & Moolgavkar 1988, *Appl. Stat.* 37:87): refits with the
        parameter held at θ̂ ± kσ rise in cost by Δ± ≈ ½k²s² where the cost is quadratic; on
        a flatter side (ρ = 2Δ/(k²s²) < 1) σ is widened to σ/√ρ, the quadratic through that
        profile point, and checked once more there. ``result.profile`` holds the final ρ of
        each side (at least 1 within the solver's tolerance once widened)."""
        warm = dict(result.params)
        base = self.solve(points=points, warm=warm, correction=correction)
        cost0 = min(base.cost, result.cost)
        unc = dict(result.uncertainty)
        profile: dict[str, tuple[float, float]] = {}
        for name in self.names:
            sd = unc.get(name, math.inf)
            if name in result.unseen or not (np.isfinite(sd) and sd > 0):
                continue
            for _ in range(2):
                rho = []
                for sign in (-1.0, 1.0):
                    held = self.solve(points=points, warm=warm, correction=correction,
                                      fixed={name: result.params[name] + sign * k * sd})
                    rho.append(2.0 * (held.cost - cost0) / (k * k * result.sigma2)
                               if held.converged else math.nan)
                profile[name] = (rho[0], rho[1])
                flattest = np.nanmin(rho) if np.isfinite(rho).any() else math.nan
                if not (flattest < 1.0):
                    break
                sd /= math.sqrt(max(flattest, 1e-6))
            unc[name] = sd
        for t_name, src in self.tied.items():
            unc[t_name] = unc.get(src, 0.0)
        return dataclasses.replace(result, uncertainty=unc, profile=profile)

    def merit(self, params: Mapping[str, float], gains: np.ndarray) -> float:
        """The NLP's objective at ``params`` (SI) with the model gains at the points given
        (e.g. the orbits' describing functions in place of the quasi-linear ones): ½Σ of the
        weighted log-complex residuals against the measured points and of the rest-value
        residuals (trim at ``params``), plus the prior; ∞ where a gain or the trim is
        missing."""
        th = self.scaled(params)
        w = self._consistent_w(th, self._last_w)
        r, c, _ = (np.ravel(np.array(ca.DM(a))) for a in self._evaluate(th, w, self._target0))
        npt = len(self.points)
        gains = np.asarray(gains, complex)
        if np.max(np.abs(c), initial=0.0) > 1e-6 or not np.all(np.isfinite(gains)):
            return math.inf
        e = np.log(gains / np.array([p.gain for p in self.points]))
        wgt = self._target0[2:3 * npt:3]
        return float(0.5 * np.sum((wgt * e.real) ** 2 + (wgt * e.imag) ** 2)
                     + 0.5 * np.sum(r[2 * npt:] ** 2)
                     + 0.5 * PRIOR_WEIGHT ** 2 * np.sum((th - 1.0) ** 2))

    def _sensitivity(self, th: np.ndarray, w: np.ndarray, target: np.ndarray,
                     correction: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """S = dr/dθ at (θ, w) with the trim and the lifted FRF eliminated by the implicit
        function theorem (dw/dθ = −c_w⁻¹ c_θ); of the corrected residuals with
        ``correction``."""
        n = len(self.names)
        corrected = correction is not None
        if corrected not in self._jacobians:
            v = ca.vertcat(self._theta, self._w)
            r = self._r_corr if corrected else self._r
            ins = [self._theta, self._w, self._target, *([self._corr] if corrected else []),
                   self._data]
            self._jacobians[corrected] = ca.Function(
                "fit_jac", ins, [ca.jacobian(r, v), ca.jacobian(self._cons, v)])
        extra = [self._correction(correction)] if corrected else []
        jr_dm, jc_dm = self._jacobians[corrected](th, w, target, *extra, self._data0)
        jr, jc = csc_matrix(jr_dm.sparse()), csc_matrix(jc_dm.sparse())
        cw, ct = jc[:, n:], jc[:, :n].toarray()
        dw = -np.asarray(spsolve(cw.tocsc(), ct)).reshape(-1, n) if cw.shape[1] else \
            np.zeros((0, n))
        return jr[:, :n].toarray() + jr[:, n:] @ dw

    def _theta_of(self, k: int, value: float) -> float:
        """The scaled variable of parameter ``k`` at the SI ``value`` (inverse of _value)."""
        n = self.names[k]
        if n in self.additive:
            return 1.0 + (value - self.start[n]) / self.additive[n][0]
        # a parameter that starts at zero (a clearance of 0 µm) keeps zero at every θ
        return value / self.start[n] if self.start[n] != 0.0 else 1.0

    def _result(self, th: np.ndarray, w: np.ndarray, converged: bool, status: str,
                iterations: int, seconds: float, points: Sequence[FitPoint] | None = None,
                fixed: Mapping[str, float] | None = None,
                uncertainty: bool = True, unseen: Sequence[str] = (),
                correction: tuple[np.ndarray, np.ndarray] | None = None) -> FitResult:
        n = len(self.names)
        points = list(self.points if points is None else points)
        fixed = dict(fixed or {})
        target = self._targets(points)
        r, c, g = (np.ravel(np.array(ca.DM(a)))
                   for a in self._evaluate(th, w, target, correction))
        # held parameters (``fixed``) are not fitted: no column, no uncertainty, not reported
        free = [k for k in range(n) if self.names[k] not in fixed]
        names = [self.names[k] for k in free]
        dof = max(r.size - len(free) + len(unseen), 1)
        sigma2 = float(np.sum(r ** 2) / dof)
        scale = np.array([self._scale(k) for k in free])
        if uncertainty:
            S = self._sensitivity(th, w, target, correction)[:, free]
            # a held unseen parameter was not fitted: a zero column, an infinite deviation
            S[:, [i for i, k in enumerate(names) if k in unseen]] = 0.0
            # residual rows: two per point (its run's series, at its frequency), then the
            # rest values (one series per step run)
            series = [pt.run for pt in points for _ in range(2)] + \
                [f"{self.statics[j].run} (rest)" for j, _ in self._static_rows]
            index = [pt.frequency_hz for pt in points for _ in range(2)] + \
                [0.0] * len(self._static_rows)
            unc_fit = fit_uncertainty(S, r, sigma2, series, index)
            std, corr, std_local = unc_fit.std, unc_fit.corr, unc_fit.local
        else:
            std, corr = np.full(len(free), np.inf), np.full((len(free), len(free)), np.nan)
            std_local = std
        g = np.ravel(g)
        npt = len(points)
        static_model = g[2 * npt:]
        gains = g[0:2 * npt:2] + 1j * g[1:2 * npt:2]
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
        at_bound = [self.names[k] for k in free
                    if min(th[k] - self._lo[k], self._hi[k] - th[k])
                    < 1e-4 * max(abs(th[k]), 1e-3)]
        values = {k: float(self._value(i, t)) for i, (k, t) in enumerate(zip(self.names, th,
                                                                           strict=True))}
        params = {k: values[k] for k in names}
        # a standard deviation is a magnitude: |scale| (an additive parameter's scale is
        # negative for a negative start, e.g. an overlap); an unidentifiable direction
        # (singular or indefinite information matrix) has an infinite one, never NaN
        unc, unc_local = ({k: float(sd * abs(s)) if np.isfinite(sd) else math.inf
                           for k, sd, s in zip(names, sds, scale, strict=True)}
                          for sds in (std, std_local))
        for t_name, src in self.tied.items():  # tied parameters take their source's value
            params[t_name], unc[t_name] = values[src], unc.get(src, 0.0)
            unc_local[t_name] = unc_local.get(src, 0.0)
        statics = {}
        for (j, col), val in zip(self._static_rows, static_model, strict=True):
            st = self.statics[j]
            statics.setdefault(st.run, {})[col] = {"measured": float(st.values[col]),
                                                   "model": float(val),
                                                   "sigma": float(st.sigma[col])}
        if np.max(np.abs(np.ravel(c)), initial=0.0) > 1e-6:
            converged = False
            status = f"{status} (trim constraints violated)"
        return FitResult(
            params=params,
            start={k: self.start[k] for k in names},
            uncertainty=unc, uncertainty_local=unc_local,
            correlation=corr, residuals=residuals, points=points,
            model_gain=gains, converged=converged, status=status, iterations=iterations,
            cost=float(0.5 * np.sum(r ** 2)), sigma2=sigma2, seconds=seconds,
            dae=self.dae.with_parameters(**fixed) if fixed else self.dae,
            at_bound=at_bound, statics=statics, unseen=list(unseen))

    # -- a plain residual function (for the least-squares baseline of the benchmark) --
    def reduced_residual(self):
        """r(θ) with the trim solved by Newton inside (a callable for scipy baselines)."""
        n = len(self.names)
        rf = ca.rootfinder("trim_w", "newton",
                           ca.Function("c", [self._w, self._theta, self._data], [self._cons]),
                           {"abstol": 1e-12, "max_iter": 50})
        rfun = ca.Function("r", [self._theta, self._w, self._target, self._data], [self._r])
        w0, target, data = self._w0, self._target0, self._data0

        def fun(th: np.ndarray) -> np.ndarray:
            w = np.ravel(np.array(rf(w0, th[:n], data)))
            return np.ravel(np.array(rfun(th[:n], w, target, data)))
        return fun


def fit_campaign(campaign: Campaign, dae: Dae, runs: Iterable[str] | None = None,
                 params: Sequence[str] = DEFAULT_PARAMETERS, f_max: float | None = None,
                 table: SidfTable | None = None, **kw) -> FitResult:
    """SIDF estimation, point selection and the grey-box fit in one call."""
    pts = fit_points(campaign, table, runs, f_max=f_max)
    return GreyBoxFit(dae, pts, params, **kw).solve()

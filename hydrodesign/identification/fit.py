"""Grey-box identification: physical parameters fitted to SIDF data (PHYSICS.md §5).

The procedure of the thesis (PHYSICS.md §5, seed Chapter 3 as read there): fit the linear
dynamics of the reduced, physically structured model in the frequency domain. Here:

- the model is any hydrodesign DAE (by default the nominal model of ``rig_model``: reduced
  three-stage valve, actuator, constant supply); the fitted quantities are some of its physical
  parameters θ (valve pilot frequencies and damping, main-loop gain, port width; bulk modulus,
  moving mass, viscous friction, bearing leakage), each scaled by its start value, with bounds
  (:mod:`.parameter_scaling`; ``additive`` for parameters that may be zero or change sign,
  ``tied`` for parameters that follow a fitted one);
- the points it is fitted to (:mod:`.points`): the SIDF of every admitted run segment, and the
  rest values of the step runs (:class:`~.points.StaticPoint`);
- for every operating point the steady state x₀(θ) is part of the NLP, so the trim moves with
  θ exactly (:mod:`.trim_constraints`), and the model FRF at every point, from the equivalent
  (describing-function) linearisation at the measured amplitudes, is lifted into the NLP as
  variables with its linear system as constraints (:mod:`.lifted_frf`, :mod:`.describing`);
- the NLP (:mod:`.greybox_nlp`): log-complex residuals weighted by the SIDF's noise, the rest
  values' residuals, a weak pull to the start, solved by Ipopt with exact derivatives; a run
  that does not reach Ipopt's "Solve_Succeeded" is reported (``FitResult.converged``,
  ``status``), never hidden;
- the result and its uncertainty (:mod:`.fit_result`, :mod:`.uncertainty`), optionally checked
  on the profile of the cost (:mod:`.cost_profile`).

The rest values carry the valve's null leakage (radial clearance, under/overlap) and the
bearing leakage; they pin only combinations of them, so a parameter that no SIDF point depends
on is held at its start rather than moved along that valley (:class:`GreyBoxFit`
``hold_unseen``).

:class:`GreyBoxFit` is the fit: it builds its NLP once and solves it from its start, from other
starts of its restartable parameters (:meth:`~GreyBoxFit.restart`), against other targets at
its points, with parameters held, or with a first-order correction of the model gains (the fit
on the periodic orbits, :mod:`.orbit_fit`).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence

import casadi as ca
import numpy as np

from hydrodesign.core.system import Dae

from .cost_profile import PROFILE_SIGMAS, with_profile
from .data import Campaign
from .fit_result import FitResult, RunResidual, result_at
from .greybox_nlp import PRIOR_WEIGHT, GreyBoxNlp
from .lifted_frf import Linearisation
from .parameter_scaling import ParameterScaling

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
from .rig import COLUMNS
from .sidf import SidfTable

__all__ = ["DEFAULT_PARAMETERS", "PRIOR_WEIGHT", "PROFILE_SIGMAS", "UNSEEN_TOL", "FitPoint",
           "FitResult", "GreyBoxFit", "RunResidual", "StaticPoint", "fit_campaign",
           "fit_points", "static_points"]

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
    ``df_spool`` does for the port flows, and ``df_velocity`` for a non-linear friction
    (:mod:`.lifted_frf`; together with ``valve``, the valve's component name, they are the
    fit's :class:`~.lifted_frf.Linearisation`, ``linearisation``). ``df_centre``: where the spool's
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
        self._scaling = ParameterScaling(dae, params, start, bounds, additive, tied, restart)
        if df_centre not in ("trim", "measured"):
            raise ValueError(f"df_centre: 'trim' or 'measured', not {df_centre!r}")
        self.linearisation = Linearisation(valve, df_spool, df_pilot, df_centre, df_velocity)
        self.eps_floor = eps_floor
        self.statics = list(statics)
        self.hold_unseen = hold_unseen
        self._nlp = GreyBoxNlp(dae, self.points, self.statics, self.columns, self._scaling,
                               self.linearisation, eps_floor)
        #: the trim and lifted variables at the last solve's optimum (``solve`` ``warm``)
        self._last_w: np.ndarray | None = None

    # the fitted parameters, their starts and bounds (:class:`~.parameter_scaling.
    # ParameterScaling`): a restart changes the starts in place
    @property
    def names(self) -> list[str]:
        return self._scaling.names

    @property
    def start(self) -> dict[str, float]:
        return self._scaling.start

    @property
    def bounds(self) -> tuple[float, float]:
        return self._scaling.bounds

    @property
    def additive(self) -> dict[str, tuple[float, ...]]:
        return self._scaling.additive

    @property
    def tied(self) -> dict[str, str]:
        return self._scaling.tied

    @property
    def restartable(self) -> list[str]:
        return self._scaling.restartable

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
        self._scaling.set_bounds()
        self._nlp.start_values()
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

    def no_correction(self) -> tuple[np.ndarray, np.ndarray]:
        """The correction (D, θ_k) that changes nothing (D = 0): :meth:`solve` with it is the
        plain fit, solved in the corrected NLP (the fit on the periodic orbits starts from
        that optimum and then needs only the one NLP, whose construction dominates on an
        actuator stage)."""
        return np.zeros((len(self.points), len(self.names)), complex), np.ones(len(self.names))

    # -- solving --
    def residuals(self, theta: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The NLP's residuals at (θ, w) against the fit's own points."""
        return np.ravel(np.array(self._nlp.evaluate(theta, w, self._nlp.target0)[0]))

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
        D_i·(θ − θ_k) (:meth:`~.greybox_nlp.GreyBoxNlp.correction`; the fit on the periodic
        orbits makes the corrected model's gains and their θ-derivatives those of the orbits
        at θ_k)."""
        n, nlp = len(self.names), self._nlp
        target = nlp.target0 if points is None else nlp.targets(points)
        fixed = {self.dae.canonical(k): float(v) for k, v in (fixed or {}).items()}
        warm = {self.dae.canonical(k): float(v) for k, v in (warm or {}).items()}
        for what, given in (("fixed", fixed), ("warm", warm)):
            for k in given:
                if k not in self.names:
                    raise ValueError(f"{what}: '{k}' is not a fitted parameter of this fit")
        solver = nlp.solver(max_iter, tol, verbose, hessian, correction is not None)
        th0, lo, hi = self._start_and_bounds(fixed, warm)
        w0 = nlp.consistent_w(th0, self._last_w if warm else None) if (fixed or warm) \
            else nlp.w0
        unseen = self._unseen(th0, w0, target, lo, hi) if (self.statics
                                                           and self.hold_unseen) else []
        for k in unseen:
            lo[k] = hi[k] = th0[k]
        lbx = np.concatenate([lo, np.full(w0.size, -np.inf)])
        ubx = np.concatenate([hi, np.full(w0.size, np.inf)])
        t0 = time.perf_counter()
        pv = nlp.parameters(target, correction)
        sol = solver(x0=np.concatenate([th0, w0]), p=pv, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
        seconds = time.perf_counter() - t0
        stats = solver.stats()
        x = np.ravel(np.array(sol["x"]))
        th, w = x[:n], x[n:]
        self._last_w = w
        return result_at(nlp, th, w, bool(stats.get("success")),
                         str(stats.get("return_status")), int(stats.get("iter_count", -1)),
                         seconds, points, fixed, unseen=[self.names[k] for k in unseen],
                         correction=correction)

    def _start_and_bounds(self, fixed: Mapping[str, float], warm: Mapping[str, float]
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(θ₀, lower, upper) of a solve: 1 (the start) or the ``warm`` value clipped to the
        bounds; a ``fixed`` parameter with both bounds at its value."""
        scaling = self._scaling
        th0 = np.ones(len(self.names))
        lo, hi = scaling.lo.copy(), scaling.hi.copy()
        for k, name in enumerate(self.names):
            if name in warm:
                th0[k] = float(np.clip(scaling.theta_of(k, warm[name]), lo[k], hi[k]))
            if name in fixed:
                th0[k] = lo[k] = hi[k] = scaling.theta_of(k, fixed[name])
        return th0, lo, hi

    def _unseen(self, th: np.ndarray, w: np.ndarray, target: np.ndarray, lo: np.ndarray,
                hi: np.ndarray) -> list[int]:
        """Indices of the free parameters (lo < hi) that no SIDF point depends on at (θ, w):
        the norm of their column of dr_SIDF/dθ below :data:`UNSEEN_TOL` (``hold_unseen``).
        None in a fit of rest values alone (no SIDF points: such a fit was asked for)."""
        rows = 2 * len(self.points)
        if rows == 0:
            return []
        norms = np.linalg.norm(self._nlp.sensitivity(th, w, target)[:rows], axis=0)
        return [k for k in range(len(self.names)) if lo[k] < hi[k] and norms[k] < UNSEEN_TOL]

    # -- evaluating --
    def at_start(self, uncertainty: bool = True) -> FitResult:
        """The result at the start parameters, without solving (the model's quasi-linear
        SIDF at the points: the trim and the lifted FRF variables of the start are the
        solution of the constraints there), reported as not converged. Without
        ``uncertainty`` the sensitivities are not formed (every standard deviation is
        reported infinite, the correlations NaN): the model's SIDF alone, for scoring."""
        return result_at(self._nlp, np.ones(len(self.names)), self._nlp.w0, False,
                         "not solved (start)", 0, 0.0, uncertainty=uncertainty)

    def scaled(self, params: Mapping[str, float]) -> np.ndarray:
        """The NLP's scaled variables θ (1 at the start) of the fitted parameters ``params``
        (SI; those not given at their start), and :meth:`unscaled` the inverse."""
        return self._scaling.scaled(params)

    def unscaled(self, theta: np.ndarray) -> dict[str, float]:
        return self._scaling.unscaled(theta)

    def theta_scales(self) -> np.ndarray:
        """∂p/∂θ of each fitted parameter (SI per unit of θ: its start, or an additive
        parameter's scale)."""
        return np.array([self._scaling.scale(k) for k in range(len(self.names))])

    def quasi_linear(self, params: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """The model's quasi-linear SIDF at the fit's points with the fitted parameters at
        ``params`` (SI; those not given at their start), the trim and lifted variables
        solved there (:meth:`~.greybox_nlp.GreyBoxNlp.consistent_w`), and ∂log G/∂θ
        (complex, points × parameters, θ of :meth:`scaled`; the trim eliminated,
        :meth:`~.greybox_nlp.GreyBoxNlp.sensitivity`); NaN where the trim and lifted
        variables cannot be made consistent."""
        nlp = self._nlp
        th = self.scaled(params)
        w = nlp.consistent_w(th, self._last_w)
        _, c, g = (np.ravel(np.array(ca.DM(a))) for a in nlp.evaluate(th, w, nlp.target0))
        npt = len(self.points)
        if np.max(np.abs(c), initial=0.0) > 1e-6:
            return (np.full(npt, complex(math.nan, math.nan)),
                    np.full((npt, len(self.names)), complex(math.nan, math.nan)))
        sens = nlp.sensitivity(th, w, nlp.target0)[:2 * npt]
        wgt = nlp.target0[2:3 * npt:3][:, None]
        return g[0:2 * npt:2] + 1j * g[1:2 * npt:2], (sens[0::2] + 1j * sens[1::2]) / wgt

    def evaluate(self, params: Mapping[str, float], points: Sequence[FitPoint] | None = None,
                 correction: tuple[np.ndarray, np.ndarray] | None = None,
                 converged: bool = True, status: str = "evaluated", iterations: int = 0
                 ) -> FitResult:
        """The :class:`FitResult` at ``params`` (SI) without solving, against ``points`` with
        ``correction`` (:meth:`solve`), reported with the given status."""
        th = self.scaled(params)
        w = self._nlp.consistent_w(th, self._last_w)
        return result_at(self._nlp, th, w, converged, status, iterations, 0.0, points,
                         correction=correction)

    def with_profile(self, result: FitResult, points: Sequence[FitPoint] | None = None,
                     correction: tuple[np.ndarray, np.ndarray] | None = None,
                     k: float = PROFILE_SIGMAS) -> FitResult:
        """``result`` (the optimum of this fit against ``points`` with ``correction``, as
        :meth:`solve` takes them) with each finite standard deviation checked on the profile
        of the cost (:func:`~.cost_profile.with_profile`: refits with the parameter held at
        θ̂ ± kσ; σ widened where the cost is flatter than the quadratic)."""
        solve = functools.partial(self.solve, points=points, correction=correction)
        return with_profile(result, solve, self.names, self.tied, k)

    def merit(self, params: Mapping[str, float], gains: np.ndarray) -> float:
        """The NLP's objective at ``params`` (SI) with the model gains at the points given
        (e.g. the orbits' describing functions in place of the quasi-linear ones): ½Σ of the
        weighted log-complex residuals against the measured points and of the rest-value
        residuals (trim at ``params``), plus the prior; ∞ where a gain or the trim is
        missing."""
        nlp = self._nlp
        th = self.scaled(params)
        w = nlp.consistent_w(th, self._last_w)
        r, c, _ = (np.ravel(np.array(ca.DM(a))) for a in nlp.evaluate(th, w, nlp.target0))
        npt = len(self.points)
        gains = np.asarray(gains, complex)
        if np.max(np.abs(c), initial=0.0) > 1e-6 or not np.all(np.isfinite(gains)):
            return math.inf
        e = np.log(gains / np.array([p.gain for p in self.points]))
        wgt = nlp.target0[2:3 * npt:3]
        return float(0.5 * np.sum((wgt * e.real) ** 2 + (wgt * e.imag) ** 2)
                     + 0.5 * np.sum(r[2 * npt:] ** 2)
                     + 0.5 * PRIOR_WEIGHT ** 2 * np.sum((th - 1.0) ** 2))

    def reduced_residual(self) -> Callable[[np.ndarray], np.ndarray]:
        """r(θ) with the trim solved by Newton inside (a callable for scipy baselines)."""
        return self._nlp.reduced_residual()


def fit_campaign(campaign: Campaign, dae: Dae, runs: Iterable[str] | None = None,
                 params: Sequence[str] = DEFAULT_PARAMETERS, f_max: float | None = None,
                 table: SidfTable | None = None, **kw) -> FitResult:
    """SIDF estimation, point selection and the grey-box fit in one call."""
    pts = fit_points(campaign, table, runs, f_max=f_max)
    return GreyBoxFit(dae, pts, params, **kw).solve()

"""The grey-box fit's NLP (PHYSICS.md §5): variables, residuals, constraints and its solver.

The variables are the scaled parameters θ (:mod:`.parameter_scaling`), the trim unknowns of
every operating point (:mod:`.trim_constraints`) and the lifted FRF of every point
(:mod:`.lifted_frf`), whose defining equations are the equality constraints c = 0. The
residuals:

- per SIDF point, the log-complex error log(G_model/G_meas) = ln|ratio| + j·arg(ratio), i.e.
  magnitude in nepers (1 Np = 8.69 dB) and phase in radians weighed alike (1 rad ↔ 1 Np),
  with arg by atan2 of the ratio (no phase unwrapping needed while the error is below 180°),
  each divided by the SIDF's relative noise ε (module ``sidf``), floored at ``eps_floor``;
- per rest value (:class:`~.points.StaticPoint`: the chamber pressures and the holding
  command before the first step of a step run), (trim value − measured)/σ at its position.

Ipopt solves min ½Σr² + ½λ²Σ(θ − 1)² s.t. c = 0 and the bounds on θ, with exact gradients and
Hessian from CasADi. The second term, λ = :data:`PRIOR_WEIGHT`, is a weak pull to the start:
a direction the data do not see (e.g. the actuator parameters when every actuator point is too
distorted to be used) stays at its start instead of drifting to the centre of its box, where
an interior-point method ends on a flat cost (seen: E, M, b, C_lb and the port width all at
2.125 = (¼ + 4)/2 × start). Its curvature λ² = 10⁻⁶ is six orders below one noise-normalised
residual's: it moves an identified parameter by about λ²(θ − 1)σ_θ² (σ_θ its relative
standard deviation; 5·10⁻⁹ for σ_θ = 10 % and a start 50 % off), far below σ_θ; it is not part
of the reported cost or of the uncertainty. It is weak: Ipopt stops once its gradient is below
the tolerance, so a flat direction ends near the start, not on it (a stronger λ = 10⁻² makes a
multimodal valve fit fail).

The measured points are NLP parameters (per point 1/G_meas and its weight), and so are the
start-dependent numbers (the restartable starts, the row scales): one NLP, built once, serves
fits to other targets at the same points, with parameters held, and from other starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import casadi as ca
import numpy as np
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import spsolve

from hydrodesign.core.system import Dae

from .describing import _first_harmonic_function, _linear_blocks
from .lifted_frf import (
    LiftedStart,
    Linearisation,
    lifted_frf,
    measured_harmonics,
    pilot_flow,
    point_describing,
    spool_state,
    velocity_describing,
)
from .parameter_scaling import ParameterScaling
from .points import FitPoint, StaticPoint
from .trim_constraints import TrimGroup, point_key, trim_group, trim_start

#: weight λ of the pull to the start values in the NLP objective (module docstring)
PRIOR_WEIGHT = 1e-3


class GreyBoxNlp:
    """The symbolic NLP of a fit of ``scaling``'s parameters of ``dae`` to ``points`` and
    ``statics`` (campaign columns mapped to model quantities by ``columns``, the model
    linearised as ``how`` says), built once, with its numbers at the current start
    (``w0``, ``data0``: :meth:`start_values`) and its Ipopt solvers (:meth:`solver`)."""

    def __init__(self, dae: Dae, points: Sequence[FitPoint], statics: Sequence[StaticPoint],
                 columns: Mapping[str, str], scaling: ParameterScaling, how: Linearisation,
                 eps_floor: float):
        self.dae = dae
        self.points = list(points)
        self.statics = list(statics)
        self.columns = columns
        self.scaling = scaling
        self.how = how
        self.eps_floor = eps_floor
        self._build()

    # -- construction --
    def _build(self) -> None:
        """The symbolic NLP (once): residuals, trim and lifted-FRF constraints in θ, the
        trim unknowns and lifted variables, with the start-dependent numbers (starts of
        the restartable parameters, row scales) as data symbols; then their values at the
        start (:meth:`start_values`)."""
        n = len(self.scaling.names)
        theta = ca.SX.sym("theta", n)
        self.start_vec = self.scaling.start_symbols()
        p = self.scaling.p_of(theta)
        self.p_fun = ca.Function("p", [theta, self.start_vec], [p])
        self.groups: list[TrimGroup] = []
        keys = list(dict.fromkeys([point_key(pt) for pt in self.points]
                                  + [("actuator", round(st.position, 4))
                                     for st in self.statics]))
        self._lifted: list[ca.SX] = []
        self._lcons: list[ca.SX] = []
        #: per group, what the start values of its lifted variables need (one
        #: :class:`~.lifted_frf.LiftedStart` per lifted FRF point, in ``_lifted``'s order)
        self.lifted_start: list[list[LiftedStart]] = []
        self._row_syms: list[ca.SX] = []
        self._g_re: list[ca.SX] = [ca.SX(0)] * len(self.points)
        self._g_im: list[ca.SX] = [ca.SX(0)] * len(self.points)
        self._static_r: list[ca.SX] = []
        #: (static index, column) of each rest-value residual
        self.static_rows: list[tuple[int, str]] = []
        self._static_expr: list[ca.SX] = []
        for key in keys:
            grp = trim_group(self.dae, key, f"{key[0]}_{len(self.groups)}", self.points,
                             self.columns, self.how.valve, theta, p, self.start_vec)
            self.groups.append(grp)
            self._row_syms.append(grp.rows)
            starts_here: list[LiftedStart] = []
            self.lifted_start.append(starts_here)
            self._rest_values(grp, p)
            self._lift(grp, p, starts_here)
        self._residuals(theta)
        self._functions(theta)
        self.start_values()

    def _rest_values(self, grp: TrimGroup, p: ca.SX) -> None:
        """The rest-value residuals (trim value − measured)/σ of the statics at ``grp``."""
        dae = grp.dae
        for j, st in enumerate(self.statics):
            if ("actuator", round(st.position, 4)) != grp.key:
                continue
            for col, val in st.values.items():
                e = ca.substitute(dae.expr(self.columns[col]),
                                  ca.vertcat(dae.x, dae.z, dae.u, dae.p),
                                  ca.vertcat(grp.x_expr, grp.z_expr, grp.u_expr, p))
                self._static_r.append((e - val) / st.sigma[col])
                self._static_expr.append(e)
                self.static_rows.append((j, col))

    def _lift(self, grp: TrimGroup, p: ca.SX, starts_here: list[LiftedStart]) -> None:
        """The lifted FRF variables and constraints of the points at ``grp`` and their
        model gains; points of one frequency and describing function share them."""
        idx = [i for i, pt in enumerate(self.points) if point_key(pt) == grp.key]
        if not idx:
            return
        dae, cols, how = grp.dae, self.columns, self.how
        outs = list(dict.fromkeys(cols[self.points[i].output] for i in idx))
        iu = dae.kind_of(cols["u"])[1]
        A, B, C, D = _linear_blocks(dae, outs, iu)
        lin = ca.Function("lin", [dae.x, dae.z, dae.u, dae.p], [A, B, C, D])
        sx = dae.x_nominal()
        im, xscale = spool_state(dae, cols, how)
        pilot = pilot_flow(dae, self.dae, outs, cols, how)
        # the pilot first harmonic as one numeric function (start values by bisection)
        pilot_fh = _first_harmonic_function(pilot[1], pilot[0]) if pilot else None
        velocity = velocity_describing(dae, outs, cols, how)
        cache: dict[tuple, tuple[ca.SX, ca.SX]] = {}
        for i in idx:
            pt = self.points[i]
            amp, centre, v_amp, vdf = point_describing(pt, im, xscale, velocity, dae, cols,
                                                       how)
            ck = (pt.frequency_hz, round(amp, 12), round(pt.spool_amplitude, 12),
                  tuple(sorted(centre.items())), round(v_amp, 12))
            if ck not in cache:
                co = measured_harmonics(dae, pt, xscale, cols) if centre else []
                frf = lifted_frf(lin, grp.x_expr, grp.z_expr, grp.u_expr, p,
                                 2 * math.pi * pt.frequency_hz, centre, im, amp, co, vdf, sx,
                                 pilot, pilot_fh, pt.spool_amplitude, len(self._lifted))
                self._lifted += frf.variables
                self._lcons += frf.constraints
                self._row_syms.append(frf.rows)
                starts_here.append(frf.start)
                cache[ck] = frf.gain
            gr, gi = cache[ck]
            k = outs.index(cols[pt.output])
            self._g_re[i], self._g_im[i] = gr[k], gi[k]

    def _residuals(self, theta: ca.SX) -> None:
        """The residuals in the target symbols (per point 1/G_meas as (re, im) and the weight
        1/max(ε, floor)) and, for the corrected NLP, each point's log gain shifted by
        D_i (θ − θ_k) (:meth:`correction`)."""
        n, npt = len(self.scaling.names), len(self.points)
        target = ca.SX.sym("target", 3 * npt)
        # the correction's shift enters a second NLP built beside the plain one (the fit on
        # the periodic orbits, module orbit_fit); the plain NLP keeps its own sparsity
        # pattern, since another pattern changes Ipopt's path, and a multi-modal fit its optimum
        lin = ca.SX.sym("lin", 2 * npt, n)
        theta_k = ca.SX.sym("theta_k", n)
        shift = lin @ (theta - theta_k) if npt else ca.SX(0, 1)
        resid: list[ca.SX] = []
        shifted: list[ca.SX] = []
        for i in range(npt):
            a, b, wgt = target[3 * i], target[3 * i + 1], target[3 * i + 2]
            rr = self._g_re[i] * a - self._g_im[i] * b  # Re(G_model / G_meas)
            ri = self._g_im[i] * a + self._g_re[i] * b  # Im(G_model / G_meas)
            resid += [0.5 * ca.log(rr ** 2 + ri ** 2) * wgt, ca.atan2(ri, rr) * wgt]
            shifted += [shift[2 * i] * wgt, shift[2 * i + 1] * wgt]
        resid += self._static_r
        shifted += [ca.SX(0)] * len(self._static_r)
        self.target = target
        self.corr = ca.vertcat(ca.vec(lin), theta_k)
        self.target0 = self.targets(self.points)
        self._resid, self._shifted = resid, shifted

    def _functions(self, theta: ca.SX) -> None:
        """The NLP's vectors (θ, w, data, r, c, gains) and their numeric functions."""
        self._solvers: dict[tuple, ca.Function] = {}
        self._newton: ca.Function | None = None
        self.theta = theta
        self.w = ca.vertcat(*[g.w for g in self.groups], *self._lifted)
        #: the NLP's start-dependent data: the restartable starts, then the row scales
        self.data = ca.vertcat(self.start_vec, *self._row_syms)
        self.r = ca.vertcat(*self._resid)
        self.cons = ca.vertcat(*[g.cons for g in self.groups], *self._lcons)
        self.gain = ca.vertcat(*[ca.vertcat(a, b)
                                 for a, b in zip(self._g_re, self._g_im, strict=True)],
                               *self._static_expr)
        self.r_corr = self.r + ca.vertcat(*self._shifted) if self._shifted else self.r
        # the actuator's NLP as one graph, its repeated subexpressions shared: the points of
        # a trim repeat the model's Jacobian blocks in their equivalent linearisations
        # (example_c's actuator stage: 317k nodes in the constraints, 132k shared). The same
        # values to the last bit, but other rounding in the Hessian; the valve-only NLPs are
        # left unshared, since a pilot-limit fit from a start 5.5x off follows its Ipopt path
        # to rounding: shared, it agrees for 27 iterations, then parts and does not converge
        # in 400 where the unshared one converges in 57 (test_identify's pilot-limit test)
        if any(pt.setup != "valve" for pt in self.points) or self.statics:
            self.r, self.cons, self.gain, self.r_corr = ca.cse(
                [self.r, self.cons, self.gain, self.r_corr])
        self._values = ca.Function("fit", [theta, self.w, self.target, self.data],
                                   [self.r, self.cons, self.gain])
        self._values_corr = ca.Function(
            "fit_corrected", [theta, self.w, self.target, self.corr, self.data],
            [self.r_corr, self.cons, self.gain])
        #: dr/d(θ, w) and dc/d(θ, w) for the uncertainty (plain and corrected), built when
        #: first needed (a fit only evaluated at its start needs none)
        self._jacobians: dict[bool, ca.Function] = {}

    def start_values(self) -> None:
        """The numbers of the current start: the trim unknowns and lifted variables there
        (``w0``: trim of each group; pilot amplitude factor by bisection; lifted FRF by a
        dense solve of its real 2n system) and the NLP data (``data0``: restartable starts,
        row scales of the trim residuals and of the lifted systems)."""
        n = len(self.scaling.names)
        start_vec = self.scaling.start_vector()
        p_start = np.array(self.p_fun(np.ones(n), start_vec)).ravel()
        # in the order of _build: the groups' trim unknowns, then the lifted variables;
        # the data: the starts, then per group its trim rows followed by its lifted rows
        w_groups, lifted0, rows = [], [], []
        for grp, entries in zip(self.groups, self.lifted_start, strict=True):
            w0, row = trim_start(grp, self.columns, p_start, start_vec, n)
            w_groups.append(w0)
            rows.append(row)
            X0, Z0, U0 = (np.array(v) for v in grp.w_num(w0, np.ones(n), start_vec))
            for entry in entries:
                vals, row_v = entry.start(X0, Z0, U0, p_start)
                lifted0 += vals
                rows.append(row_v)
        self.w0 = np.concatenate(w_groups + lifted0)
        self.data0 = np.concatenate([start_vec, *rows])

    # -- numbers --
    def targets(self, points: Sequence[FitPoint]) -> np.ndarray:
        """The NLP's target parameters of ``points`` (see :meth:`_residuals`): they must be
        the fit's own points (run, output, frequency) with other gains or noise."""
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

    def correction(self, correction: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The corrected NLP's parameters of ``correction`` (D, θ_k): each point's model log
        gain plus D_i (θ − θ_k), D complex (points × fitted parameters)."""
        n, npt = len(self.scaling.names), len(self.points)
        d, theta_k = np.asarray(correction[0], complex), np.asarray(correction[1], float)
        if d.shape != (npt, n) or theta_k.shape != (n,):
            raise ValueError(f"correction: D must be {npt} x {n} and θ_k {n}, not "
                             f"{d.shape} and {theta_k.shape}")
        lin = np.zeros((2 * npt, n))
        lin[0::2], lin[1::2] = d.real, d.imag
        return np.concatenate([lin.ravel(order="F"), theta_k])

    def parameters(self, target: np.ndarray,
                   correction: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
        """The NLP parameter vector of :meth:`solver`: target, correction (if any), data."""
        if correction is None:
            return np.concatenate([target, self.data0])
        return np.concatenate([target, self.correction(correction), self.data0])

    def evaluate(self, th: np.ndarray, w: np.ndarray, target: np.ndarray,
                 correction: tuple[np.ndarray, np.ndarray] | None = None):
        """(r, c, gains) of the plain NLP, or of the corrected one with ``correction``."""
        if correction is None:
            return self._values(th, w, target, self.data0)
        return self._values_corr(th, w, target, self.correction(correction), self.data0)

    def sensitivity(self, th: np.ndarray, w: np.ndarray, target: np.ndarray,
                    correction: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """S = dr/dθ at (θ, w) with the trim and the lifted FRF eliminated by the implicit
        function theorem (dw/dθ = −c_w⁻¹ c_θ); of the corrected residuals with
        ``correction``."""
        n = len(self.scaling.names)
        corrected = correction is not None
        if corrected not in self._jacobians:
            v = ca.vertcat(self.theta, self.w)
            r = self.r_corr if corrected else self.r
            ins = [self.theta, self.w, self.target, *([self.corr] if corrected else []),
                   self.data]
            self._jacobians[corrected] = ca.Function(
                "fit_jac", ins, [ca.jacobian(r, v), ca.jacobian(self.cons, v)])
        extra = [self.correction(correction)] if corrected else []
        jr_dm, jc_dm = self._jacobians[corrected](th, w, target, *extra, self.data0)
        jr, jc = csc_matrix(jr_dm.sparse()), csc_matrix(jc_dm.sparse())
        cw, ct = jc[:, n:], jc[:, :n].toarray()
        dw = -np.asarray(spsolve(cw.tocsc(), ct)).reshape(-1, n) if cw.shape[1] else \
            np.zeros((0, n))
        return jr[:, :n].toarray() + jr[:, n:] @ dw

    def consistent_w(self, th: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        """The trim and lifted FRF variables that satisfy the constraints at ``th`` (Newton
        from ``near``, e.g. the last solve's values for a warm start, then from the start's):
        a held parameter away from its start would otherwise begin Ipopt from an infeasible
        point, where a fit built at that value begins feasible (and an infeasible start can
        end in a far worse optimum). The start's values when Newton fails from both."""
        if self._newton is None:
            self._newton = ca.rootfinder(
                "w_at", "newton",
                ca.Function("c", [self.w, self.theta, self.data], [self.cons]),
                {"abstol": 1e-10, "max_iter": 50, "error_on_fail": True})
        for w_start in ([] if near is None else [near]) + [self.w0]:
            try:
                w = np.ravel(np.array(self._newton(w_start, th, self.data0)))
            except RuntimeError:
                continue
            if np.all(np.isfinite(w)):
                return w
        return self.w0

    def solver(self, max_iter: int, tol: float, verbose: bool, hessian: str,
               corrected: bool) -> ca.Function:
        """Ipopt on the NLP (of the corrected residuals if ``corrected``) with exact gradients
        and constraint Jacobians; ``hessian``: ``"exact"`` (CasADi) or ``"limited-memory"``
        (Ipopt's L-BFGS). Built once per option set: its construction, the exact Hessian of
        the Lagrangian, costs more than a solve."""
        key = (max_iter, tol, verbose, hessian, corrected)
        if key not in self._solvers:
            v = ca.vertcat(self.theta, self.w)
            prior = 0.5 * PRIOR_WEIGHT ** 2 * ca.sumsqr(self.theta - 1.0)
            nlp = {"x": v,
                   "p": (ca.vertcat(self.target, self.corr, self.data) if corrected
                         else ca.vertcat(self.target, self.data)),
                   "f": 0.5 * ca.sumsqr(self.r_corr if corrected else self.r) + prior,
                   "g": self.cons}
            opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False,
                    "ipopt.sb": "yes", "ipopt.max_iter": max_iter, "ipopt.tol": tol,
                    "ipopt.hessian_approximation": hessian}
            self._solvers[key] = ca.nlpsol("greybox", "ipopt", nlp, opts)
        return self._solvers[key]

    def reduced_residual(self) -> Callable[[np.ndarray], np.ndarray]:
        """r(θ) with the trim solved by Newton inside (a callable for scipy baselines)."""
        n = len(self.scaling.names)
        rf = ca.rootfinder("trim_w", "newton",
                           ca.Function("c", [self.w, self.theta, self.data], [self.cons]),
                           {"abstol": 1e-12, "max_iter": 50})
        rfun = ca.Function("r", [self.theta, self.w, self.target, self.data], [self.r])
        w0, target, data = self.w0, self.target0, self.data0

        def fun(th: np.ndarray) -> np.ndarray:
            w = np.ravel(np.array(rf(w0, th[:n], data)))
            return np.ravel(np.array(rfun(th[:n], w, target, data)))
        return fun

"""The cushion design NLP: geometry that minimises the peak deceleration over all scenarios.

PHYSICS.md §7. The ideal stop from v₀ to v_f over the cushion length s_c has the constant
deceleration a* = (v₀² − v_f²)/(2 s_c), v(ξ) = √(v₀² − 2a*ξ) (for v_f = 0: v₀√(1 − ξ/s_c));
for a turbulent drain at constant pressure the open area follows A(ξ) ∝ v(ξ). Compressibility
of the trapped volume delays the pressure rise at entry, so the practical optimum has a
bounded-jerk entry (a finite pressure rise time), which the NLP finds by itself.

NLP (CasADi Opti + Ipopt), all scenarios at once, on the design model's ODE
(:func:`~hydrodesign.cushion.model.design_system`: actuator, cushion, the saturated valve as
orifices). Default (:meth:`CushionProblem._solve_position`): direct collocation (Radau IIA,
degree 3) in the travelled distance σ, dX/dσ = f(X)/|v|, from the steady full-speed run
``spec.entry`` before the cushion to ξ = s_c − 1 mm, with the mesh laid on the geometry (PIH:
the chamfer and the knots of the peg profile; CDH: the closing of the main port, each hole's
covering, the millimetre after it and the webs), so every feature of the restriction law is
resolved however small. ``position_domain=False`` keeps the older PIH formulation, collocation
in time on N intervals of a free duration T_j. Decision variables, scaled to O(1): PIH peg
diameters (bounded by 0.2·D and D − 2·H_MIN, monotone); CDH gaps between holes (≥ WEB) and
diameters (HOLE_MIN … HOLE_MAX) as simple bounds, so no iterate has a negative diameter. The
objective is max_j â_j/a*_j (``objective="max"``, the default: one geometry for all scenarios,
the worst one counts) or Σ_j â_j/a*_j, with â_j ≥ the deceleration at every collocation point;
constraints: cushion pressure ≤ (1 − margin)·p_max (:attr:`CushionSpec.p_design`, a margin for
the design model's differences from the full model), no rebound, speed at the end ≤ v_final.
The initial guess comes from a forward simulation (CVODES) of the guess geometry, built from
the ideal area A(ξ) ∝ √(1 − ξ/s_c) (:func:`initial_geometry`, :func:`ideal_holes`).

Achievable peak: no stop from v₀ to v_f within s_c (plus the chamfer) can have a peak below
a*; compressibility at entry, the driving force rising as the piston slows (p₁ → p_s) and one
geometry for masses 0.75…1.25 M lift the optimum to ≈ 1.24 a* (PIH, default model).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from hydrodesign.components.cushion import HoleGeometry, PegGeometry
from hydrodesign.core.simulate import simulate
from hydrodesign.core.system import System

from .model import (
    CushionSpec,
    Scenario,
    ValveEquivalent,
    design_parameter_names,
    design_system,
    design_vector,
    find_actuator,
    scenario_params,
    steady_motion,
    with_geometry,
)

#: minimum radial gap of the peg [m], hole diameter range [m], web between holes [m]
H_MIN = 1.5e-5
HOLE_MIN, HOLE_MAX, WEB = 1e-3, 1.2e-2, 2e-3
CD = 0.7
RHO = 870.0


def ideal_deceleration(v0: float, spec: CushionSpec) -> float:
    """a* = (v₀² − v_f²)/(2 s_c)."""
    return (v0**2 - spec.v_final**2) / (2.0 * spec.length)


def ideal_area(xi: np.ndarray, v0: float, dp: float, area_piston: float,
               spec: CushionSpec) -> np.ndarray:
    """Turbulent open area for the ideal stop at constant pressure drop ``dp``."""
    v = np.sqrt(np.maximum(v0**2 - 2 * ideal_deceleration(v0, spec) * np.asarray(xi), 0.0))
    return area_piston * v / (CD * math.sqrt(2 * dp / RHO))


def throttle_area(spec: CushionSpec, area_piston: float, dp_hold: float) -> float:
    """Final CDH throttle: creep at v_f/2 under the holding pressure drop."""
    return 0.5 * spec.v_final * area_piston / (CD * math.sqrt(2 * dp_hold / RHO))


def _hold(system: System, spec: CushionSpec, valve: ValveEquivalent, masses: list[float]
          ) -> tuple[float, float, float]:
    act = find_actuator(system)
    a_c = act.values["area_2" if spec.end == 2 else "area_1"]
    a_d = act.values["area_1" if spec.end == 2 else "area_2"]
    return a_c, a_d, (a_d * valve.p_s) / a_c


def initial_geometry(kind: str, system: System, spec: CushionSpec, valve: ValveEquivalent,
                     mass: float) -> PegGeometry | HoleGeometry:
    """Guess from the ideal area at the constant-deceleration pressure (module docstring)."""
    a_c, a_d, p_hold = _hold(system, spec, valve, [mass])
    a_star = ideal_deceleration(valve.v_max, spec)
    dp = mass * a_star / a_c + 0.8 * p_hold
    if kind == "pih":
        xi = np.linspace(0, spec.length, spec.knots)
        area = ideal_area(xi, valve.v_max, dp, a_c, spec)
        d = np.sqrt(np.clip(spec.bore**2 - 4 * area / math.pi, (0.3 * spec.bore)**2,
                            (spec.bore - 2 * H_MIN)**2))
        return PegGeometry(spec.length, spec.bore, tuple(np.maximum.accumulate(d)))
    return ideal_holes(spec, ideal_area(np.array([0.0]), valve.v_max, dp, a_c, spec)[0],
                       throttle_area(spec, a_c, p_hold))


def ideal_holes(spec: CushionSpec, entry_area: float, throttle: float) -> HoleGeometry:
    """CDH guess: ``spec.holes`` equally spaced holes whose covering follows the ideal open
    area A(ξ) = A₀√(1 − ξ/s_c) (PHYSICS.md §7): hole k carries the drop of the ideal area over
    its pitch, clipped to the diameter bounds and the web between holes."""
    n = spec.holes
    pitch = spec.length / n
    y = np.array([(k + 0.5) * pitch for k in range(n)])
    edges = np.clip(np.append(y - 0.5 * pitch, spec.length) / spec.length, 0.0, 1.0)
    share = -np.diff(entry_area * np.sqrt(1.0 - edges))
    d = np.clip(np.sqrt(4.0 * share / math.pi), HOLE_MIN, min(HOLE_MAX, pitch - WEB))
    d[-1] = min(d[-1], 2.0 * (spec.length - 2e-3 - y[-1]) - 1e-4)
    return HoleGeometry(spec.length, tuple(y), tuple(d), throttle)


def equal_holes(spec: CushionSpec, total_area: float, throttle: float) -> HoleGeometry:
    """Naive CDH: ``spec.holes`` equal holes of ``total_area`` together, equally spaced."""
    n = spec.holes
    d = math.sqrt(4 * total_area / (math.pi * n))
    y = tuple((k + 0.5) * spec.length / n for k in range(n))
    return HoleGeometry(spec.length, y, (d,) * n, throttle)


def straight_taper(g: PegGeometry) -> PegGeometry:
    """Naive PIH: a straight taper between the nose and the root diameter of ``g``."""
    return replace(g, diameters=tuple(np.linspace(g.diameters[0], g.diameters[-1],
                                                  len(g.diameters))))


def naive_of(g: PegGeometry | HoleGeometry, spec: CushionSpec) -> PegGeometry | HoleGeometry:
    if isinstance(g, PegGeometry):
        return straight_taper(g)
    return equal_holes(spec, float(sum(math.pi * d * d / 4 for d in g.diameters)), g.throttle)


@dataclass
class DesignResult:
    """The optimised geometry, the NLP's per-scenario figures and the solver statistics."""

    geometry: PegGeometry | HoleGeometry
    initial: PegGeometry | HoleGeometry
    scenarios: list[Scenario]
    peak_deceleration: list[float]
    durations: list[float]
    objective: float
    status: str
    seconds: float
    trajectories: list[dict[str, np.ndarray]] = field(default_factory=list)


def _radau(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radau IIA collocation points (with τ = 0), derivative matrix C[j, r] = ℓ_j'(τ_r) and
    the end-point weights ℓ_j(1) of the Lagrange basis."""
    tau = np.append(0.0, ca.collocation_points(d, "radau"))
    C = np.zeros((d + 1, d + 1))
    Dend = np.zeros(d + 1)
    for j in range(d + 1):
        coeff = np.poly1d([1.0])
        for r in range(d + 1):
            if r != j:
                coeff *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        Dend[j] = coeff(1.0)
        dc = np.polyder(coeff)
        for r in range(d + 1):
            C[j, r] = dc(tau[r])
    return tau, C, Dend


class CushionProblem:
    """The design model, scenarios and discretisation; :meth:`solve` runs the NLP and
    :meth:`evaluate` the same objective by forward simulation (for derivative-free search)."""

    def __init__(self, system: System, kind: str, spec: CushionSpec, scenarios: list[Scenario],
                 valve: ValveEquivalent, intervals: int = 50, guess=None,
                 objective: str = "max", position_domain: bool = True):
        if objective not in ("max", "sum"):
            raise ValueError(f"objective must be 'max' or 'sum', got {objective!r}")
        self.objective = objective
        self.position_domain = position_domain
        self.system, self.kind, self.spec, self.scenarios = system, kind, spec, scenarios
        self.valve, self.N = valve, intervals
        self.act = find_actuator(system)
        self.sign = 1.0 if spec.end == 2 else -1.0
        s = self.act.values["stroke"]
        self.x_start = s - spec.length - spec.entry if spec.end == 2 else spec.length + spec.entry
        self.x_end = s - 1e-3 if spec.end == 2 else 1e-3
        self.guess = guess or initial_geometry(kind, system, spec, valve,
                                               max(sc.mass for sc in scenarios))
        self.dae = design_system(system, self.guess, spec, valve).flatten()
        self.names = design_parameter_names(self.guess)
        self.geo_idx = [self.dae.parameter_names.index(n) for n in self.names]
        a = self.act.name
        self.ix = self.dae.kind_of(f"{a}.x")[1]
        self.iv = self.dae.kind_of(f"{a}.v")[1]
        self.ipc = self.dae.kind_of(f"{a}.p_2" if spec.end == 2 else f"{a}.p_1")[1]
        self.f = ca.Function("f", [self.dae.x, self.dae.p], [ca.substitute(
            self.dae.f, self.dae.u, ca.DM(self.dae.u_default()))])
        acc = ca.substitute(self.dae.expr(f"{a}.a"), self.dae.u, ca.DM(self.dae.u_default()))
        self.acc = ca.Function("acc", [self.dae.x, self.dae.p], [acc])

    # ---- scenario data -----------------------------------------------------------------------
    def params(self, sc: Scenario, theta) -> ca.MX | np.ndarray:
        base = self.dae.with_parameters(**scenario_params(self.act.name, sc)).p_values
        if isinstance(theta, np.ndarray):
            p = np.array(base, dtype=float)
            p[self.geo_idx] = theta
            return p
        parts = [ca.MX(ca.DM(base[i])) for i in range(len(base))]
        for j, i in enumerate(self.geo_idx):
            parts[i] = theta[j]
        return ca.vertcat(*parts)

    def start(self, sc: Scenario, geometry) -> np.ndarray:
        p = scenario_params(self.act.name, sc)
        p.update(dict(zip(self.names, design_vector(geometry), strict=True)))
        x0 = steady_motion(self.dae, f"{self.act.name}.x", self.x_start, {}, p,
                           self.sign * self.valve.v_max)[: self.dae.x.numel()]
        x0[self.iv] *= sc.speed_factor
        return x0

    def simulate(self, sc: Scenario, theta: np.ndarray, horizon: float | None = None,
                 points: int = 600):
        """Forward simulation (CVODES) of the design model; returns (t, X, T_reach)."""
        geometry = with_geometry(self.guess, theta)
        x0 = self.start(sc, geometry)
        dae = self.dae.with_parameters(**dict(zip(self.names, theta, strict=True)),
                                       **scenario_params(self.act.name, sc))
        v0 = abs(x0[self.iv])
        horizon = horizon or 6.0 * self.spec.length / max(v0, 1e-3) + 0.3
        t = np.linspace(0.0, horizon, points)
        res = simulate(dae, t, x0=x0, rtol=1e-7, atol=1e-9)
        X = np.vstack([res[n] for n in dae.state_names]).T
        xs = X[:, self.ix]
        past = np.nonzero(self.sign * (xs - self.x_end) >= 0)[0]
        T = float(t[past[0]]) if past.size else horizon
        return t, X, T

    def evaluate(self, theta: np.ndarray, weight: float = 10.0) -> float:
        """The NLP objective (max_j or Σ_j of â_j/a*_j) by forward simulation, with penalties
        ``weight`` × the relative excess of the pressure and final-speed limits and for not
        reaching the end (for derivative-free optimisers)."""
        total = 0.0
        ratios = []
        for sc in self.scenarios:
            try:
                t, X, T = self.simulate(sc, theta, points=400)
            except Exception:  # noqa: BLE001 - a failed simulation is a bad point
                return 1e3
            p = self.params(sc, theta)
            keep = t <= T
            acc = np.array(self.acc(X[keep].T, p)).ravel()  # one call, mapped over samples
            v0 = abs(X[0, self.iv])
            ratios.append(max(float(np.max(-self.sign * acc)), 0.0)
                          / ideal_deceleration(v0, self.spec))
            pc = X[keep, self.ipc].max()
            v_end = abs(np.interp(T, t, X[:, self.iv]))
            total += weight * max(0.0, pc / self.spec.p_design - 1.0) \
                + weight * max(0.0, v_end / self.spec.v_final - 1.0) \
                + (weight if T >= t[-1] else 0.0)
        peak = max(ratios) if self.objective == "max" else sum(ratios)
        return peak + total + self._geometry_penalty(theta)

    def _geometry_penalty(self, th: np.ndarray) -> float:
        pen = 0.0
        for g in self._geometry_constraints_np(th):
            pen += 100.0 * max(0.0, -g)
        return pen

    # ---- constraints on the geometry: each g ≥ 0 ---------------------------------------
    def _geometry_constraints(self, th):
        spec = self.spec
        n = len(self.guess.diameters)
        g = []
        if self.kind == "pih":
            D = spec.bore
            for k in range(n):
                g += [(th[k] - 0.2 * D) / D, (D - 2 * H_MIN - th[k]) / D]
            for k in range(n - 1):
                g.append((th[k + 1] - th[k]) / D)
            return g
        y, d = th[:n], th[n:]
        for k in range(n):
            g += [(d[k] - HOLE_MIN) / HOLE_MAX, (HOLE_MAX - d[k]) / HOLE_MAX]
        g.append((y[0] - 0.5 * d[0]) / spec.length)
        g.append((spec.length - 2e-3 - y[n - 1] - 0.5 * d[n - 1]) / spec.length)
        for k in range(n - 1):
            g.append((y[k + 1] - y[k] - 0.5 * (d[k] + d[k + 1]) - WEB) / spec.length)
        return g

    def _geometry_constraints_np(self, th: np.ndarray) -> list[float]:
        return [float(v) for v in self._geometry_constraints(np.asarray(th, dtype=float))]

    # ---- the NLP --------------------------------------------------------------------------
    def solve(self, progress: Callable[[str], None] | None = None, max_iter: int = 300,
              print_level: int = 0) -> DesignResult:
        """PIH: collocation in time; CDH: collocation in the penetration with the mesh on the
        hole edges (:meth:`_solve_cdh`)."""
        if self.kind == "cdh" or self.position_domain:
            return self._solve_position(progress, max_iter, print_level)
        t_start = time.perf_counter()
        dae, N = self.dae, self.N
        nx = dae.x.numel()
        xn = dae.x_nominal()
        tau, C, Dend = _radau(3)
        d = 3
        opti = ca.Opti()
        theta0 = design_vector(self.guess)
        n_geo = len(self.guess.diameters)
        if self.kind == "pih":
            scale = np.full(theta0.size, self.spec.bore)
            lb = np.full(theta0.size, 0.2)
            ub = np.full(theta0.size, 1.0 - 2 * H_MIN / self.spec.bore)
        else:   # positions by s_c, diameters by HOLE_MAX: all O(1), bounds on the variables
            scale = np.concatenate([np.full(n_geo, self.spec.length), np.full(n_geo, HOLE_MAX)])
            lb = np.concatenate([np.zeros(n_geo), np.full(n_geo, HOLE_MIN / HOLE_MAX)])
            ub = np.ones(2 * n_geo)
        th_s = opti.variable(theta0.size)
        th = th_s * scale
        opti.set_initial(th_s, theta0 / scale)
        opti.subject_to(opti.bounded(lb, th_s, ub))
        for gk in self._geometry_constraints(th):
            opti.subject_to(gk >= 0)
        objective = 0
        records = []
        for sc in self.scenarios:
            if progress:
                progress(f"initial guess {sc.name}")
            t, Xs, T_guess = self.simulate(sc, theta0)
            p = self.params(sc, th)
            x0 = Xs[0]
            v0 = abs(x0[self.iv])
            a_ref = ideal_deceleration(v0, self.spec)
            T = opti.variable()
            opti.subject_to(opti.bounded(0.2 * T_guess, T, 5.0 * T_guess))
            opti.set_initial(T, T_guess)
            a_pk = opti.variable()
            opti.set_initial(a_pk, 2.0 * a_ref)
            objective = objective + a_pk / a_ref
            h = T / N
            Xk = ca.DM(x0 / xn)
            Xgrid = [Xk]
            for k in range(N):
                Xc = opti.variable(nx, d)
                for j in range(d):
                    tj = (k + tau[j + 1]) / N * T_guess
                    opti.set_initial(Xc[:, j], [np.interp(tj, t, Xs[:, i]) / xn[i]
                                                for i in range(nx)])
                Xall = ca.horzcat(Xk, Xc)
                for j in range(1, d + 1):
                    xp = ca.mtimes(Xall, C[:, j])
                    xj = Xall[:, j] * xn
                    opti.subject_to(xp == h * self.f(xj, p) / xn)
                    acc = self.acc(xj, p)
                    opti.subject_to(-self.sign * acc <= a_pk)
                    opti.subject_to(xj[self.ipc] <= self.spec.p_design)
                    opti.subject_to(self.sign * xj[self.iv] >= 0)
                Xn = opti.variable(nx)
                tn = (k + 1) / N * T_guess
                opti.set_initial(Xn, [np.interp(tn, t, Xs[:, i]) / xn[i] for i in range(nx)])
                opti.subject_to(ca.mtimes(Xall, Dend) == Xn)
                Xk = Xn
                Xgrid.append(Xk)
            xe = Xk * xn
            opti.subject_to(xe[self.ix] == self.x_end)
            opti.subject_to(self.sign * xe[self.iv] <= self.spec.v_final)
            records.append((T, a_pk, Xgrid))
        opti.minimize(objective)
        sol, status = _solve(opti, print_level, max_iter, progress)
        theta = np.array(sol.value(th)).ravel()
        geometry = with_geometry(self.guess, theta)
        trajs = []
        for T, _, grid in records:
            X = np.hstack([np.array(sol.value(g)).reshape(-1, 1) for g in grid]).T * xn
            trajs.append({"t": np.linspace(0, float(sol.value(T)), N + 1), "X": X})
        return DesignResult(geometry, self.guess, list(self.scenarios),
                            [float(sol.value(r[1])) for r in records],
                            [float(sol.value(r[0])) for r in records],
                            float(sol.value(objective)), status,
                            time.perf_counter() - t_start, trajs)

    # ---- the CDH NLP in the penetration domain ----------------------------------------------
    def _pih_variables(self, opti: ca.Opti):
        """PIH: peg diameters scaled by the bore, bounded, monotone; mesh segments on the
        chamfer and between the fixed knots."""
        spec = self.spec
        D, L = spec.bore, spec.length
        n = len(self.guess.diameters)
        d_s = opti.variable(n)
        opti.subject_to(opti.bounded(0.2, d_s, 1.0 - 2 * H_MIN / D))
        opti.subject_to(d_s[1:] - d_s[:-1] >= 0)
        opti.set_initial(d_s, np.array(self.guess.diameters) / D)
        knots = [L * k / (n - 1) for k in range(n)]
        edges = [-spec.entry, -self.guess.chamfer, *knots[:-1], L - 1e-3]
        per = [2, 2] + [3] * (n - 1)
        return d_s * D, edges, np.array(edges), per

    def _cdh_variables(self, opti: ca.Opti):
        """CDH: gaps and diameters (docstring of :meth:`_solve_position`)."""
        spec = self.spec
        n = len(self.guess.diameters)
        L = spec.length
        y0, d0 = np.array(self.guess.positions), np.array(self.guess.diameters)
        gaps0 = np.empty(n)
        gaps0[0] = y0[0] - 0.5 * d0[0]
        gaps0[1:] = y0[1:] - 0.5 * d0[1:] - y0[:-1] - 0.5 * d0[:-1]
        gap_s = opti.variable(n)
        dia_s = opti.variable(n)
        opti.subject_to(opti.bounded(np.append(0.0, np.full(n - 1, WEB / L)), gap_s, 1.0))
        opti.subject_to(opti.bounded(HOLE_MIN / HOLE_MAX, dia_s, 1.0))
        opti.set_initial(gap_s, np.maximum(gaps0, np.append(0.0, np.full(n - 1, WEB))) / L)
        opti.set_initial(dia_s, np.clip(d0, HOLE_MIN, HOLE_MAX) / HOLE_MAX)
        gap, dia = gap_s * L, dia_s * HOLE_MAX
        opti.subject_to((L - 2e-3 - ca.sum1(gap) - ca.sum1(dia)) / L >= 0)
        port = self.guess.port
        # the main port closes over [−port, 0]: a graded mesh on its closing (the entry peak)
        head = [-spec.entry, -port, -0.5 * port, -0.125 * port, -0.02 * port]
        edges = list(head)
        pos = []
        acc_e = 0
        for k in range(n):
            lo = acc_e + gap[k]
            pos.append(lo + 0.5 * dia[k])
            # the covering, then the first millimetre after it (the pressure transient when
            # the hole closes; webs are ≥ WEB > 1 mm and the last hole ends ≥ 2 mm early)
            edges += [lo, lo + dia[k], lo + dia[k] + 1e-3]
            acc_e = lo + dia[k]
        edges.append(L - 1e-3)
        e0 = np.concatenate([head, np.ravel(
            [[y - 0.5 * dd, y + 0.5 * dd, y + 0.5 * dd + 1e-3]
             for y, dd in zip(y0, d0, strict=True)]), [L - 1e-3]])
        # intervals per segment: the approach and the port closing, the gap before the first
        # hole, the coverings and webs, the last covering and the stretch to the end cap
        per = [1, 2, 2, 2] + [1] + [2, 2, 2] * (n - 1) + [2, 3, 2]
        assert len(per) == len(edges) - 1
        return ca.vertcat(*pos, dia), edges, e0, per

    def _solve_position(self, progress: Callable[[str], None] | None, max_iter: int,
                   print_level: int) -> DesignResult:
        """Design NLP with the travelled distance σ as independent variable (CDH always, PIH
        with ``position_domain``).

        dX/dσ = f(X)/w with w = sign·v > 0 (no rebound, w ≥ 1 cm/s enforced), so the mesh can
        be laid on the geometry: segments [entry, first hole edge] (graded on the closing of
        the main port), each hole's covering [y_k − r_k, y_k + r_k], the first millimetre
        after it (the pressure transient as the hole closes), the rest of each web up to
        y_{k+1} − r_{k+1} and the last stretch to the end cap, each with a few Radau
        intervals. Within a segment the open area is smooth
        (one segment law or constant), so the collocation resolves every hole covering however
        small the hole; for the PIH the mesh lies on the chamfer and the knots. CDH decision
        variables, all O(1) with simple bounds (which Ipopt keeps
        during the iterations, so no iterate has a negative diameter or overlapping holes): the
        gap before the first hole and the webs between holes (≥ WEB) scaled by s_c, the
        diameters scaled by HOLE_MAX in [HOLE_MIN, HOLE_MAX]; one linear constraint keeps the
        last hole 2 mm inside the cushion."""
        t_start = time.perf_counter()
        spec, dae = self.spec, self.dae
        nx = dae.x.numel()
        xn = dae.x_nominal()
        keep = [i for i in range(nx) if i != self.ix]
        xn_r = xn[keep]
        tau, C, Dend = _radau(3)
        deg = 3
        opti = ca.Opti()
        theta0 = design_vector(self.guess)
        if self.kind == "cdh":
            th, edges, e0, per = self._cdh_variables(opti)
        else:
            th, edges, e0, per = self._pih_variables(opti)
        objective = 0
        worst = opti.variable()
        opti.set_initial(worst, 2.0)
        records = []
        for sc in self.scenarios:
            if progress:
                progress(f"initial guess {sc.name}")
            t, Xs, T_guess = self.simulate(sc, theta0)
            sig = self.sign * (Xs[:, self.ix] - self.x_start)
            sig = np.maximum.accumulate(sig)

            def guess_at(sigma: float, Xs=Xs, sig=sig) -> list[float]:
                return [np.interp(sigma, sig, Xs[:, i]) / xn[i] for i in keep]

            p = self.params(sc, th)
            v0 = abs(Xs[0, self.iv])
            a_ref = ideal_deceleration(v0, spec)
            a_pk = opti.variable()
            opti.set_initial(a_pk, 2.0 * a_ref)
            objective = objective + a_pk / a_ref
            opti.subject_to(a_pk / a_ref <= worst)
            Xk = ca.DM(Xs[0, keep] / xn_r)
            grid = [(0.0, Xk)]
            for seg, m in enumerate(per):
                lo, hi = edges[seg], edges[seg + 1]
                h = (hi - lo) / m
                for k in range(m):
                    Xc = opti.variable(nx - 1, deg)
                    for j in range(deg):
                        frac = (k + tau[j + 1]) / m
                        s_g = e0[seg] + frac * (e0[seg + 1] - e0[seg]) + spec.entry
                        opti.set_initial(Xc[:, j], guess_at(s_g))
                    Xall = ca.horzcat(Xk, Xc)
                    for j in range(1, deg + 1):
                        xi_j = lo + (k + tau[j]) * h
                        xr = Xall[:, j] * xn_r
                        full = [None] * nx
                        for jj, i in enumerate(keep):
                            full[i] = xr[jj]
                        full[self.ix] = self.x_start + self.sign * (xi_j + spec.entry)
                        xj = ca.vertcat(*full)
                        fj = self.f(xj, p)
                        w = self.sign * xj[self.iv]
                        dx = ca.vertcat(*[fj[i] / xn[i] for i in keep])
                        opti.subject_to(ca.mtimes(Xall, C[:, j]) * w == h * dx)
                        opti.subject_to(-self.sign * self.acc(xj, p) <= a_pk)
                        opti.subject_to(xj[self.ipc] <= spec.p_design)
                        opti.subject_to(w >= 1e-2)
                    Xn = opti.variable(nx - 1)
                    s_n = e0[seg] + (k + 1) / m * (e0[seg + 1] - e0[seg]) + spec.entry
                    opti.set_initial(Xn, guess_at(s_n))
                    opti.subject_to(ca.mtimes(Xall, Dend) == Xn)
                    Xk = Xn
                    grid.append((lo + (k + 1) * h + spec.entry, Xk))
            v_end = Xk[keep.index(self.iv)] * xn[self.iv]
            opti.subject_to(self.sign * v_end <= spec.v_final)
            records.append((a_pk, grid))
        opti.minimize(worst if self.objective == "max" else objective)
        sol, status = _solve(opti, print_level, max_iter, progress)
        theta = np.array(sol.value(th)).ravel()
        geometry = with_geometry(self.guess, theta)
        trajs, durations = [], []
        for _, grid in records:
            sig = np.array([float(sol.value(ca.MX(g[0])) if isinstance(g[0], ca.MX) else g[0])
                            for g in grid])
            Xr = np.hstack([np.array(sol.value(g[1])).reshape(-1, 1) for g in grid]).T * xn_r
            X = np.empty((len(grid), nx))
            X[:, keep] = Xr
            X[:, self.ix] = self.x_start + self.sign * sig
            w = np.maximum(self.sign * X[:, self.iv], 1e-6)
            t = np.concatenate([[0.0], np.cumsum(np.diff(sig) * 0.5 * (1 / w[1:] + 1 / w[:-1]))])
            trajs.append({"t": t, "X": X})
            durations.append(float(t[-1]))
        return DesignResult(geometry, self.guess, list(self.scenarios),
                            [float(sol.value(r[0])) for r in records], durations,
                            float(sol.value(worst if self.objective == "max"
                                            else objective)), status,
                            time.perf_counter() - t_start, trajs)


def _solve(opti, print_level: int, max_iter: int, progress) -> tuple:
    """Ipopt on ``opti``; (solution or the last iterate, "solved" | "not converged (...)")."""
    opti.solver("ipopt", {"print_time": False, "detect_simple_bounds": True},
                {"print_level": print_level, "max_iter": max_iter, "tol": 1e-6,
                 "acceptable_tol": 1e-4, "mu_strategy": "adaptive", "sb": "yes"})
    if progress:
        progress("Ipopt")
    try:
        return opti.solve(), "solved"
    except RuntimeError:
        return opti.debug, f"not converged ({opti.stats().get('return_status', '?')})"

"""The ΔP loop: proportional ΔP feedback (critical gain, best gain at a modulus margin) and the
robust fixed-structure dynamic ΔP controller as an NLP solved by Ipopt (PHYSICS.md §6).

The loop: valve command u = C(s)·(ΔP_ref − ΔP), plant P(s) = ΔP/u from the linearised model
(:mod:`hydrodesign.control.plant`). The thesis's finding (PHYSICS.md §6) is that a proportional
C = K is destabilised by the valve dynamics plus the line resonances at a modest gain, and that a
model-based, robust, dynamic C avoids it.

Robust synthesis (:func:`robust_dp_loop`). Fixed structure
C(s) = K · [(1 + s/ω_z)/(1 + s/ω_p)] · [ω_l²/(s² + 2ζ_l ω_l s + ω_l²)]
       · [(s² + 2ζ_z ω_n s + ω_n²)/(s² + 2ζ_p ω_n s + ω_n²)]
(gain, lead/lag, low-pass, notch; any subset, :class:`FixedStructure`), ζ_z = depth·ζ_p with
depth ≤ 1 (a notch, never a resonant peak), ζ_l ≥ 0.3, all corner frequencies ≤ ``w_max``
(inside the grid). Every parameter is positive and the damping ratios are bounded below, so
every controller the NLP can reach is stable (its poles are −ω_p, the roots of the low-pass and
notch denominators). Decision
variables are the logarithms of the parameters (scaling) and of the target bandwidth ω_b.
Problem, for every plant P_i of the set and every grid frequency ω_k:

    maximise   log ω_b
    subject to |1 + L_i(jω_k)|² ≥ 1/M_S²            (|S| ≤ M_S, default 2)
               |L_i(jω_k)|² ≤ M_T² |1 + L_i(jω_k)|²   (|T| ≤ M_T)
               |L_i(jω_b)|² ≥ 1                        (loop gain ≥ 1 up to ω_b)

with L_i = C·P_i; P_i(jω_k) are numbers, P_i(jω_b) is evaluated symbolically as
C_i (jω_b I − A_i)⁻¹ B_i (a real 2n×2n solve in CasADi), so all gradients are exact. The
start is the best proportional gain at the same margins (feasible), so the optimum can only be
better. Closed-loop stability of every plant is checked on the exact model afterwards (the
modulus constraint on a dense grid keeps the Nyquist curve away from −1 along the path).

Bandwidth measure: the ΔP-loop bandwidth is the highest gain crossover |L(jω)| = 1, reported in
Hz, for the worst plant of the set.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np
import scipy.linalg

from .loops import crossover, first_failure, freq_grid, is_stable, loop_metrics
from .plant import NAMES, PlantCase, PlantNames

RIGID = 1e-3  # rad/s: poles below are the rigid-body position mode (loops.py docstring)


# ---- the loop ------------------------------------------------------------------------------
def dp_plant(case: PlantCase, names: PlantNames = NAMES) -> control.StateSpace:
    """P(s) = ΔP/u of one plant case."""
    return case.ss[[_lab(case.ss.output_labels, names.dp)], [_lab(case.ss.input_labels, names.u)]]


def _lab(labels: Sequence[str], name: str) -> int:
    c = name.replace(".", ":")
    return list(labels).index(c)


def closed_loop_A(case: PlantCase, ctrl: control.StateSpace,
                  names: PlantNames = NAMES) -> np.ndarray:
    """A of the loop u = C(s)(ΔP_ref − ΔP) around the plant (negative feedback)."""
    P = dp_plant(case, names)
    cl = control.feedback(control.series(ctrl, P), 1, sign=-1)
    return np.asarray(cl.A)


def loop_stable(case: PlantCase, ctrl: control.StateSpace,
                names: PlantNames = NAMES) -> bool:
    return is_stable(closed_loop_A(case, ctrl, names), rigid=RIGID)


def plant_frfs(cases: Sequence[PlantCase], w: np.ndarray,
               names: PlantNames = NAMES) -> np.ndarray:
    """P_i(jω) for every case (rows) on the grid ``w`` [rad/s]."""
    return np.array([c.frf(names.dp, w, names=names) for c in cases])


# ---- proportional ΔP feedback ---------------------------------------------------------------
def proportional(K: float) -> control.StateSpace:
    return control.ss([], [], [], [[K]])


def critical_gain(case: PlantCase, names: PlantNames = NAMES,
                  k_lo: float = 1e-12, k_hi: float = 1e-3, rtol: float = 1e-4) -> float:
    """Smallest proportional ΔP gain K [1/Pa] at which the closed loop has a pole in the right
    half plane (bisection on the spectral abscissa of the exact closed-loop A = A − B K C)."""
    P = dp_plant(case, names)
    A, B, C = np.asarray(P.A), np.asarray(P.B), np.asarray(P.C)

    def stable(k: float) -> bool:
        return is_stable(A - k * B @ C, rigid=RIGID)

    if not stable(k_lo):
        return float(k_lo)
    k = first_failure(stable, k_lo, k_hi, 61, rtol)
    return float("inf") if k is None else k


def best_proportional_gain(cases: Sequence[PlantCase], max_S: float = 2.0,
                           max_T: float | None = None, w: np.ndarray | None = None,
                           names: PlantNames = NAMES) -> float:
    """The largest K with every loop of the set stable, |S| ≤ max_S and |T| ≤ max_T."""
    w = freq_grid() if w is None else w
    Pw = plant_frfs(cases, w, names)
    k_crit = min(critical_gain(c, names) for c in cases)

    def ok(k: float) -> bool:
        L = k * Pw
        one = np.abs(1 + L)
        if np.any(one < 1.0 / max_S):
            return False
        if max_T is not None and np.any(np.abs(L) > max_T * one):
            return False
        return all(loop_stable(c, proportional(k), names) for c in cases)

    lo, hi = k_crit * 1e-4, k_crit
    for k in np.geomspace(k_crit, k_crit * 1e-4, 80):
        if ok(k):
            lo = k
            break
        hi = k
    while hi / lo - 1 > 1e-4:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return float(lo)


# ---- fixed structure -----------------------------------------------------------------------
BLOCKS = ("gain", "lead", "lowpass", "notch")


@dataclass
class FixedStructure:
    """C(s) = K·lead·low-pass·notch (module docstring), blocks selectable. Parameter values are
    SI (K in 1/Pa, frequencies in rad/s, damping ratios)."""

    blocks: tuple[str, ...] = BLOCKS
    zeta_min: float = 0.05
    w_max: float = 2 * np.pi * 2000.0

    def __post_init__(self):
        bad = set(self.blocks) - set(BLOCKS)
        if bad or "gain" not in self.blocks:
            raise ValueError(f"blocks must include 'gain' and be among {BLOCKS}")

    @property
    def names(self) -> list[str]:
        out = ["K"]
        if "lead" in self.blocks:
            out += ["w_z", "w_p"]
        if "lowpass" in self.blocks:
            out += ["w_l", "zeta_l"]
        if "notch" in self.blocks:
            out += ["w_n", "zeta_p", "depth"]
        return out

    def bounds(self, v0: dict[str, float]) -> dict[str, tuple[float, float]]:
        """Bounds on each parameter (damping ratios bounded below keep the controller stable)."""
        b: dict[str, tuple[float, float]] = {}
        for n in self.names:
            if n == "zeta_l":
                b[n] = (0.3, 2.0)
            elif n == "zeta_p":
                b[n] = (self.zeta_min, 2.0)
            elif n == "depth":  # ζ_z/ζ_p ≤ 1: a notch, never a resonant peak
                b[n] = (0.01, 1.0)
            elif n == "K":
                b[n] = (v0[n] * 1e-3, v0[n] * 1e3)
            else:
                b[n] = (2 * np.pi * 0.5, self.w_max)
        return b

    def initial(self, K: float, w_notch: float, w_low: float) -> dict[str, float]:
        """A start that equals the proportional controller K (lead and notch cancel, the
        low-pass far above)."""
        v = {"K": K}
        if "lead" in self.blocks:
            v.update(w_z=2 * np.pi * 50.0, w_p=2 * np.pi * 50.0)
        if "lowpass" in self.blocks:
            v.update(w_l=w_low, zeta_l=0.7)
        if "notch" in self.blocks:
            v.update(w_n=w_notch, zeta_p=0.5, depth=1.0)
        return v

    def frf(self, v: dict, w) -> tuple:
        """(Re, Im) of C(jω) for parameter values ``v`` (numbers or CasADi symbols), ω = ``w``."""
        w = ca.DM(np.asarray(w, dtype=float)) if isinstance(w, np.ndarray) else w
        re, im = v["K"] * ca.DM.ones(w.shape) if isinstance(w, ca.DM) else v["K"], 0 * w

        def times(re, im, a, b):
            return re * a - im * b, re * b + im * a

        def ratio(nr, ni, dr, di):  # (nr + j ni)/(dr + j di)
            d = dr * dr + di * di
            return (nr * dr + ni * di) / d, (ni * dr - nr * di) / d
        if "lead" in self.blocks:
            a, b = ratio(1.0 + 0 * w, w / v["w_z"], 1.0 + 0 * w, w / v["w_p"])
            re, im = times(re, im, a, b)
        if "lowpass" in self.blocks:
            wl = v["w_l"]
            a, b = ratio(wl ** 2 + 0 * w, 0 * w, wl ** 2 - w ** 2, 2 * v["zeta_l"] * wl * w)
            re, im = times(re, im, a, b)
        if "notch" in self.blocks:
            wn = v["w_n"]
            a, b = ratio(wn ** 2 - w ** 2, 2 * v["depth"] * v["zeta_p"] * wn * w,
                         wn ** 2 - w ** 2, 2 * v["zeta_p"] * wn * w)
            re, im = times(re, im, a, b)
        return re, im

    def transfer_function(self, v: dict[str, float]) -> control.TransferFunction:
        s = control.tf("s")
        C = v["K"] * (s / s)
        if "lead" in self.blocks:
            C = C * (1 + s / v["w_z"]) / (1 + s / v["w_p"])
        if "lowpass" in self.blocks:
            C = C * v["w_l"] ** 2 / (s ** 2 + 2 * v["zeta_l"] * v["w_l"] * s + v["w_l"] ** 2)
        if "notch" in self.blocks:
            wn = v["w_n"]
            C = C * (s ** 2 + 2 * v["depth"] * v["zeta_p"] * wn * s + wn ** 2) / (
                s ** 2 + 2 * v["zeta_p"] * wn * s + wn ** 2)
        return control.minreal(C, verbose=False) if C.num[0][0].size > 1 else C

    def state_space(self, v: dict[str, float]) -> control.StateSpace:
        return control.ss(self.transfer_function(v))


def _balanced(P: control.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = np.asarray(P.A)
    _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A = A * sc[None, :] / sc[:, None]
    return A, np.asarray(P.B) / sc[:, None], np.asarray(P.C) * sc[None, :]


def _frf_symbolic(A: np.ndarray, B: np.ndarray, C: np.ndarray, w: ca.MX) -> tuple:
    """Re, Im of C (jωI − A)⁻¹ B at a symbolic ω (real 2n×2n solve)."""
    n = A.shape[0]
    I = ca.DM.eye(n)
    M = ca.vertcat(ca.horzcat(-ca.DM(A), -w * I), ca.horzcat(w * I, -ca.DM(A)))
    rhs = ca.vertcat(ca.DM(B), ca.DM.zeros(n, 1))
    sol = ca.solve(M, rhs)
    return ca.mtimes(ca.DM(C), sol[:n]), ca.mtimes(ca.DM(C), sol[n:])


@dataclass
class DpLoopDesign:
    """Result of :func:`robust_dp_loop`: the controller, its parameters, the achieved bandwidth
    (worst plant, Hz), the NLP's target ω_b (Hz), the proportional reference, per-case metrics,
    solver status and time."""

    structure: FixedStructure
    params: dict[str, float]
    controller: control.StateSpace
    bandwidth_hz: float
    target_hz: float
    K_proportional: float
    bandwidth_proportional_hz: float
    metrics: list[dict] = field(default_factory=list)
    stable: bool = True
    status: str = ""
    seconds: float = 0.0


def loop_bandwidth(cases: Sequence[PlantCase], ctrl_frf: np.ndarray, w: np.ndarray,
                   Pw: np.ndarray) -> float:
    """Worst-case (lowest) highest crossover [Hz] over the plant set."""
    return float(min(crossover(w, ctrl_frf * P) for P in Pw) / (2 * np.pi))


def dp_problem(cases: Sequence[PlantCase], structure: FixedStructure, max_S: float,
               max_T: float, w: np.ndarray, names: PlantNames, K0: float,
               notch_start_hz: float = 200.0
               ) -> tuple[ca.Function, ca.Function, dict, np.ndarray, np.ndarray, np.ndarray]:
    """The NLP pieces as CasADi functions of z = [log(params/scale); log(ω_b/2π)]: objective,
    constraint vector g(z) ≥ 0, start values, lower/upper bounds of z. The start is the
    proportional controller K0 (lead and notch cancelled, the notch placed at
    ``notch_start_hz``)."""
    Pw = plant_frfs(cases, w, names)
    wn0 = 2 * np.pi * notch_start_hz
    v0 = structure.initial(K0, wn0, 0.999 * structure.w_max)
    scale = dict(v0)
    bnd = structure.bounds(v0)
    z = ca.MX.sym("z", len(structure.names) + 1)
    v = {n: scale[n] * ca.exp(z[i]) for i, n in enumerate(structure.names)}
    wb = 2 * np.pi * ca.exp(z[-1])
    cr, ci = structure.frf(v, ca.DM(w))
    g = []
    for P in Pw:
        Lr = cr * ca.DM(P.real) - ci * ca.DM(P.imag)
        Li = cr * ca.DM(P.imag) + ci * ca.DM(P.real)
        one2 = (1 + Lr) ** 2 + Li ** 2
        L2 = Lr ** 2 + Li ** 2
        g.append(one2 * max_S ** 2 - 1.0)
        g.append((max_T ** 2 * one2 - L2) / (1 + L2))
    for c in cases:
        A, B, C = _balanced(_dp(c, names))
        pr, pi = _frf_symbolic(A, B, C, wb)
        cbr, cbi = structure.frf(v, wb)
        Lr = cbr * pr - cbi * pi
        Li = cbr * pi + cbi * pr
        g.append(ca.log(Lr ** 2 + Li ** 2))
    G = ca.vertcat(*g)
    f = -z[-1]
    F = ca.Function("f", [z], [f])
    Gf = ca.Function("g", [z], [G])
    lb = [np.log(bnd[n][0] / scale[n]) for n in structure.names] + [np.log(0.5)]
    ub = [np.log(bnd[n][1] / scale[n]) for n in structure.names] + [np.log(2e4)]
    L0 = K0 * Pw
    wb0 = min(crossover(w, L) for L in L0)
    z0 = np.zeros(len(structure.names) + 1)
    z0[-1] = np.log(0.95 * wb0 / (2 * np.pi))
    return F, Gf, scale, z0, np.array(lb), np.array(ub)


def _dp(case: PlantCase, names: PlantNames) -> control.StateSpace:
    return dp_plant(case, names)


def robust_dp_loop(cases: Sequence[PlantCase], structure: FixedStructure | None = None,
                   max_S: float = 2.0, max_T: float = 2.0, w: np.ndarray | None = None,
                   names: PlantNames = NAMES, ipopt_options: dict | None = None,
                   notch_starts_hz: Sequence[float] = (200.0,)) -> DpLoopDesign:
    """Maximise the worst-case ΔP-loop bandwidth over ``cases`` (module docstring).

    The NLP is not convex: with several ``notch_starts_hz`` it is solved from each start (the
    proportional controller with the cancelled notch at that frequency) and the solution with
    the highest worst-case bandwidth among those Ipopt reports as solved, and whose loops are
    all stable, is kept (the first start otherwise)."""
    structure = structure or FixedStructure()
    w = freq_grid(1.0, 3000.0, 300) if w is None else w
    t0 = time.perf_counter()
    K0 = best_proportional_gain(cases, max_S, max_T, w, names)
    # Ipopt's iteration budget: the SIMONA reduced plant's 3 positions × 2 valve bandwidths
    # take about 500 iterations to Solve_Succeeded
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": 1000,
            "ipopt.tol": 1e-6}
    opts.update(ipopt_options or {})
    best: DpLoopDesign | None = None
    for f_n in notch_starts_hz:
        F, G, scale, z0, lb, ub = dp_problem(cases, structure, max_S, max_T, w, names, K0,
                                             notch_start_hz=f_n)
        zs = ca.MX.sym("zs", z0.size)
        solver = ca.nlpsol("dp_loop", "ipopt", {"x": zs, "f": F(zs), "g": G(zs)}, opts)
        sol = solver(x0=z0, lbx=lb, ubx=ub, lbg=0.0, ubg=np.inf)
        status = solver.stats()["return_status"]
        zopt = np.array(sol["x"]).ravel()
        design = _design(cases, structure, scale, zopt, K0, w, names, status, 0.0, max_S)
        good = design.stable and status == "Solve_Succeeded"
        best_good = best is not None and best.stable and best.status == "Solve_Succeeded"
        if best is None or (good and (not best_good or design.bandwidth_hz > best.bandwidth_hz)):
            best = design
    assert best is not None, "notch_starts_hz is empty"
    best.seconds = time.perf_counter() - t0
    return best


def _design(cases, structure, scale, zopt, K0, w, names, status, seconds, max_S
            ) -> DpLoopDesign:
    params = {n: float(scale[n] * np.exp(zopt[i])) for i, n in enumerate(structure.names)}
    wa = freq_grid(0.05, 5000.0, 1500)
    Pw = plant_frfs(cases, wa, names)
    cr, ci = structure.frf(params, ca.DM(wa))
    Cw = np.array(cr).ravel() + 1j * np.array(ci).ravel()
    ctrl = structure.state_space(params)
    metrics, stable = [], True
    for c, P in zip(cases, Pw, strict=True):
        st = loop_stable(c, ctrl, names)
        stable &= st
        m = loop_metrics(Cw * P, wa, st)
        metrics.append({"case": c.label, "x": c.x, **m.as_dict()})
    bw = loop_bandwidth(cases, Cw, wa, Pw)
    bw_p = loop_bandwidth(cases, K0 * np.ones_like(Cw), wa, Pw)
    return DpLoopDesign(structure, params, ctrl, bw, float(np.exp(zopt[-1])), K0, bw_p,
                        metrics, bool(stable), status, seconds)

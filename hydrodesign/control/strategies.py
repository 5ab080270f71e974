"""Control strategies of PHYSICS.md §6 as controller objects: a linear controller (python-control
StateSpace) whose inputs are named among the references ``x_ref, v_ref, a_ref`` and the
measurements ``x, v, dp``, output the valve command u. Each works in closed-loop linear analysis
(:func:`analyse`) and, as a :class:`~hydrodesign.components.controllers.LinearController`
component, in non-linear simulation (:func:`track`).

- :func:`cascade` — inner ΔP loop C_dp(s), outer loop giving the ΔP reference from the desired
  motion, ΔP_ref = (M/A)(a_ref + K_v(v_ref − v) + K_p(x_ref − x)), plus velocity feedforward
  u_ff = v_ref/g_v (the flow A·v_ref through the valve's flow gain, g_v = steady piston speed
  per unit command) or positive velocity feedback u_pv = v/g_v (PHYSICS.md §6);
- :func:`state_feedback` — u = g_v v_ref·[ff] − k·(y − y_ref) on y = (x, v, ΔP);
  gains from :func:`lqr_gains` (design model at one position) or :func:`lmi_gains` (robust over
  a set of design models, cvxpy), velocity optionally from an observer
  (:func:`with_estimated_velocity`);
- :func:`position_servo` — u = K_x(x_ref − x) − K_dp ΔP (static ΔP feedback);
- :func:`valve_compensated` — any strategy with ΔP among its inputs, its command divided by the
  valve's load-pressure factor, u = u_c/√((P_s − sgn(u_c)ΔP)/P_s) (non-linear control,
  PHYSICS.md §6; the effect ``valve_compensation`` of
  :class:`~hydrodesign.components.controllers.LinearController`, where the law is written once).
  In linear analysis it enters as its exact linearisation at the case's operating point
  (:func:`linearised`): at rest (u_c = 0 inside the smoothed sign) it is the identity, so its
  margins and bandwidths equal those of the loop without it; it acts on large signals, which the
  non-linear tracking (:func:`track`) shows.

The design model (:func:`design_model`) is the exact linearisation with the valve (and line)
states residualised (their derivatives set to zero, singular perturbation), projected onto
(x, v, ΔP) by least squares on the actuator states.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import control
import cvxpy as cp
import numpy as np

from .loops import bandwidth_3db, freq_grid, is_stable, loop_metrics, phase_bandwidth
from .plant import NAMES, PlantCase, PlantNames

REFS = ("x_ref", "v_ref", "a_ref")
MEAS = ("x", "v", "dp")


@dataclass
class Strategy:
    """A controller with named inputs; ``dp_loop`` the inner ΔP controller if it has one;
    ``effects`` and ``params`` of its :class:`~hydrodesign.components.controllers.
    LinearController` output stage (e.g. ``valve_compensation`` with ``P_s``)."""

    name: str
    ctrl: control.StateSpace
    inputs: list[str]
    description: str = ""
    dp_loop: control.StateSpace | None = None
    effects: dict[str, bool] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)

    def column(self, name: str) -> int:
        return self.inputs.index(name)


def _ss(A, B, C, D) -> control.StateSpace:
    A = np.asarray(A, dtype=float).reshape(-1, np.asarray(A).shape[-1] if np.size(A) else 0)
    return control.ss(A, np.asarray(B, float), np.asarray(C, float), np.asarray(D, float))


def velocity_gain(case: PlantCase, names: PlantNames = NAMES,
                  f_hz: float = 0.02) -> float:
    """g_v: steady piston speed per unit valve command, Re G_uv(jω) at ``f_hz`` (the u → v
    response is flat below the load and valve dynamics; a literal DC gain would go through the
    position integrator's near-zero end-stop stiffness)."""
    return float(np.real(case.frf(names.v, np.array([2 * np.pi * f_hz]), names=names)[0]))


def outer_loop_gains(corner_hz: float) -> tuple[float, float]:
    """(K_p, K_v) of a cascade's outer position loop with its corner at ``corner_hz``:
    K_p = ω₀², K_v = 1.4·ω₀ (ω₀ = 2π·corner_hz; a damping ratio of 0.7)."""
    w0 = 2 * np.pi * corner_hz
    return w0 ** 2, 1.4 * w0


def cascade_dip(M: float, A: float, b: float, g_v: float, K: float, Kp: float, Kv: float,
                w: np.ndarray) -> tuple[float, np.ndarray]:
    """The plain cascade's low-frequency model (:func:`analyse`'s docstring, PHYSICS.md §6):
    with the valve a flow source Q = A·g_v·u and a fast proportional ΔP loop of gain ``K``,
    the flow the piston draws is a ΔP error, a damper β = (A/(g_v K) + b)/M between the outer
    loop (``Kp``, ``Kv``) and the load, and x/x_ref = (s² + K_v s + K_p)/(s² + (K_v + β)s +
    K_p). Returns (β [1/s], x/x_ref at the frequencies ``w`` [rad/s])."""
    beta = (A / (g_v * K) + b) / M
    s = 1j * np.asarray(w, dtype=float)
    return beta, (s ** 2 + Kv * s + Kp) / (s ** 2 + (Kv + beta) * s + Kp)


def cascade(dp_ctrl: control.StateSpace, M: float, A: float, g_v: float, Kp: float,
            Kv: float, feedforward: bool = True, positive_velocity: bool = False
            ) -> Strategy:
    """Cascade ΔP control (module docstring)."""
    m = M / A
    inputs = ["x_ref", "v_ref", "a_ref", "x", "v", "dp"]
    W = np.array([[m * Kp, m * Kv, m, -m * Kp, -m * Kv, -1.0]])
    Ac, Bc, Cc, Dc = (np.asarray(dp_ctrl.A), np.asarray(dp_ctrl.B), np.asarray(dp_ctrl.C),
                      np.asarray(dp_ctrl.D))
    extra = np.zeros((1, 6))
    if feedforward:
        extra[0, 1] = 1.0 / g_v
    if positive_velocity:
        extra[0, 4] = 1.0 / g_v
    n = Ac.shape[0]
    ctrl = control.ss(Ac, Bc @ W, Cc, Dc @ W + extra) if n else \
        control.ss([], np.zeros((0, 6)), np.zeros((1, 0)), Dc @ W + extra)
    what = ("velocity feedforward" if feedforward else "") + \
        (" + positive velocity feedback" if positive_velocity else "")
    return Strategy(f"cascade{'-ff' if feedforward else ''}{'-pvf' if positive_velocity else ''}",
                    ctrl, inputs, f"cascade ΔP control {what}".strip(), dp_ctrl)


def position_servo(Kx: float, Kdp: float) -> Strategy:
    inputs = ["x_ref", "x", "dp"]
    ctrl = control.ss([], np.zeros((0, 3)), np.zeros((1, 0)), [[Kx, -Kx, -Kdp]])
    return Strategy("position+static-dp", ctrl, inputs, "position servo with static ΔP feedback")


def state_feedback(k: np.ndarray, g_v: float, name: str, feedforward: bool = True) -> Strategy:
    """u = v_ref/g_v − k·([x, v, ΔP] − [x_ref, v_ref, 0]) (static, measured velocity)."""
    k = np.asarray(k, float).ravel()
    inputs = ["x_ref", "v_ref", "x", "v", "dp"]
    D = np.array([[k[0], k[1] + (1.0 / g_v if feedforward else 0.0), -k[0], -k[1], -k[2]]])
    ctrl = control.ss([], np.zeros((0, 5)), np.zeros((1, 0)), D)
    return Strategy(name, ctrl, inputs, f"state feedback on x, v, ΔP ({name})")


def with_estimated_velocity(strategy: Strategy, observer: control.StateSpace) -> Strategy:
    """Replace the measured ``v`` input by the observer output v̂(x, ΔP)."""
    ins = strategy.inputs
    iv = ins.index("v")
    rest = [n for n in ins if n != "v"]
    for need in ("x", "dp"):
        if need not in rest:
            rest.append(need)
    c = strategy.ctrl
    Ac, Bc, Cc, Dc = (np.asarray(c.A).reshape(c.nstates, c.nstates), np.asarray(c.B),
                      np.asarray(c.C), np.asarray(c.D))
    Ao, Bo, Co = np.asarray(observer.A), np.asarray(observer.B), np.asarray(observer.C)
    nc, no = Ac.shape[0], Ao.shape[0]

    def cols(Mat: np.ndarray) -> np.ndarray:  # columns of Mat (over ins) placed over rest
        out = np.zeros((Mat.shape[0], len(rest)))
        for j, n in enumerate(ins):
            if n != "v":
                out[:, rest.index(n)] += Mat[:, j]
        return out
    Bo_r = np.zeros((no, len(rest)))
    Bo_r[:, rest.index("x")] = Bo[:, 0]
    Bo_r[:, rest.index("dp")] = Bo[:, 1]
    A = np.block([[Ac, Bc[:, [iv]] @ Co], [np.zeros((no, nc)), Ao]])
    B = np.vstack([cols(Bc), Bo_r]) if nc else Bo_r
    C = np.hstack([Cc, Dc[:, [iv]] @ Co])
    D = cols(Dc)
    return Strategy(strategy.name + "+observer", control.ss(A, B, C, D), rest,
                    strategy.description + ", velocity from an observer on x and ΔP",
                    strategy.dp_loop, dict(strategy.effects), dict(strategy.params))


def valve_compensated(strategy: Strategy, P_s: float) -> Strategy:
    """``strategy`` with the valve load-pressure compensation (module docstring); ``P_s`` the
    supply pressure above tank [Pa]."""
    if "dp" not in strategy.inputs:
        raise ValueError(f"strategy {strategy.name!r} does not measure ΔP; the valve "
                         f"compensation needs it")
    return replace(strategy, name=strategy.name + "+valve-comp",
                   description=strategy.description + ", valve load-pressure compensation",
                   effects={**strategy.effects, "valve_compensation": True},
                   params={**strategy.params, "P_s": float(P_s)})


def _compensation(P_s: float, params: dict[str, float]):
    """u(u_c, ΔP) of the component's compensation stage (saturation off) as a CasADi Function."""
    import casadi as ca

    from hydrodesign.components.controllers import LinearController
    c = LinearController("comp", [], np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 0.0]],
                         ["u_c", "dp"], effects={"valve_compensation": True,
                                                 "saturation": False},
                         **{**params, "P_s": P_s})
    uc, dp = c.inputs["u_c"].symbol, c.inputs["dp"].symbol
    return ca.Function("comp", [uc, dp], [c.numeric(c.outputs["u"].expr)])


def linearised(strategy: Strategy, case: PlantCase, names: PlantNames = NAMES) -> Strategy:
    """The linear controller seen by small signals at ``case``'s operating point: ``strategy``
    itself, or with the valve compensation replaced by its exact Jacobian
    δu = (∂u/∂u_c) δu_c + (∂u/∂ΔP) δΔP at the (u_c, ΔP) that gives the trimmed command."""
    if not strategy.effects.get("valve_compensation"):
        return strategy
    import casadi as ca
    from scipy.optimize import brentq

    params = {k: v for k, v in strategy.params.items() if k != "P_s"}
    fn = _compensation(strategy.params.get("P_s", 200e5), params)
    u0, dp0 = case.op.value(names.u), case.op.value(names.dp)
    uc0 = brentq(lambda x: float(fn(x, dp0)) - u0, -1.0, 1.0, xtol=1e-14) if u0 else 0.0
    uc, dp = ca.SX.sym("uc"), ca.SX.sym("dp")
    jac = ca.Function("j", [uc, dp], [ca.jacobian(fn(uc, dp), ca.vertcat(uc, dp))])
    g_uc, g_dp = np.asarray(jac(uc0, dp0)).ravel()
    c = strategy.ctrl
    D = g_uc * np.asarray(c.D, dtype=float)
    D[0, strategy.inputs.index("dp")] += g_dp
    C = g_uc * np.asarray(c.C, dtype=float)
    ctrl = control.ss(c.A, c.B, C, D) if c.nstates else \
        control.ss([], np.zeros((0, D.shape[1])), np.zeros((1, 0)), D)
    dp_loop = strategy.dp_loop
    if dp_loop is not None:  # inner loop u = g_uc·C_dp·(ΔP_ref − ΔP) + g_dp·ΔP
        dp_loop = control.parallel(g_uc * dp_loop, control.ss([], [], [], [[-g_dp]]))
    return replace(strategy, ctrl=ctrl, dp_loop=dp_loop, effects={}, params={})


# ---- design models and gains ---------------------------------------------------------------
def design_model(case: PlantCase, names: PlantNames = NAMES
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) of ẏ = F y + G u, y = (x, v, ΔP) (module docstring)."""
    ss = case.ss
    slow = [i for i, n in enumerate(ss.state_labels) if n.split(":")[0] == names.actuator]
    fast = [i for i in range(ss.nstates) if i not in slow]
    A, B, C = np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C)
    iu = ss.input_labels.index(names.u.replace(".", ":"))
    B = B[:, [iu]]
    A11, A12, A21, A22 = A[np.ix_(slow, slow)], A[np.ix_(slow, fast)], \
        A[np.ix_(fast, slow)], A[np.ix_(fast, fast)]
    Ar = A11 - A12 @ np.linalg.solve(A22, A21)
    Br = B[slow] - A12 @ np.linalg.solve(A22, B[fast])
    rows = [ss.output_labels.index(n.replace(".", ":")) for n in (names.x, names.v, names.dp)]
    Cy = C[np.ix_(rows, slow)]
    pinv = np.linalg.pinv(Cy)
    return Cy @ Ar @ pinv, Cy @ Br


SCALE = np.array([0.1, 0.1, 1e7])  # m, m/s, Pa: typical excursions for weighting and scaling


def lqr_gains(F: np.ndarray, G: np.ndarray, q: Sequence[float] = (1.0, 0.1, 0.01),
              r: float = 1.0) -> np.ndarray:
    """LQR gains on (x, v, ΔP); weights relative to :data:`SCALE` and full valve command
    (solved in the scaled coordinates y/SCALE for conditioning)."""
    Ti = np.diag(1.0 / SCALE)
    K, _, _ = control.lqr(Ti @ F @ np.diag(SCALE), Ti @ G, np.diag(q), np.array([[r]]))
    return (np.asarray(K) @ Ti).ravel()


def lmi_gains(models: Sequence[tuple[np.ndarray, np.ndarray]], decay: float = 2 * np.pi * 1.0,
              gain_bound: float = 30.0) -> np.ndarray:
    """Robust state feedback u = −k y for every (F_i, G_i) (quadratic stability with a common
    Lyapunov matrix and decay rate ``decay`` [1/s]; Boyd et al., *LMIs in System and Control
    Theory*, §7.2.1): find Q ≻ 0, Y with F_i Q + Q F_iᵀ − G_i Y − Yᵀ G_iᵀ + 2·decay·Q ≺ 0,
    k = Y Q⁻¹; ‖k‖ is limited by [[μ I, Y], [Yᵀ, Q]] ⪰ 0, Q ⪰ I with μ = gain_bound² (in the
    scaled coordinates y/SCALE, so the valve dynamics the design models omit are not excited by
    unbounded gains). Solved with cvxpy (CLARABEL or SCS)."""
    Ts = np.diag(SCALE)
    Ti = np.diag(1.0 / SCALE)
    n = 3
    Q = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((1, n))
    cons = [Q >> np.eye(n), cp.bmat([[gain_bound ** 2 * np.eye(1), Y], [Y.T, Q]]) >> 0]
    for F, G in models:
        Fs, Gs = Ti @ F @ Ts, Ti @ G
        M = Fs @ Q + Q @ Fs.T - Gs @ Y - Y.T @ Gs.T + 2 * decay * Q
        cons.append((M + M.T) / 2 << -1e-6 * np.eye(n))
    prob = cp.Problem(cp.Minimize(cp.trace(Q) * 0 + cp.norm(Y)), cons)
    prob.solve(solver="CLARABEL" if "CLARABEL" in cp.installed_solvers() else "SCS")
    if Y.value is None:
        raise RuntimeError(f"LMI state feedback infeasible ({prob.status})")
    ks = Y.value @ np.linalg.inv(Q.value)
    return (ks @ Ti).ravel()


# ---- analysis ------------------------------------------------------------------------------
def _ctrl_frf(ctrl: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """K(jω) as (len(w), 1, n_inputs)."""
    A, B, C, D = (np.asarray(ctrl.A).reshape(ctrl.nstates, ctrl.nstates), np.asarray(ctrl.B),
                  np.asarray(ctrl.C), np.asarray(ctrl.D))
    out = np.empty((w.size, 1, D.shape[1]), dtype=complex)
    for k, wk in enumerate(w):
        out[k] = D + (C @ np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, B) if A.size else 0)
    return out


def closed_loop_matrix(strategy: Strategy, case: PlantCase,
                       names: PlantNames = NAMES) -> np.ndarray:
    """A of the linear closed loop (plant of ``case`` and the :func:`linearised` controller)."""
    strategy = linearised(strategy, case, names)
    ss = case.ss
    iu = ss.input_labels.index(names.u.replace(".", ":"))
    A, B = np.asarray(ss.A), np.asarray(ss.B)[:, [iu]]
    meas = {"x": names.x, "v": names.v, "dp": names.dp}
    c = strategy.ctrl
    Ac = np.asarray(c.A).reshape(c.nstates, c.nstates)
    Bc, Cc, Dc = np.asarray(c.B), np.asarray(c.C), np.asarray(c.D)
    Cy = np.zeros((len(strategy.inputs), ss.nstates))
    for j, n in enumerate(strategy.inputs):
        if n in meas:
            Cy[j] = np.asarray(ss.C)[ss.output_labels.index(meas[n].replace(".", ":"))]
    return np.block([[A + B @ Dc @ Cy, B @ Cc], [Bc @ Cy, Ac]])


def analyse(strategy: Strategy, case: PlantCase, w: np.ndarray | None = None,
            names: PlantNames = NAMES) -> dict:
    """Stability, the margins of the loop broken at the valve command (and of the inner ΔP loop
    if any), −3 dB and −90° bandwidths [Hz] of x/x_ref and of specific force a/a_ref, and the
    range of |x/x_ref| [dB].

    Definitions (:mod:`hydrodesign.control.loops`): the −3 dB bandwidth is the *first*
    frequency where |T| falls 3 dB below 1 and the −90° bandwidth the first where its phase lag
    reaches 90°. They need not be close: in the plain cascade (no velocity feedforward) the
    flow A·v the piston draws is a ΔP error of the ΔP loop, a damper β = (A/(g_v K) + b)/M
    between outer loop and load, so at low frequency x/x_ref = (s² + K_v s + K_p)/(s² +
    (K_v + β)s + K_p): a dip of depth K_v/(K_v + β) at √K_p that recovers above it, where the
    acceleration feedforward M·a_ref/A dominates, with little phase lag, so the −3 dB bandwidth
    lies below the outer corner and the −90° one far above it (tests/test_control_strategies.py
    checks the formula; the report's control chapter gives the default model's figures);
    velocity feedforward makes the formula's x/x_ref = 1. ``position_gain_min_db``
    (lowest |x/x_ref| up to :data:`~hydrodesign.control.task.BANDWIDTH_TARGET_HZ`) and
    ``position_gain_peak_db`` (highest over the grid) show such a dip or a resonant peak.

    The references of :mod:`~hydrodesign.control.task` are consistent (v_ref = ẋ_ref,
    a_ref = ẍ_ref) and a = ẍ, so in the linear analysis a/a_ref = s²x/(s²x_ref) = x/x_ref: the
    specific-force bandwidths equal the position ones (both are reported, from the plant's
    a and x outputs); the two differ in non-linear tracking only."""
    from .task import BANDWIDTH_TARGET_HZ

    w = freq_grid(0.05, 3000.0, 1500) if w is None else w
    strategy = linearised(strategy, case, names)
    stable = is_stable(closed_loop_matrix(strategy, case, names))
    G = {n: case.frf(getattr(names, n), w, names=names) for n in ("x", "v", "dp", "a")}
    K = _ctrl_frf(strategy.ctrl, w)[:, 0, :]
    s = 1j * w
    ref = {"x_ref": np.ones_like(s), "v_ref": s, "a_ref": s ** 2}
    Ky = sum(K[:, j] * G[n] for j, n in enumerate(strategy.inputs) if n in MEAS)
    Kr = sum(K[:, j] * ref[n] for j, n in enumerate(strategy.inputs) if n in REFS)
    u = Kr / (1 - Ky)
    Tx = G["x"] * u
    Ta = G["a"] * u / s ** 2
    band = w <= 2 * np.pi * BANDWIDTH_TARGET_HZ
    out = {"stable": stable,
           "loop_u": loop_metrics(-Ky, w, stable).as_dict(),
           "position_bw_3db_hz": bandwidth_3db(w, Tx, 1.0) / (2 * np.pi),
           "position_bw_90deg_hz": phase_bandwidth(w, Tx) / (2 * np.pi),
           "specific_force_bw_3db_hz": bandwidth_3db(w, Ta, 1.0) / (2 * np.pi),
           "specific_force_bw_90deg_hz": phase_bandwidth(w, Ta) / (2 * np.pi),
           "position_gain_min_db": float(20 * np.log10(np.abs(Tx[band]).min())),
           "position_gain_peak_db": float(20 * np.log10(np.abs(Tx).max()))}
    if strategy.dp_loop is not None:
        Cdp = _ctrl_frf(strategy.dp_loop, w)[:, 0, 0]
        out["loop_dp"] = loop_metrics(Cdp * G["dp"], w, stable).as_dict()
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
            for k, v in out.items()}


def track(system, strategy: Strategy, case: PlantCase, reference, t: np.ndarray,
          names: PlantNames = NAMES, saturation: bool = True) -> dict:
    """Non-linear closed-loop simulation of ``reference`` (:mod:`hydrodesign.control.task`)
    from the rest state of ``case``; RMS and peak position error after ``reference.settle()``,
    the simulation (``result``) and the reference x_ref(t) (``x_ref``)."""
    from hydrodesign.core.simulate import simulate

    from .closedloop import controller_component, initial_state, with_controller
    comp = controller_component(strategy.ctrl, strategy.inputs,
                                effects={**strategy.effects, "saturation": saturation},
                                **strategy.params)
    plant = system.flatten()
    cl = with_controller(system, comp, names).flatten()
    fns = reference.functions(case.x)
    inputs = {f"ctrl.{k}": fn for k, fn in fns.items() if k in strategy.inputs}
    # one integrator call per ≤ 0.5 s: over a long record (the 0.1 Hz sine, 20 s) IDAS's
    # consistent-initialisation line search failed on the three-stage-valve model in one call
    # (IDA_LINESEARCH_FAIL), while pieces agree with a single call to 1e-6 of the motion
    chunks = max(1, int(np.ceil((t[-1] - t[0]) / 0.5)))
    res = simulate(cl, t, inputs=inputs, x0=initial_state(cl, case.op, plant), chunks=chunks)
    x = res[names.x]
    import casadi as ca
    xr_fun = ca.Function("xr", [cl.t], [fns["x_ref"](cl.t)])
    xr = np.array(xr_fun(t[None, :])).ravel()
    keep = t >= t[0] + reference.settle()
    e = x[keep] - xr[keep]
    return {"reference": reference.label, "rms_error": float(np.sqrt(np.mean(e ** 2))),
            "max_error": float(np.max(np.abs(e))), "result": res, "x_ref": xr}

"""Trim: the steady state of a DAE at a stated operating point.

Solve ``0 = f(x, z, u, p)``, ``0 = g(x, z, u, p)`` for the states that are not fixed, the
algebraic variables and the *free* inputs (by default ``dae.trim_free``, e.g. the valve command
that holds the piston where it is asked to be), with the named states, inputs and parameters
fixed. A hydraulic actuator is an integrator in position, so a stated piston position is traded
for a free command: the problem stays square.

Method: all unknowns are scaled by their nominal magnitude and every residual row by the largest
entry of its Jacobian row at the start (equilibration). A square problem is solved by Newton
(CasADi ``rootfinder``) and, if Newton fails, by Ipopt; a non-square or singular one (e.g. chamber
pressures undetermined behind a critical-centre valve with no leakage) by Ipopt as the feasible
point closest to the start values, and an overdetermined one (consistent but redundant
equations) by least squares. Either way the result is checked against the unscaled
residuals and a :class:`TrimError` says which equation is not satisfied.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .system import Dae, ModelError


class TrimError(RuntimeError):
    """The steady state could not be found (or the request is ill-posed)."""


@dataclass
class OperatingPoint:
    """A point (x, z, u, p, t) of a DAE, SI values, with name look-up."""

    dae: Dae
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    p: np.ndarray
    t: float = 0.0
    residual: float = 0.0
    fixed: dict[str, float] = field(default_factory=dict)

    def value(self, name: str) -> float:
        """The value of any named quantity (state, input, output, parameter, port variable)."""
        fun = ca.Function("v", [self.dae.x, self.dae.z, self.dae.u, self.dae.p, self.dae.t],
                          [self.dae.expr(name)])
        return float(fun(self.x, self.z, self.u, self.p, self.t))

    def as_dict(self) -> dict[str, float]:
        """States, algebraic variables, inputs and outputs by qualified name."""
        d = self.dae
        out = {s.name: float(v) for s, v in zip(d.states, self.x, strict=True)}
        out.update({s.name: float(v) for s, v in zip(d.algebraics, self.z, strict=True)})
        out.update({s.name: float(v) for s, v in zip(d.inputs, self.u, strict=True)})
        if d.h.numel():
            y = d.function([d.h])(self.x, self.z, self.u, self.p, self.t)
            out.update({s.name: float(v) for s, v in zip(d.outputs, np.ravel(y), strict=True)})
        return out


def _parse_fix(dae: Dae, at: Mapping[str, float]) -> tuple[dict[int, float], dict[int, float],
                                                            dict[int, float]]:
    xs: dict[int, float] = {}
    us: dict[int, float] = {}
    ps: dict[int, float] = {}
    for name, value in at.items():
        try:
            kind, i = dae.kind_of(name)
        except ModelError as err:
            raise TrimError(str(err)) from None
        if kind == "state":
            xs[i] = float(value)
        elif kind == "input":
            us[i] = float(value)
        elif kind == "parameter":
            ps[i] = float(value)
        else:
            raise TrimError(f"cannot fix '{name}' ({kind}): fix states, inputs or parameters")
    return xs, us, ps


def trim(dae: Dae, at: Mapping[str, float] | None = None, free: Iterable[str] | None = None,
         guess: OperatingPoint | Mapping[str, float] | None = None, method: str = "auto",
         tol: float = 1e-8) -> OperatingPoint:
    """The steady state with the states/inputs/parameters in ``at`` fixed (names or aliases).

    ``free``: inputs adjusted to satisfy the equilibrium (default ``dae.trim_free``, minus any
    input fixed in ``at``). ``method``: ``"auto"`` (Newton if square, else Ipopt), ``"newton"``
    or ``"ipopt"``. ``tol``: on the equilibrated residuals (relative to each equation's scale).
    """
    at = dict(at or {})
    fx, fu, fp = _parse_fix(dae, at)
    free_names = list(dae.trim_free if free is None else free)
    free_idx: list[int] = []
    for name in free_names:
        kind, i = dae.kind_of(name)
        if kind != "input":
            raise TrimError(f"free variable '{name}' must be an input (it is a {kind})")
        if i not in fu:
            free_idx.append(i)

    p = np.array(dae.p_values, dtype=float)
    for i, v in fp.items():
        p[i] = v
    x0 = dae.x_start()
    z0 = dae.z_start()
    u0 = dae.u_default()
    if isinstance(guess, OperatingPoint):
        x0, z0, u0 = guess.x.copy(), guess.z.copy(), guess.u.copy()
    elif guess:
        for name, v in guess.items():
            kind, i = dae.kind_of(name)
            {"state": x0, "algebraic": z0, "input": u0}[kind][i] = float(v)
    for i, v in fx.items():
        x0[i] = v
    for i, v in fu.items():
        u0[i] = v

    nx, nz = dae.x.numel(), dae.z.numel()
    x_free = [i for i in range(nx) if i not in fx]
    sx, sz, su = dae.x_nominal(), dae.z_nominal(), dae.u_nominal()

    # unknowns w (scaled): free states, all algebraics, free inputs
    w = ca.SX.sym("w", len(x_free) + nz + len(free_idx))
    x_expr = [ca.SX(x0[i]) for i in range(nx)]
    for k, i in enumerate(x_free):
        x_expr[i] = w[k] * sx[i]
    z_expr = [w[len(x_free) + k] * sz[k] for k in range(nz)]
    u_expr = [ca.SX(u0[i]) for i in range(dae.u.numel())]
    for k, i in enumerate(free_idx):
        u_expr[i] = w[len(x_free) + nz + k] * su[i]
    X = ca.vertcat(*x_expr) if nx else ca.SX(0, 1)
    Z = ca.vertcat(*z_expr) if nz else ca.SX(0, 1)
    U = ca.vertcat(*u_expr) if dae.u.numel() else ca.SX(0, 1)
    res = ca.vertcat(dae.f, dae.g)
    res = ca.substitute(res, ca.vertcat(dae.x, dae.z, dae.u, dae.p, dae.t),
                        ca.vertcat(X, Z, U, ca.DM(p), ca.DM(0.0)))
    w0 = np.concatenate([x0[x_free] / sx[x_free], z0 / sz if nz else [],
                         u0[free_idx] / su[free_idx]]).astype(float)
    if res.numel() == 0:
        return OperatingPoint(dae, x0, z0, u0, p, fixed=dict(at))

    jac0 = np.array(ca.Function("J", [w], [ca.jacobian(res, w)])(w0))
    row = np.max(np.abs(jac0), axis=1) if jac0.size else np.ones(res.numel())
    labels = dae.state_names + [f"algebraic equation {k}" for k in range(nz)]
    dead = [labels[k] for k in np.flatnonzero(row == 0)]
    if dead:
        raise TrimError(f"trim of {dae.name}: equation(s) of {dead} do not depend on any unknown "
                        f"at the start point; fix fewer states or free another input")
    res_s = res / ca.DM(row)
    F = ca.Function("res", [w], [res_s])
    square = res.numel() == w.numel()
    if method not in ("auto", "newton", "ipopt"):
        raise TrimError(f"unknown trim method '{method}' (auto, newton, ipopt)")
    if method == "newton" and not square:
        raise TrimError(f"Newton needs a square problem: {res.numel()} equations, {w.numel()} "
                        f"unknowns; fix {'more' if w.numel() > res.numel() else 'fewer'} "
                        f"quantities or use method='ipopt'")

    sol: np.ndarray | None = None
    errors: list[str] = []
    if square and method in ("auto", "newton"):
        try:
            rf = ca.rootfinder("rf", "newton", F, {"abstol": tol, "max_iter": 100,
                                                   "error_on_fail": True})
            sol = np.ravel(np.array(rf(w0)))
        except RuntimeError as err:
            errors.append(f"Newton: {str(err).splitlines()[-1][:120]}")
            sol = None
        if sol is not None and np.max(np.abs(np.ravel(F(sol)))) > 10 * tol:
            errors.append("Newton: did not reach the tolerance")
            sol = None
    if sol is None and method in ("auto", "ipopt"):
        if res.numel() > w.numel():
            # more equations than unknowns (consistent but redundant, e.g. a blocked actuator
            # with pressures fixed): least squares on the equilibrated residuals
            nlp = {"x": w, "f": 0.5 * ca.sumsqr(res_s) + 0.5 * 1e-12 * ca.sumsqr(w - w0)}
            lbg = ubg = []
        else:
            nlp = {"x": w, "f": 0.5 * 1e-6 * ca.sumsqr(w - w0), "g": res_s}
            lbg = ubg = 0
        solver = ca.nlpsol("trim", "ipopt", nlp, {
            "ipopt.print_level": 0, "print_time": False, "ipopt.tol": tol * 1e-2,
            "ipopt.constr_viol_tol": tol, "ipopt.max_iter": 500, "ipopt.sb": "yes"})
        out = solver(x0=w0, lbg=lbg, ubg=ubg)
        status = solver.stats()["return_status"]
        cand = np.ravel(np.array(out["x"]))
        if np.max(np.abs(np.ravel(F(cand)))) <= 10 * tol:
            sol = cand
        else:
            errors.append(f"Ipopt: {status}")
            sol_fail = cand
            r = np.abs(np.ravel(F(sol_fail)))
            worst = int(np.argmax(r))
            raise TrimError(
                f"trim of {dae.name} did not converge ({'; '.join(errors)}); worst residual "
                f"{r[worst]:.3g} in the equation of {labels[worst]}; check the operating point "
                f"{dict(at)} (is it reachable? e.g. a load the supply pressure cannot hold)")
    if sol is None:
        raise TrimError(f"trim of {dae.name} did not converge ({'; '.join(errors)})")

    x = x0.copy()
    x[x_free] = sol[:len(x_free)] * sx[x_free]
    z = sol[len(x_free):len(x_free) + nz] * sz
    u = u0.copy()
    u[free_idx] = sol[len(x_free) + nz:] * su[free_idx]
    resid = float(np.max(np.abs(np.ravel(F(sol)))))
    return OperatingPoint(dae, x, z, u, p, residual=resid, fixed=dict(at))


def consistent_algebraics(dae: Dae, x: np.ndarray, u: np.ndarray, p: np.ndarray,
                          z_guess: np.ndarray | None = None, t: float = 0.0,
                          tol: float = 1e-10) -> np.ndarray:
    """Solve ``0 = g(x, z, u, p, t)`` for z (consistent initial values for IDAS)."""
    nz = dae.z.numel()
    if nz == 0:
        return np.zeros(0)
    sz = dae.z_nominal()
    zs = ca.SX.sym("zs", nz)
    g = ca.substitute(dae.g, ca.vertcat(dae.x, dae.z, dae.u, dae.p, dae.t),
                      ca.vertcat(ca.DM(x), zs * ca.DM(sz), ca.DM(u), ca.DM(p), ca.DM(t)))
    z0 = (dae.z_start() if z_guess is None else np.asarray(z_guess)) / sz
    jac = np.array(ca.Function("J", [zs], [ca.jacobian(g, zs)])(z0))
    row = np.max(np.abs(jac), axis=1)
    row[row == 0] = 1.0
    G = ca.Function("g", [zs], [g / ca.DM(row)])
    try:
        rf = ca.rootfinder("rfz", "newton", G, {"abstol": tol, "max_iter": 100,
                                                "error_on_fail": True})
        return np.ravel(np.array(rf(z0))) * sz
    except RuntimeError as err:
        raise TrimError(f"no consistent algebraic variables of {dae.name} at the initial state: "
                        f"{str(err).splitlines()[-1][:120]}") from None

"""The operating points' steady states as equality constraints of the grey-box NLP (:mod:`.fit`).

Every operating point of the fit (setup ``valve``: the valve alone at zero command; setup
``actuator``: the piston at a measured position) has its trim x₀(θ) in the NLP: the unknowns
w (the free states, the algebraic variables and the free input, each scaled by its nominal
value) satisfy f(x₀, z₀, u₀; θ) = 0, g(x₀, z₀, u₀; θ) = 0 with the piston position fixed and
the command free, as in :func:`hydrodesign.core.trim.trim`; the residuals are divided by row
scales (the row maxima of their Jacobian at the start, the equilibration that ``trim`` uses),
which are NLP data so that a restart rescales them without a new NLP.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from hydrodesign.core.system import Dae
from hydrodesign.core.trim import trim

from .points import FitPoint
from .rig import valve_alone


@dataclasses.dataclass
class TrimGroup:
    """One operating point: its DAE, trim unknowns ``w`` (scaled) and the state, input and
    algebraic expressions in them, the trim residuals divided by the data symbols ``rows``,
    and the numeric functions of its start (:func:`trim_start`)."""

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


def point_key(pt: FitPoint) -> tuple:
    """The operating point of a fit point: (setup, piston position to 0.1 mm or None)."""
    return (pt.setup, None if pt.position is None else round(pt.position, 4))


def trim_group(full: Dae, key: tuple, tag: str, points: Sequence[FitPoint],
               columns: Mapping[str, str], valve: str, theta: ca.SX, p: ca.SX,
               start_vec: ca.SX) -> TrimGroup:
    """The symbolic part of the operating point ``key`` of the model ``full``: the scaled
    trim unknowns w, the state, algebraic and input expressions in w, and the trim residuals
    divided by row scales that are NLP data. The valve alone (:func:`~.rig.valve_alone`)
    keeps the outputs of the ``valve`` points among ``points``."""
    setup, pos = key
    if setup == "valve":
        outs = sorted({columns[pt.output] for pt in points if pt.setup == "valve"})
        dae = valve_alone(full, valve, outs)
        fixed_u = {0: 0.0}
        free_u: list[int] = []
        fixed_x: dict[int, float] = {}
    else:
        dae = full
        ku, iu = dae.kind_of(columns["u"])
        kx, ix = dae.kind_of(columns["x_p"])
        fixed_x = {ix: float(pos)}
        free_u = [iu]
        fixed_u = {i: float(v) for i, v in enumerate(dae.u_default()) if i != iu}
    sx, sz, su = dae.x_nominal(), dae.z_nominal(), dae.u_nominal()
    nx, nz, nu = dae.x.numel(), dae.z.numel(), dae.u.numel()
    x_free = [i for i in range(nx) if i not in fixed_x]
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
    return TrimGroup(key, dae, X, U, w, res / rows, Z, rows,
                     ca.Function("J", [w, theta, start_vec], [ca.jacobian(res, w)]),
                     ca.Function("wn", [w, theta, start_vec], [X, Z, U]),
                     fixed_u, free_u, x_free)


def trim_start(grp: TrimGroup, columns: Mapping[str, str], p_start: np.ndarray,
               start_vec: np.ndarray, n_theta: int) -> tuple[np.ndarray, np.ndarray]:
    """(w₀, row scales) of a group at the start parameters ``p_start``: the trim there
    (the valve alone rests at zero), scaled by the nominal values, and the row maxima of the
    trim residuals' Jacobian there."""
    dae = grp.dae
    setup, pos = grp.key
    if setup == "valve":
        x0n, z0n, u0n = np.zeros(dae.x.numel()), np.zeros(dae.z.numel()), \
            np.zeros(dae.u.numel())
    else:
        op = trim(dataclasses.replace(dae, p_values=p_start),
                  at={columns["x_p"]: float(pos), **{dae.inputs[i].name: v
                                                     for i, v in grp.fixed_u.items()}},
                  free=[columns["u"]])
        x0n, z0n, u0n = op.x, op.z, op.u
    sx, sz, su = dae.x_nominal(), dae.z_nominal(), dae.u_nominal()
    x_free, free_u, nz = grp.x_free, grp.free_u, dae.z.numel()
    w0 = np.concatenate([x0n[x_free] / sx[x_free], z0n / sz if nz else [],
                         u0n[free_u] / su[free_u]]).astype(float)
    # equilibrate the rows at the start (as trim does)
    jac0 = np.array(grp.jac(w0, np.ones(n_theta), start_vec))
    row = np.max(np.abs(jac0), axis=1)
    row[row == 0] = 1.0
    return w0, row

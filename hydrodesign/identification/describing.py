"""The equivalent linearisation of the fit's model at a point (PHYSICS.md §5): the linear
blocks with the algebraic part eliminated, their describing functions over one period of the
spool motion (Gelb & Vander Velde 1968; the pilot-flow limit and the piston velocity through
their first harmonics), and the real 2n system of the lifted FRF."""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca
import numpy as np

from hydrodesign.core.system import Dae


def _linear_blocks(dae: Dae, outputs: Sequence[str], u_index: int):
    """A, B, C, D (SX, functions of x, z, u, p) with the algebraic part eliminated."""
    h = ca.vertcat(*[dae.expr(o) for o in outputs])
    fx, fu = ca.jacobian(dae.f, dae.x), ca.jacobian(dae.f, dae.u)[:, u_index]
    hx, hu = ca.jacobian(h, dae.x), ca.jacobian(h, dae.u)[:, u_index]
    if dae.z.numel():
        gz = ca.jacobian(dae.g, dae.z)
        fz, hz = ca.jacobian(dae.f, dae.z), ca.jacobian(h, dae.z)
        gx, gu = ca.jacobian(dae.g, dae.x), ca.jacobian(dae.g, dae.u)[:, u_index]
        sx, su = ca.solve(gz, gx), ca.solve(gz, gu)
        fx, fu, hx, hu = fx - fz @ sx, fu - fz @ su, hx - hz @ sx, hu - hz @ su
    return fx, fu, hx, hu


#: nodes of the describing-function quadrature over one period of the spool motion
DF_NODES = 12
#: nodes of the pilot-flow-limit describing function (a sharper corner than the port flows)
PILOT_NODES = 24
#: nodes of the piston-velocity describing function (midpoint rule on f(V sin θ)·sin θ: for a
#: relay the integrand is F_c|sin θ|, kinks at the interval ends only, error ≈ 0.2 %)
VELOCITY_NODES = 24


def _equivalent(lin: ca.Function, X, Z, U, p, im: int | None, amp: float,
                rate: tuple[int, object, ca.Function] | None = None,
                rate_nodes: int = 0, co: Sequence[tuple[int, complex]] = (),
                vel: tuple[int, float, ca.Function] | None = None) -> list:
    """A, B, C, D of the equivalent (describing-function) linearisation for a sinusoidal spool
    motion of amplitude ``amp`` about the operating point (Gelb & Vander Velde 1968): the
    Jacobians are averaged over the phase θ of x_m = x_m0 + amp·sin θ, the spool column with
    the weight 2cos²θ (the exact first-harmonic gain of a static non-linearity,
    N = (1/π)∫q'(a sin θ)cos²θ dθ), every other column with the mean (the cycle-averaged
    slope, e.g. the valve's pressure-flow coefficient K_c, which grows with the opening).
    ``amp = 0``: the plain Jacobians at the operating point. ``co = [(j, c), ...]``: states
    that move with the spool over the averaging, x_j = x_j0 + |c|·amp·sin(θ + arg c) (the
    chamber pressures, with c their measured first harmonic relative to the spool's: a
    two-input describing function, the pressure swing changing the flow gain over the cycle).

    ``rate = (iy, A, col)``: in addition the column of state ``iy`` (the pilot flow that drives
    the main spool through the pilot-flow limit) is replaced by its describing-function gain
    for a sinusoid of amplitude ``A`` (an expression: :class:`GreyBoxFit` solves it from the
    measured spool amplitude), the same 2cos²θ weight over ``rate_nodes`` nodes with only that
    state varied (the saturation depends on it alone). ``col(x, z, u, p)`` gives that column
    of A and C (the algebraic equations must not depend on the state, so that elimination
    leaves the column as it is).

    ``vel = (iv, V, fh)``: the column of the piston-velocity state ``iv`` is replaced by the
    first-harmonic (secant) gain of the state derivatives and outputs ``fh(x, z, u, p) = [f, h]``
    for a velocity sinusoid of amplitude ``V`` about the operating point, only that state
    varied: N(V) = (1/(πV))∫₀^{2π} f(v₀ + V sin θ) sin θ dθ (Gelb & Vander Velde 1968), which is
    b + 4F_c/(πV) for viscous plus Coulomb friction, where the Jacobian at v = 0 would give
    the smoothing slope F_c/v_smooth (a damper orders of magnitude too stiff). Exact for a
    friction that depends on the velocity alone; the algebraic equations must not depend on
    the velocity (as for ``rate``)."""
    mats = _spool_equivalent(lin, X, Z, U, p, im, amp, co)
    if rate is not None:
        mats = _rate_column(mats, X, Z, U, p, rate, rate_nodes)
    if vel is not None:
        iv, v_amp, fh = vel
        fa, fc = 0, 0
        for k in range(VELOCITY_NODES):
            th = 2 * math.pi * (k + 0.5) / VELOCITY_NODES
            Xk = ca.vertcat(X[:iv], X[iv] + v_amp * math.sin(th), X[iv + 1:])
            f_k, h_k = fh(Xk, Z, U, p)
            w = 2.0 * math.sin(th) / (VELOCITY_NODES * v_amp)
            fa, fc = fa + f_k * w, fc + h_k * w
        A, B, C, D = mats
        A = ca.horzcat(A[:, :iv], fa, A[:, iv + 1:])
        C = ca.horzcat(C[:, :iv], fc, C[:, iv + 1:])
        mats = [A, B, C, D]
    return mats


def _spool_equivalent(lin: ca.Function, X, Z, U, p, im: int | None, amp: float,
                      co: Sequence[tuple[int, complex]]) -> list:
    """The spool part of :func:`_equivalent`."""
    if im is None or amp <= 0.0:
        mats = list(lin(X, Z, U, p))
    else:
        acc = None
        col = None
        for k in range(DF_NODES):
            th = 2 * math.pi * (k + 0.5) / DF_NODES
            Xk = ca.vertcat(X[:im], X[im] + amp * math.sin(th), X[im + 1:])
            for j, cj in co:
                Xk = ca.vertcat(Xk[:j], Xk[j] + abs(cj) * amp * math.sin(th + np.angle(cj)),
                                Xk[j + 1:])
            mk = lin(Xk, Z, U, p)
            wc = 2 * math.cos(th) ** 2 - 1.0
            acc = [m / DF_NODES for m in mk] if acc is None else \
                [a + m / DF_NODES for a, m in zip(acc, mk, strict=True)]
            cc = [mk[0][:, im] * wc / DF_NODES, mk[2][:, im] * wc / DF_NODES]
            col = cc if col is None else [col[0] + cc[0], col[1] + cc[1]]
        A, B, C, D = acc
        A = ca.horzcat(A[:, :im], A[:, im] + col[0], A[:, im + 1:])
        C = ca.horzcat(C[:, :im], C[:, im] + col[1], C[:, im + 1:])
        mats = [A, B, C, D]
    return mats


def _rate_column(mats: list, X, Z, U, p, rate: tuple[int, object, ca.Function],
                 rate_nodes: int) -> list:
    """The pilot-flow-limit part of :func:`_equivalent`."""
    iy, amp_y, colf = rate
    n = rate_nodes or DF_NODES
    ca_col, cc_col = 0, 0
    for k in range(n):
        th = 2 * math.pi * (k + 0.5) / n
        Xk = ca.vertcat(X[:iy], X[iy] + amp_y * math.sin(th), X[iy + 1:])
        a_k, c_k = colf(Xk, Z, U, p)
        w = 2 * math.cos(th) ** 2 / n
        ca_col = ca_col + a_k * w
        cc_col = cc_col + c_k * w
    A, B, C, D = mats
    A = ca.horzcat(A[:, :iy], ca_col, A[:, iy + 1:])
    C = ca.horzcat(C[:, :iy], cc_col, C[:, iy + 1:])
    return [A, B, C, D]


def _first_harmonic(f: ca.Function, X, Z, U, p, iy: int, amp_y, n: int):
    """First-harmonic (sine) amplitude of f(x with x_iy = x_iy0 + amp_y sin θ) over θ."""
    acc = 0
    for k in range(n):
        th = 2 * math.pi * (k + 0.5) / n
        Xk = ca.vertcat(X[:iy], X[iy] + amp_y * math.sin(th), X[iy + 1:])
        acc = acc + f(Xk, Z, U, p) * (2.0 * math.sin(th) / n)
    return acc


def _first_harmonic_function(f: ca.Function, iy: int) -> ca.Function:
    """:func:`_first_harmonic` of ``f`` over state ``iy`` as one Function of (x, z, u, p,
    amplitude), for repeated numeric evaluation (one call instead of ``PILOT_NODES``)."""
    x, z, u, p = f.mx_in()
    a = ca.MX.sym("a")
    return ca.Function("fh", [x, z, u, p, a],
                       [_first_harmonic(f, x, z, u, p, iy, a, PILOT_NODES)])


def _frf_system(A, B, s: np.ndarray, omega: float):
    """(M, rhs) of the real 2n system [−A_s, −ωI; ωI, −A_s][X_r; X_i] = [B_s; 0] for
    (jωI − A)X = B with the states scaled by ``s`` (A_s = S⁻¹AS, B_s = S⁻¹B)."""
    S, Si = ca.diag(ca.DM(s)), ca.diag(ca.DM(1.0 / s))
    As, Bs = Si @ A @ S, Si @ B
    n = A.shape[0]
    eye = ca.DM.eye(n)
    M = ca.vertcat(ca.horzcat(-As, -omega * eye), ca.horzcat(omega * eye, -As))
    return M, ca.vertcat(Bs, ca.DM.zeros(n, 1))

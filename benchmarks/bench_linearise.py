"""Benchmark: linearise the embedded default and compute a 1000-point Bode, exact vs. finite
differences.

hydrodesign takes every Jacobian block from CasADi (exact) and eliminates the algebraic part;
the baseline builds the same A, B, C, D by central finite differences of the numeric f, g, h
(step √ε·max(|v|, nominal) per variable), then both compute the same 1000-point Bode. Printed: the
largest relative discrepancy between the two A matrices (what finite differences get wrong), the
Bode difference, and last the ratio of wall-clock times measured in this run.

    python benchmarks/bench_linearise.py
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from hydrodesign.core.frequency import bode, freqresp
from hydrodesign.core.linearise import linearise
from hydrodesign.core.trim import trim
from hydrodesign.modelfile import load_model

F = np.logspace(-1, 3, 1000)


def fd_linearise(dae, op, out_names, in_names):
    """A, B, C, D by central differences (the algebraic part solved by finite-difference g_z)."""
    fun = ca.Function("fgh", [dae.x, dae.z, dae.u, dae.p, dae.t],
                      [dae.f, dae.g, ca.vertcat(*[dae.expr(n) for n in out_names])])

    def ev(x, z, u):
        f, g, h = fun(x, z, u, op.p, op.t)
        return (np.ravel(np.array(f)), np.ravel(np.array(g)), np.ravel(np.array(h)))

    def jac(which):
        base = {"x": op.x, "z": op.z, "u": op.u}[which]
        nom = {"x": dae.x_nominal(), "z": dae.z_nominal(), "u": dae.u_nominal()}[which]
        cols_f, cols_g, cols_h = [], [], []
        for i in range(base.size):
            h = np.sqrt(np.finfo(float).eps) * max(abs(base[i]), nom[i])
            vp, vm = base.copy(), base.copy()
            vp[i] += h
            vm[i] -= h
            args_p = {"x": op.x, "z": op.z, "u": op.u, which: vp}
            args_m = {"x": op.x, "z": op.z, "u": op.u, which: vm}
            fp, gp, hp = ev(args_p["x"], args_p["z"], args_p["u"])
            fm, gm, hm = ev(args_m["x"], args_m["z"], args_m["u"])
            cols_f.append((fp - fm) / (2 * h))
            cols_g.append((gp - gm) / (2 * h))
            cols_h.append((hp - hm) / (2 * h))
        shape = lambda cols, n: np.column_stack(cols) if cols else np.zeros((n, 0))  # noqa: E731
        return (shape(cols_f, dae.x.numel()), shape(cols_g, dae.z.numel()),
                shape(cols_h, len(out_names)))

    fx, gx, hx = jac("x")
    fz, gz, hz = jac("z")
    fu, gu, hu = jac("u")
    A, B, C, D = fx, fu, hx, hu
    if dae.z.numel():
        A = A - fz @ np.linalg.solve(gz, gx)
        B = B - fz @ np.linalg.solve(gz, gu)
        C = C - hz @ np.linalg.solve(gz, gx)
        D = D - hz @ np.linalg.solve(gz, gu)
    idx = [dae.kind_of(n)[1] for n in in_names]
    return A, B[:, idx], C, D[:, idx]


def main() -> None:
    system, info = load_model(None)
    dae = system.flatten()
    stroke = dae.parameter_value(dae.canonical("x").split(".")[0] + ".stroke")
    op = trim(dae, at={"x": 0.5 * stroke})
    outs, ins = ["x"], ["u"]

    t0 = time.perf_counter()
    ss = linearise(dae, op, inputs=ins, outputs=outs)
    fr = bode(ss, "u", "x", F)
    t_exact = time.perf_counter() - t0

    t0 = time.perf_counter()
    A, B, C, D = fd_linearise(dae, op, [dae.canonical(n) for n in outs],
                              [dae.canonical(n) for n in ins])
    h_fd = freqresp(A, B, C, D, F)[0, 0]
    t_fd = time.perf_counter() - t0

    A_ex = np.asarray(ss.A)
    scale = np.maximum(np.abs(A_ex), 1e-300)
    nz = np.abs(A_ex) > 1e-9 * np.max(np.abs(A_ex))
    rel = np.abs(A - A_ex)[nz] / scale[nz]
    worst = np.unravel_index(np.argmax(np.where(nz, np.abs(A - A_ex) / scale, 0)), A.shape)
    names = dae.state_names
    print(f"model: {info.name}, {A.shape[0]} states, Bode at {F.size} points")
    print(f"largest relative Jacobian discrepancy (A, finite differences vs exact): "
          f"{rel.max():.2e} at d({names[worst[0]]})/d({names[worst[1]]})")
    db = np.max(np.abs(20 * np.log10(np.abs(h_fd) / np.abs(fr.h))))
    print(f"largest Bode magnitude difference: {db:.2e} dB")
    print(f"ratio finite-difference/exact wall time: {t_fd / t_exact:.2f}")


if __name__ == "__main__":
    main()

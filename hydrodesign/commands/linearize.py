"""``hydrodesign linearize [MODEL] --at ... [--output Y ...] [--json FILE] [--mat FILE]``: the
linear model A, B, C, D at an operating point, its modes and pole map."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..errors import InputError
from ..io import atomic_path, atomic_write
from .shared import Progress, load, name_of_kind, operating_point, save_png, wrote


def register(subparsers: argparse._SubParsersAction, parents: dict) -> None:
    p = subparsers.add_parser("linearize", aliases=["linearise"],
                              parents=[parents[k] for k in ("common", "model", "at", "lines")],
                              help="linear model A, B, C, D at an operating point")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--output", nargs="+", action="extend", default=None, metavar="Y",
                   help="outputs of the linear model (default: all outputs)")
    p.add_argument("--json", metavar="FILE", help="write A, B, C, D, names and operating "
                   "point as JSON")
    p.add_argument("--mat", metavar="FILE", help="write the same as a MATLAB .mat file")
    p.add_argument("--modes", metavar="FILE.csv", help="write the modal table (frequency, "
                   "damping, eigenvalue, participating states) as CSV")
    p.add_argument("--png", metavar="FILE", help="write the pole map")
    p.set_defaults(func=cmd_linearize)


def cmd_linearize(args: argparse.Namespace) -> int:
    """``hydrodesign linearize``."""
    from ..core.linearise import linearise

    progress = Progress(3, "linearize")
    try:
        _, info, dae = load(args)
        progress.step("loaded")
        outputs = None if args.output is None else [
            name_of_kind(dae, n, None, "--output") for n in args.output]
        op = operating_point(args, info, dae, progress)
        ss = linearise(dae, op, outputs=outputs)
        progress.step("linearised")
    finally:
        progress.close()
    from ..core.frequency import modal_table

    A = np.asarray(ss.A, dtype=float)
    eig = np.linalg.eigvals(A) if A.size else np.zeros(0)
    print(f"linear model of {info.name}: {ss.nstates} states, {ss.ninputs} inputs, "
          f"{ss.noutputs} outputs")
    if eig.size:
        fastest = np.max(np.abs(eig)) / (2 * np.pi)
        print(f"  eigenvalues: {eig.size}, max |λ|/2π = {fastest:.4g} Hz, "
              f"max Re λ = {np.max(eig.real):.4g} 1/s")
        table = modal_table(ss)
        print("modes (slowest first):")
        print(table.to_text())
        if args.modes:
            table.to_csv(args.modes)
    elif args.modes or args.png:
        raise InputError(f"--modes/--png: {info.name} has no states")
    write_linear(ss, op, info, args.json, args.mat)
    wrote(args.modes)
    if args.png:
        save_png(lambda: _pole_map(table, info.name), args.png)
    return 0


def _pole_map(table, title: str):
    """The poles in the s-plane (symlog axes: they span 1e-8 … 1e5 1/s), labelled by the
    leading state of each mode."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for k, m in enumerate(table.modes):
        lam = m.eigenvalue
        ys = [lam.imag, -lam.imag] if m.is_oscillatory else [0.0]
        ax.plot([lam.real] * len(ys), ys, "x", markersize=8)
        below = not m.is_oscillatory and k % 2  # real poles' labels alternate above/below
        ax.annotate(f"{m.states[0][0]} ({m.freq_hz:.3g} Hz)", (lam.real, abs(lam.imag)),
                    fontsize=7, xytext=(4, -12 if below else 4), textcoords="offset points")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.axvline(0.0, color="0.5", linewidth=0.8)
    ax.set_xlabel("Re λ [1/s]")
    ax.set_ylabel("Im λ [rad/s]")
    ax.set_title(f"poles of {title}")
    ax.grid(True, alpha=0.3)
    return fig


def write_linear(ss, op, info, json_path: str | None, mat_path: str | None,
                 extra: dict | None = None) -> None:
    """Write a linear model (A, B, C, D, names, operating point, model) as JSON and/or .mat;
    ``extra`` adds entries (e.g. a reduction's error) to both."""
    from ..core.linearise import dotted

    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    states, inputs, outputs = ([dotted(n) for n in labels] for labels in
                               (ss.state_labels, ss.input_labels, ss.output_labels))
    point = op.as_dict()
    if json_path:
        data = {"A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(),
                "states": states, "inputs": inputs, "outputs": outputs,
                "operating_point": point,
                "model": {"name": info.name, "path": info.path, "sha256": info.sha256},
                **(extra or {})}
        with atomic_write(json_path) as fh:
            json.dump(data, fh, indent=1)
        wrote(json_path)
    if mat_path:
        import scipy.io

        names = list(point)
        mat = {"A": A, "B": B, "C": C, "D": D,
               "states": np.array(states, dtype=object),
               "inputs": np.array(inputs, dtype=object),
               "outputs": np.array(outputs, dtype=object),
               # MATLAB field names cannot hold dots: "actuator.x" -> "actuator__x"
               "operating_point": {n.replace(".", "__"): point[n] for n in names},
               "operating_point_names": np.array(names, dtype=object),
               "operating_point_values": np.array([point[n] for n in names]),
               "model": info.name, "sha256": info.sha256, **(extra or {})}
        with atomic_path(mat_path) as tmp:
            scipy.io.savemat(tmp, mat, appendmat=False, long_field_names=True)
        wrote(mat_path)

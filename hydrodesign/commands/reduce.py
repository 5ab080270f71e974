"""``hydrodesign reduce [MODEL] (--order N | --fmax F) [--method balanced|modal] [--truncate]
[--input U...] [--output Y...] [--json FILE] [--mat FILE]``: a reduced linear model and its error.

The model is linearised at its operating point (``--at``, ``--free``, ``--lines`` as for
``linearize``), from ``--input`` to ``--output`` (default: all), and reduced
(:mod:`hydrodesign.core.reduce`):

- ``balanced`` (default): balanced truncation to ``--order`` states (integrators and unstable
  modes kept exactly, uncontrollable/unobservable states removed first), the discarded states
  residualised (exact DC gain) or with ``--truncate`` truncated; its error bound
  2 Σ(discarded Hankel singular values) is printed with the error;
- ``modal``: the modes up to ``--fmax`` (or the ``--order`` slowest states) kept, the fast ones
  replaced by their static gain.

The error is ‖G − G_r‖∞, the largest singular value of the difference on a logarithmic grid
from 1e-3 Hz to ten times the fastest mode (2000 points), absolute and relative to ‖G‖∞ on the
same grid. The written file has the form of ``linearize --json/--mat`` plus ``reduction``
(method, order, hinf_error, hinf_relative, error_bound).
"""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import InputError


def register(subparsers, parents: dict[str, argparse.ArgumentParser]) -> None:
    """Add the ``reduce`` sub-command."""
    p = subparsers.add_parser("reduce", parents=[parents["common"], parents["model"],
                                                 parents["at"], parents["lines"]],
                              help="reduced linear model (balanced or modal truncation) and "
                                   "its H∞ error")
    size = p.add_mutually_exclusive_group(required=True)
    size.add_argument("--order", type=int, metavar="N", help="number of states to keep")
    size.add_argument("--fmax", metavar="F", help="modal: keep the modes up to F (Hz)")
    p.add_argument("--method", choices=["balanced", "modal"], default="balanced")
    p.add_argument("--truncate", action="store_true",
                   help="balanced: truncate instead of residualising (exact at high "
                        "frequency instead of at DC)")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--input", nargs="+", action="extend", default=None, metavar="U",
                   help="inputs of the linear model (default: all inputs)")
    p.add_argument("--output", nargs="+", action="extend", default=None, metavar="Y",
                   help="outputs of the linear model (default: all outputs)")
    p.add_argument("--json", metavar="FILE", help="write the reduced model as JSON")
    p.add_argument("--mat", metavar="FILE", help="write the reduced model as a .mat file")
    p.set_defaults(func=cmd_reduce)


def hinf_on_grid(full, reduced) -> tuple[float, float]:
    """(‖G − G_r‖∞, ‖G‖∞) on the grid of the module docstring."""
    from ..core.frequency import freqresp

    mats = [[np.asarray(m, dtype=float) for m in (g.A, g.B, g.C, g.D)] for g in (full, reduced)]
    lam = np.linalg.eigvals(mats[0][0]) if full.nstates else np.zeros(1)
    f = np.geomspace(1e-3, max(10.0 * np.max(np.abs(lam)) / (2 * np.pi), 1.0), 2000)
    G, R = (freqresp(*m, f) for m in mats)
    sv = lambda H: np.linalg.svd(np.moveaxis(H, 2, 0), compute_uv=False)  # noqa: E731
    return float(np.max(sv(G - R))), float(np.max(sv(G)))


def cmd_reduce(args: argparse.Namespace) -> int:
    """``hydrodesign reduce``."""
    from ..core.linearise import linearise
    from ..core.reduce import balanced_realisation, balanced_truncation, modal_truncation
    from .linearize import write_linear
    from .shared import cli_quantity, load, name_of_kind, operating_point

    if args.order is not None and args.order < 0:
        raise InputError(f"--order {args.order}: must be 0 or more")
    if args.fmax is not None and args.method != "modal":
        raise InputError(f"--fmax {args.fmax}: only with --method modal (balanced truncation "
                         f"takes --order)")
    if args.truncate and args.method != "balanced":
        raise InputError("--truncate: only with --method balanced")
    _, info, dae = load(args)
    inputs = None if args.input is None else [
        name_of_kind(dae, n, ("input",), "--input") for n in args.input]
    outputs = None if args.output is None else [
        name_of_kind(dae, n, None, "--output") for n in args.output]
    op = operating_point(args, info, dae)
    ss = linearise(dae, op, inputs=inputs, outputs=outputs)
    if args.order is not None and args.order > ss.nstates:
        raise InputError(f"--order {args.order}: the linear model has {ss.nstates} states")
    bound = None
    try:
        if args.method == "balanced":
            red = balanced_truncation(ss, args.order, dc_match=not args.truncate)
            bound = balanced_realisation(ss).error_bound(red.nstates)
        elif args.fmax is not None:
            red = modal_truncation(ss, f_max_hz=cli_quantity(args.fmax, "Hz", "--fmax"))
        else:
            red = modal_truncation(ss, order=args.order)
    except ValueError as err:
        raise InputError(f"reduce: {err}") from None
    err, norm = hinf_on_grid(ss, red)
    how = {"balanced": "balanced truncation, " + ("truncated" if args.truncate
                                                  else "residualised (exact DC gain)"),
           "modal": "modal truncation, fast modes as their static gain"}[args.method]
    print(f"{info.name}: {ss.nstates} states reduced to {red.nstates} ({how})")
    print(f"  H∞ error {err:.4g} ({err / norm:.3g} of ‖G‖∞ = {norm:.4g})"
          + (f", bound 2Σσ = {bound:.4g}" if bound is not None else ""))
    extra = {"reduction": {"method": args.method, "order": red.nstates,
                           "full_order": ss.nstates, "hinf_error": err,
                           "hinf_relative": err / norm,
                           "error_bound": bound if bound is not None else float("nan")}}
    write_linear(red, op, info, args.json, args.mat, extra)
    return 0

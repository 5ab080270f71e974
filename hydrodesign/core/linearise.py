"""Linearisation: exact Jacobians from CasADi, algebraic variables eliminated (index 1).

At an operating point (x₀, z₀, u₀), with every block an exact CasADi Jacobian (PHYSICS.md §9):

    A = f_x − f_z g_z⁻¹ g_x,   B = f_u − f_z g_z⁻¹ g_u,
    C = h_x − h_z g_z⁻¹ g_x,   D = h_u − h_z g_z⁻¹ g_u.

The result is a ``control.StateSpace`` named after the DAE's states, inputs and outputs, so the
user can go on with python-control. python-control reserves ``.`` for ``system.signal`` in
``interconnect``, so there the qualified names are written with ``:`` (``actuator:x``);
:func:`control_name` and :func:`dotted` convert, and every hydrodesign analysis accepts both.
Outputs may be any named quantity of the DAE (states, outputs, eliminated port pressures and
flows).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import control
import numpy as np

from .system import Dae
from .trim import OperatingPoint


def control_name(name: str) -> str:
    """hydrodesign's ``actuator.x`` as a python-control signal name ``actuator:x``."""
    return name.replace(".", ":")


def dotted(label: str) -> str:
    """A python-control signal name ``actuator:x`` back as hydrodesign's ``actuator.x``."""
    return label.replace(":", ".")


class LinearisationError(RuntimeError):
    """The algebraic part is singular at the operating point (not index 1 there)."""


def jacobian_blocks(dae: Dae, op: OperatingPoint, outputs: Sequence[str]) -> dict[str, np.ndarray]:
    """The raw blocks f_x, f_z, f_u, g_*, h_* at ``op`` (exact, CasADi)."""
    h = ca.vertcat(*[dae.expr(n) for n in outputs]) if outputs else ca.SX(0, 1)
    blocks = {}
    exprs = []
    names = []
    for fname, fe in (("f", dae.f), ("g", dae.g), ("h", h)):
        for vname, ve in (("x", dae.x), ("z", dae.z), ("u", dae.u)):
            names.append(fname + vname)
            exprs.append(ca.jacobian(fe, ve))
    fun = ca.Function("jacobian_blocks", [dae.x, dae.z, dae.u, dae.p, dae.t], exprs)
    vals = fun(op.x, op.z, op.u, op.p, op.t)
    for n, v in zip(names, vals, strict=True):
        blocks[n] = np.array(ca.DM(v), dtype=float).reshape(v.shape)
    return blocks


def linearise(dae: Dae, op: OperatingPoint, inputs: Sequence[str] | None = None,
              outputs: Sequence[str] | None = None, name: str | None = None
              ) -> control.StateSpace:
    """The linear model at ``op``; ``inputs``/``outputs`` by name (default: all inputs/outputs).

    The returned StateSpace carries ``operating_point`` (the ``OperatingPoint``) and
    ``aliases`` (the DAE's short names) as attributes.
    """
    in_names = [dae.canonical(n) for n in (inputs if inputs is not None else dae.input_names)]
    out_names = list(outputs if outputs is not None else dae.output_names)
    in_idx = []
    for n in in_names:
        kind, i = dae.kind_of(n)
        if kind != "input":
            raise ValueError(f"'{n}' is not an input of {dae.name} (inputs: {dae.input_names})")
        in_idx.append(i)
    if not in_idx or not out_names:
        raise ValueError(f"linearise {dae.name}: name at least one input and one output "
                         f"(python-control cannot hold a system without them)")
    b = jacobian_blocks(dae, op, out_names)
    A, B, C, D = b["fx"], b["fu"], b["hx"], b["hu"]
    if dae.z.numel():
        gz = b["gz"]
        cond = np.linalg.cond(gz)
        if not np.isfinite(cond) or cond > 1e14:
            raise LinearisationError(
                f"{dae.name}: the algebraic Jacobian g_z is singular at this operating point "
                f"(condition {cond:.2g}); the DAE is not index 1 here")
        sol_x = np.linalg.solve(gz, b["gx"])
        sol_u = np.linalg.solve(gz, b["gu"])
        A = A - b["fz"] @ sol_x
        B = B - b["fz"] @ sol_u
        C = C - b["hz"] @ sol_x
        D = D - b["hz"] @ sol_u
    B = B[:, in_idx]
    D = D[:, in_idx]
    ss = control.StateSpace(A, B, C, D, states=[control_name(n) for n in dae.state_names],
                            inputs=[control_name(n) for n in in_names],
                            outputs=[control_name(dae.canonical(n)) for n in out_names],
                            name=name or f"{dae.name}_lin")
    ss.operating_point = op
    ss.aliases = dict(dae.aliases)
    ss.state_nominal = dae.x_nominal()
    return ss

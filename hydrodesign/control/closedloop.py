"""A controller in the loop of a composed model: the plant System plus a
:class:`~hydrodesign.components.controllers.LinearController`, wired with
:meth:`~hydrodesign.core.System.connect`, so the closed loop is one DAE for trim, linearisation
and non-linear simulation (KERNEL_API.md)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import control
import numpy as np

from hydrodesign.components.controllers import LinearController
from hydrodesign.core import System
from hydrodesign.core.system import Dae
from hydrodesign.core.trim import OperatingPoint

from .plant import NAMES, PlantNames

# typical magnitudes of the controller inputs (scaling of the integrator)
NOMINAL = {"x": 0.5, "v": 0.5, "dp": 1e7, "a": 10.0}


def measured_name(inp: str, names: PlantNames) -> str | None:
    """The plant output a controller input reads (``x``, ``v``, ``dp``), None for references."""
    return {"x": names.x, "v": names.v, "dp": names.dp}.get(inp)


def controller_component(ctrl: control.StateSpace, inputs: Sequence[str], name: str = "ctrl",
                         effects: dict[str, bool] | None = None, **params: float
                         ) -> LinearController:
    """A :class:`LinearController` from a python-control model whose inputs are ``inputs``."""
    units = [{"x": "m", "v": "m/s", "dp": "Pa", "a": "m/s^2"}.get(i.split("_")[0], "1")
             for i in inputs]
    nominal = [NOMINAL.get(i.split("_")[0], 1.0) for i in inputs]
    n = ctrl.nstates
    return LinearController(name, ctrl.A, ctrl.B, ctrl.C, ctrl.D, inputs, units=units,
                            input_nominal=nominal, state_nominal=[1.0] * n, effects=effects,
                            **params)


def with_controller(system: System, ctrl: LinearController,
                    names: PlantNames = NAMES) -> System:
    """A new System: the plant's components and connections, the controller, its measured
    inputs connected to the plant outputs and its output ``u`` to the valve command. Reference
    inputs stay system inputs ``ctrl.x_ref`` etc."""
    drive = system.aliases.get(names.u, names.u)
    aliases = {k: v for k, v in system.aliases.items() if v != drive}  # u is driven now
    cl = System(f"{system.name}_closed_loop", list(system.components.values()),
                aliases=aliases, trim_free=[])
    cl.hydraulic = list(system.hydraulic)
    cl.signals = list(system.signals)
    cl.add(ctrl)
    for inp in ctrl.input_names:
        src = measured_name(inp, names)
        if src is not None:
            cl.connect(system.aliases.get(src, src), f"{ctrl.name}.{inp}")
    cl.connect(f"{ctrl.name}.u", drive)
    return cl


def initial_state(cl: Dae, op: OperatingPoint, plant: Dae,
                  extra: Mapping[str, float] | None = None) -> dict[str, float]:
    """Closed-loop start: the plant states of ``op``, controller states 0 (or ``extra``)."""
    x0 = {n: float(v) for n, v in zip(plant.state_names, op.x, strict=True)}
    for n in cl.state_names:
        x0.setdefault(n, 0.0)
    x0.update(extra or {})
    return x0


def envelope_growth(t: np.ndarray, y: np.ndarray, frac: float = 0.25) -> float:
    """Peak-to-peak of ``y`` in the last ``frac`` of the record over that in the first part
    after the initial transient (>1: a growing oscillation)."""
    n = t.size
    k = max(int(frac * n), 2)
    first = y[k:2 * k]
    last = y[-k:]
    return float(np.ptp(last) / max(np.ptp(first), 1e-300))

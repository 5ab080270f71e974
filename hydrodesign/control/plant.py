"""The plant of the control design: the linearised actuator at piston positions across the stroke,
for a set of loads and valve-bandwidth tolerances (PHYSICS.md §6).

Any composed model works (a :class:`~hydrodesign.core.System` or its flat
:class:`~hydrodesign.core.system.Dae`): the plant is trimmed with
:func:`~hydrodesign.core.trim.trim` at each position and linearised with
:func:`~hydrodesign.core.linearise.linearise` (exact CasADi Jacobians). The signals it needs are
named by :class:`PlantNames` (the defaults are the model-file aliases of the embedded default).

A valve-bandwidth variation λ is applied to the linear model by scaling the rows of A and B
that belong to the valve's states by λ: the valve's state derivatives are then λ times faster,
so its whole frequency response is stretched by λ along the frequency axis (its static flow
gain is unchanged). This is exact for the linear model and works for any valve component.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import control
import numpy as np

from hydrodesign.control.loops import phase_bandwidth
from hydrodesign.core import System
from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import linearise
from hydrodesign.core.system import Dae
from hydrodesign.core.trim import OperatingPoint, trim


@dataclass(frozen=True)
class PlantNames:
    """Names of the plant signals the control design uses (aliases or qualified names)."""

    u: str = "valve.u"
    x: str = "actuator.x"
    v: str = "actuator.v"
    dp: str = "actuator.dp"
    a: str = "actuator.a"
    force: str = "actuator.F_ext"
    valve: str = "valve"
    actuator: str = "actuator"

    @property
    def outputs(self) -> list[str]:
        return [self.x, self.v, self.dp, self.a]

    @property
    def inputs(self) -> list[str]:
        return [self.u, self.force]


NAMES = PlantNames()  # the default names (module-level, used as argument default)


@dataclass
class PlantCase:
    """One linear plant: position ``x`` [m], load mass [kg], valve-bandwidth factor, a label,
    the operating point and the linear model (inputs u, F_ext; outputs x, v, dp, a)."""

    label: str
    x: float
    mass: float
    valve_scale: float
    op: OperatingPoint
    ss: control.StateSpace
    lines: str = "volume"
    extra: dict[str, float] = field(default_factory=dict)

    def frf(self, output: str, w: np.ndarray, input: str | None = None,
            names: PlantNames = NAMES) -> np.ndarray:
        """G(jω) from ``input`` (default the valve command) to ``output`` at ω = ``w`` [rad/s]."""
        return bode(self.ss, input or names.u, output, f_hz=np.asarray(w) / (2 * np.pi)).h


def as_dae(model: System | Dae) -> Dae:
    return model.flatten() if isinstance(model, System) else model


def valve_f90_hz(dae: Dae, valve: str = "valve") -> float:
    """The valve's −90° frequency [Hz]: phase of its normalised spool position per command
    (``valve.spool`` / ``valve.u``), linearised at mid-stroke and zero external force."""
    op = trim(dae, at={"actuator.x": 0.5 * dae.parameter_value("actuator.stroke"),
                       "actuator.F_ext": 0.0})
    ss = linearise(dae, op, inputs=[f"{valve}.u"], outputs=[f"{valve}.spool"])
    f = np.geomspace(1.0, 5000.0, 3000)
    h = bode(ss, f"{valve}.u", f"{valve}.spool", f_hz=f).h
    return phase_bandwidth(2 * np.pi * f, h) / (2 * np.pi)


def scale_valve(ss: control.StateSpace, valve: str, factor: float) -> control.StateSpace:
    """The linear model with the valve's dynamics ``factor`` times faster (module docstring)."""
    if factor == 1.0:
        return ss
    rows = [i for i, n in enumerate(ss.state_labels) if n.split(":")[0] == valve]
    A, B = ss.A.copy(), ss.B.copy()
    A[rows, :] *= factor
    B[rows, :] *= factor
    out = control.StateSpace(A, B, ss.C, ss.D, states=ss.state_labels, inputs=ss.input_labels,
                             outputs=ss.output_labels, name=ss.name)
    for attr in ("operating_point", "aliases", "state_nominal"):
        if hasattr(ss, attr):
            setattr(out, attr, getattr(ss, attr))
    return out


def stroke_positions(dae: Dae, n: int = 5, margin: float = 0.05,
                     names: PlantNames = NAMES) -> np.ndarray:
    """``n`` piston positions from ``margin``·stroke to (1 − margin)·stroke."""
    s = dae.parameter_value(f"{names.actuator}.stroke")
    return np.linspace(margin * s, (1 - margin) * s, n)


def plant_cases(model: System | Dae, positions: Iterable[float],
                masses: Sequence[float] | None = None,
                valve_scales: Sequence[float] = (1.0,), names: PlantNames = NAMES,
                lines: str = "volume") -> list[PlantCase]:
    """Linear plants at every combination of position, load mass (default: the model's) and
    valve-bandwidth factor. Trim holds the piston at rest with no external force (the valve
    command is trimmed, ``dae.trim_free``)."""
    dae = as_dae(model)
    m0 = dae.parameter_value(f"{names.actuator}.M")
    out: list[PlantCase] = []
    for mass in (masses or [m0]):
        d = dae if mass == m0 else dae.with_parameters(**{f"{names.actuator}.M": float(mass)})
        for x in positions:
            op = trim(d, at={names.x: float(x), names.force: 0.0})
            ss0 = linearise(d, op, inputs=names.inputs, outputs=names.outputs)
            for lam in valve_scales:
                label = f"x={x:.3f} m, M={mass:.0f} kg, valve×{lam:g}"
                out.append(PlantCase(label, float(x), float(mass), float(lam), op,
                                     scale_valve(ss0, names.valve, lam), lines))
    return out

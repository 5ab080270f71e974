"""The in-memory form of a measurement campaign (``../shared/DATA_FORMAT.md``), all SI.

Plain data, no I/O: :mod:`hydrodesign.identification.campaign` reads and writes it, the virtual
rig produces it, SIDF estimation and the fits consume it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Segment:
    """One frequency of a stepped sine; the steady, measured part is [t_measure, t_end)."""

    frequency: float  # Hz
    amplitude: float  # in units of the run's input
    t_start: float
    t_measure: float
    t_end: float


@dataclass(frozen=True)
class Controller:
    """The run's position loop: u = r + kp (x_ref(t) − x_p)."""

    kind: str  # "p-position"
    kp: float  # 1/m
    x_ref: float  # m, before the first step


@dataclass(frozen=True)
class Step:
    """A step of the position reference at time t (s) to x_ref (m)."""

    t: float
    x_ref: float


@dataclass
class Run:
    """One run: its description and its samples (``data[name]`` arrays, SI, ``t`` included)."""

    file: str
    setup: str  # "valve" | "actuator"
    excitation: str  # "stepped-sine" | "step" | "multisine" | "free"
    input: str
    outputs: list[str]
    data: dict[str, np.ndarray] = field(default_factory=dict)
    amplitude: float | None = None
    offset: float = 0.0
    piston_position: float | None = None  # m
    controller: Controller | None = None
    segments: list[Segment] = field(default_factory=list)
    steps: list[Step] = field(default_factory=list)
    extra: dict = field(default_factory=dict)  # keys not in the format, kept for the writer

    @property
    def t(self) -> np.ndarray:
        return self.data["t"]

    def x_ref(self, t: np.ndarray) -> np.ndarray:
        """The controller's position reference at times ``t`` (steps applied)."""
        if self.controller is None:
            raise ValueError(f"run {self.file} has no controller")
        ref = np.full_like(np.asarray(t, dtype=float), self.controller.x_ref)
        for s in sorted(self.steps, key=lambda s: s.t):
            ref[np.asarray(t) >= s.t] = s.x_ref
        return ref


@dataclass(frozen=True)
class SignalInfo:
    """A column of the run files: SI unit and meaning (``[signals]``)."""

    unit: str
    quantity: str


@dataclass
class Campaign:
    """A campaign: name, sample rate (Hz), nominal ``rig`` facts (dotted keys, SI floats or
    strings such as ``valve.kind``), the signal table and the runs."""

    name: str
    sample_rate: float
    rig: dict[str, float | str]
    signals: dict[str, SignalInfo]
    runs: list[Run]
    description: str = ""
    path: str | None = None

    def runs_of(self, setup: str | None = None, excitation: str | None = None) -> list[Run]:
        return [r for r in self.runs if (setup is None or r.setup == setup)
                and (excitation is None or r.excitation == excitation)]

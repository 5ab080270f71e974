"""The task of one actuator in a motion-cueing system (PHYSICS.md §6): reference motions with
consistent position, velocity and acceleration, limits, and the bandwidth target.

References are CasADi time functions (:class:`~hydrodesign.core.simulate.TimeFunction`), so the
integrator sees them exactly:

- :class:`Sine` — x₀ + a·sin(2πft) (motion-cueing tests use 0.1–15 Hz);
- :class:`MinimumJerkStep` — a step of height h over a time T with the minimum-jerk profile
  h(10τ³ − 15τ⁴ + 6τ⁵), τ = t/T (Flash & Hogan 1985), smooth in position, velocity and
  acceleration, the drivable form of a step.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hydrodesign.core.simulate import TimeFunction

BANDWIDTH_TARGET_HZ = 15.0   # specific-force bandwidth wanted of a motion actuator (§6)
MOTION_SINES_HZ = (0.1, 0.3, 1.0, 3.0, 10.0, 15.0)


@dataclass(frozen=True)
class Sine:
    f_hz: float
    amplitude: float

    @property
    def label(self) -> str:
        return f"sine {self.f_hz:g} Hz, {self.amplitude * 1e3:g} mm"

    def functions(self, x0: float) -> dict[str, TimeFunction]:
        w, a = 2 * np.pi * self.f_hz, self.amplitude
        return {"x_ref": TimeFunction(lambda t: x0 + a * ca.sin(w * t), (), self.label),
                "v_ref": TimeFunction(lambda t: a * w * ca.cos(w * t)),
                "a_ref": TimeFunction(lambda t: -a * w * w * ca.sin(w * t))}

    def settle(self) -> float:
        """Time after which the error is evaluated (one period, at least 0.2 s)."""
        return max(1.0 / self.f_hz, 0.2)


@dataclass(frozen=True)
class MinimumJerkStep:
    height: float
    duration: float = 0.3

    @property
    def label(self) -> str:
        return f"step {self.height * 1e3:g} mm in {self.duration:g} s"

    def functions(self, x0: float) -> dict[str, TimeFunction]:
        h, T = self.height, self.duration

        def tau(t):
            return ca.fmin(ca.fmax(t / T, 0.0), 1.0)
        return {"x_ref": TimeFunction(lambda t: x0 + h * (10 * tau(t) ** 3 - 15 * tau(t) ** 4
                                                          + 6 * tau(t) ** 5), (T,), self.label),
                "v_ref": TimeFunction(lambda t: h / T * (30 * tau(t) ** 2 - 60 * tau(t) ** 3
                                                         + 30 * tau(t) ** 4), (T,)),
                "a_ref": TimeFunction(lambda t: h / T ** 2 * (60 * tau(t) - 180 * tau(t) ** 2
                                                              + 120 * tau(t) ** 3), (T,))}

    def settle(self) -> float:
        return 0.0


@dataclass(frozen=True)
class Loaded:
    """``reference`` for an actuator carrying a static load force F_L (gravity along its axis,
    ``actuator.gravity_force``, acting towards x = 0): the acceleration reference becomes the
    specific-force reference a_ref = ẍ_ref + F_L/M, so that the cascade's ΔP reference
    (M/A)·a_ref includes the load pressure F_L/A (M ẍ = A ΔP − F_L, PHYSICS.md §3); position
    and velocity references are unchanged."""

    reference: Sine | MinimumJerkStep
    accel: float

    @property
    def label(self) -> str:
        return f"{self.reference.label}, load {self.accel:g} m/s²"

    @property
    def f_hz(self) -> float:
        return getattr(self.reference, "f_hz", 1.0)

    def functions(self, x0: float) -> dict[str, TimeFunction]:
        fns = dict(self.reference.functions(x0))
        a = fns["a_ref"]
        fns["a_ref"] = TimeFunction(lambda t: a(t) + self.accel, a.breakpoints)
        return fns

    def settle(self) -> float:
        return self.reference.settle()

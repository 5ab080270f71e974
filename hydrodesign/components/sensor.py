"""Sensor dynamics: the measured signal lags the physical one (a transducer's bandwidth).

A pressure transducer (its membrane, the oil in its bore and the amplifier's anti-alias filter)
reads the pressure through a low pass. The simplest model that a frequency response can tell
from the plant is the first-order lag (e.g. Doebelin, *Measurement Systems*, 5th ed., §3.3,
"first-order instrument"):

    τ ẏ = s − y,        τ = 1 / (2π f_c),

with ``s`` the physical signal, ``y`` what the sensor reports and ``f_c`` the corner frequency
(−3 dB, −45°). The sensor adds a state; at steady state y = s, so trim and the static
behaviour are unchanged.

Used by :class:`~hydrodesign.components.actuator.Actuator` (effect ``sensor_dynamics``: the
ΔP transducer between the chambers, its output ``dp``). The parameter is declared here once
(:data:`SENSOR_PARAMETERS`) and added to the component's parameter table.
"""

from __future__ import annotations

import casadi as ca

from hydrodesign.core import Component, Effect, positive

SENSOR_PARAMETERS = (
    positive("f_dp_sensor", "Hz", 200.0, "corner frequency (−3 dB) of the ΔP transducer, "
             "first-order lag", source="assumed (piezo-resistive transducer with its bore "
             "and anti-alias filter)"),
)

SENSOR_EFFECT = Effect("sensor_dynamics", False, "first-order lag of the ΔP transducer "
                       "(output dp lags p_1 − p_2, corner f_dp_sensor)")


def first_order_lag(c: Component, name: str, signal: ca.SX, f_c: ca.SX, unit: str,
                    meaning: str, nominal: float = 1.0, start: float = 0.0) -> ca.SX:
    """A sensor state ``name`` of component ``c`` with τ ẏ = s − y, τ = 1/(2π f_c)
    (module docstring); returns y."""
    y = c.state(name, unit, meaning, nominal=nominal, start=start)
    c.ode(y, 2.0 * ca.pi * f_c * (signal - y))
    return y
